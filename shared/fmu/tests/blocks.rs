//! FMUs as blocks (docs/fmi.md, "FMUs as blocks"): the test FMUs of tests/fmus/blocks.c, each
//! alone against its closed form, their feedthrough read from ModelStructure, a chain
//! source → gain → lag → sensor run by the in-process reference against the same chain
//! written as Rust closures (bit for bit), Co-Simulation blocks, and every refusal.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::sync::atomic::AtomicBool;

use cosync_core::element::{Element, ExosystemElement};
use cosync_core::method::Method;
use cosync_core::models::Exosystem;
use cosync_core::network::{ElementConfig, ParticipantConfig, ParticipantKind};
use cosync_core::record::{Layout, RecordSink, SinkError};
use cosync_core::reference::{RunParams, run_elements};
use cosync_fmu::{BlockError, BlockSpec, Causality, FmuBlock, FmuError, Kind};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// target/fmus/, built once per test binary by scripts/build-test-fmus.sh (as tests/fmu.rs
/// builds it), so a clean clone works.
fn fmus() -> &'static Path {
    static BUILT: OnceLock<PathBuf> = OnceLock::new();
    BUILT.get_or_init(|| {
        let out = repo().join("target/fmus");
        let status = std::process::Command::new("bash")
            .arg(repo().join("scripts/build-test-fmus.sh"))
            .arg(&out)
            .status()
            .expect("running scripts/build-test-fmus.sh");
        assert!(
            status.success(),
            "scripts/build-test-fmus.sh failed: {status}"
        );
        out
    })
}

fn fmu(name: &str) -> PathBuf {
    fmus().join(name)
}

fn spec(
    inputs: &[&str],
    outputs: &[&str],
    parameters: &[(&str, f64)],
    index: &[Option<usize>],
) -> BlockSpec {
    BlockSpec {
        inputs: inputs.iter().map(|s| s.to_string()).collect(),
        outputs: outputs.iter().map(|s| s.to_string()).collect(),
        parameters: parameters
            .iter()
            .map(|(n, v)| (n.to_string(), *v))
            .collect(),
        input_index: index.to_vec(),
    }
}

