//! λ2 of a large graph without any N×N matrix: Lanczos iteration with full
//! reorthogonalisation (Golub & Van Loan, *Matrix Computations*, 4th ed., §10.1–10.3) on the
//! pseudo-inverse `L⁺` restricted to `1⊥`, whose largest eigenvalue is `1/λ2` (the
//! shift-invert idea of Ericsson & Ruhe 1980 with shift 0 on the complement of ker L).
//!
//! `L⁺ b` for `b ⊥ 1` is applied by solving the *grounded* Laplacian system (L with the row
//! and column of one node removed: symmetric positive definite on a connected graph) and
//! removing the mean of the solution. That system is factorised once by an envelope
//! (variable-band) Cholesky after a reverse Cuthill–McKee ordering (George & Liu, *Computer
//! Solution of Large Sparse Positive Definite Systems*, 1981, ch. 4), whose size and work are
//! known before anything is allocated, so a graph that would not fit is refused up front
//! ([`GraphError::TooWideForSparse`]).
//!
//! No kept Rust crate offers a sparse symmetric eigen-solver with shift-invert (nalgebra's
//! `SymmetricEigen` is dense; `sprs` and `nalgebra-sparse` have no eigen-solver; `faer` has
//! sparse factorisations but no sparse eigenvalues), hence this small module. Memory is
//! O(N + E + envelope + K·N) with K ≤ [`MAX_LANCZOS`] Lanczos vectors.

use super::{Graph, GraphError};
use nalgebra::{DMatrix, SymmetricEigen};

/// Largest envelope (entries of the Cholesky factor) the sparse λ2 accepts: 256 MB.
pub const MAX_ENVELOPE: usize = 32 * 1024 * 1024;
/// Largest factorisation work (Σ row width², about the multiply-adds) accepted: a few seconds.
pub const MAX_WORK: u128 = 8_000_000_000;
/// Most Lanczos vectors kept (each N numbers).
pub const MAX_LANCZOS: usize = 160;

/// Compressed neighbour lists (`ptr[i]..ptr[i+1]` indexes `nbr`/`w`).
struct Adjacency {
    ptr: Vec<usize>,
    nbr: Vec<usize>,
    w: Vec<f64>,
}

impl Adjacency {
    fn new(g: &Graph) -> Self {
        let mut deg = vec![0usize; g.n + 1];
        for e in &g.edges {
            deg[e.i + 1] += 1;
            deg[e.j + 1] += 1;
        }
        for k in 0..g.n {
            deg[k + 1] += deg[k];
        }
        let ptr = deg;
        let mut fill = ptr.clone();
        let mut nbr = vec![0; 2 * g.edges.len()];
        let mut w = vec![0.0; 2 * g.edges.len()];
        for e in &g.edges {
            for (a, b) in [(e.i, e.j), (e.j, e.i)] {
                nbr[fill[a]] = b;
                w[fill[a]] = e.weight;
                fill[a] += 1;
            }
        }
        Self { ptr, nbr, w }
    }
    fn of(&self, i: usize) -> std::ops::Range<usize> {
        self.ptr[i]..self.ptr[i + 1]
    }
    fn degree(&self, i: usize) -> usize {
        self.ptr[i + 1] - self.ptr[i]
    }
}

/// Breadth-first levels from `root`: (order visited, eccentricity).
fn bfs(adj: &Adjacency, root: usize, level: &mut [usize]) -> (Vec<usize>, usize) {
    level.fill(usize::MAX);
    level[root] = 0;
    let mut order = vec![root];
    let mut head = 0;
    while head < order.len() {
        let v = order[head];
        head += 1;
        for k in adj.of(v) {
            let u = adj.nbr[k];
            if level[u] == usize::MAX {
                level[u] = level[v] + 1;
                order.push(u);
            }
        }
    }
    let ecc = level[*order.last().unwrap_or(&root)];
    (order, ecc)
}

