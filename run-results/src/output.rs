//! Result files: `trajectory.csv` (one row per recorded step, numbers in shortest round-trip
//! form), `lyapunov.csv` (`t,V` per record, when Theorem 1's or Theorem 2's Lyapunov function
//! applies) and `summary.json`. Rows are written whole and flushed, so a run that stops early
//! leaves parseable files holding every completed record.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use cosync_core::record::{Layout, RecordSink, SinkError};

use crate::metrics::{Metrics, MetricsSpec};
use crate::summary::Summary;

/// Formats one number so that it reads back to the same f64.
pub fn number(buf: &mut String, v: f64) {
    if v.is_finite() {
        let mut b = ryu::Buffer::new();
        buf.push_str(b.format_finite(v));
    } else if v.is_nan() {
        buf.push_str("NaN");
    } else if v > 0.0 {
        buf.push_str("inf");
    } else {
        buf.push_str("-inf");
    }
}

/// A file that cannot take its bytes any more, as far as [`RowFile`] needs to know: write
/// what it can, and cut off a torn row.
pub trait RowTarget {
    fn write_some(&mut self, bytes: &[u8]) -> std::io::Result<usize>;
    fn truncate(&mut self, len: u64) -> std::io::Result<()>;
    fn sync(&mut self) -> std::io::Result<()>;
}

impl RowTarget for File {
    fn write_some(&mut self, bytes: &[u8]) -> std::io::Result<usize> {
        self.write(bytes)
    }

    fn truncate(&mut self, len: u64) -> std::io::Result<()> {
        self.set_len(len)
    }

    fn sync(&mut self) -> std::io::Result<()> {
        self.sync_data()
    }
}

/// Why a result file could not be written; the message names the file and the errno. Kept
/// by the file and returned again by every later write (hence the shared `io::Error`).
#[derive(Clone, Debug, thiserror::Error)]
pub enum WriteError {
    #[error("cannot create {}: {source}", path.display())]
    Create {
        path: PathBuf,
        source: Arc<std::io::Error>,
    },
    /// Creating the output directory, or removing a stale `lyapunov.csv`.
    #[error("{}: {source}", path.display())]
    Prepare {
        path: PathBuf,
        source: Arc<std::io::Error>,
    },
    /// `torn`: cutting the file back to its last whole row failed too.
    #[error("cannot write {}: {source}{}", path.display(), torn.as_ref().map_or(String::new(), |t| format!(" (and cutting off the torn last row failed: {t})")))]
    Write {
        path: PathBuf,
        source: Arc<std::io::Error>,
        torn: Option<Arc<std::io::Error>>,
    },
    #[error("internal: record before begin")]
    NotBegun,
}

impl WriteError {
    pub fn write(path: &Path, source: std::io::Error) -> Self {
        Self::Write {
            path: path.to_path_buf(),
            source: Arc::new(source),
            torn: None,
        }
    }
}

/// How much [`RowFile`] buffers before it writes.
const ROW_BUFFER: usize = 1 << 16;

/// A CSV file written in whole rows that knows how many of its rows are in the file.
///
/// Rows are buffered and written with plain `write` calls, counting the bytes the kernel
/// took. When a write fails (disk full, file too large, I/O error), the file is cut back to
/// the end of the last whole row (shrinking a file needs no space), so it never ends in a torn
/// row, and [`RowFile::rows_on_disk`] says how many rows it really holds; every later write
/// fails with the same error, which names the file and the errno.
pub struct RowFile<W = File> {
    target: W,
    path: PathBuf,
    buf: Vec<u8>,
    /// End offset (in `buf`) and time of every whole row in `buf`, in order.
    ends: Vec<(usize, f64)>,
    /// Time of the last data row in the file.
    last_t_on_disk: Option<f64>,
    /// Bytes of the file (all whole rows).
    bytes_on_disk: u64,
    /// Rows in the file, the header not counted.
    rows_on_disk: u64,
    /// Whether the first row pushed is a header (not counted as a record).
    header_pending: bool,
    failed: Option<WriteError>,
}

