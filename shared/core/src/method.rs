//! The integration method as data: every explicit Runge–Kutta method cosync runs is a Butcher
//! tableau here, and nothing else in the project knows a coefficient or a stage count. The
//! stage clock ([`crate::clock`]) takes the stages and stage times from a [`Method`], every
//! stage loop forms stage states and updates through [`Workspace`], and the start message
//! carries the tableau to agents in other languages (docs/methods.md, docs/protocol.md).
//!
//! A step of an s-stage method with step h, from the committed state `X`:
//!
//! ```text
//! K_1 = F(t_k, X)
//! K_i = F(t_k + c_i h, X + h Σ_{j<i} a_ij K_j)      i = 2..s
//! X+  = X + h Σ_j b_j K_j
//! ```
//!
//! Each row (`a_i·` and `b`) is written over a common denominator as integer numerators,
//! [`Weights`], and evaluated as `X + (h / den) · (num_1 K_1 + num_2 K_2 + …)`, left to right,
//! terms with a zero numerator left out. That form keeps every coefficient exact on the wire
//! and in every language, and it is the operation order cosync's classic RK4 has always had
//! (`X + (h/2) K_1`, `X + h K_3`, `X + (h/6)(K_1 + 2 K_2 + 2 K_3 + K_4)`; `1·K` is exact), so
//! `rk4` gives the same bytes whether its tableau is read as data or written out by hand.
//!
//! Written per state component: a participant advancing its own slice of the network's state
//! computes exactly the numbers one integrator over the whole state would.

/// One row of a tableau over a common denominator: the combination
/// `(h / den) · Σ_j num[j] · K_{j+1}`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Weights {
    pub den: i64,
    /// One numerator per earlier stage (a row of `a`) or per stage (`b`).
    pub num: &'static [i64],
}

impl Weights {
    /// The coefficient of `K_{j+1}` as a number.
    pub fn coefficient(&self, j: usize) -> f64 {
        self.num[j] as f64 / self.den as f64
    }
}

/// The embedded solution of an adaptive pair: its weights `b̂` and their order, for an error
/// estimate `X+ − X̂+ = h Σ (b_j − b̂_j) K_j` ([`Workspace::error_part`], the step-size
/// control of [`crate::step_control`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Embedded {
    pub b_hat: Weights,
    pub order: u32,
    /// First same as last: the last stage is evaluated at the new state, so an accepted
    /// step's `K_s` is the next step's `K_1`.
    pub fsal: bool,
    /// The continuous extension rows between step ends are interpolated from.
    pub dense: Dense,
}

/// A continuous extension of an accepted step `X → X+` of length h (docs/methods.md, "Rows
/// between steps"): with `Δ = X+ − X`, `F_0 = K_1` and `F_1 = K_end` (the stage evaluated at
/// the new state, which a first-same-as-last pair has),
///
/// ```text
/// X(θ) = X + θ (Δ + (1−θ) (h F_0 − Δ + θ (Δ − h F_1 − (h F_0 − Δ) + (1−θ) R)))
/// R    = h Σ_j d_j K_j
/// ```
///
/// for θ ∈ [0, 1]: the cubic Hermite interpolant of the step's ends and slopes when there are
/// no `d_j` (third order, Bogacki–Shampine's own), and with Dormand–Prince's `d_j` its
/// fourth-order dense output (Hairer, Nørsett and Wanner, *Solving ODEs I*, §II.6, after
/// Shampine 1986). `X(0) = X`, `X(1) = X+` and the slopes at both ends are `F_0` and `F_1`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Dense {
    /// The stage (1-based) evaluated at `t + h` on the new state.
    pub end: u32,
    /// `d_j = num / den` per stage, `(0, 1)` where it is zero; empty for the cubic Hermite.
    pub d: &'static [(i64, i64)],
}

/// A Butcher tableau of an explicit Runge–Kutta method (`a` strictly lower triangular).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Tableau {
    /// The name a topology writes (`[simulation] method`).
    pub name: &'static str,
    /// Order of convergence of `b`.
    pub order: u32,
    /// `c[i-1] = (num, den)`: stage i sits at `t_k + (num / den)·h`.
    pub c: &'static [(i64, i64)],
    /// `a[i-2]`: the row of stage i (i = 2..=s), with i − 1 numerators.
    pub a: &'static [Weights],
    pub b: Weights,
    pub embedded: Option<Embedded>,
}