/// Reverse Cuthill–McKee order of a connected graph (`order[p]` = node at position p),
/// started from a pseudo-peripheral node (George & Liu §4.4).
fn rcm(adj: &Adjacency, n: usize) -> Vec<usize> {
    let mut level = vec![0usize; n];
    let mut root = (0..n).min_by_key(|&i| (adj.degree(i), i)).unwrap_or(0);
    let (mut order, mut ecc) = bfs(adj, root, &mut level);
    for _ in 0..8 {
        let last = level[*order.last().unwrap_or(&root)];
        let cand = order
            .iter()
            .copied()
            .filter(|&v| level[v] == last)
            .min_by_key(|&v| (adj.degree(v), v))
            .unwrap_or(root);
        let (o, e) = bfs(adj, cand, &mut level);
        if e <= ecc {
            break;
        }
        (root, order, ecc) = (cand, o, e);
    }
    let _ = order;
    // Cuthill–McKee: BFS visiting unvisited neighbours by ascending degree.
    let mut seen = vec![false; n];
    let mut cm = Vec::with_capacity(n);
    seen[root] = true;
    cm.push(root);
    let mut head = 0;
    let mut next: Vec<usize> = Vec::new();
    while head < cm.len() {
        let v = cm[head];
        head += 1;
        next.clear();
        next.extend(adj.of(v).map(|k| adj.nbr[k]).filter(|&u| !seen[u]));
        next.sort_by_key(|&u| (adj.degree(u), u));
        next.dedup();
        for &u in &next {
            seen[u] = true;
            cm.push(u);
        }
    }
    cm.reverse();
    cm
}

/// Envelope Cholesky factor of the grounded Laplacian in RCM order: row p holds
/// columns `first[p]..=p` at `val[start[p]..start[p+1]]`.
struct Envelope {
    first: Vec<usize>,
    start: Vec<usize>,
    val: Vec<f64>,
}

impl Envelope {
    fn row(&self, p: usize) -> &[f64] {
        &self.val[self.start[p]..self.start[p + 1]]
    }

    /// Solves `L Lᵀ x = b` in place.
    fn solve(&self, x: &mut [f64]) {
        let m = self.first.len();
        for p in 0..m {
            let row = self.row(p);
            let f = self.first[p];
            let mut s = x[p];
            for (k, l) in (f..p).zip(row) {
                s -= l * x[k];
            }
            x[p] = s / row[p - f];
        }
        for p in (0..m).rev() {
            let row = self.row(p);
            let f = self.first[p];
            x[p] /= row[p - f];
            let xp = x[p];
            for (k, l) in (f..p).zip(row) {
                x[k] -= l * xp;
            }
        }
    }
}

/// The structure of the factor: RCM order (`order[p]` = node), its inverse `pos`, and the
/// envelope rows (`first`, `start`) of the grounded Laplacian.
struct Symbolic {
    order: Vec<usize>,
    pos: Vec<usize>,
    first: Vec<usize>,
    start: Vec<usize>,
}

/// [`Symbolic`], with the envelope's size and work checked against the limits: O(N + E),
/// nothing N×N.
fn symbolic(
    g: &Graph,
    adj: &Adjacency,
    max_envelope: usize,
    max_work: u128,
) -> Result<Symbolic, GraphError> {
    let n = g.n;
    let order = rcm(adj, n);
    let mut pos = vec![0usize; n];
    for (p, &v) in order.iter().enumerate() {
        pos[v] = p;
    }
    let m = n - 1;
    let mut first: Vec<usize> = (0..m).collect();
    for (p, f) in first.iter_mut().enumerate() {
        for k in adj.of(order[p]) {
            *f = (*f).min(pos[adj.nbr[k]]);
        }
    }
    let mut start = Vec::with_capacity(m + 1);
    start.push(0usize);
    let mut work: u128 = 0;
    for (p, &f) in first.iter().enumerate() {
        let width = p - f + 1;
        start.push(start[p] + width);
        work += (width as u128) * (width as u128);
    }
    let size = start[m];
    if size > max_envelope || work > max_work {
        return Err(GraphError::TooWideForSparse {
            envelope: size,
            work,
        });
    }
    Ok(Symbolic {
        order,
        pos,
        first,
        start,
    })
}

/// Whether [`lambda2`] fits its limits (connected graph, N >= 2), without factorising.
pub(super) fn check_limits(g: &Graph) -> Result<(), GraphError> {
    if g.n <= 2 {
        return Ok(());
    }
    match symbolic(g, &Adjacency::new(g), MAX_ENVELOPE, MAX_WORK) {
        Ok(_) => Ok(()),
        // Too wide to factorise: accepted if the unshifted Lanczos converges (run it).
        Err(e) => direct(g).map(|_| ()).ok_or(e),
    }
}

/// The factorised `L⁺` operator on `1⊥`.
struct PinvOperator {
    /// `order[p]` = node at position p; the node at position N-1 is grounded.
    order: Vec<usize>,
    chol: Envelope,
}

