//! Friction wrench, sliding power and its derivatives for a planar twist.
//!
//! For a rotation (ω ≠ 0) about a CoR `c` closer than `far_ratio·R`, the
//! region integral is written in polar coordinates centred on the CoR, as a
//! fan of rays from `c` to the boundary points `b(s)` of the contact region
//! (signed, so it holds for `c` inside or outside):
//!
//! `∫_D F dA = ∮ ∫₀¹ F(c + t d) t (d × b') dt ds`, `d = b(s) − c`.
//!
//! Along a ray the slip direction is constant (`v̂ = sgn ω · ẑ×d̂`) and
//! `|v| = |ω| t |d|`, so for a linear pressure every radial integrand is a
//! polynomial in t (degree ≤ 3) and is integrated in closed form; the
//! direction field's singularity at the CoR never appears. Only the boundary
//! integral is numerical: Gauss–Legendre panels, geometrically graded
//! (ratio 2) toward the boundary point nearest the CoR, whose distance sets
//! the smallest panel. Far CoRs (> 20 R) and pure translations (where the fan would
//! cancel badly) use a fixed tensor Gauss rule over the region instead, on
//! which `|v|` is smooth.

use std::f64::consts::PI;
use std::sync::OnceLock;

use nalgebra::{Matrix3, Vector2, Vector3};

use super::pressure::{PressureField, Repr, Segment};
use super::{Twist, Wrench};

/// Quadrature settings of the wrench integrals.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuadSettings {
    /// Gauss–Legendre points per boundary panel (default 10, 2..=40).
    pub gauss_points: usize,
    /// Largest boundary panel, as an arc angle in rad (default π/4).
    pub max_panel: f64,
    /// Smallest panel as a multiple of the CoR's distance to the boundary
    /// (default 1.0).
    pub first_panel: f64,
    /// CoRs farther than `far_ratio·R` from the pad centre use the fixed
    /// region rule (default 20: beyond it the fan's cancellation would cost
    /// more than 1e-12).
    pub far_ratio: f64,
    /// Resolution n of the fixed region rule (default 12, 2..=40; see
    /// `region_rule`: n/2 × n points on the disk, 2n × n on a segment).
    pub far_points: usize,
}

impl Default for QuadSettings {
    fn default() -> Self {
        Self {
            gauss_points: 10,
            max_panel: PI / 4.0,
            first_panel: 1.0,
            far_ratio: 20.0,
            far_points: 12,
        }
    }
}

impl QuadSettings {
    /// Check the settings; the error names the field.
    pub fn validate(&self) -> Result<(), super::Error> {
        let range = |field: &str, v: usize| {
            if (2..=40).contains(&v) {
                Ok(())
            } else {
                Err(super::Error::OutOfRange {
                    field: field.into(),
                    range: "2..=40".into(),
                    value: v as f64,
                })
            }
        };
        range("quad.gauss_points", self.gauss_points)?;
        range("quad.far_points", self.far_points)?;
        super::positive("quad.max_panel", self.max_panel)?;
        super::positive("quad.first_panel", self.first_panel)?;
        super::positive("quad.far_ratio", self.far_ratio)?;
        if self.far_ratio < 2.0 {
            return Err(super::Error::OutOfRange {
                field: "quad.far_ratio".into(),
                range: ">= 2".into(),
                value: self.far_ratio,
            });
        }
        Ok(())
    }
}

/// Gauss–Legendre nodes and weights on [−1, 1] (cached, n ≤ 80). Each
/// order is computed on first use only: a process needs a handful of the 81
/// orders, and building all of them took 20–40 ms per run.
pub fn gauss_legendre(n: usize) -> &'static (Vec<f64>, Vec<f64>) {
    static TABLE: [OnceLock<(Vec<f64>, Vec<f64>)>; 81] = [const { OnceLock::new() }; 81];
    let n = n.min(80);
    TABLE[n].get_or_init(|| compute_gauss_legendre(n))
}

fn compute_gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut x = vec![0.0; n];
    let mut w = vec![0.0; n];
    for i in 0..n {
        // Newton on P_n from the Chebyshev-like initial guess.
        let mut z = (PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, 0.0);
            for j in 0..n {
                let p2 = p1;
                p1 = p0;
                p0 = ((2 * j + 1) as f64 * z * p1 - j as f64 * p2) / (j + 1) as f64;
            }
            dp = n as f64 * (z * p0 - p1) / (z * z - 1.0);
            let dz = p0 / dp;
            z -= dz;
            if dz.abs() < 1e-16 {
                break;
            }
        }
        x[i] = z;
        w[i] = 2.0 / ((1.0 - z * z) * dp * dp);
    }
    (x, w)
}

