//! Exact minimum normal force for a required friction wrench.
//!
//! `f_n* = max_η (w·η) / (μ h(η))` (see the module docs). For the uniform
//! disk it is solved in closed form ([`super::uniform`]); for every other
//! field, in scaled twist coordinates `ζ = (v_x, v_y, R ω)` (and scaled
//! wrench `(f_x, f_y, τ/R)`), as the convex problem `min h(ζ)` on the plane
//! `w·ζ = 1`, with `f_n* = 1/(μ h_min)`. `h` is convex and positively
//! homogeneous, so the 2-D Newton iteration on the plane (analytic Hessian,
//! backtracking on `h`) has a unique minimiser and converges in a handful
//! of steps; a warm start from the previous answer's slip twist usually
//! needs two or three.

use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use super::pressure::PressureField;
use super::wrench::{PowerEval, QuadSettings, evaluate};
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
    /// Sliding-power evaluations used (for the uniform disk, closed-form
    /// evaluations of its limit surface).
    pub evaluations: usize,
    /// Whether the Newton iteration met its tolerance.
    pub converged: bool,
}

impl MinForce {
    /// The answer for a zero wrench: no normal force, no slip.
    pub fn zero() -> Self {
        Self {
            f_n: 0.0,
            twist: Twist::new(0.0, 0.0, 0.0),
            cor: None,
            evaluations: 0,
            converged: true,
        }
    }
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

/// [`min_normal_force`] with explicit settings. The uniform disk is solved
/// in closed form ([`super::uniform`]; `settings` does not apply to it),
/// every other field by Newton on quadratures
/// ([`min_normal_force_by_quadrature`]).
pub fn min_normal_force_with(
    field: &PressureField,
    w: &Wrench,
    mu: f64,
    warm: Option<Twist>,
    settings: &MinSettings,
) -> Result<MinForce, Error> {
    if field.is_uniform_disk() {
        check_inputs(w, mu)?;
        return Ok(super::uniform::min_normal_force(
            field.radius(),
            w,
            mu,
            warm,
        ));
    }
    min_normal_force_by_quadrature(field, w, mu, warm, settings)
}

/// μ in range and a finite wrench.
fn check_inputs(w: &Wrench, mu: f64) -> Result<(), Error> {
    super::in_range("mu", mu, super::MU_RANGE)?;
    // The field names are built only for an error (this runs a few hundred
    // times per plan).
    if !(w.fx.is_finite() && w.fy.is_finite() && w.tau.is_finite()) {
        w.validate("wrench")?;
    }
    Ok(())
}

/// The exact minimum by Newton on the sliding power's quadratures for any
/// field, the uniform disk included: the general method, which
/// [`min_normal_force_with`] uses for every field but the uniform disk
/// (kept callable for the uniform disk to compare the two).
pub fn min_normal_force_by_quadrature(
    field: &PressureField,
    w: &Wrench,
    mu: f64,
    warm: Option<Twist>,
    settings: &MinSettings,
) -> Result<MinForce, Error> {
    check_inputs(w, mu)?;
    let r = field.radius();
    let wz = Vector3::new(w.fx, w.fy, w.tau / r);
    let wn = wz.norm();
    if wn == 0.0 {
        return Ok(MinForce::zero());
    }
    let plane = Plane::new(wz / wn, r);
    let zeta = start(&plane, wz, wn, warm, r);
    let d = descend(field, &plane, zeta, settings);
    // A degenerate field (e.g. a single point force) can have h → 0 on the
    // plane: no normal force transmits w. h ≥ c |ζ| with c of order 1 for
    // any field with area, so 1e-9 is far below every physical case.
    let f_n = if d.ev.h > 1e-9 * d.zeta.norm() {
        1.0 / (mu * d.ev.h)
    } else {
        f64::INFINITY
    };
    let zs = -d.zeta / d.zeta.norm();
    let twist = Twist::new(zs.x, zs.y, zs.z / r);
    Ok(MinForce {
        f_n,
        twist,
        cor: twist.cor().map(|c| [c.x, c.y]),
        evaluations: d.evaluations,
        converged: d.converged,
    })
}

/// The plane w·ζ = 1 of scaled twists ζ = (v_x, v_y, R ω) the minimum is
/// searched on: its unit normal `u`, an orthonormal pair (b1, b2) in it,
/// and the scaling `s` from ζ to the twist ξ = (v_x, v_y, ω).
struct Plane {
    u: Vector3<f64>,
    b1: Vector3<f64>,
    b2: Vector3<f64>,
    s: Matrix3<f64>,
}

impl Plane {
    fn new(u: Vector3<f64>, r: f64) -> Self {
        let e = if u.x.abs() < 0.6 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        let b1 = (e - u * u.dot(&e)).normalize();
        let b2 = u.cross(&b1);
        let s = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 1.0 / r));
        Self { u, b1, b2, s }
    }

    #[inline]
    fn to_xi(&self, z: &Vector3<f64>) -> Vector3<f64> {
        self.s * z
    }

    /// The point ζ + b1 dz.x + b2 dz.y, `alpha` along the step.
    #[inline]
    fn along(&self, zeta: &Vector3<f64>, dz: &Vector2<f64>, alpha: f64) -> Vector3<f64> {
        zeta + (self.b1 * dz.x + self.b2 * dz.y) * alpha
    }
}