impl PinvOperator {
    fn new(g: &Graph, max_envelope: usize, max_work: u128) -> Result<Self, GraphError> {
        let adj = Adjacency::new(g);
        let Symbolic {
            order,
            pos,
            first,
            start,
        } = symbolic(g, &adj, max_envelope, max_work)?;
        let m = g.n - 1;
        let size = start[m];
        let mut val = vec![0.0; size];
        for p in 0..m {
            let v = order[p];
            let mut diag = 0.0;
            for k in adj.of(v) {
                diag += adj.w[k];
                let q = pos[adj.nbr[k]];
                if q < p {
                    val[start[p] + q - first[p]] -= adj.w[k];
                }
            }
            val[start[p] + p - first[p]] = diag;
        }
        // Row-oriented (bordering) Cholesky inside the envelope.
        for p in 0..m {
            let fp = first[p];
            let (before, rest) = val.split_at_mut(start[p]);
            let row = &mut rest[..p - fp + 1];
            for j in fp..p {
                let fj = first[j];
                let rj = &before[start[j]..start[j] + j - fj + 1];
                let lo = fp.max(fj);
                let mut s = row[j - fp];
                for k in lo..j {
                    s -= row[k - fp] * rj[k - fj];
                }
                row[j - fp] = s / rj[j - fj];
            }
            let mut d = row[p - fp];
            for k in fp..p {
                d -= row[k - fp] * row[k - fp];
            }
            if d.is_nan() || d <= 0.0 {
                // Not positive definite in floating point: cannot happen on a connected graph
                // with positive weights unless they span more than ~1e16.
                return Err(GraphError::NotPositiveDefinite);
            }
            row[p - fp] = d.sqrt();
        }
        Ok(Self {
            order,
            chol: Envelope { first, start, val },
        })
    }

    /// `out = L⁺ b` for `b ⊥ 1` (node indexing); `scratch` has N entries.
    fn apply(&self, b: &[f64], out: &mut [f64], scratch: &mut [f64]) {
        let n = self.order.len();
        for (p, &v) in self.order.iter().enumerate() {
            scratch[p] = b[v];
        }
        self.chol.solve(&mut scratch[..n - 1]);
        scratch[n - 1] = 0.0;
        for (p, &v) in self.order.iter().enumerate() {
            out[v] = scratch[p];
        }
        remove_mean(out);
    }
}

