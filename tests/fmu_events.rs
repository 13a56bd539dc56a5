//! FMU events (docs/methods.md, "Events"; docs/fmi.md) with the Van der Pol FMU as a node
//! plant: with a scheduled bias (tests/fmus/vdp.c `-DTIME_EVENTS`: time events at t = 1.3 and
//! 2.7, the second halving x2) and with a relay (`-DSTATE_EVENTS`: a state event where x1
//! crosses 0). With h = 0.03 no event is on the grid, so the step that contains each is cut
//! there; rows stay on the grid, the events are in summary.json, and both run modes write the
//! same bytes. FMPy's CVode run of the same FMU is the reference (`needs_python_fmpy_…`).

use std::path::{Path, PathBuf};

use crate::fmu::fmus;
use crate::util::run_ok;

/// The one-node open-loop topology of `fmu` with `extra` lines in `[simulation]` and `plant`
/// keys after the FMU's.
pub(crate) fn timed(dir: &Path, name: &str, fmu: &str, extra: &str, plant: &str) -> PathBuf {
    let path = dir.join(format!("{name}.toml"));
    let fmu = fmus().join(fmu);
    std::fs::write(
        &path,
        format!(
            "[simulation]\nh = 0.03\nt_end = 3.99\nrecord_every = 1\n{extra}\n[graph]\nnodes = 1\nedges = []\n[[node]]\nid = 1\nplant = {{ model = \"fmu\", path = \"{}\", input = \"u\", output = \"y\"{plant} }}\n",
            fmu.display()
        ),
    )
    .unwrap();
    path
}

/// The arguments that run `topo` into `dir`, `--in-process` or multi-process.
pub(crate) fn run_args(topo: &Path, dir: &Path, in_process: bool) -> Vec<String> {
    let mut args = vec![
        "run".to_string(),
        topo.display().to_string(),
        "-q".into(),
        "--out".into(),
        dir.display().to_string(),
    ];
    if in_process {
        args.push("--in-process".into());
    }
    args
}

/// Runs `topo` into `dir`, `--in-process` or multi-process.
pub(crate) fn run_into(topo: &Path, dir: &Path, in_process: bool) {
    run_ok(&run_args(topo, dir, in_process));
}

/// The last row's `node1.y` of the run in `dir`.
pub(crate) fn last_y(dir: &Path) -> f64 {
    let (header, rows) = crate::util::read_csv(dir);
    let y = header.iter().position(|c| c == "node1.y").unwrap();
    rows.last().unwrap()[y]
}

/// Runs `fmu` open-loop with `events = "ignore"` (in-process); asserts that it has no
/// events and returns its last y.
pub(crate) fn ignored_last_y(tmp: &Path, fmu: &str) -> f64 {
    let topo = timed(tmp, "ignored", fmu, "", ", events = \"ignore\"");
    let dir = tmp.join("ignored");
    run_into(&topo, &dir, true);
    assert!(events(&dir).is_empty(), "{fmu}: events although ignored");
    last_y(&dir)
}

/// FMPy's (t, y) rows of `fmu` in the CSV `text` tests/fmus/fmpy_check.py wrote.
pub(crate) fn fmpy_rows(text: &str, fmu: &str) -> Vec<[f64; 2]> {
    (text.lines().skip(1))
        .filter_map(|l| l.strip_prefix(&format!("{fmu},")))
        .map(|l| {
            let (t, y) = l.split_once(',').unwrap();
            [t.parse().unwrap(), y.parse().unwrap()]
        })
        .collect()
}

/// FMPy's events: the times it records twice (before and after); the later row is after it.
pub(crate) fn fmpy_events(fmpy: &[[f64; 2]]) -> Vec<f64> {
    (fmpy.windows(2))
        .filter(|w| w[0][0] == w[1][0])
        .map(|w| w[0][0])
        .collect()
}

/// The largest |Δy| between the rows of the run in `dir` and FMPy's last row at each row's
/// time (after its event, as cosync's row is).
pub(crate) fn worst_against_fmpy(dir: &Path, fmpy: &[[f64; 2]], fmu: &str) -> f64 {
    let (header, rows) = crate::util::read_csv(dir);
    let y = header.iter().position(|c| c == "node1.y").unwrap();
    let mut worst: f64 = 0.0;
    for row in &rows {
        let reference = (fmpy.iter().rev())
            .find(|f| (f[0] - row[0]).abs() < 1e-9)
            .unwrap_or_else(|| panic!("{fmu}: FMPy has no row at t = {}", row[0]));
        worst = worst.max((row[y] - reference[1]).abs());
    }
    worst
}

