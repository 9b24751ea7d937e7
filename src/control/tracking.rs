//! Per-control-node tracking QP (paper §6, "Task Space Trajectory
//! Tracking"): find the joint command `q̃` closest to the plan's node
//! configuration `q[k]` that moves each pad by the force loop's squeeze step
//! and turns it by the alignment loop's rotation.
//!
//! # The command
//! For each pad i at `q[k]` (pose `p_i`, `R_i`, normal `n_i = R_i ẑ` into
//! the object):
//! * target position `p*_i = p_i − Δs_i · n_i` — **along the pad's own
//!   normal**, Δs > 0 opens. For the NAO home grasp (left pad at +y facing
//!   −y) this is exactly the paper's `T_L(q̃) − T_L(q) = [0, +Δs, 0]`,
//!   `T_R(q̃) − T_R(q) = [0, −Δs, 0]`; for a grasp turned about z it
//!   still squeezes rather than sliding the pad along the box face.
//! * target orientation `R*_i = R_i · R(n_i, Δθ_i)` (the relative rotation
//!   in the pad frame, see [`super::alignment`]).
//!
//! # Priorities (NAO: 12 pose equations, 10 joints)
//! Hard, met exactly (to `tolerance`) whenever they are reachable:
//! per pad, the squeeze `n*·(p − p*) = 0` and the normal direction
//! `x*·n(q̃) = y*·n(q̃) = 0` (2 equations: n(q̃) = n*). That is 6 equations.
//! Soft (weighted least squares): the pads' lateral translations
//! `x*·(p − p*)`, `y*·(p − p*)` and their spins about the normals (`s_i`,
//! the z* component of the rotation vector of `R_i(q̃) R*_iᵀ`), taken as the
//! two pads' **relative** modes — the in-plane translation of one pad
//! relative to the other (weight `weight_sliding`, 1/m²) and the relative
//! twist `s_L + s_R` (the normals are opposed; weight `weight_twist`,
//! 1/rad²), which slide or turn the box on a pad face — and their
//! **common** modes — the mean translation (`weight_lateral`) and the
//! common spin `(s_L − s_R)/2` (`weight_spin`), which move the box with both
//! pads; plus the paper's cost
//! `weight_joint ‖q̃ − q[k]‖²`.
//!
//! # Solver
//! Gauss–Newton on the soft terms with the hard constraints linearised
//! (Newton on them, exact derivatives: `d(x*·n) = (n × x*)·J_ω dq`), a few
//! iterations per node. Each iteration is an equality-constrained
//! least-squares problem solved directly from its KKT system (dense LU,
//! 16 × 16 for the NAO, buffers reused between nodes). When the step would
//! leave the joint limits, the same QP with the limits as inequalities is
//! solved on Clarabel. If the hard constraints are unreachable (singular or
//! infeasible linearisation), they are moved into the least squares with
//! weight `weight_hard` and the solution is reported as
//! [`Status::LeastSquares`] with its residuals: the command degrades, it
//! does not fail.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::{DMatrix, DVector, Matrix3, Matrix6xX, Rotation3, Vector3};

use super::{Error, non_negative, positive};
use crate::robot::{Robot, Side, Workspace};

/// Number of hard rows (3 per pad) and soft rows (3 per pad).
const HARD: usize = 6;
const SOFT: usize = 6;
// The soft rows as the solver holds them (`linearise`): each pad's lateral
// errors and spin (`e_x`, `e_y` in the left target's face axes, `s` about
// its own normal) are computed per pad, then replaced by the two pads'
// relative modes, which move the box on a pad face, and their common modes,
// which move the box with both pads:
//   0, 1  relative lateral x, y: e_R − e_L          weight_sliding
//   2     relative twist: s_L + s_R (normals opposed) weight_twist
//   3, 4  common lateral x, y: (e_L + e_R)/2        weight_lateral
//   5     common spin: (s_L − s_R)/2                weight_spin

