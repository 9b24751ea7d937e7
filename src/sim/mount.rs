//! The pad's compliant mount: a universal joint (two tilt angles, ±limit
//! hard stops) loaded by the wave-disk spring, solved quasi-statically.
//!
//! **Kinematics.** The hand carries the *nominal* pad frame H (where the pad
//! frame is at zero tilt). The joint's pivot sits `pivot_depth` behind the
//! face centre, at `H · (0, 0, −d)`. With tilt `θ = (α, β)` — α about H's x
//! axis (the outer, hand-fixed joint axis), then β about the intermediate
//! y axis `R_H R_x(α) ŷ` — the pad frame is
//! `P = H · T(0,0,−d) · R_x(α) R_y(β) · T(0,0,d)`.
//!
//! **Statics.** The spring potential `½ K (α² + β²)` gives the restoring
//! generalised moments `−K θ`; the contact's generalised moments are the
//! moment on the pad about the pivot projected on the two joint axes. The
//! mount settles (quasi-statically: the pad's inertia and the tilt rate's
//! effect on friction are neglected) where `g(θ) = τ_c(θ) − K θ = 0`, or on
//! a stop `|θ_j| = limit` that `g_j` presses against. Solved by projected
//! Newton on `g` with a finite-difference Jacobian (forward, 1e-7 rad),
//! steps capped at 0.05 rad and halved while `|g|` does not decrease,
//! warm-started from the previous step's tilt.

use nalgebra::{Isometry3, Matrix2, Rotation3, Translation3, UnitQuaternion, Vector2, Vector3};

use super::contact::{ContactModel, ContactResult, FacePlane};
use super::{BodyVelocity, SimError, param};
use crate::pad::PadGeometry;

/// The hand a mount rides on: the nominal pad frame (the pad frame at
/// zero tilt) and the hand's velocity field, which the pad moves with.
#[derive(Debug, Clone, Copy)]
pub struct Hand<'a> {
    pub pose: &'a Isometry3<f64>,
    pub velocity: &'a BodyVelocity,
}

/// What a mounted pad presses on: the pad–box contact model, the box face
/// and the box's velocity field.
#[derive(Debug, Clone, Copy)]
pub struct Against<'a> {
    pub contact: &'a ContactModel,
    pub face: &'a FacePlane,
    pub box_velocity: &'a BodyVelocity,
}

/// Mount parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct MountParams {
    /// Spring stiffness K about each tilt axis, N·m/rad (from
    /// `PadGeometry::mount_stiffness`, default 0.5).
    pub stiffness: f64,
    /// Hard stop, ± rad (from `PadGeometry::mount_limit_deg`, default 25°).
    pub limit: f64,
    /// Distance of the joint's pivot behind the face centre, m (default
    /// 0.015: rubber + plate 3 mm, load cells 8 mm, half the joint block;
    /// an estimate from the paper's drawing, which gives no figure).
    pub pivot_depth: f64,
    /// Convergence tolerance on the generalised moment residual, N·m
    /// (default 1e-7).
    pub tolerance: f64,
    /// Newton iteration limit (default 40).
    pub max_iterations: usize,
}

impl MountParams {
    /// The mount of `geometry` with the default pivot depth and solver
    /// settings.
    pub fn from_geometry(geometry: &PadGeometry) -> Self {
        Self {
            stiffness: geometry.mount_stiffness,
            limit: geometry.mount_limit_deg.to_radians(),
            pivot_depth: 0.015,
            tolerance: 1e-7,
            max_iterations: 40,
        }
    }

    /// Check every field; the error names it.
    pub fn validate(&self) -> Result<(), SimError> {
        if !(self.stiffness.is_finite() && self.stiffness > 0.0) {
            return param(
                "stiffness",
                format!("must be > 0 N·m/rad, got {}", self.stiffness),
            );
        }
        if !(self.limit > 0.0 && self.limit < std::f64::consts::FRAC_PI_2) {
            return param(
                "limit",
                format!("must be in (0, π/2) rad, got {}", self.limit),
            );
        }
        if !(self.pivot_depth.is_finite() && self.pivot_depth >= 0.0) {
            return param(
                "pivot_depth",
                format!("must be >= 0 m, got {}", self.pivot_depth),
            );
        }
        if !(self.tolerance.is_finite() && self.tolerance > 0.0) {
            return param(
                "tolerance",
                format!("must be > 0 N·m, got {}", self.tolerance),
            );
        }
        if self.max_iterations == 0 {
            return param("max_iterations", "must be >= 1");
        }
        Ok(())
    }
}

