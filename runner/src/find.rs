//! Where participant executables are found, and what to say when one is not.
//!
//! **Built-in agents** (`plant-agent`, `exosystem-agent`, `edge-agent`): the executable of that
//! name in `COSYNC_BIN_DIR` (when set), else beside the coordinator's own executable; when
//! neither holds it, the coordinator starts *itself* as that agent (`coordinator __agent
//! plant`, argv[0] and process name `plant-agent`), which runs the same
//! `cosync_runtime::agent::main_builtin` the separate executables run. So `cargo run --bin
//! coordinator`, which builds only the coordinator, and a coordinator copied alone anywhere
//! both work (ARCHITECTURE.md, "Why these choices").
//!
//! **Custom `command`s**: a command with a `/` is a path (the topology already made a relative
//! one relative to its file's directory); a bare name is looked up in `COSYNC_BIN_DIR` (when
//! set), beside the coordinator, then on `PATH` (docs/topology.md).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use cosync_core::network::ParticipantKind;
use cosync_core::topology::CustomAgent;

/// The hidden subcommand that makes the coordinator run as a built-in agent.
pub const AGENT_SUBCOMMAND: &str = "__agent";

/// How this process starts itself as a built-in agent when its own executable is not the
/// coordinator: an embedding whose executable is an interpreter (the Python package, where
/// `/proc/self/exe` is `python`) names the program and the arguments before the agent's kind
/// (`plant`, `exosystem`, `edge`). Set once, before the first run.
static SELF_AS_AGENT: OnceLock<(PathBuf, Vec<String>)> = OnceLock::new();

/// Makes built-in participants without a separate executable start as `program args… KIND`
/// (the process must then run `cosync_runtime::agent::main_builtin` for KIND). The first
/// call wins.
pub fn set_self_as_agent(program: PathBuf, args: Vec<String>) {
    let _ = SELF_AS_AGENT.set((program, args));
}

/// The built-in agent kinds, as the hidden subcommand names them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AgentKind {
    Plant,
    Exosystem,
    Edge,
    Block,
}

impl AgentKind {
    fn of(kind: ParticipantKind) -> Self {
        match kind {
            ParticipantKind::Plant => Self::Plant,
            ParticipantKind::Exosystem => Self::Exosystem,
            ParticipantKind::Edge => Self::Edge,
            ParticipantKind::Block => Self::Block,
        }
    }

    /// The participant kind this agent runs.
    pub fn participant(self) -> ParticipantKind {
        match self {
            Self::Plant => ParticipantKind::Plant,
            Self::Exosystem => ParticipantKind::Exosystem,
            Self::Edge => ParticipantKind::Edge,
            Self::Block => ParticipantKind::Block,
        }
    }

    /// The separate executable's file name (15 characters at most: it is also the process
    /// name, which Linux cuts at 15).
    pub fn program(self) -> &'static str {
        match self {
            Self::Plant => "plant-agent",
            Self::Exosystem => "exosystem-agent",
            Self::Edge => "edge-agent",
            Self::Block => "block-agent",
        }
    }

    fn word(self) -> &'static str {
        match self {
            Self::Plant => "plant",
            Self::Exosystem => "exosystem",
            Self::Edge => "edge",
            Self::Block => "block",
        }
    }
}

/// How to start one participant process.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Program {
    /// What to execute.
    pub path: PathBuf,
    /// argv[0], when it is not `path` (the coordinator started as a built-in agent).
    pub arg0: Option<String>,
    /// Arguments before the participant's own.
    pub args: Vec<String>,
    /// For messages: the executable, as a user knows it.
    pub shown: String,
}

/// Where executables are looked for: read once from the environment.
#[derive(Clone, Debug)]
pub struct Lookup {
    /// `COSYNC_BIN_DIR`, when set.
    pub env_dir: Option<PathBuf>,
    /// The coordinator's own executable.
    pub exe: PathBuf,
    /// The directory that holds it.
    pub exe_dir: PathBuf,
    /// `PATH`, when set.
    pub path: Option<std::ffi::OsString>,
    /// Separate agent executables already asked for their build id: current or not.
    pub probed: std::sync::Arc<std::sync::Mutex<std::collections::HashMap<PathBuf, bool>>>,
}

