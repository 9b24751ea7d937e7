//! The limit surface of the uniform disk in closed form, and its exact
//! minimum normal force.
//!
//! A uniform pressure on a disk of radius R sliding with a rotation about a
//! centre of rotation (CoR) at distance `k R` from the pad centre transmits,
//! per unit μ·f_n, a friction force `F̂(k)` perpendicular to the CoR's
//! direction and a moment about the pad centre `R M̂(k)` (derivation in
//! docs/contact.md → *The uniform disk in closed form*):
//!
//! * CoR inside (`k ≤ 1`, modulus k): `F̂ = (4/π) k I`, `M̂ = (4/3π) J`;
//! * CoR outside (`k > 1`, modulus m = 1/k): `F̂ = (4/π) I`,
//!   `M̂ = (4/3π) m L`;
//!
//! with `I = ∫ cos²φ Δ`, `J = ∫ Δ³`, `L = ∫ cos⁴φ / Δ` over `[0, π/2]`,
//! `Δ = √(1 − m² sin²φ)`. They are written here through
//! `A = ∫ sin²φ / Δ`, `B = ∫ cos²φ / Δ` and `C = ∫ sin²φ cos²φ / Δ`
//! (hypergeometric series for m² < 0.3, Carlson's `R_D` above) with
//! non-negative coefficients only, so none of
//! them cancels at a CoR near the centre or far away (the Legendre forms
//! in K and E lose `log10(1/m²)` digits there). Limits: `F̂(0) = 0`,
//! `M̂(0) = 2/3`, `F̂(1) = 8/(3π)`, `M̂(1) = 8/(9π)`, `F̂(∞) = 1`, `M̂(∞) = 0`;
//! the envelope identity `M̂′ = −k F̂′` holds.
//!
//! The minimum normal force of a wrench `(f, τ)` is the limit surface's
//! scale at which the wrench lies on it: the CoR is on the line through the
//! centre perpendicular to `f` where `M̂/F̂ = |τ|/(|f| R)`. The ratio
//! falls monotonically from ∞ to 0 with k, so a safeguarded Newton iteration
//! in `ln k` finds it, and `f_n = (|f| k + |τ|/R) / (μ (k F̂ + M̂))` is the
//! dual objective at that CoR, stationary there: an error δ in `ln k`
//! changes f_n by O(δ²).

use std::f64::consts::PI;

use nalgebra::Vector2;

use super::minimum::MinForce;
use super::{Twist, Wrench};

/// Carlson's `R_D(x, y, z)` (symmetric in x and y; duplication, stopped
/// when the arguments agree to 1e-3, where the series' error is ~1e-18;
/// measured ≤ 5e-16 relative, for non-negative x, y with at most one zero
/// and z > 0).
fn carlson_rd(x: f64, y: f64, z: f64) -> f64 {
    let (mut x, mut y, mut z) = (x, y, z);
    let mut sum = 0.0;
    let mut fac = 1.0;
    for _ in 0..100 {
        let a = (x + y + 3.0 * z) / 5.0;
        let (dx, dy) = (1.0 - x / a, 1.0 - y / a);
        let dz = -(dx + dy) / 3.0;
        if dx.abs().max(dy.abs()).max(dz.abs()) < 1e-3 {
            let xy = dx * dy;
            let z2 = dz * dz;
            let e2 = xy - 6.0 * z2;
            let e3 = (3.0 * xy - 8.0 * z2) * dz;
            let e4 = 3.0 * (xy - z2) * z2;
            let e5 = xy * z2 * dz;
            let series = 1.0 - 3.0 * e2 / 14.0 + e3 / 6.0 + 9.0 * e2 * e2 / 88.0
                - 3.0 * e4 / 22.0
                - 9.0 * e2 * e3 / 52.0
                + 3.0 * e5 / 26.0;
            return 3.0 * sum + fac * series / (a * a.sqrt());
        }
        let (sx, sy, sz) = (x.sqrt(), y.sqrt(), z.sqrt());
        let l = sx * sy + sy * sz + sz * sx;
        sum += fac / (sz * (z + l));
        fac /= 4.0;
        x = (x + l) / 4.0;
        y = (y + l) / 4.0;
        z = (z + l) / 4.0;
    }
    f64::NAN
}