/// summary.json's `element_events` as (t, participant).
pub(crate) fn events(dir: &Path) -> Vec<(f64, String)> {
    let text = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    let summary: serde_json::Value = serde_json::from_str(&text).unwrap();
    summary["element_events"]
        .as_array()
        .map(|a| {
            a.iter()
                .map(|e| {
                    (
                        e["t"].as_f64().unwrap(),
                        e["participant"].as_str().unwrap().to_string(),
                    )
                })
                .collect()
        })
        .unwrap_or_default()
}

/// Runs `topo` in both modes; asserts the same trajectory bytes and events, and rows on the
/// grid of h = 0.03 only; returns the multi-process run's folder.
pub(crate) fn both_modes(tmp: &Path, name: &str, topo: &Path) -> PathBuf {
    let (a, b) = (
        tmp.join(format!("{name}-mp")),
        tmp.join(format!("{name}-ip")),
    );
    run_into(topo, &a, false);
    run_into(topo, &b, true);
    let bytes = |d: &Path| std::fs::read(d.join("trajectory.csv")).unwrap();
    assert!(
        bytes(&a) == bytes(&b),
        "{name}: multi-process and --in-process trajectories differ"
    );
    assert_eq!(events(&a), events(&b), "{name}: events differ by mode");
    let (_, rows) = crate::util::read_csv(&a);
    assert_eq!(
        rows.len(),
        134,
        "{name}: one row per grid time 0, 0.03, …, 3.99"
    );
    for (k, row) in rows.iter().enumerate() {
        assert!(
            (row[0] - k as f64 * 0.03).abs() < 1e-9,
            "{name}: row {k} at t = {} is off the grid",
            row[0]
        );
    }
    a
}

#[test]
fn fmu_time_events_cut_the_step_and_run_the_same_bytes_in_both_modes() {
    let tmp = tempfile::tempdir().unwrap();
    let expected = vec![(1.3, "node1".to_string()), (2.7, "node1".to_string())];
    let mut ys = Vec::new();
    for (fmu, extra) in [
        ("timed2.fmu", ""),
        ("timed3.fmu", ""),
        (
            "timed2.fmu",
            "method = \"dopri5\"\nrtol = 1e-8\natol = 1e-8",
        ),
    ] {
        let name = format!("{}-{}", &fmu[..6], extra.len());
        let topo = timed(tmp.path(), &name, fmu, extra, "");
        let dir = both_modes(tmp.path(), &name, &topo);
        assert_eq!(events(&dir), expected, "{name}");
        ys.push(last_y(&dir));
    }
    // FMI 2.0 and 3.0 builds of one model are the same run.
    assert_eq!(ys[0], ys[1]);
    // RK4 with the steps cut at the events agrees with dopri5 at 1e-8.
    assert!(
        (ys[0] - ys[2]).abs() < 1e-5,
        "rk4 {} vs dopri5 {}",
        ys[0],
        ys[2]
    );
    // `events = "ignore"` keeps the bias at 0 and x2 unhalved: another run, no events.
    assert!((ignored_last_y(tmp.path(), "timed2.fmu") - ys[0]).abs() > 1e-2);
}

#[test]
fn fmu_state_events_are_located_by_rejecting_the_step_in_both_modes() {
    let tmp = tempfile::tempdir().unwrap();
    let mut at = Vec::new();
    for (fmu, extra) in [
        ("relay2.fmu", ""),
        ("relay3.fmu", ""),
        (
            "relay2.fmu",
            "method = \"dopri5\"\nrtol = 1e-8\natol = 1e-8",
        ),
    ] {
        let name = format!("{}-{}", &fmu[..6], extra.len());
        let topo = timed(tmp.path(), &name, fmu, extra, "");
        let dir = both_modes(tmp.path(), &name, &topo);
        let found = events(&dir);
        assert_eq!(found.len(), 1, "{name}: {found:?}");
        assert_eq!(found[0].1, "node1");
        at.push(found[0].0);
    }
    // x1 crosses 0 once before t = 3.99, between the grid times 1.95 and 1.98.
    assert!(at[0] > 1.95 && at[0] < 1.98, "{at:?}");
    assert_eq!(at[0], at[1], "FMI 2.0 and 3.0 builds of one model");
    assert!((at[0] - at[2]).abs() < 1e-7, "rk4 vs dopri5: {at:?}");
}

