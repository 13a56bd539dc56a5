//! Seeded uniform initial states. Each participant gets its own ChaCha8 stream so that adding
//! or reordering one participant never changes another's draw.

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};

/// Stream kind of a plant's `x0`.
pub const STREAM_PLANT: u64 = 1;
/// Stream kind of an exosystem's `w0`.
pub const STREAM_EXOSYSTEM: u64 = 2;
/// Stream kind of an edge's initial state (`eta0`, `zeta0`).
pub const STREAM_EDGE: u64 = 3;
/// Stream kind of a node controller's `xi0`.
pub const STREAM_NODE_CONTROLLER: u64 = 4;
/// Stream kind of a generated graph's `weight = { uniform = … }` (one stream, id 0, drawn in
/// edge order; kind 5 is the graph's structure, `graph::generate::STREAM_GRAPH`).
pub const STREAM_GRAPH_WEIGHT: u64 = 6;

/// `count` draws uniform in `[lo, hi)`: ChaCha8 seeded with `seed`, stream
/// `(kind << 32) | id` (`id` the 1-based node or edge number), each draw
/// `lo + (hi - lo) * (next_u64() >> 11) · 2⁻⁵³`.
pub fn uniform_draws(seed: u64, kind: u64, id: u64, lo: f64, hi: f64, count: usize) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream((kind << 32) | (id & 0xffff_ffff));
    (0..count)
        .map(|_| lo + (hi - lo) * ((rng.next_u64() >> 11) as f64 * 2f64.powi(-53)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_are_in_range_deterministic_and_stream_specific() {
        let a = uniform_draws(2015, STREAM_PLANT, 1, -3.0, 3.0, 1000);
        assert!(a.iter().all(|v| (-3.0..3.0).contains(v)));
        assert_eq!(a, uniform_draws(2015, STREAM_PLANT, 1, -3.0, 3.0, 1000));
        // Shorter requests are prefixes of longer ones.
        assert_eq!(
            a[..2],
            uniform_draws(2015, STREAM_PLANT, 1, -3.0, 3.0, 2)[..]
        );
        assert_ne!(
            a[..2],
            uniform_draws(2015, STREAM_PLANT, 2, -3.0, 3.0, 2)[..]
        );
        assert_ne!(
            a[..2],
            uniform_draws(2015, STREAM_EXOSYSTEM, 1, -3.0, 3.0, 2)[..]
        );
        assert_ne!(
            a[..2],
            uniform_draws(2016, STREAM_PLANT, 1, -3.0, 3.0, 2)[..]
        );
        let mean = a.iter().sum::<f64>() / a.len() as f64;
        assert!(mean.abs() < 0.3, "mean {mean}");
    }
}
