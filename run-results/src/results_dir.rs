//! The output directory of a run: checked before anything runs, locked for the run, and
//! cleared of an earlier run's results, so that the files in it are always those of one run
//! and never claim more than that run did.
//!
//! - **Lock**: `DIR/.lock` holds an exclusive `flock` for the whole run and the coordinator's
//!   pid; a second run into the same directory is refused at once (exit code 2) with that pid.
//!   The kernel drops the lock when its holder dies, so a killed run never blocks the next.
//! - **An earlier run's files** (`summary.json`, `trajectory.csv`, `lyapunov.csv`,
//!   `steps.csv`, `logs/*.stderr`, `plots/*.png`, `plots/*.svg`) are moved to `DIR/previous/` (replacing
//!   the results an even earlier run left there); any other file is left where it is.

use std::fs::{File, OpenOptions};
use std::io::{Read, Write};
use std::os::unix::fs::{MetadataExt, OpenOptionsExt};
use std::path::{Path, PathBuf};
use std::time::Duration;

use crate::output::{sync_dir, temp_path};

/// Result files a run writes at the top of its directory.
const FILES: [&str; 4] = [
    "summary.json",
    "trajectory.csv",
    "lyapunov.csv",
    "steps.csv",
];
/// Subdirectories a run (or `coordinator plot`) writes, with the extensions of their files.
const SUBDIRS: [(&str, &[&str]); 2] = [("logs", &["stderr"]), ("plots", &["png", "svg"])];
/// Where an earlier run's results go.
pub const PREVIOUS: &str = "previous";
/// The lock file.
pub const LOCK: &str = ".lock";

/// What is wrong with `out` as an output directory, before anything is created: it must not
/// be a file (or a link to one). Its spelling is checked by
/// [`cosync_core::topology::output_dir_problem`].
pub fn check_existing(out: &Path) -> Option<NotADirectory> {
    match std::fs::metadata(out) {
        Ok(m) if !m.is_dir() => Some(NotADirectory {
            out: out.to_path_buf(),
        }),
        _ => None,
    }
}

/// An output directory that is a file.
#[derive(Debug, PartialEq, thiserror::Error)]
#[error("{} is a file, not a directory (expected a directory for the results, or a path that does not exist yet)", out.display())]
pub struct NotADirectory {
    pub out: PathBuf,
}

