//! An independent check of the equations. The byte-identical comparisons elsewhere
//! run the same `Element` code twice (in-process and multi-process), so they prove the
//! transport and the schedule, not the models. Here cosync's `trajectory.csv` is compared with
//! [`reference`], a separate implementation written from the paper's equations, on the four
//! scenarios of the paper and on one Chua and one Lur'e network, at h = 1e-3 over 2,000 steps:
//! every recorded column (states, y, u, ρ, d, v, ϱ) must agree to 1e-10 (relative to
//! max(1, |value|)). Each [`Flip`] breaks one sign or one stacking in the reference and must
//! make the comparison fail on every network that uses the broken term, and only there.

mod reference;

use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

use reference::{Flip, Network};

use crate::paper::with_step;
use crate::util::{arg, read_csv, read_summary, run_ok};

/// The compared networks.
const NETWORKS: [&str; 6] = [
    "fig2-left",
    "fig2-right",
    "fig3-left",
    "fig3-right",
    "chua-network",
    "lure-example",
];

const H: f64 = 1e-3;
const STEPS: usize = 2000;
const RECORD_EVERY: usize = 10;
/// Agreement required of the unflipped reference.
const TOL: f64 = 1e-10;
/// A flipped reference must be off by more than this somewhere.
const CAUGHT: f64 = 1e-6;

/// A cosync run of one network: the topology text it ran and its trajectory.
struct Run {
    text: String,
    header: Vec<String>,
    rows: Vec<Vec<f64>>,
}

/// cosync's in-process run of `name` at h = 1e-3 for 2,000 steps (each network once per test
/// binary; the flip tests reuse it).
fn cosync(name: &'static str) -> Arc<Run> {
    static RUNS: OnceLock<Mutex<HashMap<&'static str, Arc<Run>>>> = OnceLock::new();
    let mut runs = RUNS
        .get_or_init(Default::default)
        .lock()
        .unwrap_or_else(|e| e.into_inner());
    runs.entry(name)
        .or_insert_with(|| {
            let dir = tempfile::tempdir().unwrap();
            let topo = with_step(name, H, H * STEPS as f64, dir.path());
            let out = dir.path().join("out");
            let every = RECORD_EVERY.to_string();
            run_ok(&[
                "run",
                arg(&topo),
                "--in-process",
                "--record-every",
                &every,
                "-q",
                "--out",
                arg(&out),
            ]);
            let s = read_summary(&out);
            assert_eq!(s["status"], "completed", "{s:#}");
            assert_eq!(s["steps"], STEPS as u64, "{s:#}");
            let (header, rows) = read_csv(&out);
            Arc::new(Run {
                text: std::fs::read_to_string(&topo).unwrap(),
                header,
                rows,
            })
        })
        .clone()
}

/// How far the reference is from cosync's trajectory.
struct Deviation {
    /// The largest deviation, relative to max(1, |cosync's value|) (NaN counts as infinite).
    max: f64,
    /// Where it is (column, t, both values).
    at: String,
    /// The first recorded value off by more than [`CAUGHT`].
    first_caught: Option<String>,
    /// The largest deviation over the state columns only (x, ξ, k, w, ζ, κ, η): a flip must
    /// change the trajectory, not only a recorded signal such as ρ.
    state_max: f64,
    /// How many values were compared.
    compared: usize,
}

impl std::fmt::Display for Deviation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "largest relative deviation {:e} ({:e} in the states) over {} values ({}); first beyond {CAUGHT:e}: {}",
            self.max,
            self.state_max,
            self.compared,
            self.at,
            self.first_caught.as_deref().unwrap_or("none")
        )
    }
}

