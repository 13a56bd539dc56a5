//! Plants (built-in and custom agents) and the Lur'e nonlinearity and storage matrix.

use super::draw::STREAM_PLANT;
use super::nodes::{NodeCtx, Src};
use super::raw::*;
use super::spec::*;
use super::validate::{Checker, R, Want, join, show};
use crate::models::{Nonlinearity, Plant};
use std::ops::Range;

const PLANT_MODELS: &[&str] = &["van-der-pol", "chua", "lure", "custom", "fmu"];
const PHI_KINDS: &[&str] = &["cubic", "piecewise-linear"];

impl Checker<'_> {
    pub(super) fn plant(&self, src: &Src<'_, RawPlant>, node: &NodeCtx) -> R<PlantSpec> {
        let (p, prefix, table) = (src.raw.get_ref(), src.path.as_str(), src.raw.span());
        // The registered families come after the older models, so that the list in messages
        // only grows at its end.
        let models: Vec<&str> = PLANT_MODELS
            .iter()
            .chain(crate::plants::MODELS)
            .copied()
            .collect();
        let model = self.choose(&p.model, &table, prefix, "model", "plant model", &models)?;
        if crate::plants::MODELS.contains(&model) {
            return self.family_plant(src, node, model, &table);
        }
        let what = format!("plant model `{model}`");
        let f = |key: &str| join(prefix, key);
        let plant = match model {
            "van-der-pol" => {
                self.only(p.present(), &["nu", "x0"], prefix, &what)?;
                Plant::VanDerPol {
                    nu: self.opt_num(&p.nu, &f("nu"), Want::Positive, 1.0)?,
                }
            }
            "chua" => {
                self.only(
                    p.present(),
                    &["c1", "c2", "z0", "z1", "z2", "tau_b", "tau_star", "x0"],
                    prefix,
                    &what,
                )?;
                let c1 = self.opt_num(&p.c1, &f("c1"), Want::Positive, 15.6)?;
                let c2 = self.opt_num(&p.c2, &f("c2"), Want::Positive, 28.0)?;
                let z0 = self.opt_num(&p.z0, &f("z0"), Want::Finite, -8.0 / 7.0)?;
                let z1 = self.opt_num(&p.z1, &f("z1"), Want::Finite, -5.0 / 7.0)?;
                let z2 = self.opt_num(&p.z2, &f("z2"), Want::Positive, 5.0)?;
                let tau_b = self.opt_num(&p.tau_b, &f("tau_b"), Want::Positive, 1.0)?;
                let tau_star = self.opt_num(&p.tau_star, &f("tau_star"), Want::Finite, 5.0)?;
                if tau_star <= tau_b {
                    let (span, key, msg) = match (&p.tau_star, &p.tau_b) {
                        (Some(ts), _) => (
                            ts.span(),
                            "tau_star",
                            format!(
                                "expected a number > tau_b = {}, found {}",
                                show(tau_b),
                                show(tau_star)
                            ),
                        ),
                        (None, Some(tb)) => (
                            tb.span(),
                            "tau_b",
                            format!(
                                "expected a number < tau_star = {}, found {}",
                                show(tau_star),
                                show(tau_b)
                            ),
                        ),
                        (None, None) => (table.clone(), "tau_star", String::new()),
                    };
                    return Err(self.err(&span, f(key), msg));
                }
                Plant::Chua {
                    c1,
                    c2,
                    phi: Nonlinearity::chua(z0, z1, z2, tau_b, tau_star),
                }
            }
            "lure" => {
                self.only(
                    p.present(),
                    &["a", "b", "c", "phi", "p", "x0"],
                    prefix,
                    &what,
                )?;
                let Some(b_raw) = &p.b else {
                    return Err(self.missing(&table, f("b"), "b", "the input vector B, n numbers"));
                };
                // `b`: a vector (n numbers, q = 1) or an n×q matrix (paper: B_p ∈ ℝ^{n×q}).
                let (b_shape, b) = self.vec_or_mat(b_raw, &f("b"))?;
                let (n, q) = b_shape.unwrap_or((b.len(), 1));
                if n == 0 {
                    return Err(self.err(
                        &b_raw.span(),
                        f("b"),
                        "expected at least one number (n >= 1), found 0",
                    ));
                }
                let dim = if b_shape.is_some() {
                    format!("n = {n}, the rows of `b`")
                } else {
                    format!("n = {n}, the length of `b`")
                };
                let Some(a_raw) = &p.a else {
                    return Err(self.missing(
                        &table,
                        f("a"),
                        "a",
                        &format!("the {n}×{n} matrix A"),
                    ));
                };
                let (_, a) = self.matrix(a_raw, &f("a"), n, Some(n), &dim)?;
                let Some(c_raw) = &p.c else {
                    let what = if q == 1 {
                        format!("the output vector C, {n} numbers")
                    } else {
                        format!("the {q}×{n} output matrix C")
                    };
                    return Err(self.missing(&table, f("c"), "c", &what));
                };
                // `c`: a vector (q = 1) or a q×n matrix (paper: C ∈ ℝ^{q×n}).
                let (c_shape, c) = self.vec_or_mat(c_raw, &f("c"))?;
                match c_shape {
                    None if q == 1 && c.len() != n => {
                        return Err(self.err(
                            &c_raw.span(),
                            f("c"),
                            format!(
                                "expected {n} number{} ({dim}), found {}",
                                if n == 1 { "" } else { "s" },
                                c.len()
                            ),
                        ));
                    }
                    None if q > 1 => {
                        return Err(self.err(
                            &c_raw.span(),
                            f("c"),
                            format!(
                                "expected a {q}×{n} matrix (q = {q}, the columns of `b`; {dim}), found a vector"
                            ),
                        ));
                    }
                    Some((rows, cols)) if rows != q || cols != n => {
                        return Err(self.err(
                            &c_raw.span(),
                            f("c"),
                            format!(
                                "expected a {q}×{n} matrix (q = {q}, the columns of `b`; {dim}), found {rows}×{cols}"
                            ),
                        ));
                    }
                    _ => {}
                }
                let Some(phi_raw) = &p.phi else {
                    return Err(self.missing(
                        &table,
                        f("phi"),
                        "phi",
                        "`phi = { kind = \"cubic\", c3, c1 }` or `{ kind = \"piecewise-linear\", slopes, breakpoints }`",
                    ));
                };
                let phi = self.phi(phi_raw, &f("phi"))?;
                let p_matrix = match &p.p {
                    Some(p_raw) => Some(self.storage_matrix(p_raw, &f("p"), n, &dim)?),
                    None => None,
                };
                Plant::Lure {
                    a,
                    b,
                    c,
                    phi,
                    p: p_matrix,
                }
            }
            "fmu" => return self.fmu_plant(p, &table, prefix, &what),
            _ => {
                self.only(
                    p.present(),
                    &[
                        "command",
                        "args",
                        "working_dir",
                        "params",
                        "feedthrough",
                        "sigma",
                        "x0",
                        "outputs",
                    ],
                    prefix,
                    &what,
                )?;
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
                return Ok(PlantSpec {
                    x0: custom.x0.clone().unwrap_or_default(),
                    kind: PlantKind::Custom(custom),
                });
            }
        };
        let n = plant.state_dim();
        let Some(x0) = &p.x0 else {
            return Err(self.missing(
                &table,
                f("x0"),
                "x0",
                &format!("the initial state, {n} numbers or `{{ uniform = [lo, hi] }}`"),
            ));
        };
        let x0 = self.init(
            x0,
            &f("x0"),
            n,
            &format!("the state dimension of plant model `{model}`"),
            STREAM_PLANT,
            node.id,
        )?;
        Ok(PlantSpec {
            kind: PlantKind::BuiltIn(plant),
            x0,
        })
    }

    fn phi(&self, raw: &S<RawPhi>, prefix: &str) -> R<Nonlinearity> {
        let (p, table) = (raw.get_ref(), raw.span());
        let kind = self.choose(
            &p.kind,
            &table,
            prefix,
            "kind",
            "nonlinearity kind",
            PHI_KINDS,
        )?;
        let what = format!("nonlinearity kind `{kind}`");
        let f = |key: &str| join(prefix, key);
        if kind == "cubic" {
            self.only(p.present(), &["c3", "c1"], prefix, &what)?;
            let coef = |v: &Option<S<Num>>, key: &str| match v {
                Some(v) => self.num(v, &f(key), Want::Finite),
                None => {
                    Err(self.missing(&table, f(key), key, "a finite number (φ(τ) = c3 τ³ + c1 τ)"))
                }
            };
            return Ok(Nonlinearity::Cubic {
                c3: coef(&p.c3, "c3")?,
                c1: coef(&p.c1, "c1")?,
            });
        }
        self.only(p.present(), &["slopes", "breakpoints"], prefix, &what)?;
        let Some(bp_raw) = &p.breakpoints else {
            return Err(self.missing(
                &table,
                f("breakpoints"),
                "breakpoints",
                "strictly increasing numbers > 0",
            ));
        };
        let breakpoints = self.vector(bp_raw, &f("breakpoints"), None)?;
        for (k, &v) in breakpoints.iter().enumerate() {
            let prev = if k == 0 { 0.0 } else { breakpoints[k - 1] };
            if v <= prev {
                return Err(self.err(
                    &bp_raw.get_ref()[k].span(),
                    format!("{}[{}]", f("breakpoints"), k + 1),
                    format!(
                        "expected breakpoints > 0 and strictly increasing: a number > {}, found {}",
                        show(prev),
                        show(v)
                    ),
                ));
            }
        }
        let Some(sl_raw) = &p.slopes else {
            return Err(self.missing(
                &table,
                f("slopes"),
                "slopes",
                &format!(
                    "{} numbers (one more than `breakpoints`)",
                    breakpoints.len() + 1
                ),
            ));
        };
        let slopes = self.vector(
            sl_raw,
            &f("slopes"),
            Some((breakpoints.len() + 1, "one more than `breakpoints`")),
        )?;
        Ok(Nonlinearity::PiecewiseLinear {
            slopes,
            breakpoints,
        })
    }

    /// Lur'e `p`: symmetric (relative tol 1e-12) and positive definite.
    fn storage_matrix(&self, raw: &Matrix, field: &str, n: usize, dim: &str) -> R<Vec<f64>> {
        let (_, p) = self.matrix(raw, field, n, Some(n), dim)?;
        let scale = p.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
        for r in 0..n {
            for c in r + 1..n {
                if (p[r * n + c] - p[c * n + r]).abs() > 1e-12 * scale {
                    return Err(self.err(
                        &raw.get_ref()[c].get_ref()[r].span(),
                        format!("{field}[{}][{}]", c + 1, r + 1),
                        format!(
                            "expected a symmetric matrix: p[{}][{}] = {} but p[{}][{}] = {}",
                            c + 1,
                            r + 1,
                            show(p[c * n + r]),
                            r + 1,
                            c + 1,
                            show(p[r * n + c])
                        ),
                    ));
                }
            }
        }
        // Scaled by the largest entry so extreme magnitudes cannot overflow the eigen solver.
        let min_eig = if scale > 0.0 {
            let m = nalgebra::DMatrix::from_fn(n, n, |r, c| {
                0.5 * (p[r * n + c] + p[c * n + r]) / scale
            });
            m.symmetric_eigenvalues()
                .iter()
                .copied()
                .fold(f64::INFINITY, f64::min)
                * scale
        } else {
            0.0
        };
        if min_eig.is_nan() || min_eig <= 0.0 {
            return Err(self.err(
                &raw.span(),
                field,
                format!(
                    "expected a positive definite matrix, found smallest eigenvalue {}",
                    show(min_eig)
                ),
            ));
        }
        Ok(p)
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
