//! Where the package's files come from: an `.ssp` zip, read with cosync-fmu's [`Archive`]
//! (so the limits of `.fmu` archives — size, unpacked size, expansion ratio — hold for SSPs
//! too), or an unpacked directory read through cosync-files.

use std::path::{Path, PathBuf};

use cosync_fmu::{Archive, FmuError, MAX_ARCHIVE_BYTES};

use crate::SspError;

pub(crate) enum Package {
    Zip(Archive),
    Dir(PathBuf),
}

/// Whether `member` is a plain relative path inside the package (no scheme, not absolute,
/// no `..`): SSP sources are URIs relative to the SSD, and nothing outside the package is read.
pub(crate) fn is_inside(member: &str) -> bool {
    !member.is_empty()
        && !member.starts_with('/')
        && !member.contains(':')
        && !member.contains('\\')
        && member.split('/').all(|part| part != "..")
}

impl Package {
    pub(crate) fn open_zip(path: &Path) -> Result<Self, SspError> {
        Archive::open(path)
            .map(Self::Zip)
            .map_err(|e| from_fmu(e, ""))
    }

    pub(crate) fn open_dir(path: &Path) -> Result<Self, SspError> {
        if !path.is_dir() {
            return Err(SspError::Read {
                path: path.display().to_string(),
                source: std::io::Error::new(std::io::ErrorKind::InvalidInput, "not a directory"),
            });
        }
        Ok(Self::Dir(path.to_path_buf()))
    }

    pub(crate) fn path(&self) -> String {
        match self {
            Self::Zip(a) => a.path().to_string(),
            Self::Dir(d) => d.display().to_string(),
        }
    }

    pub(crate) fn contains(&self, member: &str) -> bool {
        if !is_inside(member) {
            return false;
        }
        match self {
            Self::Zip(a) => a.contains(member),
            // A symbolic link out of the directory is not part of the package.
            Self::Dir(d) => match (d.join(member).canonicalize(), d.canonicalize()) {
                (Ok(file), Ok(root)) => file.starts_with(root) && file.is_file(),
                _ => false,
            },
        }
    }

    /// The bytes of `member`, `None` when the package has no such file.
    pub(crate) fn read(&self, member: &str) -> Option<Result<Vec<u8>, SspError>> {
        if !self.contains(member) {
            return None;
        }
        Some(match self {
            Self::Zip(a) => a.read(member)?.map_err(|e| from_fmu(e, member)),
            Self::Dir(d) => {
                cosync_files::read_regular(&d.join(member), MAX_ARCHIVE_BYTES).map_err(|source| {
                    SspError::MemberIo {
                        path: self.path(),
                        member: member.to_string(),
                        source,
                    }
                })
            }
        })
    }
}

/// The archive reader's error in the package's words.
fn from_fmu(err: FmuError, member: &str) -> SspError {
    match err {
        FmuError::Read { path, source } => SspError::Read { path, source },
        FmuError::NotAZip { path } => SspError::NotAZip { path },
        FmuError::BadMember {
            ref path,
            ref member,
            ..
        } => SspError::Member {
            path: path.clone(),
            member: member.clone(),
            source: Box::new(err),
        },
        other => SspError::Member {
            path: String::new(),
            member: member.to_string(),
            source: Box::new(other),
        },
    }
}