/// Tracking-QP settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Weight of the pads' common lateral error, the mean of the two pads'
    /// in-plane translation errors (the box moves with both pads), 1/m²
    /// (default 2e6: 1 mm costs as much as 2 rad² of joint motion).
    pub weight_lateral: f64,
    /// Weight of the pads' common spin error about the grip axis,
    /// `(s_L − s_R)/2`, 1/rad² (default 2e3).
    pub weight_spin: f64,
    /// Weight of the pads' relative in-plane translation error, which slides
    /// the box on a pad face, 1/m² (default 1e7: 1 mm costs 10, as much as
    /// 0.18° of relative twist; 3e8, which would price 2 mm like 2°, makes
    /// the Gauss–Newton iteration too stiff to converge in `max_iterations`
    /// on a 3° tilt of both pads).
    pub weight_sliding: f64,
    /// Weight of the pads' relative twist error about their normals,
    /// `s_L + s_R`, which turns the box on a pad face, 1/rad² (default 1e6).
    /// With these weights a command the arms cannot meet exactly (12 pose
    /// equations on 10 joints) gives up the pads' common position and spin,
    /// which move the box with both pads, before their relative pose
    /// (docs/control.md).
    pub weight_twist: f64,
    /// Weight of `‖q̃ − q[k]‖²`, 1/rad² (default 1).
    pub weight_joint: f64,
    /// Weight of the hard rows when they must be relaxed, relative units
    /// (1/m² and 1/rad², default 1e9).
    pub weight_hard: f64,
    /// Gauss–Newton iterations per node at most (default 8).
    pub max_iterations: usize,
    /// Hard-constraint tolerance, m / unit normal components (default 1e-11).
    pub tolerance: f64,
    /// Step size below which the iteration stops, rad (default 1e-9).
    pub step_tolerance: f64,
    /// Largest joint step per iteration (∞-norm), rad (default 0.3).
    pub max_joint_step: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            weight_lateral: 2e6,
            weight_spin: 2e3,
            weight_sliding: 1e7,
            weight_twist: 1e6,
            weight_joint: 1.0,
            weight_hard: 1e9,
            max_iterations: 8,
            tolerance: 1e-11,
            step_tolerance: 1e-9,
            max_joint_step: 0.3,
        }
    }
}

impl Settings {
    /// Check the settings; the error names the field.
    pub fn validate(&self) -> Result<(), Error> {
        non_negative("tracking.weight_lateral", self.weight_lateral)?;
        non_negative("tracking.weight_spin", self.weight_spin)?;
        non_negative("tracking.weight_sliding", self.weight_sliding)?;
        non_negative("tracking.weight_twist", self.weight_twist)?;
        positive("tracking.weight_joint", self.weight_joint)?;
        positive("tracking.weight_hard", self.weight_hard)?;
        positive("tracking.tolerance", self.tolerance)?;
        positive("tracking.step_tolerance", self.step_tolerance)?;
        positive("tracking.max_joint_step", self.max_joint_step)?;
        if self.max_iterations == 0 {
            return Err(Error::OutOfRange {
                field: "tracking.max_iterations".into(),
                range: "[1, inf)".into(),
                value: 0.0,
            });
        }
        Ok(())
    }
}

/// One pad's command at a node.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PadCommand {
    /// Squeeze step along the pad normal, m (> 0 opens).
    pub ds: f64,
    /// Relative rotation in the pad frame (e.g. [`super::alignment::AlignStep::rotation`]).
    pub rotation: Matrix3<f64>,
}

impl PadCommand {
    /// No motion.
    pub fn hold() -> Self {
        Self {
            ds: 0.0,
            rotation: Matrix3::identity(),
        }
    }
}

/// How the node's command was met.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// Hard rows (squeeze, normals) met to the tolerance.
    Met,
    /// Hard rows unreachable: the whole command solved in least squares.
    LeastSquares,
}

/// Result of one node's solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Solution {
    pub status: Status,
    /// Gauss–Newton iterations used.
    pub iterations: usize,
    /// Largest |hard residual| at q̃ (m for the squeeze, unit-vector
    /// components for the normals).
    pub hard_residual: f64,
    /// Largest lateral translation error at q̃, m.
    pub lateral_error: f64,
    /// Largest spin error of a pad about its normal at q̃, rad.
    pub spin_error: f64,
    /// The pads' relative twist error `|s_L + s_R|` at q̃, rad.
    pub twist_error: f64,
    /// Whether a joint limit was active (Clarabel path used).
    pub limits_active: bool,
}

struct Target {
    p: Vector3<f64>,
    r: Matrix3<f64>,
}

