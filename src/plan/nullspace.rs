//! Null-space solves of the SQP's equality-only KKT systems
//!
//! ```text
//! [H Jᵀ] [p]   [a]
//! [J 0 ] [λ] = [b]
//! ```
//!
//! when every equality row touches the variables of one block of
//! consecutive variables (the collocation's rows touch one node each). The
//! blocks come from the sparsity pattern alone: each row's column interval
//! (first to last column it touches), overlapping intervals merged into one
//! block; variables no row touches are blocks of their own with no rows.
//! For block k with rows J_k (m_k × n_k, m_k ≤ n_k) a Householder QR with
//! column pivoting J_kᵀ P_k = [Q₁ Q₂][R_k; 0] gives the block's null-space
//! basis Z_k = Q₂ (n_k − m_k columns, J_k Z_k = 0) and
//!
//! - the particular step p_r,k = Q₁ R_k⁻ᵀ P_kᵀ b_k (J_k p_r,k = b_k),
//! - the reduced system (Zᵀ H Z) y = Zᵀ(a − H p_r), Z = diag(Z_k), of
//!   size Σ(n_k − m_k), factored by [`Envelope`]'s LDLᵀ in block order
//!   (H block-banded makes it block-banded; it is positive definite when
//!   H is on the null space, and a pivot that is not fails it),
//! - p = p_r + Z y and the multipliers λ_k = P_k R_k⁻¹ Q₁ᵀ (a − H p)_k,
//!
//! an exact solve of K (no regularisation) in O(Σ n_k³ + band) operations.
//! [`NullSpace::solve`] also returns the residual of K's equations, from
//! the products it needs anyway plus J and Jᵀ products of the dense blocks.
//!
//! The structure is refused ([`Fallback`], and the caller takes its general
//! LDLᵀ) when a row has no entries, a block has more than [`MAX_BLOCK`]
//! variables or more rows than variables, a block's R_k is (nearly) rank
//! deficient (its smallest pivot below [`MIN_R_RATIO`] of its largest), the
//! reduced system is not numerically positive definite (a pivot not above
//! [`MIN_PIVOT_RATIO`] of its diagonal entry), or H's or the reduced
//! system's band is too wide for the storage bound.

use super::banded::Envelope;
use super::sqp::Rows;

/// Largest block (variables) handled by the dense per-block QR.
pub const MAX_BLOCK: usize = 32;

/// A block's R (column-pivoted, so |R₀₀| ≥ |R₁₁| ≥ …) is accepted when its
/// smallest pivot is at least this fraction of its first: a rough bound
/// cond(R_k) ≲ 1e8 (the diagonal of a pivoted QR estimates the singular
/// values to within a modest factor).
pub const MIN_R_RATIO: f64 = 1e-8;

/// Each pivot of the reduced system's LDLᵀ must exceed this fraction of its
/// row's diagonal entry (else the reduced Hessian is treated as not
/// positive definite).
pub const MIN_PIVOT_RATIO: f64 = 1e-10;

/// H's diagonal blocks and the reduced system's envelope may each hold at
/// most this many entries per entry of H (its triplets) plus one per
/// variable.
const STORED_PER_ENTRY: usize = 16;

/// Why the null-space solve does not apply.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fallback {
    /// An equality row with no entries.
    EmptyRow,
    /// A block with more than [`MAX_BLOCK`] variables (rows spanning
    /// neighbouring blocks merged them).
    WideBlock,
    /// A block with more rows than variables.
    Overdetermined,
    /// A block's rows (nearly) dependent: see [`MIN_R_RATIO`].
    RankDeficient,
    /// The reduced Hessian Zᵀ H Z not numerically positive definite.
    Indefinite,
    /// H couples blocks too far apart (storage bound).
    WideBand,
}

/// One block of consecutive variables with the rows that touch them.
#[derive(Debug, Clone, Copy, Default)]
struct Block {
    /// Variables col0..col0 + n.
    col0: usize,
    n: usize,
    /// Its rows: `rows[row0..row0 + m]`.
    row0: usize,
    m: usize,
    /// Its null-space columns in the reduced system: z0..z0 + n − m.
    z0: usize,
    /// Offsets of its n × m QR (column-major), n × (n − m) Z and n × n
    /// diagonal block of H.
    a0: usize,
    zoff: usize,
    hoff: usize,
    /// The last block H couples it to (≥ itself).
    far: usize,
}