impl Lookup {
    pub fn from_env() -> Self {
        let exe = std::env::current_exe().unwrap_or_else(|_| PathBuf::from("coordinator"));
        Self {
            env_dir: std::env::var_os("COSYNC_BIN_DIR")
                .filter(|d| !d.is_empty())
                .map(PathBuf::from),
            exe_dir: exe
                .parent()
                .map_or_else(|| PathBuf::from("."), Path::to_path_buf),
            exe,
            path: std::env::var_os("PATH"),
            probed: Default::default(),
        }
    }

    /// The directories a bare name is looked up in before `PATH`, in order.
    fn own_dirs(&self) -> Vec<&Path> {
        self.env_dir
            .iter()
            .map(PathBuf::as_path)
            .chain([self.exe_dir.as_path()])
            .collect()
    }

    /// Whether the separate agent executable `path` was built from this coordinator's sources
    /// (`--build-id` prints [`cosync_runtime::BUILD_ID`]). A stale one, left from an older build, is
    /// skipped with a warning: it would run other model or protocol code than this coordinator.
    /// Asked once per executable and run.
    fn is_current(&self, path: &Path) -> bool {
        let mut probed = self.probed.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(&current) = probed.get(path) {
            return current;
        }
        let id = build_id_of(path);
        let current = id.as_deref() == Some(cosync_runtime::BUILD_ID);
        if !current {
            tracing::warn!(
                "ignoring {}: built from other sources than this coordinator (build id {}, this \
                 coordinator's {}); the coordinator runs that agent itself. Rebuild it with \
                 `cargo build --release` (or the profile you use), or remove it",
                path.display(),
                id.as_deref().unwrap_or("none"),
                cosync_runtime::BUILD_ID
            );
        }
        probed.insert(path.to_path_buf(), current);
        current
    }

    /// How to start the built-in agent for `kind`: its separate executable when one is in
    /// `COSYNC_BIN_DIR` or beside the coordinator, else the coordinator itself.
    pub fn builtin(&self, kind: ParticipantKind) -> Program {
        let kind = AgentKind::of(kind);
        let program = kind.program();
        if let Some(found) = self
            .own_dirs()
            .into_iter()
            .map(|d| d.join(program))
            .find(|p| is_executable(p) && self.is_current(p))
        {
            return Program {
                shown: found.display().to_string(),
                path: found,
                arg0: None,
                args: Vec::new(),
            };
        }
        let searched = || {
            self.own_dirs()
                .iter()
                .map(|d| d.display().to_string())
                .collect::<Vec<_>>()
                .join(" or ")
        };
        if let Some((launcher, before)) = SELF_AS_AGENT.get() {
            let mut args = before.clone();
            args.push(kind.word().to_string());
            return Program {
                shown: format!(
                    "{} {} (no {program} in {})",
                    launcher.display(),
                    args.join(" "),
                    searched()
                ),
                path: launcher.clone(),
                arg0: None,
                args,
            };
        }
        // /proc/self/exe is this very executable even if its file was replaced since (a
        // rebuild during the run); the coordinator's own path is what messages show.
        let me = Path::new("/proc/self/exe");
        Program {
            path: if me.exists() {
                me.to_path_buf()
            } else {
                self.exe.clone()
            },
            arg0: Some(program.to_string()),
            args: vec![AGENT_SUBCOMMAND.to_string(), kind.word().to_string()],
            shown: format!(
                "{} {AGENT_SUBCOMMAND} {} (no {program} in {})",
                self.exe.display(),
                kind.word(),
                searched()
            ),
        }
    }

    /// The executable of a custom agent's `command`, or the message saying where it was
    /// looked for and how to fix it (bad input: nothing has run).
    pub fn custom(&self, agent: &CustomAgent) -> Result<PathBuf, CommandError> {
        let field = if agent.field.is_empty() {
            "command"
        } else {
            agent.field.as_str()
        };
        self.resolve(&agent.command).map_err(|why| CommandError {
            location: agent.location.to_string(),
            field: field.to_string(),
            why: Box::new(why),
        })
    }