impl Tableau {
    /// Stages per step.
    pub fn stages(&self) -> u32 {
        self.c.len() as u32
    }

    /// Offset `c_i` of stage `stage` (1-based) inside the step, as a fraction of h.
    #[inline]
    pub fn offset(&self, stage: u32) -> f64 {
        let (num, den) = self.c[stage as usize - 1];
        num as f64 / den as f64
    }
}

/// Forward Euler (order 1).
const EULER: Tableau = Tableau {
    name: "euler",
    order: 1,
    c: &[(0, 1)],
    a: &[],
    b: Weights { den: 1, num: &[1] },
    embedded: None,
};

/// Heun's method, the explicit trapezoidal rule (order 2).
const HEUN: Tableau = Tableau {
    name: "heun",
    order: 2,
    c: &[(0, 1), (1, 1)],
    a: &[Weights { den: 1, num: &[1] }],
    b: Weights {
        den: 2,
        num: &[1, 1],
    },
    embedded: None,
};

/// Kutta's third-order method.
const KUTTA3: Tableau = Tableau {
    name: "rk3",
    order: 3,
    c: &[(0, 1), (1, 2), (1, 1)],
    a: &[
        Weights { den: 2, num: &[1] },
        Weights {
            den: 1,
            num: &[-1, 2],
        },
    ],
    b: Weights {
        den: 6,
        num: &[1, 4, 1],
    },
    embedded: None,
};

/// The classic fourth-order Runge–Kutta method.
const CLASSIC4: Tableau = Tableau {
    name: "rk4",
    order: 4,
    c: &[(0, 1), (1, 2), (1, 2), (1, 1)],
    a: &[
        Weights { den: 2, num: &[1] },
        Weights {
            den: 2,
            num: &[0, 1],
        },
        Weights {
            den: 1,
            num: &[0, 0, 1],
        },
    ],
    b: Weights {
        den: 6,
        num: &[1, 2, 2, 1],
    },
    embedded: None,
};

/// Bogacki–Shampine 3(2), first same as last (docs/methods.md).
pub const BOGACKI_SHAMPINE: Tableau = Tableau {
    name: "bs32",
    order: 3,
    c: &[(0, 1), (1, 2), (3, 4), (1, 1)],
    a: &[
        Weights { den: 2, num: &[1] },
        Weights {
            den: 4,
            num: &[0, 3],
        },
        Weights {
            den: 9,
            num: &[2, 3, 4],
        },
    ],
    b: Weights {
        den: 9,
        num: &[2, 3, 4, 0],
    },
    embedded: Some(Embedded {
        b_hat: Weights {
            den: 24,
            num: &[7, 6, 8, 3],
        },
        order: 2,
        fsal: true,
        dense: Dense { end: 4, d: &[] },
    }),
};

/// Dormand–Prince 5(4), first same as last (docs/methods.md). Each row over its least
/// common denominator.
pub const DORMAND_PRINCE: Tableau = Tableau {
    name: "dopri5",
    order: 5,
    c: &[(0, 1), (1, 5), (3, 10), (4, 5), (8, 9), (1, 1), (1, 1)],
    a: &[
        Weights { den: 5, num: &[1] },
        Weights {
            den: 40,
            num: &[3, 9],
        },
        Weights {
            den: 45,
            num: &[44, -168, 160],
        },
        Weights {
            den: 6561,
            num: &[19372, -76080, 64448, -1908],
        },
        Weights {
            den: 167904,
            num: &[477901, -1806240, 1495424, 46746, -45927],
        },
        Weights {
            den: 142464,
            num: &[12985, 0, 64000, 92750, -45927, 18656],
        },
    ],
    b: Weights {
        den: 142464,
        num: &[12985, 0, 64000, 92750, -45927, 18656, 0],
    },
    embedded: Some(Embedded {
        b_hat: Weights {
            den: 21369600,
            num: &[1921409, 0, 9690880, 13122270, -5802111, 1902912, 534240],
        },
        order: 4,
        fsal: true,
        dense: Dense {
            end: 7,
            d: &[
                (-12715105075, 11282082432),
                (0, 1),
                (87487479700, 32700410799),
                (-10690763975, 1880347072),
                (701980252875, 199316789632),
                (-1453857185, 822651844),
                (69997945, 29380423),
            ],
        },
    }),
};