/// The tracking QP with its buffers (reuse one per robot across nodes).
#[derive(Debug)]
pub struct Tracker {
    settings: Settings,
    ws: Workspace,
    jac: [Matrix6xX<f64>; 2],
    c_mat: DMatrix<f64>,
    c_val: DVector<f64>,
    s_mat: DMatrix<f64>,
    s_val: DVector<f64>,
    w: [f64; SOFT],
    kkt: DMatrix<f64>,
    rhs: DVector<f64>,
    q: Vec<f64>,
    q_prev: Vec<f64>,
}

impl Tracker {
    /// Buffers for `robot`.
    pub fn new(robot: &Robot, settings: Settings) -> Result<Self, Error> {
        settings.validate()?;
        let n = robot.dof();
        // In the order of the soft rows (see the comment at `SOFT`).
        let w = [
            settings.weight_sliding,
            settings.weight_sliding,
            settings.weight_twist,
            settings.weight_lateral,
            settings.weight_lateral,
            settings.weight_spin,
        ];
        Ok(Self {
            settings,
            ws: robot.workspace(),
            jac: [robot.jacobian_buffer(), robot.jacobian_buffer()],
            c_mat: DMatrix::zeros(HARD, n),
            c_val: DVector::zeros(HARD),
            s_mat: DMatrix::zeros(SOFT, n),
            s_val: DVector::zeros(SOFT),
            w,
            kkt: DMatrix::zeros(n + HARD, n + HARD),
            rhs: DVector::zeros(n + HARD),
            q: vec![0.0; n],
            q_prev: vec![0.0; n],
        })
    }

    /// The settings.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// Solve the node: `q_node` is the plan's `q[k]`, `cmd` the left and
    /// right pad commands; writes `q̃` into `out` (resized to dof).
    pub fn solve(
        &mut self,
        robot: &Robot,
        q_node: &[f64],
        cmd: &[PadCommand; 2],
        out: &mut Vec<f64>,
    ) -> Result<Solution, Error> {
        let n = robot.dof();
        check_command(n, q_node, cmd)?;
        robot
            .fk(q_node, &mut self.ws)
            .map_err(|e| Error::Robot(e.to_string()))?;
        let targets = [Side::Left, Side::Right].map(|side| {
            let pose = robot.pad_pose(&self.ws, side);
            let r = *pose.rotation.to_rotation_matrix().matrix();
            let nrm = r.column(2).into_owned();
            let c = &cmd[side.index()];
            Target {
                p: pose.translation.vector - c.ds * nrm,
                r: r * c.rotation,
            }
        });

        self.q.clear();
        self.q.extend_from_slice(q_node);
        let mut relaxed = false;
        let mut limits_active = false;
        let mut iterations = 0;
        self.linearise(robot, &targets)?;
        for _ in 0..self.settings.max_iterations {
            let hard = self.c_val.amax();
            let merit0 = self.merit(q_node);
            let Some(mut d) = self.direction(robot, q_node, &mut relaxed, &mut limits_active)
            else {
                break;
            };
            let big = d.amax();
            if big > self.settings.max_joint_step {
                d *= self.settings.max_joint_step / big;
            }
            let alpha = self.line_search(robot, &targets, q_node, &d, merit0)?;
            iterations += 1;
            if alpha * d.amax() <= self.settings.step_tolerance && hard <= self.settings.tolerance {
                break;
            }
        }
        let hard_residual = self.c_val.amax();
        // Each pad's own errors back from the modes: l = c ∓ rel/2, r = c ± rel/2.
        let v = &self.s_val;
        let lateral_error = [0, 1].iter().fold(0.0f64, |a, &k| {
            a.max((v[k + 3] - 0.5 * v[k]).abs())
                .max((v[k + 3] + 0.5 * v[k]).abs())
        });
        let spin_error = (v[5] + 0.5 * v[2]).abs().max((0.5 * v[2] - v[5]).abs());
        let twist = v[2];
        let status = if !relaxed && hard_residual <= 1e3 * self.settings.tolerance {
            Status::Met
        } else {
            Status::LeastSquares
        };
        out.clear();
        out.extend_from_slice(&self.q);
        Ok(Solution {
            status,
            iterations,
            hard_residual,
            lateral_error,
            spin_error,
            twist_error: twist.abs(),
            limits_active,
        })
    }

