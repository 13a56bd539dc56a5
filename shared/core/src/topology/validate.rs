//! Raw form → validated [`Topology`]: checks every value against the paper's requirements,
//! fills defaults, merges `*_defaults` into entries and draws uniform initial states.

use super::draw::uniform_draws;
use super::error::{LineIndex, TopologyError};
use super::locate::{header_at, path_at};
use super::raw::*;
use super::spec::*;
use super::unknown::{Unknown, blank_unknown};
use crate::method::Method;
use crate::models::ControllerMode;
use serde::Deserialize;
use std::ops::Range;
use toml::de::DeTable;

/// `None` for a vector, `Some((rows, cols))` for a matrix ([`Checker::vec_or_mat`]).
pub(crate) type Shape = Option<(usize, usize)>;

pub(crate) type R<T> = Result<T, TopologyError>;

/// `steps` must stay exact in f64: at most 2^53 (also the limit of `run --steps`).
pub const MAX_STEPS: u64 = 1 << 53;

/// Parse and validate topology text. `file` names it in messages; `base_dir` (the topology
/// file's directory, if any) resolves relative custom `command`/`working_dir` paths that
/// contain a '/' (pure path joining, no IO).
pub fn parse(source: &str, file: &str, base_dir: Option<&str>) -> Result<Topology, TopologyError> {
    parse_with(source, file, base_dir, Vec::new())
}

/// [`parse`], with unknown keys of model tables already blanked out of `source` (see
/// [`super::unknown`]): the validator reports them with the keys of their model.
fn parse_with(
    source: &str,
    file: &str,
    base_dir: Option<&str>,
    unknown: Vec<Unknown>,
) -> Result<Topology, TopologyError> {
    let ix = LineIndex::new(source, file);
    let mut root = match DeTable::parse(source) {
        Ok(root) => root,
        Err(e) => {
            let (partial, _) = DeTable::parse_recoverable(source);
            let mut err = toml_error(&ix, &e, partial.get_ref(), source);
            if let Some(table) = header_at(source, e.span().map_or(0, |s| s.start)) {
                err.field = table;
            }
            return Err(err);
        }
    };
    // The parsed document is consumed, not cloned (a copy doubled the memory of a large
    // topology); only on an error is the text parsed again, to name the field at fault.
    let taken = super::families::take(&mut root);
    let read = RawTopology::deserialize(toml::de::Deserializer::from(root))
        .and_then(|mut raw| super::families::attach(&mut raw, taken).map(|()| raw));
    let raw = match read {
        Ok(raw) => raw,
        Err(e) => {
            let (root, _) = DeTable::parse_recoverable(source);
            let original = toml_error(&ix, &e, root.get_ref(), source);
            // A bounded number of unknown keys is re-validated; beyond that, serde's message.
            return match blank_unknown(source, root.get_ref(), &e) {
                Some((u, text)) if unknown.len() < 16 => {
                    let bare = format!("unknown key `{}`", u.key);
                    let mut more = unknown;
                    more.push(u);
                    match parse_with(&text, file, base_dir, more) {
                        // Its table was never validated (see below): serde's message.
                        Err(err) if err.message == bare => Err(original),
                        // Reported by the model's check, or another error that comes first.
                        Err(err) => Err(err),
                        Ok(_) => Err(original),
                    }
                }
                _ => Err(original),
            };
        }
    };
    let checker = Checker {
        ix: &ix,
        base_dir,
        seed: 0,
        unknown,
    };
    let pending = checker.unknown.first().cloned();
    let topology = checker.topology(&raw, file)?;
    match pending {
        // The table of an unknown key was never validated (e.g. an unused default).
        Some(u) => Err(ix.error(
            &u.span,
            format!("{}.{}", u.table, u.key),
            format!("unknown key `{}`", u.key),
        )),
        None => Ok(topology),
    }
}

/// A toml-crate error (syntax, unknown field, wrong type) with our location and field path.
fn toml_error(
    ix: &LineIndex<'_>,
    e: &toml::de::Error,
    root: &DeTable<'_>,
    source: &str,
) -> TopologyError {
    let span = e.span().unwrap_or(0..0);
    let message = e.message().trim().replace('\n', " ");
    ix.error(&span, path_at(root, source, span.start), message)
}

