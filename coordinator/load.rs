//! Reading topology files: the only place cosync reads one.
//!
//! A topology is read only from a regular file of at most [`DEFAULT_MAX_TOPOLOGY_BYTES`]
//! bytes (override: `--max-topology-bytes N` or `COSYNC_MAX_TOPOLOGY_BYTES=N`), so that a
//! FIFO that never ends, a device such as `/dev/zero` or a file of gigabytes is refused at
//! once as bad input instead of blocking or exhausting memory (docs/topology.md, "Limits").

use std::io::Read;
use std::path::Path;

use cosync_core::topology::{self, Topology};

/// The embedded default scenario: the paper's Fig. 2 left (Theorem 1 at the nodes on G1).
pub const DEFAULT_TOPOLOGY: &str = include_str!("../topologies/fig2-left.toml");
pub const DEFAULT_NAME: &str = "fig2-left.toml (embedded default)";

/// The largest topology file read by default: 16 MiB. A 100,000-node ring written one edge per
/// line is about 3 MiB; `check` of a 12.7 MB ring (380,000 nodes) peaks at about 780 MB
/// (some 60 bytes per byte of text, mostly the parsed TOML document), so the default keeps a
/// check near 1 GB at most.
pub const DEFAULT_MAX_TOPOLOGY_BYTES: u64 = 16 * 1024 * 1024;

/// The environment variable that overrides [`DEFAULT_MAX_TOPOLOGY_BYTES`].
pub const MAX_BYTES_ENV: &str = "COSYNC_MAX_TOPOLOGY_BYTES";

/// The size limit in force: `flag` (`--max-topology-bytes`), else `COSYNC_MAX_TOPOLOGY_BYTES`,
/// else the default. A value that is not a whole number of bytes >= 1 is bad input.
pub fn max_bytes(flag: Option<u64>) -> Result<u64, String> {
    if let Some(n) = flag {
        return Ok(n);
    }
    match std::env::var(MAX_BYTES_ENV) {
        Err(std::env::VarError::NotPresent) => Ok(DEFAULT_MAX_TOPOLOGY_BYTES),
        Err(std::env::VarError::NotUnicode(v)) => Err(format!(
            "{MAX_BYTES_ENV}={}: expected a whole number of bytes >= 1",
            v.to_string_lossy()
        )),
        Ok(v) => match v.trim().parse::<u64>() {
            Ok(n) if n >= 1 => Ok(n),
            _ => Err(format!(
                "{MAX_BYTES_ENV}={v}: expected a whole number of bytes >= 1"
            )),
        },
    }
}

/// Reads and validates a topology with the size limit of [`max_bytes`]`(None)`; the error is
/// the message to print (exit code 2).
#[allow(dead_code)] // for callers without a `--max-topology-bytes` flag
pub fn load(path: Option<&Path>) -> Result<Topology, String> {
    load_limited(path, None)
}

/// [`load`] with the `--max-topology-bytes` value, if given.
pub fn load_limited(
    path: Option<&Path>,
    max_topology_bytes: Option<u64>,
) -> Result<Topology, String> {
    match path {
        None => topology::parse(DEFAULT_TOPOLOGY, DEFAULT_NAME, None).map_err(|e| e.to_string()),
        Some(path) => {
            let limit = max_bytes(max_topology_bytes)?;
            let text = read_text(path, limit)?;
            let base = path.parent().map(|p| p.to_string_lossy().into_owned());
            topology::parse(&text, &path.display().to_string(), base.as_deref())
                .map_err(|e| e.to_string())
        }
    }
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

fn too_big(path: &Path, size: &str, limit: u64) -> String {
    format!(
        "{}: the topology file is {size} bytes, more than the limit of {limit} bytes (expected a smaller file; raise the limit with `--max-topology-bytes N` or {MAX_BYTES_ENV}=N)",
        path.display()
    )
}

/// The file's text: a regular file (opened without blocking, so a FIFO cannot hang us),
/// at most `limit` bytes (at most `limit + 1` are ever read), valid UTF-8 (else the line and
/// column of the first bad byte).
pub fn read_text(path: &Path, limit: u64) -> Result<String, String> {
    use std::os::unix::fs::OpenOptionsExt;
    let cannot = |e: std::io::Error| format!("{}: cannot read the topology: {e}", path.display());
    // O_NONBLOCK: opening a FIFO for reading would otherwise wait for a writer forever.
    let file = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(rustix::fs::OFlags::NONBLOCK.bits() as i32)
        .open(path)
        .map_err(cannot)?;
    let meta = file.metadata().map_err(cannot)?;
    if !meta.file_type().is_file() {
        return Err(format!(
            "{}: cannot read the topology: it is {}, expected a regular file (TOML text)",
            path.display(),
            kind_of(&meta.file_type())
        ));
    }
    if meta.len() > limit {
        return Err(too_big(path, &meta.len().to_string(), limit));
    }
    let mut bytes = Vec::with_capacity(usize::try_from(meta.len()).unwrap_or(0));
    file.take(limit.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(cannot)?;
    if bytes.len() as u64 > limit {
        // The file grew while it was read.
        return Err(too_big(path, &format!("more than {limit}"), limit));
    }
    String::from_utf8(bytes).map_err(|e| {
        let good = e.utf8_error().valid_up_to();
        let bytes = e.as_bytes();
        let (line, column) = line_column(&bytes[..good]);
        format!(
            "{}:{line}:{column}: invalid UTF-8 (byte 0x{:02x} at byte offset {good}): expected UTF-8 text (a topology file is TOML)",
            path.display(),
            bytes[good]
        )
    })
}

/// 1-based line and column (in characters) just after `valid`, which is valid UTF-8.
fn line_column(valid: &[u8]) -> (usize, usize) {
    let text = std::str::from_utf8(valid).unwrap_or_default();
    let line = text.matches('\n').count() + 1;
    let last = text.rfind('\n').map_or(0, |k| k + 1);
    (line, text[last..].chars().count() + 1)
}

/// `FILE:LINE:COLUMN` of the value of the dotted key `keys` in the topology file (the embedded
/// default when `file` is `None`), for messages about a value the parser accepted.
pub fn locate_key(file: Option<&Path>, keys: &[&str]) -> String {
    let (name, text) = match file {
        Some(p) => (
            p.display().to_string(),
            // Non-blocking and regular files only, as the first read.
            read_text(p, u64::MAX).unwrap_or_default(),
        ),
        None => (DEFAULT_NAME.to_string(), DEFAULT_TOPOLOGY.to_string()),
    };
    let offset = toml::de::DeTable::parse(&text)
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
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let column = before[before.rfind('\n').map_or(0, |k| k + 1)..]
        .chars()
        .count()
        + 1;
    format!("{name}:{line}:{column}")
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
}