impl Block {
    fn d(&self) -> usize {
        self.n - self.m
    }
}

/// A null-space factorisation of one KKT matrix (see the module's text);
/// [`NullSpace::factor`] reuses its storage.
#[derive(Debug, Clone, Default)]
pub struct NullSpace {
    n: usize,
    m: usize,
    blocks: Vec<Block>,
    /// The block of each variable.
    var_block: Vec<usize>,
    /// The equality rows grouped by block.
    rows: Vec<usize>,
    /// Per block: J_kᵀ (n × m, column-major: column j is row rows[row0 + j]).
    jt: Vec<f64>,
    /// Per block: the QR of J_kᵀ P_k in LAPACK's layout (R on and above the
    /// diagonal, the Householder vectors below it, their leading 1 implied).
    qr: Vec<f64>,
    /// Per row slot: the Householder scalars and the pivot (the column of
    /// J_kᵀ in position j of J_kᵀ P_k, local).
    tau: Vec<f64>,
    piv: Vec<usize>,
    /// Per block: Z_k (n × (n − m), column-major).
    z: Vec<f64>,
    /// Per block: its diagonal block of H (n × n, row-major, both
    /// triangles).
    diag: Vec<f64>,
    /// H's entries coupling two blocks (row in the earlier block, column
    /// in the later; duplicates kept).
    off: Vec<(usize, usize, f64)>,
    /// The reduced system's LDLᵀ.
    reduced: Envelope,
    /// Work vectors.
    hx: Vec<f64>,
    v: Vec<f64>,
    y: Vec<f64>,
    t: Vec<f64>,
    zr: Vec<f64>,
    first: Vec<usize>,
    keyed: Vec<(usize, usize, usize)>,
}

impl NullSpace {
    /// Factor the KKT matrix of the Hessian `hess` (triplets of one
    /// triangle, duplicates summed) on `n` variables and the equality rows
    /// `eq` (their gradients; values unused), or say why the structure does
    /// not allow it.
    pub fn factor<T>(
        &mut self,
        hess: &[(usize, usize, f64)],
        n: usize,
        eq: &Rows<T>,
    ) -> Result<(), Fallback> {
        self.n = n;
        self.m = eq.len();
        self.blocks_from_pattern(eq)?;
        self.factor_blocks(eq)?;
        self.assemble_hessian(hess)?;
        self.factor_reduced(hess.len())
    }

    /// Size of the reduced system Σ(n_k − m_k).
    pub fn reduced_dim(&self) -> usize {
        self.blocks.iter().map(Block::d).sum()
    }

    /// Number of blocks with rows, and the largest of them (variables).
    pub fn row_blocks(&self) -> (usize, usize) {
        let with = self.blocks.iter().filter(|b| b.m > 0);
        (with.clone().count(), with.map(|b| b.n).max().unwrap_or(0))
    }

    /// The smallest ratio |R_k's smallest pivot| / |its first| over the blocks
    /// (1 without rows): what [`MIN_R_RATIO`] is compared with.
    pub fn r_ratio(&self) -> f64 {
        self.blocks
            .iter()
            .filter(|b| b.m > 0)
            .map(|b| {
                let r = |j: usize| self.qr[b.a0 + j + j * b.n].abs();
                (0..b.m).map(r).fold(f64::INFINITY, f64::min) / r(0)
            })
            .fold(1.0, f64::min)
    }

    /// Scale the stored null-space basis by 2 (tests: a solve whose
    /// residual is not round-off).
    #[cfg(test)]
    pub(crate) fn spoil_basis(&mut self) {
        for z in &mut self.z {
            *z *= 2.0;
        }
    }

