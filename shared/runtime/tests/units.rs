//! Unit tests of pieces the integration tests reach only through whole runs: the controllers of Theorems 1 and 2, the
//! elements that wrap the models, the network's wiring, and the futex barrier (command
//! publication, the stop race, the segment layout). Expected values are computed by hand from
//! the paper's equations in each test, not by calling the code under test twice.

use cosync_core::element::{
    EdgeElement, EdgeLaw, Element, ExosystemElement, NodeControl, PlantElement, varrho,
};
use cosync_core::models::{
    ControllerMode, DynamicEdge, EdgeController, EdgeDynamics, Exosystem, NodeController, Plant,
    StackedExosystem,
};
use cosync_core::network::{ElementConfig, Network, ParticipantKind};

// ---------------------------------------------------------------------------------------------
// Node controllers (Theorem 1, eq. (ContrAtNode)).

fn node_controller(mode: ControllerMode, im: Option<Exosystem>) -> NodeController {
    NodeController {
        mode,
        gamma: 0.5,
        gain: 3.0,
        internal_model: im,
    }
}

#[test]
fn node_controller_full_is_theorem_1() {
    // Harmonic ω = 2: s(ξ) = [2 ξ2, -2 ξ1], R = [1 0].
    let c = node_controller(ControllerMode::Full, Some(Exosystem::harmonic(2.0)));
    assert_eq!(c.state_dim(), 3);
    assert_eq!(c.state_names(), ["xi1", "xi2", "k"]);
    let (xi1, xi2, k, rho) = (0.7, -1.1, 4.0, 0.25);
    let state = [xi1, xi2, k];
    // u = -R ξ + k ρ.
    assert_eq!(c.output(&state, rho), -xi1 + k * rho);
    let mut d = [f64::NAN; 3];
    c.derivative(&state, rho, &mut d);
    // ξ̇ = s(ξ) - Rᵀ ρ, k̇ = γ ρ².
    assert_eq!(d, [2.0 * xi2 - rho, -2.0 * xi1, 0.5 * rho * rho]);
}

#[test]
fn node_controller_reduced_forms() {
    let rho = -0.4;
    // Adaptive only: u = k ρ, k̇ = γ ρ²; no internal model even if one is offered.
    let c = node_controller(ControllerMode::Adaptive, Some(Exosystem::constant()));
    assert_eq!(c.state_names(), ["k"]);
    assert_eq!(c.output(&[2.0], rho), 2.0 * rho);
    let mut d = [f64::NAN];
    c.derivative(&[2.0], rho, &mut d);
    assert_eq!(d, [0.5 * rho * rho]);
    // Internal model with static gain: u = -R ξ + gain ρ, ξ̇ = s(ξ) - Rᵀ ρ.
    let c = node_controller(ControllerMode::InternalModel, Some(Exosystem::constant()));
    assert_eq!(c.state_names(), ["xi1"]);
    assert_eq!(c.output(&[1.5], rho), -1.5 + 3.0 * rho);
    let mut d = [f64::NAN];
    c.derivative(&[1.5], rho, &mut d);
    assert_eq!(d, [-rho]);
    // Static diffusive coupling: u = gain ρ, no state.
    let c = node_controller(ControllerMode::Static, None);
    assert_eq!(c.state_dim(), 0);
    assert_eq!(c.output(&[], rho), 3.0 * rho);
}

// ---------------------------------------------------------------------------------------------
// Edge controllers (Theorem 2, eq. (ContrAtEdge)).

fn stacked() -> StackedExosystem {
    // Node order: a constant (m = 1), then a harmonic ω = 1 (m = 2).
    StackedExosystem {
        blocks: vec![Exosystem::constant(), Exosystem::harmonic(1.0)],
    }
}

