//! Envelope (variable-band) LDLᵀ for the SQP's Newton KKT systems.
//!
//! In the SQP's banded elimination order the KKT matrix is block-banded in
//! the node index, and the factor L of a symmetric matrix has no entries
//! left of the matrix's own envelope (row i's first nonzero column), so L
//! is stored densely inside that envelope, one contiguous slice per row.
//! Each entry of L is then one dense dot product of two contiguous slices
//! (no elimination tree, no index lists, no scattering), and the matrix is
//! assembled straight into that storage from its entries: no sorted sparse
//! pattern is built. Inside the band of these systems the factor is nearly
//! dense anyway (the node's 10 × 10 curvature block and the cost's
//! couplings of nodes k..k+2 fill it), so the dense envelope computes
//! little that a sparse factorisation would skip.
//!
//! The pivots are handled as Clarabel's QDLDL does with given signs (the
//! quasi-definite KKT matrix: + for the variables, − for the multipliers):
//! a pivot whose signed value falls below `REG_EPS` is replaced by
//! `REG_DELTA` with its sign, so no pivot is zero. A non-finite pivot fails
//! the factorisation (QDLDL carries it into a non-finite solution, which
//! the SQP rejects: the same outcome, no Newton step).

/// Dynamic regularisation of the pivots: QDLDL's defaults.
const REG_EPS: f64 = 1e-12;
const REG_DELTA: f64 = 1e-7;

/// An LDLᵀ factorisation of P A Pᵀ stored inside A's (permuted) envelope.
#[derive(Debug, Clone, Default)]
pub(crate) struct Envelope {
    /// perm[i]: the original index eliminated i-th.
    perm: Vec<usize>,
    /// iperm[perm[i]] = i.
    iperm: Vec<usize>,
    /// first[i]: the first column of row i (permuted) inside the envelope.
    first: Vec<usize>,
    /// Row i of L (columns first[i]..i) is l[start[i]..start[i + 1]].
    start: Vec<usize>,
    l: Vec<f64>,
    /// The pivots D and their inverses.
    d: Vec<f64>,
    dinv: Vec<f64>,
    /// Work vector of the solves (permuted).
    work: Vec<f64>,
}

/// Why there is no factorisation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Failure {
    /// The envelope would hold more than the allowed entries (checked
    /// before anything is factored).
    Wide,
    /// A non-finite pivot.
    Pivot,
    /// A pivot of a definite factorisation ([`Envelope::eliminate_definite`])
    /// not above its threshold (or not finite).
    NotDefinite,
}

impl Envelope {
    /// Factor the symmetric matrix whose upper-triangle (or any one
    /// triangle's) entries are `entries` (row, column, value; duplicates
    /// summed), of dimension `perm.len()`, eliminated in the order `perm`,
    /// with the pivot signs `signs` (by original index: true for +), when
    /// its envelope holds at most `max_stored` entries. Reuses `self`'s
    /// storage.
    pub(crate) fn factor<I>(
        &mut self,
        perm: &[usize],
        signs: impl Fn(usize) -> bool,
        entries: I,
        max_stored: usize,
    ) -> Result<(), Failure>
    where
        I: Iterator<Item = (usize, usize, f64)> + Clone,
    {
        self.order(perm);
        let stored = self.envelope(entries.clone());
        if stored > max_stored {
            return Err(Failure::Wide);
        }
        self.assemble(entries, stored);
        self.eliminate(signs)
    }

    /// The elimination order and its inverse.
    fn order(&mut self, perm: &[usize]) {
        self.perm.clear();
        self.perm.extend_from_slice(perm);
        self.iperm.clear();
        self.iperm.resize(perm.len(), 0);
        for (i, &p) in perm.iter().enumerate() {
            self.iperm[p] = i;
        }
    }