    /// The step of one iteration at the current linearisation: the
    /// equality-constrained KKT step (then the active-set or Clarabel QP
    /// when it leaves the joint limits), or, once the hard rows cannot be
    /// met (`relaxed`, sticky), the least-squares step. `limits_active`
    /// records a limit-constrained step; None: no step could be found.
    fn direction(
        &mut self,
        robot: &Robot,
        q_node: &[f64],
        relaxed: &mut bool,
        limits_active: &mut bool,
    ) -> Option<DVector<f64>> {
        let n = robot.dof();
        let mut delta = if *relaxed {
            None
        } else {
            self.kkt_step(n, q_node)
        };
        if let Some(d) = &delta
            && !self.within_limits(robot, d)
        {
            *limits_active = true;
            delta = self
                .active_set_step(robot, q_node, true)
                .or_else(|| self.clarabel_step(robot, q_node, true));
        }
        if delta.is_some() {
            return delta;
        }
        *relaxed = true;
        let d = self.relaxed_step(n, q_node);
        if self.within_limits(robot, &d) {
            return Some(d);
        }
        *limits_active = true;
        self.active_set_step(robot, q_node, false)
            .or_else(|| self.clarabel_step(robot, q_node, false))
    }

    /// Backtracking along `d` on the merit (soft cost + ρ‖c‖₁) from
    /// `merit0`; the trial point's linearisation is the next iteration's.
    /// Returns the step length taken.
    fn line_search(
        &mut self,
        robot: &Robot,
        targets: &[Target; 2],
        q_node: &[f64],
        d: &DVector<f64>,
        merit0: f64,
    ) -> Result<f64, Error> {
        self.q_prev.clear();
        self.q_prev.extend_from_slice(&self.q);
        let mut alpha = 1.0;
        loop {
            for ((qi, q0), di) in self.q.iter_mut().zip(&self.q_prev).zip(d.iter()) {
                *qi = q0 + alpha * di;
            }
            // Round-off can leave a bound by ~1e-16: keep q̃ inside.
            for ((qi, lo), hi) in self.q.iter_mut().zip(&robot.lower).zip(&robot.upper) {
                *qi = qi.clamp(*lo, *hi);
            }
            self.linearise(robot, targets)?;
            if self.merit(q_node) <= merit0 * (1.0 + 1e-12) + 1e-300 || alpha < 1.0 / 64.0 {
                return Ok(alpha);
            }
            alpha *= 0.5;
        }
    }

    /// Merit of the current linearisation point: the weighted soft cost
    /// plus `√weight_hard · ‖c‖₁` (an exact penalty for the hard rows).
    fn merit(&self, q_node: &[f64]) -> f64 {
        let soft: f64 = (0..SOFT).map(|k| self.w[k] * self.s_val[k].powi(2)).sum();
        let joint: f64 = self
            .q
            .iter()
            .zip(q_node)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            * self.settings.weight_joint;
        let hard: f64 = self.c_val.iter().map(|c| c.abs()).sum();
        0.5 * (soft + joint) + self.settings.weight_hard.sqrt() * hard
    }