    /// The executable `command` names (a path, or a bare name looked up as [`Lookup`] says),
    /// or what is wrong with it: where it was looked for and how to fix it.
    pub fn resolve(&self, command: &str) -> Result<PathBuf, Unresolved> {
        if command.contains('/') {
            let path = PathBuf::from(command);
            if is_executable(&path) {
                return Ok(path);
            }
            let name = path
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            let command = command.to_string();
            let why = if path.is_file() {
                Unresolved::NotExecutable { command }
            } else if path.exists() {
                Unresolved::NotAFile { command }
            } else {
                let build = path
                    .parent()
                    .and_then(|dir| cargo_build(dir, &name))
                    .map(|c| format!("`{c}` builds it there; "))
                    .unwrap_or_default();
                Unresolved::Missing {
                    command,
                    build,
                    name,
                    exe_dir: self.exe_dir.clone(),
                }
            };
            return Err(why);
        }
        let mut dirs: Vec<PathBuf> = self.own_dirs().into_iter().map(Path::to_path_buf).collect();
        if let Some(p) = &self.path {
            dirs.extend(std::env::split_paths(p));
        }
        let mut not_executable = None;
        for dir in &dirs {
            let candidate = dir.join(command);
            if is_executable(&candidate) {
                return Ok(candidate);
            }
            if candidate.is_file() && not_executable.is_none() {
                not_executable = Some(candidate);
            }
        }
        if let Some(found) = not_executable {
            return Err(Unresolved::FoundNotExecutable {
                command: command.to_string(),
                found,
            });
        }
        let env = match &self.env_dir {
            Some(d) => format!("COSYNC_BIN_DIR ({})", d.display()),
            None => "COSYNC_BIN_DIR (not set)".to_string(),
        };
        let path = self.path.as_ref().map_or_else(
            || "not set".to_string(),
            |p| p.to_string_lossy().into_owned(),
        );
        let build = match cargo_build(&self.exe_dir, command) {
            Some(c) => format!(
                "if it is a binary of this coordinator's cargo workspace, `{c}` builds it beside the coordinator"
            ),
            None => format!(
                "if it is a cargo binary, `cargo install --path <its crate>` installs it beside the coordinator ({})",
                self.exe_dir.display()
            ),
        };
        Err(Unresolved::NotFound {
            command: command.to_string(),
            env,
            path,
            build,
            exe_dir: self.exe_dir.clone(),
        })
    }
}

/// A custom agent's `command` that cannot be run (bad input: nothing has run), located at
/// the topology's field: `net.toml:14:39: node[2].plant.command: …`.
#[derive(Debug, thiserror::Error)]
#[error("{location}: {field}: {why}")]
pub struct CommandError {
    pub location: String,
    pub field: String,
    pub why: Box<Unresolved>,
}

/// Why a command was not resolved to an executable, with where it was looked for and the fix.
#[derive(Debug, thiserror::Error)]
pub enum Unresolved {
    #[error(
        "{command} is not an executable file (it has no execute permission: `chmod +x {command}`)"
    )]
    NotExecutable { command: String },
    #[error("{command} is not a file (expected the path of an executable file)")]
    NotAFile { command: String },
    /// `build` is the cargo command that builds it there, with `; ` after it, or empty.
    #[error(
        "{command} does not exist (a relative path is taken from the topology file's directory). To fix: {build}or write its path, or the bare name `{name}` to have it looked up in COSYNC_BIN_DIR, beside the coordinator ({}) and on PATH",
        exe_dir.display()
    )]
    Missing {
        command: String,
        build: String,
        name: String,
        exe_dir: PathBuf,
    },
    #[error(
        "`{command}` was found as {}, which is not an executable file (it has no execute permission: `chmod +x {}`)",
        found.display(),
        found.display()
    )]
    FoundNotExecutable { command: String, found: PathBuf },
    /// A bare name found nowhere: `env` and `path` say what COSYNC_BIN_DIR and PATH were.
    #[error(
        "`{command}` was not found: looked in {env}, beside the coordinator ({}) and on PATH ({path}). To fix: {build}; or set COSYNC_BIN_DIR to the directory that holds it; or write its path as `command` (relative to the topology file)",
        exe_dir.display()
    )]
    NotFound {
        command: String,
        env: String,
        path: String,
        build: String,
        exe_dir: PathBuf,
    },
}