/// Sliding power `h(ξ)` (unit μ and normal force) with gradient and Hessian
/// in the coordinates `ξ = (v_x, v_y, ω)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PowerEval {
    /// `h(ξ) = ∫ p₁ |v| dA`, m/s.
    pub h: f64,
    /// `∇h`: `(∫p₁ v̂, ∫p₁ r×v̂)`; the friction wrench is `−μ f_n ∇h`.
    pub grad: Vector3<f64>,
    /// `∇²h = ∫ p₁ Jᵀ(I − v̂v̂ᵀ)J / |v| dA`.
    pub hess: Matrix3<f64>,
}

impl PowerEval {
    fn zero() -> Self {
        Self {
            h: 0.0,
            grad: Vector3::zeros(),
            hess: Matrix3::zeros(),
        }
    }
}

/// Sliding power of `field` for `twist` at unit μ and unit normal force, m/s.
pub fn sliding_power(field: &PressureField, twist: &Twist) -> f64 {
    evaluate(field, &twist.as_vector(), &QuadSettings::default()).h
}

/// Friction wrench on the object sliding with `twist` at normal force `f_n`
/// and friction coefficient `mu`: `f = −∫ μ p v̂ dA`, `τ = −∫ (r×v̂) μ p dA`.
/// A zero twist returns a zero wrench (stiction: any wrench inside the limit
/// surface).
pub fn friction_wrench(field: &PressureField, twist: &Twist, mu: f64, f_n: f64) -> Wrench {
    friction_wrench_with(field, twist, mu, f_n, &QuadSettings::default())
}

/// [`friction_wrench`] with explicit quadrature settings.
pub fn friction_wrench_with(
    field: &PressureField,
    twist: &Twist,
    mu: f64,
    f_n: f64,
    quad: &QuadSettings,
) -> Wrench {
    let g = evaluate(field, &twist.as_vector(), quad).grad * (-mu * f_n);
    Wrench::new(g.x, g.y, g.z)
}

/// `h`, `∇h`, `∇²h` at `xi = (v_x, v_y, ω)`.
pub fn evaluate(field: &PressureField, xi: &Vector3<f64>, quad: &QuadSettings) -> PowerEval {
    let v = Vector2::new(xi.x, xi.y);
    let omega = xi.z;
    if v.norm() == 0.0 && omega == 0.0 {
        return PowerEval::zero();
    }
    match &field.repr {
        Repr::Points { points, weights } => {
            let mut acc = PowerEval::zero();
            for (r, w) in points.iter().zip(weights) {
                point_term(&mut acc, r, *w, &v, omega);
            }
            acc
        }
        Repr::Linear { region, p0, g } => {
            let r = region.radius;
            if omega == 0.0 || v.norm() > quad.far_ratio * r * omega.abs() {
                region_rule(region, *p0, g, &v, omega, quad.far_points)
            } else {
                let c = Vector2::new(-v.y / omega, v.x / omega);
                fan(region, *p0, g, &c, omega, quad)
            }
        }
    }
}

#[inline]
fn point_term(acc: &mut PowerEval, r: &Vector2<f64>, w: f64, v: &Vector2<f64>, omega: f64) {
    let vr = Vector2::new(v.x - omega * r.y, v.y + omega * r.x);
    let s = vr.norm();
    if s == 0.0 || w == 0.0 {
        return;
    }
    let u = vr / s;
    acc.h += w * s;
    acc.grad += w * Vector3::new(u.x, u.y, r.x * u.y - r.y * u.x);
    let q = Vector3::new(-u.y, u.x, r.dot(&u));
    acc.hess += (w / s) * q * q.transpose();
}

