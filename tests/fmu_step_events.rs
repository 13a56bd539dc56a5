//! FMU step events and nominals (docs/fmi.md, "Events"; docs/methods.md, "Events" and
//! "Error norm"). `hyst2.fmu`/`hyst3.fmu` (tests/fmus/vdp.c `-DSTEP_EVENTS`) add a hysteresis
//! relay to Van der Pol that is checked only in `completedIntegratorStep`: it asks for event
//! mode at the end of the first accepted step where x1 left the band on the other side, and
//! the event update switches the relay. `nominal2.fmu`/`nominal3.fmu` (`-DTIME_EVENTS
//! -DNOMINALS`) are timed2's model with state nominals 4, then 0.25 from its event at t = 1.3.

use std::path::Path;

use crate::fmu::fmus;
use crate::fmu_events::{
    both_modes, events, fmpy_events, fmpy_rows, ignored_last_y, last_y, run_args, run_into, timed,
    worst_against_fmpy,
};

/// The relay's band (tests/fmus/vdp.c `BAND`).
const BAND: f64 = 0.25;

/// The step events a relay checked at every row's time gives, from the rows of a run that
/// records every step: the relay starts at +1 (x1(0) = 2) and switches at the first row
/// past the band on the other side (an event leaves x1 as it is, so the row after the event
/// holds the step's end x1).
fn expected_events(header: &[String], rows: &[Vec<f64>]) -> Vec<f64> {
    let x1 = header.iter().position(|c| c == "node1.x1").unwrap();
    let mut relay = 1.0;
    let mut at = Vec::new();
    for row in &rows[1..] {
        let x = row[x1];
        if (relay > 0.0 && x < -BAND) || (relay < 0.0 && x > BAND) {
            relay = -relay;
            at.push(row[0]);
        }
    }
    at
}

/// steps.csv's accepted attempts as (t, h) text and value pairs.
fn accepted_steps(dir: &Path) -> Vec<(String, f64, f64)> {
    let text = std::fs::read_to_string(dir.join("steps.csv")).unwrap();
    (text.lines().skip(1))
        .filter(|l| l.ends_with(",1"))
        .map(|l| {
            let mut f = l.split(',');
            let (t, h) = (f.next().unwrap(), f.next().unwrap());
            (l.to_string(), t.parse().unwrap(), h.parse().unwrap())
        })
        .collect()
}

#[test]
fn fmu_step_events_switch_at_the_completed_step_in_both_modes() {
    let tmp = tempfile::tempdir().unwrap();
    let mut ys = Vec::new();
    let mut rk4_events = Vec::new();
    for (fmu, extra) in [("hyst2.fmu", ""), ("hyst3.fmu", "")] {
        let name = format!("{}-rk4", &fmu[..5]);
        let topo = timed(tmp.path(), &name, fmu, extra, "");
        let dir = both_modes(tmp.path(), &name, &topo);
        let (header, rows) = crate::util::read_csv(&dir);
        let expected = expected_events(&header, &rows);
        assert!(!expected.is_empty(), "{name}: x1 never leaves the band");
        let found: Vec<f64> = events(&dir).iter().map(|e| e.0).collect();
        assert!(
            events(&dir).iter().all(|e| e.1 == "node1"),
            "{name}: {:?}",
            events(&dir)
        );
        // Each step event is at the end of the step where the relay is first out of its band.
        assert_eq!(found, expected, "{name}: step events");
        ys.push(last_y(&dir));
        rk4_events = found;
    }
    assert_eq!(ys[0], ys[1], "FMI 2.0 and 3.0 builds of one model");
    // `check` says which FMUs may ask for step events (read from modelDescription.xml).
    for (fmu, says) in [
        ("hyst2.fmu", true),
        ("hyst3.fmu", true),
        ("timed2.fmu", false),
    ] {
        let topo = timed(tmp.path(), "check", fmu, "", "");
        // Exit 1: no result of the paper applies to one uncoupled node; the FMU line is there.
        let out = crate::util::run(&["check", &topo.display().to_string()]).stdout();
        assert_eq!(
            out.contains("step events (needs completedIntegratorStep)"),
            says,
            "{fmu}: {out}"
        );
    }

    // dopri5: the events are at ends of accepted steps (not on the grid), as many as rk4's,
    // each within one h = 0.03 of rk4's (both detect the same band crossing).
    let extra = "method = \"dopri5\"\nrtol = 1e-8\natol = 1e-8";
    let topo = timed(tmp.path(), "hyst2-dopri5", "hyst2.fmu", extra, "");
    let dir = both_modes(tmp.path(), "hyst2-dopri5", &topo);
    let found: Vec<f64> = events(&dir).iter().map(|e| e.0).collect();
    let ends: Vec<f64> = accepted_steps(&dir).iter().map(|s| s.1 + s.2).collect();
    assert_eq!(
        found.len(),
        rk4_events.len(),
        "{found:?} vs rk4 {rk4_events:?}"
    );
    for (t, r) in found.iter().zip(&rk4_events) {
        assert!(
            ends.iter().any(|e| (e - t).abs() <= 1e-12 * t.max(1.0)),
            "dopri5 event at {t} is no accepted step's end"
        );
        assert!((t - r).abs() < 0.03, "dopri5 {t} vs rk4 {r}");
    }

    // `events = "ignore"`: completedIntegratorStep is never called, the relay stays +1.
    assert!((ignored_last_y(tmp.path(), "hyst2.fmu") - ys[0]).abs() > 1e-2);
}

