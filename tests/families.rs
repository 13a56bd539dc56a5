//! The plant families of `cosync_core::plants`, run by the real binary: the built-in
//! FitzHugh–Nagumo plant gives the SDK example's numbers bit for bit and `check` verifies its
//! σ with a Lur'e certificate; an equation plant with Van der Pol's equations gives Fig. 2
//! left's trajectory bit for bit; both in both modes, and `--set` reaches an equation plant's
//! parameters.

use crate::util::{arg, assert_same_bytes, examples, run, run_ok, topology};
use std::path::Path;

fn trajectory(dir: &Path) -> std::path::PathBuf {
    dir.join("trajectory.csv")
}

#[test]
fn fitzhugh_nagumo_is_the_sdk_example_in_both_modes() {
    let d = tempfile::tempdir().unwrap();
    let p = |s: &str| d.path().join(s);
    let file = topology("fitzhugh-nagumo");
    run_ok(&["run", arg(&file), "-q", "--out", arg(&p("mp"))]);
    run_ok(&[
        "run",
        arg(&file),
        "-q",
        "--in-process",
        "--out",
        arg(&p("ip")),
    ]);
    assert_same_bytes(&trajectory(&p("mp")), &trajectory(&p("ip")));
    // The SDK example (a custom agent, examples/custom-plant) on the same network: its
    // executable is found beside the coordinator, where cargo built it.
    let exe = &examples().custom_plant;
    let beside = Path::new(env!("CARGO_BIN_EXE_coordinator")).with_file_name("custom-plant");
    assert_eq!(exe.canonicalize().ok(), beside.canonicalize().ok());
    let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/custom-plant/topology.toml");
    run_ok(&["run", arg(&example), "-q", "--out", arg(&p("sdk"))]);
    assert_same_bytes(&trajectory(&p("mp")), &trajectory(&p("sdk")));
}

#[test]
fn check_verifies_fitzhugh_nagumo_with_its_lure_certificate() {
    let ran = run(&["check", arg(&topology("fitzhugh-nagumo"))]);
    let out = ran.stdout();
    assert_eq!(ran.code(), Some(0), "{out}\n{}", ran.stderr());
    assert!(
        out.contains("nodes 1–4: fitzhugh-nagumo (a = 0.7, b = 0.8, ε = 0.08, I = 0.5): σ = 1\n"),
        "{out}"
    );
    assert!(
        out.contains("nodes 1–4: Lur'e form with P = diag(1, 12.5): max eig(AᵀP + PA) = 0 (≤ 0 holds), ‖PB − Cᵀ‖ = 0 (PB = Cᵀ holds)"),
        "{out}"
    );
    assert!(
        out.contains("result: Theorem 1 (eq. (ContrAtNode)): all hypotheses hold"),
        "{out}"
    );
}

#[test]
fn an_equation_plant_is_the_built_in_van_der_pol_in_both_modes() {
    let d = tempfile::tempdir().unwrap();
    let p = |s: &str| d.path().join(s);
    let eq = topology("equations-vdp");
    run_ok(&[
        "run",
        arg(&topology("fig2-left")),
        "-q",
        "--out",
        arg(&p("vdp")),
    ]);
    run_ok(&["run", arg(&eq), "-q", "--out", arg(&p("mp"))]);
    run_ok(&[
        "run",
        arg(&eq),
        "-q",
        "--in-process",
        "--out",
        arg(&p("ip")),
    ]);
    assert_same_bytes(&trajectory(&p("vdp")), &trajectory(&p("mp")));
    assert_same_bytes(&trajectory(&p("mp")), &trajectory(&p("ip")));
    // `--set` edits an equation plant's parameters as it edits a built-in's.
    let steps = ["--steps", "2000"];
    run_ok(
        &[
            &[
                "run",
                arg(&topology("fig2-left")),
                "-q",
                "--in-process",
                "--set",
                "node_defaults.plant.nu=2.5",
                "--out",
                arg(&p("vdp2")),
            ][..],
            &steps,
        ]
        .concat(),
    );
    run_ok(
        &[
            &[
                "run",
                arg(&eq),
                "-q",
                "--set",
                "node_defaults.plant.params.nu=2.5",
                "--out",
                arg(&p("eq2")),
            ][..],
            &steps,
        ]
        .concat(),
    );
    assert_same_bytes(&trajectory(&p("vdp2")), &trajectory(&p("eq2")));
    let ran = run(&["check", arg(&eq)]);
    assert!(
        ran.stdout().contains(
            "nodes 1–4: equations (states x1, x2; y = x2): σ = 1 (the topology's `sigma`"
        ),
        "{}",
        ran.stdout()
    );
}

