//! `coordinator check-fmu`'s arguments, handed to [`cosync_conformance::check_fmu::main`] as
//! its options.

use std::path::PathBuf;

use cosync_conformance::check_fmu::CheckFmuOptions;

#[derive(clap::Args)]
pub struct CheckFmuArgs {
    /// The `.fmu` file.
    pub fmu: PathBuf,
    /// The input variable that would receive u + d (default: the FMU's first real input).
    #[arg(long)]
    pub input: Option<String>,
    /// The output variable read as y (default: the FMU's first real output).
    #[arg(long)]
    pub output: Option<String>,
    /// A real parameter's start value, `NAME=VALUE` (repeatable).
    #[arg(long = "param", value_name = "NAME=VALUE")]
    pub params: Vec<String>,
    /// Run an FMU that declares events as if it had none (the topology's `events = "ignore"`).
    #[arg(long)]
    pub ignore_events: bool,
    /// Seconds that loading, instantiating, initializing and one stage may take together: the
    /// FMU runs in a child process, which is killed after this (a constructor that hangs).
    #[arg(long, default_value_t = 30.0, value_name = "SECONDS")]
    pub timeout: f64,
    /// Internal: this process is the child that loads the FMU.
    #[arg(long, hide = true)]
    pub loader: bool,
}

impl From<CheckFmuArgs> for CheckFmuOptions {
    fn from(a: CheckFmuArgs) -> Self {
        Self {
            fmu: a.fmu,
            input: a.input,
            output: a.output,
            params: a.params,
            ignore_events: a.ignore_events,
            timeout: a.timeout,
            loader: a.loader,
        }
    }
}