/// A step event changes only its own FMU: beside hyst2, a vdp2 node it is not coupled to (a
/// plain edge, no node controllers) runs exactly as it does alone (its columns are the one-node run's bytes), in both modes.
#[test]
fn fmu_step_events_leave_the_other_participants_alone() {
    let tmp = tempfile::tempdir().unwrap();
    let node = |id: u32, fmu: &str| {
        format!(
            "[[node]]\nid = {id}\ncontroller = {{ mode = \"none\" }}\nplant = {{ model = \"fmu\", path = \"{}\", input = \"u\", output = \"y\" }}\n",
            fmus().join(fmu).display()
        )
    };
    // A plain edge and no node controllers: the graph is connected, the nodes uncoupled.
    let head = |n: u32| {
        let edges = if n == 2 {
            "[{ from = 1, to = 2 }]\n[edge_defaults]\ncontroller = { mode = \"none\" }"
        } else {
            "[]"
        };
        format!(
            "[simulation]\nh = 0.03\nt_end = 3.99\nrecord_every = 1\n[graph]\nnodes = {n}\nedges = {edges}\n"
        )
    };
    let pair = tmp.path().join("pair.toml");
    std::fs::write(
        &pair,
        head(2) + &node(1, "hyst2.fmu") + &node(2, "vdp2.fmu"),
    )
    .unwrap();
    let alone = tmp.path().join("alone.toml");
    std::fs::write(&alone, head(1) + &node(1, "vdp2.fmu")).unwrap();
    let dir = both_modes(tmp.path(), "pair", &pair);
    assert!(!events(&dir).is_empty());
    assert!(events(&dir).iter().all(|e| e.1 == "node1"));
    let single = tmp.path().join("alone");
    run_into(&alone, &single, false);
    // Text columns: node2.* of the pair against node1.* alone, byte for byte.
    let columns = |d: &Path, prefix: &str| -> Vec<String> {
        let text = std::fs::read_to_string(d.join("trajectory.csv")).unwrap();
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let keep: Vec<usize> = (0..header.len())
            .filter(|&i| header[i] == "t" || header[i].starts_with(prefix))
            .collect();
        lines
            .map(|l| {
                let f: Vec<&str> = l.split(',').collect();
                keep.iter().map(|&i| f[i]).collect::<Vec<_>>().join(",")
            })
            .collect()
    };
    let (a, b) = (columns(&dir, "node2."), columns(&single, "node1."));
    assert!(
        a.len() == 134 && a == b,
        "node2 beside the step events differs from it alone"
    );
}