impl RowFile<File> {
    /// Creates (or truncates) `path`.
    pub fn create(path: &Path) -> Result<Self, WriteError> {
        let file = File::create(path).map_err(|e| WriteError::Create {
            path: path.to_path_buf(),
            source: Arc::new(e),
        })?;
        Ok(Self::new(file, path))
    }
}

impl<W: RowTarget> RowFile<W> {
    pub fn new(target: W, path: &Path) -> Self {
        Self {
            target,
            path: path.to_path_buf(),
            buf: Vec::with_capacity(ROW_BUFFER),
            ends: Vec::new(),
            bytes_on_disk: 0,
            rows_on_disk: 0,
            last_t_on_disk: None,
            header_pending: true,
            failed: None,
        }
    }

    /// Data rows (not the header) that are in the file.
    pub fn rows_on_disk(&self) -> u64 {
        self.rows_on_disk
    }

    /// Time of the last data row in the file.
    pub fn last_t_on_disk(&self) -> Option<f64> {
        self.last_t_on_disk
    }

    /// The error that stopped this file, if one did.
    pub fn failed(&self) -> Option<&WriteError> {
        self.failed.as_ref()
    }

    fn check(&self) -> Result<(), WriteError> {
        match &self.failed {
            Some(e) => Err(e.clone()),
            None => Ok(()),
        }
    }

    /// Appends one row (`line` ends with a newline) of time `t` to the buffer; the first row
    /// is the header. The owner flushes (see [`RowFile::full`]).
    pub fn push(&mut self, line: &[u8], t: f64) -> Result<(), WriteError> {
        self.check()?;
        self.buf.extend_from_slice(line);
        self.ends.push((self.buf.len(), t));
        Ok(())
    }

    /// Whether the buffer is due to be written.
    pub fn full(&self) -> bool {
        self.buf.len() >= ROW_BUFFER
    }

    /// Writes the buffered rows; on an error, keeps exactly the whole rows the file took.
    pub fn flush(&mut self) -> Result<(), WriteError> {
        self.flush_rows(u64::MAX)
    }

    /// [`RowFile::flush`], keeping the file at no more than `max_rows` data rows: buffered
    /// rows beyond that are dropped (so that `lyapunov.csv` never runs ahead of
    /// `trajectory.csv` when writing that one failed).
    pub fn flush_rows(&mut self, max_rows: u64) -> Result<(), WriteError> {
        self.check()?;
        let room = max_rows.saturating_sub(self.rows_on_disk);
        let allowed = room.saturating_add(u64::from(self.header_pending));
        if (self.ends.len() as u64) > allowed {
            let keep = allowed as usize;
            let cut = if keep == 0 { 0 } else { self.ends[keep - 1].0 };
            self.ends.truncate(keep);
            self.buf.truncate(cut);
        }
        let mut done = 0;
        while done < self.buf.len() {
            match self.target.write_some(&self.buf[done..]) {
                Ok(0) => {
                    let e = std::io::Error::new(
                        std::io::ErrorKind::WriteZero,
                        "the file took no more bytes",
                    );
                    return Err(self.fail(done, e));
                }
                Ok(k) => done += k,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(self.fail(done, e)),
            }
        }
        self.count_rows(self.ends.len());
        self.bytes_on_disk += done as u64;
        self.buf.clear();
        self.ends.clear();
        Ok(())
    }

    /// Counts the first `whole` rows of the buffer as written.
    fn count_rows(&mut self, whole: usize) {
        let mut rows = whole as u64;
        if self.header_pending && whole > 0 {
            self.header_pending = false;
            rows -= 1;
        }
        if rows > 0 {
            self.last_t_on_disk = Some(self.ends[whole - 1].1);
        }
        self.rows_on_disk += rows;
    }