    /// The blocks: rows ordered by their first column, overlapping column
    /// intervals merged, untouched variables as blocks of one.
    fn blocks_from_pattern<T>(&mut self, eq: &Rows<T>) -> Result<(), Fallback> {
        let n = self.n;
        self.keyed.clear();
        for i in 0..eq.len() {
            let mut lo = usize::MAX;
            let mut hi = 0;
            for (c, _) in eq.entries(i) {
                lo = lo.min(c);
                hi = hi.max(c);
            }
            if lo == usize::MAX {
                return Err(Fallback::EmptyRow);
            }
            self.keyed.push((lo, i, hi));
        }
        self.keyed.sort_unstable();
        self.blocks.clear();
        self.rows.clear();
        let free = |blocks: &mut Vec<Block>, from: usize, to: usize| {
            blocks.extend((from..to).map(|c| Block {
                col0: c,
                n: 1,
                ..Block::default()
            }));
        };
        let mut next = 0; // first variable not yet in a block
        let mut r = 0;
        while r < self.keyed.len() {
            let (lo, _, mut hi) = self.keyed[r];
            let row0 = self.rows.len();
            while r < self.keyed.len() && self.keyed[r].0 <= hi {
                hi = hi.max(self.keyed[r].2);
                self.rows.push(self.keyed[r].1);
                r += 1;
            }
            let (cols, m) = (hi + 1 - lo, self.rows.len() - row0);
            if cols > MAX_BLOCK {
                return Err(Fallback::WideBlock);
            }
            if m > cols {
                return Err(Fallback::Overdetermined);
            }
            // The rows in their own order within the block.
            self.rows[row0..].sort_unstable();
            free(&mut self.blocks, next, lo);
            self.blocks.push(Block {
                col0: lo,
                n: cols,
                row0,
                m,
                ..Block::default()
            });
            next = hi + 1;
        }
        free(&mut self.blocks, next, n);
        self.var_block.clear();
        self.var_block.resize(n, 0);
        let (mut a0, mut zoff, mut hoff, mut z0) = (0, 0, 0, 0);
        for (k, b) in self.blocks.iter_mut().enumerate() {
            self.var_block[b.col0..b.col0 + b.n].fill(k);
            b.a0 = a0;
            b.zoff = zoff;
            b.hoff = hoff;
            b.z0 = z0;
            a0 += b.n * b.m;
            zoff += b.n * b.d();
            hoff += b.n * b.n;
            z0 += b.d();
        }
        Ok(())
    }

    /// Each block's J_kᵀ, its pivoted QR (rank test) and Z_k.
    fn factor_blocks<T>(&mut self, eq: &Rows<T>) -> Result<(), Fallback> {
        let (a_len, z_len) = self
            .blocks
            .last()
            .map_or((0, 0), |b| (b.a0 + b.n * b.m, b.zoff + b.n * b.d()));
        self.jt.clear();
        self.jt.resize(a_len, 0.0);
        self.z.clear();
        self.z.resize(z_len, 0.0);
        self.tau.clear();
        self.tau.resize(self.m, 0.0);
        self.piv.clear();
        self.piv.resize(self.m, 0);
        for b in &self.blocks {
            for j in 0..b.m {
                let col = &mut self.jt[b.a0 + j * b.n..b.a0 + (j + 1) * b.n];
                for (c, v) in eq.entries(self.rows[b.row0 + j]) {
                    col[c - b.col0] += v;
                }
            }
        }
        self.qr.clear();
        self.qr.extend_from_slice(&self.jt);
        for b in &self.blocks {
            let (n, m) = (b.n, b.m);
            let a = &mut self.qr[b.a0..b.a0 + n * m];
            let tau = &mut self.tau[b.row0..b.row0 + m];
            let piv = &mut self.piv[b.row0..b.row0 + m];
            householder_qr(a, n, m, tau, piv);
            if m > 0 {
                let r0 = a[0].abs();
                let smallest = (0..m).map(|j| a[j + j * n].abs()).fold(r0, f64::min);
                if !(r0 > 0.0 && r0.is_finite() && smallest >= MIN_R_RATIO * r0) {
                    return Err(Fallback::RankDeficient);
                }
            }
            // Z_k = Q [0; I]: the reflectors applied to the last n − m unit
            // columns, the last reflector first.
            let z = &mut self.z[b.zoff..b.zoff + n * b.d()];
            for t in 0..b.d() {
                let col = &mut z[t * n..(t + 1) * n];
                col[m + t] = 1.0;
                for j in (0..m).rev() {
                    reflect(&a[j * n..(j + 1) * n], j, tau[j], col);
                }
            }
        }
        Ok(())
    }