/// The three integrals over `φ ∈ [0, π/2]` at parameter `n = m²` (`0 ≤ n < 1`)
/// with `Δ = √(1 − n sin²φ)`: `A = ∫ sin²/Δ`, `B = ∫ cos²/Δ`,
/// `C = ∫ sin² cos²/Δ`; `kp2 = 1 − n` is passed in exactly.
#[derive(Debug, Clone, Copy)]
struct Integrals {
    /// `(1 − n) A`, which stays finite as n → 1 (A itself grows like ln).
    kp2_a: f64,
    b: f64,
    c: f64,
}

/// Below this n, the three integrals by their hypergeometric series (terms
/// falling like nʲ: 31 of them at the threshold, 2–4 for a CoR beyond 10 R
/// or within R/10 of the centre); above, A and B by Carlson's `R_D` and C
/// by `(B − (1 − n) A) / (3n)`, which loses less than one digit there.
const SERIES_BELOW: f64 = 0.3;

/// `₂F₁(a, b; c; n)` by its series, for `0 ≤ n ≤ SERIES_BELOW`.
fn hypergeometric(a: f64, b: f64, c: f64, n: f64) -> f64 {
    let mut term = 1.0;
    let mut sum = 1.0;
    let mut j = 0.0;
    while term > 1e-17 * sum {
        term *= (a + j) * (b + j) / ((c + j) * (1.0 + j)) * n;
        sum += term;
        j += 1.0;
    }
    sum
}

fn integrals(n: f64, kp2: f64) -> Integrals {
    if kp2 <= 0.0 {
        // m = 1: A diverges, (1 − n) A → 0, B = ∫ cos = 1, C = ∫ sin² cos = 1/3.
        return Integrals {
            kp2_a: 0.0,
            b: 1.0,
            c: 1.0 / 3.0,
        };
    }
    if n < SERIES_BELOW {
        // A = (π/4) ₂F₁(½, 3/2; 2; n), B = (π/4) ₂F₁(½, ½; 2; n),
        // C = (π/16) ₂F₁(½, 3/2; 3; n) (Euler's integral in t = sin²φ).
        let a = PI / 4.0 * hypergeometric(0.5, 1.5, 2.0, n);
        return Integrals {
            kp2_a: kp2 * a,
            b: PI / 4.0 * hypergeometric(0.5, 0.5, 2.0, n),
            c: PI / 16.0 * hypergeometric(0.5, 1.5, 3.0, n),
        };
    }
    let a = carlson_rd(0.0, kp2, 1.0) / 3.0;
    let b = kp2 * carlson_rd(0.0, 1.0, kp2) / 3.0;
    Integrals {
        kp2_a: kp2 * a,
        b,
        c: (b - kp2 * a) / (3.0 * n),
    }
}

/// The uniform disk's limit surface at a CoR `k R` from the centre, per
/// unit μ f_n: the friction force `F̂`, its moment about the centre over R,
/// `M̂`, and `dF̂/dk` (`dM̂/dk = −k dF̂/dk`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiskPoint {
    /// `F̂(k)`.
    pub force: f64,
    /// `M̂(k)`.
    pub moment: f64,
    /// `dF̂/dk`.
    pub dforce: f64,
}

