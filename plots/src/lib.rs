//! `coordinator plot DIR`: figures of a finished (or failed) run, drawn from
//! `DIR/trajectory.csv`, `DIR/lyapunov.csv` (when present) and `DIR/summary.json` into
//! `DIR/plots/` as PNG and SVG. The figures are listed in [`figures::STEMS`]: first plant
//! states, outputs `y_i`, errors `y_i − ȳ`, the sync error (log scale), control inputs `u_i`
//! and couplings `ρ_i`, disturbances `d_i` against the internal-model estimates `R_i ξ_i`,
//! edge signals `v_g`, `ϱ_g`, `η_g`, `κ_g`, dynamic edge states, adaptive gains, the Lyapunov
//! function, and with `--columns` the matching columns themselves. A figure that does not
//! apply is reported with the reason; a run that did not complete gets a marker where it
//! stopped; custom plants are marked in the legends.
//!
//! Files: `data.rs` (CSV, `--t-range`), `info.rs` (`summary.json`), `figures.rs` (what is
//! drawn and what is skipped), `decimate.rs` (samples to lines), `draw.rs` (plotters).
//!
//! Text is drawn with DejaVu Sans, embedded in the executable (`assets/fonts/`, licence in
//! `assets/fonts/LICENSE-DejaVu.txt`), so no font or system library is needed at run time.

mod data;
mod decimate;
mod draw;
mod figures;
mod heatmap;
mod info;
mod nodes;
mod summary;
pub mod sweep;
mod text;

// `is_gain`: which columns are adaptive gains, as the metrics name them.
use cosync_results::metrics;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use anyhow::{Context, bail};
use plotters::prelude::*;
use regex::Regex;

pub use data::{TRange, TRangeError};
pub use figures::Skip;
pub use info::{edges_json, nodes_json};
pub use nodes::{NodeSet, NodesError};

/// DejaVu Sans (Bitstream Vera licence, see assets/fonts/LICENSE-DejaVu.txt).
static DEJAVU_SANS: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// What to draw: everything by default.
#[derive(Debug, Default)]
pub struct Options {
    pub columns: Option<Regex>,
    pub t_range: Option<TRange>,
    /// `--nodes 1,3-5`: only these nodes' lines (the network's lines, such as the sync
    /// error, stay).
    pub nodes: Option<NodeSet>,
}

/// A `plot` option that cannot be used (exit code 2); the message names the option.
#[derive(Debug, thiserror::Error)]
pub enum OptionError {
    #[error("--columns {pattern:?}: {source}")]
    Columns {
        pattern: String,
        source: regex::Error,
    },
    #[error("--t-range: {0}")]
    TRange(#[source] TRangeError),
    #[error("--nodes {list:?}: {source}")]
    Nodes { list: String, source: NodesError },
}

impl Options {
    /// From the command-line strings; the error names the option.
    pub fn parse(
        columns: Option<&str>,
        t_range: Option<&str>,
        nodes: Option<&str>,
    ) -> Result<Self, OptionError> {
        let columns = columns
            .map(|c| {
                Regex::new(c).map_err(|source| OptionError::Columns {
                    pattern: c.to_string(),
                    source,
                })
            })
            .transpose()?;
        let t_range = t_range
            .map(|r| r.parse::<TRange>().map_err(OptionError::TRange))
            .transpose()?;
        let nodes = nodes
            .map(|n| {
                n.parse::<NodeSet>().map_err(|source| OptionError::Nodes {
                    list: n.to_string(),
                    source,
                })
            })
            .transpose()?;
        Ok(Self {
            columns,
            t_range,
            nodes,
        })
    }
}

/// What [`plot_dir`] did: the figures drawn and the ones skipped, with reasons.
#[derive(Debug)]
pub struct Report {
    /// `DIR/plots`.
    pub dir: PathBuf,
    /// Stems of the figures drawn, in order.
    pub drawn: Vec<&'static str>,
    /// Every file written (a PNG and an SVG per figure).
    pub files: Vec<PathBuf>,
    pub skipped: Vec<Skip>,
}

impl Report {
    /// The lines `plot` and `run --plot` print: one count, then one line per skipped figure.
    pub fn lines(&self) -> Vec<String> {
        let mut lines = vec![format!(
            "{} figure{} ({} files, PNG and SVG) in {}: {}",
            self.drawn.len(),
            if self.drawn.len() == 1 { "" } else { "s" },
            self.files.len(),
            self.dir.display(),
            if self.drawn.is_empty() {
                "none".to_string()
            } else {
                self.drawn.join(", ")
            }
        )];
        lines.extend(
            self.skipped
                .iter()
                .map(|s| format!("skipped {}.png: {}", s.stem, s.reason)),
        );
        lines
    }