/// Outcome of one mount solve (a status, not an error).
#[derive(Debug, Clone, PartialEq)]
pub struct MountSolution {
    /// Tilt (α, β), rad.
    pub tilt: Vector2<f64>,
    /// The pad frame at that tilt, world.
    pub pad_pose: Isometry3<f64>,
    /// Which tilt is held by its hard stop.
    pub at_stop: [bool; 2],
    /// Generalised moment residual on the free axes at the end, N·m.
    pub residual: f64,
    pub iterations: usize,
    pub converged: bool,
}

/// The compliant mount of one pad.
#[derive(Debug, Clone, PartialEq)]
pub struct Mount {
    pub params: MountParams,
}

impl Mount {
    pub fn new(params: MountParams) -> Result<Self, SimError> {
        params.validate()?;
        Ok(Self { params })
    }

    /// World position of the pivot for the nominal pad frame `hand`.
    pub fn pivot(&self, hand: &Isometry3<f64>) -> Vector3<f64> {
        (hand * nalgebra::Point3::new(0.0, 0.0, -self.params.pivot_depth)).coords
    }

    /// The pad frame at tilt `tilt` for the nominal pad frame `hand`.
    pub fn pad_pose(&self, hand: &Isometry3<f64>, tilt: &Vector2<f64>) -> Isometry3<f64> {
        let d = self.params.pivot_depth;
        let r = UnitQuaternion::from_rotation_matrix(
            &(Rotation3::from_axis_angle(&Vector3::x_axis(), tilt.x)
                * Rotation3::from_axis_angle(&Vector3::y_axis(), tilt.y)),
        );
        hand * Translation3::new(0.0, 0.0, -d)
            * Isometry3::from_parts(Translation3::identity(), r)
            * Translation3::new(0.0, 0.0, d)
    }

    /// The two joint axes (world) at tilt α.
    pub fn axes(&self, hand: &Isometry3<f64>, alpha: f64) -> [Vector3<f64>; 2] {
        let a = hand.rotation * Vector3::x();
        let b =
            hand.rotation * (Rotation3::from_axis_angle(&Vector3::x_axis(), alpha) * Vector3::y());
        [a, b]
    }

    /// Solve the mount against the pad–box contact; `result` receives the
    /// contact at the solution. The pad moves with the hand's velocity
    /// field (tilt rate neglected).
    pub fn solve_contact(
        &self,
        hand: Hand<'_>,
        against: Against<'_>,
        initial_tilt: &Vector2<f64>,
        result: &mut ContactResult,
    ) -> MountSolution {
        let Against {
            contact,
            face,
            box_velocity,
        } = against;
        let pivot = self.pivot(hand.pose);
        let (sol, last_at_solution) = self.solve_inner(hand.pose, initial_tilt, |pose| {
            contact.evaluate_into(pose, hand.velocity, face, box_velocity, result);
            result.moment_on_pad_about(&pivot)
        });
        if !last_at_solution {
            contact.evaluate_into(&sol.pad_pose, hand.velocity, face, box_velocity, result);
        }
        sol
    }

    /// Solve the mount against any load: `moment_on_pad(pad_pose)` returns
    /// the moment the environment exerts on the pad about the pivot, world.
    pub fn solve_with(
        &self,
        hand: &Isometry3<f64>,
        initial_tilt: &Vector2<f64>,
        moment_on_pad: impl FnMut(&Isometry3<f64>) -> Vector3<f64>,
    ) -> MountSolution {
        self.solve_inner(hand, initial_tilt, moment_on_pad).0
    }