    /// H into the blocks' diagonal blocks and the list of couplings, and
    /// each block's farthest coupled block.
    fn assemble_hessian(&mut self, hess: &[(usize, usize, f64)]) -> Result<(), Fallback> {
        for (k, b) in self.blocks.iter_mut().enumerate() {
            b.far = k;
        }
        let size = self.blocks.last().map_or(0, |b| b.hoff + b.n * b.n);
        if size > STORED_PER_ENTRY * (hess.len() + self.n) {
            return Err(Fallback::WideBand);
        }
        self.diag.clear();
        self.diag.resize(size, 0.0);
        self.off.clear();
        for &(r, c, v) in hess {
            let (r, c) = (r.min(c), r.max(c));
            let (a, b) = (self.var_block[r], self.var_block[c]);
            let ba = &mut self.blocks[a];
            if a == b {
                self.diag[ba.hoff + (r - ba.col0) * ba.n + (c - ba.col0)] += v;
            } else {
                ba.far = ba.far.max(b);
                self.off.push((r, c, v));
            }
        }
        // The diagonal blocks in full.
        for b in &self.blocks {
            let p = &mut self.diag[b.hoff..b.hoff + b.n * b.n];
            for s in 0..b.n {
                for t in s + 1..b.n {
                    p[t * b.n + s] = p[s * b.n + t];
                }
            }
        }
        Ok(())
    }

    /// Zᵀ H Z into the envelope and its LDLᵀ.
    fn factor_reduced(&mut self, entries: usize) -> Result<(), Fallback> {
        let nb = self.blocks.len();
        // The first block each block's reduced rows couple to.
        let mut lowest: Vec<usize> = (0..nb).collect();
        for a in (0..nb).rev() {
            for l in &mut lowest[a..=self.blocks[a].far] {
                *l = a;
            }
        }
        self.first.clear();
        for (k, b) in self.blocks.iter().enumerate() {
            let z = self.blocks[lowest[k]].z0;
            self.first.extend(std::iter::repeat_n(z, b.d()));
        }
        let stored = self.reduced.reset_natural(&self.first);
        if stored > STORED_PER_ENTRY * (entries + self.n) {
            return Err(Fallback::WideBand);
        }
        // Diagonal blocks: T = H_aa Z_a (n × d, column-major), then the
        // lower triangle of Z_aᵀ T.
        for b in &self.blocks {
            let (n, d) = (b.n, b.d());
            if d == 0 {
                continue;
            }
            let z = &self.z[b.zoff..b.zoff + n * d];
            let h = &self.diag[b.hoff..b.hoff + n * n];
            self.t.clear();
            for zt in z.chunks_exact(n) {
                self.t.extend(h.chunks_exact(n).map(|row| dot(row, zt)));
            }
            for (t, tt) in self.t.chunks_exact(n).enumerate() {
                for (s, zs) in z.chunks_exact(n).take(t + 1).enumerate() {
                    self.reduced.add(b.z0 + t, b.z0 + s, dot(zs, tt));
                }
            }
        }
        // Couplings: H_rc (r in block a, c in a later block b) adds
        // H_rc Z_b[c, :]ᵀ Z_a[r, :] to the rows of b.
        // Z row by row (row r of Z_a: Z_a[r, 0..d_a] contiguous).
        self.zr.clear();
        self.zr.resize(self.z.len(), 0.0);
        for b in &self.blocks {
            let (n, d) = (b.n, b.d());
            for t in 0..d {
                for r in 0..n {
                    self.zr[b.zoff + r * d + t] = self.z[b.zoff + t * n + r];
                }
            }
        }
        for &(r, c, v) in &self.off {
            let (ba, bb) = (
                &self.blocks[self.var_block[r]],
                &self.blocks[self.var_block[c]],
            );
            let (da, db) = (ba.d(), bb.d());
            let za = &self.zr[ba.zoff + (r - ba.col0) * da..][..da];
            let zb = &self.zr[bb.zoff + (c - bb.col0) * db..][..db];
            for (t, &zt) in zb.iter().enumerate() {
                let w = v * zt;
                let row = self.reduced.row_mut(bb.z0 + t, ba.z0, da);
                for (m, &zs) in row.iter_mut().zip(za) {
                    *m += w * zs;
                }
            }
        }
        self.reduced
            .eliminate_definite(MIN_PIVOT_RATIO)
            .map_err(|_| Fallback::Indefinite)
    }