    /// A write failed after `done` bytes of the buffer reached the file.
    fn fail(&mut self, done: usize, e: std::io::Error) -> WriteError {
        let whole = self.ends.partition_point(|&(end, _)| end <= done);
        let keep = if whole == 0 {
            0
        } else {
            self.ends[whole - 1].0
        };
        let mut error = WriteError::write(&self.path, e);
        let len = self.bytes_on_disk + keep as u64;
        if keep < done
            && let Err(t) = self.target.truncate(len)
            && let WriteError::Write { torn, .. } = &mut error
        {
            *torn = Some(Arc::new(t));
        }
        self.count_rows(whole);
        self.bytes_on_disk = len;
        self.buf.clear();
        self.ends.clear();
        self.failed = Some(error.clone());
        error
    }

    /// Flushes and asks the kernel to put the file's data on the disk.
    pub fn sync(&mut self) -> Result<(), WriteError> {
        self.flush()?;
        self.target.sync().map_err(|e| {
            let error = WriteError::write(&self.path, e);
            self.failed = Some(error.clone());
            error
        })
    }
}

/// Writes `trajectory.csv` (and `lyapunov.csv`) and feeds the metrics; the files are created
/// when the run knows its layout.
pub struct Trajectory {
    dir: PathBuf,
    spec: MetricsSpec,
    out: Option<RowFile>,
    lyapunov: Option<RowFile>,
    line: String,
    pub metrics: Option<Metrics>,
    /// Records the run produced (written to the file or not).
    pub rows: u64,
    /// The step h, so that `t` is written as the decimal `k·h` ([`cosync_core::record::time_text`]).
    h: Option<f64>,
}

/// Writes the `t` of step `step`: the decimal `k·h` when h is known, else the f64 itself.
fn time(buf: &mut String, step: u64, t: f64, h: Option<f64>) {
    match h {
        Some(h) if step <= u64::MAX / 2 => {
            buf.push_str(&cosync_core::record::time_text(2 * step, h))
        }
        _ => number(buf, t),
    }
}

impl Trajectory {
    pub fn new(dir: &Path, spec: MetricsSpec) -> Self {
        Self {
            dir: dir.to_path_buf(),
            spec,
            out: None,
            lyapunov: None,
            line: String::new(),
            metrics: None,
            rows: 0,
            h: None,
        }
    }

    /// Writes `t` of step k as the decimal `k·h` (README "Results").
    pub fn with_step(mut self, h: f64) -> Self {
        self.h = Some(h);
        self
    }

    pub fn path(&self) -> PathBuf {
        self.dir.join("trajectory.csv")
    }

    pub fn lyapunov_path(&self) -> PathBuf {
        self.dir.join("lyapunov.csv")
    }

    /// Records in `trajectory.csv` (whole rows only).
    pub fn rows_on_disk(&self) -> u64 {
        self.out.as_ref().map_or(0, RowFile::rows_on_disk)
    }

    /// Time of the last record in `trajectory.csv`.
    pub fn last_t_on_disk(&self) -> Option<f64> {
        self.out.as_ref().and_then(RowFile::last_t_on_disk)
    }

    /// The first write error of the result files, if there was one.
    pub fn write_error(&self) -> Option<&WriteError> {
        self.out
            .as_ref()
            .and_then(RowFile::failed)
            .or_else(|| self.lyapunov.as_ref().and_then(RowFile::failed))
    }

    /// Flushes what is written so far: `trajectory.csv` first, then `lyapunov.csv` up to as
    /// many rows as `trajectory.csv` took.
    pub fn flush(&mut self) -> Result<(), WriteError> {
        let Some(out) = self.out.as_mut() else {
            return Ok(());
        };
        let first = out.flush();
        let rows = out.rows_on_disk();
        let second = match self.lyapunov.as_mut() {
            Some(l) if l.failed().is_none() => l.flush_rows(rows),
            _ => Ok(()),
        };
        first.and(second)
    }

    /// Flushes and puts the files' data on the disk (before the summary says they are whole).
    pub fn sync(&mut self) -> Result<(), WriteError> {
        self.flush()?;
        if let Some(o) = self.out.as_mut() {
            o.sync()?;
        }
        match self.lyapunov.as_mut() {
            Some(o) => o.sync(),
            None => Ok(()),
        }
    }
}

