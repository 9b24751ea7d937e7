//! Exact minimum normal force for a required friction wrench.
//!
//! `f_n* = max_η (w·η) / (μ h(η))` (see the module docs). In scaled twist
//! coordinates `ζ = (v_x, v_y, R ω)` (and scaled wrench `(f_x, f_y, τ/R)`),
//! this is the convex problem `min h(ζ)` on the plane `w·ζ = 1`, with
//! `f_n* = 1/(μ h_min)`. `h` is convex and positively homogeneous, so the
//! 2-D Newton iteration on the plane (analytic Hessian, backtracking on `h`)
//! has a unique minimiser and converges in a handful of steps; a warm start
//! from the previous answer's slip twist usually needs two or three.

use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use super::pressure::PressureField;
use super::wrench::{QuadSettings, evaluate};
use super::{Error, Twist, Wrench, positive};

/// Settings of the exact minimum.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MinSettings {
    /// Quadrature of the sliding power (default [`QuadSettings::default`]).
    pub quad: QuadSettings,
    /// Newton iterations at most (default 60).
    pub max_iterations: usize,
    /// Stop when the Newton step is below `step_tolerance·|ζ|` (default 1e-10).
    pub step_tolerance: f64,
}

impl Default for MinSettings {
    fn default() -> Self {
        Self {
            quad: QuadSettings::default(),
            max_iterations: 60,
            step_tolerance: 1e-10,
        }
    }
}

impl MinSettings {
    /// Check the settings; the error names the field.
    pub fn validate(&self) -> Result<(), Error> {
        self.quad.validate()?;
        positive("max_iterations", self.max_iterations as f64)?;
        positive("step_tolerance", self.step_tolerance)?;
        Ok(())
    }
}

/// Result of [`min_normal_force`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MinForce {
    /// Minimum normal force f_n* that transmits the wrench, N
    /// (`inf` if no normal force can, e.g. torsion on a single point).
    pub f_n: f64,
    /// Incipient slip twist of the object relative to the pad, normalised to
    /// `|v|² + (R ω)² = 1` (zero for a zero wrench).
    pub twist: Twist,
    /// Centre of rotation of the slip twist in the pad frame, m (`None` for a
    /// pure translation).
    pub cor: Option<[f64; 2]>,
    /// Sliding-power evaluations used.
    pub evaluations: usize,
    /// Whether the Newton iteration met its tolerance.
    pub converged: bool,
}

/// Exact minimum normal force for the friction wrench `w` with default
/// settings; `warm` is a previous answer's [`MinForce::twist`].
pub fn min_normal_force(
    field: &PressureField,
    w: &Wrench,
    mu: f64,
    warm: Option<Twist>,
) -> Result<MinForce, Error> {
    min_normal_force_with(field, w, mu, warm, &MinSettings::default())
}