/// Nominals scale atol state by state (sc_i = atol·ν_i + rtol·max(|x_i|, |x̃_i|)): before
/// its event at t = 1.3, nominal2 (ν = 4) with atol = 1e-6 takes exactly the attempts of
/// timed2 (ν = 1) with atol = 4e-6 (4 is a power of two, so atol·4 is that literal's value);
/// from the event on its nominals are 0.25, read again after the event because the FMU says
/// they changed, so it takes more steps there than timed2 at 4e-6.
#[test]
fn fmu_nominals_scale_the_absolute_tolerance_and_are_read_again_after_events() {
    let tmp = tempfile::tempdir().unwrap();
    let tol = |atol: &str| format!("method = \"dopri5\"\nrtol = 1e-12\natol = {atol}");
    let run = |name: &str, fmu: &str, atol: &str| {
        let topo = timed(tmp.path(), name, fmu, &tol(atol), "");
        both_modes(tmp.path(), name, &topo)
    };
    let n2 = run("nominal2", "nominal2.fmu", "1e-10");
    let n3 = run("nominal3", "nominal3.fmu", "1e-10");
    let scaled = run("timed-4e-10", "timed2.fmu", "4e-10");
    let plain = run("timed-1e-10", "timed2.fmu", "1e-10");
    let bytes = |d: &Path, f: &str| std::fs::read(d.join(f)).unwrap();
    assert!(bytes(&n2, "steps.csv") == bytes(&n3, "steps.csv"));
    assert!(bytes(&n2, "trajectory.csv") == bytes(&n3, "trajectory.csv"));
    let (n, s, p) = (
        accepted_steps(&n2),
        accepted_steps(&scaled),
        accepted_steps(&plain),
    );
    let before = |v: &[(String, f64, f64)]| -> Vec<String> {
        v.iter()
            .filter(|a| a.1 < 1.3 - 1e-9)
            .map(|a| a.0.clone())
            .collect()
    };
    let after = |v: &[(String, f64, f64)]| v.iter().filter(|a| a.1 >= 1.3 - 1e-9).count();
    assert!(before(&n).len() > 5);
    assert_eq!(
        before(&n),
        before(&s),
        "nominal 4 with atol 1e-6 is atol 4e-6"
    );
    assert_ne!(before(&n), before(&p), "nominals 4 change the steps");
    assert!(
        after(&n) > after(&s),
        "after the event the nominals are 0.25: {} steps, atol 4e-6 takes {}",
        after(&n),
        after(&s)
    );
    assert_eq!(events(&n2), events(&scaled));
}

/// FMPy's CVode (relative tolerance 1e-10, output every 0.03, where it calls
/// completedIntegratorStep) simulates hyst2 and hyst3 open-loop: its step events (the times it
/// records twice) are cosync's RK4 run's, and y agrees to 1e-6 at every row.
#[test]
#[ignore = "needs Python with fmpy: run by .ci/run's second pass"]
fn needs_python_fmpy_agrees_with_the_step_event_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let csv = tmp.path().join("fmpy-step-events.csv");
    crate::fmu::fmpy_run(&csv, Some("--step-events"), 2);
    let text = std::fs::read_to_string(&csv).unwrap();
    for fmu in ["hyst2.fmu", "hyst3.fmu"] {
        let fmpy = fmpy_rows(&text, fmu);
        let fmpy_events = fmpy_events(&fmpy);
        assert!(!fmpy_events.is_empty(), "{fmu}: FMPy saw no step event");
        let topo = timed(tmp.path(), &fmu[..5], fmu, "", "");
        let dir = both_modes(tmp.path(), &fmu[..5], &topo);
        let ours: Vec<f64> = events(&dir).iter().map(|e| e.0).collect();
        assert_eq!(
            ours.len(),
            fmpy_events.len(),
            "{fmu}: {ours:?} vs FMPy's {fmpy_events:?}"
        );
        for (t, f) in ours.iter().zip(&fmpy_events) {
            assert!(
                (t - f).abs() < 1e-9,
                "{fmu}: step event at {t}, FMPy's at {f}"
            );
        }
        let worst = worst_against_fmpy(&dir, &fmpy, fmu);
        eprintln!("{fmu}: cosync vs FMPy: largest |Δy| {worst:e}, events {ours:?}");
        assert!(
            worst < 1e-6,
            "{fmu}: cosync vs FMPy: largest |Δy| {worst:e}"
        );
    }
}

/// A nominal that is not a positive number cannot scale a tolerance: the FMU is refused with
/// exit code 2 in both modes, naming the FMU, the state and the value.
#[test]
fn fmu_a_nominal_of_zero_is_refused_with_exit_code_2() {
    let tmp = tempfile::tempdir().unwrap();
    let extra = "method = \"dopri5\"";
    let topo = timed(tmp.path(), "bad", "badnominal2.fmu", extra, "");
    for in_process in [false, true] {
        let out = tmp.path().join(format!("bad-{in_process}"));
        let ran = crate::util::run(&run_args(&topo, &out, in_process));
        let err = ran.stderr();
        assert_eq!(ran.code(), Some(2), "{err}");
        assert!(
            err.contains("badnominal2.fmu: the nominal of continuous state 2 (`x2`) is 0"),
            "{err}"
        );
    }
}
