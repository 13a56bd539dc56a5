//! Reading topology files: the only place cosync reads one.
//!
//! A topology is read only from a regular file of at most [`DEFAULT_MAX_TOPOLOGY_BYTES`]
//! bytes (override: `--max-topology-bytes N` or `COSYNC_MAX_TOPOLOGY_BYTES=N`), so that a
//! FIFO that never ends, a device such as `/dev/zero` or a file of gigabytes is refused at
//! once as bad input instead of blocking or exhausting memory (docs/topology.md, "Limits").

use std::io::Read;
use std::path::{Path, PathBuf};

use cosync_core::topology::{self, Topology, TopologyError};

/// The embedded default scenario: the paper's Fig. 2 left (Theorem 1 at the nodes on G1).
pub const DEFAULT_TOPOLOGY: &str = include_str!("../../topologies/fig2-left.toml");
pub const DEFAULT_NAME: &str = "fig2-left.toml (embedded default)";

/// The largest topology file read by default: 16 MiB. A 100,000-node ring written one edge per
/// line is about 3 MiB; `check` of a 12.7 MB ring (380,000 nodes) peaks at about 780 MB
/// (some 60 bytes per byte of text, mostly the parsed TOML document), so the default keeps a
/// check near 1 GB at most.
pub const DEFAULT_MAX_TOPOLOGY_BYTES: u64 = 16 * 1024 * 1024;

/// The environment variable that overrides [`DEFAULT_MAX_TOPOLOGY_BYTES`].
pub const MAX_BYTES_ENV: &str = "COSYNC_MAX_TOPOLOGY_BYTES";

