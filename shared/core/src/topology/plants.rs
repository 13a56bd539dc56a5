//! Plants: which model a plant table names, and the checks of the agent-run models (custom
//! agents here, FMUs in fmu.rs); the built-in families check themselves (`crate::plants`,
//! through families.rs).

use super::nodes::{NodeCtx, Src};
use super::raw::*;
use super::spec::*;
use super::validate::{Checker, R, Want, join};
use std::ops::Range;

/// The plant models checked here: run by an agent of the user's.
const AGENT_MODELS: &[&str] = &["custom", "fmu"];

/// The keys of a `custom` plant table.
pub(super) const CUSTOM_KEYS: &[&str] = &[
    "command",
    "args",
    "working_dir",
    "params",
    "feedthrough",
    "sigma",
    "x0",
    "outputs",
];

impl Checker<'_> {
    pub(super) fn plant(&self, src: &Src<'_, RawPlant>, node: &NodeCtx) -> R<PlantSpec> {
        let (p, prefix, table) = (src.raw.get_ref(), src.path.as_str(), src.raw.span());
        // The paper's families, the agent models, then the families registered later: the
        // list in messages only grows at its end.
        let (paper, later) = crate::plants::MODELS.split_at(crate::plants::PAPER_FAMILIES);
        let models: Vec<&str> = paper
            .iter()
            .chain(AGENT_MODELS)
            .chain(later)
            .copied()
            .collect();
        let model = self.choose(&p.model, &table, prefix, "model", "plant model", &models)?;
        if crate::plants::MODELS.contains(&model) {
            return self.family_plant(src, node, model, &table);
        }
        let what = format!("plant model `{model}`");
        let f = |key: &str| join(prefix, key);
        if model == "fmu" {
            return self.fmu_plant(p, &table, prefix, &what);
        }
        self.only(p.present(), CUSTOM_KEYS, prefix, &what)?;
        let parts = CustomParts {
            command: &p.command,
            args: &p.args,
            working_dir: &p.working_dir,
            params: &p.params,
            feedthrough: &p.feedthrough,
            x0: &p.x0,
        };
        let mut custom = self.custom(parts, &table, prefix)?;
        custom.sigma = match &p.sigma {
            Some(v) => Some(self.num(v, &f("sigma"), Want::Finite)?),
            None => None,
        };
        // q of the agent's outputs; its hello must declare as many.
        if let Some(q) = &p.outputs {
            custom.outputs = self.int(
                q,
                &f("outputs"),
                1,
                1024,
                "an output dimension q in 1..=1024",
            )? as usize;
        }
        Ok(PlantSpec {
            x0: custom.x0.clone().unwrap_or_default(),
            kind: PlantKind::Custom(custom),
        })
    }

    pub(super) fn custom(
        &self,
        parts: CustomParts<'_>,
        table: &Range<usize>,
        prefix: &str,
    ) -> R<CustomAgent> {
        let CustomParts {
            command,
            args,
            working_dir,
            params,
            feedthrough,
            x0,
        } = parts;
        let f = |key: &str| join(prefix, key);
        let Some(command) = command else {
            return Err(self.missing(
                table,
                f("command"),
                "command",
                "the agent executable, a non-empty string",
            ));
        };
        if command.get_ref().trim().is_empty() {
            return Err(self.err(
                &command.span(),
                f("command"),
                "expected a non-empty command, found an empty string",
            ));
        }
        let working_dir = match working_dir {
            Some(w) if w.get_ref().trim().is_empty() => {
                return Err(self.err(
                    &w.span(),
                    f("working_dir"),
                    "expected a non-empty directory, found an empty string",
                ));
            }
            Some(w) => Some(self.resolve(w.get_ref())),
            None => None,
        };
        let params = match params {
            None => serde_json::Value::Object(Default::default()),
            Some(p) => match p.get_ref() {
                toml::Value::Table(_) => to_json(p.get_ref())
                    .map_err(|e| self.err(&p.span(), f("params"), e.to_string()))?,
                other => {
                    let kind = other.type_str();
                    let article = if kind.starts_with(['a', 'e', 'i', 'o', 'u']) {
                        "an"
                    } else {
                        "a"
                    };
                    let message = format!("expected a table, found {article} {kind}");
                    return Err(self.err(&p.span(), f("params"), message));
                }
            },
        };
        let x0 = match x0 {
            None => None,
            Some(v) => match v.get_ref() {
                RawInit::Explicit(items) => Some(self.entries(items, &f("x0"))?),
                _ => {
                    return Err(self.err(
                        &v.span(),
                        f("x0"),
                        "expected an explicit array of numbers (a custom agent's state dimension is unknown here, so `uniform` cannot be used)",
                    ));
                }
            },
        };
        Ok(CustomAgent {
            command: self.resolve(command.get_ref()),
            args: args
                .as_ref()
                .map(|a| a.get_ref().iter().map(|s| s.get_ref().clone()).collect())
                .unwrap_or_default(),
            working_dir,
            params,
            feedthrough: feedthrough.as_ref().is_some_and(|f| *f.get_ref()),
            x0,
            sigma: None,
            location: self.ix.location(command.span().start),
            field: f("command"),
            outputs: 1,
        })
    }

    /// Relative paths with a '/' are relative to the topology file's directory.
    pub(super) fn resolve(&self, path: &str) -> String {
        match self.base_dir {
            Some(base) if path.contains('/') && !path.starts_with('/') && !base.is_empty() => {
                let mut rest = path;
                while let Some(r) = rest.strip_prefix("./") {
                    rest = r;
                }
                format!("{}/{rest}", base.trim_end_matches('/'))
            }
            _ => path.to_string(),
        }
    }
}