/// How a number is constrained; `describe` is the "expected …" text.
#[derive(Clone, Copy)]
pub(crate) enum Want {
    Finite,
    Positive,
    NonNegative,
    NonZero,
}

impl Want {
    fn ok(self, v: f64) -> bool {
        v.is_finite()
            && match self {
                Want::Finite => true,
                Want::Positive => v > 0.0,
                Want::NonNegative => v >= 0.0,
                Want::NonZero => v != 0.0,
            }
    }
    fn describe(self) -> &'static str {
        match self {
            Want::Finite => "a finite number",
            Want::Positive => "a finite number > 0",
            Want::NonNegative => "a finite number >= 0",
            Want::NonZero => "a finite number != 0",
        }
    }
}

/// Numbers as a user would write them (no 300-digit expansions).
pub(crate) fn show(v: f64) -> String {
    if v == 0.0 || (v.is_finite() && (1e-4..1e15).contains(&v.abs())) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

pub(super) fn list(names: &[&str]) -> String {
    names
        .iter()
        .map(|n| format!("`{n}`"))
        .collect::<Vec<_>>()
        .join(", ")
}

pub(crate) fn join(prefix: &str, key: &str) -> String {
    format!("{prefix}.{key}")
}

pub(crate) struct Checker<'a> {
    pub(crate) ix: &'a LineIndex<'a>,
    pub(super) base_dir: Option<&'a str>,
    pub(super) seed: u64,
    /// Unknown keys of model tables, reported by [`Checker::only`] of their table.
    pub(super) unknown: Vec<Unknown>,
}