/// The start on the plane: the point nearest the origin, or the warm
/// start's slip twist scaled onto the plane when it lies on w's side.
fn start(plane: &Plane, wz: Vector3<f64>, wn: f64, warm: Option<Twist>, r: f64) -> Vector3<f64> {
    let mut zeta = plane.u / wn;
    if let Some(t) = warm {
        // η = −slip twist, in scaled coordinates.
        let z = -Vector3::new(t.vx, t.vy, t.omega * r);
        let d = wz.dot(&z);
        if z.iter().all(|c| c.is_finite()) && d > 1e-9 * z.norm() * wn {
            zeta = z / d;
        }
    }
    zeta
}

/// Where [`descend`] stopped.
struct Descent {
    zeta: Vector3<f64>,
    ev: PowerEval,
    evaluations: usize,
    converged: bool,
}

/// h on the plane, counting its evaluations.
struct Objective<'a> {
    field: &'a PressureField,
    quad: &'a QuadSettings,
    evaluations: usize,
}

impl Objective<'_> {
    #[inline]
    fn at(&mut self, plane: &Plane, zeta: &Vector3<f64>) -> PowerEval {
        self.evaluations += 1;
        evaluate(self.field, &plane.to_xi(zeta), self.quad)
    }
}

/// Damped Newton on the plane: h(ζ) (the sliding power) is minimised over
/// the plane's two coordinates, with an Armijo backtracking line search.
fn descend(
    field: &PressureField,
    plane: &Plane,
    mut zeta: Vector3<f64>,
    settings: &MinSettings,
) -> Descent {
    let mut h = Objective {
        field,
        quad: &settings.quad,
        evaluations: 0,
    };
    let mut ev = h.at(plane, &zeta);
    let mut converged = false;
    for _ in 0..settings.max_iterations {
        let zn = zeta.norm();
        let (dz, g2) = newton_step(plane, &ev, zn);
        if dz.norm() <= settings.step_tolerance * zn {
            converged = true;
            break;
        }
        let slope = g2.dot(&dz);
        if slope.abs() <= 1e-13 * ev.h {
            // Predicted decrease below the rounding of h: a line search can
            // no longer judge the step; take the Newton step and stop.
            zeta += plane.b1 * dz.x + plane.b2 * dz.y;
            ev = h.at(plane, &zeta);
            converged = true;
            break;
        }
        let Some((alpha, cand, ec)) = line_search(&mut h, plane, &zeta, ev.h, &dz, slope) else {
            // No decrease possible at machine precision: at the minimum.
            converged = true;
            break;
        };
        zeta = cand;
        ev = ec;
        if (alpha * dz.norm()) <= settings.step_tolerance * zn {
            converged = true;
            break;
        }
    }
    Descent {
        zeta,
        ev,
        evaluations: h.evaluations,
        converged,
    }
}

/// Armijo backtracking from ζ along dz (halving, at most 40 tries): the
/// accepted step fraction, point and evaluation, or `None`.
fn line_search(
    h: &mut Objective<'_>,
    plane: &Plane,
    zeta: &Vector3<f64>,
    h0: f64,
    dz: &Vector2<f64>,
    slope: f64,
) -> Option<(f64, Vector3<f64>, PowerEval)> {
    let mut alpha = 1.0;
    for _ in 0..40 {
        let cand = plane.along(zeta, dz, alpha);
        let ec = h.at(plane, &cand);
        if ec.h <= h0 + 1e-4 * alpha * slope.min(0.0) {
            return Some((alpha, cand, ec));
        }
        alpha *= 0.5;
    }
    None
}

/// The Newton step on the plane's coordinates (a scaled gradient step when
/// the projected Hessian is not positive definite), kept within 4 |ζ|; and
/// the projected gradient.
#[inline]
fn newton_step(plane: &Plane, ev: &PowerEval, zn: f64) -> (Vector2<f64>, Vector2<f64>) {
    let (s, b1, b2) = (&plane.s, &plane.b1, &plane.b2);
    let gz = s * ev.grad;
    let hz = s * ev.hess * s;
    let g2 = Vector2::new(b1.dot(&gz), b2.dot(&gz));
    let hb1 = hz * b1;
    let hb2 = hz * b2;
    let h2 = Matrix2::new(b1.dot(&hb1), b1.dot(&hb2), b2.dot(&hb1), b2.dot(&hb2));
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
    (dz, g2)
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
