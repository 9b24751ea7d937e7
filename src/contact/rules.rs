//! The paper's closed forms and control lines, the Howe–Cutkosky ellipsoid
//! and edge contact, as named alternatives to the exact minimum.
//!
//! All rules work on magnitudes, as the paper does: `f_g = |(f_x, f_y)|`
//! (N), `τ_g = |τ|` (N·m, about the pad centre), `p = |CoP|` (m). They
//! therefore cannot tell a moment on the CoP's side from an opposed one; the
//! exact minimum ([`super::min_normal_force`]) can, and differs by up to 1.5×
//! between the two.
//!
//! The limit curve is drawn in the `(f, τ)` plane (force along the gripping
//! y axis, moment about the pad centre) with the virtual CoP `(p, 0)`:
//! * `A_n = (μ f_n, p μ f_n)`: pure translation (the moment is `CoP × f`);
//! * `D_I = (4 μ f_n p / (3R), ⅔ μ f_n R)`: rotation about the pad centre;
//! * `B_n = (0, 2 μ f_n (2p² − R²)/(4p − 3R))`: where line `A_n D_I` meets
//!   the moment axis. For every `p > 0`, `B_n` lies *above* the largest
//!   moment of the curve (`⅔ μ f_n R`), so the segment `D_I B_n` is outside
//!   the limit curve: the paper's claim that `A_n B_n` lies inside is false.

use serde::{Deserialize, Serialize};

use super::Wrench;

/// Torsion limit of uniform pressure, `τ_max = ⅔ μ f_n R` (N·m).
pub fn uniform_torsion_limit(mu: f64, f_n: f64, radius: f64) -> f64 {
    2.0 / 3.0 * mu * f_n * radius
}

/// Translation limit, `μ f_n` (N), for any pressure field.
pub fn translation_limit(mu: f64, f_n: f64) -> f64 {
    mu * f_n
}

/// The paper's `A_n = (μ f_n, p μ f_n)`.
pub fn point_a_n(mu: f64, f_n: f64, p: f64) -> (f64, f64) {
    (mu * f_n, p * mu * f_n)
}

/// The paper's `D_I = (4 μ f_n p / (3R), ⅔ μ f_n R)`.
pub fn point_d_i(mu: f64, f_n: f64, radius: f64, p: f64) -> (f64, f64) {
    (
        4.0 * mu * f_n * p / (3.0 * radius),
        uniform_torsion_limit(mu, f_n, radius),
    )
}

/// The paper's `B_n = (0, 2 μ f_n (2p² − R²)/(4p − 3R))`.
pub fn point_b_n(mu: f64, f_n: f64, radius: f64, p: f64) -> (f64, f64) {
    (
        0.0,
        2.0 * mu * f_n * (2.0 * p * p - radius * radius) / (4.0 * p - 3.0 * radius),
    )
}

/// Paper's uniform control line `A₀B₀`: `f_n = f_g/μ + 3τ_g/(2μR)`.
#[inline]
pub fn uniform_line(f_g: f64, tau_g: f64, mu: f64, radius: f64) -> f64 {
    f_g.abs() / mu + 1.5 * tau_g.abs() / (mu * radius)
}

/// Paper's CoP control line `A_n B_n`: the normal force at which
/// `(f_g, τ_g)` lies on the line. With `β = B_n/(μ f_n)`:
/// `f_n = (f_g (β − p) + τ_g)/(μ β)`. Defined (`Some`) for `0 ≤ p < 2R/3`,
/// where `β > p > 0`; at `p = 0` it equals [`uniform_line`].
#[inline]
pub fn cop_line(f_g: f64, tau_g: f64, mu: f64, radius: f64, p: f64) -> Option<f64> {
    let p = p.abs();
    if p.is_nan() || p >= 2.0 / 3.0 * radius {
        return None;
    }
    let beta = 2.0 * (2.0 * p * p - radius * radius) / (4.0 * p - 3.0 * radius);
    Some((f_g.abs() * (beta - p) + tau_g.abs()) / (mu * beta))
}

/// Howe–Cutkosky ellipsoid `(f/μf_n)² + (τ/τ_max)² ≤ 1`, `τ_max = ⅔μ f_n R`:
/// `f_n = √((f_g/μ)² + (3τ_g/(2μR))²)`.
#[inline]
pub fn ellipsoid(f_g: f64, tau_g: f64, mu: f64, radius: f64) -> f64 {
    (f_g / mu).hypot(1.5 * tau_g / (mu * radius))
}

