//! The `.fmu` file: a zip archive, read with the `zip` crate, so that listing it and reading
//! `modelDescription.xml` need no extraction.
//!
//! An archive is untrusted input: it is read only from a regular file of at most
//! [`MAX_ARCHIVE_BYTES`], and what it unpacks to is bounded before and while unpacking — at
//! most [`MAX_UNPACKED_BYTES`] in all, and a member above [`RATIO_FREE_BYTES`] may expand
//! at most [`MAX_RATIO`] times its compressed size (zip bombs expand a thousandfold). The
//! sizes in the archive's headers are checked first and then enforced on the bytes as they
//! come, so headers that lie change nothing.

use std::io::{Cursor, Read};
use std::path::Path;

use zip::ZipArchive;

use crate::FmuError;

/// The largest `.fmu` file read (it is held in memory while the FMU is loaded).
pub const MAX_ARCHIVE_BYTES: u64 = 1 << 30;
/// The most bytes all members of an archive may unpack to together.
pub const MAX_UNPACKED_BYTES: u64 = 1 << 30;
/// Members up to this size unpack without a ratio check (a small XML file may compress
/// extremely well).
pub const RATIO_FREE_BYTES: u64 = 1 << 20;
/// The largest ratio of unpacked to compressed size of a larger member: binaries and
/// resources compress 2–20 times, a zip bomb about 1000 times.
pub const MAX_RATIO: u64 = 100;

/// How many bytes member `name` may unpack to, from its compressed size and what is left of
/// the archive's budget.
fn member_allowance(compressed: u64, budget_left: u64) -> u64 {
    RATIO_FREE_BYTES
        .max(compressed.saturating_mul(MAX_RATIO))
        .min(budget_left)
}

/// A whole `.fmu` file in memory.
pub struct Archive {
    path: String,
    names: Vec<String>,
    zip: std::cell::RefCell<ZipArchive<Cursor<Vec<u8>>>>,
}

impl Archive {
    /// Reads and indexes the archive at `path`.
    pub fn open(path: &Path) -> Result<Self, FmuError> {
        let shown = path.display().to_string();
        // A FIFO or device is refused at once; a regular file only up to the limit.
        let bytes = cosync_files::read_regular(path, MAX_ARCHIVE_BYTES).map_err(|source| {
            FmuError::Read {
                path: shown.clone(),
                source,
            }
        })?;
        let not_a_zip = |_| FmuError::NotAZip {
            path: shown.clone(),
        };
        let mut zip = ZipArchive::new(Cursor::new(bytes)).map_err(not_a_zip)?;
        let names = zip
            .file_names()
            .map(|name| name.map(|n| n.into_owned()))
            .collect::<Result<Vec<_>, _>>()
            .map_err(not_a_zip)?;
        check_declared_sizes(&shown, &mut zip, &names)?;
        Ok(Self {
            path: shown,
            names,
            zip: std::cell::RefCell::new(zip),
        })
    }

    pub fn path(&self) -> &str {
        &self.path
    }

    /// Member names, in archive order.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.names.iter().map(String::as_str)
    }

    pub fn contains(&self, name: &str) -> bool {
        self.names.iter().any(|n| n == name)
    }

    /// The contents of member `name`, `None` when there is none.
    pub fn read(&self, name: &str) -> Option<Result<Vec<u8>, FmuError>> {
        if !self.contains(name) {
            return None;
        }
        let mut out = Vec::new();
        Some(self.unpack(name, &mut out, MAX_UNPACKED_BYTES).map(|_| out))
    }

    /// Streams member `name` into `sink`, refusing more than its allowance (its compressed
    /// size times [`MAX_RATIO`], at most `budget_left`); the bytes written.
    fn unpack(
        &self,
        name: &str,
        sink: &mut impl std::io::Write,
        budget_left: u64,
    ) -> Result<u64, FmuError> {
        let mut zip = self.zip.borrow_mut();
        let bad = |why: String| FmuError::BadMember {
            path: self.path.clone(),
            member: name.to_string(),
            why,
        };
        let member = zip.by_name(name).map_err(|err| bad(err.to_string()))?;
        let allowance = member_allowance(member.compressed_size(), budget_left);
        let mut limited = member.take(allowance + 1);
        let written =
            std::io::copy(&mut limited, sink).map_err(|err| bad(format!("cannot read: {err}")))?;
        if written > allowance {
            return Err(bad(too_large(allowance)));
        }
        Ok(written)
    }

    /// Writes every member under `dir` (directories created; names with `..` or an absolute
    /// path refused), streaming each one within the archive's limits.
    pub fn extract(&self, dir: &Path) -> Result<(), FmuError> {
        let mut budget = MAX_UNPACKED_BYTES;
        for name in &self.names {
            if name.ends_with('/') {
                continue;
            }
            if name.starts_with('/') || name.split('/').any(|part| part == "..") {
                return Err(FmuError::BadMember {
                    path: self.path.clone(),
                    member: name.clone(),
                    why: "a path outside the archive".into(),
                });
            }
            let target = dir.join(name);
            let io = |source| FmuError::Extract {
                path: self.path.clone(),
                source,
            };
            if let Some(parent) = target.parent() {
                std::fs::create_dir_all(parent).map_err(io)?;
            }
            let mut file = std::fs::File::create(&target).map_err(io)?;
            let written = self.unpack(name, &mut file, budget)?;
            budget -= written;
        }
        Ok(())
    }
}

fn too_large(allowance: u64) -> String {
    format!(
        "unpacks to more than {allowance} bytes (an FMU member may expand at most {MAX_RATIO} times its compressed size, an FMU to {MAX_UNPACKED_BYTES} bytes in all): refusing a possible zip bomb"
    )
}

/// Refuses an archive whose headers already declare more than the limits allow, before
/// anything is unpacked.
fn check_declared_sizes(
    path: &str,
    zip: &mut ZipArchive<Cursor<Vec<u8>>>,
    names: &[String],
) -> Result<(), FmuError> {
    let mut total: u64 = 0;
    for (i, name) in names.iter().enumerate() {
        let member = zip.by_index_raw(i).map_err(|err| FmuError::BadMember {
            path: path.to_string(),
            member: name.clone(),
            why: err.to_string(),
        })?;
        let allowance = member_allowance(member.compressed_size(), MAX_UNPACKED_BYTES - total);
        if member.size() > allowance {
            return Err(FmuError::BadMember {
                path: path.to_string(),
                member: name.clone(),
                why: format!(
                    "declares {} bytes unpacked from {} compressed: {}",
                    member.size(),
                    member.compressed_size(),
                    too_large(allowance)
                ),
            });
        }
        total += member.size();
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn garbage_is_not_a_zip() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("x.fmu");
        std::fs::write(&file, b"this is not a zip file\n").unwrap();
        assert!(matches!(
            Archive::open(&file),
            Err(FmuError::NotAZip { .. })
        ));
    }
}
