//! Alignment control (paper §6, "Alignment Controller"): tilt the pad
//! against its measured CoP so the pressure moves back to the centre.
//!
//! * Axis: `n = Rz(90°)·p_c / ‖p_c‖ = (−p_y, p_x, 0)/‖p_c‖`, the paper's
//!   matrix `[[0, −1, 0], [1, 0, 0], [0, 0, 1]]` applied to `(p_x, p_y)`, in
//!   the pad frame (+z the pad normal into the object). Equivalently
//!   `n = ẑ × p̂_c`.
//! * Angle: `Δθ = K_c · g(‖p_c‖)` with the dead zone `g(x) = 0` for
//!   `x ≤ w` and `x − w` beyond (`w` = 10 mm by default). padgrip uses the
//!   continuous (shifted) dead zone rather than `g(x) = x` beyond the
//!   threshold, so Δθ does not jump from 0 to `K_c·10 mm` at the boundary.
//!   Δθ is clamped per step to `max_step`.
//! * Rotation: Rodrigues, exactly as the paper writes it,
//!   `R(n, Δθ) = I + n̂ sin Δθ + n̂² (1 − cos Δθ)` with the paper's
//!   `n̂ = [[0, 0, n_y], [0, 0, −n_x], [−n_y, n_x, 0]]`. That matrix **is the
//!   standard skew (cross-product) matrix `[n]×` of `n = (n_x, n_y, 0)`**
//!   (`[v]× = [[0, −v_z, v_y], [v_z, 0, −v_x], [−v_y, v_x, 0]]` with
//!   `v_z = 0`), not its transpose, so `R(n, Δθ)` is the right-handed
//!   rotation by `+Δθ` about `n` (nalgebra's `Rotation3::from_axis_angle`).
//! * Update: `R ← R·R(n, Δθ)` (the relative rotation acts in the pad frame).
//!
//! # The sign is right (counter-rotation)
//! A CoP at `+x` means the `+x` side of the pad presses deeper. Then
//! `n = ẑ × x̂ = ŷ`, and `R(ŷ, Δθ)` maps the pad point `x̂` to
//! `x̂ cos Δθ − ẑ sin Δθ`: with `Δθ > 0` the `+x` edge moves along `−z`,
//! back out of the object, and the pressure moves toward the centre. So the
//! paper's sign (positive `K_c`, `+90°` axis, standard skew) is correct; the
//! transpose (or a `−90°` axis) would tilt the pad further onto its
//! loaded edge. `tests/control_loops.rs` checks this.

use nalgebra::{Matrix3, Rotation3, Vector2, Vector3};

use super::{Error, measured, non_negative, positive};

/// Alignment-loop settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Integral gain K_c, rad per m of CoP distance beyond the dead zone per
    /// step (default 2.0: 5 mm beyond it tilts 0.01 rad ≈ 0.57° per step).
    pub gain: f64,
    /// Dead-zone threshold on ‖p_c‖, m (default 0.010, the paper's 10 mm).
    pub dead_zone: f64,
    /// Largest Δθ per step, rad (default 0.035 ≈ 2°).
    pub max_step: f64,
    /// Shape of the dead zone g (default [`DeadZone::Shifted`]).
    pub shape: DeadZone,
}

/// The two readings of the paper's "dead zone with a threshold of 10 mm".
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DeadZone {
    /// `g(x) = max(0, x − threshold)`: continuous, Δθ grows from zero at
    /// the threshold (padgrip's default).
    #[default]
    Shifted,
    /// `g(x) = x` beyond the threshold, 0 inside: Δθ jumps to `K_c ×
    /// threshold` as the CoP crosses it (a gate on the error).
    Gate,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            gain: 2.0,
            dead_zone: 0.010,
            max_step: 0.035,
            shape: DeadZone::Shifted,
        }
    }
}

impl Settings {
    /// Check the settings; the error names the field.
    pub fn validate(&self) -> Result<(), Error> {
        positive("alignment.gain", self.gain)?;
        non_negative("alignment.dead_zone", self.dead_zone)?;
        positive("alignment.max_step", self.max_step)?;
        Ok(())
    }
}

/// One alignment step's output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlignStep {
    /// Rotation axis n in the pad frame (unit, z = 0); zero when the CoP is
    /// at the centre.
    pub axis: Vector3<f64>,
    /// Rotation angle Δθ ≥ 0, rad (after the clamp).
    pub angle: f64,
    /// Relative rotation R(n, Δθ) in the pad frame.
    pub rotation: Matrix3<f64>,
    /// Whether the per-step clamp was active.
    pub clamped: bool,
}

/// The paper's n̂ for `n = (n_x, n_y)`: `[[0, 0, n_y], [0, 0, −n_x],
/// [−n_y, n_x, 0]]` (= the standard skew matrix of `(n_x, n_y, 0)`).
pub fn paper_hat(n: &Vector2<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, 0.0, n.y, 0.0, 0.0, -n.x, -n.y, n.x, 0.0)
}

/// Rodrigues as the paper writes it: `I + n̂ sin Δθ + n̂² (1 − cos Δθ)`
/// (n unit, in the pad plane).
pub fn rodrigues(n: &Vector2<f64>, angle: f64) -> Matrix3<f64> {
    let h = paper_hat(n);
    Matrix3::identity() + h * angle.sin() + h * h * (1.0 - angle.cos())
}

/// Counter-rotation axis for a CoP `p_c` (pad frame, m): `Rz(90°) p_c`
/// normalised; `None` at the centre.
pub fn axis(cop: &Vector2<f64>) -> Option<Vector2<f64>> {
    let r = cop.norm();
    (r > 0.0).then(|| Vector2::new(-cop.y, cop.x) / r)
}

/// The alignment law's angle before the clamp: `K_c · g(‖p_c‖)`.
pub fn angle(cop: &Vector2<f64>, s: &Settings) -> f64 {
    let d = cop.norm();
    match s.shape {
        DeadZone::Shifted => s.gain * (d - s.dead_zone).max(0.0),
        DeadZone::Gate if d > s.dead_zone => s.gain * d,
        DeadZone::Gate => 0.0,
    }
}

/// One alignment step for a measured CoP (pad frame, m).
pub fn step(cop: &Vector2<f64>, s: &Settings) -> Result<AlignStep, Error> {
    measured("cop.x", cop.x)?;
    measured("cop.y", cop.y)?;
    let raw = angle(cop, s);
    let a = raw.min(s.max_step);
    match axis(cop) {
        Some(n) if a > 0.0 => Ok(AlignStep {
            axis: Vector3::new(n.x, n.y, 0.0),
            angle: a,
            rotation: rodrigues(&n, a),
            clamped: a != raw,
        }),
        _ => Ok(AlignStep {
            axis: Vector3::zeros(),
            angle: 0.0,
            rotation: Matrix3::identity(),
            clamped: false,
        }),
    }
}

/// `R ← R·R(n, Δθ)`: the pad orientation after the step (re-orthonormalised
/// against round-off).
pub fn apply(r: &Rotation3<f64>, st: &AlignStep) -> Rotation3<f64> {
    let mut out = Rotation3::from_matrix_unchecked(r.matrix() * st.rotation);
    out.renormalize();
    out
}
