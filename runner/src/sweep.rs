//! `coordinator sweep`: the cartesian product of `--set` values (and `--seeds`), every case
//! validated before any runs, each case a `coordinator run` of its own into `DIR/<case>` (so a
//! case's results are exactly a single run's, byte for byte), `--jobs` at a time, and
//! `DIR/sweep.csv`: one row per case with its parameters and the metrics of its summary.json.
//! A case whose folder already holds a completed run is not run again.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use crate::load::Source;
use crate::overrides::Set;

/// A sweep: the topology, the swept overrides, and how to run the cases.
#[derive(Clone, Debug)]
pub struct SweepOptions {
    /// Topology file (TOML).
    pub topology: PathBuf,
    /// `KEY.PATH=V1,V2,…` or `KEY.PATH=A..B:N` (N evenly spaced values from A to B), the key as
    /// for `run --set`: the cases are the cartesian product.
    pub set: Vec<String>,
    /// Seeds `A..B` (inclusive) or `S1,S2,…`: one case per seed of every combination.
    pub seeds: Option<String>,
    /// Cases run at the same time (at least 1).
    pub jobs: u64,
    /// Run every case in-process.
    pub in_process: bool,
    /// Override the number of steps of every case.
    pub steps: Option<u64>,
    /// The sweep's folder: one folder per case and sweep.csv.
    pub out: PathBuf,
    /// The `coordinator` executable that runs each case (`coordinator run`), so that a
    /// case's results are exactly a single run's.
    pub coordinator: PathBuf,
    /// Show a progress bar on stderr (only on a terminal): the command line's choice.
    pub progress_bar: bool,
}

/// How a sweep went: its cases, how many failed or were done already, and its sweep.csv.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SweepReport {
    pub cases: usize,
    pub failed: usize,
    /// Cases whose folder already held a completed run.
    pub skipped: usize,
    pub csv: PathBuf,
}

impl std::fmt::Display for SweepReport {
    /// `coordinator sweep`'s closing line.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} cases: {} completed ({} already done), {} failed; {}",
            self.cases,
            self.cases - self.failed,
            self.skipped,
            self.failed,
            self.csv.display()
        )
    }
}

/// Most cases a sweep runs: each case is a whole run with its own folder, so a count beyond
/// this is a typo, and it is refused before a value or a case is allocated.
pub const MAX_CASES: usize = 100_000;

/// One swept key and its values as text (TOML values).
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    pub key: String,
    pub values: Vec<String>,
}

/// Why a `--set` or `--seeds` of a sweep cannot be read (exit code 2).
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    #[error("--set {arg}: {why}")]
    Set { arg: String, why: String },
    #[error("--seeds {arg}: expected A..B (inclusive) or a list S1,S2,…")]
    Seeds { arg: String },
    /// A case whose overrides do not apply.
    #[error("case {case}: {error}")]
    Case {
        case: String,
        error: crate::overrides::OverrideError,
    },
    /// A case whose `[[event]]`s cannot be run.
    #[error("case {case}: {error}")]
    Events {
        case: String,
        error: crate::events::EventError,
    },
    #[error("{path}: {error}")]
    Io { path: String, error: std::io::Error },
    #[error(transparent)]
    Load(#[from] crate::load::LoadError),
    #[error(
        "{count} cases (the product of every --set's values and --seeds): a sweep runs at most {MAX_CASES}"
    )]
    TooMany { count: String },
}

impl cosync_core::exit::ExitStatus for SweepError {
    fn exit_code(&self) -> u8 {
        cosync_core::exit::EXIT_BAD_INPUT
    }
}

/// Refuses a product of axes and seeds above [`MAX_CASES`], computed without overflow.
pub fn check_case_count(axes: &[Axis], seeds: &[u64]) -> Result<usize, SweepError> {
    let mut count: u128 = seeds.len().max(1) as u128;
    for a in axes {
        count = count.saturating_mul(a.values.len() as u128);
    }
    if count > MAX_CASES as u128 {
        return Err(SweepError::TooMany {
            count: count.to_string(),
        });
    }
    Ok(count as usize)
}