/// The embedded pairs, the adaptive methods' tableaux.
pub const EMBEDDED_PAIRS: [&Tableau; 2] = [&BOGACKI_SHAMPINE, &DORMAND_PRINCE];

/// A method a run can use: a name and its tableau. The default is classic RK4.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Method {
    Euler,
    Heun,
    Kutta3,
    #[default]
    Rk4,
    /// Bogacki–Shampine 3(2), adaptive.
    Bs32,
    /// Dormand–Prince 5(4), adaptive.
    Dopri5,
}

impl Method {
    /// The fixed-step methods, in order of their order.
    pub const ALL: [Method; 4] = [Self::Euler, Self::Heun, Self::Kutta3, Self::Rk4];
    /// The adaptive embedded pairs (step-size control: [`crate::step_control`]).
    pub const ADAPTIVE: [Method; 2] = [Self::Bs32, Self::Dopri5];
    /// Every method a topology may name.
    pub const EVERY: [Method; 6] = [
        Self::Euler,
        Self::Heun,
        Self::Kutta3,
        Self::Rk4,
        Self::Bs32,
        Self::Dopri5,
    ];

    /// Whether the step size is controlled by an embedded error estimate.
    pub fn is_adaptive(self) -> bool {
        self.tableau().embedded.is_some()
    }

    /// Its tableau.
    #[inline]
    pub fn tableau(self) -> &'static Tableau {
        match self {
            Self::Euler => &EULER,
            Self::Heun => &HEUN,
            Self::Kutta3 => &KUTTA3,
            Self::Rk4 => &CLASSIC4,
            Self::Bs32 => &BOGACKI_SHAMPINE,
            Self::Dopri5 => &DORMAND_PRINCE,
        }
    }

    /// The name a topology writes.
    pub fn name(self) -> &'static str {
        self.tableau().name
    }

    /// The method of that name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::EVERY.into_iter().find(|m| m.name() == name)
    }

    /// Every name, for error messages: `"euler", "heun", …`.
    pub fn names() -> String {
        Self::EVERY
            .iter()
            .map(|m| format!("`{}`", m.name()))
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// Stages per step.
    #[inline]
    pub fn stages(self) -> u32 {
        self.tableau().stages()
    }

    /// Order of convergence.
    pub fn order(self) -> u32 {
        self.tableau().order
    }

    /// Offset `c_s` of stage `stage` (1-based) inside the step, as a fraction of h.
    #[inline]
    pub fn offset(self, stage: u32) -> f64 {
        self.tableau().offset(stage)
    }

    /// Time of stage `stage` of step `step`: `t = (k + c_s)·h`, never accumulated.
    #[inline]
    pub fn stage_time(self, step: u64, stage: u32, h: f64) -> f64 {
        (step as f64 + self.offset(stage)) * h
    }
}

/// A method name that is none of the tableaux'; `name` is the name given.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown method `{name}`: expected one of {names}", names = Method::names())]
pub struct UnknownMethod {
    pub name: String,
}

impl std::str::FromStr for Method {
    type Err = UnknownMethod;

    fn from_str(name: &str) -> Result<Self, UnknownMethod> {
        Self::from_name(name).ok_or_else(|| UnknownMethod {
            name: name.to_string(),
        })
    }
}

/// The nonzero terms of a row, as `(stage index, numerator)`, and its denominator.
#[derive(Clone, Debug)]
struct Row {
    den: f64,
    terms: Vec<(usize, f64)>,
}

impl From<&Weights> for Row {
    fn from(w: &Weights) -> Self {
        Self {
            den: w.den as f64,
            terms: (w.num.iter().enumerate())
                .filter(|(_, n)| **n != 0)
                .map(|(j, &n)| (j, n as f64))
                .collect(),
        }
    }
}

