//! The NAO's joint servos: a geared motor under position control, weak
//! enough that the load it carries shows in where the arm ends up.
//!
//! Per joint (all values estimates from the NAO's published motor data; the
//! paper gives none, see `docs/simulation.md`):
//! - a **setpoint** `s` that follows the commanded angle at no more than the
//!   joint's speed limit (`speed_fraction` × the URDF velocity limit), like
//!   ALMotion's interpolation of `setAngles`;
//! - a **motor torque** `τ = sat(K_p·b(s − q) − K_d·q̇, ±τ_max)`, with the
//!   URDF effort limit as `τ_max` and a smooth backlash band
//!   `b(e) = e − h·tanh(e/h)`, `h` = half the backlash (zero stiffness near
//!   `e = 0`, slope 1 beyond `|e| ≫ h`);
//! - a **reflected inertia** `J` (motor rotor through the gearbox, which
//!   dominates the link's own inertia on small geared servos), so the
//!   response lags the setpoint.
//!
//! Under a steady load τ_ext the joint settles at `q = s + τ_ext/K_p` (plus
//! up to ±h of backlash): the load-dependent droop. The arm's own weight is
//! not modelled (the robot model carries no link masses).

use super::{SimError, param};

/// One joint's servo.
#[derive(Debug, Clone, PartialEq)]
pub struct ServoParams {
    /// Position gain K_p, N·m/rad (default: τ_max / 5°: the motor
    /// saturates 5° off its setpoint).
    pub stiffness: f64,
    /// Velocity gain K_d, N·m·s/rad (default: damping ratio 0.8 with J).
    pub damping: f64,
    /// Torque limit τ_max, N·m (default: the URDF effort limit).
    pub torque_limit: f64,
    /// Reflected inertia J, kg·m² (default 0.01; 0.002 for joints with
    /// τ_max < 0.5 N·m, the NAO's small wrist motors).
    pub inertia: f64,
    /// Total backlash (dead band), rad (default 0.5° = 0.0087).
    pub backlash: f64,
    /// Setpoint speed limit, rad/s (default: the URDF velocity limit).
    pub speed_limit: f64,
}

impl ServoParams {
    /// The defaults for a joint with the URDF effort limit `effort` (N·m)
    /// and velocity limit `velocity` (rad/s).
    pub fn from_limits(effort: f64, velocity: f64) -> Self {
        let inertia = if effort < 0.5 { 0.002 } else { 0.01 };
        let stiffness = effort / 5f64.to_radians();
        Self {
            stiffness,
            damping: 2.0 * 0.8 * (stiffness * inertia).sqrt(),
            torque_limit: effort,
            inertia,
            backlash: 0.5f64.to_radians(),
            speed_limit: velocity,
        }
    }

    /// Check every field; the error names it.
    pub fn validate(&self) -> Result<(), SimError> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if !pos(self.stiffness) {
            return param(
                "servo.stiffness",
                format!("must be > 0, got {}", self.stiffness),
            );
        }
        if !(self.damping.is_finite() && self.damping >= 0.0) {
            return param(
                "servo.damping",
                format!("must be >= 0, got {}", self.damping),
            );
        }
        if !pos(self.torque_limit) {
            return param(
                "servo.torque_limit",
                format!("must be > 0, got {}", self.torque_limit),
            );
        }
        if !pos(self.inertia) {
            return param(
                "servo.inertia",
                format!("must be > 0, got {}", self.inertia),
            );
        }
        if !(self.backlash.is_finite() && self.backlash >= 0.0) {
            return param(
                "servo.backlash",
                format!("must be >= 0, got {}", self.backlash),
            );
        }
        if !pos(self.speed_limit) {
            return param(
                "servo.speed_limit",
                format!("must be > 0, got {}", self.speed_limit),
            );
        }
        Ok(())
    }

    /// Motor torque and its derivatives `(τ, ∂τ/∂q, ∂τ/∂q̇)` at setpoint
    /// `s`, angle `q`, speed `qd`. Saturated: zero derivatives.
    pub fn torque(&self, s: f64, q: f64, qd: f64) -> (f64, f64, f64) {
        let e = s - q;
        let h = 0.5 * self.backlash;
        let (b, db) = if h > 0.0 {
            let t = (e / h).tanh();
            (e - h * t, t * t)
        } else {
            (e, 1.0)
        };
        let raw = self.stiffness * b - self.damping * qd;
        if raw.abs() > self.torque_limit {
            (self.torque_limit.copysign(raw), 0.0, 0.0)
        } else {
            (raw, -self.stiffness * db, -self.damping)
        }
    }

    /// Advance the setpoint toward `command` by at most `speed_limit·dt`.
    pub fn advance_setpoint(&self, s: f64, command: f64, dt: f64) -> f64 {
        let step = self.speed_limit * dt;
        s + (command - s).clamp(-step, step)
    }
}
