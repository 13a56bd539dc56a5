//! `check-agent --method bs32|dopri5`: the scripted coordinator walks protocol 2 (the
//! attempts' rounds, the error part read from the agent's barrier slot, the script's
//! decisions and the decide commands, one attempt rejected and retried with half the step).
//! The error parts the agent reported are held, bit for bit, against those
//! `Workspace::error_part` gives for the same model in this process on the same inputs.

use cosync_conformance::check_agent::attempts::{
    error_parts_in_process, scripted, scripted_edge, scripted_plant,
};
use cosync_core::element::Element;
use cosync_core::method::Method;

use crate::util::{examples, run};

const ADAPTIVE: [(&str, Method); 2] = [("bs32", Method::Bs32), ("dopri5", Method::Dopri5)];

/// check-agent's exit code and report (stdout, then stderr).
fn check_agent(method: &str, args: &[&str], env: Option<(&str, &str)>) -> (Option<i32>, String) {
    let mut all = vec!["check-agent", "--timeout", "2", "--method", method];
    all.extend_from_slice(args);
    let Some((k, v)) = env else {
        let ran = run(&all);
        return (ran.code(), format!("{}{}", ran.stdout(), ran.stderr()));
    };
    // The coordinator's children inherit the variable (a fault, the Python interpreter).
    let out = crate::util::coordinator()
        .args(&all)
        .env(k, v)
        .output()
        .expect("running the coordinator");
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    (out.status.code(), format!("{stdout}{stderr}"))
}

/// The error parts of the report's attempts line.
fn reported_parts(out: &str) -> Vec<f64> {
    let line = out
        .lines()
        .find(|l| l.contains("ok    attempts: "))
        .unwrap_or_else(|| panic!("no attempts line in\n{out}"));
    let list = line
        .split("error parts [")
        .nth(1)
        .and_then(|r| r.strip_suffix(']'))
        .unwrap_or_else(|| panic!("no error parts in {line:?}"));
    list.split(", ")
        .map(|v| v.parse().unwrap_or_else(|e| panic!("{v:?}: {e}")))
        .collect()
}

fn assert_same_bits(reported: &[f64], expected: &[f64], what: &str) {
    assert_eq!(reported.len(), expected.len(), "{what}: {reported:?}");
    for (i, (r, e)) in reported.iter().zip(expected).enumerate() {
        assert_eq!(
            r.to_bits(),
            e.to_bits(),
            "{what}: attempt {i}: the agent reported {r:?}, in-process {e:?}"
        );
    }
    // The rejected attempt's step was twice the retry's: its error was larger.
    assert!(reported.iter().all(|p| *p > 0.0), "{what}: {reported:?}");
}

/// The three Rust SDK agents of examples/custom-plant, each with `bs32` and `dopri5`: the
/// Van der Pol plant (against its own model and the built-in Van der Pol here), the
/// FitzHugh–Nagumo plant, the lag edge.
#[test]
fn check_agent_walks_adaptive_attempts_and_the_error_parts_are_the_in_process_ones() {
    let e = examples();
    let none = serde_json::json!({});
    for (name, method) in ADAPTIVE {
        let check = |args: &[&str]| -> Vec<f64> {
            let (code, out) = check_agent(name, args, None);
            assert_eq!(code, Some(0), "{name} {args:?}:\n{out}");
            for line in [
                "ok    handshake: protocol 2",
                "ok    stages: ",
                "ok    attempts: 5 attempts of ",
                "decided by the script (attempt 1 rejected, retried from the same state with h = 0.005)",
                "ok    determinism: a second identical run gave the same numbers bit for bit",
                "pass: the agent follows protocol 2",
            ] {
                assert!(out.contains(line), "{name} {args:?}: no {line:?} in\n{out}");
            }
            reported_parts(&out)
        };
        // Van der Pol: the SDK agent reports what its model and the built-in plant give.
        let reported = check(&["--", crate::util::arg(&e.vdp_plant)]);
        let (mut sdk, x0) = scripted_plant(custom_plant::VanDerPol::from_params(&none).unwrap())
            .expect("the script's wiring");
        let expected = error_parts_in_process(&mut sdk, &x0, method, 3);
        assert_same_bits(&reported, &expected, "vdp-plant");
        let (mut built_in, _) =
            scripted_plant(cosync_core::models::Plant::van_der_pol(1.0)).expect("wiring");
        assert_eq!(built_in.state_names(), sdk.state_names());
        let expected = error_parts_in_process(&mut built_in, &x0, method, 3);
        assert_same_bits(&reported, &expected, "vdp-plant against the built-in plant");
        // FitzHugh–Nagumo, the example plant cosync does not ship.
        let reported = check(&["--", crate::util::arg(&e.custom_plant)]);
        let (mut fhn, x0) =
            scripted_plant(custom_plant::FitzHughNagumo::from_params(&none).unwrap())
                .expect("wiring");
        let expected = error_parts_in_process(&mut fhn, &x0, method, 3);
        assert_same_bits(&reported, &expected, "custom-plant");
        // The lag edge, with feedthrough (level 1: its outputs in their own round).
        let reported = check(&[
            "--edge",
            "--feedthrough",
            "--",
            crate::util::arg(&e.lag_edge),
        ]);
        let (mut lag, x0) =
            scripted_edge(custom_plant::LagEdge::from_params(&none).unwrap()).expect("wiring");
        let expected = error_parts_in_process(&mut lag, &x0, method, 3);
        assert_same_bits(&reported, &expected, "lag-edge");
    }
    // The script is what the report says: one rejection among five attempts.
    let list = scripted(3);
    assert_eq!(list.iter().filter(|a| !a.accepted).count(), 1);
    assert_eq!(list.len(), 5);
}

/// An agent that does not publish the retry's stage 1 output (fault injection: its outputs
/// tagged attempt 2, the retry of the rejected attempt 1, dropped) fails with that reason.
#[test]
fn check_agent_fails_an_adaptive_agent_that_drops_the_retrys_output() {
    let e = examples();
    let (code, out) = check_agent(
        "dopri5",
        &["--", crate::util::arg(&e.vdp_plant)],
        Some(("COSYNC_FAULT", "node1:drop@2")),
    );
    assert_eq!(code, Some(1), "{out}");
    for line in [
        "FAIL  stages: the agent did not publish its output of step 2, stage 1",
        "fail: the agent does not follow protocol 2",
    ] {
        assert!(out.contains(line), "no {line:?} in\n{out}");
    }
}

/// The Python FitzHugh–Nagumo plant (examples/python-agent) runs on the Rust participant
/// loop through the cosync package: it reports the Rust model's error parts.
#[test]
#[ignore = "needs Python with the cosync package; .ci/run runs it"]
fn needs_python_check_agent_walks_adaptive_attempts_with_the_python_plant() {
    let py = crate::agents::python().display().to_string();
    let agent = crate::agents::python_dir().join("run-agent.sh");
    let none = serde_json::json!({});
    for (name, method) in ADAPTIVE {
        let env = Some(("COSYNC_PYTHON", py.as_str()));
        let (code, out) = check_agent(name, &["--", crate::util::arg(&agent)], env);
        assert_eq!(code, Some(0), "{name}:\n{out}");
        assert!(out.contains("pass: the agent follows protocol 2"), "{out}");
        let (mut fhn, x0) =
            scripted_plant(custom_plant::FitzHughNagumo::from_params(&none).unwrap())
                .expect("wiring");
        let expected = error_parts_in_process(&mut fhn, &x0, method, 3);
        assert_same_bits(&reported_parts(&out), &expected, "python plant");
    }
}