fn remove_mean(x: &mut [f64]) {
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    for v in x {
        *v -= mean;
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

/// A fixed pseudo-random start vector (splitmix64), so that λ2 is reproducible.
fn start_vector(n: usize) -> Vec<f64> {
    let mut s: u64 = 0x9E37_79B9_7F4A_7C15;
    (0..n)
        .map(|_| {
            s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = s;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            (z >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        })
        .collect()
}

/// λ2 of a connected graph with N >= 2 (see the module doc).
pub(super) fn lambda2(g: &Graph) -> Result<f64, GraphError> {
    lambda2_within(g, MAX_ENVELOPE, MAX_WORK)
}

/// [`lambda2`] with explicit limits on the factorisation (for tests).
fn lambda2_within(g: &Graph, max_envelope: usize, max_work: u128) -> Result<f64, GraphError> {
    let n = g.n;
    if n == 2 {
        return Ok(2.0 * g.edges[0].weight);
    }
    match PinvOperator::new(g, max_envelope, max_work) {
        Ok(op) => {
            let mut scratch = vec![0.0; n];
            let (theta, _) = lanczos_max(n, |b, out| op.apply(b, out, &mut scratch), 1e-14);
            Ok(1.0 / theta)
        }
        Err(GraphError::TooWideForSparse { envelope, work }) => {
            direct(g).ok_or(GraphError::TooWideForSparse { envelope, work })
        }
        Err(e) => Err(e),
    }
}

/// λ2 of a graph too wide to factorise (an expander-like graph, whose λ2 is well separated):
/// Lanczos on `c I - L` restricted to `1⊥`, with `c` = twice the largest weighted degree
/// (≥ λ_max by Gershgorin), so its largest eigenvalue is `c - λ2`. `None` unless the Ritz
/// residual falls below `1e-12 c` within [`MAX_LANCZOS`] steps.
fn direct(g: &Graph) -> Option<f64> {
    let n = g.n;
    let adj = Adjacency::new(g);
    let deg: Vec<f64> = (0..n).map(|i| adj.of(i).map(|k| adj.w[k]).sum()).collect();
    let c = 2.0 * deg.iter().copied().fold(0.0, f64::max);
    let (theta, converged) = lanczos_max(
        n,
        |b, out| {
            for i in 0..n {
                let mut lb = deg[i] * b[i];
                for k in adj.of(i) {
                    lb -= adj.w[k] * b[adj.nbr[k]];
                }
                out[i] = c * b[i] - lb;
            }
            remove_mean(out);
        },
        1e-12,
    );
    converged.then_some(c - theta)
}

/// The largest eigenvalue θ of a symmetric operator on `1⊥` by Lanczos with full
/// reorthogonalisation, from a fixed start vector; `true` when the Ritz residual
/// `β_k |s_k|` fell below `tol · θ` (or an invariant subspace was found) within
/// [`MAX_LANCZOS`] steps.
fn lanczos_max(n: usize, mut apply: impl FnMut(&[f64], &mut [f64]), tol: f64) -> (f64, bool) {
    let kmax = MAX_LANCZOS.min(n - 1);
    let mut q: Vec<Vec<f64>> = Vec::with_capacity(kmax);
    let mut v = start_vector(n);
    remove_mean(&mut v);
    let nv = norm(&v);
    v.iter_mut().for_each(|x| *x /= nv);
    let (mut alpha, mut beta) = (Vec::new(), Vec::new());
    let mut w = vec![0.0; n];
    let mut theta: f64 = 0.0;
    let mut history: Vec<f64> = Vec::new();
    for k in 0..kmax {
        apply(&v, &mut w);
        let a = dot(&v, &w);
        for (wi, vi) in w.iter_mut().zip(&v) {
            *wi -= a * vi;
        }
        if let (Some(prev), Some(&b)) = (q.last(), beta.last()) {
            for (wi, pi) in w.iter_mut().zip(prev) {
                *wi -= b * pi;
            }
        }
        q.push(std::mem::take(&mut v));
        // Full reorthogonalisation, twice ("twice is enough", Parlett), and against 1.
        for _ in 0..2 {
            for qi in &q {
                let c = dot(qi, &w);
                for (wi, x) in w.iter_mut().zip(qi) {
                    *wi -= c * x;
                }
            }
            remove_mean(&mut w);
        }
        alpha.push(a);
        let b = norm(&w);
        // Ritz values of the tridiagonal T_k, every fourth step (and at the last).
        if k % 4 != 3 && k + 1 < kmax && b > 1e-14 * theta.max(1e-300) {
            beta.push(b);
            v = w.iter().map(|x| x / b).collect();
            continue;
        }
        let kk = alpha.len();
        let t = DMatrix::from_fn(kk, kk, |r, c| {
            if r == c {
                alpha[r]
            } else if r + 1 == c {
                beta[r]
            } else if c + 1 == r {
                beta[c]
            } else {
                0.0
            }
        });
        let eig = SymmetricEigen::new(t);
        let (imax, &th) = eig
            .eigenvalues
            .iter()
            .enumerate()
            .max_by(|x, y| x.1.total_cmp(y.1))
            .unwrap_or((0, &0.0));
        theta = th;
        let residual = b * eig.eigenvectors[(kk - 1, imax)].abs();
        history.push(theta);
        if residual <= tol * theta || b <= 1e-14 * theta {
            return (theta, true);
        }
        let h = history.len();
        let stalled = h > 3 && (theta - history[h - 4]).abs() <= 1e-15 * theta;
        if stalled {
            return (theta, tol >= 1e-14);
        }
        beta.push(b);
        v = w.iter().map(|x| x / b).collect();
    }
    (theta, false)
}

#[cfg(test)]
mod tests {
    use super::super::{Edge, Graph, GraphError};
    use proptest::prelude::*;

    fn ring(n: usize, w: f64) -> Graph {
        Graph::new(
            n,
            (0..n)
                .map(|i| Edge {
                    i,
                    j: (i + 1) % n,
                    weight: w,
                })
                .collect(),
        )
        .unwrap()
    }

    /// The path 1 – 2 – … – n with unit weights.
    fn path(n: usize) -> Graph {
        Graph::new(
            n,
            (0..n - 1)
                .map(|i| Edge {
                    i,
                    j: i + 1,
                    weight: 1.0,
                })
                .collect(),
        )
        .unwrap()
    }

    fn dense_lambda2(g: &Graph) -> f64 {
        g.laplacian_eigenvalues()[1]
    }

    #[test]
    fn sparse_lambda2_of_rings_and_paths_matches_closed_forms() {
        for n in [3usize, 4, 7, 50, 2001, 5000] {
            let exact = 2.0 * 0.5 * (1.0 - (2.0 * std::f64::consts::PI / n as f64).cos());
            let l2 = super::lambda2(&ring(n, 0.5)).unwrap();
            assert!(
                (l2 - exact).abs() <= 1e-9 * exact,
                "ring {n}: {l2} vs {exact}"
            );
        }
        let n = 600;
        let path = path(n);
        let exact = 2.0 * (1.0 - (std::f64::consts::PI / n as f64).cos());
        let l2 = super::lambda2(&path).unwrap();
        assert!((l2 - exact).abs() <= 1e-9 * exact, "{l2} vs {exact}");
    }

    #[test]
    fn sparse_lambda2_matches_dense_on_the_paper_graph_and_k2() {
        let g1 = Graph::new(
            4,
            vec![
                Edge {
                    i: 1,
                    j: 0,
                    weight: 0.09,
                },
                Edge {
                    i: 2,
                    j: 1,
                    weight: 0.81,
                },
                Edge {
                    i: 3,
                    j: 1,
                    weight: 0.36,
                },
                Edge {
                    i: 3,
                    j: 2,
                    weight: 0.09,
                },
                Edge {
                    i: 3,
                    j: 0,
                    weight: 0.36,
                },
            ],
        )
        .unwrap();
        let (s, d) = (super::lambda2(&g1).unwrap(), dense_lambda2(&g1));
        assert!((s - d).abs() <= 1e-12, "{s} vs {d}");
        let k2 = Graph::new(
            2,
            vec![Edge {
                i: 1,
                j: 0,
                weight: 0.7,
            }],
        )
        .unwrap();
        assert!((super::lambda2(&k2).unwrap() - dense_lambda2(&k2)).abs() <= 1e-15);
    }

    #[test]
    fn a_graph_too_wide_to_factorise_uses_plain_lanczos_or_is_refused() {
        // K_40: the grounded envelope has 39·40/2 = 780 entries; over a limit of 500 it is
        // not factorised, and plain Lanczos on L finds λ2 = 40 at once.
        let n = 40;
        let mut edges = Vec::new();
        for i in 0..n {
            for j in i + 1..n {
                edges.push(Edge { i, j, weight: 1.0 });
            }
        }
        let g = Graph::new(n, edges).unwrap();
        let l2 = super::lambda2_within(&g, 500, u128::MAX).unwrap();
        assert!((l2 - 40.0).abs() <= 1e-9, "{l2}");
        let l2 = super::lambda2_within(&g, 10_000, u128::MAX).unwrap();
        assert!((l2 - 40.0).abs() <= 1e-9, "{l2}");
        // A long path has a tiny, clustered λ2: without the factor Lanczos on L does not
        // converge in MAX_LANCZOS steps, and the graph is refused, naming the envelope.
        let n = 600;
        let path = path(n);
        let err = super::lambda2_within(&path, 10, u128::MAX).unwrap_err();
        assert!(
            matches!(err, GraphError::TooWideForSparse { envelope: 1197, .. }),
            "{err:?}"
        );
        assert!(err.to_string().contains("1197 entries"), "{err}");
    }

    /// A random connected graph: a random tree plus random extra edges, random weights.
    fn random_graph() -> impl Strategy<Value = Graph> {
        (3usize..80).prop_flat_map(|n| {
            (
                Just(n),
                proptest::collection::vec(any::<proptest::sample::Index>(), n - 1),
                proptest::collection::vec((0..n, 0..n, 0.01f64..10.0), 0..3 * n),
                proptest::collection::vec(0.01f64..10.0, n - 1),
            )
                .prop_map(|(n, parents, extra, tw)| {
                    let mut seen = std::collections::HashSet::new();
                    let mut edges = Vec::new();
                    for (k, p) in parents.iter().enumerate() {
                        let (a, b) = (p.index(k + 1), k + 1);
                        seen.insert((a.min(b), a.max(b)));
                        edges.push(Edge {
                            i: b,
                            j: a,
                            weight: tw[k],
                        });
                    }
                    for (a, b, w) in extra {
                        if a != b && seen.insert((a.min(b), a.max(b))) {
                            edges.push(Edge {
                                i: a,
                                j: b,
                                weight: w,
                            });
                        }
                    }
                    Graph::new(n, edges).unwrap()
                })
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(96))]
        #[test]
        fn sparse_lambda2_agrees_with_dense(g in random_graph()) {
            let (s, d) = (super::lambda2(&g).unwrap(), dense_lambda2(&g));
            prop_assert!((s - d).abs() <= 1e-9 * d.max(1.0), "sparse {} vs dense {}", s, d);
            // Without the factor (plain Lanczos on L): equal too, whenever it converges.
            if let Ok(p) = super::lambda2_within(&g, 0, 0) {
                prop_assert!((p - d).abs() <= 1e-9 * d.max(1.0), "plain {} vs dense {}", p, d);
            }
        }
    }
}