    /// The solve; the flag says whether the last call of `moment_on_pad`
    /// was at the returned tilt (so its side effects describe the solution).
    fn solve_inner(
        &self,
        hand: &Isometry3<f64>,
        initial_tilt: &Vector2<f64>,
        mut moment_on_pad: impl FnMut(&Isometry3<f64>) -> Vector3<f64>,
    ) -> (MountSolution, bool) {
        let p = &self.params;
        let lim = p.limit;
        let mut g_of = |t: &Vector2<f64>| -> Vector2<f64> {
            let m = moment_on_pad(&self.pad_pose(hand, t));
            let [a, b] = self.axes(hand, t.x);
            Vector2::new(m.dot(&a), m.dot(&b)) - t * p.stiffness
        };
        let clamp = |t: Vector2<f64>| t.map(|v| v.clamp(-lim, lim));
        let mut t = clamp(*initial_tilt);
        let mut g = g_of(&t);
        let active = |t: &Vector2<f64>, g: &Vector2<f64>| on_stop(t, g, lim);
        let mut iterations = 0;
        let mut last_at_solution = true;
        let mut act = active(&t, &g);
        let mut res = free_norm(&g, &act);
        while res > p.tolerance && iterations < p.max_iterations {
            iterations += 1;
            // Forward differences (g at t is known): two contact
            // evaluations per Jacobian.
            let h = 1e-7;
            let mut jac = Matrix2::zeros();
            for j in 0..2 {
                let mut tp = t;
                tp[j] += h;
                let col = (g_of(&tp) - g) / h;
                jac.set_column(j, &col);
            }
            let mut step = newton_step(&jac, &g, &act, p.stiffness);
            let mut accepted = false;
            for _ in 0..12 {
                let tn = clamp(t + step);
                let gn = g_of(&tn);
                let an = active(&tn, &gn);
                let rn = free_norm(&gn, &an);
                if rn < res || step.norm() < 1e-12 {
                    t = tn;
                    g = gn;
                    act = an;
                    res = rn;
                    accepted = true;
                    break;
                }
                step *= 0.5;
            }
            if !accepted {
                last_at_solution = false;
                break;
            }
        }
        let sol = MountSolution {
            tilt: t,
            pad_pose: self.pad_pose(hand, &t),
            at_stop: act,
            residual: res,
            iterations,
            converged: res <= p.tolerance,
        };
        (sol, last_at_solution)
    }
}

/// The tilts held by their stop: on a stop (|t| ≥ `lim`) with the net
/// moment `g` pressing into it.
fn on_stop(t: &Vector2<f64>, g: &Vector2<f64>, lim: f64) -> [bool; 2] {
    std::array::from_fn(|j| t[j].abs() >= lim && g[j] * t[j].signum() >= 0.0)
}

/// The norm of the net moment `g` on the free (not `act`ive) axes, N·m.
fn free_norm(g: &Vector2<f64>, act: &[bool; 2]) -> f64 {
    (0..2)
        .filter(|&j| !act[j])
        .map(|j| g[j] * g[j])
        .sum::<f64>()
        .sqrt()
}

/// Newton's step on the free axes of the net moment `g` with Jacobian
/// `jac` (a spring-only step when that is degenerate), capped at 0.05 rad.
fn newton_step(
    jac: &Matrix2<f64>,
    g: &Vector2<f64>,
    act: &[bool; 2],
    stiffness: f64,
) -> Vector2<f64> {
    let mut step = Vector2::zeros();
    match (act[0], act[1]) {
        (false, false) => {
            if let Some(inv) = jac.try_inverse() {
                step = -(inv * g);
            }
        }
        (false, true) => step.x = -g.x / jac[(0, 0)],
        (true, false) => step.y = -g.y / jac[(1, 1)],
        (true, true) => {}
    }
    if !step.iter().all(|v| v.is_finite()) {
        // Degenerate Jacobian: a spring-only step.
        step = g / stiffness;
    }
    let cap = 0.05;
    if step.norm() > cap {
        step *= cap / step.norm();
    }
    step
}