    /// Residuals and Jacobians of the hard and soft rows at `self.q`.
    fn linearise(&mut self, robot: &Robot, targets: &[Target; 2]) -> Result<(), Error> {
        robot
            .fk(&self.q, &mut self.ws)
            .map_err(|e| Error::Robot(e.to_string()))?;
        for (i, side) in Side::BOTH.into_iter().enumerate() {
            robot.pad_jacobian(&self.ws, side, &mut self.jac[i]);
            let pose = robot.pad_pose(&self.ws, side);
            let r = *pose.rotation.to_rotation_matrix().matrix();
            let nrm = r.column(2).into_owned();
            let t = &targets[i];
            let xs = t.r.column(0).into_owned();
            let ys = t.r.column(1).into_owned();
            let zs = t.r.column(2).into_owned();
            // Lateral rows of both pads in the left target's face axes (the
            // two faces are parallel up to the alignment tilts), so that
            // their difference is the pads' relative in-plane translation.
            let xl = targets[0].r.column(0).into_owned();
            let yl = targets[0].r.column(1).into_owned();
            let dp = pose.translation.vector - t.p;
            let spin_vec = Rotation3::from_matrix_unchecked(r * t.r.transpose()).scaled_axis();
            let j = &self.jac[i];
            let jv = j.fixed_rows::<3>(0);
            let jw = j.fixed_rows::<3>(3);
            let rows_h = [zs, nrm.cross(&xs), nrm.cross(&ys)];
            self.c_val[3 * i] = zs.dot(&dp);
            self.c_val[3 * i + 1] = xs.dot(&nrm);
            self.c_val[3 * i + 2] = ys.dot(&nrm);
            self.s_val[3 * i] = xl.dot(&dp);
            self.s_val[3 * i + 1] = yl.dot(&dp);
            self.s_val[3 * i + 2] = zs.dot(&spin_vec);
            for col in 0..jv.ncols() {
                let v = jv.column(col);
                let w = jw.column(col);
                self.c_mat[(3 * i, col)] = rows_h[0].dot(&v);
                self.c_mat[(3 * i + 1, col)] = rows_h[1].dot(&w);
                self.c_mat[(3 * i + 2, col)] = rows_h[2].dot(&w);
                self.s_mat[(3 * i, col)] = xl.dot(&v);
                self.s_mat[(3 * i + 1, col)] = yl.dot(&v);
                self.s_mat[(3 * i + 2, col)] = zs.dot(&w);
            }
        }
        // Per-pad rows (left 0..3, right 3..6) into the pads' relative and
        // common modes (rows 0..3 and 3..6, see the comment at `SOFT`).
        let modes = |k: usize, l: f64, r: f64| {
            if k < 2 {
                (r - l, 0.5 * (l + r)) // lateral: relative translation, mean
            } else {
                (l + r, 0.5 * (l - r)) // spin: relative twist, common spin
            }
        };
        for k in 0..3 {
            (self.s_val[k], self.s_val[k + 3]) = modes(k, self.s_val[k], self.s_val[k + 3]);
            for col in 0..self.s_mat.ncols() {
                (self.s_mat[(k, col)], self.s_mat[(k + 3, col)]) =
                    modes(k, self.s_mat[(k, col)], self.s_mat[(k + 3, col)]);
            }
        }
        Ok(())
    }

    /// Gauss–Newton Hessian `SᵀWS + w_q I` (+ `CᵀW_hC` when relaxed) and
    /// gradient `SᵀW s + w_q (q − q_node)` (+ `CᵀW_h c`), into the top-left
    /// of `kkt` / top of `rhs` (gradient, not negated).
    #[allow(clippy::needless_range_loop)]
    fn fill_hessian(&mut self, n: usize, q_node: &[f64], relaxed: bool) {
        let wq = self.settings.weight_joint;
        let wh = self.settings.weight_hard;
        for a in 0..n {
            for b in a..n {
                let mut h = 0.0;
                for k in 0..SOFT {
                    h += self.w[k] * self.s_mat[(k, a)] * self.s_mat[(k, b)];
                }
                if relaxed {
                    for k in 0..HARD {
                        h += wh * self.c_mat[(k, a)] * self.c_mat[(k, b)];
                    }
                }
                if a == b {
                    h += wq;
                }
                self.kkt[(a, b)] = h;
                self.kkt[(b, a)] = h;
            }
            let mut g = wq * (self.q[a] - q_node[a]);
            for k in 0..SOFT {
                g += self.w[k] * self.s_mat[(k, a)] * self.s_val[k];
            }
            if relaxed {
                for k in 0..HARD {
                    g += wh * self.c_mat[(k, a)] * self.c_val[k];
                }
            }
            self.rhs[a] = g;
        }
    }