impl<'a> Checker<'a> {
    pub(crate) fn err(
        &self,
        span: &Range<usize>,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> TopologyError {
        self.ix.error(span, field, message)
    }

    pub(super) fn line_of(&self, span: &Range<usize>) -> usize {
        self.ix.location(span.start).line
    }

    // ---- leaves ------------------------------------------------------------------------

    pub(crate) fn num(&self, v: &S<Num>, field: &str, want: Want) -> R<f64> {
        let x = v.get_ref().0;
        if want.ok(x) {
            Ok(x)
        } else {
            Err(self.err(
                &v.span(),
                field,
                format!("expected {}, found {}", want.describe(), show(x)),
            ))
        }
    }

    pub(crate) fn opt_num(
        &self,
        v: &Option<S<Num>>,
        field: &str,
        want: Want,
        default: f64,
    ) -> R<f64> {
        v.as_ref().map_or(Ok(default), |v| self.num(v, field, want))
    }

    /// An integer in `lo..=hi`; `expected` describes the range for the message.
    pub(crate) fn int(&self, v: &S<Int>, field: &str, lo: i64, hi: i64, expected: &str) -> R<i64> {
        let x = v.get_ref().0;
        if (lo..=hi).contains(&x) {
            Ok(x)
        } else {
            Err(self.err(&v.span(), field, format!("expected {expected}, found {x}")))
        }
    }

    pub(crate) fn missing(
        &self,
        table: &Range<usize>,
        field: String,
        key: &str,
        expected: &str,
    ) -> TopologyError {
        self.err(
            table,
            field,
            format!("missing `{key}`: expected {expected}"),
        )
    }

    /// Finite numbers, optionally of a given length (`what` explains the length).
    pub(crate) fn vector(
        &self,
        v: &Vector,
        field: &str,
        len: Option<(usize, &str)>,
    ) -> R<Vec<f64>> {
        if let Some((n, what)) = len
            && v.get_ref().len() != n
        {
            return Err(self.err(
                &v.span(),
                field,
                format!(
                    "expected {n} number{} ({what}), found {}",
                    if n == 1 { "" } else { "s" },
                    v.get_ref().len()
                ),
            ));
        }
        self.entries(v.get_ref(), field)
    }

    pub(super) fn entries(&self, items: &[S<Num>], field: &str) -> R<Vec<f64>> {
        items
            .iter()
            .enumerate()
            .map(|(k, x)| self.num(x, &format!("{field}[{}]", k + 1), Want::Finite))
            .collect()
    }

    /// A vector or a matrix: `(None, values)` for a vector, `(Some((rows, cols)),
    /// row-major values)` for a matrix (no ragged rows, no mix of numbers and rows).
    pub(crate) fn vec_or_mat(&self, v: &VecOrMat, field: &str) -> R<(Shape, Vec<f64>)> {
        let items = v.get_ref();
        let rows = items
            .iter()
            .filter(|x| matches!(x.get_ref(), NumOrRow::Row(_)))
            .count();
        if rows == 0 {
            let nums: Vec<S<Num>> = items
                .iter()
                .filter_map(|x| match x.get_ref() {
                    NumOrRow::Num(n) => Some(S::new(x.span(), *n)),
                    NumOrRow::Row(_) => None,
                })
                .collect();
            return Ok((None, self.entries(&nums, field)?));
        }
        let cols = match items[0].get_ref() {
            NumOrRow::Row(r) => r.len(),
            NumOrRow::Num(_) => 0,
        };
        let mut out = Vec::with_capacity(items.len() * cols);
        for (k, item) in items.iter().enumerate() {
            let row_field = format!("{field}[{}]", k + 1);
            match item.get_ref() {
                NumOrRow::Row(r) if r.len() == cols && cols > 0 => {
                    out.extend(self.entries(r, &row_field)?)
                }
                NumOrRow::Row(r) => {
                    return Err(self.err(
                        &item.span(),
                        row_field,
                        format!(
                            "expected {cols} numbers in every row of a matrix with {} rows (at least 1), found {}",
                            items.len(),
                            r.len()
                        ),
                    ));
                }
                NumOrRow::Num(_) => {
                    return Err(self.err(
                        &item.span(),
                        row_field,
                        "expected a row of numbers (the other entries are rows: a matrix), found a number",
                    ));
                }
            }
        }
        Ok((Some((items.len(), cols)), out))
    }

    /// A rows×cols matrix of finite numbers, row-major. `cols = None` takes the first row's
    /// length; every row must match it (no ragged matrices).
    pub(crate) fn matrix(
        &self,
        v: &Matrix,
        field: &str,
        rows: usize,
        cols: Option<usize>,
        what: &str,
    ) -> R<(usize, Vec<f64>)> {
        let m = v.get_ref();
        if m.len() != rows {
            let shape = match cols {
                Some(cols) => format!("a {rows}×{cols} matrix"),
                None => format!("{rows} rows"),
            };
            return Err(self.err(
                &v.span(),
                field,
                format!("expected {shape} ({what}), found {} rows", m.len()),
            ));
        }
        let cols = cols.unwrap_or_else(|| m.first().map_or(0, |r| r.get_ref().len()));
        let mut out = Vec::with_capacity(rows * cols);
        for (r, row) in m.iter().enumerate() {
            let row_field = format!("{field}[{}]", r + 1);
            if row.get_ref().len() != cols {
                return Err(self.err(
                    &row.span(),
                    row_field,
                    format!(
                        "expected {cols} numbers in every row of a {rows}×{cols} matrix ({what}), found {}",
                        row.get_ref().len()
                    ),
                ));
            }
            out.extend(self.entries(row.get_ref(), &row_field)?);
        }
        Ok((cols, out))
    }

    /// An initial state of `dim` numbers: explicit, or uniform from stream `(kind, id)`.
    pub(crate) fn init(
        &self,
        v: &S<RawInit>,
        field: &str,
        dim: usize,
        what: &str,
        kind: u64,
        id: usize,
    ) -> R<Vec<f64>> {
        match v.get_ref() {
            RawInit::Explicit(items) => {
                if items.len() != dim {
                    return Err(self.err(
                        &v.span(),
                        field,
                        format!(
                            "expected {dim} number{} ({what}) or `{{ uniform = [lo, hi] }}`, found {}",
                            if dim == 1 { "" } else { "s" },
                            items.len()
                        ),
                    ));
                }
                self.entries(items, field)
            }
            RawInit::Uniform(range) => {
                let ufield = join(field, "uniform");
                let r = self.vector(range, &ufield, Some((2, "`[lo, hi]`")))?;
                if r[0] >= r[1] || !(r[1] - r[0]).is_finite() {
                    return Err(self.err(
                        &range.span(),
                        ufield,
                        format!("expected `[lo, hi]` with lo < hi and finite hi - lo, found [{}, {}]", show(r[0]), show(r[1])),
                    ));
                }
                Ok(uniform_draws(self.seed, kind, id as u64, r[0], r[1], dim))
            }
            RawInit::Empty => Err(self.err(
                &v.span(),
                field,
                format!("expected {dim} numbers ({what}) or `{{ uniform = [lo, hi] }}`, found an empty table"),
            )),
        }
    }

    pub(super) fn opt_init(
        &self,
        v: &Option<S<RawInit>>,
        field: &str,
        dim: usize,
        what: &str,
        kind: u64,
        id: usize,
    ) -> R<Vec<f64>> {
        match v {
            Some(v) => self.init(v, field, dim, what, kind, id),
            None => Ok(vec![0.0; dim]),
        }
    }

    /// The `model`/`mode`/`kind` selector of a sub-table, one of `choices`.
    pub(crate) fn choose<'r>(
        &self,
        sel: &'r Option<S<String>>,
        table: &Range<usize>,
        prefix: &str,
        key: &str,
        family: &str,
        choices: &[&str],
    ) -> R<&'r str> {
        let Some(sel) = sel else {
            return Err(self.missing(
                table,
                join(prefix, key),
                key,
                &format!("a {family}, one of {}", list(choices)),
            ));
        };
        let name = sel.get_ref().as_str();
        if choices.contains(&name) {
            Ok(name)
        } else {
            Err(self.err(
                &sel.span(),
                join(prefix, key),
                format!(
                    "unknown {family} `{name}`: expected one of {}",
                    list(choices)
                ),
            ))
        }
    }

    /// Rejects parameters a model does not take (the raw tables hold every model's).
    pub(crate) fn only(
        &self,
        present: Present,
        allowed: &[&str],
        prefix: &str,
        what: &str,
    ) -> R<()> {
        let takes = if allowed.is_empty() {
            "it takes no parameters".to_string()
        } else {
            format!("it takes {}", list(allowed))
        };
        let unknown = self
            .unknown
            .iter()
            .filter(|u| u.table == prefix)
            .min_by_key(|u| u.span.start);
        let bad = present
            .into_iter()
            .filter(|(name, _)| !allowed.contains(name))
            .min_by_key(|(_, span)| span.start);
        match (bad, unknown) {
            (None, None) => Ok(()),
            (Some((name, span)), u) if u.is_none_or(|u| span.start < u.span.start) => Err(self
                .err(
                    &span,
                    join(prefix, name),
                    format!("parameter `{name}` does not apply to {what} ({takes})"),
                )),
            (_, Some(u)) => Err(self.err(
                &u.span,
                join(prefix, &u.key),
                format!("unknown key `{}` for {what} ({takes})", u.key),
            )),
            (Some(_), None) => unreachable!("handled by the arm above"),
        }
    }

    // ---- top level ---------------------------------------------------------------------

    fn topology(mut self, raw: &RawTopology, file: &str) -> R<Topology> {
        let name = match &raw.name {
            Some(n) if n.get_ref().trim().is_empty() => {
                return Err(self.err(
                    &n.span(),
                    "name",
                    "expected a non-empty name, found an empty string",
                ));
            }
            Some(n) => {
                if let Some(why) = name_problem(n.get_ref()) {
                    return Err(self.err(&n.span(), "name", why));
                }
                n.get_ref().clone()
            }
            None => default_name(file),
        };
        let description = raw
            .description
            .as_ref()
            .map(|d| d.get_ref().clone())
            .unwrap_or_default();
        let simulation = self.simulation(raw)?;
        self.seed = simulation.seed;
        let (graph, generated) = self.graph(raw)?;
        let nodes = self.nodes(raw, &graph)?;
        let m_total = nodes
            .iter()
            .filter_map(|n| n.exosystem.as_ref())
            .map(|e| e.model.m)
            .sum();
        let q = self.output_dimension(&nodes)?;
        let edges = self.edges(raw, &graph, m_total, q)?;
        let events = self.events(raw, &simulation, &graph, &nodes, &edges)?;
        let placement = self.placement(raw, nodes.len(), edges.len())?;
        let blocks = self.blocks(raw, &simulation)?;
        let connections = self.connections(raw, &graph, &blocks, &nodes, &edges, q)?;
        Ok(Topology {
            name,
            description,
            simulation,
            graph,
            nodes,
            edges,
            events,
            placement,
            q,
            generated,
            blocks,
            connections,
        })
    }

    /// The network's output dimension q: node 1's (`nodes` checked them all equal).
    fn output_dimension(&self, nodes: &[NodeSpec]) -> R<usize> {
        Ok(nodes.first().map_or(1, |n| n.plant.kind.outputs()))
    }

    fn simulation(&self, raw: &RawTopology) -> R<Simulation> {
        let Some(sim) = &raw.simulation else {
            return Err(self.err(
                &(0..0),
                "simulation",
                "missing table `[simulation]`: expected at least `h` and `t_end`",
            ));
        };
        let s = sim.get_ref();
        let table = sim.span();
        let h = match &s.h {
            Some(h) => self.num(h, "simulation.h", Want::Positive)?,
            None => {
                return Err(self.missing(
                    &table,
                    "simulation.h".into(),
                    "h",
                    "the step size, a number > 0",
                ));
            }
        };
        let Some(t_end_raw) = &s.t_end else {
            return Err(self.missing(
                &table,
                "simulation.t_end".into(),
                "t_end",
                "the horizon, a number >= h",
            ));
        };
        let t_end = self.num(t_end_raw, "simulation.t_end", Want::Finite)?;
        let bad_t_end = |msg: String| self.err(&t_end_raw.span(), "simulation.t_end", msg);
        if t_end < h {
            return Err(bad_t_end(format!(
                "expected a number >= h = {}, found {}",
                show(h),
                show(t_end)
            )));
        }
        let ratio = t_end / h;
        if ratio > MAX_STEPS as f64 {
            return Err(bad_t_end(format!(
                "t_end / h = {} steps is too many (expected at most 2^53)",
                show(ratio)
            )));
        }
        let steps = ratio.round();
        if (steps * h - t_end).abs() > 1e-9 * t_end {
            return Err(bad_t_end(format!(
                "t_end must be a whole number of steps: t_end / h = {} (expected a multiple of h = {})",
                show(ratio),
                show(h)
            )));
        }
        let record_every = match (&s.record_every, &s.record_dt) {
            (Some(every), Some(dt)) => {
                let every = self.int(
                    every,
                    "simulation.record_every",
                    1,
                    i64::MAX,
                    "an integer >= 1",
                )? as u64;
                let from_dt = self.record_dt(dt, h)?;
                if from_dt != every {
                    return Err(self.err(
                        &dt.span(),
                        "simulation.record_dt",
                        format!(
                            "record_dt = {} is {from_dt} steps of h = {}, but record_every = {every}: write one of them, not both (`--record-every` on the command line replaces either)",
                            show(dt.get_ref().0),
                            show(h)
                        ),
                    ));
                }
                every
            }
            (Some(v), None) => {
                self.int(v, "simulation.record_every", 1, i64::MAX, "an integer >= 1")? as u64
            }
            (None, Some(dt)) => self.record_dt(dt, h)?,
            (None, None) => 1,
        };
        let seed = match &s.seed {
            Some(v) => self.int(v, "simulation.seed", 0, i64::MAX, "an integer >= 0")? as u64,
            None => 0,
        };
        let stage_timeout_s = self.opt_num(
            &s.stage_timeout_s,
            "simulation.stage_timeout_s",
            Want::Positive,
            10.0,
        )?;
        if let (Some(raw), Err(e)) = (
            &s.stage_timeout_s,
            crate::stage_timeout::stage_timeout(stage_timeout_s),
        ) {
            return Err(self.err(&raw.span(), "simulation.stage_timeout_s", e.to_string()));
        }
        // One of the tableaux' names (cosync_core::method); classic RK4 when not written.
        let method = match &s.method {
            Some(_) => {
                let names: Vec<&str> = Method::EVERY.iter().map(|m| m.name()).collect();
                let chosen =
                    self.choose(&s.method, &table, "simulation", "method", "method", &names)?;
                Method::from_name(chosen).unwrap_or_default()
            }
            None => Method::default(),
        };
        let control = self.step_control(s, method, h, t_end)?;
        Ok(Simulation {
            h,
            t_end,
            steps: steps as u64,
            record_every,
            seed,
            output_dir: match &s.output_dir {
                Some(d) => {
                    if let Some(why) = output_dir_problem(std::path::Path::new(d.get_ref())) {
                        return Err(self.err(&d.span(), "simulation.output_dir", why));
                    }
                    Some(d.get_ref().clone())
                }
                None => None,
            },
            stage_timeout_s,
            method,
            control,
        })
    }

    /// `record_dt`: a positive multiple of h (rows are on the grid of h: a fixed-step method
    /// records at its own steps, an adaptive one interpolates there), as `record_every`.
    fn record_dt(&self, raw: &S<Num>, h: f64) -> R<u64> {
        let dt = self.num(raw, "simulation.record_dt", Want::Positive)?;
        let ratio = (dt / h).round();
        if ratio < 1.0 || ratio > MAX_STEPS as f64 || (ratio * h - dt).abs() > 1e-9 * dt {
            return Err(self.err(
                &raw.span(),
                "simulation.record_dt",
                format!(
                    "expected a multiple of h = {} (rows are written on the grid of h), found {}",
                    show(h),
                    show(dt)
                ),
            ));
        }
        Ok(ratio as u64)
    }

    /// `rtol`, `atol`, `h_max`, `h_min`, `dense_output`: for an adaptive method only, each
    /// number > 0, and `h_min <= h <= h_max`.
    fn step_control(
        &self,
        s: &super::raw::RawSimulation,
        method: Method,
        h: f64,
        t_end: f64,
    ) -> R<Option<crate::step_control::StepControl>> {
        let keys = [
            (&s.rtol, "rtol"),
            (&s.atol, "atol"),
            (&s.h_max, "h_max"),
            (&s.h_min, "h_min"),
        ];
        if !method.is_adaptive() {
            if let Some((Some(v), key)) = keys.iter().find(|(v, _)| v.is_some()) {
                return Err(self.err(
                    &v.span(),
                    format!("simulation.{key}"),
                    format!(
                        "`{key}` is a setting of the adaptive methods (`bs32`, `dopri5`), not of `{}`",
                        method.name()
                    ),
                ));
            }
            if let Some(v) = &s.dense_output {
                return Err(self.err(
                    &v.span(),
                    "simulation.dense_output",
                    format!(
                        "`dense_output` is a setting of the adaptive methods (`bs32`, `dopri5`); `{}` records at its own steps",
                        method.name()
                    ),
                ));
            }
            return Ok(None);
        }
        let d = crate::step_control::StepControl::defaults(h, t_end);
        let rtol = self.opt_num(&s.rtol, "simulation.rtol", Want::Positive, d.rtol)?;
        let atol = self.opt_num(&s.atol, "simulation.atol", Want::Positive, d.atol)?;
        let h_max = self.opt_num(&s.h_max, "simulation.h_max", Want::Positive, d.h_max)?;
        let h_min = self.opt_num(&s.h_min, "simulation.h_min", Want::Positive, d.h_min)?;
        if let Some(v) = &s.h_max
            && h_max < h
        {
            return Err(self.err(
                &v.span(),
                "simulation.h_max",
                format!(
                    "expected a number >= h = {}, found {}",
                    show(h),
                    show(h_max)
                ),
            ));
        }
        if let Some(v) = &s.h_min
            && h_min > h
        {
            return Err(self.err(
                &v.span(),
                "simulation.h_min",
                format!(
                    "expected a number <= h = {}, found {}",
                    show(h),
                    show(h_min)
                ),
            ));
        }
        Ok(Some(crate::step_control::StepControl {
            rtol,
            atol,
            h0: h,
            h_max,
            h_min,
            dense: s.dense_output.as_ref().is_none_or(|v| *v.get_ref()),
            land_every: None,
        }))
    }
}

