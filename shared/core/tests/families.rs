//! The plant families of `cosync_core::plants`: FitzHugh–Nagumo and equation plants parse
//! with their own TOML forms, and bad values are refused with the file position, the field
//! and (inside an expression) the character of the error.

use cosync_core::models::Plant;
use cosync_core::plants::Builtin;
use cosync_core::plants::fitzhugh_nagumo::FitzHughNagumo;
use cosync_core::topology::{PlantKind, Topology, TopologyError, parse};

fn topology(plant: &str) -> String {
    format!(
        "[simulation]\nh = 0.01\nt_end = 1.0\n[graph]\nnodes = 2\nedges = [{{ from = 1, to = 2 }}]\n[node_defaults]\nplant = {plant}\n"
    )
}

fn ok(plant: &str) -> Topology {
    parse(&topology(plant), "t.toml", None).unwrap_or_else(|e| panic!("{e}"))
}

fn err(plant: &str) -> TopologyError {
    parse(&topology(plant), "t.toml", None).expect_err("a bad plant")
}

/// Column (1-based) of `needle` in the plant line (line 8, after `plant = `).
fn col(plant: &str, needle: &str) -> usize {
    "plant = ".len() + plant.find(needle).expect("needle") + 1
}

#[test]
fn fitzhugh_nagumo_has_its_own_keys_and_defaults() {
    let t = ok("{ model = \"fitzhugh-nagumo\", a = 0.5, x0 = [0.1, 0.2] }");
    let PlantKind::BuiltIn(Plant::Family(Builtin::FitzHughNagumo(p))) = &t.nodes[0].plant.kind
    else {
        panic!("{:?}", t.nodes[0].plant.kind)
    };
    assert_eq!(
        *p,
        FitzHughNagumo {
            a: 0.5,
            b: 0.8,
            eps: 0.08,
            current: 0.5
        }
    );
    assert_eq!(t.nodes[1].plant.x0, [0.1, 0.2]);
    let plant = "{ model = \"fitzhugh-nagumo\", eps = 0, x0 = [0, 0] }";
    let e = err(plant);
    assert_eq!(
        (e.location.line, e.location.column),
        (8, col(plant, "0, x0"))
    );
    assert_eq!(e.field, "node_defaults.plant.eps");
    assert_eq!(e.message, "expected a finite number > 0, found 0");
    let e = err("{ model = \"fitzhugh-nagumo\", b = -1, x0 = [0, 0] }");
    assert_eq!(
        e.message,
        "expected a number >= 0 (σ = 1 needs it), found -1"
    );
    // Another model's key, and a key of no model: the family's keys are listed.
    let plant = "{ model = \"fitzhugh-nagumo\", x0 = [0, 0], nu = 1 }";
    let e = err(plant);
    assert_eq!(e.field, "node_defaults.plant.nu");
    assert_eq!((e.location.line, e.location.column), (8, col(plant, "nu")));
    assert_eq!(
        e.message,
        "unknown key `nu` for plant model `fitzhugh-nagumo` (it takes `a`, `b`, `eps`, `current`, `x0`)"
    );
    let e = err("{ model = \"fitzhugh-nagumo\", a = [[1]], x0 = [0, 0] }");
    assert_eq!(e.field, "node_defaults.plant.a");
    let e = err("{ model = \"fitzhugh-nagumo\", x0 = [0, 0, 0] }");
    assert!(
        e.message.starts_with(
            "expected 2 numbers (the state dimension of plant model `fitzhugh-nagumo`)"
        ),
        "{e}"
    );
    let e = err("{ model = \"fitzhugh-nagumo\" }");
    assert!(e.message.starts_with("missing `x0`"), "{e}");
}

const VDP: &str = "{ model = \"equations\", states = [\"x1\", \"x2\"], f = [\"x2\", \"-x1 + mu*(x2 - x2*x2*x2/3) + u + d\"], y = \"x2\", params = { mu = 1.5 }, sigma = 1.5, x0 = [0.5, 0] }";

