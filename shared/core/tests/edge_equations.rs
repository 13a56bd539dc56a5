//! Equation edges in the topology: they parse into a dynamic edge with their own states, and
//! misplaced keys, wrong counts and reserved names are refused with the field.

use cosync_core::models::EdgeDynamics;
use cosync_core::topology::{EdgeSpec, Topology, TopologyError, parse};

fn topology(dynamics: &str, q_plant: &str) -> String {
    format!(
        "[simulation]\nh = 0.01\nt_end = 1.0\n[graph]\nnodes = 2\nedges = [{{ from = 1, to = 2 }}]\n[node_defaults]\nplant = {q_plant}\n[edge_defaults]\ndynamics = {dynamics}\n"
    )
}

const VDP: &str = "{ model = \"van-der-pol\", x0 = [0, 0] }";

fn ok(dynamics: &str) -> Topology {
    parse(&topology(dynamics, VDP), "t.toml", None).unwrap_or_else(|e| panic!("{e}"))
}

fn err(dynamics: &str) -> TopologyError {
    parse(&topology(dynamics, VDP), "t.toml", None).expect_err("a bad edge")
}

#[test]
fn an_equation_edge_has_its_states_and_initial_state() {
    let t = ok(
        "{ model = \"equations\", states = [\"p\", \"w\"], f = [\"w\", \"-c*p - w + varrho\"], v = \"p + varrho\", params = { c = 2 }, x0 = [0.5, -1] }",
    );
    let EdgeSpec::Dynamic { model, state0 } = &t.edges[0] else {
        panic!("{:?}", t.edges[0])
    };
    assert_eq!(state0, &[0.5, -1.0]);
    assert_eq!(model.state_names(), ["p", "w"]);
    let EdgeDynamics::Equations(e) = &model.dynamics else {
        panic!("{model:?}")
    };
    let mut dx = [0.0; 2];
    model.derivative_q(&[0.5, -1.0], &[3.0], &mut dx);
    assert_eq!(dx, [-1.0, -2.0 * 0.5 + 1.0 + 3.0]);
    assert_eq!(model.output(&[0.5, -1.0], 3.0), 3.5);
    assert_eq!(e.describe(), "equations (states p, w; v = p + varrho)");
}

#[test]
fn misplaced_keys_counts_and_names_are_refused() {
    let e = err(
        "{ model = \"equations\", states = [\"eta\"], f = [\"varrho\"], v = \"eta\", eta0 = [0] }",
    );
    assert!(
        e.message
            .starts_with("`eta0` does not apply to edge dynamics model `equations`"),
        "{e}"
    );
    let e = err("{ model = \"lag\", eta0 = [0], f = [\"varrho\"] }");
    assert!(
        e.message
            .starts_with("`f` does not apply to edge dynamics model `lag`"),
        "{e}"
    );
    let e = err(
        "{ model = \"equations\", states = [\"eta\"], f = [\"varrho\", \"1\"], v = \"eta\", x0 = [0] }",
    );
    assert!(e.message.starts_with("expected 1 expression"), "{e}");
    let e = err(
        "{ model = \"equations\", states = [\"varrho\"], f = [\"1\"], v = \"varrho\", x0 = [0] }",
    );
    assert!(e.message.contains("is reserved"), "{e}");
    let e =
        err("{ model = \"equations\", states = [\"eta\"], f = [\"t\"], v = \"eta\", x0 = [0] }");
    assert!(e.message.contains("do not read the time"), "{e}");
    let e = err("{ model = \"equations\", states = [\"eta\"], f = [\"varrho\"], v = \"eta\" }");
    assert!(e.message.starts_with("missing `x0`"), "{e}");
    let e = err(
        "{ model = \"equations\", states = [\"eta\"], f = [\"varrho\"], v = [\"eta\", \"eta\"], x0 = [0] }",
    );
    assert!(e.message.starts_with("expected 1 output expression"), "{e}");
}