/// [`DiskPoint`] at `k ≥ 0` (`k = ∞` is pure translation).
pub fn disk_point(k: f64) -> DiskPoint {
    if k.is_infinite() {
        return DiskPoint {
            force: 1.0,
            moment: 0.0,
            dforce: 0.0,
        };
    }
    if k <= 1.0 {
        let n = k * k;
        let kp2 = (1.0 - k) * (1.0 + k);
        let s = integrals(n, kp2);
        let i = (2.0 * s.b + s.kp2_a) / 3.0;
        let j = ((3.0 - n) * s.b + (3.0 - 2.0 * n) * s.kp2_a) / 3.0;
        DiskPoint {
            force: 4.0 / PI * k * i,
            moment: 4.0 / (3.0 * PI) * j,
            dforce: 4.0 / PI * (i - n * s.c),
        }
    } else {
        let m = 1.0 / k;
        let n = m * m;
        // 1 − m² from k itself near the rim (1/k rounds), from m far out
        // (k² would overflow).
        let kp2 = if k < 2.0 {
            (k - 1.0) * (k + 1.0) / (k * k)
        } else {
            (1.0 - m) * (1.0 + m)
        };
        let s = integrals(n, kp2);
        let i = (2.0 * s.b + s.kp2_a) / 3.0;
        DiskPoint {
            force: 4.0 / PI * i,
            moment: 4.0 / (3.0 * PI) * m * (s.b - s.c),
            dforce: 4.0 / PI * m * n * s.c,
        }
    }
}

/// Newton iterations at most (bisection steps count too).
const MAX_ITERATIONS: usize = 60;
/// Stop when the Newton step in `ln k` is below this: f_n is then exact to
/// O(1e-20) relative.
const STEP_TOLERANCE: f64 = 1e-10;
/// Beyond this `|ln k|` of the asymptotic start (k > 1.2e6 or < 8.3e-7)
/// the start is the root: the asymptotes are off by O(k⁻²) (or O(k²)) in
/// ln k there, 1e-12, which moves the stationary f_n by far less than
/// round-off.
const ASYMPTOTIC: f64 = 14.0;
/// A previous answer's CoR is the start only near the rim (`k` in
/// 0.05..20, where the asymptotes are rough) and within this of the
/// asymptotic start in ln k; otherwise it would be a worse start.
const WARM_WINDOW: f64 = 3.0;
/// The largest Newton step in ln k while the root is not yet bracketed.
const MAX_OPEN_STEP: f64 = 2.0;

/// Exact minimum normal force of the wrench `w` on the uniform disk of
/// radius `r` with friction coefficient `mu` (checked by the caller),
/// warm-started from a previous answer's slip twist. `evaluations` counts
/// the limit surface's closed-form evaluations in the root search (none for
/// a pure force or a pure moment).
pub fn min_normal_force(r: f64, w: &Wrench, mu: f64, warm: Option<Twist>) -> MinForce {
    let f = w.fx.hypot(w.fy);
    let t = w.tau.abs() / r;
    let s = if w.tau < 0.0 { -1.0 } else { 1.0 };
    if f == 0.0 && t == 0.0 {
        return MinForce::zero();
    }
    let (k, p, evaluations, converged) = if t == 0.0 {
        (f64::INFINITY, disk_point(f64::INFINITY), 0, true)
    } else if f == 0.0 {
        (0.0, disk_point(0.0), 0, true)
    } else {
        solve_ratio(f, t, warm, r)
    };
    // At the root f_n is stationary in ln k: the last evaluated point, within
    // STEP_TOLERANCE of it, gives f_n to O(STEP_TOLERANCE²). Beyond the rim
    // divided through by k (no overflow; k = ∞ gives f/μ).
    let f_n = if k <= 1.0 {
        (f * k + t) / (mu * (k * p.force + p.moment))
    } else {
        (f + t / k) / (mu * (p.force + p.moment / k))
    };
    // The slip twist −η*, η* = (k R f̂, s) normalised to |v|² + (R ω)² = 1:
    // v = −(k/√(1+k²)) f̂, ω = −s/(R √(1+k²)).
    let (along, turn) = if k.is_infinite() {
        (1.0, 0.0)
    } else {
        let norm = k.hypot(1.0);
        (k / norm, 1.0 / norm)
    };
    let (ux, uy) = if f > 0.0 {
        (w.fx / f, w.fy / f)
    } else {
        (0.0, 0.0)
    };
    // 0 − x, not −x: a force along one axis gives +0, not −0, for the
    // other component (and its CoR coordinate).
    let twist = Twist::new(0.0 - along * ux, 0.0 - along * uy, 0.0 - s * turn / r);
    MinForce {
        f_n,
        twist,
        // + 0: a CoR on an axis has +0, not −0, off it (the division by ω
        // keeps the sign of zero).
        cor: twist.cor().map(|c| [c.x + 0.0, c.y + 0.0]),
        evaluations,
        converged,
    }
}

