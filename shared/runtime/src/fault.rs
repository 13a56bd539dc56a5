//! Deliberate protocol faults, for the tests that check readers detect them — compiled only
//! with the `fault-injection` feature (which the integration tests turn on through the root
//! package's dev-dependency); a default build has no fault code path and ignores
//! `COSYNC_FAULT`.
//!
//! `COSYNC_FAULT=<participant>:drop@<step>` skips, `…:repeat@<step>` doubles the publication
//! of that participant's stage-1 outputs of `<step>`, `…:panic@<step>` panics there (a
//! crashing agent, for the coordinator's panic report).

use crate::agent::AgentError;
use crate::transport::Output;

#[cfg(feature = "fault-injection")]
mod injected {
    use super::{AgentError, Output};

    /// The fault this participant was told to make, if any.
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub enum Fault {
        None,
        Drop(u64),
        Repeat(u64),
        Panic(u64),
    }

    impl Fault {
        pub fn from_env(name: &str) -> Self {
            std::env::var("COSYNC_FAULT").map_or(Self::None, |spec| Self::parse(&spec, name))
        }

        /// `spec` as `COSYNC_FAULT` holds it, for participant `name`.
        pub fn parse(spec: &str, name: &str) -> Self {
            let Some((who, what)) = spec.split_once(':') else {
                return Self::None;
            };
            if who != name {
                return Self::None;
            }
            match what.split_once('@').map(|(k, s)| (k, s.parse::<u64>())) {
                Some(("drop", Ok(step))) => Self::Drop(step),
                Some(("repeat", Ok(step))) => Self::Repeat(step),
                Some(("panic", Ok(step))) => Self::Panic(step),
                _ => Self::None,
            }
        }
    }

    /// Publishes outputs tagged (step, stage), applying the fault if one is set.
    #[inline]
    pub fn publish(
        output: &Output,
        fault: &Fault,
        step: u64,
        stage: u32,
        values: &[f64],
    ) -> Result<(), AgentError> {
        match *fault {
            Fault::Drop(k) if k == step && stage == 1 => Ok(()),
            Fault::Repeat(k) if k == step && stage == 1 => {
                output.publish(step, stage, values)?;
                Ok(output.publish(step, stage, values)?)
            }
            Fault::Panic(k) if k == step && stage == 1 => {
                panic!("COSYNC_FAULT: deliberate panic at step {step}, stage {stage}")
            }
            _ => Ok(output.publish(step, stage, values)?),
        }
    }
}

#[cfg(not(feature = "fault-injection"))]
mod injected {
    use super::{AgentError, Output};

    /// No fault: a default build cannot make one.
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub struct Fault;

    impl Fault {
        #[inline(always)]
        pub fn from_env(_name: &str) -> Self {
            Self
        }
    }

    /// Publishes outputs tagged (step, stage).
    #[inline(always)]
    pub fn publish(
        output: &Output,
        _fault: &Fault,
        step: u64,
        stage: u32,
        values: &[f64],
    ) -> Result<(), AgentError> {
        Ok(output.publish(step, stage, values)?)
    }
}

pub use injected::{Fault, publish};

#[cfg(all(test, feature = "fault-injection"))]
mod tests {
    use super::Fault;

    #[test]
    fn faults_are_for_the_named_participant_only() {
        assert_eq!(Fault::parse("node2:drop@3", "node2"), Fault::Drop(3));
        assert_eq!(Fault::parse("node2:repeat@0", "node2"), Fault::Repeat(0));
        assert_eq!(Fault::parse("node2:panic@7", "node2"), Fault::Panic(7));
        assert_eq!(Fault::parse("node2:drop@3", "node1"), Fault::None);
        assert_eq!(Fault::parse("node2:melt@3", "node2"), Fault::None);
        assert_eq!(Fault::parse("node2", "node2"), Fault::None);
    }
}