/// File stem: directories and a `.toml` suffix stripped, control characters replaced by `_`
/// (the name is a directory name under `results/` and is printed), and `topology` for a stem
/// that is empty, `.` or `..`.
fn default_name(file: &str) -> String {
    let base = file.rsplit(['/', '\\']).next().unwrap_or(file);
    let stem = base.strip_suffix(".toml").unwrap_or(base);
    if stem.is_empty() || stem == "." || stem == ".." {
        "topology".to_string()
    } else {
        stem.chars()
            .map(|c| if c.is_control() { '_' } else { c })
            .collect()
    }
}

/// What makes a topology `name` unusable: it names the default output directory
/// `results/<name>` and is printed on the terminal, so it must be one plain path component
/// without control characters (`"../../.."` would write outside `results/`, an escape
/// sequence would reach the terminal).
pub fn name_problem(name: &str) -> Option<String> {
    let bad = if name.contains(['/', '\\']) {
        "has a path separator"
    } else if name.chars().any(char::is_control) {
        "has a control character"
    } else if name == "." || name == ".." {
        "is a directory reference"
    } else {
        return None;
    };
    Some(format!(
        "expected a name usable as a directory name (no `/`, `\\` or control characters, not `.` or `..`), found {name:?}, which {bad}"
    ))
}