#[test]
fn equation_plants_compute_what_they_say() {
    let t = ok(VDP);
    let PlantKind::BuiltIn(plant @ Plant::Family(Builtin::Equations(eq))) = &t.nodes[0].plant.kind
    else {
        panic!("{:?}", t.nodes[0].plant.kind)
    };
    assert_eq!(eq.states, ["x1", "x2"]);
    assert_eq!(plant.known_sigma(), Some(1.5));
    assert!(!plant.has_lure_form() && plant.storage_matrix().is_none());
    let builtin = Plant::van_der_pol(1.5);
    let x = [0.7, -1.1];
    let (mut a, mut b) = ([0.0; 2], [0.0; 2]);
    plant.derivative(&x, 0.3, -0.2, &mut a);
    builtin.derivative(&x, 0.3, -0.2, &mut b);
    assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits));
    assert_eq!(plant.output(&x), builtin.output(&x));
    assert_eq!(plant.state_names(), ["x1", "x2"]);
    // q outputs from a list: u1, u2, d1, d2 exist.
    let t = ok(
        "{ model = \"equations\", states = [\"a\", \"b\"], f = [\"-a + u1 + d1\", \"-b + u2 + d2 + sin(t)\"], y = [\"a\", \"b\"], x0 = { uniform = [-1, 1] } }",
    );
    assert_eq!(t.q, 2);
    assert_eq!(t.nodes[0].plant.kind.sigma(), None);
}

#[test]
fn bad_expressions_point_at_their_character() {
    let plant =
        "{ model = \"equations\", states = [\"x\"], f = [\"-x + * u\"], y = \"x\", x0 = [0] }";
    let e = err(plant);
    assert_eq!(e.field, "node_defaults.plant.f[1]");
    assert_eq!((e.location.line, e.location.column), (8, col(plant, "* u")));
    assert_eq!(
        e.message,
        "expected a number, a name or `(`, found `*` (at character 6 of the expression)"
    );
    let plant = "{ model = \"equations\", states = [\"x\"], f = [\"-x + mu*u\"], y = \"x\", params = { nu = 1 }, x0 = [0] }";
    let e = err(plant);
    assert_eq!(
        (e.location.line, e.location.column),
        (8, col(plant, "mu*u"))
    );
    assert!(e.message.starts_with("unknown name `mu`: expected a state (`x`), a parameter of `params` (`nu`), `u`, `d` or `t`; did you mean `nu`?"), "{e}");
    let e =
        err("{ model = \"equations\", states = [\"x\"], f = [\"-x\"], y = \"x + u\", x0 = [0] }");
    assert_eq!(e.field, "node_defaults.plant.y");
    assert!(e.message.contains("`u` cannot appear in `y`"), "{e}");
    let e = err(
        "{ model = \"equations\", states = [\"x\"], f = [\"-x\", \"1\"], y = \"x\", x0 = [0] }",
    );
    assert_eq!(e.field, "node_defaults.plant.f");
    assert!(
        e.message
            .starts_with("expected 1 expression (one per state: x), found 2"),
        "{e}"
    );
    let e = err(
        "{ model = \"equations\", states = [\"x\", \"x\"], f = [\"-x\", \"1\"], y = \"x\", x0 = [0, 0] }",
    );
    assert_eq!(e.field, "node_defaults.plant.states[2]");
    let e = err("{ model = \"equations\", states = [\"k\"], f = [\"-k\"], y = \"k\", x0 = [0] }");
    assert!(e.message.contains("node controller's state name"), "{e}");
    let e = err(
        "{ model = \"equations\", states = [\"x\"], f = [\"-x\"], y = \"x\", params = { u = 1 }, x0 = [0] }",
    );
    assert_eq!(e.field, "node_defaults.plant.params.u");
    let e = err("{ model = \"equations\", states = [\"x\"], f = [\"-x\"], x0 = [0] }");
    assert!(e.message.starts_with("missing `y`"), "{e}");
    let e = err(
        "{ model = \"equations\", states = [\"x\"], f = [\"-x\"], y = \"x\", x0 = [0], command = \"a\" }",
    );
    assert!(e.message.starts_with("unknown key `command` for plant model `equations` (it takes `states`, `f`, `y`, `params`, `sigma`, `x0`)"), "{e}");
}

#[test]
fn the_older_models_read_as_before() {
    let e = err("{ model = \"van-der-paul\", nu = 1.0, x0 = [0.1, 0.2] }");
    assert_eq!(
        e.message,
        "unknown plant model `van-der-paul`: expected one of `van-der-pol`, `chua`, `lure`, `custom`, `fmu`, `fitzhugh-nagumo`, `equations`"
    );
    let t = ok(
        "{ model = \"lure\", a = [[0, 1], [-1, 0]], b = [0, 1], c = [0, 1], phi = { kind = \"cubic\", c3 = 1, c1 = -1 }, x0 = [0, 0] }",
    );
    assert!(matches!(
        t.nodes[0].plant.kind,
        PlantKind::BuiltIn(Plant::Family(Builtin::Lure(_)))
    ));
}
