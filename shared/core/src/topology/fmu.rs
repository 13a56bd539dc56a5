//! `plant = { model = "fmu", path, input, output, disturbance, parameters, events, sigma, x0 }`:
//! an FMU plant (docs/fmi.md). The core reads no file, so it checks only the keys; the FMU
//! itself is read by the `cosync-fmu` crate, in `coordinator check`/`run` before anything
//! starts and in `fmu-agent`, the custom plant executable every FMU node runs as. The plant
//! becomes a custom plant whose `command` is [`FMU_AGENT`] and whose `params` are
//! [`FmuPlantParams`], so that it is one more plant implementation: multi-process (one
//! `fmu-agent` per FMU instance) and in-process (`fmu-agent` serving the whole network) run
//! the same element code as every custom plant.

use super::raw::*;
use super::spec::*;
use super::validate::{Checker, R, Want, join, show};
use std::ops::Range;

/// The executable that runs FMU plants (built with the root package's cargo feature `fmi`).
pub const FMU_AGENT: &str = "fmu-agent";

/// What `fmu-agent` needs of a node's FMU plant: the topology's keys, as the custom plant's
/// `params` JSON.
#[derive(Clone, Debug, PartialEq)]
pub struct FmuPlantParams {
    /// The `.fmu` file, resolved against the topology file's directory.
    pub path: String,
    /// The FMU variables receiving `u_i + d_i` (or `u_i` alone when `disturbance` is
    /// given), one per output channel (q of them, in channel order).
    pub input: Vec<String>,
    /// The FMU variables read as `y_i ∈ ℝ^q`, in channel order.
    pub output: Vec<String>,
    /// Further input variables receiving `d_i` on their own (q of them), if given.
    pub disturbance: Option<Vec<String>>,
    /// Start values of real parameters, in the topology's key order.
    pub parameters: Vec<(String, f64)>,
    /// `events = "ignore"`: run an FMU that declares events as if it had none.
    pub ignore_events: bool,
    /// `x0 = { uniform = [lo, hi] }`, not drawn yet: the state count is in the FMU's
    /// modelDescription.xml, which the core does not read. The coordinator draws the states
    /// (stream of the node's plant, as for built-in plants) when it loads the topology and
    /// clears this; an FMU plant is never started with it set.
    pub x0_uniform: Option<(f64, f64)>,
}

/// Why a custom plant's `params` are not [`FmuPlantParams`]: `key` is the key at fault.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum FmuParamsError {
    #[error("FMU plant parameters: `{key}` must be a string")]
    NotAString { key: String },
    #[error("FMU plant parameters: parameter `{key}` must be a number")]
    NotANumber { key: String },
    #[error("FMU plant parameters: `parameters` must be a table")]
    NotATable,
    #[error("FMU plant parameters: `{key}` must be a string or an array of strings")]
    NotNames { key: String },
    #[error("FMU plant parameters: `x0_uniform` must be [lo, hi]")]
    NotARange,
}

impl FmuPlantParams {
    pub fn to_json(&self) -> serde_json::Value {
        let parameters: serde_json::Map<String, serde_json::Value> = self
            .parameters
            .iter()
            .map(|(k, v)| (k.clone(), serde_json::json!(v)))
            .collect();
        // q = 1 names are plain strings, so q = 1 files read as the FMU guide shows them.
        let names = |v: &[String]| match v {
            [one] => serde_json::json!(one),
            many => serde_json::json!(many),
        };
        let mut v = serde_json::json!({
            "path": self.path,
            "input": names(&self.input),
            "output": names(&self.output),
            "disturbance": self.disturbance.as_deref().map(names),
            "parameters": parameters,
            "events": if self.ignore_events { "ignore" } else { "refuse" },
        });
        if let Some((lo, hi)) = self.x0_uniform {
            v["x0_uniform"] = serde_json::json!([lo, hi]);
        }
        v
    }