/// `KEY=V1,V2` or `KEY=A..B:N`.
pub fn parse_axis(arg: &str) -> Result<Axis, SweepError> {
    let bad = |why: &str| SweepError::Set {
        arg: arg.to_string(),
        why: why.to_string(),
    };
    let (key, values) = arg
        .split_once('=')
        .ok_or_else(|| bad("expected KEY.PATH=V1,V2,… or KEY.PATH=A..B:N"))?;
    let (key, values) = (key.trim(), values.trim());
    if key.is_empty() || values.is_empty() {
        return Err(bad("expected a non-empty key and values"));
    }
    let values = if let Some((range, n)) = values.split_once(':')
        && let Some((a, b)) = range.split_once("..")
    {
        let num = |s: &str| s.trim().parse::<f64>().ok().filter(|v| v.is_finite());
        let (Some(a), Some(b), Ok(n)) = (num(a), num(b), n.trim().parse::<usize>()) else {
            return Err(bad("expected A..B:N with numbers A, B and a count N ≥ 2"));
        };
        if n < 2 {
            return Err(bad("expected a count N ≥ 2 in A..B:N"));
        }
        if n > MAX_CASES {
            return Err(bad(&format!(
                "{n} values: a sweep runs at most {MAX_CASES} cases"
            )));
        }
        (0..n)
            .map(|i| {
                let v = a + (b - a) * i as f64 / (n - 1) as f64;
                // Twelve significant digits: 0.3, not 0.30000000000000004.
                let v: f64 = format!("{v:.11e}").parse().unwrap_or(v);
                format!("{v:?}")
            })
            .collect()
    } else if values.starts_with('[') || values.starts_with('{') {
        vec![values.to_string()]
    } else {
        values.split(',').map(|v| v.trim().to_string()).collect()
    };
    if values.iter().any(String::is_empty) {
        return Err(bad("empty value in the list"));
    }
    Ok(Axis {
        key: key.to_string(),
        values,
    })
}

/// `A..B` or `S1,S2`.
pub fn parse_seeds(arg: &str) -> Result<Vec<u64>, SweepError> {
    let bad = || SweepError::Seeds {
        arg: arg.to_string(),
    };
    if let Some((a, b)) = arg.split_once("..") {
        let (a, b) = (
            a.trim().parse::<u64>().map_err(|_| bad())?,
            b.trim().parse::<u64>().map_err(|_| bad())?,
        );
        if a > b || b - a >= 100_000 {
            return Err(bad());
        }
        Ok((a..=b).collect())
    } else {
        arg.split(',')
            .map(|s| s.trim().parse::<u64>().map_err(|_| bad()))
            .collect()
    }
}

/// One case: its folder name and its overrides.
#[derive(Clone, Debug, PartialEq)]
pub struct Case {
    pub name: String,
    /// (key, value) per axis, then `seed` if seeds are swept.
    pub params: Vec<(String, String)>,
    pub seed: Option<u64>,
}

/// A short, readable name for a key: its last segment, unless another axis has the same.
fn short_names(axes: &[Axis]) -> Vec<String> {
    let last = |k: &str| k.rsplit('.').next().unwrap_or(k).to_string();
    axes.iter()
        .map(|a| {
            let short = last(&a.key);
            if axes.iter().filter(|b| last(&b.key) == short).count() > 1 {
                a.key.clone()
            } else {
                short
            }
        })
        .collect()
}