#[test]
fn stacked_exosystem_keeps_node_order() {
    let s = stacked();
    assert_eq!(s.dim(), 3);
    let mut dz = [f64::NAN; 3];
    s.field(&[5.0, 1.0, 2.0], &mut dz);
    // s(ζ) = [0; ζ3; -ζ2]: the constant block first, then the harmonic one.
    assert_eq!(dz, [0.0, 2.0, -1.0]);
}

#[test]
fn edge_controller_full_is_theorem_2() {
    let h = vec![0.5, -0.25, 2.0];
    let c = EdgeController {
        mode: ControllerMode::Full,
        delta: 2.0,
        gain: 7.0,
        h_row: h.clone(),
        internal_model: stacked(),
        q: 1,
    };
    assert_eq!(c.state_names(), ["zeta1", "zeta2", "zeta3", "kappa"]);
    let (z, kappa, vr) = ([1.0, -2.0, 3.0], 0.75, 0.2);
    let state = [z[0], z[1], z[2], kappa];
    // v = H_g ζ + κ ϱ.
    let hz = 0.5 * 1.0 + -0.25 * -2.0 + 2.0 * 3.0;
    assert_eq!(c.output(&state, vr), hz + kappa * vr);
    let mut d = [f64::NAN; 4];
    c.derivative(&state, vr, &mut d);
    // ζ̇ = s(ζ) + H_gᵀ ϱ, κ̇ = δ ϱ².
    assert_eq!(
        d,
        [
            0.0 + h[0] * vr,
            z[2] + h[1] * vr,
            -z[1] + h[2] * vr,
            2.0 * vr * vr
        ]
    );
}

#[test]
fn edge_controller_reduced_forms() {
    let vr = -1.5;
    let make = |mode| EdgeController {
        mode,
        delta: 2.0,
        gain: 0.5,
        h_row: vec![1.0, 1.0, 1.0],
        internal_model: stacked(),
        q: 1,
    };
    let c = make(ControllerMode::Adaptive);
    assert_eq!(c.state_names(), ["kappa"]);
    assert_eq!(c.output(&[3.0], vr), 3.0 * vr);
    let c = make(ControllerMode::InternalModel);
    assert_eq!(c.state_names(), ["zeta1", "zeta2", "zeta3"]);
    assert_eq!(c.output(&[1.0, 2.0, 3.0], vr), 6.0 + 0.5 * vr);
    let c = make(ControllerMode::Static);
    assert_eq!(c.state_dim(), 0);
    assert_eq!(c.output(&[], vr), 0.5 * vr);
    for (mode, name) in [
        (ControllerMode::Full, "full"),
        (ControllerMode::Adaptive, "adaptive"),
        (ControllerMode::InternalModel, "internal-model"),
        (ControllerMode::Static, "static"),
    ] {
        assert_eq!(mode.name(), name);
    }
}

// ---------------------------------------------------------------------------------------------
// Elements.

#[test]
fn plant_element_forms_u_from_rho_the_internal_model_and_the_edges() {
    // Van der Pol ν = 2 at a node with two neighbours (a = 0.5, 2) and one incident edge
    // element (b = -0.3), disturbed, with Theorem 1's controller on a constant exosystem.
    let mut p = PlantElement {
        plant: Plant::van_der_pol(2.0),
        control: Some(NodeControl::Theorem1(NodeController {
            mode: ControllerMode::Full,
            gamma: 1.0,
            gain: 1.0,
            internal_model: Some(Exosystem::constant()),
        })),
        disturbed: true,
        neighbor_weights: vec![0.5, 2.0],
        edge_b: vec![-0.3],
        extra_inputs: 0,
    };
    assert_eq!(p.state_names(), ["x1", "x2", "xi1", "k"]);
    assert_eq!(p.output_names(), ["y"]);
    assert_eq!(p.signal_names(), ["u", "rho"]);
    // Four ports ([d], y_j, y_k, v_g), none with feedthrough: y = x2 depends on the state only.
    assert_eq!(p.feedthrough(), [false; 4]);
    let (x1, x2, xi, k) = (0.3, -1.2, 0.4, 2.5);
    let x = [x1, x2, xi, k];
    let (d, yj, yk, v) = (0.9, 1.0, -2.0, 0.6);
    let inputs = [d, yj, yk, v];
    let mut out = [f64::NAN];
    p.outputs(0.0, &x, &inputs, &mut out);
    assert_eq!(out, [x2]);
    let mut dx = [f64::NAN; 4];
    let mut signals = [f64::NAN; 2];
    p.derivative(0.0, &x, &inputs, &mut dx, &mut signals);
    let rho = 0.5 * (yj - x2) + 2.0 * (yk - x2);
    let u = -xi + k * rho - (-0.3 * v);
    assert!((signals[0] - u).abs() < 1e-15, "{signals:?} vs u = {u}");
    assert!((signals[1] - rho).abs() < 1e-15);
    let dx2 = -x1 + 2.0 * (x2 - x2 * x2 * x2 / 3.0) + u + d;
    let want = [x2, dx2, -rho, rho * rho];
    for (a, b) in dx.iter().zip(want) {
        assert!((a - b).abs() < 1e-14, "{dx:?} vs {want:?}");
    }
}