    /// The envelope of the entries in the elimination order: each row's
    /// first column (`first`) and its storage offsets (`start`); returns the
    /// number of stored (strictly lower) entries.
    fn envelope(&mut self, entries: impl Iterator<Item = (usize, usize, f64)>) -> usize {
        let dim = self.perm.len();
        self.first.clear();
        self.first.extend(0..dim);
        for (r, c, _) in entries {
            let (a, b) = (self.iperm[r], self.iperm[c]);
            let (row, col) = if a > b { (a, b) } else { (b, a) };
            if col < self.first[row] {
                self.first[row] = col;
            }
        }
        self.start.clear();
        self.start.reserve(dim + 1);
        let mut acc = 0usize;
        self.start.push(0);
        for (i, &f) in self.first.iter().enumerate() {
            acc += i - f;
            self.start.push(acc);
        }
        acc
    }

    /// Assemble A into the envelope: the strictly lower part into `l`
    /// (`stored` entries), the diagonal into `d`.
    fn assemble(&mut self, entries: impl Iterator<Item = (usize, usize, f64)>, stored: usize) {
        self.l.clear();
        self.l.resize(stored, 0.0);
        self.d.clear();
        self.d.resize(self.perm.len(), 0.0);
        for (r, c, v) in entries {
            let (a, b) = (self.iperm[r], self.iperm[c]);
            if a == b {
                self.d[a] += v;
            } else {
                let (row, col) = if a > b { (a, b) } else { (b, a) };
                self.l[self.start[row] + (col - self.first[row])] += v;
            }
        }
    }

    /// The row-by-row LDLᵀ elimination in place, with the pivots
    /// regularised to their signs.
    fn eliminate(&mut self, signs: impl Fn(usize) -> bool) -> Result<(), Failure> {
        let perm = std::mem::take(&mut self.perm);
        let out = self.eliminate_with(|i, _, mut di| {
            let positive = signs(perm[i]);
            let signed = if positive { di } else { -di };
            if signed < REG_EPS {
                di = if positive { REG_DELTA } else { -REG_DELTA };
            }
            if di == 0.0 || !di.is_finite() {
                return Err(Failure::Pivot);
            }
            Ok(di)
        });
        self.perm = perm;
        out
    }

    /// Start the factorisation of a symmetric matrix in its natural order
    /// (no permutation) whose row i holds its first nonzero at column
    /// `first[i]` (≤ i): all entries zero, to be filled with
    /// [`Envelope::add`] and factored by [`Envelope::eliminate_definite`].
    /// Returns the number of stored (strictly lower) entries. Reuses
    /// `self`'s storage.
    pub(crate) fn reset_natural(&mut self, first: &[usize]) -> usize {
        let dim = first.len();
        self.perm.clear();
        self.perm.extend(0..dim);
        self.iperm.clear();
        self.iperm.extend(0..dim);
        self.first.clear();
        self.first.extend_from_slice(first);
        self.start.clear();
        self.start.reserve(dim + 1);
        let mut acc = 0usize;
        self.start.push(0);
        for (i, &f) in first.iter().enumerate() {
            debug_assert!(f <= i);
            acc += i - f;
            self.start.push(acc);
        }
        self.l.clear();
        self.l.resize(acc, 0.0);
        self.d.clear();
        self.d.resize(dim, 0.0);
        acc
    }

    /// Add v to entry (i, j), j ≤ i, inside the envelope of
    /// [`Envelope::reset_natural`] (before the elimination).
    #[inline]
    pub(crate) fn add(&mut self, i: usize, j: usize, v: f64) {
        debug_assert!(j <= i && j >= self.first[i]);
        if i == j {
            self.d[i] += v;
        } else {
            self.l[self.start[i] + (j - self.first[i])] += v;
        }
    }

    /// Entries (i, j..j + len) of the strictly lower part (j + len ≤ i)
    /// inside the envelope of [`Envelope::reset_natural`], to add to
    /// before the elimination.
    #[inline]
    pub(crate) fn row_mut(&mut self, i: usize, j: usize, len: usize) -> &mut [f64] {
        debug_assert!(j >= self.first[i] && j + len <= i);
        let at = self.start[i] + (j - self.first[i]);
        &mut self.l[at..at + len]
    }