/// [`min_normal_force`] with explicit settings.
pub fn min_normal_force_with(
    field: &PressureField,
    w: &Wrench,
    mu: f64,
    warm: Option<Twist>,
    settings: &MinSettings,
) -> Result<MinForce, Error> {
    super::in_range("mu", mu, super::MU_RANGE)?;
    // The field names are built only for an error (this runs a few hundred
    // times per plan).
    if !(w.fx.is_finite() && w.fy.is_finite() && w.tau.is_finite()) {
        w.validate("wrench")?;
    }
    let r = field.radius();
    let wz = Vector3::new(w.fx, w.fy, w.tau / r);
    let wn = wz.norm();
    if wn == 0.0 {
        return Ok(MinForce {
            f_n: 0.0,
            twist: Twist::new(0.0, 0.0, 0.0),
            cor: None,
            evaluations: 0,
            converged: true,
        });
    }
    let u = wz / wn;
    // Orthonormal basis of the plane's directions.
    let e = if u.x.abs() < 0.6 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let b1 = (e - u * u.dot(&e)).normalize();
    let b2 = u.cross(&b1);
    let s = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 1.0 / r));
    let to_xi = |z: &Vector3<f64>| s * z;

    let mut zeta = u / wn;
    if let Some(t) = warm {
        // η = −slip twist, in scaled coordinates.
        let z = -Vector3::new(t.vx, t.vy, t.omega * r);
        let d = wz.dot(&z);
        if z.iter().all(|c| c.is_finite()) && d > 1e-9 * z.norm() * wn {
            zeta = z / d;
        }
    }
    let quad = &settings.quad;
    let mut ev = evaluate(field, &to_xi(&zeta), quad);
    let mut evaluations = 1;
    let mut converged = false;
    for _ in 0..settings.max_iterations {
        let gz = s * ev.grad;
        let hz = s * ev.hess * s;
        let g2 = Vector2::new(b1.dot(&gz), b2.dot(&gz));
        let hb1 = hz * b1;
        let hb2 = hz * b2;
        let h2 = Matrix2::new(b1.dot(&hb1), b1.dot(&hb2), b2.dot(&hb1), b2.dot(&hb2));
        let zn = zeta.norm();
        let det = h2.determinant();
        let mut dz = if det > 0.0 && h2[(0, 0)] > 0.0 {
            -(h2.try_inverse().unwrap_or_else(Matrix2::identity) * g2)
        } else {
            -g2 * (zn * zn / ev.h.max(1e-300))
        };
        // Keep steps within a few |ζ| (the plane's scale).
        let dn = dz.norm();
        if dn > 4.0 * zn {
            dz *= 4.0 * zn / dn;
        }
        if dz.norm() <= settings.step_tolerance * zn {
            converged = true;
            break;
        }
        let slope = g2.dot(&dz);
        if slope.abs() <= 1e-13 * ev.h {
            // Predicted decrease below the rounding of h: a line search can
            // no longer judge the step; take the Newton step and stop.
            zeta += b1 * dz.x + b2 * dz.y;
            ev = evaluate(field, &to_xi(&zeta), quad);
            evaluations += 1;
            converged = true;
            break;
        }
        let mut alpha = 1.0;
        let mut accepted = false;
        for _ in 0..40 {
            let cand = zeta + (b1 * dz.x + b2 * dz.y) * alpha;
            let ec = evaluate(field, &to_xi(&cand), quad);
            evaluations += 1;
            if ec.h <= ev.h + 1e-4 * alpha * slope.min(0.0) {
                zeta = cand;
                ev = ec;
                accepted = true;
                break;
            }
            alpha *= 0.5;
        }
        if !accepted {
            // No decrease possible at machine precision: at the minimum.
            converged = true;
            break;
        }
        if (alpha * dz.norm()) <= settings.step_tolerance * zn {
            converged = true;
            break;
        }
    }
    // A degenerate field (e.g. a single point force) can have h → 0 on the
    // plane: no normal force transmits w. h ≥ c |ζ| with c of order 1 for
    // any field with area, so 1e-9 is far below every physical case.
    let f_n = if ev.h > 1e-9 * zeta.norm() {
        1.0 / (mu * ev.h)
    } else {
        f64::INFINITY
    };
    let zs = -zeta / zeta.norm();
    let twist = Twist::new(zs.x, zs.y, zs.z / r);
    Ok(MinForce {
        f_n,
        twist,
        cor: twist.cor().map(|c| [c.x, c.y]),
        evaluations,
        converged,
    })
}

/// Brute-force lower bound on f_n*: the maximum of `(w·η)/(μ h(η))` over
/// `n` twists spread evenly (Fibonacci lattice) over the unit sphere of
/// scaled twists `(v_x, v_y, R ω)`. Used by tests and `limit-curve` checks.
pub fn brute_force_normal_force(
    field: &PressureField,
    w: &Wrench,
    mu: f64,
    n: usize,
) -> Result<f64, Error> {
    super::in_range("mu", mu, super::MU_RANGE)?;
    w.validate("wrench")?;
    let r = field.radius();
    let wz = Vector3::new(w.fx, w.fy, w.tau / r);
    let quad = QuadSettings::default();
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let mut best: f64 = 0.0;
    for i in 0..n {
        let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
        let rho = (1.0 - z * z).sqrt();
        let a = golden * i as f64;
        let zeta = Vector3::new(rho * a.cos(), rho * a.sin(), z);
        let num = wz.dot(&zeta);
        if num <= 0.0 {
            continue;
        }
        let xi = Vector3::new(zeta.x, zeta.y, zeta.z / r);
        let h = evaluate(field, &xi, &quad).h;
        best = best.max(num / (mu * h));
    }
    Ok(best)
}