#[test]
fn plant_element_without_controller_reads_only_d_and_edges() {
    let mut p = PlantElement {
        plant: Plant::van_der_pol(1.0),
        control: None,
        disturbed: false,
        neighbor_weights: vec![],
        edge_b: vec![1.0, -1.0],
        extra_inputs: 0,
    };
    assert_eq!(p.signal_names(), ["u"]);
    assert_eq!(p.feedthrough().len(), 2);
    let mut dx = [f64::NAN; 2];
    let mut signals = [f64::NAN];
    p.derivative(0.0, &[0.0, 0.0], &[2.0, 0.5], &mut dx, &mut signals);
    // u = -Σ_g b_ig v_g = -(2 - 0.5).
    assert_eq!(signals, [-1.5]);
    assert_eq!(dx, [0.0, -1.5]);
}

#[test]
fn edge_element_forms_varrho_with_direct_feedthrough() {
    let b = (-0.3, 0.3);
    assert_eq!(varrho(b, &[1.0, 4.0]), -0.3 + 1.2);
    let mut e = EdgeElement {
        law: EdgeLaw::Dynamic(DynamicEdge {
            dynamics: EdgeDynamics::Lag,
            adaptive_delta: Some(2.0),
            q: 1,
        }),
        b,
    };
    assert_eq!(e.state_names(), ["eta", "kappa"]);
    assert_eq!(e.output_names(), ["v"]);
    assert_eq!(e.signal_names(), ["varrho"]);
    assert_eq!(e.feedthrough(), [true, true]);
    let (eta, kappa) = (0.5, 1.5);
    let inputs = [1.0, 4.0];
    let vr = varrho(b, &inputs);
    let mut out = [f64::NAN];
    e.outputs(0.0, &[eta, kappa], &inputs, &mut out);
    // v = v1 + v2 = (η + ϱ) + κ ϱ.
    assert_eq!(out, [eta + vr + kappa * vr]);
    let mut dx = [f64::NAN; 2];
    let mut s = [f64::NAN];
    e.derivative(0.0, &[eta, kappa], &inputs, &mut dx, &mut s);
    assert_eq!(dx, [-eta + vr, 2.0 * vr * vr]);
    assert_eq!(s, [vr]);
}

#[test]
fn exosystem_element_publishes_d() {
    let mut e = ExosystemElement {
        model: Exosystem::harmonic(3.0),
    };
    assert_eq!(e.state_names(), ["w1", "w2"]);
    assert_eq!(e.output_names(), ["d"]);
    assert!(e.signal_names().is_empty() && e.feedthrough().is_empty());
    let mut out = [f64::NAN];
    e.outputs(0.0, &[2.0, -1.0], &[], &mut out);
    assert_eq!(out, [2.0]);
    let mut dw = [f64::NAN; 2];
    e.derivative(0.0, &[2.0, -1.0], &[], &mut dw, &mut []);
    assert_eq!(dw, [-3.0, -6.0]);
}

