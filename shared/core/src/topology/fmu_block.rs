//! `[[block]] kind = "fmu"`: an FMU as a block with named connectors (docs/fmi.md, "FMUs as
//! blocks"). As for FMU plants the core reads no file: it checks the keys, and the block
//! becomes a custom participant run by [`super::FMU_AGENT`], whose `params` are
//! [`FmuBlockConfig`]. The FMU itself (that every connector exists with the right causality
//! and type) is checked by `coordinator check`/`run` before anything starts, at the places
//! [`FmuBlockDecl`] keeps.

use super::raw::*;
use super::spec::*;
use super::validate::{Checker, R};
use std::ops::Range;

/// What the topology says of an FMU block, with where each piece is written.
#[derive(Clone, Debug, PartialEq)]
pub struct FmuBlockDecl {
    /// The `.fmu` file, resolved against the topology file's directory.
    pub path: String,
    /// Input connectors (FMU variables of causality input), the block's input names.
    pub inputs: Vec<String>,
    /// Output connectors (causality output), the block's output names, in publishing order.
    pub outputs: Vec<String>,
    /// Start values of real parameters, in the topology's key order.
    pub parameters: Vec<(String, f64)>,
    /// Where `path`, each input, each output and `parameters` are written.
    pub path_at: Location,
    pub inputs_at: Vec<Location>,
    pub outputs_at: Vec<Location>,
    pub parameters_at: Location,
    /// Per input, whether an output depends on it within a stage: the FMU's output
    /// dependencies, filled in when the coordinator reads the FMU as the topology is loaded
    /// (empty before: the handshake's declarations are then the only ones).
    pub feedthrough: Vec<bool>,
    /// A Co-Simulation FMU (read with the feedthrough): its internal state is not part of a
    /// checkpoint.
    pub co_simulation: bool,
}

/// What `fmu-agent` needs to run an FMU block: the declaration's names and, per input (in
/// the block's input order), its value's index in the flat inputs slice, and the width of
/// each input port (so that the block declares its feedthrough per port).
#[derive(Clone, Debug, PartialEq)]
pub struct FmuBlockConfig {
    pub path: String,
    pub inputs: Vec<String>,
    pub outputs: Vec<String>,
    pub parameters: Vec<(String, f64)>,
    pub input_index: Vec<usize>,
    pub port_widths: Vec<usize>,
    /// Per input port (one per input), [`FmuBlockDecl::feedthrough`], for the schedule's
    /// check before anything is spawned; empty when the FMU was not read.
    pub feedthrough: Vec<bool>,
}

/// Why a custom participant's `params` are not an [`FmuBlockConfig`]: `key` is at fault.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum FmuBlockConfigError {
    #[error("FMU block parameters: `{key}` is missing or has the wrong type")]
    Key { key: String },
}

impl FmuBlockConfig {
    /// The params of an FMU block's custom participant: tagged `"block": true`, so that
    /// the agent tells them from an FMU plant's.
    pub fn to_json(&self) -> serde_json::Value {
        let parameters: serde_json::Map<String, serde_json::Value> = self
            .parameters
            .iter()
            .map(|(k, v)| (k.clone(), serde_json::json!(v)))
            .collect();
        serde_json::json!({
            "block": true,
            "path": self.path,
            "inputs": self.inputs,
            "outputs": self.outputs,
            "parameters": parameters,
            "input_index": self.input_index,
            "port_widths": self.port_widths,
            "feedthrough": self.feedthrough,
        })
    }

    /// Whether `params` are an FMU block's (not an FMU plant's).
    pub fn is_block(params: &serde_json::Value) -> bool {
        params.get("block").and_then(serde_json::Value::as_bool) == Some(true)
    }

    pub fn from_json(v: &serde_json::Value) -> Result<Self, FmuBlockConfigError> {
        let bad = |key: &str| FmuBlockConfigError::Key { key: key.into() };
        let names = |key: &str| {
            v.get(key)
                .and_then(serde_json::Value::as_array)
                .ok_or_else(|| bad(key))?
                .iter()
                .map(|s| s.as_str().map(str::to_string).ok_or_else(|| bad(key)))
                .collect::<Result<Vec<_>, _>>()
        };
        let counts = |key: &str| -> Result<Vec<usize>, FmuBlockConfigError> {
            v.get(key)
                .and_then(serde_json::Value::as_array)
                .ok_or_else(|| bad(key))?
                .iter()
                .map(|n| {
                    n.as_u64()
                        .and_then(|n| usize::try_from(n).ok())
                        .ok_or_else(|| bad(key))
                })
                .collect()
        };
        let parameters = v
            .get("parameters")
            .and_then(serde_json::Value::as_object)
            .ok_or_else(|| bad("parameters"))?
            .iter()
            .map(|(k, x)| x.as_f64().map(|x| (k.clone(), x)).ok_or_else(|| bad(k)))
            .collect::<Result<_, _>>()?;
        Ok(Self {
            path: v
                .get("path")
                .and_then(serde_json::Value::as_str)
                .ok_or_else(|| bad("path"))?
                .to_string(),
            inputs: names("inputs")?,
            outputs: names("outputs")?,
            parameters,
            input_index: counts("input_index")?,
            port_widths: counts("port_widths")?,
            feedthrough: match v.get("feedthrough") {
                None => Vec::new(),
                Some(f) => f
                    .as_array()
                    .ok_or_else(|| bad("feedthrough"))?
                    .iter()
                    .map(|b| b.as_bool().ok_or_else(|| bad("feedthrough")))
                    .collect::<Result<_, _>>()?,
            },
        })
    }
}