impl Row {
    /// The row `b − b̂` of an embedded pair over the least common denominator of both rows.
    fn difference(b: &Weights, b_hat: &Weights) -> Self {
        let gcd = |mut a: i64, mut b: i64| {
            while b != 0 {
                (a, b) = (b, a % b);
            }
            a.abs()
        };
        let den = b.den / gcd(b.den, b_hat.den) * b_hat.den;
        let (fb, fh) = (den / b.den, den / b_hat.den);
        Self {
            den: den as f64,
            terms: (b.num.iter().zip(b_hat.num).enumerate())
                .map(|(j, (&n, &m))| (j, n * fb - m * fh))
                .filter(|(_, n)| *n != 0)
                .map(|(j, n)| (j, n as f64))
                .collect(),
        }
    }

    /// `num_1 K_1[i] + num_2 K_2[i] + …` over the nonzero terms, left to right.
    #[inline]
    fn sum(&self, k: &[Vec<f64>], i: usize) -> f64 {
        let mut terms = self.terms.iter();
        let Some(&(j, n)) = terms.next() else {
            return 0.0;
        };
        let mut acc = n * k[j][i];
        for &(j, n) in terms {
            acc += n * k[j][i];
        }
        acc
    }
}

/// Per-participant workspace of a method: the committed state, the current stage state and
/// every stage's derivative, allocated once.
#[derive(Clone, Debug)]
pub struct Workspace {
    pub x: Vec<f64>,
    pub stage_x: Vec<f64>,
    /// `k[s-1]` holds the derivative `K_s` of stage `s`.
    pub k: Vec<Vec<f64>>,
    /// The rows of stages 2..=s, then `b`.
    rows: Vec<Row>,
    /// `b − b̂` of an embedded pair: the error estimate's row.
    error: Option<Row>,
    /// Each state's nominal magnitude ([`crate::element::Element::nominals`]), which scales
    /// the absolute tolerance; `None` when every one is 1.
    nominal: Option<Vec<f64>>,
    /// The committed state before the last accepted step: with `x` and `k` what a row
    /// between that step's ends is interpolated from ([`Self::interpolate`]).
    x_prev: Vec<f64>,
    /// Where a row evaluation's derivative goes, so that the step's `k` stay for the next
    /// row of the same step.
    pub k_row: Vec<f64>,
    /// The method's continuous extension: the end stage's index and the `d_j` as numbers.
    dense: Option<(usize, Vec<f64>)>,
}

impl Workspace {
    pub fn new(method: Method, x0: &[f64]) -> Self {
        let tableau = method.tableau();
        Self {
            x: x0.to_vec(),
            stage_x: x0.to_vec(),
            k: (0..tableau.stages()).map(|_| vec![0.0; x0.len()]).collect(),
            rows: (tableau.a.iter())
                .chain(std::iter::once(&tableau.b))
                .map(Row::from)
                .collect(),
            error: (tableau.embedded.as_ref()).map(|e| Row::difference(&tableau.b, &e.b_hat)),
            nominal: None,
            x_prev: x0.to_vec(),
            k_row: vec![0.0; x0.len()],
            dense: (tableau.embedded.as_ref()).map(|e| {
                let d = (e.dense.d.iter()).map(|&(n, d)| n as f64 / d as f64);
                (e.dense.end as usize - 1, d.collect())
            }),
        }
    }

    /// The states' nominals from now on (`None`: all 1). A vector of another length than the
    /// state's is not a valid answer and is taken as all 1.
    pub fn set_nominals(&mut self, nominal: Option<Vec<f64>>) {
        self.nominal = nominal.filter(|n| n.len() == self.x.len());
    }

    /// After the last stage of an adaptive method: the candidate `X + h Σ b_j K_j` into the
    /// stage state, the committed state kept until the step is accepted or rejected (the same
    /// operations as [`Self::advance`]'s commit, so an accepted step has its bits).
    #[inline]
    pub fn propose(&mut self, h: f64) {
        let row = self.rows.last().expect("a method has a row b");
        let c = h / row.den;
        for (i, (o, xi)) in self.stage_x.iter_mut().zip(&self.x).enumerate() {
            *o = xi + c * row.sum(&self.k, i);
        }
    }

