//! Limit-surface contact mechanics of a flat round gripping pad.
//!
//! # Conventions (read these before using any number from this module)
//!
//! * **Pad frame.** Origin at the centre of the pad's contact face, +z the
//!   pad normal pointing *into the object*, x/y in the face. All positions
//!   (CoP, centre of rotation) are pad-frame coordinates in metres.
//! * **Twist** `ξ = (v_x, v_y, ω)`: the planar velocity of the *object
//!   relative to the pad*; `v` is the velocity of the object's material point
//!   at the pad centre, `ω` (rad/s) the rotation rate about +z
//!   (counter-clockwise seen from the object, looking down −z is clockwise).
//!   A point `r` of the contact moves with `v(r) = v + ω ẑ × r`. The centre of
//!   rotation (CoR) is `(−v_y/ω, v_x/ω)`; `ω = 0` is pure translation.
//! * **Friction wrench** `w = (f_x, f_y, τ)`: the friction the pad applies
//!   *to the object*, force in pad-frame x/y (N) and moment about the pad-frame
//!   +z axis **through the pad centre** (N·m; not about the CoP). For an
//!   object sliding with twist ξ it is `f = −∫ μ p v̂ dA`,
//!   `τ = −∫ (r × v̂) μ p dA` (the paper's eqs. for f_t and τ).
//! * **Sliding power** at unit normal force and unit μ:
//!   `h(ξ) = ∫ p₁ |v_ξ| dA` with `∫ p₁ dA = 1`. The friction wrench is
//!   `−μ f_n ∇h(ξ)`; the limit surface at normal force f_n is its image over
//!   all twists and scales linearly with μ·f_n.
//! * **CoP and the sign of the moment.** A pressure field whose CoP is at `P`
//!   gives, in pure translation with friction force `f`, the moment
//!   `τ = P × f` (z-component `P_x f_y − P_y f_x`). A required moment of that
//!   same sign is "on the same side as the CoP" (the cheap case); the opposite
//!   sign is "opposed" (the expensive case the paper's rule gets wrong). With
//!   CoP on +x and friction along +y, τ > 0 is same-side, τ < 0 opposed.
//! * **Minimum normal force.** `w` is transmissible at normal force `f_n` iff
//!   `w·η ≤ μ f_n h(η)` for every twist η, so `f_n* = max_η (w·η)/(μ h(η))`.
//!   The maximiser η* satisfies `w = μ f_n* ∇h(η*)`; the object would start to
//!   slip with the twist `−η*` (reported as [`MinForce::twist`], normalised so
//!   that `|v|² + (R ω)² = 1`, and its CoR).
//!
//! # Pressure fields
//! Uniform, linear (tilted pad, given by its CoP, `|P| ≤ R/4`), clipped linear
//! (a rigid tilted pad pressing an elastic layer, `R/4 < |P| < R`: contact only
//! where it penetrates) and a general sampled field (point forces).
//! [`PressureField::from_cop`] picks linear or clipped from the CoP.
//!
//! # Entry points
//! * [`friction_wrench`], [`sliding_power`]: the limit surface of a field.
//! * [`min_normal_force`]: exact f_n* for a required wrench (Newton on the
//!   plane `w·ζ = 1`, warm-startable; the uniform disk in closed form,
//!   [`uniform`]).
//! * [`rules`]: the paper's closed forms and control lines, Howe–Cutkosky,
//!   edge contact.
//! * [`grasp::requirement`]: the two-pad requirement used by the planner and
//!   the executor.
//! * [`limit_curve`]: the f_x = 0 slice of the limit surface, the control
//!   lines against it ([`limit_curve::analyse`]) and its chart.

pub mod grasp;
pub mod limit_curve;
pub mod minimum;
pub mod pressure;
pub mod rules;
pub mod uniform;
pub mod wrench;

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

pub use minimum::{MinForce, MinSettings, min_normal_force, min_normal_force_with};
pub use pressure::{FieldKind, PressureField};
pub use wrench::{QuadSettings, friction_wrench, sliding_power};

/// Errors of the contact module; each names the offending parameter.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// A parameter that must be finite is NaN or infinite.
    #[error("{field} must be finite, got {value}")]
    NotFinite { field: String, value: f64 },
    /// A parameter that must be strictly positive is not (R, μ, mass scale...).
    #[error("{field} must be > 0, got {value}")]
    NotPositive { field: String, value: f64 },
    /// A normal force (or mass) that must be ≥ 0 is negative.
    #[error("{field} must be >= 0, got {value}")]
    Negative { field: String, value: f64 },
    /// A parameter outside its allowed range.
    #[error("{field} must be in {range}, got {value}")]
    OutOfRange {
        field: String,
        range: String,
        value: f64,
    },
    /// The centre of pressure is on or outside the pad edge.
    #[error("{field} = ({x}, {y}) m is not inside the pad (|CoP| = {norm} m, radius {radius} m)")]
    CopOutsidePad {
        field: String,
        x: f64,
        y: f64,
        norm: f64,
        radius: f64,
    },
    /// A sampled pressure field is empty, has a negative sample or zero total.
    #[error("{field}: {reason}")]
    BadField { field: String, reason: String },
    /// The two pad normals are not anti-parallel enough for a squeeze grasp.
    #[error(
        "pad normals are {angle_deg:.2}° away from anti-parallel (limit {limit_deg}°); a two-pad squeeze needs opposed pads"
    )]
    PadsNotOpposed { angle_deg: f64, limit_deg: f64 },
}

