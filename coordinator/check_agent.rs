//! `coordinator check-agent`'s arguments, handed to [`cosync_conformance::check_agent::main`]
//! as its options.

use cosync_conformance::check_agent::CheckAgentOptions;
use cosync_core::method::Method;

#[derive(clap::Args, Debug)]
pub struct CheckAgentArgs {
    /// Check it as an edge element (inputs: the outputs y of its two endpoints) instead of
    /// a node plant.
    #[arg(long)]
    pub edge: bool,
    /// The `params` table handed to the agent, as a JSON object.
    #[arg(long, default_value = "{}")]
    pub params: String,
    /// Declare `feedthrough = true` in the agent's configuration, as the topology key does.
    #[arg(long)]
    pub feedthrough: bool,
    /// The integration method of the scripted runs (`[simulation] method`: `euler`, `heun`,
    /// `rk3`, `rk4`, or adaptive `bs32`, `dopri5`: scripted attempts, one rejected), sent to
    /// the agent in its start line.
    #[arg(long, default_value = "rk4")]
    pub method: Method,
    /// Steps of each scripted run (h = 0.01).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u64).range(2..=1000))]
    pub steps: u64,
    /// Seconds to wait for the handshake, for each stage and for the exit.
    #[arg(long, default_value_t = 5.0, value_parser = cosync_runner::run::parse_stage_timeout)]
    pub timeout: f64,
    /// The agent's command and its arguments (after `--`).
    #[arg(required = true, trailing_var_arg = true, allow_hyphen_values = true)]
    pub command: Vec<String>,
}

impl From<CheckAgentArgs> for CheckAgentOptions {
    fn from(a: CheckAgentArgs) -> Self {
        Self {
            edge: a.edge,
            params: a.params,
            feedthrough: a.feedthrough,
            method: a.method,
            steps: a.steps,
            timeout: a.timeout,
            command: a.command,
        }
    }
}