// ---------------------------------------------------------------------------------------------
// Network wiring.

/// A 4-node ring 1–2–3–4–1 (edge weights 1, 4, 9, 0.25) in which only edges 2 and 4 carry an
/// element (a lag and an integrator), node 3 has no controller, nodes 2 and 4 are disturbed.
const MIXED: &str = r#"
name = "mixed"
[simulation]
h = 0.01
t_end = 0.1
[graph]
nodes = 4
edges = [
  { from = 1, to = 2, weight = 1.0 },
  { from = 2, to = 3, weight = 4.0 },
  { from = 3, to = 4, weight = 9.0 },
  { from = 4, to = 1, weight = 0.25 },
]
[node_defaults]
plant = { model = "van-der-pol", x0 = [0.1, 0.2] }
controller = { mode = "static", gain = 1.0 }
[[node]]
id = 2
exosystem = { model = "constant", w0 = [1.0] }
controller = { mode = "full" }
[[node]]
id = 3
controller = { mode = "none" }
[[node]]
id = 4
exosystem = { model = "harmonic", omega = 1.0, w0 = [1.0, 0.0] }
[[edge]]
id = 2
dynamics = { model = "lag", eta0 = [0.5] }
[[edge]]
id = 4
dynamics = { model = "integrator", eta0 = [-0.5] }
"#;

/// (from, to, weight) of [`MIXED`], 0-based.
const MIXED_EDGES: [(usize, usize, f64); 4] = [(0, 1, 1.0), (1, 2, 4.0), (2, 3, 9.0), (3, 0, 0.25)];

#[test]
fn network_wires_every_input_to_the_participant_it_names() {
    let topo =
        cosync_core::topology::parse(MIXED, "mixed.toml", None).unwrap_or_else(|e| panic!("{e}"));
    let net = Network::build(&topo);
    let names: Vec<&str> = net.participants.iter().map(|p| p.name.as_str()).collect();
    // Plants first, then exosystems of disturbed nodes, then edge elements.
    assert_eq!(
        names,
        [
            "node1", "node2", "node3", "node4", "exo2", "exo4", "edge2", "edge4"
        ]
    );
    let index = |name: &str| names.iter().position(|n| *n == name).unwrap();
    let with_element = [false, true, false, true];
    for i in 0..4 {
        let p = &net.participants[i];
        assert_eq!(p.kind, ParticipantKind::Plant);
        assert_eq!(p.id, i + 1);
        let ElementConfig::Plant(el) = &p.element else {
            panic!("{} is not a built-in plant", p.name)
        };
        // Expected inputs, from the edge list: [exo_i], the neighbours' plants in ascending
        // order (only with a controller), then the incident edge elements in ascending order.
        let mut want = Vec::new();
        if i == 1 || i == 3 {
            want.push(format!("exo{}", i + 1));
        }
        let mut neighbours: Vec<(usize, f64)> = MIXED_EDGES
            .iter()
            .filter_map(|&(a, b, w)| {
                (a == i)
                    .then_some((b, w))
                    .or_else(|| (b == i).then_some((a, w)))
            })
            .collect();
        neighbours.sort_by_key(|n| n.0);
        if i != 2 {
            want.extend(neighbours.iter().map(|(j, _)| format!("node{}", j + 1)));
            assert_eq!(
                el.neighbor_weights,
                neighbours.iter().map(|n| n.1).collect::<Vec<_>>()
            );
        } else {
            assert!(el.neighbor_weights.is_empty());
        }
        let mut b = Vec::new();
        for (g, &(from, to, w)) in MIXED_EDGES.iter().enumerate() {
            if with_element[g] && (from == i || to == i) {
                want.push(format!("edge{}", g + 1));
                b.push(if from == i { -w.sqrt() } else { w.sqrt() });
            }
        }
        let got: Vec<&str> = p.inputs.iter().map(|&k| names[k]).collect();
        assert_eq!(got, want, "inputs of {}", p.name);
        assert_eq!(el.edge_b, b, "b of {}", p.name);
        assert_eq!(el.disturbed, i == 1 || i == 3);
        assert_eq!(el.feedthrough().len(), p.inputs.len(), "{} ports", p.name);
    }
    // Node 3 has no controller and no incident edge element besides edge 2: it reads edge2
    // only; nothing reads participant 0 (node1) except its neighbours 2 and 4.
    let readers_of_0: Vec<&str> = net
        .participants
        .iter()
        .filter(|p| p.inputs.contains(&0))
        .map(|p| p.name.as_str())
        .collect();
    assert_eq!(readers_of_0, ["node2", "node4", "edge4"]);
    for (g, name) in [(1, "edge2"), (3, "edge4")] {
        let p = &net.participants[index(name)];
        let (from, to, w) = MIXED_EDGES[g];
        assert_eq!(p.inputs, [from, to], "{name}");
        let ElementConfig::Edge(e) = &p.element else {
            panic!("{name} is not an edge element")
        };
        assert_eq!(e.b, (-w.sqrt(), w.sqrt()), "{name}");
        assert_eq!(e.feedthrough().len(), p.inputs.len());
    }
    assert_eq!(net.participants[index("edge2")].x0, [0.5]);
    assert_eq!(net.participants[index("exo4")].x0, [1.0, 0.0]);
    for p in &net.participants {
        assert!(
            p.inputs
                .iter()
                .all(|&k| k < names.len() && names[k] != p.name)
        );
    }
}