/// Why a topology could not be read or parsed (exit code 2). The messages name the file and,
/// where there is one, the line and column.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// `COSYNC_MAX_TOPOLOGY_BYTES` is not a whole number of bytes >= 1.
    #[error("{MAX_BYTES_ENV}={value}: expected a whole number of bytes >= 1")]
    BadLimit { value: String },
    #[error("{}: cannot read the topology: {source}", path.display())]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    /// A directory, FIFO, device or socket.
    #[error("{}: cannot read the topology: it is {kind}, expected a regular file (TOML text)", path.display())]
    NotAFile { path: PathBuf, kind: &'static str },
    /// `size` is the file's size in bytes, or `more than <limit>` for a file that grew
    /// while it was read.
    #[error("{}: the topology file is {size} bytes, more than the limit of {limit} bytes (expected a smaller file; raise the limit with `--max-topology-bytes N` or {MAX_BYTES_ENV}=N)", path.display())]
    TooBig {
        path: PathBuf,
        size: String,
        limit: u64,
    },
    #[error("{}:{line}:{column}: invalid UTF-8 (byte 0x{byte:02x} at byte offset {offset}): expected UTF-8 text (a topology file is TOML)", path.display())]
    Utf8 {
        path: PathBuf,
        line: usize,
        column: usize,
        byte: u8,
        offset: usize,
    },
    /// The text is not a valid topology (file:line:column: field: what was expected).
    #[error(transparent)]
    Topology(#[from] TopologyError),
}

/// The size limit in force: `flag` (`--max-topology-bytes`), else `COSYNC_MAX_TOPOLOGY_BYTES`,
/// else the default. A value that is not a whole number of bytes >= 1 is bad input.
pub fn max_bytes(flag: Option<u64>) -> Result<u64, LoadError> {
    if let Some(n) = flag {
        return Ok(n);
    }
    match std::env::var(MAX_BYTES_ENV) {
        Err(std::env::VarError::NotPresent) => Ok(DEFAULT_MAX_TOPOLOGY_BYTES),
        Err(std::env::VarError::NotUnicode(v)) => Err(LoadError::BadLimit {
            value: v.to_string_lossy().into_owned(),
        }),
        Ok(v) => match v.trim().parse::<u64>() {
            Ok(n) if n >= 1 => Ok(n),
            _ => Err(LoadError::BadLimit { value: v }),
        },
    }
}

/// A topology's text as it was read once, with the name messages give it and the directory
/// its relative paths resolve from. Messages about values the parser accepted locate their
/// key in this text ([`Source::locate_key`]) instead of reading the file again.
#[derive(Clone, Debug)]
pub struct Source {
    /// The file's path as given, or [`DEFAULT_NAME`].
    pub name: String,
    pub text: String,
    /// The file's directory (`None` for the embedded default).
    pub base: Option<String>,
}

impl Source {
    /// Reads the file at `path` (the embedded default when `None`) within the size limit of
    /// [`max_bytes`]`(max_topology_bytes)`.
    pub fn read(path: Option<&Path>, max_topology_bytes: Option<u64>) -> Result<Self, LoadError> {
        match path {
            None => Ok(Self {
                name: DEFAULT_NAME.to_string(),
                text: DEFAULT_TOPOLOGY.to_string(),
                base: None,
            }),
            Some(path) => {
                let limit = max_bytes(max_topology_bytes)?;
                Ok(Self {
                    name: path.display().to_string(),
                    text: read_text(path, limit)?,
                    base: path.parent().map(|p| p.to_string_lossy().into_owned()),
                })
            }
        }
    }

    /// Parses and validates the text ([`finish`]ed).
    pub fn parse(&self) -> Result<Topology, TopologyError> {
        finish(topology::parse(
            &self.text,
            &self.name,
            self.base.as_deref(),
        )?)
    }

    /// `FILE:LINE:COLUMN` of the value of the dotted key `keys`, for messages about a value
    /// the parser accepted (line 1, column 1 when the key is not in the text).
    pub fn locate_key(&self, keys: &[&str]) -> String {
        let text = &self.text;
        let offset = toml::de::DeTable::parse(text)
            .ok()
            .and_then(|root| {
                let mut item = root.get_ref().get(keys[0])?;
                for k in &keys[1..] {
                    item = item.get_ref().as_table()?.get(*k)?;
                }
                Some(item.span().start)
            })
            .unwrap_or(0)
            .min(text.len());
        let (line, column) = line_column(&text.as_bytes()[..offset]);
        format!("{}:{line}:{column}", self.name)
    }
}

/// Reads and validates a topology with the size limit of [`max_bytes`]`(None)`.
#[allow(dead_code)] // for callers without a `--max-topology-bytes` flag
pub fn load(path: Option<&Path>) -> Result<Topology, LoadError> {
    load_limited(path, None)
}

/// [`load`] with the `--max-topology-bytes` value, if given.
pub fn load_limited(
    path: Option<&Path>,
    max_topology_bytes: Option<u64>,
) -> Result<Topology, LoadError> {
    Ok(Source::read(path, max_topology_bytes)?.parse()?)
}

/// What the core leaves to the coordinator because it reads no files: with feature `fmi`,
/// FMU plants' `x0 = { uniform = … }`, drawn once the state count is read from the FMU's
/// modelDescription.xml, and FMU blocks' connectors checked against their FMUs. Every parse
/// of a topology file ends here.
pub fn finish(topology: Topology) -> Result<Topology, TopologyError> {
    #[cfg(feature = "fmi")]
    let topology = crate::check_fmu::with_uniform_states(topology)?;
    #[cfg(feature = "fmi")]
    let topology = crate::check_fmu_blocks::checked(topology)?;
    Ok(topology)
}

/// What a non-regular file is, for the message.
fn kind_of(ft: &std::fs::FileType) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    if ft.is_dir() {
        "a directory"
    } else if ft.is_fifo() {
        "a FIFO (named pipe)"
    } else if ft.is_char_device() {
        "a character device"
    } else if ft.is_block_device() {
        "a block device"
    } else if ft.is_socket() {
        "a socket"
    } else {
        "not a regular file"
    }
}