    /// y = H x from the diagonal blocks and the couplings.
    fn hess_apply(&self, x: &[f64], y: &mut [f64]) {
        for b in &self.blocks {
            let xs = &x[b.col0..b.col0 + b.n];
            let h = &self.diag[b.hoff..b.hoff + b.n * b.n];
            for (yr, row) in y[b.col0..b.col0 + b.n].iter_mut().zip(h.chunks_exact(b.n)) {
                *yr = dot(row, xs);
            }
        }
        for &(r, c, v) in &self.off {
            y[r] += v * x[c];
            y[c] += v * x[r];
        }
    }

    /// Solve K [p; λ] = [a; b] (`top` = a, n entries; `bottom` = b, one per
    /// row) into `p` and `lambda`, and K's residual [a; b] − K [p; λ] into
    /// `residual` (n + m entries); returns its largest magnitude.
    pub fn solve(
        &mut self,
        top: &[f64],
        bottom: &[f64],
        p: &mut [f64],
        lambda: &mut [f64],
        residual: &mut [f64],
    ) -> f64 {
        debug_assert_eq!((top.len(), bottom.len(), p.len()), (self.n, self.m, self.n));
        self.particular_step(bottom, p);
        self.add_null_space_step(top, p);
        self.multipliers_and_residual(top, bottom, p, lambda, residual)
    }

    /// The particular step p_r,k = Q₁ R⁻ᵀ Pᵀ b_k of every block into `p`
    /// (zero on blocks without rows).
    fn particular_step(&self, bottom: &[f64], p: &mut [f64]) {
        p.fill(0.0);
        for b in &self.blocks {
            if b.m == 0 {
                continue;
            }
            let a = &self.qr[b.a0..b.a0 + b.n * b.m];
            let x = &mut p[b.col0..b.col0 + b.n];
            let piv = &self.piv[b.row0..b.row0 + b.m];
            for j in 0..b.m {
                let col = &a[j * b.n..(j + 1) * b.n];
                let s = bottom[self.rows[b.row0 + piv[j]]] - dot(&col[..j], &x[..j]);
                x[j] = s / col[j];
            }
            for j in (0..b.m).rev() {
                reflect(&a[j * b.n..(j + 1) * b.n], j, self.tau[b.row0 + j], x);
            }
        }
    }

    /// The reduced system Zᵀ H Z y = Zᵀ (a − H p_r) for the particular step
    /// in `p`, then p += Z y.
    fn add_null_space_step(&mut self, top: &[f64], p: &mut [f64]) {
        let mut hx = std::mem::take(&mut self.hx);
        hx.resize(self.n, 0.0);
        self.hess_apply(p, &mut hx);
        self.y.clear();
        for b in &self.blocks {
            let z = &self.z[b.zoff..b.zoff + b.n * b.d()];
            let r = b.col0..b.col0 + b.n;
            for zt in z.chunks_exact(b.n) {
                let s: f64 = zt
                    .iter()
                    .zip(&top[r.clone()])
                    .zip(&hx[r.clone()])
                    .map(|((z, a), h)| z * (a - h))
                    .sum();
                self.y.push(s);
            }
        }
        self.reduced.solve(&mut self.y);
        for b in &self.blocks {
            let z = &self.z[b.zoff..b.zoff + b.n * b.d()];
            let x = &mut p[b.col0..b.col0 + b.n];
            for (zt, &yt) in z.chunks_exact(b.n).zip(&self.y[b.z0..b.z0 + b.d()]) {
                for (xi, zi) in x.iter_mut().zip(zt) {
                    *xi += zi * yt;
                }
            }
        }
        self.hx = hx;
    }