    /// Prints [`Report::lines`] on stdout.
    pub fn print(&self) {
        for line in self.lines() {
            println!("{line}");
        }
    }
}

/// Why [`plot_dir`] drew nothing.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// No run in the directory (exit 2).
    #[error("{}: no trajectory.csv (expected the output directory of `coordinator run`)", .0.display())]
    NoRun(PathBuf),
    /// An option that cannot be used (exit 2).
    #[error(transparent)]
    Options(#[from] OptionError),
    /// `--t-range` leaves no record of this run (exit 2): `first` … `last` is the span of
    /// `path`.
    #[error(
        "--t-range {}:{} holds no record: {} spans t = {} … {}",
        range.lo.map_or(String::new(), |v| v.to_string()),
        range.hi.map_or(String::new(), |v| v.to_string()),
        path.display(),
        draw::format_tick(*first),
        draw::format_tick(*last)
    )]
    EmptyRange {
        range: TRange,
        path: PathBuf,
        first: f64,
        last: f64,
    },
    /// Reading the run's files or drawing failed (exit 1); the whole chain of causes.
    #[error("{0:#}")]
    Failed(#[from] anyhow::Error),
}

impl cosync_core::exit::ExitStatus for PlotError {
    fn exit_code(&self) -> u8 {
        match self {
            Self::Failed(_) => cosync_core::exit::EXIT_FAILED,
            _ => cosync_core::exit::EXIT_BAD_INPUT,
        }
    }
}

/// Registers the embedded font as plotters' `sans-serif` (once per process).
fn register_fonts() -> anyhow::Result<()> {
    static DONE: OnceLock<bool> = OnceLock::new();
    let ok = *DONE.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, DEJAVU_SANS).is_ok()
    });
    if ok {
        Ok(())
    } else {
        bail!("the embedded DejaVu Sans font could not be loaded")
    }
}

