//! Deliberate protocol faults, for the tests that check readers detect them. They exist only
//! with the `fault-injection` feature, which the integration tests turn on through the root
//! package's dev-dependency; in every other build [`Fault`] is a unit struct whose
//! [`Fault::copies`] is the constant 1, `COSYNC_FAULT` is not read and no fault code is
//! compiled.
//!
//! `COSYNC_FAULT=<participant>:drop@<step>` skips, `…:repeat@<step>` doubles the publication
//! of that participant's stage-1 outputs of `<step>`, `…:panic@<step>` panics there (a
//! crashing agent, for the coordinator's panic report).

#[cfg(feature = "fault-injection")]
mod injected {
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

        /// How many times the outputs tagged (step, stage) are published: 1, or 0 / 2 for a
        /// drop / repeat at stage 1 of the fault's step; a panic fault panics there.
        #[inline]
        pub fn copies(&self, step: u64, stage: u32) -> usize {
            match *self {
                Self::Drop(k) if k == step && stage == 1 => 0,
                Self::Repeat(k) if k == step && stage == 1 => 2,
                Self::Panic(k) if k == step && stage == 1 => {
                    panic!("COSYNC_FAULT: deliberate panic at step {step}, stage {stage}")
                }
                _ => 1,
            }
        }
    }
}

#[cfg(not(feature = "fault-injection"))]
mod injected {
    /// No fault: a normal build cannot make one.
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub struct Fault;

    impl Fault {
        #[inline(always)]
        pub fn from_env(_name: &str) -> Self {
            Self
        }

        /// Every output is published once.
        #[inline(always)]
        pub fn copies(&self, _step: u64, _stage: u32) -> usize {
            1
        }
    }
}

pub use injected::Fault;

#[cfg(all(test, feature = "fault-injection"))]
mod tests {
    use super::Fault;

    #[test]
    fn faults_are_for_the_named_participant_and_its_step_only() {
        assert_eq!(Fault::parse("node2:drop@3", "node2"), Fault::Drop(3));
        assert_eq!(Fault::parse("node2:repeat@0", "node2"), Fault::Repeat(0));
        assert_eq!(Fault::parse("node2:panic@7", "node2"), Fault::Panic(7));
        assert_eq!(Fault::parse("node2:drop@3", "node1"), Fault::None);
        assert_eq!(Fault::parse("node2:melt@3", "node2"), Fault::None);
        assert_eq!(Fault::parse("node2", "node2"), Fault::None);
        let drop = Fault::Drop(3);
        assert_eq!(
            (drop.copies(3, 1), drop.copies(3, 2), drop.copies(4, 1)),
            (0, 1, 1)
        );
        assert_eq!(Fault::Repeat(0).copies(0, 1), 2);
        assert_eq!(Fault::None.copies(3, 1), 1);
        assert!(std::panic::catch_unwind(|| Fault::Panic(7).copies(7, 1)).is_err());
    }
}
