//! Where a run's shared-memory files live: `/dev/shm/cosync-<uid>/<run id>/`, owner-only
//! (mode 0700), holding the barrier segment, iceoryx2's node and service files and the
//! coordinator's pid (`coordinator.pid`) and start time (`coordinator.start`); iceoryx2's data
//! segments are `/dev/shm/cosync_<run id>_*`. A run whose coordinator died is recognised by
//! those two files (a recycled pid has another start time; a zombie counts as dead) and is
//! removed by the next run, which says so on stderr. Segments are always unlinked before the
//! directory, and segments of this user's runs that have no directory any more and that no
//! live process uses are removed as orphans.

use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};

use cosync_runtime::transport::RunLocation;

pub struct RunDir {
    pub id: u64,
    pub secret: [u64; 2],
    pub dir: PathBuf,
    pub location: RunLocation,
}

/// The per-user base directory, created owner-only.
pub fn base_dir() -> std::io::Result<PathBuf> {
    let uid = rustix::process::getuid().as_raw();
    let shm =
        std::env::var_os("COSYNC_SHM_DIR").map_or_else(|| PathBuf::from("/dev/shm"), PathBuf::from);
    let base = shm.join(format!("cosync-{uid}"));
    match std::fs::DirBuilder::new().mode(0o700).create(&base) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(e) => return Err(e),
    }
    let meta = std::fs::symlink_metadata(&base)?;
    if !meta.is_dir() || meta.uid() != uid {
        return Err(std::io::Error::other(format!(
            "{} is not a directory owned by uid {uid}: refusing to use it",
            base.display()
        )));
    }
    if meta.mode() & 0o077 != 0 {
        std::fs::set_permissions(&base, std::fs::Permissions::from_mode(0o700))?;
    }
    Ok(base)
}

/// Creates `path` owner-only (0600, whatever the umask), like every file of a run.
fn write_private(path: &Path, text: &str) -> std::io::Result<()> {
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(path)?
        .write_all(text.as_bytes())
}

fn random_u64() -> u64 {
    let mut b = [0u8; 8];
    let _ = rustix::rand::getrandom(&mut b, rustix::rand::GetRandomFlags::empty());
    u64::from_le_bytes(b)
}

impl RunDir {
    /// What every participant of a run in this directory is told about it: the run's id and
    /// secret, its shared-memory location, the barrier at `barrier`, this process as the
    /// coordinator, and how often a waiting participant checks that it is alive.
    pub fn run_info(&self, barrier: &Path, wait_slice_s: f64) -> cosync_runtime::protocol::RunInfo {
        cosync_runtime::protocol::RunInfo {
            id: format!("{:016x}", self.id),
            secret: self.secret_hex(),
            location: self.location.clone(),
            barrier: barrier.display().to_string(),
            coordinator_pid: std::process::id(),
            wait_slice_s,
        }
    }

    pub fn create() -> std::io::Result<Self> {
        let base = base_dir()?;
        let id = random_u64();
        let dir = base.join(format!("{id:016x}"));
        // Built under a name that says who is creating it, then renamed: a run directory
        // always holds the coordinator's pid, and a coordinator killed before the rename
        // leaves `.<id>.creating-<pid>`, which the next run removes by that pid.
        let creating = base.join(format!(".{id:016x}.creating-{}", std::process::id()));
        std::fs::DirBuilder::new().mode(0o700).create(&creating)?;
        // The start time first: a reader that finds the pid file finds the start time too.
        if let Some(start) = start_time(std::process::id()) {
            write_private(&creating.join("coordinator.start"), &format!("{start}\n"))?;
        }
        write_private(
            &creating.join("coordinator.pid"),
            &format!("{}\n", std::process::id()),
        )?;
        std::fs::rename(&creating, &dir)?;
        Ok(Self {
            id,
            secret: [random_u64(), random_u64()],
            location: RunLocation {
                root: dir.display().to_string(),
                prefix: format!("cosync_{id:016x}_"),
            },
            dir,
        })
    }

    pub fn secret_hex(&self) -> String {
        format!("{:016x}{:016x}", self.secret[0], self.secret[1])
    }

    /// Removes every file of this run.
    pub fn remove(&self) {
        remove_run(&self.dir, self.id);
    }
}