fn clean(text: &str) -> String {
    text.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "._-+".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// The cartesian product of the axes (the first axis varies slowest), then seeds.
pub fn cases(axes: &[Axis], seeds: &[u64]) -> Vec<Case> {
    let names = short_names(axes);
    let mut out: Vec<Vec<(String, String)>> = vec![Vec::new()];
    for a in axes {
        out = out
            .into_iter()
            .flat_map(|prefix| {
                a.values.iter().map(move |v| {
                    let mut p = prefix.clone();
                    p.push((a.key.clone(), v.clone()));
                    p
                })
            })
            .collect();
    }
    let seeds: Vec<Option<u64>> = if seeds.is_empty() {
        vec![None]
    } else {
        seeds.iter().copied().map(Some).collect()
    };
    out.into_iter()
        .flat_map(|params| {
            let names = names.clone();
            seeds.iter().map(move |&seed| {
                let mut parts: Vec<String> = params
                    .iter()
                    .zip(&names)
                    .map(|((_, v), n)| format!("{n}={}", clean(v)))
                    .collect();
                if let Some(s) = seed {
                    parts.push(format!("seed={s}"));
                }
                let name = if parts.is_empty() {
                    "case".to_string()
                } else {
                    parts.join(",")
                };
                Case {
                    name,
                    params: params.clone(),
                    seed,
                }
            })
        })
        .collect()
}

impl Case {
    fn sets(&self) -> Vec<Set> {
        let mut sets: Vec<Set> = self.seed.map(Set::seed).into_iter().collect();
        for (k, v) in &self.params {
            sets.push(Set {
                path: k.clone(),
                value: v.clone(),
                origin: format!("--set {k}={v}"),
            });
        }
        sets
    }

    fn run_args(&self, args: &SweepOptions, dir: &Path) -> Vec<String> {
        let mut a = vec![
            "run".to_string(),
            args.topology.display().to_string(),
            "-q".into(),
            "--out".into(),
            dir.display().to_string(),
        ];
        if let Some(s) = self.seed {
            a.extend(["--seed".into(), s.to_string()]);
        }
        for (k, v) in &self.params {
            a.extend(["--set".into(), format!("{k}={v}")]);
        }
        if args.in_process {
            a.push("--in-process".into());
        }
        if let Some(s) = args.steps {
            a.extend(["--steps".into(), s.to_string()]);
        }
        a
    }
}

/// What a case's run left: its summary.json, if it completed; else the error.
fn finished(dir: &Path) -> Option<serde_json::Value> {
    let text = std::fs::read_to_string(dir.join("summary.json")).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    (v["status"] == "completed").then_some(v)
}

/// The metric columns of sweep.csv and how to read them off a summary.json.
fn metric_columns(summaries: &[Option<serde_json::Value>]) -> Vec<(String, Vec<String>)> {
    let mut cols: Vec<(String, Vec<String>)> = Vec::new();
    let mut push = |name: String, path: Vec<String>| {
        if !cols.iter().any(|(n, _)| *n == name) {
            cols.push((name, path));
        }
    };
    for s in summaries.iter().flatten() {
        if let Some(at) = s["sync_error_at"].as_object() {
            let mut ts: Vec<(f64, &String)> = at
                .keys()
                .filter_map(|k| k.parse::<f64>().ok().map(|t| (t, k)))
                .collect();
            ts.sort_by(|a, b| a.0.total_cmp(&b.0));
            for (_, k) in ts {
                push(
                    format!("sync_error_at_{k}"),
                    vec!["sync_error_at".into(), k.clone()],
                );
            }
        }
        push("sync_error_final".into(), vec!["sync_error_final".into()]);
        if let Some(o) = s.as_object() {
            let mut keys: Vec<&String> = o
                .keys()
                .filter(|k| k.starts_with("settles_below"))
                .collect();
            keys.sort();
            for k in keys {
                push(k.clone(), vec![k.clone()]);
            }
        }
        if let Some(g) = s["gains_final"].as_object() {
            for k in g.keys() {
                push(
                    format!("gain_final.{k}"),
                    vec!["gains_final".into(), k.clone()],
                );
            }
        }
        push(
            "lyapunov_max_increase".into(),
            vec!["lyapunov".into(), "max_increase".into()],
        );
    }
    cols
}

fn csv_field(text: &str) -> String {
    if text.contains([',', '"', '\n']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}

fn number(v: &serde_json::Value) -> String {
    match v {
        serde_json::Value::Number(n) => n
            .as_f64()
            .map(|x| ryu::Buffer::new().format(x).to_string())
            .unwrap_or_default(),
        _ => String::new(),
    }
}

/// How one case ended.
#[derive(Clone, Debug)]
struct Ran {
    status: String,
    error: String,
    summary: Option<serde_json::Value>,
    skipped: bool,
}

/// Runs the sweep of `args` (see the module's description); `Err` is bad input found before
/// any case ran, or a sweep.csv that cannot be written. Failed cases are rows of sweep.csv.
pub fn sweep(args: &SweepOptions) -> Result<SweepReport, SweepError> {
    sweep_with(args, &|case, dir| {
        run_case(&args.coordinator, case, args, dir)
    })
}

/// [`sweep`] with every case run in this process through [`crate::run()`] (the function
/// `coordinator run` calls, so each case's folder holds the same files), for a caller with
/// no `coordinator` executable at hand (the Python package); `args.coordinator` is not used.
/// A multi-process case still starts its participants as processes.
pub fn sweep_here(args: &SweepOptions) -> Result<SweepReport, SweepError> {
    sweep_with(args, &|case, dir| run_case_here(case, args, dir))
}

fn sweep_with(
    args: &SweepOptions,
    run: &(dyn Fn(&Case, &Path) -> Ran + Sync),
) -> Result<SweepReport, SweepError> {
    let axes: Vec<Axis> = args
        .set
        .iter()
        .map(|s| parse_axis(s))
        .collect::<Result<_, _>>()?;
    let seeds = args
        .seeds
        .as_deref()
        .map(parse_seeds)
        .transpose()?
        .unwrap_or_default();
    check_case_count(&axes, &seeds)?;
    let cases = cases(&axes, &seeds);
    // Every case is validated before any runs.
    let source = Source::read(Some(&args.topology), None)?;
    for c in &cases {
        let topology =
            crate::overrides::parse(&source, &c.sets()).map_err(|error| SweepError::Case {
                case: c.name.clone(),
                error,
            })?;
        if let Err(error) = crate::events::plan(
            &source,
            &c.sets(),
            &topology,
            args.steps.unwrap_or(topology.simulation.steps),
        ) {
            return Err(SweepError::Events {
                case: c.name.clone(),
                error,
            });
        }
    }
    std::fs::create_dir_all(&args.out).map_err(|error| SweepError::Io {
        path: args.out.display().to_string(),
        error,
    })?;
    let results: Mutex<Vec<Option<Ran>>> = Mutex::new(vec![None; cases.len()]);
    let next = AtomicUsize::new(0);
    let bar = indicatif::ProgressBar::new(cases.len() as u64);
    if !args.progress_bar || !std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    } else if let Ok(style) =
        indicatif::ProgressStyle::with_template("case {pos}/{len} [{bar:40}] eta {eta} {msg}")
    {
        bar.set_style(style.progress_chars("=> "));
    }
    std::thread::scope(|scope| {
        for _ in 0..args.jobs.min(cases.len() as u64).max(1) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(case) = cases.get(i) else { break };
                    let dir = args.out.join(&case.name);
                    let ran = if let Some(summary) = finished(&dir) {
                        Ran {
                            status: "completed".into(),
                            error: String::new(),
                            summary: Some(summary),
                            skipped: true,
                        }
                    } else {
                        run(case, &dir)
                    };
                    bar.set_message(case.name.clone());
                    bar.inc(1);
                    if let Ok(mut r) = results.lock() {
                        r[i] = Some(ran);
                    }
                }
            });
        }
    });
    bar.finish_and_clear();
    let results: Vec<Ran> = results
        .into_inner()
        .unwrap_or_default()
        .into_iter()
        .map(|r| {
            r.unwrap_or(Ran {
                status: "failed".into(),
                error: "not run".into(),
                summary: None,
                skipped: false,
            })
        })
        .collect();
    let csv = sweep_csv(&axes, !seeds.is_empty(), &cases, &results);
    let path = args.out.join("sweep.csv");
    std::fs::write(&path, csv).map_err(|error| SweepError::Io {
        path: path.display().to_string(),
        error,
    })?;
    let failed = results.iter().filter(|r| r.status != "completed").count();
    let skipped = results.iter().filter(|r| r.skipped).count();
    Ok(SweepReport {
        cases: cases.len(),
        failed,
        skipped,
        csv: path,
    })
}