fn open(name: &str, spec: BlockSpec) -> FmuBlock {
    FmuBlock::open(&fmu(name), spec).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// The outputs of `block` at `(t, x)` with flat inputs `inputs`.
fn outputs(block: &mut FmuBlock, t: f64, x: &[f64], inputs: &[f64]) -> Vec<f64> {
    let mut out = vec![f64::NAN; block.output_names().len()];
    block.outputs(t, x, inputs, &mut out);
    out
}

fn derivative(block: &mut FmuBlock, t: f64, x: &[f64], inputs: &[f64]) -> Vec<f64> {
    let mut dx = vec![f64::NAN; x.len()];
    block.derivative(t, x, inputs, &mut dx, &mut []);
    dx
}

#[test]
fn each_block_alone_is_its_closed_form() {
    for v in ["2", "3"] {
        let (a, w) = (1.5, 2.0);
        let mut source = open(
            &format!("source{v}.fmu"),
            spec(&[], &["y"], &[("amplitude", a), ("omega", w)], &[]),
        );
        assert!(source.state_names().is_empty());
        assert_eq!(source.output_names(), ["y"]);
        for t in [0.0, 0.3, 1.7, 12.25] {
            assert_eq!(
                outputs(&mut source, t, &[], &[]),
                [a * (w * t).sin()],
                "source{v} at t = {t}"
            );
        }

        // The gain's input is value 1 of the flat inputs; value 0 belongs to someone else.
        let k = 3.0;
        let mut gain = open(
            &format!("gain{v}.fmu"),
            spec(&["u"], &["y"], &[("k", k)], &[Some(1)]),
        );
        for u in [0.0, -1.25, 7.5e-3] {
            assert_eq!(
                outputs(&mut gain, 0.5, &[], &[99.0, u]),
                [k * u],
                "gain{v} at u = {u}"
            );
        }

        let tau = 0.4;
        let mut lag = open(
            &format!("lag{v}.fmu"),
            spec(&["u"], &["y"], &[("tau", tau)], &[Some(0)]),
        );
        assert_eq!(lag.state_names(), ["x"]);
        assert_eq!(lag.initial_state(), [0.25]);
        for (t, x, u) in [(0.0, 0.25, 1.0), (0.7, -2.0, 0.5), (3.1, 1e-3, -4.0)] {
            assert_eq!(
                derivative(&mut lag, t, &[x], &[u]),
                [(u - x) / tau],
                "lag{v} at {t}, {x}, {u}"
            );
            // y = x, without reading u: a NaN in its place changes nothing.
            assert_eq!(
                outputs(&mut lag, t, &[x], &[f64::NAN]),
                [x],
                "lag{v} output"
            );
        }

        let offset = -0.3;
        let mut sensor = open(
            &format!("sensor{v}.fmu"),
            spec(&["u"], &["y"], &[("offset", offset)], &[Some(0)]),
        );
        for u in [0.0, 2.5, -1e10] {
            assert_eq!(
                outputs(&mut sensor, 1.0, &[], &[u]),
                [u + offset],
                "sensor{v} at u = {u}"
            );
        }
        // Unconnected, the input keeps its start value 0.
        let mut alone = open(
            &format!("sensor{v}.fmu"),
            spec(&["u"], &["y"], &[], &[None]),
        );
        assert_eq!(outputs(&mut alone, 1.0, &[], &[5.0]), [0.0 + 0.1]);
    }
}

#[test]
fn feedthrough_is_read_from_the_output_dependencies() {
    for v in ["2", "3"] {
        let one = |name: &str| {
            open(
                &format!("{name}{v}.fmu"),
                spec(&["u"], &["y"], &[], &[Some(0)]),
            )
        };
        let (gain, lag, sensor) = (one("gain"), one("lag"), one("sensor"));
        assert!(gain.feedthrough_of_input("u"), "gain{v}");
        assert!(sensor.feedthrough_of_input("u"), "sensor{v}");
        assert!(!lag.feedthrough_of_input("u"), "lag{v}");
        assert!(!gain.feedthrough_of_input("no-such-input"));
        assert_eq!(gain.feedthrough(), [true]);
        assert_eq!(lag.feedthrough(), [false]);
        let source = open(&format!("source{v}.fmu"), spec(&[], &["y"], &[], &[]));
        assert!(!source.feedthrough_of_input("u"));
        assert!(
            source.feedthrough().is_empty(),
            "the source has no input ports"
        );
    }
    // Without a dependencies attribute the output depends on everything (both standards).
    let nodeps = open("lagnodeps2.fmu", spec(&["u"], &["y"], &[], &[Some(0)]));
    assert!(nodeps.feedthrough_of_input("u"));
    // The same from the inspection, before anything is loaded.
    let inspected = FmuBlock::inspect(&fmu("sensor2.fmu")).unwrap();
    assert!(inspected.depends("y", "u"));
    assert!(
        !FmuBlock::inspect(&fmu("lag3.fmu"))
            .unwrap()
            .depends("y", "u")
    );
}

#[test]
fn port_widths_turn_input_feedthrough_into_port_feedthrough() {
    // Inputs u (value 2, feedthrough) of a sensor; ports 2 and 1 values wide: u is port 1's.
    let mut sensor = open("sensor2.fmu", spec(&["u"], &["y"], &[], &[Some(2)]));
    // Before the widths are known: every port feedthrough, one entry per value up to u's.
    assert_eq!(sensor.feedthrough(), [true, true, true]);
    sensor.set_port_widths(&[2, 1]).unwrap();
    assert_eq!(sensor.feedthrough(), [false, true]);
    sensor.set_port_widths(&[3]).unwrap();
    assert_eq!(sensor.feedthrough(), [true]);
    let e = sensor.set_port_widths(&[1, 1]).unwrap_err();
    assert!(
        matches!(
            e,
            BlockError::PortWidths {
                index: 2,
                width: 2,
                ..
            }
        ),
        "{e}"
    );
    assert!(
        e.to_string().contains("sensor2.fmu") && e.to_string().contains("`u`"),
        "{e}"
    );
}

#[test]
fn inspect_lists_connectors_with_causality_type_and_start() {
    let i = FmuBlock::inspect(&fmu("sensor2.fmu")).unwrap();
    assert_eq!(i.kind, Kind::ModelExchange);
    assert!(i.events.is_none());
    let names: Vec<(&str, Causality, &str, bool, Option<f64>)> = i
        .connectors
        .iter()
        .map(|c| {
            (
                c.name.as_str(),
                c.causality,
                c.type_name.as_str(),
                c.real,
                c.start,
            )
        })
        .collect();
    assert_eq!(
        names,
        [
            ("y", Causality::Output, "Real", true, None),
            ("u", Causality::Input, "Real", true, Some(0.0)),
            ("offset", Causality::Parameter, "Real", true, Some(0.1)),
            ("count", Causality::Input, "Integer", false, Some(0.0)),
        ]
    );
    let lag = FmuBlock::inspect(&fmu("lag3.fmu")).unwrap();
    assert_eq!(lag.states, ["x"]);
    assert!(
        lag.connectors.iter().all(|c| c.name != "x"),
        "a local state is no connector"
    );
    assert_eq!(
        FmuBlock::inspect(&fmu("lag2cs.fmu")).unwrap().kind,
        Kind::CoSimulation
    );
    let relay = FmuBlock::inspect(&fmu("relay2.fmu")).unwrap();
    assert!(
        relay
            .events
            .is_some_and(|e| e.contains("1 event indicator"))
    );
}

/// Every recorded row.
#[derive(Default)]
struct Rows(Vec<(u64, f64, Vec<f64>)>);

impl RecordSink for Rows {
    fn begin(&mut self, _: &Layout) -> Result<(), SinkError> {
        Ok(())
    }
    fn record(&mut self, step: u64, t: f64, values: &[f64]) -> Result<(), SinkError> {
        self.0.push((step, t, values.to_vec()));
        Ok(())
    }
}

type Out = Box<dyn Fn(f64, &[f64], &[f64]) -> f64>;
type Der = Box<dyn Fn(f64, &[f64], &[f64]) -> f64>;

/// A one-output element of closures: the chain's blocks written by hand.
struct Closure {
    states: Vec<String>,
    feedthrough: Vec<bool>,
    out: Out,
    der: Option<Der>,
}

impl Element for Closure {
    fn state_names(&self) -> Vec<String> {
        self.states.clone()
    }
    fn output_names(&self) -> Vec<String> {
        vec!["y".into()]
    }
    fn signal_names(&self) -> Vec<String> {
        Vec::new()
    }
    fn feedthrough(&self) -> Vec<bool> {
        self.feedthrough.clone()
    }
    fn outputs(&mut self, t: f64, x: &[f64], inputs: &[f64], out: &mut [f64]) {
        out[0] = (self.out)(t, x, inputs);
    }
    fn derivative(&mut self, t: f64, x: &[f64], inputs: &[f64], dx: &mut [f64], _: &mut [f64]) {
        if let Some(der) = &self.der {
            dx[0] = der(t, x, inputs);
        }
    }
}

/// The participants of a chain listed from its end: participant p's one input port reads
/// participant p + 1, the last has no input. Listed this way round, a wrong feedthrough
/// declaration shows in process too (a participant evaluated before its source would read the
/// source's output of the previous stage). run_elements runs the elements it is given; the
/// configuration's `element` is only rebuilt at scheduled events (there are none), so a
/// constant exosystem stands in for it.
fn chain_participants(x0: Vec<Vec<f64>>) -> Vec<ParticipantConfig> {
    let n = x0.len();
    x0.into_iter()
        .enumerate()
        .map(|(p, x0)| ParticipantConfig {
            name: format!("block{}", p + 1),
            kind: ParticipantKind::Exosystem,
            id: p + 1,
            element: ElementConfig::Exosystem(ExosystemElement {
                model: Exosystem::constant(),
            }),
            x0,
            inputs: if p + 1 == n { Vec::new() } else { vec![p + 1] },
        })
        .collect()
}

const A: f64 = 1.5;
const W: f64 = 2.0;
const K: f64 = 3.0;
const TAU: f64 = 0.4;
const OFFSET: f64 = -0.3;

fn run(
    participants: &[ParticipantConfig],
    elements: Vec<Box<dyn Element>>,
    method: Method,
) -> Rows {
    let mut rows = Rows::default();
    let params = RunParams {
        h: 0.01,
        steps: 300,
        record_every: 1,
        method,
        control: None,
    };
    run_elements(
        participants,
        elements,
        params,
        &mut rows,
        &AtomicBool::new(false),
    )
    .expect("the chain runs");
    rows
}

fn fmu_chain(v: &str) -> Vec<Box<dyn Element>> {
    let mut blocks = vec![
        open(
            &format!("source{v}.fmu"),
            spec(&[], &["y"], &[("amplitude", A), ("omega", W)], &[]),
        ),
        open(
            &format!("gain{v}.fmu"),
            spec(&["u"], &["y"], &[("k", K)], &[Some(0)]),
        ),
        open(
            &format!("lag{v}.fmu"),
            spec(&["u"], &["y"], &[("tau", TAU)], &[Some(0)]),
        ),
        open(
            &format!("sensor{v}.fmu"),
            spec(&["u"], &["y"], &[("offset", OFFSET)], &[Some(0)]),
        ),
    ];
    for b in &mut blocks[1..] {
        b.set_port_widths(&[1]).unwrap();
    }
    blocks
        .into_iter()
        .rev()
        .map(|b| Box::new(b) as Box<dyn Element>)
        .collect()
}

/// From the chain's end, as [`chain_participants`] lists it.
fn closure_chain() -> Vec<Box<dyn Element>> {
    let none: Vec<String> = Vec::new();
    let mut chain: Vec<Box<dyn Element>> = vec![
        Box::new(Closure {
            states: none.clone(),
            feedthrough: vec![],
            out: Box::new(|t, _, _| A * (W * t).sin()),
            der: None,
        }),
        Box::new(Closure {
            states: none.clone(),
            feedthrough: vec![true],
            out: Box::new(|_, _, u| K * u[0]),
            der: None,
        }),
        Box::new(Closure {
            states: vec!["x".into()],
            feedthrough: vec![false],
            out: Box::new(|_, x, _| x[0]),
            der: Some(Box::new(|_, x, u| (u[0] - x[0]) / TAU)),
        }),
        Box::new(Closure {
            states: none,
            feedthrough: vec![true],
            out: Box::new(|_, _, u| u[0] + OFFSET),
            der: None,
        }),
    ];
    chain.reverse();
    chain
}

#[test]
fn a_chain_of_fmu_blocks_is_the_chain_of_closures_bit_for_bit() {
    let participants = chain_participants(vec![vec![], vec![0.25], vec![], vec![]]);
    for method in [Method::Rk4, Method::Heun] {
        let reference = run(&participants, closure_chain(), method);
        assert_eq!(reference.0.len(), 301);
        // Row: sensor y, lag x and y, gain y, source y. The lag moved, the sensor reads the
        // lag's output of the same stage: the chain computes something.
        let last = &reference.0[300].2;
        assert!(last.iter().all(|v| v.is_finite()));
        assert!((last[1] - 0.25).abs() > 0.1, "{last:?}");
        assert_eq!(last[0], last[2] + OFFSET);
        for v in ["2", "3"] {
            let rows = run(&participants, fmu_chain(v), method);
            assert_eq!(rows.0.len(), reference.0.len());
            for (a, b) in rows.0.iter().zip(&reference.0) {
                let bits = |r: &[f64]| r.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!((a.0, a.1.to_bits()), (b.0, b.1.to_bits()));
                assert_eq!(
                    bits(&a.2),
                    bits(&b.2),
                    "FMI {v}, {method:?}, step {}: {:?} vs {:?}",
                    a.0,
                    a.2,
                    b.2
                );
            }
        }
    }
}

#[test]
fn co_simulation_blocks_step_once_per_step_with_their_inputs_held() {
    // A constant input 1 into the lag as Co-Simulation: its state is its output, which after
    // each step is the FMU's own RK4 step of the lag (to the rounding of the slope trick).
    for name in ["lag2cs.fmu", "lag3cs.fmu"] {
        let lag = open(name, spec(&["u"], &["y"], &[("tau", TAU)], &[Some(0)]));
        assert_eq!(lag.state_names(), ["cs_y"]);
        assert!(
            !lag.feedthrough_of_input("u"),
            "its outputs are held states"
        );
        let participants = chain_participants(vec![lag.initial_state(), vec![]]);
        assert_eq!(participants[0].x0, [0.25]);
        let one: Box<dyn Element> = Box::new(Closure {
            states: Vec::new(),
            feedthrough: vec![],
            out: Box::new(|_, _, _| 1.0),
            der: None,
        });
        let rows = run(&participants, vec![Box::new(lag), one], Method::Rk4);
        let (h, mut x) = (0.01, 0.25f64);
        let f = |x: f64| (1.0 - x) / TAU;
        for (step, _, row) in &rows.0[1..] {
            let (k1, k2) = (f(x), f(x + h / 2.0 * f(x)));
            let k3 = f(x + h / 2.0 * k2);
            let k4 = f(x + h * k3);
            x += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
            // Row: the lag's state and output, then the constant's output.
            assert!(
                (row[0] - x).abs() <= 4.0 * f64::EPSILON,
                "{name} step {step}: {} vs {x}",
                row[0]
            );
            assert_eq!(row[0].to_bits(), row[1].to_bits());
        }
        assert!(x > 0.99, "the lag reached its input: {x}");
    }
    // A Co-Simulation gain holds k u of the step's first stage.
    let mut gain = open("gain2cs.fmu", spec(&["u"], &["y"], &[("k", K)], &[Some(0)]));
    let h = 0.1;
    let x = gain.initial_state();
    assert_eq!(x, [0.0]);
    let mut dx = [f64::NAN];
    for (stage, t) in [(1, 0.0), (2, h / 2.0)] {
        gain.derivative(t, &x, &[2.0 * stage as f64], &mut dx, &mut []);
    }
    assert_eq!(
        dx,
        [1.2 * (K * 2.0 - 0.0) / h],
        "DoStep took u = 2 of the first stage"
    );
}

fn refusal(name: &str, spec: BlockSpec) -> BlockError {
    match FmuBlock::open(&fmu(name), spec) {
        Ok(_) => panic!("{name} was accepted"),
        Err(e) => e,
    }
}

#[test]
fn bad_connectors_and_files_are_refused_naming_the_file_and_the_variable() {
    let says = |e: &BlockError, parts: &[&str]| {
        let text = e.to_string();
        for p in parts {
            assert!(text.contains(p), "`{text}` does not say {p}");
        }
        assert!(e.is_bad_input(), "{text}");
    };
    let e = refusal("gain2.fmu", spec(&["v"], &["y"], &[], &[Some(0)]));
    assert!(
        matches!(
            &e,
            BlockError::UnknownConnector {
                role: Causality::Input,
                ..
            }
        ),
        "{e}"
    );
    says(
        &e,
        &["gain2.fmu", "input connector `v`", "its input variables: u"],
    );

    let e = refusal("gain2.fmu", spec(&["u"], &["u"], &[], &[Some(0)]));
    assert!(
        matches!(
            &e,
            BlockError::WrongCausality {
                role: Causality::Output,
                ..
            }
        ),
        "{e}"
    );
    says(
        &e,
        &[
            "gain2.fmu",
            "`u`",
            "causality \"input\", expected \"output\"",
        ],
    );
    let e = refusal("gain3.fmu", spec(&[], &["y"], &[("y", 1.0)], &[]));
    says(
        &e,
        &[
            "gain3.fmu",
            "parameter connector `y`",
            "causality \"output\"",
        ],
    );

    let e = refusal("sensor2.fmu", spec(&["count"], &["y"], &[], &[Some(0)]));
    assert!(matches!(&e, BlockError::NotReal { .. }), "{e}");
    says(
        &e,
        &[
            "sensor2.fmu",
            "`count`",
            "is Integer, expected a real variable",
        ],
    );
    let e = refusal("sensor3.fmu", spec(&["count"], &["y"], &[], &[Some(0)]));
    says(&e, &["sensor3.fmu", "`count`", "is Int32"]);

    let e = refusal("no-such-block.fmu", spec(&["u"], &["y"], &[], &[Some(0)]));
    assert!(matches!(&e, BlockError::Fmu(FmuError::Read { .. })), "{e}");
    says(&e, &["no-such-block.fmu"]);

    let e = refusal("gain2.fmu", spec(&["u"], &["y"], &[], &[]));
    says(
        &e,
        &["gain2.fmu", "1 input connector(s) but 0 input index(es)"],
    );
    let e = refusal(
        "gain2.fmu",
        spec(&["u", "u"], &["y"], &[], &[Some(0), Some(1)]),
    );
    says(&e, &["gain2.fmu", "input connector `u` is named twice"]);
}

#[test]
fn fmus_with_events_are_refused_as_blocks() {
    let vdp = |name| refusal(name, spec(&["u"], &["y"], &[], &[Some(0)]));
    for (name, what) in [
        ("relay2.fmu", "it declares 1 event indicator(s)"),
        ("relay3.fmu", "it declares 1 event indicator(s)"),
        ("hyst2.fmu", "fmi2CompletedIntegratorStep"),
        ("hyst3.fmu", "needsCompletedIntegratorStep"),
        ("timed2.fmu", "it defines a time event at t = 1.3"),
        ("timed3.fmu", "it defines a time event at t = 1.3"),
    ] {
        let e = vdp(name);
        assert!(matches!(&e, BlockError::Events { .. }), "{name}: {e}");
        let text = e.to_string();
        assert!(text.contains(name) && text.contains(what), "{text}");
        assert!(text.contains("cannot be a block yet"), "{text}");
    }
    // The same model without events is a block.
    let mut vdp2 = open(
        "vdp2.fmu",
        spec(&["u", "d"], &["y"], &[("mu", 1.0)], &[Some(0), None]),
    );
    assert_eq!(vdp2.state_names(), ["x1", "x2"]);
    // vdp2's <Outputs><Unknown index="7"/> has no dependencies attribute: y counts as
    // depending on everything, u included (both standards' reading).
    assert!(vdp2.feedthrough_of_input("u"));
    let dx = derivative(&mut vdp2, 0.0, &[2.0, 0.0], &[0.5]);
    assert!(dx.iter().all(|v| v.is_finite()));
}

#[test]
fn a_failed_fmu_call_in_a_stage_gives_nan_and_keeps_the_call() {
    // vdp2's `fault = 1` makes fmi2GetDerivatives return Error from `fault_time` on.
    let mut vdp2 = open(
        "vdp2.fmu",
        spec(
            &["u"],
            &["y"],
            &[("fault", 1.0), ("fault_time", 0.5)],
            &[Some(0)],
        ),
    );
    let fault = vdp2.fault();
    assert!(
        derivative(&mut vdp2, 0.25, &[2.0, 0.0], &[0.0])
            .iter()
            .all(|v| v.is_finite())
    );
    assert!(fault.borrow().is_none());
    assert!(
        derivative(&mut vdp2, 0.75, &[2.0, 0.0], &[0.0])
            .iter()
            .all(|v| v.is_nan())
    );
    let kept = fault.borrow().clone().expect("the failed call is kept");
    assert_eq!((kept.function, kept.t), ("fmi2GetDerivatives", 0.75));
    assert_eq!(kept.status.to_string(), "Error");
}