impl Trajectory {
    /// [`RecordSink::begin`], typed.
    pub fn begin_files(&mut self, layout: &Layout) -> Result<(), WriteError> {
        let path = self.path();
        std::fs::create_dir_all(&self.dir).map_err(|e| WriteError::Prepare {
            path: path.clone(),
            source: Arc::new(e),
        })?;
        let mut out = RowFile::create(&path)?;
        out.push(
            format!("{}\n", layout.columns().join(",")).as_bytes(),
            f64::NAN,
        )?;
        self.out = Some(out);
        self.line = String::with_capacity(32 * (layout.width + 1));
        let metrics = Metrics::new(layout, &self.spec);
        let lpath = self.lyapunov_path();
        if metrics.has_lyapunov() {
            let mut l = RowFile::create(&lpath)?;
            l.push(b"t,V\n", f64::NAN)?;
            self.lyapunov = Some(l);
        } else {
            // A stale file from an earlier run into the same directory would be misread.
            match std::fs::remove_file(&lpath) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                    return Err(WriteError::Prepare {
                        path: lpath,
                        source: Arc::new(e),
                    });
                }
                _ => {}
            }
        }
        self.metrics = Some(metrics);
        Ok(())
    }

    /// [`RecordSink::record`], typed.
    pub fn record_row(&mut self, step: u64, t: f64, values: &[f64]) -> Result<(), WriteError> {
        let Some(out) = self.out.as_mut() else {
            return Err(WriteError::NotBegun);
        };
        self.line.clear();
        time(&mut self.line, step, t, self.h);
        for &v in values {
            self.line.push(',');
            number(&mut self.line, v);
        }
        self.line.push('\n');
        self.rows += 1;
        out.push(self.line.as_bytes(), t)?;
        let v = self
            .metrics
            .as_mut()
            .and_then(|m| m.observe(step, t, values));
        if let (Some(v), Some(l)) = (v, self.lyapunov.as_mut()) {
            self.line.clear();
            time(&mut self.line, step, t, self.h);
            self.line.push(',');
            number(&mut self.line, v);
            self.line.push('\n');
            l.push(self.line.as_bytes(), t)?;
        }
        if out_full(&self.out) || out_full(&self.lyapunov) {
            self.flush()?;
        }
        Ok(())
    }
}

/// The core's sink interface takes the message (`RunError::Sink`, the drive's failure).
impl RecordSink for Trajectory {
    fn begin(&mut self, layout: &Layout) -> Result<(), SinkError> {
        self.begin_files(layout).map_err(SinkError::new)
    }

    fn record(&mut self, step: u64, t: f64, values: &[f64]) -> Result<(), SinkError> {
        self.record_row(step, t, values).map_err(SinkError::new)
    }
}

fn out_full(f: &Option<RowFile>) -> bool {
    f.as_ref().is_some_and(RowFile::full)
}

impl Drop for Trajectory {
    fn drop(&mut self) {
        let _ = self.flush();
    }
}

/// `fsync` of a directory, so that a rename in it is on the disk.
pub fn sync_dir(dir: &Path) -> std::io::Result<()> {
    File::open(dir)?.sync_all()
}

/// The name of the temporary file [`write_atomic`] writes `path` through: hidden, in the same
/// directory (a rename is atomic only within one file system).
pub fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp"))
}

/// Writes `path` so that it is always either the old or the new file, whole: the bytes go to
/// a temporary file in the same directory, which is synced and renamed over `path`, and then
/// the directory is synced. A kill at any moment leaves at worst the temporary file, which
/// the next run into the directory removes.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = temp_path(path);
    let mut file = File::create(&tmp)?;
    let written = file.write_all(bytes).and_then(|()| file.sync_all());
    replace_with(file, &tmp, path, written)
}

