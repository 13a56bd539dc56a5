//! The integrator as a trait: how many stages a step has, where in the step each stage sits,
//! how a stage state and the final update are formed. The stage clock ([`crate::clock`]) and
//! every stage loop take the number of stages and the stage times from here, so "4 stages"
//! is written once, in the tableau ([`crate::rk4::Rk4`], today's one implementation).
//!
//! Written per state component: a participant advancing its own slice of the network's state
//! computes exactly the numbers one integrator over the whole state would.

/// A fixed-step explicit Runge–Kutta method.
pub trait Integrator: Copy + std::fmt::Debug + Send + Sync + 'static {
    /// Stages per step.
    fn stages(&self) -> u32;

    /// Offset `c_s` of stage `stage` (1-based) inside the step, as a fraction of h.
    fn offset(&self, stage: u32) -> f64;

    /// Time of stage `stage` of step `step`: `t = (k + c_s)·h`, never accumulated.
    #[inline]
    fn stage_time(&self, step: u64, stage: u32, h: f64) -> f64 {
        (step as f64 + self.offset(stage)) * h
    }

    /// Writes the state of stage `next` (2..=stages) into `out`, from the committed state
    /// `x` and the derivatives `k[0..next-1]` of the stages before it.
    fn stage_state(&self, x: &[f64], k: &[Vec<f64>], next: u32, h: f64, out: &mut [f64]);

    /// The update of `x` after the last stage, from every stage's derivative.
    fn commit(&self, x: &mut [f64], k: &[Vec<f64>], h: f64);
}

/// Per-participant workspace of an integrator: the committed state, the current stage state
/// and every stage's derivative, allocated once.
#[derive(Clone, Debug)]
pub struct Workspace<I: Integrator> {
    pub x: Vec<f64>,
    pub stage_x: Vec<f64>,
    /// `k[s-1]` holds the derivative `K_s` of stage `s`.
    pub k: Vec<Vec<f64>>,
    integrator: I,
}

impl<I: Integrator> Workspace<I> {
    pub fn new(integrator: I, x0: &[f64]) -> Self {
        let n = x0.len();
        Self {
            x: x0.to_vec(),
            stage_x: x0.to_vec(),
            k: (0..integrator.stages()).map(|_| vec![0.0; n]).collect(),
            integrator,
        }
    }

    /// After `K_s` is in `k[s-1]`: form the state of stage `s+1`, or commit after the last
    /// stage (the stage state then holds the new committed state, i.e. stage 1 of the next
    /// step).
    #[inline]
    pub fn advance(&mut self, stage: u32, h: f64) {
        if stage < self.integrator.stages() {
            self.integrator
                .stage_state(&self.x, &self.k, stage + 1, h, &mut self.stage_x);
        } else {
            self.integrator.commit(&mut self.x, &self.k, h);
            self.stage_x.copy_from_slice(&self.x);
        }
    }
}