#[test]
fn network_h_matrix_is_b_pseudo_inverse_times_r() {
    // Theorem 2 on a path 1–2–3 with unit weights, exosystems at nodes 1 (constant) and 3
    // (harmonic): H = B⁺ R with B = [[-1, 0], [1, -1], [0, 1]], B⁺ = [[-2, 1, 1], [-1, -1, 2]]/3.
    let text = r#"
name = "path"
[simulation]
h = 0.01
t_end = 0.1
[graph]
nodes = 3
edges = [ { from = 1, to = 2 }, { from = 2, to = 3 } ]
[node_defaults]
plant = { model = "van-der-pol", x0 = [0.1, 0.2] }
[[node]]
id = 1
exosystem = { model = "constant", w0 = [1.0] }
[[node]]
id = 3
exosystem = { model = "harmonic", omega = 1.0, w0 = [1.0, 0.0] }
[edge_defaults]
controller = { mode = "full" }
"#;
    let topo =
        cosync_core::topology::parse(text, "path.toml", None).unwrap_or_else(|e| panic!("{e}"));
    let net = Network::build(&topo);
    let h = net.h.as_ref().expect("H exists with exosystems");
    // R = [[1, 0, 0], [0, 0, 0], [0, 1, 0]] (node 1's block, then node 3's [1 0]).
    let want = [[-2.0 / 3.0, 1.0 / 3.0, 0.0], [-1.0 / 3.0, 2.0 / 3.0, 0.0]];
    assert_eq!((h.nrows(), h.ncols()), (2, 3));
    for g in 0..2 {
        for c in 0..3 {
            assert!(
                (h[(g, c)] - want[g][c]).abs() < 1e-12,
                "H[{g}][{c}] = {}, want {}",
                h[(g, c)],
                want[g][c]
            );
        }
        let p = net
            .participants
            .iter()
            .find(|p| p.name == format!("edge{}", g + 1))
            .unwrap();
        let ElementConfig::Edge(EdgeElement {
            law: EdgeLaw::Controller(c),
            ..
        }) = &p.element
        else {
            panic!("{} has no controller", p.name)
        };
        assert_eq!(c.h_row, h.row(g).iter().copied().collect::<Vec<_>>());
        assert_eq!(c.internal_model.dim(), 3);
    }
}

