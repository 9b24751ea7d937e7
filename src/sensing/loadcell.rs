//! Load-cell conversion f = c·S + d (paper eq. 5, DESIGN errata 3).

use serde::{Deserialize, Serialize};

/// One calibrated load cell.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CellFit {
    /// Scale c = 1/b, N/count.
    pub c: f64,
    /// Offset d = −S₀/b, N.
    pub d: f64,
    /// Unloaded mean S₀, counts.
    pub s0: f64,
    /// Linearity residual, N rms: how far this cell's counts deviate from
    /// proportionality to the load at a fixed hole (see docs/calibration.md;
    /// includes HX711 noise). 0 when not measured.
    pub linearity_residual_n: f64,
}

impl CellFit {
    /// Force from a raw count, N.
    #[inline]
    pub fn force(&self, counts: f64) -> f64 {
        self.c * counts + self.d
    }

    /// The paper's two-point calibration: unloaded mean `s0`, loaded mean
    /// `sg` under a weight of `g_n` newtons on the cell. b = (S_G − S₀)/G,
    /// c = 1/b, d = −S₀/b. `None` if the weight or the count change is 0.
    pub fn two_point(s0: f64, sg: f64, g_n: f64) -> Option<Self> {
        let b = (sg - s0) / g_n;
        if !(b.is_finite() && b != 0.0) {
            return None;
        }
        Some(Self {
            c: 1.0 / b,
            d: -s0 / b,
            s0,
            linearity_residual_n: 0.0,
        })
    }

    /// From an unloaded mean and a scale (c, N/count): d = −c·S₀.
    pub fn from_scale(s0: f64, c: f64) -> Self {
        Self {
            c,
            d: -c * s0,
            s0,
            linearity_residual_n: 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_point_matches_the_paper_formula() {
        // S = 1000 + 50 000·f: S₀ = 1000, 1 kg → G = 9.80665 N,
        // S_G = 1000 + 490 332.5. Then b = 50 000, c = 2e-5, d = −0.02.
        let g = 9.80665;
        let fit = CellFit::two_point(1000.0, 1000.0 + 50_000.0 * g, g).unwrap();
        assert!((fit.c - 2e-5).abs() < 1e-18);
        assert!((fit.d + 0.02).abs() < 1e-15);
        assert!((fit.force(1000.0 + 50_000.0 * 3.0) - 3.0).abs() < 1e-12);
        assert!(CellFit::two_point(5.0, 5.0, g).is_none());
    }
}