    /// This participant's part of the squared error norm after [`Self::propose`]:
    /// `Σ_i (e_i / (atol·ν_i + rtol · max(|x_i|, |x̃_i|)))²` over its states, left to right
    /// from 0, with `e_i = (h / den) · Σ_j (b_j − b̂_j)·den · K_j[i]` and `ν_i` the state's
    /// nominal (1 unless the element gives nominals: then `atol·ν_i` is the product, and a
    /// nominal of 1 gives `atol` exactly). 0 for a method without an embedded pair.
    pub fn error_part(&self, h: f64, rtol: f64, atol: f64) -> f64 {
        let Some(row) = &self.error else {
            return 0.0;
        };
        let c = h / row.den;
        let mut acc = 0.0;
        if let Some(nominal) = &self.nominal {
            for (i, ((x, xn), nu)) in self.x.iter().zip(&self.stage_x).zip(nominal).enumerate() {
                let e = c * row.sum(&self.k, i);
                let q = e / (atol * nu + rtol * x.abs().max(xn.abs()));
                acc += q * q;
            }
            return acc;
        }
        for (i, (x, xn)) in self.x.iter().zip(&self.stage_x).enumerate() {
            let e = c * row.sum(&self.k, i);
            let q = e / (atol + rtol * x.abs().max(xn.abs()));
            acc += q * q;
        }
        acc
    }

    /// The proposed step is accepted: it becomes the committed state (the one before it is
    /// kept for [`Self::interpolate`]).
    pub fn accept(&mut self) {
        std::mem::swap(&mut self.x_prev, &mut self.x);
        self.x.copy_from_slice(&self.stage_x);
    }

    /// After an accepted step of length `h` of an adaptive method: the stage state becomes
    /// the method's continuous extension at `θ` ∈ (0, 1) of that step ([`Dense`]), the state
    /// a row between its ends records. Per component, in one operation order, so that every
    /// process computes the same bits. [`Self::end_rows`] puts the committed state back.
    pub fn interpolate(&mut self, theta: f64, h: f64) {
        let Some((end, d)) = &self.dense else {
            // A method without one has no rows between its steps (the controller names none);
            // the committed state is the nearest thing to ask for.
            self.stage_x.copy_from_slice(&self.x);
            return;
        };
        let (k0, k1) = (&self.k[0], &self.k[*end]);
        let t1 = 1.0 - theta;
        for (i, o) in self.stage_x.iter_mut().enumerate() {
            let (y0, y1) = (self.x_prev[i], self.x[i]);
            let r2 = y1 - y0;
            let r3 = h * k0[i] - r2;
            let r4 = r2 - h * k1[i] - r3;
            let mut r5 = 0.0;
            for (dj, kj) in d.iter().zip(&self.k) {
                if *dj != 0.0 {
                    r5 += dj * kj[i];
                }
            }
            *o = y0 + theta * (r2 + t1 * (r3 + theta * (r4 + t1 * (h * r5))));
        }
    }

    /// After the rows of an accepted step: the stage state is the committed state again (the
    /// next attempt's stage 1).
    pub fn end_rows(&mut self) {
        self.stage_x.copy_from_slice(&self.x);
    }

    /// The stage state, and where stage `stage`'s derivative goes: `k` of the stage, or
    /// [`Self::k_row`] for a row evaluation.
    #[inline]
    pub fn stage_and_derivative(&mut self, stage: u32, row: bool) -> (&[f64], &mut [f64]) {
        let ks = if row {
            &mut self.k_row
        } else {
            &mut self.k[stage as usize - 1]
        };
        (&self.stage_x, ks)
    }

    /// The proposed step is rejected: the next attempt starts again from the committed state.
    pub fn reject(&mut self) {
        self.stage_x.copy_from_slice(&self.x);
    }

    /// After `K_s` is in `k[s-1]`: form the state of stage `s+1`, or commit after the last
    /// stage (the stage state then holds the new committed state, i.e. stage 1 of the next
    /// step).
    #[inline]
    pub fn advance(&mut self, stage: u32, h: f64) {
        let row = &self.rows[stage as usize - 1];
        let c = h / row.den;
        if (stage as usize) < self.k.len() {
            for (i, (o, xi)) in self.stage_x.iter_mut().zip(&self.x).enumerate() {
                *o = xi + c * row.sum(&self.k, i);
            }
        } else {
            for (i, xi) in self.x.iter_mut().enumerate() {
                *xi += c * row.sum(&self.k, i);
            }
            self.stage_x.copy_from_slice(&self.x);
        }
    }
}

