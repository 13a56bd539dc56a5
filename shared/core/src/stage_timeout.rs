//! The accepted range of a stage timeout (`--stage-timeout`, `simulation.stage_timeout_s`),
//! checked where the topology is validated and where the command line is parsed.

/// Shortest stage timeout accepted, in seconds: a round of a loaded machine needs more than
/// a millisecond, so anything shorter only produces timeouts.
pub const MIN_STAGE_TIMEOUT_S: f64 = 0.001;
/// Longest stage timeout accepted, in seconds (one day): longer is no timeout at all, and far
/// beyond what `std::time::Duration` and a futex timeout hold (`1e20` s panicked).
pub const MAX_STAGE_TIMEOUT_S: f64 = 86_400.0;

/// Checks a stage timeout in seconds (`--stage-timeout`, `stage_timeout_s`): a finite number
/// in `MIN_STAGE_TIMEOUT_S..=MAX_STAGE_TIMEOUT_S`. The error says what was expected.
pub fn stage_timeout(seconds: f64) -> Result<std::time::Duration, String> {
    if seconds.is_finite() && (MIN_STAGE_TIMEOUT_S..=MAX_STAGE_TIMEOUT_S).contains(&seconds) {
        Ok(std::time::Duration::from_secs_f64(seconds))
    } else {
        let shown =
            if seconds == 0.0 || !seconds.is_finite() || (1e-4..1e15).contains(&seconds.abs()) {
                format!("{seconds}")
            } else {
                format!("{seconds:e}")
            };
        Err(format!(
            "expected a number of seconds from {MIN_STAGE_TIMEOUT_S} to {MAX_STAGE_TIMEOUT_S} (one day), found {shown}"
        ))
    }
}