/// What makes `dir` unusable as an output directory, from its spelling alone: empty, the
/// root directory, or a path ending in `..` (a directory of other things, which a run would
/// fill with its results and whose earlier results it would move aside).
pub fn output_dir_problem(dir: &std::path::Path) -> Option<String> {
    use std::path::Component;
    let shown = dir.to_string_lossy();
    if shown.trim().is_empty() {
        return Some(
            "expected the path of a directory for the results, found an empty string".into(),
        );
    }
    match dir.components().next_back() {
        Some(Component::RootDir) | Some(Component::Prefix(_)) => Some(format!(
            "expected a directory of its own for the results, found the root directory {shown:?}"
        )),
        Some(Component::ParentDir) => Some(format!(
            "expected a directory of its own for the results, found {shown:?}, a parent directory (name a new subdirectory instead)"
        )),
        _ => None,
    }
}

/// The Theorem 1/2 mode named `name` (already checked to be one of the four).
pub(super) fn controller_mode(name: &str) -> ControllerMode {
    match name {
        "full" => ControllerMode::Full,
        "adaptive" => ControllerMode::Adaptive,
        "internal-model" => ControllerMode::InternalModel,
        _ => ControllerMode::Static,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_name_strips_dirs_and_suffix() {
        assert_eq!(default_name("topologies/fig2-left.toml"), "fig2-left");
        assert_eq!(default_name("x.toml"), "x");
        assert_eq!(default_name("<stdin>"), "<stdin>");
        assert_eq!(default_name("dir/"), "topology");
        assert_eq!(default_name("...toml"), "topology");
        assert_eq!(default_name("a\nb\x1b[31m.toml"), "a_b_[31m");
    }

    #[test]
    fn names_and_output_dirs_that_are_refused() {
        for bad in ["../../..", "a/b", "a\\b", "x\ny", "\x1b[2J", ".", ".."] {
            assert!(name_problem(bad).is_some(), "{bad:?}");
        }
        for good in ["fig2-left", "my net (v2)", "ünï"] {
            assert_eq!(name_problem(good), None, "{good:?}");
        }
        for bad in ["", " ", "/", "//", "/./", "..", "../..", "a/..", "/tmp/.."] {
            assert!(
                output_dir_problem(std::path::Path::new(bad)).is_some(),
                "{bad:?}"
            );
        }
        for good in ["results/x", "../results", ".", "/tmp/out", "out/"] {
            assert_eq!(
                output_dir_problem(std::path::Path::new(good)),
                None,
                "{good:?}"
            );
        }
    }

    #[test]
    fn show_keeps_numbers_short() {
        assert_eq!(show(-0.01), "-0.01");
        assert_eq!(show(0.0), "0");
        assert_eq!(show(1e-300), "1e-300");
        assert_eq!(show(f64::NAN), "NaN");
    }
}