/// Fixed rule over the contact region for far CoRs and translations, on
/// which `|v|` is smooth. Whole disk: pad-centred polar coordinates, `n/2`
/// Gauss points in r and `n` trapezoid points in θ (exact for a linear
/// pressure times a trigonometric polynomial of degree < n). Segment:
/// `x = R cos φ n + R sin φ u n⊥`, `φ ∈ [0, φ_s]` (2n Gauss points),
/// `u ∈ [−1, 1]` (n points), `dA = R² sin²φ dφ du`.
fn region_rule(
    region: &Segment,
    p0: f64,
    g: &Vector2<f64>,
    v: &Vector2<f64>,
    omega: f64,
    n: usize,
) -> PowerEval {
    let r = region.radius;
    let mut acc = PowerEval::zero();
    if region.is_disk() {
        let (x, w) = gauss_legendre(n.div_ceil(2).max(2));
        let dt = 2.0 * PI / n as f64;
        for j in 0..n {
            let (st, ct) = (dt * j as f64).sin_cos();
            for (xi, wi) in x.iter().zip(w) {
                let rr = 0.5 * r * (xi + 1.0);
                let pt = Vector2::new(rr * ct, rr * st);
                let p = p0 + g.dot(&pt);
                point_term(&mut acc, &pt, 0.5 * r * wi * rr * dt * p, v, omega);
            }
        }
        return acc;
    }
    let (x, w) = gauss_legendre(n);
    let (xp, wp) = gauss_legendre(2 * n);
    let phi_s = region.half_angle();
    let nn = region.n;
    let np = Vector2::new(-nn.y, nn.x);
    for (xi, wi) in xp.iter().zip(wp) {
        let phi = 0.5 * phi_s * (xi + 1.0);
        let (sp, cp) = phi.sin_cos();
        let wphi = 0.5 * phi_s * wi * r * r * sp * sp;
        for (xj, wj) in x.iter().zip(w) {
            let pt = nn * (r * cp) + np * (r * sp * xj);
            let p = p0 + g.dot(&pt);
            point_term(&mut acc, &pt, wphi * wj * p, v, omega);
        }
    }
    acc
}

/// Panel edges on `[lo, hi]`, graded geometrically from `x0` with first
/// width `h0`, widths capped at `hmax`.
fn graded_edges(lo: f64, hi: f64, x0: f64, h0: f64, hmax: f64, out: &mut Vec<f64>) {
    out.clear();
    // Degenerate or non-finite intervals (only reachable through inputs the
    // public checks refuse) give the two end points, never a panic or a
    // loop that does not end.
    if !(lo < hi && lo.is_finite() && hi.is_finite() && h0.is_finite() && hmax > 0.0) {
        out.extend([lo, hi]);
        return;
    }
    let x0 = if x0.is_finite() { x0.clamp(lo, hi) } else { lo };
    let h0 = h0.max(1e-14 * (hi - lo));
    // Left side, from x0 down to lo (pushed in reverse, then flipped).
    let mut e = x0;
    let mut h = h0;
    out.push(x0);
    while e > lo {
        e = (e - h.min(hmax)).max(lo);
        out.push(e);
        h *= 2.0;
    }
    out.reverse();
    let mut e = x0;
    let mut h = h0;
    while e < hi {
        e = (e + h.min(hmax)).min(hi);
        out.push(e);
        h *= 2.0;
    }
}

/// Accumulates the fan integrand at one boundary point.
struct FanAcc<'a> {
    c: Vector2<f64>,
    omega: f64,
    p0: f64,
    g: &'a Vector2<f64>,
    pc: f64,
    out: PowerEval,
}

impl FanAcc<'_> {
    #[inline]
    fn add(&mut self, b: Vector2<f64>, db: Vector2<f64>, wq: f64) {
        let _ = self.p0;
        let d = b - self.c;
        let l2 = d.norm_squared();
        if l2 == 0.0 {
            return;
        }
        let l = l2.sqrt();
        let k = (d.x * db.y - d.y * db.x) * wq;
        let pd = self.g.dot(&d);
        let m1 = self.pc * 0.5 + pd / 3.0;
        let m2 = self.pc / 3.0 + pd * 0.25;
        let aw = self.omega.abs();
        let sg = self.omega.signum();
        self.out.h += aw * l * k * m2;
        let cd = self.c.dot(&d);
        let kl = k / l;
        self.out.grad += Vector3::new(
            -sg * d.y * kl * m1,
            sg * d.x * kl * m1,
            sg * kl * (cd * m1 + l2 * m2),
        );
        let cxd = self.c.x * d.y - self.c.y * d.x;
        let q = Vector3::new(d.x, d.y, cxd) / l;
        let hw = kl / aw * (self.pc + 0.5 * pd);
        self.out.hess += hw * q * q.transpose();
    }
}

fn fan(
    region: &Segment,
    p0: f64,
    g: &Vector2<f64>,
    c: &Vector2<f64>,
    omega: f64,
    quad: &QuadSettings,
) -> PowerEval {
    let (x, w) = gauss_legendre(quad.gauss_points);
    let mut acc = FanAcc {
        c: *c,
        omega,
        p0,
        g,
        pc: p0 + g.dot(c),
        out: PowerEval::zero(),
    };
    let mut edges = Vec::with_capacity(64);
    acc.arc(region, quad, x, w, &mut edges);
    if !region.is_disk() {
        acc.chord(region, quad, x, w, &mut edges);
    }
    acc.out
}