impl Checker<'_> {
    /// The keys of a `kind = "fmu"` block (its `x0` is read with the other kinds').
    pub(super) fn fmu_block(
        &self,
        b: &RawBlock,
        span: &Range<usize>,
        field: &str,
    ) -> R<FmuBlockDecl> {
        let f = |key: &str| format!("{field}.{key}");
        let Some(path_raw) = &b.path else {
            return Err(self.missing(
                span,
                f("path"),
                "path",
                "the `.fmu` file (relative to the topology file)",
            ));
        };
        if path_raw.get_ref().trim().is_empty() {
            return Err(self.err(
                &path_raw.span(),
                f("path"),
                "expected a non-empty string, found an empty string",
            ));
        }
        let names = |v: &Option<S<Vec<S<String>>>>,
                     key: &str,
                     expected: &str|
         -> R<(Vec<String>, Vec<Location>)> {
            let Some(v) = v else {
                return Ok((Vec::new(), Vec::new()));
            };
            let mut out = (Vec::new(), Vec::new());
            for (k, s) in v.get_ref().iter().enumerate() {
                let name = s.get_ref();
                if name.trim().is_empty() || name.contains('.') {
                    return Err(self.err(
                        &s.span(),
                        format!("{}[{}]", f(key), k + 1),
                        format!("expected {expected} without `.`, found {name:?}"),
                    ));
                }
                if out.0.contains(name) {
                    return Err(self.err(
                        &s.span(),
                        format!("{}[{}]", f(key), k + 1),
                        format!("`{name}` is named twice: expected each connector once"),
                    ));
                }
                out.0.push(name.clone());
                out.1.push(self.ix.location(s.span().start));
            }
            Ok(out)
        };
        let (inputs, inputs_at) = names(&b.inputs, "inputs", "an FMU input variable's name")?;
        let (outputs, outputs_at) = names(&b.outputs, "outputs", "an FMU output variable's name")?;
        if outputs.is_empty() {
            return Err(self.missing(
                span,
                f("outputs"),
                "outputs",
                "the FMU output variables the block publishes, e.g. `[\"y\"]`",
            ));
        }
        if let Some(clash) = inputs.iter().find(|i| outputs.contains(i)) {
            return Err(self.err(
                &b.inputs.as_ref().map_or(span.clone(), |v| v.span()),
                f("inputs"),
                format!("`{clash}` is named as an input and as an output: expected one of them"),
            ));
        }
        let mut parameters = Vec::new();
        if let Some(raw) = &b.parameters {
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
                    toml::Value::Float(x) if x.is_finite() => *x,
                    toml::Value::Integer(i) => *i as f64,
                    other => {
                        return Err(self.err(
                            &raw.span(),
                            format!("{}.{k}", f("parameters")),
                            format!(
                                "expected a finite number (only real FMU parameters can be set), found {other}"
                            ),
                        ));
                    }
                };
                parameters.push((k.clone(), x));
            }
        }
        Ok(FmuBlockDecl {
            path: self.resolve_file(path_raw.get_ref()),
            inputs,
            outputs,
            parameters,
            path_at: self.ix.location(path_raw.span().start),
            inputs_at,
            outputs_at,
            parameters_at: self
                .ix
                .location(b.parameters.as_ref().map_or(span.start, |p| p.span().start)),
            feedthrough: Vec::new(),
            co_simulation: false,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_round_trips_through_json() {
        let c = FmuBlockConfig {
            path: "a/gain2.fmu".into(),
            inputs: vec!["u".into()],
            outputs: vec!["y".into(), "z".into()],
            parameters: vec![("k".into(), 2.5)],
            input_index: vec![1],
            port_widths: vec![2],
            feedthrough: vec![true],
        };
        let v = c.to_json();
        assert!(FmuBlockConfig::is_block(&v));
        assert_eq!(FmuBlockConfig::from_json(&v).unwrap(), c);
        assert!(!FmuBlockConfig::is_block(
            &serde_json::json!({"path": "p.fmu"})
        ));
        assert!(FmuBlockConfig::from_json(&serde_json::json!({"path": 1})).is_err());
    }
}