    pub fn from_json(v: &serde_json::Value) -> Result<Self, FmuParamsError> {
        let text = |key: &str| {
            v.get(key)
                .and_then(|s| s.as_str())
                .map(str::to_string)
                .ok_or_else(|| FmuParamsError::NotAString { key: key.into() })
        };
        let parameters = match v.get("parameters") {
            Some(serde_json::Value::Object(m)) => m
                .iter()
                .map(|(k, x)| {
                    x.as_f64()
                        .map(|x| (k.clone(), x))
                        .ok_or_else(|| FmuParamsError::NotANumber { key: k.clone() })
                })
                .collect::<Result<_, _>>()?,
            None => Vec::new(),
            Some(_) => return Err(FmuParamsError::NotATable),
        };
        let names = |key: &str| {
            let bad = || FmuParamsError::NotNames { key: key.into() };
            match v.get(key) {
                None | Some(serde_json::Value::Null) => Ok(None),
                Some(serde_json::Value::String(s)) => Ok(Some(vec![s.clone()])),
                Some(serde_json::Value::Array(items)) => items
                    .iter()
                    .map(|s| s.as_str().map(str::to_string).ok_or_else(bad))
                    .collect::<Result<Vec<_>, _>>()
                    .map(Some),
                Some(_) => Err(bad()),
            }
        };
        let x0_uniform = match v.get("x0_uniform") {
            None | Some(serde_json::Value::Null) => None,
            Some(r) => {
                let pair = r.as_array().and_then(|a| match a.as_slice() {
                    [lo, hi] => lo.as_f64().zip(hi.as_f64()),
                    _ => None,
                });
                Some(pair.ok_or(FmuParamsError::NotARange)?)
            }
        };
        let required =
            |key: &str| names(key)?.ok_or_else(|| FmuParamsError::NotAString { key: key.into() });
        Ok(Self {
            path: text("path")?,
            input: required("input")?,
            output: required("output")?,
            disturbance: names("disturbance")?,
            parameters,
            ignore_events: v.get("events").and_then(|s| s.as_str()) == Some("ignore"),
            x0_uniform,
        })
    }
}

/// The keys of an `fmu` plant table.
pub(super) const KEYS: &[&str] = &[
    "path",
    "input",
    "output",
    "disturbance",
    "parameters",
    "events",
    "sigma",
    "x0",
];