/// One step of `ẋ = f(x)` for a single system (used by model tests and examples).
pub fn step(method: Method, x: &mut [f64], h: f64, mut f: impl FnMut(&[f64], &mut [f64])) {
    let mut ws = Workspace::new(method, x);
    for stage in 1..=method.stages() {
        f(&ws.stage_x.clone(), &mut ws.k[stage as usize - 1]);
        ws.advance(stage, h);
    }
    x.copy_from_slice(&ws.x);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One accepted step of an adaptive method on `f` from `x0`, then the continuous
    /// extension at `theta`.
    fn dense_at(
        method: Method,
        x0: &[f64],
        h: f64,
        theta: f64,
        f: impl Fn(&[f64], &mut [f64]),
    ) -> Vec<f64> {
        let mut ws = Workspace::new(method, x0);
        let stages = method.stages();
        for s in 1..=stages {
            f(&ws.stage_x.clone(), &mut ws.k[s as usize - 1]);
            if s < stages {
                ws.advance(s, h);
            } else {
                ws.propose(h);
            }
        }
        ws.accept();
        ws.interpolate(theta, h);
        let out = ws.stage_x.clone();
        ws.end_rows();
        assert_eq!(ws.stage_x, ws.x);
        out
    }

    /// The pendulum ẋ = (x₂, −sin x₁): the continuous extension between a step's ends has
    /// local error O(h^(p*+1)) — p* = 4 for dopri5's dense output, 3 for bs32's Hermite —
    /// and meets the step's ends.
    #[test]
    fn continuous_extensions_have_their_order_and_meet_the_step_ends() {
        let f = |x: &[f64], dx: &mut [f64]| {
            dx[0] = x[1];
            dx[1] = -x[0].sin();
        };
        let x0 = [1.1, 0.3];
        let exact = |t: f64| {
            let mut x = x0.to_vec();
            let n = 20_000;
            for _ in 0..n {
                step(Method::Rk4, &mut x, t / f64::from(n), f);
            }
            x
        };
        for (method, order) in [(Method::Dopri5, 4.0), (Method::Bs32, 3.0)] {
            let theta = 0.37;
            let err = |h: f64| {
                let got = dense_at(method, &x0, h, theta, f);
                let want = exact(theta * h);
                ((got[0] - want[0]).powi(2) + (got[1] - want[1]).powi(2)).sqrt()
            };
            let slope = (err(0.4) / err(0.2)).log2();
            assert!(
                (slope - (order + 1.0)).abs() < 0.5,
                "{}: local slope {slope}, expected {}",
                method.name(),
                order + 1.0
            );
            let at0 = dense_at(method, &x0, 0.3, 0.0, f);
            assert_eq!(at0, x0.to_vec(), "{}", method.name());
            let mut end = x0.to_vec();
            step(method, &mut end, 0.3, f);
            let at1 = dense_at(method, &x0, 0.3, 1.0, f);
            for (a, b) in at1.iter().zip(&end) {
                assert!((a - b).abs() < 1e-15, "{}: {a} vs {b}", method.name());
            }
        }
    }

    /// Nominals scale atol state by state: all 1 is the norm without nominals bit for bit,
    /// all 4 is atol·4 (a power of two: exact), and one state's nominal changes only its term.
    #[test]
    fn nominals_scale_the_absolute_tolerance_of_each_state() {
        let mut ws = Workspace::new(Method::Dopri5, &[0.5, -2.0]);
        for (s, k) in ws.k.iter_mut().enumerate() {
            k[0] = 0.1 * (s as f64 + 1.0);
            k[1] = -0.37 / (s as f64 + 1.0);
        }
        ws.propose(0.1);
        let (rtol, atol) = (1e-6, 1e-6);
        let plain = ws.error_part(0.1, rtol, atol);
        assert!(plain > 0.0);
        ws.set_nominals(Some(vec![1.0, 1.0]));
        assert_eq!(ws.error_part(0.1, rtol, atol).to_bits(), plain.to_bits());
        ws.set_nominals(Some(vec![4.0, 4.0]));
        let four = ws.error_part(0.1, rtol, atol);
        ws.set_nominals(None);
        assert_eq!(
            four.to_bits(),
            ws.error_part(0.1, rtol, 4.0 * atol).to_bits()
        );
        assert!(four < plain);
        // A larger nominal of state 0 alone: smaller than plain, larger than both at 4.
        ws.set_nominals(Some(vec![4.0, 1.0]));
        let one = ws.error_part(0.1, rtol, atol);
        assert!(one < plain && one > four, "{four} < {one} < {plain}");
        // A vector of the wrong length is not taken.
        ws.set_nominals(Some(vec![4.0]));
        assert_eq!(ws.error_part(0.1, rtol, atol).to_bits(), plain.to_bits());
    }

    /// ẋ = A x with A = [0 1; -2 -0.3]: the global error of each method shrinks as h^p.
    #[test]
    fn each_method_has_its_order_on_a_linear_system() {
        let f = |x: &[f64], dx: &mut [f64]| {
            dx[0] = x[1];
            dx[1] = -2.0 * x[0] - 0.3 * x[1];
        };
        let t = 2.0;
        let mut reference = vec![1.0, 0.0];
        for _ in 0..20_000 {
            step(Method::Rk4, &mut reference, 1e-4, f);
        }
        for method in Method::ALL {
            let err = |h: f64| {
                let mut x = vec![1.0, 0.0];
                for _ in 0..(t / h).round() as usize {
                    step(method, &mut x, h, f);
                }
                ((x[0] - reference[0]).powi(2) + (x[1] - reference[1]).powi(2)).sqrt()
            };
            let order = (err(0.02) / err(0.01)).log2();
            let p = f64::from(method.order());
            assert!(
                (order - p).abs() < 0.2,
                "{method:?}: observed order {order}"
            );
        }
    }

    #[test]
    fn exponential_decay_matches_the_taylor_polynomial_of_the_order() {
        // For ẋ = λx one step of an s-stage method of order p = s ≤ 4 multiplies by
        // 1 + z + … + z^p/p!, z = λh.
        let (lambda, h) = (-0.7, 0.1);
        let z: f64 = lambda * h;
        for method in Method::ALL {
            let mut x = vec![1.0];
            step(method, &mut x, h, |s, d| d[0] = lambda * s[0]);
            let (mut expected, mut term) = (1.0, 1.0);
            for n in 1..=method.order() {
                term *= z / f64::from(n);
                expected += term;
            }
            assert!((x[0] - expected).abs() < 1e-15, "{method:?}");
        }
    }

    /// The order conditions of `weights` on `t` up to `order` (Butcher's trees up to 4
    /// vertices), and for every order up to `order` the stability-function coefficient
    /// `wᵀ A^(k-1) 1 = 1/k!`.
    fn meets_order_conditions(t: &Tableau, weights: &Weights, order: u32) {
        let s = t.stages() as usize;
        let a = |i: usize, j: usize| {
            if i == 0 || j >= i {
                0.0
            } else {
                t.a[i - 1].coefficient(j)
            }
        };
        let c: Vec<f64> = (1..=s as u32).map(|i| t.offset(i)).collect();
        let b = |j: usize| weights.coefficient(j);
        let ac = |i: usize| (0..s).map(|j| a(i, j) * c[j]).sum::<f64>();
        let ac2 = |i: usize| (0..s).map(|j| a(i, j) * c[j] * c[j]).sum::<f64>();
        let aac = |i: usize| (0..s).map(|j| a(i, j) * ac(j)).sum::<f64>();
        let sum = |g: &dyn Fn(usize) -> f64| (0..s).map(|j| b(j) * g(j)).sum::<f64>();
        let conditions: [(u32, f64, f64); 8] = [
            (1, sum(&|_| 1.0), 1.0),
            (2, sum(&|j| c[j]), 1.0 / 2.0),
            (3, sum(&|j| c[j] * c[j]), 1.0 / 3.0),
            (3, sum(&ac), 1.0 / 6.0),
            (4, sum(&|j| c[j].powi(3)), 1.0 / 4.0),
            (4, sum(&|j| c[j] * ac(j)), 1.0 / 8.0),
            (4, sum(&ac2), 1.0 / 12.0),
            (4, sum(&aac), 1.0 / 24.0),
        ];
        for (p, got, want) in conditions {
            if p <= order {
                assert!((got - want).abs() < 1e-14, "{}: {got} vs {want}", t.name);
            }
        }
        let mut v = vec![1.0; s];
        let mut factorial = 1.0;
        for k in 1..=order {
            factorial *= f64::from(k);
            let got: f64 = (0..s).map(|j| b(j) * v[j]).sum();
            assert!(
                (got - 1.0 / factorial).abs() < 1e-14,
                "{}: order {k}",
                t.name
            );
            v = (0..s)
                .map(|i| (0..s).map(|j| a(i, j) * v[j]).sum())
                .collect();
        }
    }

    /// Row sums are the stage offsets, every row has one numerator per earlier stage, and
    /// the order conditions up to each method's order hold to rounding.
    #[test]
    fn tableaux_are_consistent_and_meet_their_order_conditions() {
        let tableaux = Method::ALL.map(Method::tableau);
        for t in tableaux.iter().chain(&EMBEDDED_PAIRS) {
            let s = t.stages() as usize;
            assert_eq!(t.a.len(), s - 1, "{}", t.name);
            assert_eq!(t.b.num.len(), s, "{}", t.name);
            for i in 1..s {
                let row = &t.a[i - 1];
                assert_eq!(row.num.len(), i, "{} row {}", t.name, i + 1);
                let sum: f64 = (0..i).map(|j| row.coefficient(j)).sum();
                assert!(
                    (sum - t.offset(i as u32 + 1)).abs() < 1e-15,
                    "{} row {}",
                    t.name,
                    i + 1
                );
            }
            meets_order_conditions(t, &t.b, t.order);
        }
    }

    /// The pairs: b̂ has its own (lower) order, and first-same-as-last means the last row of
    /// `a` is `b` at `c = 1`, so the last stage is the next step's first.
    #[test]
    fn embedded_pairs_have_their_orders_and_are_first_same_as_last() {
        for t in EMBEDDED_PAIRS {
            let e = t.embedded.expect("a pair");
            assert!(e.order < t.order, "{}", t.name);
            assert_eq!(e.b_hat.num.len(), t.stages() as usize);
            meets_order_conditions(t, &e.b_hat, e.order);
            assert!(e.fsal);
            let last = t.a.last().expect("stages");
            let s = t.stages() as usize;
            assert_eq!(t.offset(s as u32), 1.0, "{}", t.name);
            assert_eq!(t.b.num[s - 1], 0, "{}", t.name);
            for j in 0..s - 1 {
                assert_eq!(last.coefficient(j), t.b.coefficient(j), "{} b[{j}]", t.name);
            }
            let method = Method::from_name(t.name).expect("selectable");
            assert!(method.is_adaptive() && method.tableau() == t, "{}", t.name);
        }
    }

    #[test]
    fn names_round_trip_and_rk4_is_the_default() {
        for method in Method::EVERY {
            assert_eq!(Method::from_name(method.name()), Some(method));
        }
        assert_eq!(Method::default().name(), "rk4");
        assert_eq!(Method::from_name("RK4"), None);
    }

    /// The generic evaluation is the operation order classic RK4 always had: written out
    /// here as it was, compared bit for bit on values where rounding differs by order.
    #[test]
    fn rk4_is_the_classic_operation_order_bit_for_bit() {
        let x0 = [0.1, -3.7, 1e-3, 12345.678];
        let f = |x: &[f64], d: &mut [f64]| {
            for (i, (di, xi)) in d.iter_mut().zip(x).enumerate() {
                *di = (xi * 1.3 + i as f64).sin() / 3.0 - xi * xi * 0.1;
            }
        };
        let h = 0.013;
        let mut classic = x0.to_vec();
        let (mut k1, mut k2, mut k3, mut k4, mut s) =
            ([0.0; 4], [0.0; 4], [0.0; 4], [0.0; 4], [0.0; 4]);
        for _ in 0..50 {
            f(&classic, &mut k1);
            for i in 0..4 {
                s[i] = classic[i] + h / 2.0 * k1[i];
            }
            f(&s, &mut k2);
            for i in 0..4 {
                s[i] = classic[i] + h / 2.0 * k2[i];
            }
            f(&s, &mut k3);
            for i in 0..4 {
                s[i] = classic[i] + h * k3[i];
            }
            f(&s, &mut k4);
            for i in 0..4 {
                classic[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
        let mut x = x0.to_vec();
        for _ in 0..50 {
            step(Method::default(), &mut x, h, f);
        }
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&x), bits(&classic));
    }
}