/// The file's text: a regular file (opened without blocking, so a FIFO cannot hang us),
/// at most `limit` bytes (at most `limit + 1` are ever read), valid UTF-8 (else the line and
/// column of the first bad byte).
pub fn read_text(path: &Path, limit: u64) -> Result<String, LoadError> {
    use std::os::unix::fs::OpenOptionsExt;
    let cannot = |source: std::io::Error| LoadError::Read {
        path: path.to_path_buf(),
        source,
    };
    // O_NONBLOCK: opening a FIFO for reading would otherwise wait for a writer forever.
    let file = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(rustix::fs::OFlags::NONBLOCK.bits() as i32)
        .open(path)
        .map_err(cannot)?;
    let meta = file.metadata().map_err(cannot)?;
    if !meta.file_type().is_file() {
        return Err(LoadError::NotAFile {
            path: path.to_path_buf(),
            kind: kind_of(&meta.file_type()),
        });
    }
    let too_big = |size: String| LoadError::TooBig {
        path: path.to_path_buf(),
        size,
        limit,
    };
    if meta.len() > limit {
        return Err(too_big(meta.len().to_string()));
    }
    let mut bytes = Vec::with_capacity(usize::try_from(meta.len()).unwrap_or(0));
    file.take(limit.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(cannot)?;
    if bytes.len() as u64 > limit {
        // The file grew while it was read.
        return Err(too_big(format!("more than {limit}")));
    }
    String::from_utf8(bytes).map_err(|e| {
        let good = e.utf8_error().valid_up_to();
        let bytes = e.as_bytes();
        let (line, column) = line_column(&bytes[..good]);
        LoadError::Utf8 {
            path: path.to_path_buf(),
            line,
            column,
            byte: bytes[good],
            offset: good,
        }
    })
}

/// 1-based line and column (in characters) just after `valid`, which is valid UTF-8.
fn line_column(valid: &[u8]) -> (usize, usize) {
    let text = std::str::from_utf8(valid).unwrap_or_default();
    let line = text.matches('\n').count() + 1;
    let last = text.rfind('\n').map_or(0, |k| k + 1);
    (line, text[last..].chars().count() + 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_column_counts_characters() {
        assert_eq!(line_column(b""), (1, 1));
        assert_eq!(line_column(b"ab"), (1, 3));
        assert_eq!(line_column("a\nxé".as_bytes()), (2, 3));
        assert_eq!(line_column(b"a\n"), (2, 1));
    }

    #[test]
    fn keys_are_located_in_the_text_read_once() {
        let source = Source {
            name: "net.toml".into(),
            text: "[simulation]\nh = 0.01\n[graph]\n  nodes = 3\n".into(),
            base: None,
        };
        assert_eq!(source.locate_key(&["graph", "nodes"]), "net.toml:4:11");
        assert_eq!(source.locate_key(&["graph", "edges"]), "net.toml:1:1");
        let default = Source::read(None, None).unwrap();
        assert_eq!(default.name, DEFAULT_NAME);
        assert!(default.parse().is_ok());
    }

    #[test]
    fn read_errors_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let e = read_text(dir.path(), 100).unwrap_err();
        assert!(
            matches!(
                e,
                LoadError::NotAFile {
                    kind: "a directory",
                    ..
                }
            ),
            "{e}"
        );
        let f = dir.path().join("t.toml");
        std::fs::write(&f, b"a = 1\nb = \xff\n").unwrap();
        let e = read_text(&f, 100).unwrap_err();
        assert!(
            matches!(
                e,
                LoadError::Utf8 {
                    line: 2,
                    column: 5,
                    byte: 0xff,
                    offset: 10,
                    ..
                }
            ),
            "{e}"
        );
        let e = read_text(&f, 3).unwrap_err();
        assert!(
            e.to_string()
                .contains("is 12 bytes, more than the limit of 3 bytes"),
            "{e}"
        );
    }
}