// ---------------------------------------------------------------------------------------------
// The barrier.

mod barrier {
    use std::time::{Duration, Instant};

    use cosync_runtime::barrier::{BarrierClient, BarrierHost, Command, Op, OpenError};
    use cosync_runtime::plane::{ControlHost, ControlPlane, RoundWait, WaitEnd};

    const SECRET: [u64; 2] = [0x1111_2222_3333_4444, 0x5555_6666_7777_8888];
    const SLICE: Duration = Duration::from_millis(5);
    /// A rendezvous patience no test reaches.
    const FAR: Duration = Duration::from_secs(600);

    /// A liveness check that gives up after `n` empty slices (a wait that should end without
    /// a command must not hang the test).
    fn alive_for(n: u32) -> impl FnMut() -> Result<(), String> {
        let mut left = n;
        move || {
            if left == 0 {
                Err("gave up".into())
            } else {
                left -= 1;
                Ok(())
            }
        }
    }

    fn host(dir: &tempfile::TempDir, participants: usize) -> BarrierHost {
        BarrierHost::create(&dir.path().join("barrier"), participants, SECRET).unwrap()
    }

    fn client(dir: &tempfile::TempDir, index: usize) -> BarrierClient {
        BarrierClient::open(&dir.path().join("barrier"), SECRET, index).unwrap()
    }

    #[test]
    fn layout_is_a_header_and_one_cache_line_per_participant() {
        let dir = tempfile::tempdir().unwrap();
        let sizes: Vec<u64> = (1..=3)
            .map(|p| {
                let path = dir.path().join(format!("b{p}"));
                let _h = BarrierHost::create(&path, p, SECRET).unwrap();
                let len = std::fs::metadata(&path).unwrap().len();
                // Kept open (and mapped) only for the measurement.
                len
            })
            .collect();
        assert_eq!(
            sizes[1] - sizes[0],
            64,
            "one slot per participant: {sizes:?}"
        );
        assert_eq!(sizes[2] - sizes[1], 64, "{sizes:?}");
        let header = sizes[0] - 64;
        assert_eq!(
            header % 64,
            0,
            "the header fills whole cache lines: {sizes:?}"
        );
        // The header holds magic, secret, counts and 1 + 16 futex words on their own lines.
        assert!(header >= 64 * 17, "{sizes:?}");
        // The file is removed with the host.
        assert!(!dir.path().join("b1").exists());
    }

    #[test]
    fn open_checks_secret_size_and_index() {
        let dir = tempfile::tempdir().unwrap();
        let h = host(&dir, 2);
        let path = h.path().to_path_buf();
        assert!(matches!(
            BarrierClient::open(&path, SECRET, 2),
            Err(OpenError::Index {
                index: 2,
                participants: 2
            })
        ));
        // A file too short for a header, and one of the right size without the magic.
        let short = dir.path().join("short");
        std::fs::write(&short, [0u8; 16]).unwrap();
        assert!(matches!(
            BarrierClient::open(&short, SECRET, 0),
            Err(OpenError::WrongRun { .. })
        ));
        let blank = dir.path().join("blank");
        std::fs::write(
            &blank,
            vec![0u8; std::fs::metadata(&path).unwrap().len() as usize],
        )
        .unwrap();
        assert!(matches!(
            BarrierClient::open(&blank, SECRET, 0),
            Err(OpenError::WrongRun { .. })
        ));
        assert!(matches!(
            BarrierClient::open(&dir.path().join("missing"), SECRET, 0),
            Err(OpenError::Io { .. })
        ));
        // A client records its pid; a slot nobody opened reads 0.
        let _c = client(&dir, 1);
        assert_eq!(h.pid(1), std::process::id());
        assert_eq!(h.pid(0), 0);
    }