/// Finishes [`write_atomic`]: renames `tmp` over `path` and syncs the directory, or removes
/// `tmp` when writing it failed.
fn replace_with(
    file: File,
    tmp: &Path,
    path: &Path,
    written: std::io::Result<()>,
) -> std::io::Result<()> {
    drop(file);
    if let Err(e) = written {
        let _ = std::fs::remove_file(tmp);
        return Err(e);
    }
    std::fs::rename(tmp, path)?;
    sync_dir(
        path.parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new(".")),
    )
}

/// Room kept on the disk for the final `summary.json`: a temporary file of the summary's
/// expected size, allocated when the run starts. At the end the summary is written into
/// those blocks and renamed over `summary.json`, so a run that filled the disk with its
/// trajectory can still say how it ended.
pub struct SummaryReserve {
    file: Option<File>,
    tmp: PathBuf,
}

impl SummaryReserve {
    /// Allocates `bytes` for `dir/summary.json` (best effort: where the file system cannot
    /// allocate ahead, the final write simply needs free space).
    pub fn new(dir: &Path, bytes: u64) -> Self {
        let tmp = temp_path(&dir.join("summary.json"));
        let file = File::create(&tmp).ok().inspect(|f| {
            use rustix::fs::{FallocateFlags, fallocate};
            if fallocate(f, FallocateFlags::empty(), 0, bytes).is_err() {
                // No fallocate (or no room): zeros take the blocks where they can.
                let mut w = f;
                let _ = w.write_all(&vec![0u8; bytes as usize]);
            }
        });
        Self { file, tmp }
    }

    /// Writes the summary through the reserved file (or through a new one).
    pub fn write(mut self, dir: &Path, summary: &Summary) -> std::io::Result<()> {
        let path = dir.join("summary.json");
        let text = summary_text(summary)?;
        let Some(mut file) = self.file.take() else {
            return write_atomic(&path, text.as_bytes());
        };
        use std::io::{Seek, SeekFrom};
        let written = file
            .seek(SeekFrom::Start(0))
            .and_then(|_| file.write_all(text.as_bytes()))
            .and_then(|()| file.set_len(text.len() as u64))
            .and_then(|()| file.sync_all());
        match replace_with(file, &self.tmp, &path, written) {
            // The reserve was too small (or the rename failed): one more try with a new file.
            Err(_) => write_atomic(&path, text.as_bytes()),
            Ok(()) => Ok(()),
        }
    }
}

