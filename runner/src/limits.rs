//! System limits a run of many participants meets (issue #15: 1,024 participants): open files
//! of the coordinator, processes of this user, `/dev/shm` space. Checked before anything is
//! spawned, so that a limit that is too low is one clear message (exit code 1), not an
//! iceoryx2 or spawn error halfway through setup. The soft open-files limit is raised to what
//! the run needs when the hard limit allows it.

use rustix::process::{Resource, Rlimit, getrlimit, setrlimit};

/// Open files the coordinator holds per participant at most: its stdin and stdout pipes
/// during the handshake, and its records connection's shared-memory segments (measured: 2,061
/// open at 1,024 participants, BENCHMARKS.md §7).
const FILES_PER_PARTICIPANT: u64 = 4;
/// Open files of the coordinator besides its participants'.
const FILES_BASE: u64 = 256;
/// `/dev/shm` bytes a participant's services, ports and node take (measured: 81 MiB for a
/// 1,024-node ring, ≈ 80 KiB each; with room for wider services).
const SHM_PER_PARTICIPANT: u64 = 256 << 10;
/// Where iceoryx2 puts its segments.
const SHM_DIR: &str = "/dev/shm";

/// A system limit below what the run needs.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LimitError {
    #[error(
        "{participants} participants need about {needed} open files in the coordinator, but the hard limit is {hard} (raise it, e.g. `ulimit -Hn {needed}` as root or in /etc/security/limits.conf)"
    )]
    OpenFiles {
        participants: usize,
        needed: u64,
        hard: u64,
    },
    #[error(
        "{participants} participants need {needed} processes of this user, but the limit is {limit} (`ulimit -u`)"
    )]
    Processes {
        participants: usize,
        needed: u64,
        limit: u64,
    },
    #[error(
        "{participants} participants need about {needed_mib} MiB in {SHM_DIR}, but only {free_mib} MiB are free (enlarge it: `mount -o remount,size=…` {SHM_DIR})"
    )]
    SharedMemory {
        participants: usize,
        needed_mib: u64,
        free_mib: u64,
    },
}

/// Checks (and where it can, raises) the limits a run of `participants` processes needs.
pub fn ensure(participants: usize) -> Result<(), LimitError> {
    let p = participants as u64;
    open_files(participants, FILES_BASE + FILES_PER_PARTICIPANT * p)?;
    let nproc = getrlimit(Resource::Nproc);
    if let Some(limit) = nproc.current
        && !rustix::process::getuid().is_root()
        && limit < p + 16
    {
        return Err(LimitError::Processes {
            participants,
            needed: p + 16,
            limit,
        });
    }
    if let Ok(vfs) = rustix::fs::statvfs(SHM_DIR) {
        let free = vfs.f_bavail * vfs.f_frsize;
        let needed = SHM_PER_PARTICIPANT * p;
        if free < needed {
            return Err(LimitError::SharedMemory {
                participants,
                needed_mib: needed >> 20,
                free_mib: free >> 20,
            });
        }
    }
    Ok(())
}

/// Raises the soft open-files limit to `needed` (up to the hard limit).
fn open_files(participants: usize, needed: u64) -> Result<(), LimitError> {
    let limit = getrlimit(Resource::Nofile);
    let soft = limit.current.unwrap_or(u64::MAX);
    if soft >= needed {
        return Ok(());
    }
    let hard = limit.maximum.unwrap_or(u64::MAX);
    if hard < needed {
        return Err(LimitError::OpenFiles {
            participants,
            needed,
            hard,
        });
    }
    let raised = Rlimit {
        current: Some(needed),
        maximum: limit.maximum,
    };
    setrlimit(Resource::Nofile, raised).map_err(|_| LimitError::OpenFiles {
        participants,
        needed,
        hard,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_runs_fit_and_a_too_large_one_is_refused_with_the_numbers() {
        assert_eq!(ensure(4), Ok(()));
        let hard = getrlimit(Resource::Nofile).maximum;
        if let Some(hard) = hard {
            let p = (hard / FILES_PER_PARTICIPANT + 1) as usize;
            match open_files(p, FILES_BASE + FILES_PER_PARTICIPANT * p as u64) {
                Err(e @ LimitError::OpenFiles { .. }) => {
                    let text = e.to_string();
                    assert!(text.contains("open files") && text.contains(&hard.to_string()));
                }
                other => panic!("{other:?}"),
            }
        }
    }
}
