//! Control (paper §6): the force loop, the alignment loop, the
//! limit-surface force update per control node, and the per-node tracking
//! QP that turns their outputs (a squeeze step Δs and a pad rotation per
//! side) into a joint command. See `docs/control.md`.
//!
//! Sign convention shared by every loop: **Δs > 0 opens the grip** (each pad
//! moves back along its own normal, away from the object), as in the paper's
//! eqs. "L force"/"R force" where the left pad moves +y by Δs while the
//! force error `½(f_L + f_R) − f_d` is positive.

pub mod alignment;
pub mod force;
pub mod ls_update;
pub mod tracking;

/// Errors of the control module; each names the offending field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    #[error("control setting `{field}` must be finite, got {value}")]
    NotFinite { field: String, value: f64 },
    #[error("control setting `{field}` must be > 0, got {value}")]
    NotPositive { field: String, value: f64 },
    #[error("control setting `{field}` must be >= 0, got {value}")]
    Negative { field: String, value: f64 },
    #[error("control setting `{field}` out of range {range}: {value}")]
    OutOfRange {
        field: String,
        range: String,
        value: f64,
    },
    #[error("measured `{field}` is not finite: {value}")]
    Measurement { field: String, value: f64 },
    #[error("force requirement failed: {0}")]
    Contact(#[from] crate::contact::Error),
    #[error("force requirement: method `{method}` is undefined for this CoP (pad {pad})")]
    MethodUndefined { method: String, pad: String },
    #[error("robot: {0}")]
    Robot(String),
    #[error("tracking command `{field}` is not finite")]
    Command { field: String },
}

crate::check::value_checks!(Error);

pub(crate) fn measured(field: &str, v: f64) -> Result<f64, Error> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(Error::Measurement {
            field: field.into(),
            value: v,
        })
    }
}

/// Symmetric dead zone of half-width `w ≥ 0`: `0` for `|x| ≤ w`,
/// `sign(x)(|x| − w)` beyond (continuous, slope 1 outside).
#[inline]
pub fn dead_zone(x: f64, w: f64) -> f64 {
    if x > w {
        x - w
    } else if x < -w {
        x + w
    } else {
        0.0
    }
}

/// Clamp to `[−limit, limit]`.
#[inline]
pub(crate) fn clamp_abs(x: f64, limit: f64) -> f64 {
    x.clamp(-limit, limit)
}
