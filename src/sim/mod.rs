//! The simulated plant (DESIGN.md, "Simulation"). This module holds its
//! physics core so far:
//! - [`contact`]: pad–box contact as a pressure field over the pad disk
//!   (elastic foundation at polar Gauss points, regularised Coulomb friction
//!   per point), with the load each of the pad's three cells carries;
//! - [`mount`]: the pad's compliant universal-joint mount (wave-disk spring,
//!   ±25° hard stop), solved quasi-statically against the contact moment.
//!
//! Frames and units follow DESIGN.md: SI, world = torso frame, pad frame
//! origin at the centre of the contact face with +z into the object.
//! `docs/simulation.md` documents the model and its measured accuracy.

pub mod contact;
pub mod mount;
pub mod scene;
pub mod servo;

use nalgebra::Vector3;

/// Why a simulator component could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// A parameter is out of its physical range; `field` names it.
    #[error("sim parameter {field}: {reason}")]
    Param { field: &'static str, reason: String },
    /// The sensing model refused the pad (e.g. not three cells).
    #[error("sim load-cell model: {0}")]
    Sensor(#[from] crate::sensing::model::ModelError),
}

pub(crate) fn param<T>(field: &'static str, reason: impl Into<String>) -> Result<T, SimError> {
    Err(SimError::Param {
        field,
        reason: reason.into(),
    })
}

/// Velocity field of a rigid body: `v(x) = linear + angular × (x − point)`,
/// world frame, m/s and rad/s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyVelocity {
    /// Reference point of the body whose velocity `linear` is, m (world).
    pub point: Vector3<f64>,
    /// Velocity of `point`, m/s.
    pub linear: Vector3<f64>,
    /// Angular velocity, rad/s.
    pub angular: Vector3<f64>,
}

impl BodyVelocity {
    /// A body at rest.
    pub fn zero() -> Self {
        Self {
            point: Vector3::zeros(),
            linear: Vector3::zeros(),
            angular: Vector3::zeros(),
        }
    }

    /// Velocity of the body point at `x`, m/s.
    #[inline]
    pub fn at(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.linear + self.angular.cross(&(x - self.point))
    }
}
