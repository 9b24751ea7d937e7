//! CoP correction (paper §3.3, DESIGN errata 2):
//! `Δx = Σ_i Σ_j a_ij d_i^j v_i,x`, `Δy = Σ_i Σ_j b_ij d_i^j v_i,y`,
//! j = 0..terms−1, with `v_i` the unit vector from the measured CoP to cell
//! `i` and `d_i` the distance. Linear in a, b: fitted by linear least squares
//! (SVD, minimum-norm).
//!
//! Note: the j = 1 columns are `d_i v_i = s_i − p`, affine in p; three of
//! them span only {1, p_x} (resp. {1, p_y}), so the design matrix of each
//! axis has one exact null direction for any data (Σ_i α_i = 0,
//! Σ_i α_i s_i,x = 0). The SVD solve takes the minimum-norm solution; the
//! corrected CoP does not depend on that choice.

use nalgebra::{DMatrix, DVector, Vector2};
use serde::{Deserialize, Serialize};

/// Why a correction fit failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CorrectionError {
    #[error("cop correction: terms must be in 1..=6, got {0}")]
    Terms(usize),
    #[error("cop correction: {samples} samples are fewer than the {params} parameters per axis")]
    TooFewSamples { samples: usize, params: usize },
    #[error("cop correction: a sample's CoP or target is not finite (sample {0})")]
    NonFinite(usize),
    #[error("cop correction: least-squares solve failed ({0})")]
    Solve(String),
}

/// Fitted correction coefficients. `a[i][j]` multiplies `d_i^j v_i,x`
/// (units m^(1−j)), `b[i][j]` likewise for y.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CopCorrection {
    /// Polynomial terms per cell (powers d^0..d^(terms−1)); paper: 3.
    pub terms: usize,
    pub a: Vec<Vec<f64>>,
    pub b: Vec<Vec<f64>>,
}

/// Distances below this (m) count as "CoP on the cell": v_i is taken as 0.
const ON_CELL: f64 = 1e-12;

/// Fill `row_x`, `row_y` (length cells·terms) with the regressors at `p`.
fn regressors(
    p: &Vector2<f64>,
    cells: &[Vector2<f64>],
    terms: usize,
    rx: &mut [f64],
    ry: &mut [f64],
) {
    for (i, s) in cells.iter().enumerate() {
        let r = s - p;
        let d = r.norm();
        let v = if d > ON_CELL { r / d } else { Vector2::zeros() };
        let mut pw = 1.0;
        for j in 0..terms {
            rx[i * terms + j] = pw * v.x;
            ry[i * terms + j] = pw * v.y;
            pw *= d;
        }
    }
}

impl CopCorrection {
    /// The identity correction (all coefficients zero).
    pub fn zero(cells: usize, terms: usize) -> Self {
        Self {
            terms,
            a: vec![vec![0.0; terms]; cells],
            b: vec![vec![0.0; terms]; cells],
        }
    }

    /// Corrected CoP for a measured CoP `p0` (m) with cells at `cells` (m).
    pub fn apply(&self, p0: &Vector2<f64>, cells: &[Vector2<f64>]) -> Vector2<f64> {
        let mut dx = 0.0;
        let mut dy = 0.0;
        for (i, s) in cells.iter().enumerate() {
            let r = s - p0;
            let d = r.norm();
            if d <= ON_CELL {
                continue;
            }
            let v = r / d;
            let mut pw = 1.0;
            for j in 0..self.terms {
                dx += self.a[i][j] * pw * v.x;
                dy += self.b[i][j] * pw * v.y;
                pw *= d;
            }
        }
        p0 + Vector2::new(dx, dy)
    }

