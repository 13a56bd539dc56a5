//! The accepted range of a stage timeout (`--stage-timeout`, `simulation.stage_timeout_s`),
//! checked where the topology is validated and where the command line is parsed.

/// Shortest stage timeout accepted, in seconds: a round of a loaded machine needs more than
/// a millisecond, so anything shorter only produces timeouts.
pub const MIN_STAGE_TIMEOUT_S: f64 = 0.001;
/// Longest stage timeout accepted, in seconds (one day): longer is no timeout at all, and far
/// beyond what `std::time::Duration` and a futex timeout hold (`1e20` s panicked).
pub const MAX_STAGE_TIMEOUT_S: f64 = 86_400.0;

/// A stage timeout outside `MIN_STAGE_TIMEOUT_S..=MAX_STAGE_TIMEOUT_S` (or not finite).
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[error(
    "expected a number of seconds from {MIN_STAGE_TIMEOUT_S} to {MAX_STAGE_TIMEOUT_S} (one day), found {}",
    shown(*.seconds)
)]
pub struct StageTimeoutError {
    /// The refused value, in seconds.
    pub seconds: f64,
}

/// The value as the message shows it: plain, or in e-notation when very small or large.
fn shown(seconds: f64) -> String {
    if seconds == 0.0 || !seconds.is_finite() || (1e-4..1e15).contains(&seconds.abs()) {
        format!("{seconds}")
    } else {
        format!("{seconds:e}")
    }
}

/// Checks a stage timeout in seconds (`--stage-timeout`, `stage_timeout_s`): a finite number
/// in `MIN_STAGE_TIMEOUT_S..=MAX_STAGE_TIMEOUT_S`. The error says what was expected.
pub fn stage_timeout(seconds: f64) -> Result<std::time::Duration, StageTimeoutError> {
    if seconds.is_finite() && (MIN_STAGE_TIMEOUT_S..=MAX_STAGE_TIMEOUT_S).contains(&seconds) {
        Ok(std::time::Duration::from_secs_f64(seconds))
    } else {
        Err(StageTimeoutError { seconds })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stage_timeout_range_and_message() {
        assert!(stage_timeout(MIN_STAGE_TIMEOUT_S).is_ok());
        assert!(stage_timeout(MAX_STAGE_TIMEOUT_S).is_ok());
        for bad in [0.0, -1.0, 1e-4, 1e20, f64::NAN, f64::INFINITY] {
            let e = stage_timeout(bad).unwrap_err();
            assert!(e.seconds.to_bits() == bad.to_bits(), "{e:?}");
        }
        assert_eq!(
            stage_timeout(1e20).unwrap_err().to_string(),
            "expected a number of seconds from 0.001 to 86400 (one day), found 1e20"
        );
        assert_eq!(
            stage_timeout(0.0).unwrap_err().to_string(),
            "expected a number of seconds from 0.001 to 86400 (one day), found 0"
        );
    }
}
