//! `coordinator check`: prints what [`cosync_core::theory::analyze`] finds about a topology —
//! graph, σ, strong coupling, exosystems, Lur'e conditions, H — and which result of the paper
//! (Theorem 1/2, Prop. 3/4, Cor. 1/2, Remark 1) covers its controllers. Runs nothing.

use std::path::PathBuf;

use cosync_core::theory::{self, Findings};

#[derive(clap::Args, Debug)]
pub struct CheckArgs {
    /// Topology file (TOML).
    pub topology: PathBuf,
    /// Refuse topology files larger than this many bytes [default: 16 MiB, or
    /// COSYNC_MAX_TOPOLOGY_BYTES].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub max_topology_bytes: Option<u64>,
}

/// Exit codes.
pub const EXIT_HOLDS: u8 = 0;
pub const EXIT_FAILS: u8 = 1;
pub const EXIT_BAD_INPUT: u8 = 2;

pub fn main(args: CheckArgs) -> u8 {
    let topology = match crate::load::load_limited(Some(&args.topology), args.max_topology_bytes) {
        Ok(t) => t,
        Err(msg) => {
            eprintln!("error: {msg}");
            return EXIT_BAD_INPUT;
        }
    };
    let findings = theory::analyze(&topology);
    print!("{}", render(&topology.name, &findings));
    if findings.all_hold() {
        EXIT_HOLDS
    } else {
        EXIT_FAILS
    }
}

/// One verdict, worded so that it reads correctly on its own: a result whose hypotheses all
/// hold, a result with failing hypotheses (one `fails:` line each), or no result at all (one
/// `why:` line each).
fn verdict_lines(v: &cosync_core::theory::Verdict) -> String {
    let n = v.failing.len();
    let (status, label) = if !v.covered {
        ("no result of the paper applies".to_string(), "why")
    } else if v.holds {
        ("all hypotheses hold".to_string(), "fails")
    } else {
        (
            format!(
                "not established: {n} {} not hold",
                if n == 1 {
                    "hypothesis does"
                } else {
                    "hypotheses do"
                }
            ),
            "fails",
        )
    };
    // `not covered by the paper` says it already.
    let mut out = if v.covered || !v.result.starts_with("not covered") {
        format!("result: {}: {status}\n", v.result)
    } else {
        format!("result: {}\n", v.result)
    };
    for h in &v.failing {
        out.push_str(&format!("  {label}: {h}\n"));
    }
    out
}

/// The report: facts, then one block per verdict, then warnings.
fn render(name: &str, f: &Findings) -> String {
    let mut out = format!("{name}\n");
    for line in &f.lines {
        out.push_str(&format!("  {line}\n"));
    }
    for v in &f.verdicts {
        out.push_str(&verdict_lines(v));
    }
    for w in &f.warnings {
        out.push_str(&format!("warning: {w}\n"));
    }
    if f.all_hold() {
        out.push_str("(bounded closed-loop solutions assumed, as in the paper)\n");
    }
    out
}