crate::check::value_checks!(Error);

/// Physical ranges the contact computations accept (docs/contact.md,
/// "Limits"): outside them the quadratures lose meaning long before they
/// overflow, so inputs are refused at the door.
pub const RADIUS_RANGE_M: (f64, f64) = (1e-4, 1.0);
/// Friction coefficient range.
pub const MU_RANGE: (f64, f64) = (1e-3, 10.0);
/// Largest mass, kg, and largest |gravity|, m/s², and |CoM|, m.
pub const MAX_MASS_KG: f64 = 1e3;
pub const MAX_GRAVITY: f64 = 100.0;
pub const MAX_COM_M: f64 = 10.0;

/// Check `v` is finite and within `[lo, hi]`.
pub(crate) fn in_range(field: &str, v: f64, (lo, hi): (f64, f64)) -> Result<f64, Error> {
    finite(field, v)?;
    if (lo..=hi).contains(&v) {
        Ok(v)
    } else {
        let num = |x: f64| {
            if x == 0.0 || (1e-3..1e4).contains(&x.abs()) {
                format!("{x}")
            } else {
                format!("{x:e}")
            }
        };
        Err(Error::OutOfRange {
            field: field.into(),
            range: format!("[{}, {}]", num(lo), num(hi)),
            value: v,
        })
    }
}

/// Check a CoP is finite and strictly inside a pad of radius `radius`.
pub(crate) fn cop_inside(field: &str, cop: &Vector2<f64>, radius: f64) -> Result<(), Error> {
    finite(&format!("{field}.x"), cop.x)?;
    finite(&format!("{field}.y"), cop.y)?;
    if cop.norm() >= radius {
        return Err(Error::CopOutsidePad {
            field: field.into(),
            x: cop.x,
            y: cop.y,
            norm: cop.norm(),
            radius,
        });
    }
    Ok(())
}

/// Planar twist of the object relative to the pad (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Twist {
    /// Velocity of the object point at the pad centre along pad x, m/s.
    pub vx: f64,
    /// Velocity of the object point at the pad centre along pad y, m/s.
    pub vy: f64,
    /// Rotation rate about the pad +z axis, rad/s.
    pub omega: f64,
}

impl Twist {
    /// A twist from its components.
    pub fn new(vx: f64, vy: f64, omega: f64) -> Self {
        Self { vx, vy, omega }
    }
    /// Rotation about the centre `cor` with rate `omega`.
    pub fn rotation_about(cor: Vector2<f64>, omega: f64) -> Self {
        // v(r) = v + ω ẑ×r vanishes at r = cor: v = −ω ẑ×cor = ω (cor_y, −cor_x).
        Self::new(omega * cor.y, -omega * cor.x, omega)
    }
    /// Centre of rotation, or `None` for a pure translation.
    pub fn cor(&self) -> Option<Vector2<f64>> {
        if self.omega == 0.0 {
            None
        } else {
            Some(Vector2::new(-self.vy / self.omega, self.vx / self.omega))
        }
    }
    /// `(v_x, v_y, ω)`.
    pub fn as_vector(&self) -> Vector3<f64> {
        Vector3::new(self.vx, self.vy, self.omega)
    }
    /// From `(v_x, v_y, ω)`.
    pub fn from_vector(x: &Vector3<f64>) -> Self {
        Self::new(x.x, x.y, x.z)
    }
}

/// Friction wrench on the object: force in the pad plane and moment about the
/// pad centre's +z axis (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Wrench {
    /// Force along pad x, N.
    pub fx: f64,
    /// Force along pad y, N.
    pub fy: f64,
    /// Moment about the pad-centre +z axis, N·m.
    pub tau: f64,
}

impl Wrench {
    /// A wrench from its components.
    pub fn new(fx: f64, fy: f64, tau: f64) -> Self {
        Self { fx, fy, tau }
    }
    /// `(f_x, f_y, τ)`.
    pub fn as_vector(&self) -> Vector3<f64> {
        Vector3::new(self.fx, self.fy, self.tau)
    }
    /// Magnitude of the tangential force, N.
    pub fn force_norm(&self) -> f64 {
        self.fx.hypot(self.fy)
    }
    /// Check all components are finite; `field` names the wrench.
    pub fn validate(&self, field: &str) -> Result<(), Error> {
        finite(&format!("{field}.fx"), self.fx)?;
        finite(&format!("{field}.fy"), self.fy)?;
        finite(&format!("{field}.tau"), self.tau)?;
        Ok(())
    }
}