    /// v = a − H p; λ_k = P R⁻¹ Q₁ᵀ v_k; K's residual [v − Jᵀλ; b − J p]
    /// into `residual`, returning its largest magnitude.
    fn multipliers_and_residual(
        &mut self,
        top: &[f64],
        bottom: &[f64],
        p: &[f64],
        lambda: &mut [f64],
        residual: &mut [f64],
    ) -> f64 {
        let n = self.n;
        let mut hx = std::mem::take(&mut self.hx);
        self.hess_apply(p, &mut hx);
        self.v.clear();
        self.v.extend(top.iter().zip(&hx).map(|(a, h)| a - h));
        self.hx = hx;
        let (res_top, res_bottom) = residual.split_at_mut(n);
        res_top.copy_from_slice(&self.v);
        for b in &self.blocks {
            if b.m == 0 {
                continue;
            }
            let a = &self.qr[b.a0..b.a0 + b.n * b.m];
            self.t.clear();
            self.t.extend_from_slice(&self.v[b.col0..b.col0 + b.n]);
            for j in 0..b.m {
                reflect(
                    &a[j * b.n..(j + 1) * b.n],
                    j,
                    self.tau[b.row0 + j],
                    &mut self.t,
                );
            }
            for j in (0..b.m).rev() {
                let mut s = self.t[j];
                for k in j + 1..b.m {
                    s -= a[j + k * b.n] * self.t[k];
                }
                self.t[j] = s / a[j + j * b.n];
            }
            let rows = &self.rows[b.row0..b.row0 + b.m];
            for (j, &pj) in self.piv[b.row0..b.row0 + b.m].iter().enumerate() {
                lambda[rows[pj]] = self.t[j];
            }
            let jt = &self.jt[b.a0..b.a0 + b.n * b.m];
            let (x, r) = (&p[b.col0..b.col0 + b.n], &mut res_top[b.col0..b.col0 + b.n]);
            for (col, &row) in jt.chunks_exact(b.n).zip(rows) {
                let l = lambda[row];
                for (ri, ji) in r.iter_mut().zip(col) {
                    *ri -= ji * l;
                }
                res_bottom[row] = bottom[row] - dot(col, x);
            }
        }
        residual.iter().fold(0.0f64, |e, r| e.max(r.abs()))
    }
}

/// Householder QR with column pivoting of the n × m column-major `a` in
/// place (LAPACK's layout; `tau` the reflectors' scalars, `piv[j]` the
/// original column in position j): at step j the remaining column of the
/// largest norm (below row j) first.
fn householder_qr(a: &mut [f64], n: usize, m: usize, tau: &mut [f64], piv: &mut [usize]) {
    for (j, p) in piv.iter_mut().enumerate() {
        *p = j;
    }
    for j in 0..m {
        let norm = |c: &[f64]| dot(&c[j..], &c[j..]);
        let (mut best, mut best_norm) = (j, norm(&a[j * n..(j + 1) * n]));
        for k in j + 1..m {
            let s = norm(&a[k * n..(k + 1) * n]);
            if s > best_norm {
                (best, best_norm) = (k, s);
            }
        }
        if best != j {
            for i in 0..n {
                a.swap(i + j * n, i + best * n);
            }
            piv.swap(j, best);
        }
        let (done, rest) = a.split_at_mut((j + 1) * n);
        let col = &mut done[j * n..];
        let alpha = col[j];
        let sigma = dot(&col[j + 1..], &col[j + 1..]);
        if sigma == 0.0 {
            tau[j] = 0.0;
            continue;
        }
        let mu = (alpha * alpha + sigma).sqrt();
        let beta = if alpha <= 0.0 { mu } else { -mu };
        tau[j] = (beta - alpha) / beta;
        let scale = 1.0 / (alpha - beta);
        for v in &mut col[j + 1..] {
            *v *= scale;
        }
        col[j] = beta;
        let col = &done[j * n..];
        for other in rest.chunks_exact_mut(n) {
            reflect(col, j, tau[j], other);
        }
    }
}

/// x ← (I − τ v vᵀ) x for the reflector v = (0…0, 1, col[j+1..]) stored
/// below the diagonal in `col` (row j).
#[inline]
fn reflect(col: &[f64], j: usize, tau: f64, x: &mut [f64]) {
    if tau == 0.0 {
        return;
    }
    let s = tau * (x[j] + dot(&col[j + 1..], &x[j + 1..]));
    x[j] -= s;
    for (xi, vi) in x[j + 1..].iter_mut().zip(&col[j + 1..]) {
        *xi -= s * vi;
    }
}

#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}