/// `cargo build [--release] --workspace --bin NAME` when `dir` is a cargo target directory's
/// profile directory (`<target>/debug`, `<target>/release`, which hold cargo's `.fingerprint`).
fn cargo_build(dir: &Path, name: &str) -> Option<String> {
    let profile = dir.file_name()?.to_str()?;
    if !dir.join(".fingerprint").is_dir() || name.is_empty() {
        return None;
    }
    // FMU plants' executable exists only with the root package's feature `fmi` (docs/fmi.md).
    let features = if name == cosync_core::topology::FMU_AGENT {
        " --features fmi"
    } else {
        ""
    };
    match profile {
        "debug" => Some(format!("cargo build --workspace{features} --bin {name}")),
        "release" => Some(format!(
            "cargo build --release --workspace{features} --bin {name}"
        )),
        _ => None,
    }
}

/// A regular file (after symlinks) with an execute bit.
fn is_executable(path: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt;
    std::fs::metadata(path).is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
}

/// What `path --build-id` prints (first line), if it answers within 5 s with exit code 0.
fn build_id_of(path: &Path) -> Option<String> {
    use std::io::Read;
    let mut child = std::process::Command::new(path)
        .arg("--build-id")
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .ok()?;
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(5);
    let status = loop {
        match child.try_wait() {
            Ok(Some(status)) => break Some(status),
            Ok(None) if std::time::Instant::now() < deadline => {
                std::thread::sleep(std::time::Duration::from_millis(5));
            }
            _ => {
                let _ = child.kill();
                let _ = child.wait();
                break None;
            }
        }
    };
    let mut out = String::new();
    child.stdout.take()?.read_to_string(&mut out).ok()?;
    status
        .filter(std::process::ExitStatus::success)
        .and_then(|_| out.lines().next().map(|l| l.trim().to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lookup(exe_dir: &Path, env_dir: Option<&Path>) -> Lookup {
        Lookup {
            env_dir: env_dir.map(Path::to_path_buf),
            exe: exe_dir.join("coordinator"),
            exe_dir: exe_dir.to_path_buf(),
            path: Some(std::ffi::OsString::from("/nonexistent-cosync-path")),
            probed: Default::default(),
        }
    }

    /// A fake agent executable that answers `--build-id` as one of this build would.
    fn executable(path: &Path) {
        script(path, cosync_runtime::BUILD_ID);
    }

    fn script(path: &Path, build_id: &str) {
        use std::os::unix::fs::PermissionsExt;
        std::fs::write(path, format!("#!/bin/sh\necho {build_id}\n")).unwrap();
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o755)).unwrap();
    }

    fn agent(command: &str) -> CustomAgent {
        CustomAgent {
            command: command.into(),
            args: Vec::new(),
            working_dir: None,
            params: serde_json::Value::Null,
            feedthrough: false,
            x0: None,
            sigma: None,
            location: cosync_core::topology::Location {
                file: "t.toml".into(),
                line: 3,
                column: 9,
            },
            field: "node[1].plant.command".into(),
            outputs: 1,
        }
    }

    #[test]
    fn builtin_agents_prefer_cosync_bin_dir_then_beside_then_the_coordinator_itself() {
        let beside = tempfile::tempdir().unwrap();
        let env = tempfile::tempdir().unwrap();
        let l = lookup(beside.path(), Some(env.path()));
        let me = l.builtin(ParticipantKind::Edge);
        assert_eq!(me.arg0.as_deref(), Some("edge-agent"));
        assert_eq!(me.args, ["__agent", "edge"]);
        assert!(me.shown.contains("no edge-agent in"), "{}", me.shown);
        executable(&beside.path().join("edge-agent"));
        assert_eq!(
            l.builtin(ParticipantKind::Edge).path,
            beside.path().join("edge-agent")
        );
        executable(&env.path().join("edge-agent"));
        let p = l.builtin(ParticipantKind::Edge);
        assert_eq!((p.path, p.arg0), (env.path().join("edge-agent"), None));
        // The other kinds are still the coordinator itself.
        assert_eq!(l.builtin(ParticipantKind::Plant).args, ["__agent", "plant"]);
    }

    #[test]
    fn a_bare_command_is_looked_up_in_cosync_bin_dir_beside_the_coordinator_and_on_path() {
        let beside = tempfile::tempdir().unwrap();
        let env = tempfile::tempdir().unwrap();
        let on_path = tempfile::tempdir().unwrap();
        let mut l = lookup(beside.path(), Some(env.path()));
        l.path = Some(on_path.path().as_os_str().to_owned());
        let err = l.custom(&agent("my-plant")).unwrap_err().to_string();
        assert!(
            err.starts_with("t.toml:3:9: node[1].plant.command: `my-plant` was not found"),
            "{err}"
        );
        for dir in [env.path(), beside.path(), on_path.path()] {
            assert!(err.contains(&dir.display().to_string()), "{err}");
        }
        executable(&on_path.path().join("my-plant"));
        assert_eq!(
            l.custom(&agent("my-plant")).unwrap(),
            on_path.path().join("my-plant")
        );
        executable(&beside.path().join("my-plant"));
        assert_eq!(
            l.custom(&agent("my-plant")).unwrap(),
            beside.path().join("my-plant")
        );
        executable(&env.path().join("my-plant"));
        assert_eq!(
            l.custom(&agent("my-plant")).unwrap(),
            env.path().join("my-plant")
        );
    }

    #[test]
    fn a_missing_agent_in_a_cargo_target_directory_names_the_cargo_command() {
        let target = tempfile::tempdir().unwrap();
        let release = target.path().join("release");
        std::fs::create_dir_all(release.join(".fingerprint")).unwrap();
        std::fs::create_dir_all(target.path().join("debug/.fingerprint")).unwrap();
        let l = lookup(&release, None);
        let err = l.custom(&agent("my-plant")).unwrap_err().to_string();
        assert!(err.contains("COSYNC_BIN_DIR (not set)"), "{err}");
        assert!(
            err.contains("`cargo build --release --workspace --bin my-plant`"),
            "{err}"
        );
        let path = target.path().join("debug/my-plant");
        let err = l
            .custom(&agent(&path.display().to_string()))
            .unwrap_err()
            .to_string();
        assert!(err.contains("does not exist"), "{err}");
        assert!(
            err.contains("`cargo build --workspace --bin my-plant` builds it there"),
            "{err}"
        );
        // A file without an execute bit is named as such.
        std::fs::write(release.join("my-plant"), "").unwrap();
        let err = l.custom(&agent("my-plant")).unwrap_err().to_string();
        assert!(err.contains("is not an executable file"), "{err}");
    }

    #[test]
    fn a_stale_agent_executable_is_skipped_for_the_coordinator_itself() {
        let beside = tempfile::tempdir().unwrap();
        let env = tempfile::tempdir().unwrap();
        let l = lookup(beside.path(), Some(env.path()));
        script(&env.path().join("plant-agent"), "0123456789abcdef");
        let p = l.builtin(ParticipantKind::Plant);
        assert_eq!(p.args, ["__agent", "plant"], "{p:?}");
        // A current one beside the coordinator is taken over the stale one in COSYNC_BIN_DIR.
        executable(&beside.path().join("plant-agent"));
        let l = lookup(beside.path(), Some(env.path()));
        assert_eq!(
            l.builtin(ParticipantKind::Plant).path,
            beside.path().join("plant-agent")
        );
        // One that does not answer (an old build reads its configuration from stdin instead).
        let l = lookup(beside.path(), None);
        script(&beside.path().join("edge-agent"), "");
        assert_eq!(l.builtin(ParticipantKind::Edge).args, ["__agent", "edge"]);
    }
}
