//! `coordinator bench`'s arguments, handed to [`cosync_bench::main`] as its options.

use std::path::PathBuf;

use cosync_bench::bench::{BenchOptions, Control, GraphKind};

/// `--graph`: the generated topologies' graph.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum GraphArg {
    Ring,
    Complete,
    Star,
    /// Random regular graph of `--degree`, seeded by `--seed`.
    Regular,
}

/// `--control`: the generated topologies' controllers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ControlArg {
    /// Static diffusive node coupling `u = ρ` (one round per stage).
    Static,
    /// Theorem 1 node controllers with exosystems.
    Theorem1,
    /// Theorem 2 edge controllers with exosystems (two rounds per stage).
    Theorem2,
    /// Integrator dynamic edges (two rounds per stage).
    Dynamic,
    /// Compute-heavy Lur'e plants with `--heavy-dim` states and static coupling.
    Heavy,
}

impl From<GraphArg> for GraphKind {
    fn from(g: GraphArg) -> Self {
        match g {
            GraphArg::Ring => Self::Ring,
            GraphArg::Complete => Self::Complete,
            GraphArg::Star => Self::Star,
            GraphArg::Regular => Self::Regular,
        }
    }
}

impl From<ControlArg> for Control {
    fn from(c: ControlArg) -> Self {
        match c {
            ControlArg::Static => Self::Static,
            ControlArg::Theorem1 => Self::Theorem1,
            ControlArg::Theorem2 => Self::Theorem2,
            ControlArg::Dynamic => Self::Dynamic,
            ControlArg::Heavy => Self::Heavy,
        }
    }
}

#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// Benchmark this topology file instead of generated ones.
    #[arg(long)]
    pub topology: Option<PathBuf>,
    #[arg(long, value_enum, value_delimiter = ',', default_value = "ring")]
    pub graph: Vec<GraphArg>,
    /// Numbers of nodes, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "16,64")]
    pub n: Vec<usize>,
    #[arg(long, value_enum, value_delimiter = ',', default_value = "static")]
    pub control: Vec<ControlArg>,
    /// Steps per run (h = 0.01).
    #[arg(long, default_value_t = 1000)]
    pub steps: u64,
    /// Repetitions of each measurement; medians are reported.
    #[arg(long, default_value_t = 3)]
    pub repeats: usize,
    #[arg(long, default_value_t = 4)]
    pub degree: usize,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// State dimension of the `heavy` plants.
    #[arg(long, default_value_t = 200)]
    pub heavy_dim: usize,
    /// Also write the results as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// One long run: records checked against the in-process run, RSS sampled.
    #[arg(long)]
    pub stress: bool,
    /// Skip the bare barrier floor.
    #[arg(long)]
    pub no_floor: bool,
    /// The cross-host case instead (feature `multi-host`): split fig2-left and a 2 × 32-node
    /// ring over a loopback host daemon, side by side with the single-host runs.
    #[arg(long)]
    pub cross_host: bool,
    /// The data planes to measure, comma-separated: each case runs on each, interleaved
    /// repeat by repeat (one in-process reference and floor per case).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "blackboard")]
    pub data_plane: Vec<crate::data_plane_arg::DataPlaneArg>,
    /// Nodes of the cross-host ring (half of them on the other host).
    #[arg(long, default_value_t = 64, value_parser = clap::value_parser!(u64).range(4..=4096))]
    pub cross_host_ring: u64,
}

impl From<BenchArgs> for BenchOptions {
    fn from(a: BenchArgs) -> Self {
        Self {
            topology: a.topology,
            graph: a.graph.into_iter().map(Into::into).collect(),
            n: a.n,
            control: a.control.into_iter().map(Into::into).collect(),
            steps: a.steps,
            repeats: a.repeats,
            degree: a.degree,
            seed: a.seed,
            heavy_dim: a.heavy_dim,
            json: a.json,
            stress: a.stress,
            no_floor: a.no_floor,
            cross_host: a.cross_host,
            cross_host_ring: a.cross_host_ring,
            data_plane: a.data_plane.into_iter().map(Into::into).collect(),
        }
    }
}