/// Removes run `id`: its segments first, its directory last. The directory (with the
/// coordinator's pid in it) is what marks a run for the next coordinator's clean-up, so a
/// coordinator killed half-way through leaves the directory and the next run finishes the job;
/// the other order left segments that nobody would ever remove.
fn remove_run(dir: &Path, id: u64) {
    remove_segments(id);
    let _ = std::fs::remove_dir_all(dir);
}

/// Unlinks every `/dev/shm/cosync_<id>_*` of this user.
fn remove_segments(id: u64) {
    let prefix = format!("cosync_{id:016x}_");
    let uid = rustix::process::getuid().as_raw();
    if let Ok(entries) = std::fs::read_dir(shm_root()) {
        for e in entries.flatten() {
            if e.file_name().to_string_lossy().starts_with(&prefix)
                && std::fs::symlink_metadata(e.path()).is_ok_and(|m| m.uid() == uid)
            {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}

/// The run id of a segment name `cosync_<16 hex digits>_…`.
fn segment_run_id(name: &str) -> Option<u64> {
    let rest = name.strip_prefix("cosync_")?;
    let id = rest.get(..16)?;
    if rest.as_bytes().get(16) != Some(&b'_') || !id.bytes().all(|b| b.is_ascii_hexdigit()) {
        return None;
    }
    u64::from_str_radix(id, 16).ok()
}

/// How old an orphan segment must be before it is removed: a run creates its directory before
/// its first segment, but a run of another base directory (`COSYNC_SHM_DIR`) is only known
/// here by its processes, which map its segments from a few milliseconds after creating them.
const ORPHAN_AGE: std::time::Duration = std::time::Duration::from_secs(10);

/// Run ids whose segments some live process of this user has open or mapped (from
/// /proc/<pid>/maps and /proc/<pid>/fd).
fn runs_in_use(candidates: &std::collections::BTreeSet<u64>) -> std::collections::BTreeSet<u64> {
    let mut used = std::collections::BTreeSet::new();
    let uid = rustix::process::getuid().as_raw();
    let Ok(procs) = std::fs::read_dir("/proc") else {
        return used;
    };
    let mut note = |text: &str| {
        for (i, _) in text.match_indices("/dev/shm/cosync_") {
            if let Some(id) = segment_run_id(&text[i + "/dev/shm/".len()..])
                && candidates.contains(&id)
            {
                used.insert(id);
            }
        }
    };
    for p in procs.flatten() {
        if !p
            .file_name()
            .to_string_lossy()
            .bytes()
            .all(|b| b.is_ascii_digit())
            || !std::fs::metadata(p.path()).is_ok_and(|m| m.uid() == uid)
        {
            continue;
        }
        if let Ok(maps) = std::fs::read_to_string(p.path().join("maps")) {
            note(&maps);
        }
        if let Ok(fds) = std::fs::read_dir(p.path().join("fd")) {
            for fd in fds.flatten() {
                if let Ok(target) = std::fs::read_link(fd.path()) {
                    note(&target.to_string_lossy());
                }
            }
        }
    }
    used
}

/// Removes segments of this user's runs that have no run directory any more (left by a
/// coordinator killed while removing its run, or by a run of an older cosync that removed the
/// directory first), unless a live process still uses them or they are younger than
/// [`ORPHAN_AGE`]. `known` holds the ids of run directories present in this base. Returns a
/// line per run.
fn remove_orphan_segments(base: &Path, known: &std::collections::BTreeSet<u64>) -> Vec<String> {
    let uid = rustix::process::getuid().as_raw();
    let mut orphans: std::collections::BTreeMap<u64, usize> = std::collections::BTreeMap::new();
    let Ok(entries) = std::fs::read_dir(shm_root()) else {
        return Vec::new();
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(id) = segment_run_id(&name) else {
            continue;
        };
        if known.contains(&id) {
            continue;
        }
        let Ok(meta) = std::fs::symlink_metadata(e.path()) else {
            continue;
        };
        let old = meta
            .modified()
            .is_ok_and(|t| t.elapsed().is_ok_and(|d| d >= ORPHAN_AGE));
        if meta.is_file() && meta.uid() == uid && old {
            *orphans.entry(id).or_default() += 1;
        }
    }
    if orphans.is_empty() {
        return Vec::new();
    }
    let ids = orphans.keys().copied().collect();
    let used = runs_in_use(&ids);
    let mut removed = Vec::new();
    for (id, count) in orphans {
        if used.contains(&id) {
            continue;
        }
        // A run directory created meanwhile (a run of this base starting): leave it.
        if base.join(format!("{id:016x}")).exists() {
            continue;
        }
        remove_segments(id);
        removed.push(format!(
            "removed {count} orphan shared-memory segment(s) of dead run {id:016x} (no run directory, no process uses them)"
        ));
    }
    removed
}

fn shm_root() -> PathBuf {
    PathBuf::from("/dev/shm")
}

/// Field 22 of `/proc/<pid>/stat`: when the process started, in clock ticks since boot.
fn start_time(pid: u32) -> Option<u64> {
    crate::procfs::Stat::read(pid)?.start_time
}

/// Whether the coordinator `pid` that started at `start` (when known) is still running: a
/// zombie is dead, and a recycled pid belongs to another process.
fn coordinator_alive(pid: u32, start: Option<u64>) -> bool {
    let Some(stat) = crate::procfs::Stat::read(pid) else {
        return false;
    };
    if stat.is_dead() {
        return false;
    }
    match (start, stat.start_time) {
        (Some(want), Some(got)) => want == got,
        _ => true,
    }
}

/// `.<run id>.removing-<pid>`: a dead run claimed for removal by coordinator `pid`;
/// `.<run id>.creating-<pid>`: a run directory coordinator `pid` is still filling in.
fn claimed_name(name: &str) -> Option<(u64, u32)> {
    let rest = name.strip_prefix('.')?;
    let (id, pid) = rest
        .split_once(".removing-")
        .or_else(|| rest.split_once(".creating-"))?;
    if id.len() != 16 {
        return None;
    }
    Some((u64::from_str_radix(id, 16).ok()?, pid.parse().ok()?))
}

/// Removes the files of runs whose coordinator is no longer alive; returns a line per run.
pub fn remove_dead_runs() -> Vec<String> {
    let Ok(base) = base_dir() else {
        return Vec::new();
    };
    let mut removed = Vec::new();
    // Every run id with a directory here (live, dead or being removed): their segments are
    // dealt with through the directory, never as orphans.
    let mut known = std::collections::BTreeSet::new();
    let Ok(entries) = std::fs::read_dir(&base) else {
        return removed;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if let Some((id, remover)) = claimed_name(&name) {
            known.insert(id);
            // A run being created or removed by another coordinator, which died doing it.
            if !coordinator_alive(remover, None) {
                remove_run(&e.path(), id);
            }
            continue;
        }
        if name.len() != 16 {
            continue;
        }
        let Ok(id) = u64::from_str_radix(&name, 16) else {
            continue;
        };
        known.insert(id);
        let read = |file: &str| {
            std::fs::read_to_string(e.path().join(file))
                .ok()
                .and_then(|s| s.trim().parse::<u64>().ok())
        };
        let pid = read("coordinator.pid").and_then(|p| u32::try_from(p).ok());
        let dead = match pid {
            Some(pid) => !coordinator_alive(pid, read("coordinator.start")),
            // A run directory without a pid file is a coordinator that died while creating it,
            // or one still starting: only remove it when it is old.
            None => e
                .metadata()
                .and_then(|m| m.modified())
                .is_ok_and(|t| t.elapsed().is_ok_and(|d| d.as_secs() > 60)),
        };
        if !dead {
            continue;
        }
        // Claim the run first, so that of several runs starting at once exactly one removes
        // it (and says so).
        let claimed = base.join(format!(".{name}.removing-{}", std::process::id()));
        if std::fs::rename(e.path(), &claimed).is_err() {
            continue;
        }
        remove_run(&claimed, id);
        removed.push(format!(
            "removed the shared-memory files of dead run {name}{}",
            pid.map_or(String::new(), |p| format!(" (coordinator pid {p} is gone)"))
        ));
    }
    removed.extend(remove_orphan_segments(&base, &known));
    removed
}