impl Drop for SummaryReserve {
    fn drop(&mut self) {
        if self.file.take().is_some() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// `summary.json`'s text ([`Summary::text`]).
fn summary_text(summary: &Summary) -> Result<String, std::io::Error> {
    summary.text().map_err(std::io::Error::other)
}

/// Writes `summary.json` atomically ([`write_atomic`]).
pub fn write_summary(dir: &Path, summary: &Summary) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    write_atomic(&dir.join("summary.json"), summary_text(summary)?.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A file system that takes `room` bytes and then reports a full disk.
    struct Small {
        bytes: Vec<u8>,
        room: usize,
    }

    impl RowTarget for Small {
        fn write_some(&mut self, bytes: &[u8]) -> std::io::Result<usize> {
            let k = bytes.len().min(self.room - self.bytes.len());
            if k == 0 {
                return Err(std::io::Error::from_raw_os_error(28));
            }
            self.bytes.extend_from_slice(&bytes[..k]);
            Ok(k)
        }

        fn truncate(&mut self, len: u64) -> std::io::Result<()> {
            self.bytes.truncate(len as usize);
            Ok(())
        }

        fn sync(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    /// On a full disk the file keeps whole rows only, and knows how many.
    #[test]
    fn a_full_disk_leaves_whole_rows_and_their_count() {
        for room in [0, 3, 4, 10, 11, 12, 25, 1000] {
            let mut f = RowFile::new(
                Small {
                    bytes: Vec::new(),
                    room,
                },
                Path::new("out/trajectory.csv"),
            );
            let mut result = f.push(b"t,x\n", f64::NAN);
            for k in 0..20 {
                if result.is_err() {
                    break;
                }
                result = f.push(format!("{k},{}\n", k * k).as_bytes(), k as f64);
                // Flush every few rows, as the run does.
                if k % 3 == 2 && result.is_ok() {
                    result = f.flush();
                }
            }
            if result.is_ok() {
                result = f.flush();
            }
            let text = String::from_utf8(f.target.bytes.clone()).unwrap();
            assert!(
                text.is_empty() || text.ends_with('\n'),
                "room {room}: {text:?}"
            );
            let lines = text.lines().count() as u64;
            assert_eq!(
                f.rows_on_disk(),
                lines.saturating_sub(1),
                "room {room}: {text:?}"
            );
            if room < 1000 {
                let e = result.expect_err("the disk is full").to_string();
                assert!(e.contains("out/trajectory.csv"), "{e}");
                assert!(e.contains("os error 28"), "{e}");
                // Every later write fails the same way.
                assert_eq!(f.push(b"1,1\n", 1.0).unwrap_err().to_string(), e);
                if lines > 1 {
                    assert_eq!(f.last_t_on_disk(), Some((lines - 2) as f64));
                }
            } else {
                assert_eq!(f.rows_on_disk(), 20);
                assert_eq!(f.last_t_on_disk(), Some(19.0));
            }
        }
    }

    /// `flush_rows` keeps the file at the given number of data rows.
    #[test]
    fn flush_rows_stops_at_the_limit() {
        let mut f = RowFile::new(
            Small {
                bytes: Vec::new(),
                room: 1000,
            },
            Path::new("lyapunov.csv"),
        );
        f.push(b"t,V\n", f64::NAN).unwrap();
        for k in 0..5 {
            f.push(format!("{k},1\n").as_bytes(), k as f64).unwrap();
        }
        f.flush_rows(3).unwrap();
        assert_eq!(f.rows_on_disk(), 3);
        assert_eq!(
            String::from_utf8_lossy(&f.target.bytes),
            "t,V\n0,1\n1,1\n2,1\n"
        );
        f.push(b"5,1\n", 5.0).unwrap();
        f.flush_rows(3).unwrap();
        assert_eq!(f.rows_on_disk(), 3);
        f.push(b"6,1\n", 6.0).unwrap();
        f.flush().unwrap();
        assert_eq!(f.rows_on_disk(), 4);
        assert_eq!(f.last_t_on_disk(), Some(6.0));
    }

    /// /dev/full takes nothing: no row is on the disk and the error names the errno.
    #[test]
    fn dev_full_takes_no_row() {
        let dev = Path::new("/dev/full");
        let file = std::fs::OpenOptions::new()
            .write(true)
            .open(dev)
            .expect("/dev/full exists on Linux");
        let mut f = RowFile::new(file, dev);
        f.push(b"t,x\n", f64::NAN).unwrap();
        f.push(b"0,1\n", 0.0).unwrap();
        let e = f.flush().expect_err("/dev/full is full").to_string();
        assert!(e.contains("/dev/full") && e.contains("os error 28"), "{e}");
        assert_eq!(f.rows_on_disk(), 0);
    }

    /// The atomic write replaces the file whole and leaves no temporary file; the reserve
    /// writes through its preallocated file.
    #[test]
    fn atomic_summary_writes() {
        let d = tempfile::tempdir().unwrap();
        let path = d.path().join("summary.json");
        let mut summary = crate::summary::example();
        write_summary(d.path(), &summary).unwrap();
        let reserve = SummaryReserve::new(d.path(), 4096);
        assert!(temp_path(&path).exists(), "the reserve is allocated");
        assert!(
            std::fs::read_to_string(&path)
                .unwrap()
                .contains("\"running\"")
        );
        summary.status = crate::summary::Status::Completed;
        reserve.write(d.path(), &summary).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(v["status"], "completed", "{text:?}");
        assert!(!temp_path(&path).exists());
        let names: Vec<_> = std::fs::read_dir(d.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, ["summary.json"]);
    }
}