    /// The LDLᵀ elimination of a matrix that should be positive definite:
    /// fails ([`Failure::NotDefinite`]) on a pivot not above `min_ratio`
    /// times its row's diagonal entry (or not finite), where
    /// [`Envelope::factor`]'s quasi-definite pivots would be regularised.
    pub(crate) fn eliminate_definite(&mut self, min_ratio: f64) -> Result<(), Failure> {
        self.eliminate_with(|_, aii, di| {
            if di > min_ratio * aii && di.is_finite() {
                Ok(di)
            } else {
                Err(Failure::NotDefinite)
            }
        })
    }

    /// The row-by-row LDLᵀ elimination in place; `pivot(i, aᵢᵢ, dᵢ)` takes
    /// row i's diagonal entry and computed pivot and returns the pivot to
    /// keep (or the failure).
    fn eliminate_with(
        &mut self,
        pivot: impl Fn(usize, f64, f64) -> Result<f64, Failure>,
    ) -> Result<(), Failure> {
        let dim = self.d.len();
        self.dinv.clear();
        self.dinv.resize(dim, 0.0);
        for i in 0..dim {
            let f = self.first[i];
            let (done, rest) = self.l.split_at_mut(self.start[i]);
            let row = &mut rest[..i - f];
            // y = L(f..i, f..i)⁻¹ a: row i of L before its scaling by D⁻¹;
            // entry j takes the dot product of the rows i and j over the
            // columns both hold before j.
            for (j, (&fj, w)) in self.first[f..i]
                .iter()
                .zip(self.start[f..=i].windows(2))
                .enumerate()
            {
                let lj = &done[w[0]..w[1]];
                let (head, tail) = row.split_at_mut(j);
                tail[0] -= if fj >= f {
                    dot(&head[fj - f..], lj)
                } else {
                    dot(head, &lj[f - fj..])
                };
            }
            let aii = self.d[i];
            let mut di = aii;
            for (y, &dinv) in row.iter_mut().zip(&self.dinv[f..i]) {
                let lij = *y * dinv;
                di -= *y * lij;
                *y = lij;
            }
            let di = pivot(i, aii, di)?;
            self.d[i] = di;
            self.dinv[i] = 1.0 / di;
        }
        Ok(())
    }

    /// Solve A x = b in place (b in the original order).
    pub(crate) fn solve(&mut self, b: &mut [f64]) {
        let dim = self.perm.len();
        let w = &mut self.work;
        w.clear();
        w.extend(self.perm.iter().map(|&p| b[p]));
        // L z = P b.
        for i in 0..dim {
            let f = self.first[i];
            let row = &self.l[self.start[i]..self.start[i + 1]];
            let (head, tail) = w.split_at_mut(i);
            tail[0] -= dot(row, &head[f..]);
        }
        // D.
        for (wi, di) in w.iter_mut().zip(&self.dinv) {
            *wi *= di;
        }
        // Lᵀ x = z, row by row from the last (axpy into the earlier entries).
        for i in (0..dim).rev() {
            let f = self.first[i];
            let row = &self.l[self.start[i]..self.start[i + 1]];
            let (head, tail) = w.split_at_mut(i);
            let xi = tail[0];
            if xi != 0.0 {
                for (h, &lij) in head[f..].iter_mut().zip(row) {
                    *h -= lij * xi;
                }
            }
        }
        for (&p, &wi) in self.perm.iter().zip(w.iter()) {
            b[p] = wi;
        }
    }

    /// Number of positive pivots (the inertia's positive part).
    #[cfg(test)]
    pub(crate) fn positive_pivots(&self) -> usize {
        self.d.iter().filter(|d| **d > 0.0).count()
    }

    /// Entries of L stored.
    #[cfg(test)]
    pub(crate) fn stored(&self) -> usize {
        self.l.len()
    }
}

