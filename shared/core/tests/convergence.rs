//! Each method's measured order of convergence on the paper's Fig. 2 left network: the whole
//! closed loop (plants, exosystems, adaptive node controllers) run in process to t = 10 at four
//! step sizes, each compared with a run of the same method at the smallest step / 64. The
//! least-squares slope of log(error) against log(h) must be the method's order to ±0.25.

use cosync_core::method::Method;
use cosync_core::network::Network;
use cosync_core::record::{Layout, RecordSink, SinkError};
use cosync_core::reference::{self, RunParams};
use std::sync::atomic::AtomicBool;

/// The last recorded row.
#[derive(Default)]
struct Last(Vec<f64>);

impl RecordSink for Last {
    fn begin(&mut self, _: &Layout) -> Result<(), SinkError> {
        Ok(())
    }

    fn record(&mut self, _: u64, _: f64, values: &[f64]) -> Result<(), SinkError> {
        self.0 = values.to_vec();
        Ok(())
    }
}

const T: f64 = 10.0;

/// Every recorded column (states, outputs, signals) at t = T with step T / steps.
fn at_t(network: &Network, method: Method, steps: u64) -> Vec<f64> {
    let params = RunParams {
        h: T / steps as f64,
        steps,
        record_every: steps,
        method,
        control: None,
    };
    let mut last = Last::default();
    reference::run(
        &network.participants,
        params,
        &mut last,
        &AtomicBool::new(false),
    )
    .expect("fig2-left runs");
    last.0
}

#[test]
fn each_method_converges_with_its_order_on_fig2_left() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../topologies/fig2-left.toml"
    );
    let text = std::fs::read_to_string(path).expect("topologies/fig2-left.toml");
    let topology = cosync_core::topology::parse(&text, "fig2-left", None).expect("it parses");
    let network = Network::build(&topology);
    // h = 0.08, 0.04, 0.02, 0.01 (the scenario's own h); the reference at 0.01 / 64.
    let steps = [125u64, 250, 500, 1000];
    for method in Method::ALL {
        let reference = at_t(&network, method, steps[3] * 64);
        let points: Vec<(f64, f64)> = steps
            .iter()
            .map(|&n| {
                let x = at_t(&network, method, n);
                let err = x
                    .iter()
                    .zip(&reference)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                ((T / n as f64).ln(), err.ln())
            })
            .collect();
        let mean = |f: fn(&(f64, f64)) -> f64| points.iter().map(f).sum::<f64>() / 4.0;
        let (mx, my) = (mean(|p| p.0), mean(|p| p.1));
        let slope = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>()
            / points.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
        let order = f64::from(method.order());
        eprintln!(
            "{}: measured order {slope:.3} (errors {points:?})",
            method.name()
        );
        assert!(
            (slope - order).abs() <= 0.25,
            "{}: measured order {slope}, expected {order} ± 0.25 (ln h, ln error: {points:?})",
            method.name()
        );
    }
}
