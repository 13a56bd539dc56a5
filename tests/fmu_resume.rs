//! A run in which an FMU plant has events, resumed from a checkpoint (docs/checkpoints.md,
//! "Discrete states"): the FMU's discrete state (relay mode, switched bias, next event time)
//! travels in a file beside the checkpoint, so the resumed run writes the uninterrupted run's
//! rows and events byte for byte — time events (timed), state events (relay) and step events
//! (hyst), FMI 2.0 and 3.0, RK4 and dopri5, a checkpoint of one mode resumed in the other. An
//! FMU that cannot serialise its state, and a state file that is missing or changed, are
//! refused with exit code 2.

use std::path::{Path, PathBuf};

use crate::fmu_events::{events, run_args, run_into, timed};
use crate::util::{arg, run, run_ok};

const DOPRI5: &str = "method = \"dopri5\"\nrtol = 1e-8\natol = 1e-8";

fn read(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()))
}

/// The file's bytes after its header line.
fn body(path: &Path) -> Vec<u8> {
    let all = read(path);
    let nl = all.iter().position(|&b| b == b'\n').expect("a header line");
    all[nl + 1..].to_vec()
}

/// `run_args` with `extra` arguments.
fn args(topo: &Path, dir: &Path, in_process: bool, extra: &[&str]) -> Vec<String> {
    let mut a = run_args(topo, dir, in_process);
    a.extend(extra.iter().map(|s| s.to_string()));
    a
}

/// The checkpoint step: the first multiple of 10 after the uninterrupted run's first event,
/// so that the checkpoint is taken after an event has switched the FMU's discrete state.
fn checkpoint_step(full_events: &[(f64, String)], what: &str) -> u64 {
    let first = full_events
        .first()
        .unwrap_or_else(|| panic!("{what}: no events"))
        .0;
    let step = ((first / 0.03).floor() as u64 / 10 + 1) * 10;
    assert!(
        step < 133,
        "{what}: the first event at t = {first} is too late"
    );
    step
}

/// One FMU and method: the uninterrupted in-process run, the first segment in both modes
/// (checkpoints every `step` steps) and each mode's checkpoint resumed in the other mode.
fn resumes_exactly(tmp: &Path, fmu: &str, extra: &str) {
    let what = format!("{fmu} {}", if extra.is_empty() { "rk4" } else { "dopri5" });
    let name = format!("{}-{}", fmu.trim_end_matches(".fmu"), extra.len());
    let topo = timed(tmp, &name, fmu, extra, "");
    let p = |s: &str| tmp.join(format!("{name}-{s}"));
    run_into(&topo, &p("plain"), true);
    let k = checkpoint_step(&events(&p("plain")), &what);
    let every = k.to_string();
    // The uninterrupted run with the same checkpoints (an adaptive method with dense output
    // ends its steps on them).
    run_ok(&args(
        &topo,
        &p("full"),
        true,
        &["--checkpoint-every", &every],
    ));
    let all_events = events(&p("full"));
    let file = format!("checkpoint-{k}.bin");
    for (seg, in_process) in [("s1-mp", false), ("s1-ip", true)] {
        let a = args(
            &topo,
            &p(seg),
            in_process,
            &["--steps", &every, "--checkpoint-every", &every],
        );
        run_ok(&a);
        let c = read(&p(seg).join(&file));
        assert_eq!(
            &c[8..12],
            &4u32.to_le_bytes(),
            "{what}: {seg}: checkpoint format 4"
        );
    }
    // The same discrete state in both modes, taken after the step's event mode.
    let state = format!("checkpoint-{k}.node1.fmustate");
    assert!(
        read(&p("s1-mp").join(&state)) == read(&p("s1-ip").join(&state)),
        "{what}: the two modes' state files differ"
    );
    let t_k = k as f64 * 0.03;
    assert!(
        all_events.iter().any(|(t, _)| *t <= t_k),
        "{what}: no event before the checkpoint"
    );
    for (seg, from, in_process) in [("r-ip", "s1-mp", true), ("r-mp", "s1-ip", false)] {
        let checkpoint = p(from).join(&file);
        run_ok(&args(
            &topo,
            &p(seg),
            in_process,
            &["--resume", arg(&checkpoint)],
        ));
        let mut joined = read(&p(from).join("trajectory.csv"));
        joined.extend(body(&p(seg).join("trajectory.csv")));
        assert!(
            joined == read(&p("full").join("trajectory.csv")),
            "{what}: {from} + {seg} differs from the uninterrupted run's trajectory.csv"
        );
        let mut both = events(&p(from));
        both.extend(events(&p(seg)));
        assert_eq!(both, all_events, "{what}: {from} + {seg}: element_events");
        if !extra.is_empty() {
            let mut steps = read(&p(from).join("steps.csv"));
            steps.extend(body(&p(seg).join("steps.csv")));
            assert!(
                steps == read(&p("full").join("steps.csv")),
                "{what}: {from} + {seg}: steps.csv"
            );
        }
    }
}

