//! The `.fmu` file: a zip archive, read with the `zip` crate, so that listing it and reading
//! `modelDescription.xml` need no extraction.

use std::io::{Cursor, Read};
use std::path::Path;

use zip::ZipArchive;

use crate::FmuError;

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
        let bytes = std::fs::read(path).map_err(|source| FmuError::Read {
            path: shown.clone(),
            source,
        })?;
        let not_a_zip = |_| FmuError::NotAZip {
            path: shown.clone(),
        };
        let zip = ZipArchive::new(Cursor::new(bytes)).map_err(not_a_zip)?;
        let names = zip
            .file_names()
            .map(|name| name.map(|n| n.into_owned()))
            .collect::<Result<_, _>>()
            .map_err(not_a_zip)?;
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
        let mut zip = self.zip.borrow_mut();
        let bad = |why: String| FmuError::BadMember {
            path: self.path.clone(),
            member: name.to_string(),
            why,
        };
        Some(match zip.by_name(name) {
            Ok(mut member) => {
                let mut out = Vec::new();
                member
                    .read_to_end(&mut out)
                    .map(|_| out)
                    .map_err(|err| bad(format!("cannot read: {err}")))
            }
            Err(err) => Err(bad(err.to_string())),
        })
    }

    /// Writes every member under `dir` (directories created; names with `..` or an absolute
    /// path refused).
    pub fn extract(&self, dir: &Path) -> Result<(), FmuError> {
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
            let bytes = self.read(name).unwrap_or_else(|| {
                Err(FmuError::BadMember {
                    path: self.path.clone(),
                    member: name.clone(),
                    why: "listed but not found".into(),
                })
            })?;
            std::fs::write(&target, bytes).map_err(io)?;
        }
        Ok(())
    }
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
