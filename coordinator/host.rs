//! The arguments of `coordinator host` and of the hidden `__relay`, handed to
//! [`cosync_multihost::host::main`] and [`cosync_multihost::relay::main`] as their options.

use std::path::PathBuf;

use cosync_multihost::host::HostOptions;
use cosync_multihost::relay::RelayOptions;

#[derive(clap::Args, Debug)]
pub struct HostArgs {
    /// Write a new key to FILE (owner-only) and exit; copy it to the coordinator's machine.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["listen", "status"])]
    pub gen_key: Option<PathBuf>,
    /// Show what the daemon of this --name and --log-dir is doing (its sessions, their
    /// participants and state, the traffic it ignored) and exit.
    #[arg(long, conflicts_with_all = ["listen"])]
    pub status: bool,
    /// The Zenoh endpoint to listen on, such as tcp/10.0.0.2:7447.
    #[arg(long, value_name = "ENDPOINT", required_unless_present_any = ["gen_key", "status"])]
    pub listen: Option<String>,
    /// The host's key file (the coordinator's topology names the same key).
    #[arg(long, value_name = "FILE", required_unless_present_any = ["gen_key", "status"])]
    pub key_file: Option<PathBuf>,
    /// The name the topology gives this host (`[hosts]`).
    #[arg(long, default_value = "b")]
    pub name: String,
    /// A custom agent command this host may run (exact path); repeatable. Built-in agents
    /// always may.
    #[arg(long = "allow", value_name = "COMMAND")]
    pub allow: Vec<String>,
    /// Where the participants' stderr logs and the daemon's status file go (made owner-only).
    #[arg(long, value_name = "DIR", default_value = "/tmp/cosync-host-logs")]
    pub log_dir: PathBuf,
    /// How many runs (relay sessions) the host takes at once; more are refused.
    #[arg(long, value_name = "N", default_value_t = 8, value_parser = clap::value_parser!(u16).range(1..=256))]
    pub max_sessions: u16,
}

impl From<HostArgs> for HostOptions {
    fn from(a: HostArgs) -> Self {
        Self {
            gen_key: a.gen_key,
            status: a.status,
            listen: a.listen,
            key_file: a.key_file,
            name: a.name,
            allow: a.allow,
            log_dir: a.log_dir,
            max_sessions: a.max_sessions,
        }
    }
}

#[derive(clap::Args, Debug)]
pub struct RelayArgs {
    /// The host's name in the topology.
    #[arg(long)]
    pub host: String,
    /// The host daemon's Zenoh endpoint.
    #[arg(long)]
    pub connect: String,
    #[arg(long)]
    pub key_file: PathBuf,
    /// Where to write the relay's counters (JSON) at the end.
    #[arg(long)]
    pub counters: PathBuf,
    /// Run indices of the participants placed on the host, comma-separated, ascending; one
    /// configuration line for each arrives on stdin.
    #[arg(long)]
    pub members: String,
    /// Those of them whose outputs are read on other hosts.
    #[arg(long, default_value = "")]
    pub forward: String,
}

impl From<RelayArgs> for RelayOptions {
    fn from(a: RelayArgs) -> Self {
        Self {
            host: a.host,
            connect: a.connect,
            key_file: a.key_file,
            counters: a.counters,
            members: a.members,
            forward: a.forward,
        }
    }
}
