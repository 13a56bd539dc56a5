//! The `.fmu` file: a zip archive. A small reader of its central directory (entries stored
//! or deflated, no zip64, no encryption: what FMU exporters write), so that listing it and
//! reading `modelDescription.xml` need no extraction.

use std::io::Read;
use std::path::Path;

use crate::FmuError;

const EOCD: u32 = 0x0605_4b50;
const CENTRAL: u32 = 0x0201_4b50;
const LOCAL: u32 = 0x0403_4b50;

/// One archive member.
#[derive(Clone, Debug)]
struct Entry {
    name: String,
    method: u16,
    compressed: usize,
    size: usize,
    local_offset: usize,
}

/// A whole `.fmu` file in memory.
pub struct Archive {
    path: String,
    bytes: Vec<u8>,
    entries: Vec<Entry>,
}

fn u16_at(b: &[u8], at: usize) -> Option<u16> {
    Some(u16::from_le_bytes(b.get(at..at + 2)?.try_into().ok()?))
}

fn u32_at(b: &[u8], at: usize) -> Option<u32> {
    Some(u32::from_le_bytes(b.get(at..at + 4)?.try_into().ok()?))
}

impl Archive {
    /// Reads and indexes the archive at `path`.
    pub fn open(path: &Path) -> Result<Self, FmuError> {
        let shown = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|source| FmuError::Read {
            path: shown.clone(),
            source,
        })?;
        let entries = index(&bytes).ok_or_else(|| FmuError::NotAZip {
            path: shown.clone(),
        })?;
        Ok(Self {
            path: shown,
            bytes,
            entries,
        })
    }

    pub fn path(&self) -> &str {
        &self.path
    }

    /// Member names, in archive order.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.entries.iter().map(|e| e.name.as_str())
    }

    pub fn contains(&self, name: &str) -> bool {
        self.entries.iter().any(|e| e.name == name)
    }

    /// The contents of member `name`, `None` when there is none.
    pub fn read(&self, name: &str) -> Option<Result<Vec<u8>, FmuError>> {
        let e = self.entries.iter().find(|e| e.name == name)?;
        Some(self.read_entry(e))
    }

    fn read_entry(&self, e: &Entry) -> Result<Vec<u8>, FmuError> {
        let bad = |why: &str| FmuError::BadMember {
            path: self.path.clone(),
            member: e.name.clone(),
            why: why.to_string(),
        };
        let b = &self.bytes;
        let at = e.local_offset;
        if u32_at(b, at) != Some(LOCAL) {
            return Err(bad("no local header"));
        }
        let name_len = usize::from(u16_at(b, at + 26).ok_or_else(|| bad("truncated"))?);
        let extra_len = usize::from(u16_at(b, at + 28).ok_or_else(|| bad("truncated"))?);
        let start = at + 30 + name_len + extra_len;
        let data = b
            .get(start..start + e.compressed)
            .ok_or_else(|| bad("truncated"))?;
        match e.method {
            0 => Ok(data.to_vec()),
            8 => {
                let mut out = Vec::with_capacity(e.size);
                flate2::read::DeflateDecoder::new(data)
                    .read_to_end(&mut out)
                    .map_err(|err| bad(&format!("cannot inflate: {err}")))?;
                Ok(out)
            }
            m => Err(bad(&format!(
                "compression method {m} (only stored and deflate are read)"
            ))),
        }
    }

    /// Writes every member under `dir` (directories created; names with `..` or an absolute
    /// path refused).
    pub fn extract(&self, dir: &Path) -> Result<(), FmuError> {
        for e in &self.entries {
            if e.name.ends_with('/') {
                continue;
            }
            if e.name.starts_with('/') || e.name.split('/').any(|part| part == "..") {
                return Err(FmuError::BadMember {
                    path: self.path.clone(),
                    member: e.name.clone(),
                    why: "a path outside the archive".into(),
                });
            }
            let target = dir.join(&e.name);
            let io = |source| FmuError::Extract {
                path: self.path.clone(),
                source,
            };
            if let Some(parent) = target.parent() {
                std::fs::create_dir_all(parent).map_err(io)?;
            }
            std::fs::write(&target, self.read_entry(e)?).map_err(io)?;
        }
        Ok(())
    }
}

/// The central directory, `None` when `b` is not a (readable) zip archive.
fn index(b: &[u8]) -> Option<Vec<Entry>> {
    if b.len() < 22 {
        return None;
    }
    let lowest = b.len().saturating_sub(22 + 65_535);
    let eocd = (lowest..=b.len() - 22)
        .rev()
        .find(|&at| u32_at(b, at) == Some(EOCD))?;
    let count = usize::from(u16_at(b, eocd + 10)?);
    let mut at = usize::try_from(u32_at(b, eocd + 16)?).ok()?;
    let mut entries = Vec::with_capacity(count);
    for _ in 0..count {
        if u32_at(b, at)? != CENTRAL {
            return None;
        }
        let method = u16_at(b, at + 10)?;
        let compressed = u32_at(b, at + 20)? as usize;
        let size = u32_at(b, at + 24)? as usize;
        let name_len = usize::from(u16_at(b, at + 28)?);
        let extra_len = usize::from(u16_at(b, at + 30)?);
        let comment_len = usize::from(u16_at(b, at + 32)?);
        let local_offset = u32_at(b, at + 42)? as usize;
        let name = String::from_utf8_lossy(b.get(at + 46..at + 46 + name_len)?).into_owned();
        entries.push(Entry {
            name,
            method,
            compressed,
            size,
            local_offset,
        });
        at += 46 + name_len + extra_len + comment_len;
    }
    Some(entries)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn garbage_and_truncated_archives_have_no_index() {
        assert!(index(b"").is_none());
        assert!(index(b"this is not a zip file\n").is_none());
        // An end record claiming one entry at offset 0, where there is none.
        let mut eocd = vec![0u8; 22];
        eocd[..4].copy_from_slice(&EOCD.to_le_bytes());
        eocd[10] = 1;
        assert!(index(&eocd).is_none());
        // An empty archive is a zip with no members.
        eocd[10] = 0;
        assert_eq!(index(&eocd).map(|e| e.len()), Some(0));
    }
}