/// The fields of a custom agent, shared by custom plants and custom edges.
pub(super) struct CustomParts<'r> {
    pub(super) command: &'r Option<S<String>>,
    pub(super) args: &'r Option<S<Vec<S<String>>>>,
    pub(super) working_dir: &'r Option<S<String>>,
    pub(super) params: &'r Option<S<toml::Value>>,
    pub(super) feedthrough: &'r Option<S<bool>>,
    pub(super) x0: &'r Option<S<RawInit>>,
}

/// A non-finite float in a custom agent's `params` (JSON has no NaN or infinity).
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[error("expected finite numbers in `params` (JSON has no NaN or infinity), found {value}")]
struct NonFiniteParam {
    value: f64,
}

/// `params` as JSON for the agent; datetimes become strings, non-finite floats are refused.
fn to_json(v: &toml::Value) -> Result<serde_json::Value, NonFiniteParam> {
    use serde_json::Value as J;
    Ok(match v {
        toml::Value::String(s) => J::String(s.clone()),
        toml::Value::Integer(i) => J::from(*i),
        toml::Value::Float(x) => {
            J::Number(serde_json::Number::from_f64(*x).ok_or(NonFiniteParam { value: *x })?)
        }
        toml::Value::Boolean(b) => J::Bool(*b),
        toml::Value::Datetime(d) => J::String(d.to_string()),
        toml::Value::Array(a) => J::Array(a.iter().map(to_json).collect::<Result<_, _>>()?),
        toml::Value::Table(t) => J::Object(
            t.iter()
                .map(|(k, v)| Ok((k.clone(), to_json(v)?)))
                .collect::<Result<_, NonFiniteParam>>()?,
        ),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::topology::error::LineIndex;

    #[test]
    fn params_refuse_non_finite_numbers_with_the_value() {
        let mut t = toml::map::Map::new();
        t.insert("a".into(), toml::Value::Float(0.5));
        t.insert(
            "b".into(),
            toml::Value::Array(vec![toml::Value::Float(f64::INFINITY)]),
        );
        let e = to_json(&toml::Value::Table(t)).unwrap_err();
        assert_eq!(e.value, f64::INFINITY);
        assert_eq!(
            e.to_string(),
            "expected finite numbers in `params` (JSON has no NaN or infinity), found inf"
        );
        let ok = to_json(&toml::Value::Array(vec![toml::Value::Float(0.5)])).unwrap();
        assert_eq!(ok, serde_json::json!([0.5]));
    }

    #[test]
    fn resolve_joins_only_relative_paths_with_a_slash() {
        let ix = LineIndex::new("", "f");
        let c = Checker {
            ix: &ix,
            base_dir: Some("topologies/"),
            seed: 0,
            unknown: Vec::new(),
        };
        assert_eq!(c.resolve("./agents/a.py"), "topologies/agents/a.py");
        assert_eq!(c.resolve("bin/a"), "topologies/bin/a");
        assert_eq!(c.resolve("python3"), "python3");
        assert_eq!(c.resolve("/usr/bin/a"), "/usr/bin/a");
    }
}