fn run_case(exe: &Path, case: &Case, args: &SweepOptions, dir: &Path) -> Ran {
    let started = std::time::Instant::now();
    let output = Command::new(exe)
        .args(case.run_args(args, dir))
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .output();
    let wall = started.elapsed().as_secs_f64();
    match output {
        Ok(o) if o.status.success() => Ran {
            status: "completed".into(),
            error: String::new(),
            summary: finished(dir),
            skipped: false,
        },
        Ok(o) => {
            let err = String::from_utf8_lossy(&o.stderr);
            let line = err
                .lines()
                .rev()
                .find(|l| l.starts_with("error"))
                .or_else(|| err.lines().last())
                .unwrap_or("")
                .to_string();
            let summary = std::fs::read_to_string(dir.join("summary.json"))
                .ok()
                .and_then(|t| serde_json::from_str(&t).ok());
            Ran {
                status: "failed".into(),
                error: if line.is_empty() {
                    format!("exit {:?} after {wall:.1} s", o.status.code())
                } else {
                    line
                },
                summary,
                skipped: false,
            }
        }
        Err(e) => Ran {
            status: "failed".into(),
            error: format!("cannot start {}: {e}", exe.display()),
            summary: None,
            skipped: false,
        },
    }
}

fn run_case_here(case: &Case, args: &SweepOptions, dir: &Path) -> Ran {
    let failed = |error: String| Ran {
        status: "failed".into(),
        error,
        summary: std::fs::read_to_string(dir.join("summary.json"))
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok()),
        skipped: false,
    };
    let scenario = match crate::Scenario::read(Some(&args.topology), None, case.sets()) {
        Ok(s) => s,
        Err(e) => return failed(format!("error: {e}")),
    };
    let options = crate::RunOptions {
        mode: if args.in_process {
            crate::Mode::InProcess
        } else {
            crate::Mode::MultiProcess
        },
        output: crate::Output::Dir(dir.to_path_buf()),
        steps: args.steps,
        ..crate::RunOptions::default()
    };
    match crate::run(&scenario, &options, &mut ()) {
        Ok(report) if report.status() == crate::Status::Completed => Ran {
            status: "completed".into(),
            error: String::new(),
            summary: finished(dir),
            skipped: false,
        },
        Ok(report) => failed(format!(
            "error: {}",
            report
                .summary
                .end
                .and_then(|e| e.error)
                .unwrap_or_else(|| format!("{:?}", report.summary.status).to_lowercase())
        )),
        Err(e) => failed(format!("error: {e}")),
    }
}