    #[test]
    fn a_command_reaches_its_group_with_every_field() {
        let dir = tempfile::tempdir().unwrap();
        let mut h = host(&dir, 3);
        let clients: Vec<BarrierClient> = (0..3).map(|i| client(&dir, i)).collect();
        assert_eq!(h.seq(), 0);
        let seq = h.issue(2, 2, Op::Round, 41, 3, 2);
        assert_eq!((seq, h.seq()), (1, 1));
        for c in &clients[..2] {
            let cmd = c.wait_for(2, seq, SLICE, alive_for(100)).unwrap();
            assert_eq!(
                cmd,
                Command {
                    seq,
                    op: Op::Round,
                    step: 41,
                    stage: 3,
                    round: 2
                }
            );
        }
        // Another group's word did not move: its waiter ends only by its liveness check.
        assert_eq!(
            clients[2].wait_for(1, seq, SLICE, alive_for(2)),
            Err(WaitEnd::Abandoned("gave up".into()))
        );
        // Nobody done yet: the deadline (already passed) reports two still working.
        assert_eq!(
            h.wait_round(Instant::now(), SLICE, || true),
            RoundWait::TimedOut(2)
        );
        assert_eq!(h.lagging(seq), [0, 1, 2]);
        clients[0].done(seq);
        assert_eq!(
            h.wait_round(Instant::now(), SLICE, || true),
            RoundWait::TimedOut(1)
        );
        assert_eq!(h.lagging(seq), [1, 2]);
        clients[1].done(seq);
        assert_eq!(
            h.wait_round(Instant::now(), SLICE, || true),
            RoundWait::Done
        );
        // issue_all reaches every group.
        let all = h.issue_all(3, Op::Exit, 42);
        for (g, c) in clients.iter().enumerate() {
            let cmd = c.wait_for(g, all, SLICE, alive_for(100)).unwrap();
            assert_eq!((cmd.seq, cmd.op, cmd.step), (all, Op::Exit, 42));
            assert_eq!((cmd.stage, cmd.round), (0, 0));
        }
    }

    #[test]
    fn a_woken_coordinator_sees_done_from_another_thread() {
        let dir = tempfile::tempdir().unwrap();
        let mut h = host(&dir, 1);
        let c = client(&dir, 0);
        let seq = h.issue(1, 1, Op::Prime, 0, 1, 1);
        let worker = std::thread::spawn(move || {
            let cmd = c.wait_for(1, seq, SLICE, alive_for(10_000)).unwrap();
            c.done(cmd.seq);
        });
        let far = Instant::now() + Duration::from_secs(60);
        assert_eq!(h.wait_round(far, SLICE, || true), RoundWait::Done);
        worker.join().unwrap();
        assert!(h.lagging(seq).is_empty());
    }

    #[test]
    fn the_first_failure_is_reported_and_poll_interrupts() {
        let dir = tempfile::tempdir().unwrap();
        let mut h = host(&dir, 3);
        let clients: Vec<BarrierClient> = (0..3).map(|i| client(&dir, i)).collect();
        h.issue(0, 3, Op::Setup, 0, 0, 0);
        assert_eq!(
            h.wait_round(Instant::now() + Duration::from_secs(60), SLICE, || false),
            RoundWait::Interrupted
        );
        clients[2].fail();
        clients[0].fail();
        let far = Instant::now() + Duration::from_secs(60);
        assert_eq!(h.wait_round(far, SLICE, || true), RoundWait::Failed(2));
    }

    #[test]
    fn stop_ends_a_sleeping_waiter_whose_word_it_bumps() {
        let dir = tempfile::tempdir().unwrap();
        let mut h = host(&dir, 2);
        let early = client(&dir, 0);
        let late = client(&dir, 1);
        let seq = h.issue(1, 2, Op::Round, 0, 1, 1);
        // A waiter for the *next* command of group 1, already asleep when the stop comes: the
        // stop bumps its word past that seq, which it must read as Stopped, not as a command.
        let waiter =
            std::thread::spawn(move || early.wait_for(1, seq + 1, SLICE, alive_for(10_000)));
        h.stop_all();
        assert_eq!(waiter.join().unwrap(), Err(WaitEnd::Stopped));
        // After the stop, even a command that was issued reads as Stopped.
        assert_eq!(
            late.wait_for(1, seq, SLICE, alive_for(10)),
            Err(WaitEnd::Stopped)
        );
    }