#[test]
fn fmu_time_events_resume_from_a_checkpoint_byte_for_byte() {
    let tmp = tempfile::tempdir().unwrap();
    for fmu in ["timed2.fmu", "timed3.fmu"] {
        for extra in ["", DOPRI5] {
            resumes_exactly(tmp.path(), fmu, extra);
        }
    }
}

#[test]
fn fmu_state_events_resume_from_a_checkpoint_byte_for_byte() {
    let tmp = tempfile::tempdir().unwrap();
    for fmu in ["relay2.fmu", "relay3.fmu"] {
        for extra in ["", DOPRI5] {
            resumes_exactly(tmp.path(), fmu, extra);
        }
    }
}

#[test]
fn fmu_step_events_resume_from_a_checkpoint_byte_for_byte() {
    let tmp = tempfile::tempdir().unwrap();
    for fmu in ["hyst2.fmu", "hyst3.fmu"] {
        for extra in ["", DOPRI5] {
            resumes_exactly(tmp.path(), fmu, extra);
        }
    }
}

/// The first segment of `fmu`'s run to step 60 with a checkpoint there, in `mode`'s folder.
fn first_segment(tmp: &Path, fmu: &str, in_process: bool) -> (PathBuf, PathBuf) {
    let name = format!("{}-{in_process}", fmu.trim_end_matches(".fmu"));
    let topo = timed(tmp, &name, fmu, "", "");
    let dir = tmp.join(format!("{name}-s1"));
    run_ok(&args(
        &topo,
        &dir,
        in_process,
        &["--steps", "60", "--checkpoint-every", "60"],
    ));
    (topo, dir.join("checkpoint-60.bin"))
}

/// An FMU with events that cannot serialise its state: its checkpoint holds no state file,
/// and the resume is refused in both modes naming the FMU and the capability it lacks.
#[test]
fn fmu_without_state_serialisation_is_refused_on_resume_with_exit_code_2() {
    let tmp = tempfile::tempdir().unwrap();
    for in_process in [false, true] {
        let (topo, checkpoint) = first_segment(tmp.path(), "relaynostate2.fmu", in_process);
        assert!(
            !checkpoint
                .with_file_name("checkpoint-60.node1.fmustate")
                .exists()
        );
        let out = tmp.path().join(format!("nostate-r-{in_process}"));
        let ran = run(&args(
            &topo,
            &out,
            in_process,
            &["--resume", arg(&checkpoint)],
        ));
        let err = ran.stderr();
        assert_eq!(ran.code(), Some(2), "in_process {in_process}: {err}");
        assert!(
            err.contains("relaynostate2.fmu has events and cannot serialise its state")
                && err.contains("canSerializeFMUstate=\"true\""),
            "in_process {in_process}: {err}"
        );
        assert!(!out.join("trajectory.csv").exists(), "{err}");
    }
}

/// A state file that is missing or not the one written with the checkpoint: refused before
/// anything runs, naming the file, in both modes.
#[test]
fn fmu_state_file_missing_or_changed_is_refused_with_exit_code_2() {
    let tmp = tempfile::tempdir().unwrap();
    let (topo, checkpoint) = first_segment(tmp.path(), "relay2.fmu", false);
    let state = checkpoint.with_file_name("checkpoint-60.node1.fmustate");
    let good = read(&state);
    let mut changed = good.clone();
    let last = changed.len() - 1;
    changed[last] ^= 1;
    for (case, bytes, says) in [
        ("changed", Some(changed), "the file was changed or replaced"),
        ("missing", None, "No such file"),
    ] {
        match &bytes {
            Some(b) => std::fs::write(&state, b).unwrap(),
            None => std::fs::remove_file(&state).unwrap(),
        }
        for in_process in [false, true] {
            let out = tmp.path().join(format!("{case}-{in_process}"));
            let ran = run(&args(
                &topo,
                &out,
                in_process,
                &["--resume", arg(&checkpoint)],
            ));
            let err = ran.stderr();
            assert_eq!(ran.code(), Some(2), "{case}: {err}");
            assert!(
                err.contains(&state.display().to_string()) && err.contains(says),
                "{case}: {err}"
            );
        }
    }
    // The original file resumes again.
    std::fs::write(&state, &good).unwrap();
    run_ok(&args(
        &topo,
        &tmp.path().join("good"),
        false,
        &["--resume", arg(&checkpoint)],
    ));
}