/// Edge (point) contact `f_max = μ f_n cos θ` with no torsion: `f_g/(μ cos θ)`
/// when the moment is zero (`|τ_g| ≤ 1e-9 f_g R`), `inf` otherwise (an edge
/// cannot resist a moment), and `inf` for `|θ| ≥ 90°`.
#[inline]
pub fn edge(f_g: f64, tau_g: f64, mu: f64, radius: f64, tilt: f64) -> f64 {
    let c = tilt.cos();
    if tau_g.abs() > 1e-9 * f_g.abs() * radius || c <= 0.0 {
        f64::INFINITY
    } else {
        f_g.abs() / (mu * c)
    }
}

/// A method of computing the required normal force.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Exact minimum over the limit surface of the CoP's pressure field (default).
    Exact,
    /// Paper's uniform control line A₀B₀.
    UniformLine,
    /// Paper's CoP control line A_n B_n (virtual CoP).
    CopLine,
    /// Howe–Cutkosky ellipsoid.
    Ellipsoid,
    /// Edge (point) contact, no torsion.
    Edge,
}

impl Method {
    /// Every method, exact first.
    pub const ALL: [Method; 5] = [
        Method::Exact,
        Method::UniformLine,
        Method::CopLine,
        Method::Ellipsoid,
        Method::Edge,
    ];
    /// Command-line / JSON name.
    pub fn name(self) -> &'static str {
        match self {
            Method::Exact => "exact",
            Method::UniformLine => "uniform-line",
            Method::CopLine => "cop-line",
            Method::Ellipsoid => "ellipsoid",
            Method::Edge => "edge",
        }
    }
    /// Parse a name.
    pub fn from_name(s: &str) -> Option<Method> {
        Method::ALL.into_iter().find(|m| m.name() == s)
    }
}

/// Normal force of one of the closed-form rules (not [`Method::Exact`],
/// which returns `None`; use [`super::min_normal_force`]). `None` also when
/// the rule is undefined (cop-line with `p ≥ 2R/3`).
pub fn rule_normal_force(
    method: Method,
    w: &Wrench,
    mu: f64,
    radius: f64,
    cop_distance: f64,
    edge_tilt: f64,
) -> Option<f64> {
    let f = w.force_norm();
    let t = w.tau.abs();
    match method {
        Method::Exact => None,
        Method::UniformLine => Some(uniform_line(f, t, mu, radius)),
        Method::CopLine => cop_line(f, t, mu, radius, cop_distance),
        Method::Ellipsoid => Some(ellipsoid(f, t, mu, radius)),
        Method::Edge => Some(edge(f, t, mu, radius, edge_tilt)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cop_line_reduces_to_uniform_line_at_centre() {
        let (f, t, mu, r) = (0.98, 0.01, 0.8, 0.025);
        let a = uniform_line(f, t, mu, r);
        let b = cop_line(f, t, mu, r, 0.0).unwrap();
        assert!((a - b).abs() < 1e-14 * a);
    }

    #[test]
    fn b_n_is_on_line_a_n_d_i() {
        // Collinearity: (D − A) × (B − A) = 0.
        let (mu, fn_, r, p) = (0.8, 2.0, 0.025, 0.004);
        let a = point_a_n(mu, fn_, p);
        let d = point_d_i(mu, fn_, r, p);
        let b = point_b_n(mu, fn_, r, p);
        let cross = (d.0 - a.0) * (b.1 - a.1) - (d.1 - a.1) * (b.0 - a.0);
        assert!(cross.abs() < 1e-15);
    }

    #[test]
    fn cop_line_point_is_on_the_line() {
        // At the returned f_n, (f_g, τ_g) = (1−t)B_n + t A_n for some t.
        let (f, tq, mu, r, p) = (0.5, 0.004, 0.7, 0.025, 0.005);
        let fn_ = cop_line(f, tq, mu, r, p).unwrap();
        let a = point_a_n(mu, fn_, p);
        let b = point_b_n(mu, fn_, r, p);
        let t = f / a.0;
        assert!((b.1 + t * (a.1 - b.1) - tq).abs() < 1e-15);
    }

    #[test]
    fn edge_cannot_hold_moment() {
        assert!(edge(1.0, 0.001, 0.8, 0.025, 0.0).is_infinite());
        let e = edge(1.0, 0.0, 0.8, 0.025, 0.5);
        assert!((e - 1.0 / (0.8 * 0.5f64.cos())).abs() < 1e-15);
    }
}