/// Σ aᵢbᵢ (a and b of the same length) in four partial sums (a fixed
/// order: deterministic).
#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    debug_assert_eq!(a.len(), b.len());
    let ca = a.chunks_exact(4);
    let cb = b.chunks_exact(4);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    let mut s = [0.0f64; 4];
    for (x, y) in ca.zip(cb) {
        s[0] += x[0] * y[0];
        s[1] += x[1] * y[1];
        s[2] += x[2] * y[2];
        s[3] += x[3] * y[3];
    }
    let mut t = (s[0] + s[2]) + (s[1] + s[3]);
    for (x, y) in ra.iter().zip(rb) {
        t += x * y;
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small deterministic generator (xorshift), no dependency.
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        }
        fn below(&mut self, n: usize) -> usize {
            ((self.next() + 1.0) * 0.5 * n as f64) as usize % n
        }
    }

    /// Dense LU with partial pivoting: x = A⁻¹ b.
    fn dense_solve(a: &[Vec<f64>], b: &[f64]) -> Vec<f64> {
        let n = b.len();
        let mut m: Vec<Vec<f64>> = a.to_vec();
        let mut x = b.to_vec();
        for k in 0..n {
            let p = (k..n)
                .max_by(|&i, &j| m[i][k].abs().total_cmp(&m[j][k].abs()))
                .unwrap();
            m.swap(k, p);
            x.swap(k, p);
            let (top, below) = m.split_at_mut(k + 1);
            let pivot = &top[k];
            for (i, row) in below.iter_mut().enumerate() {
                let f = row[k] / pivot[k];
                for (rj, pj) in row[k..].iter_mut().zip(&pivot[k..]) {
                    *rj -= f * pj;
                }
                x[k + 1 + i] -= f * x[k];
            }
        }
        for k in (0..n).rev() {
            let s: f64 = (k + 1..n).map(|j| m[k][j] * x[j]).sum();
            x[k] = (x[k] - s) / m[k][k];
        }
        x
    }

    /// A random quasi-definite block-banded system shaped like the SQP's:
    /// `blocks` nodes of `nv` variables (dense SPD node blocks, diagonal
    /// couplings to the next two nodes) and `nr` rows per node touching
    /// that node's variables (nr < nv), −δ on the rows' diagonal. Returns
    /// the dense matrix, its upper-triangle entries and the banded order.
    #[allow(clippy::type_complexity)]
    fn random_system(
        rng: &mut Rng,
        blocks: usize,
        nv: usize,
        nr: usize,
        delta: f64,
    ) -> (Vec<Vec<f64>>, Vec<(usize, usize, f64)>, Vec<usize>, usize) {
        let n = blocks * nv;
        let m = blocks * nr;
        let dim = n + m;
        let mut a = vec![vec![0.0; dim]; dim];
        let add = |a: &mut Vec<Vec<f64>>, r: usize, c: usize, v: f64| {
            a[r][c] += v;
            if r != c {
                a[c][r] += v;
            }
        };
        for k in 0..blocks {
            // B Bᵀ + I: a dense SPD block.
            let b: Vec<f64> = (0..nv * nv).map(|_| rng.next()).collect();
            for i in 0..nv {
                for j in i..nv {
                    let mut s: f64 = (0..nv).map(|t| b[i * nv + t] * b[j * nv + t]).sum();
                    if i == j {
                        s += 1.0 + 4.0 * nv as f64;
                    }
                    add(&mut a, k * nv + i, k * nv + j, s);
                }
            }
            for step in 1..=2 {
                if k + step < blocks {
                    for j in 0..nv {
                        add(&mut a, k * nv + j, (k + step) * nv + j, rng.next());
                    }
                }
            }
            for r in 0..nr {
                let row = n + k * nr + r;
                // Some entries left out, and a strong one on variable r so
                // the rows stay independent (J full row rank).
                for j in 0..nv {
                    if j == r {
                        add(&mut a, k * nv + j, row, 4.0 + rng.next());
                    } else if rng.next() > -0.5 {
                        add(&mut a, k * nv + j, row, rng.next());
                    }
                }
                add(&mut a, row, row, -delta);
            }
        }
        let mut entries = Vec::new();
        for (r, ar) in a.iter().enumerate() {
            for (c, &v) in ar.iter().enumerate().skip(r) {
                if v != 0.0 || r == c {
                    entries.push((r, c, v));
                }
            }
        }
        // The SQP's banded order: each row after the last variable it touches.
        let mut perm = Vec::new();
        for k in 0..blocks {
            perm.extend(k * nv..(k + 1) * nv);
            perm.extend(n + k * nr..n + (k + 1) * nr);
        }
        (a, entries, perm, n)
    }

    #[test]
    fn envelope_ldlt_matches_a_dense_solve_on_random_quasi_definite_banded_systems() {
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        for trial in 0..40 {
            let blocks = 1 + rng.below(12);
            let nv = 1 + rng.below(10);
            let nr = rng.below(nv.min(7));
            let delta = if trial % 2 == 0 { 1e-9 } else { 1e-3 };
            let (a, entries, perm, n) = random_system(&mut rng, blocks, nv, nr, delta);
            let dim = a.len();
            let mut f = Envelope::default();
            f.factor(&perm, |i| i < n, entries.iter().copied(), usize::MAX)
                .expect("quasi-definite");
            assert_eq!(f.positive_pivots(), n, "inertia, trial {trial}");
            let b: Vec<f64> = (0..dim).map(|_| rng.next()).collect();
            let want = dense_solve(&a, &b);
            let mut got = b.clone();
            f.solve(&mut got);
            let scale = want.iter().fold(1.0f64, |s, v| s.max(v.abs()));
            for (g, w) in got.iter().zip(&want) {
                assert!(
                    (g - w).abs() <= 1e-8 * scale,
                    "trial {trial} (dim {dim}): {g} vs {w}"
                );
            }
            // The residual itself, relative to ‖A‖‖x‖.
            let norm_a = a.iter().flatten().fold(0.0f64, |s, v| s.max(v.abs()));
            for (ar, bi) in a.iter().zip(&b) {
                let r: f64 = ar.iter().zip(&got).map(|(x, y)| x * y).sum::<f64>() - bi;
                assert!(
                    r.abs() <= 1e-10 * norm_a * scale * dim as f64,
                    "residual {r}"
                );
            }
        }
    }

    #[test]
    fn the_envelope_follows_the_order_and_reuse_gives_identical_factors() {
        let mut rng = Rng(7);
        let (a, entries, perm, n) = random_system(&mut rng, 6, 4, 2, 1e-9);
        let dim = a.len();
        // Nothing is stored left of the envelope: its size is what
        // envelope_size predicts, and far below the dense triangle.
        let mut f = Envelope::default();
        f.factor(&perm, |i| i < n, entries.iter().copied(), usize::MAX)
            .unwrap();
        let size = f.stored();
        assert!(size < dim * (dim - 1) / 4, "{size} of {dim}");
        assert_eq!(
            f.factor(&perm, |i| i < n, entries.iter().copied(), size - 1),
            Err(Failure::Wide)
        );
        // Refactoring another matrix into the same storage and then this one
        // again gives bit-identical solutions (deterministic, no stale state).
        let b: Vec<f64> = (0..dim).map(|i| (i as f64).sin()).collect();
        let mut x1 = b.clone();
        f.solve(&mut x1);
        let (_, other, perm2, n2) = random_system(&mut rng, 3, 5, 1, 1e-3);
        f.factor(&perm2, |i| i < n2, other.iter().copied(), usize::MAX)
            .unwrap();
        f.factor(&perm, |i| i < n, entries.iter().copied(), usize::MAX)
            .unwrap();
        let mut x2 = b.clone();
        f.solve(&mut x2);
        assert_eq!(x1, x2);
    }

    #[test]
    fn a_wrong_signed_pivot_is_regularised_and_a_nan_fails() {
        // [1 0; 0 +1] declared (+, −): the second pivot has the wrong sign
        // and becomes −1e-7, as QDLDL does.
        let mut f = Envelope::default();
        f.factor(
            &[0, 1],
            |i| i == 0,
            [(0, 0, 1.0), (1, 1, 1.0)].into_iter(),
            usize::MAX,
        )
        .unwrap();
        assert_eq!(f.positive_pivots(), 1);
        let mut x = vec![1.0, 1.0];
        f.solve(&mut x);
        assert_eq!(x[0], 1.0);
        assert!((x[1] + 1e7).abs() < 1e-3);
        let err = f.factor(
            &[0, 1],
            |i| i == 0,
            [(0, 0, f64::NAN), (1, 1, -1.0)].into_iter(),
            usize::MAX,
        );
        assert_eq!(err, Err(Failure::Pivot));
    }
}