/// The time-event FMU at node 1 beside a built-in Van der Pol at node 2, whose ν is set to 2
/// at t = 0.69 and whose x1 gets an impulse at t = 1.98 (neither on a row: rows
/// every 0.3): both modes give the same bytes with RK4 and `dopri5`, the FMU's events are
/// where they are without the scheduled ones, and with `dopri5` a step ends at each
/// scheduled event's time.
#[test]
fn fmu_events_with_scheduled_events_run_the_same_bytes_in_both_modes() {
    let tmp = tempfile::tempdir().unwrap();
    let fmu = fmus().join("timed2.fmu");
    for (name, method) in [
        ("rk4", ""),
        ("dopri5", "method = \"dopri5\"\nrtol = 1e-8\natol = 1e-8\n"),
    ] {
        let path = tmp.path().join(format!("{name}.toml"));
        std::fs::write(
            &path,
            format!(
                r#"[simulation]
h = 0.03
t_end = 3.99
record_every = 10
{method}
[graph]
nodes = 2
edges = [ {{ from = 1, to = 2, weight = 0.5 }} ]
[[node]]
id = 1
plant = {{ model = "fmu", path = "{}", input = "u", output = "y" }}
[[node]]
id = 2
plant = {{ model = "van-der-pol", nu = 1.0, x0 = [1.0, 0.5] }}
[[event]]
t = 0.69
action = "set"
key = "node[2].plant.nu"
value = 2.0
[[event]]
t = 1.98
action = "set-state"
participant = "node2"
state = "x1"
add = 0.5
"#,
                fmu.display()
            ),
        )
        .unwrap();
        let (mp, ip) = (
            tmp.path().join(format!("{name}-mp")),
            tmp.path().join(format!("{name}-ip")),
        );
        run_into(&path, &mp, false);
        run_into(&path, &ip, true);
        crate::util::assert_same_bytes(&mp.join("trajectory.csv"), &ip.join("trajectory.csv"));
        let expected = vec![(1.3, "node1".to_string()), (2.7, "node1".to_string())];
        assert_eq!(events(&mp), expected, "{name}");
        assert_eq!(events(&ip), expected, "{name}");
        let summary = crate::util::read_summary(&mp);
        assert_eq!(
            summary["events"].as_array().map(Vec::len),
            Some(2),
            "{name}"
        );
        if name == "dopri5" {
            crate::util::assert_same_bytes(&mp.join("steps.csv"), &ip.join("steps.csv"));
            let log = std::fs::read_to_string(mp.join("steps.csv")).unwrap();
            let starts: Vec<f64> = log
                .lines()
                .skip(1)
                .map(|l| l.split(',').next().unwrap().parse().unwrap())
                .collect();
            for k in [23u32, 66] {
                let te = f64::from(k) * 0.03;
                assert!(starts.contains(&te), "no step starts at t = {te}");
            }
        }
    }
}

/// FMPy's CVode (relative tolerance 1e-10) simulates the time- and state-event FMUs
/// open-loop; its events (the times it records twice) are cosync's to 1e-6, and cosync's RK4
/// run with the steps cut at the events agrees with it to 1e-6 at every row (measured: 1.5e-7
/// with the time events, 6.6e-8 with the relay, whose event time is 6.6e-9 from FMPy's).
#[test]
#[ignore = "needs Python with fmpy: run by .ci/run's second pass"]
fn needs_python_fmpy_agrees_with_the_event_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let csv = tmp.path().join("fmpy-events.csv");
    crate::fmu::fmpy_check(&csv, true);
    let text = std::fs::read_to_string(&csv).unwrap();
    for (fmu, count) in [
        ("timed2.fmu", 2),
        ("timed3.fmu", 2),
        ("relay2.fmu", 1),
        ("relay3.fmu", 1),
    ] {
        let fmpy = fmpy_rows(&text, fmu);
        let fmpy_events = fmpy_events(&fmpy);
        assert_eq!(
            fmpy_events.len(),
            count,
            "{fmu}: FMPy's events {fmpy_events:?}"
        );
        let topo = timed(tmp.path(), &fmu[..6], fmu, "", "");
        let dir = both_modes(tmp.path(), &fmu[..6], &topo);
        let ours = events(&dir);
        assert_eq!(ours.len(), count, "{fmu}: {ours:?}");
        for ((t, _), f) in ours.iter().zip(&fmpy_events) {
            assert!((t - f).abs() < 1e-6, "{fmu}: event at {t}, FMPy's at {f}");
        }
        let worst = worst_against_fmpy(&dir, &fmpy, fmu);
        assert!(
            worst < 1e-6,
            "{fmu}: cosync vs FMPy: largest |Δy| {worst:e}"
        );
    }
}