/// The reference run on the topology cosync ran, compared at every recorded row. Every column
/// cosync records must be one the reference computes, and every state of the reference must be
/// recorded by cosync.
fn deviation(run: &Run, flip: Flip) -> Deviation {
    let net = Network::parse(&run.text, flip);
    assert_eq!(net.h, H);
    assert_eq!(run.header[0], "t");
    for name in &net.names {
        assert!(
            run.header.contains(name),
            "the reference has state {name}, which cosync does not record: {:?}",
            run.header
        );
    }
    assert_eq!(run.rows.len(), STEPS / RECORD_EVERY + 1, "rows recorded");
    let mut state = net.x0.clone();
    let mut d = Deviation {
        max: 0.0,
        at: "all equal".into(),
        first_caught: None,
        state_max: 0.0,
        compared: 0,
    };
    for (r, row) in run.rows.iter().enumerate() {
        let step = r * RECORD_EVERY;
        assert!(
            (row[0] - step as f64 * H).abs() < 1e-9,
            "row {r} at t = {}",
            row[0]
        );
        let (_, outputs) = net.field(&state);
        let value = |col: &str| -> f64 {
            net.names
                .iter()
                .position(|n| n == col)
                .map(|i| state[i])
                .or_else(|| outputs.iter().find(|(n, _)| n == col).map(|(_, v)| *v))
                .unwrap_or_else(|| {
                    panic!("cosync records {col}, which the independent reference does not compute")
                })
        };
        for (c, col) in run.header.iter().enumerate().skip(1) {
            let ours = value(col);
            let dev = (ours - row[c]).abs() / row[c].abs().max(1.0);
            let dev = if dev.is_nan() { f64::INFINITY } else { dev };
            d.compared += 1;
            let what = || {
                format!(
                    "{col} at t = {}: cosync {}, reference {ours}",
                    row[0], row[c]
                )
            };
            if dev > d.max {
                d.max = dev;
                d.at = what();
            }
            if net.names.contains(col) {
                d.state_max = d.state_max.max(dev);
            }
            if dev > CAUGHT && d.first_caught.is_none() {
                d.first_caught = Some(what());
            }
        }
        if r + 1 < run.rows.len() {
            for _ in 0..RECORD_EVERY {
                state = net.step(&state);
            }
        }
    }
    assert!(
        d.compared >= run.rows.len() * 10,
        "only {} values compared",
        d.compared
    );
    d
}

fn assert_agrees(name: &'static str) {
    let run = cosync(name);
    let d = deviation(&run, Flip::None);
    eprintln!("{name}: {d}");
    assert!(
        d.max <= TOL,
        "{name}: cosync and the independent reference differ by more than {TOL:e}: {d}"
    );
}

#[test]
fn fig2_left_agrees_with_the_independent_reference() {
    assert_agrees("fig2-left");
}

#[test]
fn fig2_right_agrees_with_the_independent_reference() {
    assert_agrees("fig2-right");
}

#[test]
fn fig3_left_agrees_with_the_independent_reference() {
    assert_agrees("fig3-left");
}

#[test]
fn fig3_right_agrees_with_the_independent_reference() {
    assert_agrees("fig3-right");
}

#[test]
fn chua_network_agrees_with_the_independent_reference() {
    assert_agrees("chua-network");
}

#[test]
fn lure_example_agrees_with_the_independent_reference() {
    assert_agrees("lure-example");
}

/// With `flip`, the comparison fails (by more than [`CAUGHT`]) on exactly the networks in
/// `caught`, and still agrees to [`TOL`] on the others (which do not use the flipped term).
fn assert_flip_caught(flip: Flip, caught: &[&str]) {
    for name in NETWORKS {
        let d = deviation(&cosync(name), flip);
        eprintln!("{flip:?} on {name}: {d}");
        if caught.contains(&name) {
            assert!(
                d.max > CAUGHT && d.state_max > CAUGHT,
                "{flip:?} on {name}: the flipped reference still agrees, so the comparison cannot see this mistake: {d}"
            );
        } else {
            assert!(
                d.max <= TOL,
                "{flip:?} on {name} (which does not use the flipped term): {d}"
            );
        }
    }
}

#[test]
fn flipped_rho_sign_fails_the_comparison() {
    // ρ enters the node controllers (Theorem 1 and Prop. 2's internal models).
    assert_flip_caught(
        Flip::Rho,
        &["fig2-left", "fig3-right", "chua-network", "lure-example"],
    );
}

#[test]
fn flipped_edge_input_sign_fails_the_comparison() {
    // u = -(B ⊗ I) v: Theorem 2's edge controllers and the dynamic edges.
    assert_flip_caught(Flip::EdgeInput, &["fig2-right", "fig3-left", "fig3-right"]);
}

#[test]
fn flipped_internal_model_stacking_fails_the_comparison() {
    // The stacked s(ζ) of Theorem 2 appears only on edges with controllers.
    assert_flip_caught(Flip::Stacking, &["fig2-right"]);
}