    /// Two-phase setup: no participant leaves the rendezvous before the last one has counted
    /// its board, and the last one wakes the sleeping ones.
    #[test]
    fn boards_created_returns_only_once_every_board_is() {
        use std::sync::Arc;
        use std::sync::atomic::{AtomicBool, Ordering};
        let dir = tempfile::tempdir().unwrap();
        let mut h = host(&dir, 3);
        h.expect_boards(3);
        let arrived: Arc<[AtomicBool; 3]> = Arc::new(Default::default());
        let workers: Vec<_> = (0..3)
            .map(|i| {
                let c = client(&dir, i);
                let arrived = arrived.clone();
                std::thread::spawn(move || {
                    arrived[i].store(true, Ordering::SeqCst);
                    let r = c.boards_created(SLICE, FAR, alive_for(10_000));
                    let all = arrived.iter().all(|a| a.load(Ordering::SeqCst));
                    (r, all)
                })
            })
            .collect();
        for w in workers {
            let (r, all) = w.join().unwrap();
            assert_eq!(r, Ok(()));
            assert!(all, "left the rendezvous before every board was created");
        }
    }

    /// Without the coordinator's count (publish–subscribe, check-agent, a host daemon) a
    /// participant does not wait, and the word is left at 0 (not wrapped below it).
    #[test]
    fn boards_created_without_a_count_does_not_wait() {
        let dir = tempfile::tempdir().unwrap();
        let _h = host(&dir, 2);
        let c = client(&dir, 0);
        assert_eq!(c.boards_created(SLICE, FAR, alive_for(0)), Ok(()));
        assert_eq!(c.boards_created(SLICE, FAR, alive_for(0)), Ok(()));
    }

    /// A participant waiting for a board that never comes (its creator failed) leaves when
    /// the coordinator stops the run, and a stopped run's rendezvous stays stopped.
    #[test]
    fn stop_ends_a_participant_waiting_for_the_other_boards() {
        let dir = tempfile::tempdir().unwrap();
        let mut h = host(&dir, 2);
        h.expect_boards(2);
        let early = client(&dir, 0);
        let waiter =
            std::thread::spawn(move || early.boards_created(SLICE, FAR, alive_for(10_000)));
        h.stop_all();
        assert_eq!(waiter.join().unwrap(), Err(WaitEnd::Stopped));
        // The other one arrives after the stop: it is the last, so the count reaches 0.
        assert_eq!(
            client(&dir, 1).boards_created(SLICE, FAR, alive_for(0)),
            Ok(())
        );
    }

    /// A participant whose coordinator is gone gives up waiting for the others.
    #[test]
    fn a_participant_waiting_for_boards_checks_its_parent() {
        let dir = tempfile::tempdir().unwrap();
        let mut h = host(&dir, 2);
        h.expect_boards(2);
        let c = client(&dir, 0);
        assert_eq!(
            c.boards_created(SLICE, FAR, alive_for(2)),
            Err(WaitEnd::Abandoned("gave up".to_string()))
        );
    }

    /// A participant that never counts itself (one built on an older runtime) delays the
    /// others' setup by the patience only: then they go on and their readers retry.
    #[test]
    fn a_participant_waiting_for_boards_goes_on_after_the_patience() {
        let dir = tempfile::tempdir().unwrap();
        let mut h = host(&dir, 2);
        h.expect_boards(2);
        let c = client(&dir, 0);
        assert_eq!(
            c.boards_created(SLICE, Duration::from_millis(20), alive_for(10_000)),
            Ok(())
        );
    }
}
