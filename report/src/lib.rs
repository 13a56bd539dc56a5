//! `coordinator report DIR`: one self-contained HTML page of a run or a sweep,
//! `DIR/report.html`.
//!
//! The page needs nothing but itself when opened: its data (trajectory.csv as text,
//! summary.json, the `check` verdict), its CSS and its JavaScript are inline, and the
//! script (`page.js`, written for this page, no library) draws the time series on a canvas:
//! pick nodes and signals, drag to zoom, events and the stop marker drawn where they
//! happened. A sweep's folder gets its case table instead. The page is plain data plus a
//! viewer, so what it shows is what the files hold: a script in the page writes the values
//! it parsed back into the page on request (`report.html#selftest`), which the tests compare
//! with trajectory.csv value for value in headless Chromium.
//!
//! Files: `page.rs` (the HTML around the data), `page.js`, `page.css`.

#![forbid(unsafe_code)]

mod page;

use std::path::{Path, PathBuf};

/// Why no report was written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// Neither a run's nor a sweep's folder (exit 2).
    #[error(
        "{}: neither trajectory.csv nor sweep.csv (expected the output directory of `coordinator run` or `coordinator sweep`)",
        .0.display()
    )]
    NoResults(PathBuf),
    /// A result file that cannot be read or is not what `run` writes (exit 1).
    #[error("{}: {source}", path.display())]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: not JSON: {source}", path.display())]
    Json {
        path: PathBuf,
        source: serde_json::Error,
    },
    /// The page cannot be written (exit 1).
    #[error("writing {}: {source}", path.display())]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
}

impl cosync_core::exit::ExitStatus for ReportError {
    fn exit_code(&self) -> u8 {
        match self {
            Self::NoResults(_) => cosync_core::exit::EXIT_BAD_INPUT,
            _ => cosync_core::exit::EXIT_FAILED,
        }
    }
}

/// What the page shows besides the result files.
#[derive(Debug, Default)]
pub struct Extras {
    /// The `check` report of the run's topology, when the caller has the topology.
    pub verdict: Option<String>,
}

fn read(path: &Path) -> Result<String, ReportError> {
    std::fs::read_to_string(path).map_err(|source| ReportError::Read {
        path: path.to_path_buf(),
        source,
    })
}

/// Writes `dir/report.html` for the run or sweep in `dir` and returns its path.
pub fn write(dir: &Path, extras: &Extras) -> Result<PathBuf, ReportError> {
    let trajectory = dir.join("trajectory.csv");
    let sweep = dir.join("sweep.csv");
    let html = if trajectory.is_file() {
        let summary_path = dir.join("summary.json");
        let summary = if summary_path.is_file() {
            let text = read(&summary_path)?;
            Some(
                serde_json::from_str::<serde_json::Value>(&text).map_err(|source| {
                    ReportError::Json {
                        path: summary_path.clone(),
                        source,
                    }
                })?,
            )
        } else {
            None
        };
        page::run_page(&read(&trajectory)?, summary.as_ref(), extras)
    } else if sweep.is_file() {
        page::sweep_page(dir, &read(&sweep)?)
    } else {
        return Err(ReportError::NoResults(dir.to_path_buf()));
    };
    let out = dir.join("report.html");
    std::fs::write(&out, html).map_err(|source| ReportError::Write {
        path: out.clone(),
        source,
    })?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_folder_without_results_is_bad_input() {
        let d = tempfile::tempdir().unwrap();
        let e = write(d.path(), &Extras::default()).unwrap_err();
        assert!(matches!(e, ReportError::NoResults(_)));
        use cosync_core::exit::ExitStatus;
        assert_eq!(e.exit_code(), cosync_core::exit::EXIT_BAD_INPUT);
    }

    #[test]
    fn a_run_page_holds_its_data_and_no_address_outside() {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(
            d.path().join("trajectory.csv"),
            "t,node1.y,node2.y\n0,1.5,-2\n0.1,1e-7,3\n",
        )
        .unwrap();
        std::fs::write(
            d.path().join("summary.json"),
            r#"{"topology": "x</script>", "status": "completed", "events": [{"t": 0.05, "action": "remove-edge 1"}]}"#,
        )
        .unwrap();
        let path = write(
            d.path(),
            &Extras {
                verdict: Some("Theorem 1 covers <this>".into()),
            },
        )
        .unwrap();
        let html = std::fs::read_to_string(path).unwrap();
        assert!(html.contains("0.1,1e-7,3"), "the CSV is embedded");
        assert!(html.contains("Theorem 1 covers &lt;this&gt;"));
        // The summary's text cannot end the script element early.
        assert_eq!(html.matches("</script>").count(), 2, "{html}");
        for outside in ["http://", "https://", "src=\"", "href=\"http", "@import"] {
            assert!(!html.contains(outside), "{outside} in the page");
        }
    }
}