    /// Least-squares fit of the correction mapping `measured[k]` to
    /// `truth[k]`.
    pub fn fit(
        measured: &[Vector2<f64>],
        truth: &[Vector2<f64>],
        cells: &[Vector2<f64>],
        terms: usize,
    ) -> Result<Self, CorrectionError> {
        if !(1..=6).contains(&terms) {
            return Err(CorrectionError::Terms(terms));
        }
        let n = measured.len().min(truth.len());
        let params = cells.len() * terms;
        if n < params {
            return Err(CorrectionError::TooFewSamples { samples: n, params });
        }
        let mut ax = DMatrix::<f64>::zeros(n, params);
        let mut ay = DMatrix::<f64>::zeros(n, params);
        let mut tx = DVector::<f64>::zeros(n);
        let mut ty = DVector::<f64>::zeros(n);
        let mut rx = vec![0.0; params];
        let mut ry = vec![0.0; params];
        for k in 0..n {
            let (p, g) = (measured[k], truth[k]);
            if !(p.x.is_finite() && p.y.is_finite() && g.x.is_finite() && g.y.is_finite()) {
                return Err(CorrectionError::NonFinite(k));
            }
            regressors(&p, cells, terms, &mut rx, &mut ry);
            for c in 0..params {
                ax[(k, c)] = rx[c];
                ay[(k, c)] = ry[c];
            }
            tx[k] = g.x - p.x;
            ty[k] = g.y - p.y;
        }
        // Scale the d^j columns by a length scale so the SVD sees O(1)
        // columns, then unscale the coefficients.
        let ell = cells.iter().map(|s| s.norm()).fold(0.0, f64::max).max(1e-3);
        let scale: Vec<f64> = (0..params)
            .map(|c| ell.powi(-((c % terms) as i32)))
            .collect();
        let solve = |mut a: DMatrix<f64>, t: DVector<f64>| -> Result<Vec<f64>, CorrectionError> {
            for (c, s) in scale.iter().enumerate() {
                a.column_mut(c).scale_mut(*s);
            }
            let svd = a.svd(true, true);
            let smax = svd.singular_values.max();
            let x = svd
                .solve(&t, smax * 1e-10)
                .map_err(|e| CorrectionError::Solve(e.to_string()))?;
            Ok((0..params).map(|c| x[c] * scale[c]).collect())
        };
        let xa = solve(ax, tx)?;
        let xb = solve(ay, ty)?;
        let to_rows = |x: Vec<f64>| x.chunks(terms).map(<[f64]>::to_vec).collect();
        Ok(Self {
            terms,
            a: to_rows(xa),
            b: to_rows(xb),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cells() -> Vec<Vector2<f64>> {
        crate::pad::PadGeometry::default().cell_positions()
    }

    #[test]
    fn recovers_a_correction_inside_its_span() {
        // Truth generated by a known correction with coefficients orthogonal
        // to nothing in particular: the fit must reproduce the corrected CoPs
        // (coefficients themselves are unique only up to the null direction).
        let c = cells();
        let known = CopCorrection {
            terms: 3,
            a: vec![
                vec![0.001, 0.05, 2.0],
                vec![-0.0005, 0.02, -1.0],
                vec![0.0002, -0.03, 0.5],
            ],
            b: vec![
                vec![-0.001, 0.01, 1.0],
                vec![0.0007, -0.04, 0.3],
                vec![0.0003, 0.02, -2.0],
            ],
        };
        let meas: Vec<Vector2<f64>> = (0..60)
            .map(|k| {
                let a = k as f64 * 0.7;
                let r = 0.016 * ((k % 7) as f64 / 6.0);
                Vector2::new(r * a.cos(), r * a.sin())
            })
            .collect();
        let truth: Vec<_> = meas.iter().map(|p| known.apply(p, &c)).collect();
        let fit = CopCorrection::fit(&meas, &truth, &c, 3).unwrap();
        for (p, g) in meas.iter().zip(&truth) {
            assert!((fit.apply(p, &c) - g).norm() < 1e-12);
        }
    }

    #[test]
    fn null_direction_exists_as_derived() {
        // α = (−2, 1, 1)·(j = 1 columns) for x: Σα = 0 and Σ α s_x = 0 since
        // s_0,x = 0, s_1,x = −s_2,x. Then Σ α_i (s_i,x − p_x) = 0 for all p.
        let c = cells();
        let alpha = [-2.0, 1.0, 1.0];
        for p in [Vector2::new(0.003, -0.002), Vector2::new(-0.01, 0.007)] {
            let s: f64 = (0..3).map(|i| alpha[i] * (c[i].x - p.x)).sum();
            assert!(s.abs() < 1e-15);
        }
    }
}