/// The CoR distance k (in R) where `M̂/F̂ = t/f` (f, t > 0): Newton in
/// `u = ln k` on `G = f M̂ − t F̂` (decreasing in k, positive at 0, negative
/// at ∞), at most [`MAX_OPEN_STEP`] while the root is not bracketed, then
/// inside the bracket its signs give, bisected when a step leaves it.
/// Returns the last evaluated k and its point, the evaluations and whether
/// the step tolerance was met.
fn solve_ratio(f: f64, t: f64, warm: Option<Twist>, r: f64) -> (f64, DiskPoint, usize, bool) {
    // Scaled to the larger of the two (G's sign and root do not change, and
    // f k + t cannot overflow), the ratio taken in logarithms (t/f could).
    let scale = f.max(t);
    let (f, t) = (f / scale, t / scale);
    let ln_ratio = t.ln() - f.ln();
    // Cold start from the asymptotes: M̂/F̂ ≈ 1/(4k) far out, 2/(3k) near
    // the centre; 1/3 at the rim.
    let start = if ln_ratio < (1.0f64 / 3.0).ln() {
        -(4.0f64.ln()) - ln_ratio
    } else {
        (2.0f64 / 3.0).ln() - ln_ratio
    };
    if start.abs() > ASYMPTOTIC {
        let k = start.exp();
        return (k, disk_point(k), 1, true);
    }
    let mut u = start;
    if let Some(tw) = warm
        && let Some(c) = tw.cor()
    {
        let uw = (Vector2::new(c.x, c.y).norm() / r).ln();
        let near_rim = (0.05f64.ln()..=20.0f64.ln()).contains(&start);
        if near_rim && (uw - start).abs() < WARM_WINDOW {
            u = uw;
        }
    }
    let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
    for it in 1..=MAX_ITERATIONS {
        let k = u.exp();
        let p = disk_point(k);
        let g = f * p.moment - t * p.force;
        if g > 0.0 {
            lo = u;
        } else if g < 0.0 {
            hi = u;
        } else {
            return (k, p, it, true);
        }
        let slope = -k * (f * k + t) * p.dforce;
        let mut newton = if slope < 0.0 { -g / slope } else { f64::NAN };
        if newton.abs() < STEP_TOLERANCE {
            return (k, p, it, true);
        }
        if !(lo.is_finite() && hi.is_finite()) {
            newton = newton.clamp(-MAX_OPEN_STEP, MAX_OPEN_STEP);
        }
        let mut next = u + newton;
        if !(next >= lo && next <= hi) {
            next = match (lo.is_finite(), hi.is_finite()) {
                (true, true) => 0.5 * (lo + hi),
                (true, false) => lo + MAX_OPEN_STEP,
                _ => hi - MAX_OPEN_STEP,
            };
        }
        if (next - u).abs() < STEP_TOLERANCE {
            // A bisection of a bracket this narrow: as converged.
            return (k, p, it, true);
        }
        u = next;
    }
    let k = u.exp();
    (k, disk_point(k), MAX_ITERATIONS + 1, false)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ∫₀^{π/2} g(φ) dφ by composite Gauss–Legendre (5 points on each of
    /// 400 panels): the reference for smooth integrands (m ≤ 0.99).
    fn reference(g: impl Fn(f64) -> f64) -> f64 {
        let x = [
            0.0,
            -0.538_469_310_105_683_1,
            0.538_469_310_105_683_1,
            -0.906_179_845_938_664,
            0.906_179_845_938_664,
        ];
        let w = [
            0.568_888_888_888_888_9,
            0.478_628_670_499_366_5,
            0.478_628_670_499_366_5,
            0.236_926_885_056_189_1,
            0.236_926_885_056_189_1,
        ];
        let panels = 400;
        let h = PI / 2.0 / panels as f64;
        let mut sum = 0.0;
        for p in 0..panels {
            let c = (p as f64 + 0.5) * h;
            for (xi, wi) in x.iter().zip(w) {
                sum += wi * g(c + 0.5 * h * xi) * 0.5 * h;
            }
        }
        sum
    }

    /// Carlson's `R_F(x, y, z)` (duplication), for the test of K below.
    fn carlson_rf(x: f64, y: f64, z: f64) -> f64 {
        let (mut x, mut y, mut z) = (x, y, z);
        for _ in 0..100 {
            let a = (x + y + z) / 3.0;
            let (dx, dy) = (1.0 - x / a, 1.0 - y / a);
            let dz = -(dx + dy);
            if dx.abs().max(dy.abs()).max(dz.abs()) < 1e-3 {
                let e2 = dx * dy - dz * dz;
                let e3 = dx * dy * dz;
                return (1.0 - e2 / 10.0 + e3 / 14.0 + e2 * e2 / 24.0 - 3.0 * e2 * e3 / 44.0)
                    / a.sqrt();
            }
            let (sx, sy, sz) = (x.sqrt(), y.sqrt(), z.sqrt());
            let l = sx * sy + sy * sz + sz * sx;
            x = (x + l) / 4.0;
            y = (y + l) / 4.0;
            z = (z + l) / 4.0;
        }
        f64::NAN
    }

    #[test]
    fn carlson_functions_match_their_published_values() {
        // Carlson (1995), Numer. Algorithms 10, test values (13 digits).
        let close = |a: f64, b: f64| (a - b).abs() < 1e-13 * b;
        assert!(close(carlson_rf(1.0, 2.0, 0.0), 1.311_028_777_146_1));
        assert!(close(carlson_rf(2.0, 3.0, 4.0), 0.584_082_841_677_15));
        assert!(close(carlson_rd(0.0, 2.0, 1.0), 1.797_210_352_103_4));
        assert!(close(carlson_rd(2.0, 3.0, 4.0), 0.165_105_272_942_61));
        // K(1/√2) = Γ(1/4)²/(4√π) = R_F(0, 1/2, 1).
        assert!(close(carlson_rf(0.0, 0.5, 1.0), 1.854_074_677_301_372));
    }

    #[test]
    fn the_integrals_match_quadrature_on_both_sides_of_the_series_threshold() {
        for m in [0.0, 1e-4, 0.1, 0.5, 0.547, 0.548, 0.8, 0.95, 0.99] {
            let n: f64 = m * m;
            let delta = |p: f64| (1.0 - n * p.sin().powi(2)).sqrt();
            let s = integrals(n, (1.0 - m) * (1.0 + m));
            let a = reference(|p| p.sin().powi(2) / delta(p));
            let b = reference(|p| p.cos().powi(2) / delta(p));
            let c = reference(|p| (p.sin() * p.cos()).powi(2) / delta(p));
            assert!((s.kp2_a - (1.0 - n) * a).abs() < 1e-14, "m {m}: A");
            assert!((s.b - b).abs() < 1e-14, "m {m}: B {} vs {b}", s.b);
            assert!((s.c - c).abs() < 1e-14, "m {m}: C {} vs {c}", s.c);
        }
    }

    #[test]
    fn the_disk_point_has_its_limits_and_is_continuous_at_the_rim() {
        let p0 = disk_point(0.0);
        assert_eq!(p0.force, 0.0);
        assert!((p0.moment - 2.0 / 3.0).abs() < 1e-15);
        let p1 = disk_point(1.0);
        assert!((p1.force - 8.0 / (3.0 * PI)).abs() < 1e-15);
        assert!((p1.moment - 8.0 / (9.0 * PI)).abs() < 1e-15);
        let (a, b) = (disk_point(1.0 - 1e-12), disk_point(1.0 + 1e-12));
        assert!((a.force - b.force).abs() < 1e-10 && (a.moment - b.moment).abs() < 1e-10);
        assert!(
            (a.dforce - b.dforce).abs() < 1e-8,
            "{} {}",
            a.dforce,
            b.dforce
        );
        let far = disk_point(1e6);
        assert!((far.force - 1.0).abs() < 1e-12 && (far.moment - 0.25e-6).abs() < 1e-15);
    }

    #[test]
    fn the_derivative_and_the_envelope_identity_hold_by_finite_differences() {
        // dF̂/dk against a central difference (h = 1e-4 k: truncation ~1e-8,
        // round-off ~1e-12 relative), and dM̂/dk = −k dF̂/dk (the limit
        // surface's envelope property), both to 1e-6 relative: dF̂/dk spans
        // 1.3 (centre) to 9e-6 (k = 30), so an absolute bound would not see
        // a wrong far-field derivative.
        for k in [0.05, 0.3, 0.7, 0.98, 1.02, 1.5, 4.0, 30.0, 300.0] {
            let h = 1e-4 * k;
            let (a, b, p) = (disk_point(k - h), disk_point(k + h), disk_point(k));
            let df = (b.force - a.force) / (2.0 * h);
            let dm = (b.moment - a.moment) / (2.0 * h);
            assert!(
                (df - p.dforce).abs() < 1e-6 * p.dforce.abs(),
                "k {k}: {df} vs {}",
                p.dforce
            );
            assert!(
                (dm + k * p.dforce).abs() < 1e-6 * dm.abs(),
                "k {k}: {dm} vs {}",
                -k * p.dforce
            );
        }
    }

    #[test]
    fn the_disk_point_is_the_integral_over_the_disk() {
        // Midpoint sum over a 600 × 1200 polar grid about the pad centre
        // (R = 1, unit normal force) of the slip direction field of a
        // rotation about (0, −k): its force's magnitude and its moment
        // about the centre, each within 1e-4 of F̂ and M̂.
        for k in [0.0, 0.4, 1.0, 2.5] {
            let (nr, nt) = (600usize, 1200usize);
            let (mut fx, mut fy, mut mz) = (0.0, 0.0, 0.0);
            for i in 0..nr {
                let rho = (i as f64 + 0.5) / nr as f64;
                for j in 0..nt {
                    let th = 2.0 * PI * (j as f64 + 0.5) / nt as f64;
                    let (x, y) = (rho * th.cos(), rho * th.sin());
                    // ω = 1 about c = (0, −k): v = ẑ × (x − c) = (−(y + k), x).
                    let (vx, vy) = (-(y + k), x);
                    let vn = vx.hypot(vy);
                    if vn == 0.0 {
                        continue;
                    }
                    let da = rho / nr as f64 * 2.0 * PI / nt as f64 / PI;
                    fx += vx / vn * da;
                    fy += vy / vn * da;
                    mz += (x * vy - y * vx) / vn * da;
                }
            }
            let p = disk_point(k);
            assert!(
                (fx.hypot(fy) - p.force).abs() < 1e-4,
                "k {k}: F {} vs {}",
                fx.hypot(fy),
                p.force
            );
            assert!(
                (mz - p.moment).abs() < 1e-4,
                "k {k}: M {mz} vs {}",
                p.moment
            );
        }
    }
}
