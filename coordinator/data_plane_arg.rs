//! `--data-plane` of `coordinator run` and `coordinator bench`: the command line's names for
//! [`DataPlaneKind`] (the runtime crate knows no argument parser).

use cosync_runtime::plane::DataPlaneKind;

/// `pubsub` or `blackboard`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum DataPlaneArg {
    Pubsub,
    Blackboard,
}

impl From<DataPlaneArg> for DataPlaneKind {
    fn from(a: DataPlaneArg) -> Self {
        match a {
            DataPlaneArg::Pubsub => Self::PubSub,
            DataPlaneArg::Blackboard => Self::Blackboard,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::ValueEnum;

    #[test]
    fn every_argument_is_the_kind_of_the_same_name() {
        for a in DataPlaneArg::value_variants() {
            let name = a.to_possible_value().unwrap().get_name().to_string();
            assert_eq!(DataPlaneKind::from(*a).name(), name);
        }
        assert_eq!(
            DataPlaneArg::value_variants().len(),
            DataPlaneKind::ALL.len()
        );
    }
}