impl Checker<'_> {
    pub(super) fn fmu_plant(
        &self,
        p: &RawPlant,
        table: &Range<usize>,
        prefix: &str,
        what: &str,
    ) -> R<PlantSpec> {
        self.only(p.present(), KEYS, prefix, what)?;
        let f = |key: &str| join(prefix, key);
        let text = |s: &S<String>, key: &str| -> R<String> {
            if s.get_ref().trim().is_empty() {
                Err(self.err(
                    &s.span(),
                    f(key),
                    "expected a non-empty string, found an empty string",
                ))
            } else {
                Ok(s.get_ref().clone())
            }
        };
        let path = match &p.path {
            None => {
                return Err(self.missing(
                    table,
                    f("path"),
                    "path",
                    "the `.fmu` file (relative to the topology file)",
                ));
            }
            Some(s) => text(s, "path")?,
        };
        // `input`, `output`, `disturbance`: one name (q = 1) or an array of q names.
        let names = |v: &Option<S<RawNames>>, key: &str, expected: &str| -> R<Vec<String>> {
            let Some(v) = v else {
                return Err(self.missing(table, f(key), key, expected));
            };
            match v.get_ref() {
                RawNames::One(s) => {
                    Ok(vec![text(&S::new(v.span(), s.clone()), key)?])
                }
                RawNames::Many(items) if items.is_empty() => Err(self.err(
                    &v.span(),
                    f(key),
                    "expected a variable name or a non-empty array of variable names (one per output channel), found an empty array",
                )),
                RawNames::Many(items) => items.iter().map(|s| text(s, key)).collect(),
            }
        };
        let input = names(
            &p.input,
            "input",
            "the name of the FMU input variable that receives u + d",
        )?;
        let output = names(
            &p.output,
            "output",
            "the name of the FMU output variable read as y",
        )?;
        let disturbance = match &p.disturbance {
            None => None,
            some => Some(names(some, "disturbance", "")?),
        };
        let q = output.len();
        for (key, raw, got) in [
            ("input", &p.input, Some(input.len())),
            (
                "disturbance",
                &p.disturbance,
                disturbance.as_ref().map(Vec::len),
            ),
        ] {
            if let (Some(raw), Some(got)) = (raw, got)
                && got != q
            {
                return Err(self.err(
                    &raw.span(),
                    f(key),
                    format!(
                        "expected {q} variable name(s), one per output channel as `output` has, found {got}"
                    ),
                ));
            }
        }
        let ignore_events = match &p.events {
            None => false,
            Some(e) if e.get_ref() == "ignore" => true,
            Some(e) => {
                return Err(self.err(
                    &e.span(),
                    f("events"),
                    format!(
                        "expected \"ignore\" (the only choice: without the key cosync handles the FMU's time events; \"ignore\" runs it as purely continuous), found \"{}\"",
                        e.get_ref()
                    ),
                ));
            }
        };
        let mut parameters = Vec::new();
        if let Some(raw) = &p.parameters {
            let toml::Value::Table(t) = raw.get_ref() else {
                return Err(self.err(
                    &raw.span(),
                    f("parameters"),
                    format!(
                        "expected a table of real parameters, found {}",
                        raw.get_ref().type_str()
                    ),
                ));
            };
            for (k, v) in t {
                let x = match v {
                    toml::Value::Float(x) => *x,
                    toml::Value::Integer(i) => *i as f64,
                    other => {
                        return Err(self.err(
                            &raw.span(),
                            format!("{}.{k}", f("parameters")),
                            format!(
                                "expected a number (only real FMU parameters can be set), found {}",
                                other.type_str()
                            ),
                        ));
                    }
                };
                if !x.is_finite() {
                    return Err(self.err(
                        &raw.span(),
                        format!("{}.{k}", f("parameters")),
                        format!("expected a finite number, found {x}"),
                    ));
                }
                parameters.push((k.clone(), x));
            }
        }
        // `uniform`: the range is checked here, the states drawn once the FMU's state count
        // is read (the coordinator, `FmuPlantParams::x0_uniform`).
        let (x0, x0_uniform) = match &p.x0 {
            None => (None, None),
            Some(v) => match v.get_ref() {
                RawInit::Explicit(items) => (Some(self.entries(items, &f("x0"))?), None),
                RawInit::Uniform(range) => {
                    let ufield = join(&f("x0"), "uniform");
                    let r = self.vector(range, &ufield, Some((2, "`[lo, hi]`")))?;
                    if r[0] >= r[1] || !(r[1] - r[0]).is_finite() {
                        return Err(self.err(
                            &range.span(),
                            ufield,
                            format!(
                                "expected `[lo, hi]` with lo < hi and finite hi - lo, found [{}, {}]",
                                show(r[0]),
                                show(r[1])
                            ),
                        ));
                    }
                    (None, Some((r[0], r[1])))
                }
                RawInit::Empty => {
                    return Err(self.err(
                        &v.span(),
                        f("x0"),
                        "expected the initial states in the FMU's state order or `{ uniform = [lo, hi] }`, found an empty table",
                    ));
                }
            },
        };
        let sigma = match &p.sigma {
            Some(v) => Some(self.num(v, &f("sigma"), Want::Finite)?),
            None => None,
        };
        let path_span = p.path.as_ref().map_or(table.clone(), |s| s.span());
        let params = FmuPlantParams {
            path: self.resolve_file(&path),
            input,
            output,
            disturbance,
            parameters,
            ignore_events,
            x0_uniform,
        };
        Ok(PlantSpec {
            x0: x0.clone().unwrap_or_default(),
            kind: PlantKind::Custom(CustomAgent {
                command: FMU_AGENT.to_string(),
                args: Vec::new(),
                working_dir: None,
                params: params.to_json(),
                feedthrough: false,
                x0,
                sigma,
                location: self.ix.location(path_span.start),
                field: f("path"),
                outputs: q,
            }),
        })
    }

    /// A relative file path (with or without a `/`) joined to the topology file's directory.
    pub(super) fn resolve_file(&self, path: &str) -> String {
        if path.contains('/') {
            return self.resolve(path);
        }
        match self.base_dir {
            Some(base) if !base.is_empty() => format!("{}/{path}", base.trim_end_matches('/')),
            _ => path.to_string(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn params_round_trip_through_json() {
        let p = FmuPlantParams {
            path: "a/b.fmu".into(),
            input: vec!["u".into()],
            output: vec!["y".into()],
            disturbance: Some(vec!["d".into()]),
            parameters: vec![("mu".into(), 1.5)],
            ignore_events: true,
            x0_uniform: Some((-1.0, 2.0)),
        };
        assert_eq!(FmuPlantParams::from_json(&p.to_json()).unwrap(), p);
        assert_eq!(p.to_json()["input"], serde_json::json!("u"));
        let q2 = FmuPlantParams {
            input: vec!["u1".into(), "u2".into()],
            output: vec!["y1".into(), "y2".into()],
            disturbance: None,
            ..p
        };
        assert_eq!(FmuPlantParams::from_json(&q2.to_json()).unwrap(), q2);
        assert!(FmuPlantParams::from_json(&serde_json::json!({"path": 1})).is_err());
    }
}