    /// The equality-constrained step from the dense KKT system; `None` when
    /// it is singular or ill-conditioned (hard rows dependent).
    fn kkt_step(&mut self, n: usize, q_node: &[f64]) -> Option<DVector<f64>> {
        self.fill_hessian(n, q_node, false);
        for k in 0..HARD {
            for a in 0..n {
                self.kkt[(n + k, a)] = self.c_mat[(k, a)];
                self.kkt[(a, n + k)] = self.c_mat[(k, a)];
            }
            for l in 0..HARD {
                self.kkt[(n + k, n + l)] = 0.0;
            }
            self.rhs[n + k] = self.c_val[k];
        }
        // Rank check of the hard rows: smallest singular value of C (6 × n)
        // through the eigenvalues of C Cᵀ.
        let cct = &self.c_mat * self.c_mat.transpose();
        let eig = cct.symmetric_eigenvalues();
        let (lo, hi) = eig
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(l, h), &v| (l.min(v), h.max(v)));
        if lo.is_nan() || lo <= 1e-10 * hi {
            return None;
        }
        let lu = self.kkt.clone().lu();
        let mut x = lu.solve(&self.rhs)?;
        x.neg_mut();
        if !x.iter().all(|v| v.is_finite()) {
            return None;
        }
        Some(x.rows(0, n).into_owned())
    }

    /// The step with the joint limits as a primal active set: joints whose
    /// step would cross a bound are fixed on it (extra equality rows), and
    /// released again when their multiplier says the bound pulls instead of
    /// pushes. `hard` keeps the hard rows as equalities, otherwise they are
    /// in the least squares. `None` when the rows become dependent with the
    /// fixed joints, or after `2n` changes (then Clarabel solves it).
    fn active_set_step(
        &mut self,
        robot: &Robot,
        q_node: &[f64],
        hard: bool,
    ) -> Option<DVector<f64>> {
        let n = robot.dof();
        self.fill_hessian(n, q_node, !hard);
        let nh = if hard { HARD } else { 0 };
        // bound[j]: None free, Some(true) upper, Some(false) lower.
        let mut bound: Vec<Option<bool>> = vec![None; n];
        for _ in 0..2 * n {
            let fixed: Vec<usize> = (0..n).filter(|&j| bound[j].is_some()).collect();
            let (k, r) = self.active_set_system(robot, nh, &bound, &fixed);
            let x = k.lu().solve(&r)?;
            if !x.iter().all(|v| v.is_finite()) {
                return None;
            }
            // The multiplier ν of d_j = bound − q_j enters stationarity as
            // H d + g + Cᵀλ + ν e_j = 0: an active upper bound needs ν ≥ 0
            // (it pushes d_j down), a lower one ν ≤ 0. Release a bound
            // whose multiplier has the other sign (it would pull).
            let wrong = fixed.iter().enumerate().find(|&(f, &j)| {
                let nu = x[n + nh + f];
                if bound[j] == Some(true) {
                    nu < -1e-12
                } else {
                    nu > 1e-12
                }
            });
            if let Some((_, &j)) = wrong {
                bound[j] = None;
                continue;
            }
            let d = x.rows(0, n).into_owned();
            match self.most_violated(robot, &bound, &d) {
                None => return Some(d),
                Some((j, upper)) => {
                    if fixed.len() + 1 + nh > n {
                        return None;
                    }
                    bound[j] = Some(upper);
                }
            }
        }
        None
    }

    /// The KKT system of one active-set iteration: the Hessian and
    /// gradient from [`Self::fill_hessian`], the first `nh` hard rows as
    /// equalities and each `fixed` joint on its `bound`.
    #[inline]
    fn active_set_system(
        &self,
        robot: &Robot,
        nh: usize,
        bound: &[Option<bool>],
        fixed: &[usize],
    ) -> (DMatrix<f64>, DVector<f64>) {
        let n = robot.dof();
        let m = n + nh + fixed.len();
        let mut k = DMatrix::<f64>::zeros(m, m);
        let mut r = DVector::<f64>::zeros(m);
        k.view_mut((0, 0), (n, n))
            .copy_from(&self.kkt.view((0, 0), (n, n)));
        for a in 0..n {
            r[a] = -self.rhs[a];
        }
        for h in 0..nh {
            for a in 0..n {
                k[(n + h, a)] = self.c_mat[(h, a)];
                k[(a, n + h)] = self.c_mat[(h, a)];
            }
            r[n + h] = -self.c_val[h];
        }
        for (f, &j) in fixed.iter().enumerate() {
            let row = n + nh + f;
            k[(row, j)] = 1.0;
            k[(j, row)] = 1.0;
            r[row] = if bound[j] == Some(true) {
                robot.upper[j] - self.q[j]
            } else {
                robot.lower[j] - self.q[j]
            };
        }
        (k, r)
    }

    /// The free joint whose bound the step `d` crosses the most, and
    /// whether that is its upper bound; `None` when `d` keeps them all.
    #[inline]
    fn most_violated(
        &self,
        robot: &Robot,
        bound: &[Option<bool>],
        d: &DVector<f64>,
    ) -> Option<(usize, bool)> {
        (0..robot.dof())
            .filter(|&j| bound[j].is_none())
            .map(|j| {
                let v = self.q[j] + d[j];
                let over = (v - robot.upper[j]).max(robot.lower[j] - v);
                (j, over, v > robot.upper[j])
            })
            .filter(|&(_, over, _)| over > 0.0)
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(j, _, upper)| (j, upper))
    }

    /// Everything in least squares (hard rows weighted `weight_hard`).
    fn relaxed_step(&mut self, n: usize, q_node: &[f64]) -> DVector<f64> {
        self.fill_hessian(n, q_node, true);
        let h = self.kkt.view((0, 0), (n, n)).into_owned();
        let g = self.rhs.rows(0, n).into_owned();
        // H ⪰ w_q I ≻ 0: Cholesky always succeeds.
        match h.cholesky() {
            Some(ch) => -ch.solve(&g),
            None => DVector::zeros(n),
        }
    }

    fn within_limits(&self, robot: &Robot, d: &DVector<f64>) -> bool {
        self.q
            .iter()
            .zip(d.iter())
            .zip(robot.lower.iter().zip(&robot.upper))
            .all(|((q, d), (lo, hi))| q + d >= *lo && q + d <= *hi)
    }

    /// The step with the joint limits as inequalities, on Clarabel; `hard`
    /// keeps the hard rows as equalities, otherwise they are relaxed.
    fn clarabel_step(&mut self, robot: &Robot, q_node: &[f64], hard: bool) -> Option<DVector<f64>> {
        let n = robot.dof();
        self.fill_hessian(n, q_node, !hard);
        let (mut pi, mut pj, mut pv) = (Vec::new(), Vec::new(), Vec::new());
        for b in 0..n {
            for a in 0..=b {
                pi.push(a);
                pj.push(b);
                pv.push(self.kkt[(a, b)]);
            }
        }
        let p = CscMatrix::new_from_triplets(n, n, pi, pj, pv);
        let qv: Vec<f64> = (0..n).map(|a| self.rhs[a]).collect();
        let (mut ai, mut aj, mut av, mut b) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut cones = Vec::new();
        let mut row = 0;
        if hard {
            for k in 0..HARD {
                for a in 0..n {
                    ai.push(row);
                    aj.push(a);
                    av.push(self.c_mat[(k, a)]);
                }
                b.push(-self.c_val[k]);
                row += 1;
            }
            cones.push(SupportedConeT::ZeroConeT(HARD));
        }
        for a in 0..n {
            ai.push(row);
            aj.push(a);
            av.push(1.0);
            b.push(robot.upper[a] - self.q[a]);
            row += 1;
            ai.push(row);
            aj.push(a);
            av.push(-1.0);
            b.push(self.q[a] - robot.lower[a]);
            row += 1;
        }
        cones.push(SupportedConeT::NonnegativeConeT(2 * n));
        let a = CscMatrix::new_from_triplets(row, n, ai, aj, av);
        let settings = DefaultSettings {
            verbose: false,
            tol_gap_abs: 1e-12,
            tol_gap_rel: 1e-12,
            tol_feas: 1e-12,
            max_iter: 100,
            ..DefaultSettings::default()
        };
        let mut solver = DefaultSolver::new(&p, &qv, &a, &b, &cones, settings).ok()?;
        solver.solve();
        match solver.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {
                Some(DVector::from_column_slice(&solver.solution.x[..n]))
            }
            _ => None,
        }
    }
}

/// The node has `n` joint angles and both pad commands are finite.
fn check_command(n: usize, q_node: &[f64], cmd: &[PadCommand; 2]) -> Result<(), Error> {
    if q_node.len() != n {
        return Err(Error::Robot(format!(
            "q_node has {} values, the robot {n}",
            q_node.len()
        )));
    }
    for (i, c) in cmd.iter().enumerate() {
        let side = Side::BOTH[i].name();
        if !c.ds.is_finite() {
            return Err(Error::Command {
                field: format!("{side}.ds"),
            });
        }
        if !c.rotation.iter().all(|v| v.is_finite()) {
            return Err(Error::Command {
                field: format!("{side}.rotation"),
            });
        }
    }
    Ok(())
}