#[test]
fn a_bad_expression_exits_2_at_its_character() {
    let d = tempfile::tempdir().unwrap();
    let file = d.path().join("bad.toml");
    let line = r#"plant = { model = "equations", states = ["x1", "x2"], f = ["x2", "-x1 + mu*(x2 - x2^3/3)) + u"], y = "x2", params = { mu = 1 }, x0 = [0, 0] }"#;
    std::fs::write(
        &file,
        format!("[simulation]\nh = 0.01\nt_end = 1.0\n[graph]\nnodes = 2\nedges = [{{ from = 1, to = 2 }}]\n[node_defaults]\n{line}\n"),
    )
    .unwrap();
    let column = line.find("+ u").unwrap() - 1;
    for cmd in ["check", "run"] {
        let ran = run(&[cmd, arg(&file)]);
        assert_eq!(ran.code(), Some(2), "{cmd}: {}", ran.stderr());
        let want = format!(
            "{}:8:{column}: node_defaults.plant.f[2]: unmatched `)` (at character 23 of the expression)",
            file.display()
        );
        assert!(
            ran.stderr().contains(&want),
            "{cmd}: {}\nwanted {want}",
            ran.stderr()
        );
    }
}

/// fig3-left's integrator and lag edges written as equation edges, in the built-ins'
/// operation order (`η̇ = ϱ` or `-η + ϱ`, `v = η + ϱ`).
fn fig3_left_with_equation_edges() -> String {
    let text = std::fs::read_to_string(topology("fig3-left")).unwrap();
    let integrator = r#"dynamics = { model = "integrator", eta0 = { uniform = [-3.0, 3.0] } }"#;
    let lag = r#"dynamics = { model = "lag", eta0 = { uniform = [-3.0, 3.0] } }"#;
    assert!(text.contains(integrator) && text.contains(lag));
    let eq = |f: &str| {
        format!(
            r#"dynamics = {{ model = "equations", states = ["eta"], f = ["{f}"], v = "eta + varrho", x0 = {{ uniform = [-3.0, 3.0] }} }}"#
        )
    };
    text.replace(integrator, &eq("varrho"))
        .replace(lag, &eq("-eta + varrho"))
}

#[test]
fn equation_edges_are_the_built_in_dynamic_edges_in_both_modes() {
    let d = tempfile::tempdir().unwrap();
    let p = |s: &str| d.path().join(s);
    let eq = p("fig3-left-equations.toml");
    std::fs::write(&eq, fig3_left_with_equation_edges()).unwrap();
    run_ok(&[
        "run",
        arg(&topology("fig3-left")),
        "-q",
        "--in-process",
        "--out",
        arg(&p("builtin")),
    ]);
    run_ok(&["run", arg(&eq), "-q", "--out", arg(&p("mp"))]);
    run_ok(&[
        "run",
        arg(&eq),
        "-q",
        "--in-process",
        "--out",
        arg(&p("ip")),
    ]);
    assert_same_bytes(&trajectory(&p("builtin")), &trajectory(&p("mp")));
    assert_same_bytes(&trajectory(&p("mp")), &trajectory(&p("ip")));
    let ran = run(&["check", arg(&eq)]);
    assert!(
        ran.stdout().contains("written as equations"),
        "{}",
        ran.stdout()
    );
}

#[test]
fn a_bad_edge_expression_exits_2_at_its_character() {
    let d = tempfile::tempdir().unwrap();
    let file = d.path().join("bad.toml");
    let line = r#"dynamics = { model = "equations", states = ["eta"], f = ["-eta + rho"], v = "eta + varrho", x0 = [0] }"#;
    std::fs::write(
        &file,
        format!("[simulation]\nh = 0.01\nt_end = 1.0\n[graph]\nnodes = 2\nedges = [{{ from = 1, to = 2 }}]\n[node_defaults]\nplant = {{ model = \"van-der-pol\", x0 = [0, 0] }}\n[edge_defaults]\n{line}\n"),
    )
    .unwrap();
    let column = line.find("rho\"").unwrap() + 1;
    for cmd in ["check", "run"] {
        let ran = run(&[cmd, arg(&file)]);
        assert_eq!(ran.code(), Some(2), "{cmd}: {}", ran.stderr());
        let want = format!(
            "{}:10:{column}: edge_defaults.dynamics.f[1]: unknown name `rho`: expected a state (`eta`) or `varrho` (at character 8 of the expression)",
            file.display()
        );
        assert!(
            ran.stderr().contains(&want),
            "{cmd}: {}\nwanted {want}",
            ran.stderr()
        );
    }
}
