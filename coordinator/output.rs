//! Result files: `trajectory.csv` (one row per recorded step, numbers in shortest round-trip
//! form), `lyapunov.csv` (`t,V` per record, when Theorem 1's or Theorem 2's Lyapunov function
//! applies) and `summary.json`. Rows are written whole and flushed, so a run that stops early
//! leaves parseable files holding every completed record.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use cosync::record::{Layout, RecordSink};

use crate::metrics::{Metrics, MetricsSpec};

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

/// Writes `trajectory.csv` (and `lyapunov.csv`) and feeds the metrics; the files are created
/// when the run knows its layout.
pub struct Trajectory {
    dir: PathBuf,
    spec: MetricsSpec,
    out: Option<BufWriter<File>>,
    lyapunov: Option<BufWriter<File>>,
    line: String,
    pub metrics: Option<Metrics>,
    pub rows: u64,
    /// The step h, so that `t` is written as the decimal `k·h` ([`cosync::record::time_text`]).
    h: Option<f64>,
}

/// Writes the `t` of step `step`: the decimal `k·h` when h is known, else the f64 itself.
fn time(buf: &mut String, step: u64, t: f64, h: Option<f64>) {
    match h {
        Some(h) if step <= u64::MAX / 2 => buf.push_str(&cosync::record::time_text(2 * step, h)),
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

    /// Flushes what is written so far.
    pub fn flush(&mut self) -> std::io::Result<()> {
        if let Some(o) = self.lyapunov.as_mut() {
            o.flush()?;
        }
        match self.out.as_mut() {
            Some(o) => o.flush(),
            None => Ok(()),
        }
    }
}

impl RecordSink for Trajectory {
    fn begin(&mut self, layout: &Layout) -> Result<(), String> {
        let path = self.path();
        let io = |e: std::io::Error| format!("{}: {e}", path.display());
        std::fs::create_dir_all(&self.dir).map_err(io)?;
        let mut out = BufWriter::with_capacity(1 << 16, File::create(&path).map_err(io)?);
        writeln!(out, "{}", layout.columns().join(",")).map_err(io)?;
        self.out = Some(out);
        self.line = String::with_capacity(32 * (layout.width + 1));
        let metrics = Metrics::new(layout, &self.spec);
        let lpath = self.lyapunov_path();
        let io = |e: std::io::Error| format!("{}: {e}", lpath.display());
        if metrics.has_lyapunov() {
            let mut l = BufWriter::new(File::create(&lpath).map_err(io)?);
            writeln!(l, "t,V").map_err(io)?;
            self.lyapunov = Some(l);
        } else {
            // A stale file from an earlier run into the same directory would be misread.
            match std::fs::remove_file(&lpath) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(io(e)),
                _ => {}
            }
        }
        self.metrics = Some(metrics);
        Ok(())
    }

    fn record(&mut self, step: u64, t: f64, values: &[f64]) -> Result<(), String> {
        let Some(out) = self.out.as_mut() else {
            return Err("internal: record before begin".into());
        };
        self.line.clear();
        time(&mut self.line, step, t, self.h);
        for &v in values {
            self.line.push(',');
            number(&mut self.line, v);
        }
        self.line.push('\n');
        out.write_all(self.line.as_bytes())
            .map_err(|e| format!("{}: {e}", self.dir.join("trajectory.csv").display()))?;
        self.rows += 1;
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
            l.write_all(self.line.as_bytes())
                .map_err(|e| format!("{}: {e}", self.dir.join("lyapunov.csv").display()))?;
        }
        Ok(())
    }
}

impl Drop for Trajectory {
    fn drop(&mut self) {
        let _ = self.flush();
    }
}

/// Writes `summary.json` (pretty, numbers round-trip exactly).
pub fn write_summary(dir: &Path, summary: &serde_json::Value) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    let text = serde_json::to_string_pretty(summary).map_err(std::io::Error::other)?;
    std::fs::write(dir.join("summary.json"), text + "\n")
}