/// Draws the figures of the run in `dir` into `dir/plots/` and removes the files of the
/// figures that are skipped this time (so no stale figure is left beside the new ones).
pub fn plot_dir(dir: &Path, options: &Options) -> Result<Report, PlotError> {
    register_fonts()?;
    let tpath = dir.join("trajectory.csv");
    let mut trajectory = data::Table::read(&tpath)?;
    let (first, last) = {
        let t = trajectory
            .t()
            .map_err(|e| anyhow::anyhow!("{}: {e}", tpath.display()))?;
        match (t.first(), t.last()) {
            (Some(a), Some(b)) => (*a, *b),
            _ => return Err(anyhow::anyhow!("{}: no records to plot", tpath.display()).into()),
        }
    };
    let lpath = dir.join("lyapunov.csv");
    let mut lyapunov = if lpath.is_file() {
        Some(data::Table::read(&lpath)?)
    } else {
        None
    };
    let spath = dir.join("steps.csv");
    let mut steps = if spath.is_file() {
        Some(data::Table::read(&spath)?)
    } else {
        None
    };
    if let Some(range) = options.t_range {
        if let Some(s) = steps.as_mut() {
            s.restrict(range);
        }
        trajectory.restrict(range);
        if trajectory.t().map_or(true, <[f64]>::is_empty) {
            return Err(PlotError::EmptyRange {
                range,
                path: tpath,
                first,
                last,
            });
        }
        if let Some(l) = lyapunov.as_mut() {
            l.restrict(range);
        }
    }
    let mut info = info::read(dir);
    if let Some(s) = info.stop.as_mut()
        && s.t.is_nan()
    {
        // A summary without the stop time (a run still marked `running`): the last record.
        s.t = last;
    }
    // The stop marker belongs on the figures only when it lies in the plotted time range.
    let stop = info
        .stop
        .clone()
        .filter(|s| options.t_range.is_none_or(|r| r.contains(s.t)));
    // Event markers inside the plotted time range.
    let events: Vec<(f64, String)> = info
        .events
        .iter()
        .filter(|(t, _)| options.t_range.is_none_or(|r| r.contains(*t)))
        .cloned()
        .collect();
    if let Some(nodes) = &options.nodes {
        let n = trajectory
            .header
            .iter()
            .filter_map(|h| {
                h.split_once('.')?
                    .0
                    .strip_prefix("node")?
                    .parse::<usize>()
                    .ok()
            })
            .max()
            .unwrap_or(0);
        nodes.check(n).map_err(|source| OptionError::Nodes {
            list: nodes.to_string(),
            source,
        })?;
    }
    let (figs, skipped) = figures::select(&figures::Inputs {
        trajectory: &trajectory,
        lyapunov: lyapunov.as_ref(),
        steps: steps.as_ref(),
        info: &info,
        columns: options.columns.as_ref(),
        nodes: options.nodes.as_ref(),
    });
    let out = dir.join("plots");
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let mut files = Vec::new();
    for fig in &figs {
        let size = draw::size(fig, stop.as_ref());
        let png = out.join(format!("{}.png", fig.stem));
        draw::draw(
            BitMapBackend::new(&png, size).into_drawing_area(),
            fig,
            stop.as_ref(),
            &events,
            true,
        )
        .with_context(|| format!("drawing {}", png.display()))?;
        files.push(png);
        let svg = out.join(format!("{}.svg", fig.stem));
        draw::draw(
            SVGBackend::new(&svg, size).into_drawing_area(),
            fig,
            stop.as_ref(),
            &events,
            false,
        )
        .with_context(|| format!("drawing {}", svg.display()))?;
        files.push(svg);
    }
    // Every figure not drawn this time (skipped, or `columns` without --columns).
    for stem in figures::STEMS
        .iter()
        .filter(|s| figs.iter().all(|f| f.stem != **s))
    {
        for ext in ["png", "svg"] {
            let stale = out.join(format!("{stem}.{ext}"));
            if stale.is_file() {
                std::fs::remove_file(&stale)
                    .with_context(|| format!("removing the stale {}", stale.display()))?;
            }
        }
    }
    Ok(Report {
        dir: out,
        drawn: figs.iter().map(|f| f.stem).collect(),
        files,
        skipped,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn options_name_the_bad_option() {
        let e = Options::parse(Some("node[1"), None, None)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("--columns \"node[1\""), "{e}");
        let e = Options::parse(None, Some("5:1"), None)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("--t-range"), "{e}");
        let e = Options::parse(None, None, Some("3-1"))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("--nodes \"3-1\": the range"), "{e}");
        let o = Options::parse(Some(r"\.y$"), Some("1:"), Some("2")).unwrap();
        assert!(o.nodes.unwrap().contains(2));
        assert!(o.columns.unwrap().is_match("node1.y"));
        assert_eq!(o.t_range.unwrap().lo, Some(1.0));
    }

    #[test]
    fn the_report_counts_figures_and_lists_skips() {
        let r = Report {
            dir: PathBuf::from("out/plots"),
            drawn: vec!["y", "sync_error"],
            files: vec![PathBuf::new(); 4],
            skipped: vec![Skip {
                stem: "lyapunov",
                reason: "no Lyapunov function".into(),
            }],
        };
        assert_eq!(
            r.lines(),
            [
                "2 figures (4 files, PNG and SVG) in out/plots: y, sync_error",
                "skipped lyapunov.png: no Lyapunov function"
            ]
        );
    }
}