/// Why the output directory cannot be taken for this run (exit code 2: nothing was run, and
/// nothing of this run is left in it).
#[derive(Debug, thiserror::Error)]
pub enum DirError {
    #[error("cannot create the output directory {}: {source}", dir.display())]
    Create {
        dir: PathBuf,
        source: std::io::Error,
    },
    /// Another run holds the lock; `holder` names it (`coordinator pid 31337`).
    #[error("{}: another run is writing its results there ({holder}); wait for it to end, or give this run another directory with --out", dir.display())]
    Taken { dir: PathBuf, holder: String },
    /// `previous` exists and is not a directory.
    #[error("moving the previous run's results aside: {} is in the way: it is not a directory (expected a directory where the previous run's results are kept; move it away)", previous.display())]
    PreviousInTheWay { previous: PathBuf },
    /// An I/O error on `path` while locking the directory.
    #[error("{}: {source}", path.display())]
    Lock {
        path: PathBuf,
        source: std::io::Error,
    },
    /// An I/O error on `path` while moving the earlier run's results aside.
    #[error("moving the previous run's results aside: {}: {source}", path.display())]
    MoveAside {
        path: PathBuf,
        source: std::io::Error,
    },
    /// The first `summary.json` (`"status": "running"`) could not be written.
    #[error("cannot write {}: {source}", path.display())]
    Summary {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// The locked output directory of a running run.
pub struct ResultsDir {
    dir: PathBuf,
    lock: Option<File>,
    /// Whether this run created the directory.
    created: bool,
    /// The renames of [`ResultsDir::move_aside`], for [`ResultsDir::abandon`].
    moved: Vec<(PathBuf, PathBuf)>,
}

impl ResultsDir {
    /// Creates `dir` if needed and takes its lock; refuses (the message to print, exit
    /// code 2) when another run holds it.
    pub fn lock(dir: &Path) -> Result<Self, DirError> {
        let created = !dir.exists();
        std::fs::create_dir_all(dir).map_err(|source| DirError::Create {
            dir: dir.to_path_buf(),
            source,
        })?;
        let path = dir.join(LOCK);
        let io = |source: std::io::Error| DirError::Lock {
            path: path.clone(),
            source,
        };
        let file = loop {
            let file = OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .mode(0o600)
                .open(&path)
                .map_err(io)?;
            // Owner-only, so that no other user can open it and hold the lock; a lock file
            // of an older release (0644) is narrowed, one of another user replaced.
            let meta = file.metadata().map_err(io)?;
            if meta.uid() != rustix::process::getuid().as_raw() {
                std::fs::remove_file(&path).map_err(io)?;
                continue;
            }
            if meta.mode() & 0o077 != 0 {
                rustix::fs::fchmod(&file, rustix::fs::Mode::from_raw_mode(0o600))
                    .map_err(|e| io(e.into()))?;
            }
            match rustix::fs::flock(&file, rustix::fs::FlockOperation::NonBlockingLockExclusive) {
                Ok(()) => {}
                Err(rustix::io::Errno::WOULDBLOCK) => {
                    return Err(DirError::Taken {
                        dir: dir.to_path_buf(),
                        holder: holder(file),
                    });
                }
                Err(e) => return Err(io(e.into())),
            }
            // The previous holder may have removed the file between our open and our lock:
            // then the lock is on a file nobody else will find. Lock the file at the path.
            let held = file.metadata().map_err(io)?;
            match std::fs::metadata(&path) {
                Ok(now) if now.dev() == held.dev() && now.ino() == held.ino() => break file,
                _ => continue,
            }
        };
        let mut f = &file;
        f.set_len(0)
            .and_then(|()| writeln!(f, "{}", std::process::id()))
            .map_err(io)?;
        Ok(Self {
            dir: dir.to_path_buf(),
            lock: Some(file),
            created,
            moved: Vec::new(),
        })
    }

    /// Moves an earlier run's results into `previous/` (and removes a summary left half
    /// written); returns what was moved, relative to the directory, for the note on stderr.
    pub fn move_aside(&mut self) -> Result<Vec<PathBuf>, DirError> {
        let io = |p: &Path, source: std::io::Error| DirError::MoveAside {
            path: p.to_path_buf(),
            source,
        };
        let tmp = temp_path(&self.dir.join("summary.json"));
        match std::fs::remove_file(&tmp) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(io(&tmp, e)),
            _ => {}
        }
        let found = known_files(&self.dir);
        if found.is_empty() {
            return Ok(Vec::new());
        }
        let previous = self.dir.join(PREVIOUS);
        if std::fs::symlink_metadata(&previous).is_ok_and(|m| !m.is_dir()) {
            return Err(DirError::PreviousInTheWay { previous });
        }
        // The results of the run before the previous one go.
        for old in known_files(&previous) {
            let p = previous.join(&old);
            std::fs::remove_file(&p).map_err(|e| io(&p, e))?;
        }
        for (sub, _) in SUBDIRS {
            // Fails (and the directory stays) when it holds anything else.
            let _ = std::fs::remove_dir(previous.join(sub));
        }
        for name in &found {
            let to = previous.join(name);
            if let Some(parent) = to.parent() {
                std::fs::create_dir_all(parent).map_err(|e| io(parent, e))?;
            }
            let from = self.dir.join(name);
            std::fs::rename(&from, &to).map_err(|e| io(&from, e))?;
            self.moved.push((from, to));
        }
        for (sub, _) in SUBDIRS {
            let _ = std::fs::remove_dir(self.dir.join(sub));
        }
        sync_dir(&previous).map_err(|e| io(&previous, e))?;
        sync_dir(&self.dir).map_err(|e| io(&self.dir, e))?;
        Ok(found.into_iter().map(PathBuf::from).collect())
    }

    /// Nothing was run after all (bad input found late, exit code 2): puts back what
    /// [`ResultsDir::move_aside`] moved, removes what this run wrote and the directory if this
    /// run created it, so that bad input leaves no trace.
    pub fn abandon(mut self) {
        for name in FILES {
            let _ = std::fs::remove_file(self.dir.join(name));
        }
        let _ = std::fs::remove_file(temp_path(&self.dir.join("summary.json")));
        let _ = std::fs::remove_dir(self.dir.join("logs"));
        for (from, to) in self.moved.drain(..).rev() {
            if let Some(parent) = from.parent() {
                let _ = std::fs::create_dir_all(parent);
            }
            let _ = std::fs::rename(&to, &from);
        }
        let previous = self.dir.join(PREVIOUS);
        for (sub, _) in SUBDIRS {
            let _ = std::fs::remove_dir(previous.join(sub));
        }
        let _ = std::fs::remove_dir(&previous);
        self.unlock();
        if self.created {
            let _ = std::fs::remove_dir(&self.dir);
        }
    }

    /// Removes the lock file (while still holding the lock) and drops the lock.
    pub fn unlock(&mut self) {
        if let Some(file) = self.lock.take() {
            let _ = std::fs::remove_file(self.dir.join(LOCK));
            drop(file);
        }
    }
}

impl Drop for ResultsDir {
    fn drop(&mut self) {
        self.unlock();
    }
}

/// Who holds the lock, from the pid in the lock file. The holder writes its pid right after
/// taking the lock, so an empty file means it is about to: wait a little for it.
fn holder(mut file: File) -> String {
    for _ in 0..100 {
        let mut text = String::new();
        let _ = file.read_to_string(&mut text);
        if let Ok(pid) = text.trim().parse::<u32>() {
            return format!("coordinator pid {pid}");
        }
        std::thread::sleep(Duration::from_millis(10));
        use std::io::Seek;
        let _ = file.rewind();
    }
    "a coordinator whose pid it has not written yet".to_string()
}

/// The result files of a run found in `dir`, as paths relative to it.
fn known_files(dir: &Path) -> Vec<String> {
    let mut found: Vec<String> = FILES
        .iter()
        .filter(|f| {
            std::fs::symlink_metadata(dir.join(f)).is_ok_and(|m| m.is_file() || m.is_symlink())
        })
        .map(|f| f.to_string())
        .collect();
    for (sub, exts) in SUBDIRS {
        let Ok(entries) = std::fs::read_dir(dir.join(sub)) else {
            continue;
        };
        let mut names: Vec<String> = entries
            .flatten()
            .filter(|e| e.file_type().is_ok_and(|t| t.is_file()))
            .filter_map(|e| e.file_name().into_string().ok())
            .filter(|n| {
                Path::new(n)
                    .extension()
                    .is_some_and(|x| exts.iter().any(|e| x == *e))
            })
            .map(|n| format!("{sub}/{n}"))
            .collect();
        names.sort();
        found.extend(names);
    }
    found
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_is_not_an_output_directory() {
        let d = tempfile::tempdir().unwrap();
        let f = d.path().join("f");
        std::fs::write(&f, "x").unwrap();
        assert!(
            check_existing(&f)
                .unwrap()
                .to_string()
                .contains("is a file")
        );
        assert!(check_existing(d.path()).is_none());
        assert!(check_existing(&d.path().join("new")).is_none());
    }

    #[test]
    fn the_lock_is_exclusive_and_names_the_holder() {
        let d = tempfile::tempdir().unwrap();
        let out = d.path().join("out");
        let mut first = ResultsDir::lock(&out).unwrap();
        let text = std::fs::read_to_string(out.join(LOCK)).unwrap();
        assert_eq!(text.trim(), std::process::id().to_string());
        // flock locks belong to the open file: a second open in this process conflicts too.
        let err = ResultsDir::lock(&out).err().expect("refused");
        assert!(matches!(err, DirError::Taken { .. }), "{err}");
        let err = err.to_string();
        assert!(
            err.contains(&format!("coordinator pid {}", std::process::id())),
            "{err}"
        );
        first.unlock();
        assert!(!out.join(LOCK).exists());
        let again = ResultsDir::lock(&out).expect("free again");
        drop(again);
    }

    #[test]
    fn the_lock_file_is_owner_only_also_when_an_older_one_was_not() {
        use std::os::unix::fs::PermissionsExt;
        let d = tempfile::tempdir().unwrap();
        let out = d.path().join("out");
        std::fs::create_dir(&out).unwrap();
        // A lock file a killed run of an older release left at 0644.
        std::fs::write(out.join(LOCK), "1\n").unwrap();
        std::fs::set_permissions(out.join(LOCK), std::fs::Permissions::from_mode(0o644)).unwrap();
        let held = ResultsDir::lock(&out).unwrap();
        let mode = std::fs::metadata(out.join(LOCK)).unwrap().mode() & 0o777;
        assert_eq!(mode, 0o600);
        drop(held);
        let fresh = d.path().join("fresh");
        let held = ResultsDir::lock(&fresh).unwrap();
        let mode = std::fs::metadata(fresh.join(LOCK)).unwrap().mode() & 0o777;
        assert_eq!(mode, 0o600);
        drop(held);
    }

    #[test]
    fn earlier_results_move_aside_and_other_files_stay() {
        let d = tempfile::tempdir().unwrap();
        let out = d.path();
        for f in ["summary.json", "trajectory.csv", "notes.txt"] {
            std::fs::write(out.join(f), f).unwrap();
        }
        std::fs::create_dir_all(out.join("logs")).unwrap();
        std::fs::write(out.join("logs/node1.stderr"), "boom").unwrap();
        std::fs::write(out.join("logs/mine.txt"), "mine").unwrap();
        std::fs::write(out.join(".summary.json.tmp"), "{\"stat").unwrap();
        // What an even earlier run left in previous/ goes, a user's file there stays.
        std::fs::create_dir_all(out.join("previous")).unwrap();
        std::fs::write(out.join("previous/lyapunov.csv"), "old").unwrap();
        std::fs::write(out.join("previous/keep.txt"), "keep").unwrap();

        let mut dir = ResultsDir::lock(out).unwrap();
        let moved = dir.move_aside().unwrap();
        assert_eq!(
            moved,
            ["summary.json", "trajectory.csv", "logs/node1.stderr"].map(PathBuf::from)
        );
        assert!(!out.join("summary.json").exists());
        assert!(!out.join(".summary.json.tmp").exists());
        assert_eq!(
            std::fs::read_to_string(out.join("previous/summary.json")).unwrap(),
            "summary.json"
        );
        assert!(out.join("previous/logs/node1.stderr").exists());
        assert!(!out.join("previous/lyapunov.csv").exists());
        for kept in ["notes.txt", "logs/mine.txt", "previous/keep.txt"] {
            assert!(out.join(kept).exists(), "{kept} was removed");
        }

        // Abandoning the run puts everything back.
        dir.abandon();
        assert!(out.join("summary.json").exists());
        assert!(out.join("logs/node1.stderr").exists());
        assert!(!out.join(LOCK).exists());
    }
}