impl FanAcc<'_> {
    /// The boundary arc, in panels graded towards the point nearest the CoR.
    #[inline]
    fn arc(
        &mut self,
        region: &Segment,
        quad: &QuadSettings,
        x: &[f64],
        w: &[f64],
        edges: &mut Vec<f64>,
    ) {
        let r = region.radius;
        let c = self.c;
        let cn = c.norm();
        let theta_c = c.y.atan2(c.x);
        let (lo, hi) = if region.is_disk() {
            (theta_c - PI, theta_c + PI)
        } else {
            let alpha = region.n.y.atan2(region.n.x);
            let phi = region.half_angle();
            (alpha - phi, alpha + phi)
        };
        let t0 = closest_arc_parameter(theta_c, lo, hi);
        let b0 = Vector2::new(r * t0.cos(), r * t0.sin());
        let delta = if cn == 0.0 { r } else { (b0 - c).norm() };
        graded_edges(
            lo,
            hi,
            t0,
            quad.first_panel * delta / r,
            quad.max_panel,
            edges,
        );
        for win in edges.windows(2) {
            let (a, bnd) = (win[0], win[1]);
            let hw = 0.5 * (bnd - a);
            let mid = 0.5 * (a + bnd);
            for (xi, wi) in x.iter().zip(w) {
                let th = mid + hw * xi;
                let (st, ct) = th.sin_cos();
                self.add(
                    Vector2::new(r * ct, r * st),
                    Vector2::new(-r * st, r * ct),
                    hw * wi,
                );
            }
        }
    }

    /// A segment's chord from b(α+φ) back to b(α−φ), graded towards the
    /// point nearest the CoR.
    #[inline]
    fn chord(
        &mut self,
        region: &Segment,
        quad: &QuadSettings,
        x: &[f64],
        w: &[f64],
        edges: &mut Vec<f64>,
    ) {
        let r = region.radius;
        let c = &self.c;
        let alpha = region.n.y.atan2(region.n.x);
        let phi = region.half_angle();
        let pa = Vector2::new(r * (alpha + phi).cos(), r * (alpha + phi).sin());
        let pb = Vector2::new(r * (alpha - phi).cos(), r * (alpha - phi).sin());
        let e = pb - pa;
        let len = e.norm();
        let u0 = ((c - pa).dot(&e) / (len * len)).clamp(0.0, 1.0);
        let dist = (pa + e * u0 - c).norm();
        graded_edges(
            0.0,
            1.0,
            u0,
            quad.first_panel * dist / len,
            quad.max_panel * r / len,
            edges,
        );
        for win in edges.windows(2) {
            let hw = 0.5 * (win[1] - win[0]);
            let mid = 0.5 * (win[0] + win[1]);
            for (xi, wi) in x.iter().zip(w) {
                let u = mid + hw * xi;
                self.add(pa + e * u, e, hw * wi);
            }
        }
    }
}

/// The arc parameter in `[lo, hi]` closest to the CoR's angle `theta_c`
/// (the nearer end, going around, when it is outside the arc's range).
#[inline]
fn closest_arc_parameter(theta_c: f64, lo: f64, hi: f64) -> f64 {
    let mut t0 = theta_c;
    while t0 < lo {
        t0 += 2.0 * PI;
    }
    while t0 > lo + 2.0 * PI {
        t0 -= 2.0 * PI;
    }
    if t0 > hi {
        // Outside the arc's range: nearer end (angular distance around).
        t0 = if (t0 - hi) < (lo + 2.0 * PI - t0) {
            hi
        } else {
            lo
        };
    }
    t0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gauss_legendre_integrates_polynomials() {
        for n in [2, 5, 10, 20] {
            let (x, w) = gauss_legendre(n);
            for k in 0..(2 * n) {
                let q: f64 = x.iter().zip(w).map(|(x, w)| w * x.powi(k as i32)).sum();
                let exact = if k % 2 == 1 {
                    0.0
                } else {
                    2.0 / (k as f64 + 1.0)
                };
                assert!((q - exact).abs() < 1e-13, "n {n} k {k}");
            }
        }
    }

    #[test]
    fn graded_edges_cover_interval() {
        let mut e = Vec::new();
        graded_edges(-1.0, 2.0, 0.3, 1e-6, 0.5, &mut e);
        assert_eq!(e[0], -1.0);
        assert_eq!(*e.last().unwrap(), 2.0);
        assert!(
            e.windows(2)
                .all(|w| w[1] > w[0] && w[1] - w[0] <= 0.5 + 1e-15)
        );
    }
}