fn sweep_csv(axes: &[Axis], seeds: bool, cases: &[Case], results: &[Ran]) -> String {
    let summaries: Vec<Option<serde_json::Value>> =
        results.iter().map(|r| r.summary.clone()).collect();
    let metrics = metric_columns(&summaries);
    let mut header = vec!["case".to_string()];
    header.extend(axes.iter().map(|a| a.key.clone()));
    if seeds {
        header.push("seed".into());
    }
    header.extend(["status".into(), "wall_s".into()]);
    header.extend(metrics.iter().map(|(n, _)| n.clone()));
    header.push("error".into());
    let mut out = header
        .iter()
        .map(|h| csv_field(h))
        .collect::<Vec<_>>()
        .join(",");
    out.push('\n');
    for (c, r) in cases.iter().zip(results) {
        let mut row = vec![csv_field(&c.name)];
        row.extend(c.params.iter().map(|(_, v)| csv_field(v)));
        if seeds {
            row.push(c.seed.map(|s| s.to_string()).unwrap_or_default());
        }
        row.push(r.status.clone());
        let s = r.summary.as_ref();
        row.push(s.map(|s| number(&s["wall_s"])).unwrap_or_default());
        for (_, path) in &metrics {
            let v = s.map(|s| path.iter().fold(s, |v, k| &v[k.as_str()]));
            row.push(v.map(number).unwrap_or_default());
        }
        row.push(csv_field(&r.error));
        out.push_str(&row.join(","));
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axes_lists_ranges_and_the_product() {
        let a = parse_axis("node_defaults.controller.gamma=0.5,1,2").unwrap();
        assert_eq!(a.values, ["0.5", "1", "2"]);
        let b = parse_axis("graph.edges[1].weight=0..1:3").unwrap();
        assert_eq!(b.values, ["0.0", "0.5", "1.0"]);
        assert!(parse_axis("x=1..2:1").is_err());
        assert!(parse_axis("novalue").is_err());
        assert_eq!(parse_seeds("1..3").unwrap(), [1, 2, 3]);
        assert_eq!(parse_seeds("4,9").unwrap(), [4, 9]);
        assert!(parse_seeds("3..1").is_err());
        let cs = cases(&[a, b], &[7, 8]);
        assert_eq!(cs.len(), 18);
        assert_eq!(cs[0].name, "gamma=0.5,weight=0.0,seed=7");
        assert_eq!(cs[17].name, "gamma=2,weight=1.0,seed=8");
    }

    #[test]
    fn case_counts_are_capped_before_anything_is_allocated() {
        assert!(parse_axis("simulation.seed=1..1000000000:1000000000").is_err());
        let wide = parse_axis("x=0..1:1000").unwrap();
        assert!(check_case_count(std::slice::from_ref(&wide), &[1, 2]).is_ok());
        let too_many = check_case_count(&[wide.clone(), wide.clone()], &[1]);
        assert!(matches!(too_many, Err(SweepError::TooMany { .. })));
        // A product that overflows u64 is refused, not wrapped.
        let axes = vec![wide; 8];
        assert!(check_case_count(&axes, &[1]).is_err());
    }
}
