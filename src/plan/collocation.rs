//! Direct collocation of the dual-arm closed chain (the paper's eqs. 15–23).
//!
//! Variables: the joint vectors q[2..N−1] of the free nodes (q[1] = q_init
//! and q[N] = q_goal are fixed; u[k] = q[k+1] − q[k] is eliminated). Cost:
//! Σₖ ‖q_goal − q[k]‖²_Qq + Σₖ ‖u[k+1] − u[k]‖²_Qu (k over all nodes and all
//! control differences), optionally plus the rest terms ‖u[1] − u[0]‖² and
//! ‖u[N] − u[N−1]‖² with u[0] = u[N] = 0 ("rest smoothing", which removes
//! the unpenalised first step). Constraints on every free node, by mode:
//!
//! | mode | rows per node | meaning |
//! |---|---|---|
//! | `exact` | 9 | T_L − T_R = Δ (world), R_L = R_L[1], R_R = R_R[1] (the paper) |
//! | `normal` | 7 | T_L − T_R = Δ (world), each pad normal's two components orthogonal to its start normal = 0 (spin about the normal free) |
//! | `rigid` | 6 + 1 cone | the pads' relative pose fixed (R_Lᵀ(T_R − T_L) and R_Lᵀ R_R constant: a rigid box), the box's rotation from its start ‖log(R_L R_L[1]ᵀ)‖ ≤ θ_max (second-order cone), with a cost on it |
//!
//! plus joint limits (bounds) and self-collision d(q[k]) ≥ margin for the
//! pairs within `margin + activation` of it (eq. 22 with `≥`).

#![allow(clippy::needless_range_loop)] // joint-index loops mirror the equations

use nalgebra::{Matrix3, Matrix3xX, Matrix6xX, Rotation3, SymmetricEigen, UnitQuaternion, Vector3};

use super::sqp::{self, Cone, Multipliers, Problem};

/// Constraint rows named by [`Tag`].
pub type Constraints = sqp::Constraints<Tag>;
/// Sparse rows named by [`Tag`].
pub type Rows = sqp::Rows<Tag>;
use crate::math::skew;
use crate::robot::{PairDistance, Robot, Side, Workspace};

/// Constraint families (the `family` of a row's [`Tag`]), in report
/// order; their serde names are the ones reports and plan files use.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum Family {
    RelativeTranslation,
    LeftOrientation,
    RightOrientation,
    LeftNormal,
    RightNormal,
    RelativeTranslationLocal,
    RelativeRotation,
    Tilt,
    Collision,
    BoxPosition,
    LeftPosition,
    RightPosition,
}

impl Family {
    /// Unit of the family's residual.
    pub fn unit(self) -> &'static str {
        match self {
            Family::RelativeTranslation
            | Family::RelativeTranslationLocal
            | Family::Collision
            | Family::BoxPosition
            | Family::LeftPosition
            | Family::RightPosition => "m",
            Family::LeftOrientation
            | Family::RightOrientation
            | Family::LeftNormal
            | Family::RightNormal
            | Family::RelativeRotation
            | Family::Tilt => "rad",
        }
    }
}

impl std::fmt::Display for Family {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match serde_json::to_value(self) {
            Ok(serde_json::Value::String(s)) => f.write_str(&s),
            _ => Err(std::fmt::Error),
        }
    }
}

/// Where a row holds: at node k, or at the midpoint of nodes k and k + 1
/// (0-based, over the nodes of its problem).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Site {
    Node(usize),
    Midpoint(usize),
}

impl Site {
    /// The 1-based node number reports give (a midpoint: its segment's
    /// first node).
    pub fn number(self) -> usize {
        match self {
            Site::Node(k) | Site::Midpoint(k) => k + 1,
        }
    }

    /// The same site `offset` nodes later (a leg's rows in the whole
    /// trajectory).
    pub fn shifted(self, offset: usize) -> Site {
        match self {
            Site::Node(k) => Site::Node(k + offset),
            Site::Midpoint(k) => Site::Midpoint(k + offset),
        }
    }
}

/// The name of a constraint row: its family and where it holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Tag {
    pub family: Family,
    pub site: Site,
}

/// Which closed-chain constraint set holds on every node: the task's three
/// modes ([`crate::task::Mode`], docs/planner.md) and the planner's own.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    Exact,
    Normal,
    Rigid,
    /// Inverse kinematics of a grasp: both pad positions and normals given,
    /// no closed-chain rows.
    Grasp,
}

impl From<crate::task::Mode> for Mode {
    fn from(m: crate::task::Mode) -> Self {
        match m {
            crate::task::Mode::Exact => Mode::Exact,
            crate::task::Mode::Normal => Mode::Normal,
            crate::task::Mode::Rigid => Mode::Rigid,
        }
    }
}

/// The grasp references every node is held to (from the start pose or given).
#[derive(Debug, Clone)]
pub struct Grasp {
    /// T_L − T_R in the world frame (exact, normal).
    pub relative_translation: Vector3<f64>,
    /// R_Lᵀ (T_R − T_L) (rigid).
    pub relative_translation_local: Vector3<f64>,
    /// Start pad orientations.
    pub rotation_left: Matrix3<f64>,
    pub rotation_right: Matrix3<f64>,
    /// R_Lᵀ R_R at the start (rigid).
    pub relative_rotation: Matrix3<f64>,
    /// Reference pad normals (world) and two unit vectors orthogonal to each.
    pub normal_left: Vector3<f64>,
    pub normal_right: Vector3<f64>,
}

/// Two unit vectors completing n to an orthonormal basis.
pub fn orthonormal_pair(n: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let n = n.normalize();
    let a = if n.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    // Prefer the world axes themselves when n is a world axis.
    let e1 = (a - n * n.dot(&a)).normalize();
    let e2 = n.cross(&e1);
    (e1, e2)
}

impl Grasp {
    /// The references at configuration q.
    pub fn at(robot: &Robot, q: &[f64]) -> Self {
        let mut ws = robot.workspace();
        robot.fk(q, &mut ws).expect("q has the robot's dimension");
        let l = robot.pad_pose(&ws, Side::Left);
        let r = robot.pad_pose(&ws, Side::Right);
        let rl = *l.rotation.to_rotation_matrix().matrix();
        let rr = *r.rotation.to_rotation_matrix().matrix();
        let tl = l.translation.vector;
        let tr = r.translation.vector;
        Self {
            relative_translation: tl - tr,
            relative_translation_local: rl.transpose() * (tr - tl),
            rotation_left: rl,
            rotation_right: rr,
            relative_rotation: rl.transpose() * rr,
            normal_left: rl.column(2).into(),
            normal_right: rr.column(2).into(),
        }
    }
}

/// Inverse of the left Jacobian of SO(3) at rotation vector φ: the rotation
/// vector of exp([ω]×dt)·exp([φ]×) moves by J_l⁻¹(φ)·ω·dt.
pub fn left_jacobian_inverse(phi: &Vector3<f64>) -> Matrix3<f64> {
    let t = phi.norm();
    let k = skew(phi);
    let c = if t < 1e-6 {
        1.0 / 12.0 + t * t / 720.0
    } else {
        1.0 / (t * t) - (1.0 + t.cos()) / (2.0 * t * t.sin())
    };
    Matrix3::identity() - 0.5 * k + c * k * k
}

/// Directional derivative of [`left_jacobian_inverse`] at φ along δ:
/// d/dt J_l⁻¹(φ + tδ) at t = 0. With K = [φ]×, θ = ‖φ‖ and
/// J_l⁻¹ = I − ½K + c(θ)K², it is −½[δ]× + (c′(θ)/θ)(φ·δ)K² +
/// c(θ)([δ]×K + K[δ]×), where c′(θ)/θ = −2/θ⁴ + csc²(θ/2)/(4θ²) +
/// cot(θ/2)/(2θ³) (its series 1/360 + θ²/7560 + θ⁴/201600 below θ = 0.05,
/// where the closed form loses digits to cancellation).
pub fn left_jacobian_inverse_derivative(phi: &Vector3<f64>, delta: &Vector3<f64>) -> Matrix3<f64> {
    let t = phi.norm();
    let k = skew(phi);
    let d = skew(delta);
    let c = if t < 1e-6 {
        1.0 / 12.0 + t * t / 720.0
    } else {
        1.0 / (t * t) - (1.0 + t.cos()) / (2.0 * t * t.sin())
    };
    let dc_over_t = if t < 0.05 {
        let t2 = t * t;
        1.0 / 360.0 + t2 / 7560.0 + t2 * t2 / 201_600.0
    } else {
        let h = 0.5 * t;
        let (s, co) = h.sin_cos();
        -2.0 / t.powi(4) + 1.0 / (4.0 * t * t * s * s) + co / (s * 2.0 * t.powi(3))
    };
    -0.5 * d + (dc_over_t * phi.dot(delta)) * k * k + c * (d * k + k * d)
}

fn log_so3(r: &Matrix3<f64>) -> Vector3<f64> {
    crate::math::rotation_vector(r)
}

/// The pads at one configuration, and where its rows go.
struct Pads {
    /// Orientations and origins, world.
    rl: Matrix3<f64>,
    rr: Matrix3<f64>,
    tl: Vector3<f64>,
    tr: Vector3<f64>,
    site: Site,
    /// First gradient column.
    col0: usize,
    jacobian: bool,
}

/// The linear (top) and angular (bottom) rows of a pad Jacobian.
fn lin(j: &Matrix6xX<f64>) -> Matrix3xX<f64> {
    j.fixed_rows::<3>(0).into_owned()
}
fn ang(j: &Matrix6xX<f64>) -> Matrix3xX<f64> {
    j.fixed_rows::<3>(3).into_owned()
}

/// The pads' Jacobians and their derivatives at one configuration (what
/// [`Collocation::node_lagrangian_hessian`] works from).
struct PadDerivatives<'a> {
    jl: &'a Matrix6xX<f64>,
    jr: &'a Matrix6xX<f64>,
    /// ∂J/∂q_k, one per joint k.
    djl: &'a [Matrix6xX<f64>],
    djr: &'a [Matrix6xX<f64>],
    rl: Matrix3<f64>,
    rr: Matrix3<f64>,
    pl: Vector3<f64>,
    pr: Vector3<f64>,
}

/// A node's equality multipliers read in row order (missing ones are 0).
struct Cursor<'a> {
    eq: &'a [f64],
    at: usize,
}

impl Cursor<'_> {
    /// The next n (≤ 3) multipliers.
    fn take(&mut self, n: usize) -> Vector3<f64> {
        let mut v = Vector3::zeros();
        for i in 0..n {
            v[i] = self.eq.get(self.at + i).copied().unwrap_or(0.0);
        }
        self.at += n;
        v
    }
}

/// Rows row..row + 3 of column c.
fn v3(m: &Matrix6xX<f64>, row: usize, c: usize) -> Vector3<f64> {
    m.fixed_view::<3, 1>(row, c).into_owned()
}

/// λᵀ J_l⁻¹(φ) ω_j(q) with ω's derivative `dw(j, k)` and φ's Jacobian
/// column from `w(k)`: Hessian entries into h (dof × dof).
fn rotation_term(
    h: &mut nalgebra::DMatrix<f64>,
    dof: usize,
    lam: &Vector3<f64>,
    phi: &Vector3<f64>,
    w: &dyn Fn(usize) -> Vector3<f64>,
    dw: &dyn Fn(usize, usize) -> Vector3<f64>,
) {
    let jinv = left_jacobian_inverse(phi);
    let lj = jinv.transpose() * lam;
    for k in 0..dof {
        let phik = jinv * w(k);
        let dl = left_jacobian_inverse_derivative(phi, &phik).transpose() * lam;
        for j in 0..dof {
            h[(j, k)] += lj.dot(&dw(j, k)) + dl.dot(&w(j));
        }
    }
}

/// Settings of the collocation problem.
#[derive(Debug, Clone)]
pub struct Setup {
    pub nodes: usize,
    pub q_init: Vec<f64>,
    pub q_goal: Vec<f64>,
    /// Diagonal of Q_q and Q_u (one weight per joint).
    pub weight_q: Vec<f64>,
    pub weight_u: Vec<f64>,
    pub rest_smoothing: bool,
    pub mode: Mode,
    pub grasp: Grasp,
    /// Rigid mode: bound on the box rotation from its start, rad.
    pub max_tilt: f64,
    /// Rigid mode: cost weight on the squared box rotation, per node.
    pub tilt_weight: f64,
    /// Collision margin d_min, m; `None` disables collision constraints.
    pub collision_margin: Option<f64>,
    /// Pairs farther than margin + this are left out of a linearisation, m.
    pub collision_activation: f64,
    /// Pad origin targets (left, right), world (grasp inverse kinematics).
    pub pad_targets: Option<[Vector3<f64>; 2]>,
    /// Target of the pads' midpoint (the box centre) and the scale of its
    /// rows: a scale below 1 makes the ℓ1 merit give way on this target
    /// first, so an unreachable goal ends at the closest reachable one.
    pub box_centre: Option<(Vector3<f64>, f64)>,
    /// Also impose every row at each segment midpoint.
    pub midpoints: bool,
}

/// Conservative lower bounds on the checked pairs' signed distances: each
/// link's shapes enclosed in one sphere (in the link frame), a pair's
/// distance ≥ |c_a − c_b| − r_a − r_b. Cheap, and exact distances are only
/// needed for pairs whose bound is below what matters.
#[derive(Debug, Clone)]
pub struct PairBounds {
    /// Per pair: (link, centre, radius) of both links' spheres.
    pairs: Vec<[(usize, nalgebra::Point3<f64>, f64); 2]>,
}

impl PairBounds {
    pub fn new(robot: &Robot) -> Self {
        use crate::robot::Shape;
        use nalgebra::Point3;
        let sphere = |link: usize| -> (usize, Point3<f64>, f64) {
            let parts: Vec<(Point3<f64>, f64)> = robot.tree.links[link]
                .shapes
                .iter()
                .filter_map(|s| match s {
                    Shape::Capsule { a, b, radius } => {
                        Some((nalgebra::center(a, b), 0.5 * (b - a).norm() + radius))
                    }
                    Shape::Cuboid { pose, half_extents } => {
                        Some((Point3::from(pose.translation.vector), half_extents.norm()))
                    }
                    Shape::Cylinder {
                        pose,
                        radius,
                        half_length,
                    } => Some((
                        Point3::from(pose.translation.vector),
                        radius.hypot(*half_length),
                    )),
                    Shape::Mesh { .. } => None,
                })
                .collect();
            if parts.is_empty() {
                return (link, Point3::origin(), f64::INFINITY);
            }
            let c = parts
                .iter()
                .fold(Vector3::zeros(), |acc, (p, _)| acc + p.coords)
                / parts.len() as f64;
            let c = Point3::from(c);
            let r = parts
                .iter()
                .map(|(p, r)| (p - c).norm() + r)
                .fold(0.0f64, f64::max);
            (link, c, r)
        };
        Self {
            pairs: robot
                .collision
                .pairs()
                .iter()
                .map(|p| [sphere(p.link_a), sphere(p.link_b)])
                .collect(),
        }
    }

    /// Lower bound on pair `i`'s signed distance at the link poses `frames`
    /// (−∞ when a link has no bounded shape).
    pub fn lower(&self, frames: &crate::robot::Frames, i: usize) -> f64 {
        let [(la, ca, ra), (lb, cb, rb)] = &self.pairs[i];
        if !(ra.is_finite() && rb.is_finite()) {
            return f64::NEG_INFINITY;
        }
        let a = frames.poses[*la] * ca;
        let b = frames.poses[*lb] * cb;
        (b - a).norm() - ra - rb
    }
}

/// The collocation NLP over the free nodes.
pub struct Collocation<'a> {
    pub robot: &'a Robot,
    pub setup: Setup,
    dof: usize,
    ws: Workspace,
    jl: Matrix6xX<f64>,
    jr: Matrix6xX<f64>,
    /// ∂J/∂q_k of both pads (curvature).
    djl: Vec<Matrix6xX<f64>>,
    djr: Vec<Matrix6xX<f64>>,
    dists: Vec<PairDistance>,
    bounds: PairBounds,
    grad: Vec<f64>,
    e_left: (Vector3<f64>, Vector3<f64>),
    e_right: (Vector3<f64>, Vector3<f64>),
}

impl<'a> Collocation<'a> {
    pub fn new(robot: &'a Robot, setup: Setup) -> Self {
        let dof = robot.dof();
        assert!(setup.nodes >= 2);
        assert_eq!(setup.q_init.len(), dof);
        assert_eq!(setup.q_goal.len(), dof);
        let e_left = orthonormal_pair(&setup.grasp.normal_left);
        let e_right = orthonormal_pair(&setup.grasp.normal_right);
        Self {
            robot,
            dof,
            ws: robot.workspace(),
            jl: robot.jacobian_buffer(),
            jr: robot.jacobian_buffer(),
            djl: vec![robot.jacobian_buffer(); dof],
            djr: vec![robot.jacobian_buffer(); dof],
            dists: Vec::new(),
            bounds: PairBounds::new(robot),
            grad: vec![0.0; dof],
            e_left,
            e_right,
            setup,
        }
    }

    /// The kinematics of the last configuration [`Collocation::node_rows`]
    /// evaluated (its link poses, for checks that need them too).
    pub fn workspace(&self) -> &Workspace {
        &self.ws
    }

    /// Number of free nodes.
    pub fn free_nodes(&self) -> usize {
        self.setup.nodes.saturating_sub(2)
    }

    /// All nodes' configurations from the free variables.
    pub fn nodes_from(&self, x: &[f64]) -> Vec<Vec<f64>> {
        let mut out = Vec::with_capacity(self.setup.nodes);
        out.push(self.setup.q_init.clone());
        for k in 0..self.free_nodes() {
            out.push(x[k * self.dof..(k + 1) * self.dof].to_vec());
        }
        if self.setup.nodes >= 2 {
            out.push(self.setup.q_goal.clone());
        }
        out
    }

    /// Linear interpolation between q_init and q_goal (the initial guess).
    pub fn interpolation(&self) -> Vec<f64> {
        let n = self.setup.nodes;
        let mut x = Vec::with_capacity(self.free_nodes() * self.dof);
        for k in 1..n - 1 {
            let s = k as f64 / (n - 1) as f64;
            for j in 0..self.dof {
                x.push(self.setup.q_init[j] * (1.0 - s) + self.setup.q_goal[j] * s);
            }
        }
        x
    }

    fn node(&self, x: &[f64], k: usize) -> Vec<f64> {
        // k: 0-based node index over all nodes.
        if k == 0 {
            self.setup.q_init.clone()
        } else if k == self.setup.nodes - 1 {
            self.setup.q_goal.clone()
        } else {
            x[(k - 1) * self.dof..k * self.dof].to_vec()
        }
    }

    /// Box rotation from its start at q (rigid mode's cone vector) and, if
    /// asked, its Jacobian J_l⁻¹(φ)·J_ω,L (3 × dof).
    fn tilt(&mut self, q: &[f64], jacobian: bool) -> (Vector3<f64>, Option<Matrix3xX<f64>>) {
        self.robot.fk(q, &mut self.ws).expect("dimension checked");
        let l = self.robot.pad_pose(&self.ws, Side::Left);
        let rl = l.rotation.to_rotation_matrix();
        let phi = log_so3(&(rl.matrix() * self.setup.grasp.rotation_left.transpose()));
        let j = jacobian.then(|| {
            self.robot.pad_jacobian(&self.ws, Side::Left, &mut self.jl);
            left_jacobian_inverse(&phi) * self.jl.fixed_rows::<3>(3)
        });
        (phi, j)
    }

    fn tilt_cost_active(&self) -> bool {
        self.setup.mode == Mode::Rigid && self.setup.tilt_weight > 0.0
    }

    /// Rows of one configuration `q` placed at node `node` (0-based over all
    /// nodes); gradient columns start at `col0`.
    pub fn node_rows(
        &mut self,
        q: &[f64],
        node: usize,
        col0: usize,
        jacobian: bool,
        out: &mut Constraints,
    ) {
        self.rows_at(q, Site::Node(node), col0, jacobian, out);
    }

    /// Rows of one configuration `q` at `site`; gradient columns start at
    /// `col0`.
    fn rows_at(
        &mut self,
        q: &[f64],
        site: Site,
        col0: usize,
        jacobian: bool,
        out: &mut Constraints,
    ) {
        let robot = self.robot;
        robot.fk(q, &mut self.ws).expect("dimension checked");
        let l = robot.pad_pose(&self.ws, Side::Left);
        let r = robot.pad_pose(&self.ws, Side::Right);
        if jacobian {
            robot.pad_jacobian(&self.ws, Side::Left, &mut self.jl);
            robot.pad_jacobian(&self.ws, Side::Right, &mut self.jr);
        }
        let at = Pads {
            rl: *l.rotation.to_rotation_matrix().matrix(),
            rr: *r.rotation.to_rotation_matrix().matrix(),
            tl: l.translation.vector,
            tr: r.translation.vector,
            site,
            col0,
            jacobian,
        };
        self.position_rows(&at, out);
        self.orientation_rows(&at, out);
        if let Some(margin) = self.setup.collision_margin {
            self.collision_rows(&at, margin, out);
        }
    }

    /// Three rows of value `v` and gradient `m` (1×dof rows, or none).
    fn push3(
        &self,
        at: &Pads,
        rows: &mut Rows,
        f: Family,
        v: Vector3<f64>,
        m: Option<Matrix3xX<f64>>,
    ) {
        let tag = Tag {
            family: f,
            site: at.site,
        };
        for i in 0..3 {
            match &m {
                Some(m) => rows.push(
                    v[i],
                    tag,
                    (0..self.dof).filter_map(|c| {
                        let x = m[(i, c)];
                        (x != 0.0).then_some((at.col0 + c, x))
                    }),
                ),
                None => rows.push(v[i], tag, std::iter::empty()),
            }
        }
    }

    /// The translation rows: T_L − T_R (exact, normal), the pad targets and
    /// the box centre target.
    fn position_rows(&self, at: &Pads, out: &mut Constraints) {
        let (jl, jr, jacobian) = (&self.jl, &self.jr, at.jacobian);
        let g = &self.setup.grasp;
        match self.setup.mode {
            Mode::Exact | Mode::Normal => {
                let v = at.tl - at.tr - g.relative_translation;
                let m = jacobian.then(|| lin(jl) - lin(jr));
                self.push3(at, &mut out.eq, Family::RelativeTranslation, v, m);
            }
            Mode::Rigid | Mode::Grasp => {}
        }
        if let Some([pl, pr]) = self.setup.pad_targets {
            let m = jacobian.then(|| lin(jl));
            self.push3(at, &mut out.eq, Family::LeftPosition, at.tl - pl, m);
            let m = jacobian.then(|| lin(jr));
            self.push3(at, &mut out.eq, Family::RightPosition, at.tr - pr, m);
        }
        if let Some((c, scale)) = self.setup.box_centre {
            let v = ((at.tl + at.tr) * 0.5 - c) * scale;
            let m = jacobian.then(|| (lin(jl) + lin(jr)) * (0.5 * scale));
            self.push3(at, &mut out.eq, Family::BoxPosition, v, m);
        }
    }

    /// The rotation rows of the mode: both orientations (exact), both
    /// normals (normal, grasp), the relative pose and the tilt cone (rigid).
    fn orientation_rows(&self, at: &Pads, out: &mut Constraints) {
        let (jl, jr, jacobian) = (&self.jl, &self.jr, at.jacobian);
        let (rl, rr) = (at.rl, at.rr);
        let g = &self.setup.grasp;
        match self.setup.mode {
            Mode::Exact => {
                for (f, rot, r0, j) in [
                    (Family::LeftOrientation, rl, g.rotation_left, jl),
                    (Family::RightOrientation, rr, g.rotation_right, jr),
                ] {
                    let phi = log_so3(&(rot * r0.transpose()));
                    let m = jacobian.then(|| left_jacobian_inverse(&phi) * ang(j));
                    self.push3(at, &mut out.eq, f, phi, m);
                }
            }
            Mode::Normal | Mode::Grasp => {
                for (f, rot, (e1, e2), j) in [
                    (Family::LeftNormal, rl, self.e_left, jl),
                    (Family::RightNormal, rr, self.e_right, jr),
                ] {
                    let n: Vector3<f64> = rot.column(2).into();
                    let tag = Tag {
                        family: f,
                        site: at.site,
                    };
                    for e in [e1, e2] {
                        let row = n.cross(&e);
                        if jacobian {
                            let a = j.fixed_rows::<3>(3);
                            out.eq.push(
                                n.dot(&e),
                                tag,
                                (0..self.dof).filter_map(|c| {
                                    let x = row.dot(&a.column(c));
                                    (x != 0.0).then_some((at.col0 + c, x))
                                }),
                            );
                        } else {
                            out.eq.push(n.dot(&e), tag, std::iter::empty());
                        }
                    }
                }
            }
            Mode::Rigid => self.rigid_rows(at, out),
        }
    }

    /// Rigid mode: the pads' relative pose (R_Lᵀ(T_R − T_L), R_Lᵀ R_R) and
    /// the cone on the box's rotation from its start.
    fn rigid_rows(&self, at: &Pads, out: &mut Constraints) {
        let (jl, jr, jacobian) = (&self.jl, &self.jr, at.jacobian);
        let (rl, rr) = (at.rl, at.rr);
        let g = &self.setup.grasp;
        let d = at.tr - at.tl;
        let v = rl.transpose() * d - g.relative_translation_local;
        let m = jacobian.then(|| rl.transpose() * ((lin(jr) - lin(jl)) + skew(&d) * ang(jl)));
        self.push3(at, &mut out.eq, Family::RelativeTranslationLocal, v, m);
        let e = rr * g.relative_rotation.transpose() * rl.transpose();
        let phi = log_so3(&e);
        let m = jacobian.then(|| left_jacobian_inverse(&phi) * (ang(jr) - e * ang(jl)));
        self.push3(at, &mut out.eq, Family::RelativeRotation, phi, m);
        // Box rotation cone.
        let phi = log_so3(&(rl * g.rotation_left.transpose()));
        let mut rows = Rows::default();
        let m = jacobian.then(|| left_jacobian_inverse(&phi) * ang(jl));
        self.push3(at, &mut rows, Family::Tilt, phi, m);
        out.cones.push(Cone {
            radius: self.setup.max_tilt,
            tag: Tag {
                family: Family::Tilt,
                site: at.site,
            },
            rows,
        });
    }

    /// d(q) ≥ margin for the pairs within `margin + activation` (the
    /// kinematics as [`Collocation::rows_at`] left them). Pairs whose
    /// bounding spheres, or then whose closed-form lower bound
    /// ([`crate::robot::collision::CollisionModel::lower_bound`]), are
    /// farther apart than that cannot give a row: no exact distance.
    fn collision_rows(&mut self, at: &Pads, margin: f64, out: &mut Constraints) {
        use crate::robot::collision::LOWER_BOUND_SLACK;
        let robot = self.robot;
        let reach = margin + self.setup.collision_activation;
        self.dists.clear();
        for i in 0..robot.collision.pairs().len() {
            if self.bounds.lower(&self.ws.frames, i) <= reach
                && robot.collision.lower_bound(&self.ws.frames, i) <= reach + LOWER_BOUND_SLACK
            {
                self.dists
                    .push(robot.collision.distance(&self.ws.frames, i));
            }
        }
        let tag = Tag {
            family: Family::Collision,
            site: at.site,
        };
        for d in &self.dists {
            if d.distance > reach {
                continue;
            }
            if at.jacobian {
                robot.distance_gradient(&self.ws, d, &mut self.grad);
                let grad = &self.grad;
                out.ineq.push(
                    margin - d.distance,
                    tag,
                    (0..self.dof)
                        .filter_map(|c| (grad[c] != 0.0).then_some((at.col0 + c, -grad[c]))),
                );
            } else {
                out.ineq.push(margin - d.distance, tag, std::iter::empty());
            }
        }
    }

    /// The collision rows at every segment midpoint (q[k] + q[k+1])/2,
    /// tagged [`Site::Midpoint`]`(k)`; a row's gradient is split ½/½
    /// over the segment's free end nodes. (The grasp rows are not repeated
    /// there: 6–9 more equations per segment on 10 joints over-determine the
    /// chain; their between-node drift is reported per segment instead.)
    fn midpoint_rows(&mut self, x: &[f64], jacobian: bool, out: &mut Constraints) {
        let n = self.setup.nodes;
        let d = self.dof;
        let mut tmp = Constraints::default();
        for k in 0..n - 1 {
            let (a, b) = (self.node(x, k), self.node(x, k + 1));
            let q: Vec<f64> = a.iter().zip(&b).map(|(u, v)| 0.5 * (u + v)).collect();
            tmp.clear();
            self.rows_at(&q, Site::Midpoint(k), 0, jacobian, &mut tmp);
            let cols: Vec<usize> = [k, k + 1]
                .into_iter()
                .filter(|&j| j >= 1 && j + 1 < n)
                .map(|j| (j - 1) * d)
                .collect();
            let split = |rows: &Rows, i: usize| -> Vec<(usize, f64)> {
                rows.entries(i)
                    .flat_map(|(c, v)| cols.iter().map(move |&off| (off + c, 0.5 * v)))
                    .collect()
            };
            for i in 0..tmp.ineq.len() {
                out.ineq
                    .push(tmp.ineq.value[i], tmp.ineq.tag[i], split(&tmp.ineq, i));
            }
        }
    }

    /// Exact Hessian ∇²(Σ λᵢcᵢ)(q) (dof × dof, symmetric) of one node's
    /// closed-chain, target and tilt rows weighted by their multipliers `eq`
    /// (in the order [`Collocation::node_rows`] writes them) and `cone`
    /// (the tilt cone's three rows, rigid mode; empty otherwise), plus
    /// `tilt_weight`·∇²‖φ‖² (the rigid mode's tilt cost, exact:
    /// 2w(J_φᵀJ_φ + Σφᵢ∇²φᵢ)). Closed form from the pads' Jacobians and
    /// their derivatives ([`crate::robot::Kinematics::jacobian_derivatives`]);
    /// rotation rows through [`left_jacobian_inverse_derivative`]. Collision
    /// rows are not included.
    pub fn node_lagrangian_hessian(
        &mut self,
        q: &[f64],
        eq: &[f64],
        cone: &[f64],
        tilt_weight: f64,
    ) -> nalgebra::DMatrix<f64> {
        let robot = self.robot;
        robot.fk(q, &mut self.ws).expect("dimension checked");
        let l = robot.pad_pose(&self.ws, Side::Left);
        let r = robot.pad_pose(&self.ws, Side::Right);
        robot.pad_jacobian(&self.ws, Side::Left, &mut self.jl);
        robot.pad_jacobian(&self.ws, Side::Right, &mut self.jr);
        let (pl, pr) = (l.translation.vector, r.translation.vector);
        for (side, p, j, dj) in [
            (Side::Left, pl, &self.jl, &mut self.djl),
            (Side::Right, pr, &self.jr, &mut self.djr),
        ] {
            let link = robot.arm(side).pad_link;
            robot
                .kin
                .jacobian_derivatives(&robot.tree, &self.ws.frames, link, &p, j, dj);
        }
        let k = PadDerivatives {
            jl: &self.jl,
            jr: &self.jr,
            djl: &self.djl,
            djr: &self.djr,
            rl: *l.rotation.to_rotation_matrix().matrix(),
            rr: *r.rotation.to_rotation_matrix().matrix(),
            pl,
            pr,
        };
        let mut lam = Cursor { eq, at: 0 };
        let mut h = nalgebra::DMatrix::<f64>::zeros(self.dof, self.dof);
        self.translation_hessian(&k, &mut lam, &mut h);
        match self.setup.mode {
            Mode::Exact => self.orientation_hessian(&k, &mut lam, &mut h),
            Mode::Normal | Mode::Grasp => self.normal_hessian(&k, &mut lam, &mut h),
            Mode::Rigid => {
                self.rigid_hessian(&k, &mut lam, &mut h);
                self.tilt_hessian(&k, cone, tilt_weight, &mut h);
            }
        }
        // Exact second derivatives are symmetric; symmetrise the round-off.
        (&h + h.transpose()) * 0.5
    }

    /// The translation rows' curvature: T_L − T_R (exact, normal), the pad
    /// targets and the box centre target.
    fn translation_hessian(
        &self,
        k: &PadDerivatives<'_>,
        lam: &mut Cursor<'_>,
        h: &mut nalgebra::DMatrix<f64>,
    ) {
        let (dof, djl, djr) = (self.dof, k.djl, k.djr);
        match self.setup.mode {
            Mode::Exact | Mode::Normal => {
                let lam = lam.take(3);
                for k in 0..dof {
                    for j in 0..dof {
                        h[(j, k)] += lam.dot(&(v3(&djl[k], 0, j) - v3(&djr[k], 0, j)));
                    }
                }
            }
            Mode::Rigid | Mode::Grasp => {}
        }
        if self.setup.pad_targets.is_some() {
            for dj in [djl, djr] {
                let lam = lam.take(3);
                for k in 0..dof {
                    for j in 0..dof {
                        h[(j, k)] += lam.dot(&v3(&dj[k], 0, j));
                    }
                }
            }
        }
        if let Some((_, scale)) = self.setup.box_centre {
            let lam = lam.take(3) * (0.5 * scale);
            for k in 0..dof {
                for j in 0..dof {
                    h[(j, k)] += lam.dot(&(v3(&djl[k], 0, j) + v3(&djr[k], 0, j)));
                }
            }
        }
    }

    /// Exact mode: both pad orientations' curvature.
    fn orientation_hessian(
        &self,
        k: &PadDerivatives<'_>,
        lam: &mut Cursor<'_>,
        h: &mut nalgebra::DMatrix<f64>,
    ) {
        let g = &self.setup.grasp;
        for (rot, r0, jx, djx) in [
            (k.rl, g.rotation_left, k.jl, k.djl),
            (k.rr, g.rotation_right, k.jr, k.djr),
        ] {
            let lam = lam.take(3);
            let phi = log_so3(&(rot * r0.transpose()));
            rotation_term(h, self.dof, &lam, &phi, &|j| v3(jx, 3, j), &|j, k| {
                v3(&djx[k], 3, j)
            });
        }
    }

    /// Normal and grasp modes: both pad normals' curvature.
    fn normal_hessian(
        &self,
        k: &PadDerivatives<'_>,
        lam: &mut Cursor<'_>,
        h: &mut nalgebra::DMatrix<f64>,
    ) {
        let dof = self.dof;
        for (rot, (e1, e2), jx, djx) in [
            (k.rl, self.e_left, k.jl, k.djl),
            (k.rr, self.e_right, k.jr, k.djr),
        ] {
            let lam = lam.take(2);
            let w = e1 * lam[0] + e2 * lam[1];
            let n: Vector3<f64> = rot.column(2).into();
            for k in 0..dof {
                let akn = v3(jx, 3, k).cross(&n);
                for j in 0..dof {
                    h[(j, k)] +=
                        v3(&djx[k], 3, j).cross(&n).dot(&w) + v3(jx, 3, j).cross(&akn).dot(&w);
                }
            }
        }
    }

    /// Rigid mode: the relative pose rows' curvature.
    fn rigid_hessian(
        &self,
        k: &PadDerivatives<'_>,
        lam: &mut Cursor<'_>,
        h: &mut nalgebra::DMatrix<f64>,
    ) {
        let (dof, jl, jr, djl, djr) = (self.dof, k.jl, k.jr, k.djl, k.djr);
        let g = &self.setup.grasp;
        // R_Lᵀ(T_R − T_L): with μ = R_L λ and d = T_R − T_L, the
        // weighted gradient is μ·(∂d_j + d × ω_L,j).
        let mu = k.rl * lam.take(3);
        let d = k.pr - k.pl;
        for k in 0..dof {
            let dk = v3(jr, 0, k) - v3(jl, 0, k);
            let dmu = v3(jl, 3, k).cross(&mu);
            for j in 0..dof {
                let dj = v3(jr, 0, j) - v3(jl, 0, j);
                let alj = v3(jl, 3, j);
                let ddj = v3(&djr[k], 0, j) - v3(&djl[k], 0, j);
                h[(j, k)] += dmu.dot(&(dj + d.cross(&alj)))
                    + mu.dot(&(ddj + dk.cross(&alj) + d.cross(&v3(&djl[k], 3, j))));
            }
        }
        // log(R_R G R_Lᵀ) (G = relative_rotationᵀ): ω_E = ω_R − E ω_L.
        let lam = lam.take(3);
        let e = k.rr * g.relative_rotation.transpose() * k.rl.transpose();
        let phi = log_so3(&e);
        let we = |j: usize| v3(jr, 3, j) - e * v3(jl, 3, j);
        let dwe = |j: usize, k: usize| {
            v3(&djr[k], 3, j) - we(k).cross(&(e * v3(jl, 3, j))) - e * v3(&djl[k], 3, j)
        };
        rotation_term(h, dof, &lam, &phi, &we, &dwe);
    }

    /// Rigid mode: the tilt cone's multipliers `cone` and the tilt cost.
    fn tilt_hessian(
        &self,
        k: &PadDerivatives<'_>,
        cone: &[f64],
        tilt_weight: f64,
        h: &mut nalgebra::DMatrix<f64>,
    ) {
        let (jl, djl) = (k.jl, k.djl);
        let phi = log_so3(&(k.rl * self.setup.grasp.rotation_left.transpose()));
        let mut lam = Vector3::zeros();
        for i in 0..3 {
            lam[i] = cone.get(i).copied().unwrap_or(0.0);
        }
        lam += phi * (2.0 * tilt_weight);
        rotation_term(h, self.dof, &lam, &phi, &|j| v3(jl, 3, j), &|j, k| {
            v3(&djl[k], 3, j)
        });
        if tilt_weight > 0.0 {
            let jphi = left_jacobian_inverse(&phi) * jl.fixed_rows::<3>(3);
            *h += (jphi.transpose() * &jphi) * (2.0 * tilt_weight);
        }
    }

    /// Σ λᵢ ∇cᵢ at q for the rows `rows` of one node (multipliers in the
    /// same order), into `g` (length dof).
    fn weighted_gradient(&mut self, q: &[f64], node: usize, m: &NodeMultipliers, g: &mut [f64]) {
        let mut c = Constraints::default();
        self.node_rows(q, node, 0, true, &mut c);
        g.fill(0.0);
        let add = |rows: &Rows, lam: &[f64], g: &mut [f64]| {
            for (i, &l) in lam.iter().enumerate().take(rows.len()) {
                for (col, v) in rows.entries(i) {
                    g[col] += l * v;
                }
            }
        };
        add(&c.eq, &m.eq, g);
        if c.ineq.len() == m.ineq.len() {
            add(&c.ineq, &m.ineq, g);
        }
        for (k, cone) in c.cones.iter().enumerate() {
            if let Some(l) = m.cone.get(k) {
                add(&cone.rows, l, g);
            }
        }
    }
}

#[derive(Default)]
struct NodeMultipliers {
    eq: Vec<f64>,
    ineq: Vec<f64>,
    cone: Vec<Vec<f64>>,
}

impl Problem for Collocation<'_> {
    type Tag = Tag;
    fn dim(&self) -> usize {
        self.free_nodes() * self.dof
    }

    fn hessian(&self) -> Vec<(usize, usize, f64)> {
        let n = self.setup.nodes;
        let d = self.dof;
        let free = |k: usize| k >= 1 && k + 1 < n;
        let col = |k: usize, j: usize| (k - 1) * d + j;
        let mut h = Vec::new();
        for k in 1..n.saturating_sub(1) {
            for j in 0..d {
                h.push((col(k, j), col(k, j), 2.0 * self.setup.weight_q[j]));
            }
        }
        let mut diff = |nodes: &[(usize, f64)]| {
            for &(a, ca) in nodes {
                for &(b, cb) in nodes {
                    if free(a) && free(b) && a <= b {
                        for j in 0..d {
                            h.push((col(a, j), col(b, j), 2.0 * self.setup.weight_u[j] * ca * cb));
                        }
                    }
                }
            }
        };
        for k in 0..n.saturating_sub(2) {
            diff(&[(k, 1.0), (k + 1, -2.0), (k + 2, 1.0)]);
        }
        if self.setup.rest_smoothing && n >= 2 {
            diff(&[(0, -1.0), (1, 1.0)]);
            diff(&[(n - 2, -1.0), (n - 1, 1.0)]);
        }
        // The rigid mode's tilt cost is not quadratic: its exact Hessian
        // is added in `curvature`.
        h
    }

    fn cost(&mut self, x: &[f64]) -> f64 {
        let n = self.setup.nodes;
        let d = self.dof;
        let s = &self.setup;
        let mut f = 0.0;
        let nodes: Vec<Vec<f64>> = (0..n).map(|k| self.node(x, k)).collect();
        for q in &nodes {
            for j in 0..d {
                f += s.weight_q[j] * (s.q_goal[j] - q[j]).powi(2);
            }
        }
        for k in 0..n.saturating_sub(2) {
            for j in 0..d {
                f +=
                    s.weight_u[j] * (nodes[k + 2][j] - 2.0 * nodes[k + 1][j] + nodes[k][j]).powi(2);
            }
        }
        if s.rest_smoothing && n >= 2 {
            for j in 0..d {
                f += s.weight_u[j] * (nodes[1][j] - nodes[0][j]).powi(2);
                f += s.weight_u[j] * (nodes[n - 1][j] - nodes[n - 2][j]).powi(2);
            }
        }
        if self.tilt_cost_active() {
            let w = self.setup.tilt_weight;
            for k in 1..n - 1 {
                f += w * self.tilt(&nodes[k], false).0.norm_squared();
            }
        }
        f
    }

    fn gradient(&mut self, x: &[f64], g: &mut [f64]) {
        let n = self.setup.nodes;
        let d = self.dof;
        let s = &self.setup;
        g.fill(0.0);
        let nodes: Vec<Vec<f64>> = (0..n).map(|k| self.node(x, k)).collect();
        let free = |k: usize| k >= 1 && k + 1 < n;
        let col = |k: usize, j: usize| (k - 1) * d + j;
        for (k, q) in nodes.iter().enumerate() {
            if free(k) {
                for j in 0..d {
                    g[col(k, j)] += -2.0 * s.weight_q[j] * (s.q_goal[j] - q[j]);
                }
            }
        }
        let mut diff = |terms: &[(usize, f64)]| {
            for j in 0..d {
                let r: f64 = terms.iter().map(|&(k, c)| c * nodes[k][j]).sum();
                for &(k, c) in terms {
                    if free(k) {
                        g[col(k, j)] += 2.0 * s.weight_u[j] * r * c;
                    }
                }
            }
        };
        for k in 0..n.saturating_sub(2) {
            diff(&[(k, 1.0), (k + 1, -2.0), (k + 2, 1.0)]);
        }
        if s.rest_smoothing && n >= 2 {
            diff(&[(0, -1.0), (1, 1.0)]);
            diff(&[(n - 2, -1.0), (n - 1, 1.0)]);
        }
        if self.tilt_cost_active() {
            let w = self.setup.tilt_weight;
            for k in 1..n - 1 {
                let (phi, j) = self.tilt(&nodes[k], true);
                let gk = j.expect("asked for").transpose() * phi * (2.0 * w);
                for c in 0..d {
                    g[col(k, c)] += gk[c];
                }
            }
        }
    }

    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let k = self.free_nodes();
        let lo = (0..k)
            .flat_map(|_| self.robot.lower.iter().copied())
            .collect();
        let hi = (0..k)
            .flat_map(|_| self.robot.upper.iter().copied())
            .collect();
        (lo, hi)
    }

    fn constraints(&mut self, x: &[f64], jacobian: bool, out: &mut Constraints) {
        out.clear();
        for k in 1..self.setup.nodes.saturating_sub(1) {
            let q = x[(k - 1) * self.dof..k * self.dof].to_vec();
            self.node_rows(&q, k, (k - 1) * self.dof, jacobian, out);
        }
        if self.setup.midpoints {
            self.midpoint_rows(x, jacobian, out);
        }
    }

    fn curvature(
        &mut self,
        x: &[f64],
        con: &Constraints,
        m: &Multipliers,
    ) -> Vec<(usize, usize, f64)> {
        // Block-diagonal (per node): the exact Hessian of the node's
        // Σλᵢcᵢ (closed form, `node_lagrangian_hessian`), collision rows by
        // forward differences where their multipliers are nonzero.
        let d = self.dof;
        let mut out = Vec::new();
        let Some(mut per_node) = self.multipliers_by_node(con, m) else {
            return out;
        };
        let tilt_weight = if self.tilt_cost_active() {
            self.setup.tilt_weight
        } else {
            0.0
        };
        let diag: Vec<f64> = self.setup.weight_q.iter().map(|w| 2.0 * w).collect();
        for k in 1..self.setup.nodes.saturating_sub(1) {
            let nm = std::mem::take(&mut per_node[k]);
            let q = x[(k - 1) * d..k * d].to_vec();
            let cone = nm.cone.first().map(|c| c.as_slice()).unwrap_or(&[]);
            let mut hs = self.node_lagrangian_hessian(&q, &nm.eq, cone, tilt_weight);
            if nm.ineq.iter().any(|l| *l != 0.0) {
                hs += self.collision_curvature(&q, k, &nm.ineq);
            }
            let hs = convexified(hs, &diag);
            for a in 0..d {
                for b in a..d {
                    let v = hs[(a, b)];
                    if v != 0.0 {
                        out.push(((k - 1) * d + a, (k - 1) * d + b, v));
                    }
                }
            }
        }
        out
    }
}

impl Collocation<'_> {
    /// The flat multipliers split by node, following the row tags of `con`
    /// (the linearisation at x the SQP just made: no re-evaluation); `None`
    /// when they do not match its rows. Midpoint rows contribute no
    /// curvature.
    fn multipliers_by_node(
        &self,
        con: &Constraints,
        m: &Multipliers,
    ) -> Option<Vec<NodeMultipliers>> {
        if con.eq.len() != m.eq.len()
            || con.ineq.len() != m.ineq.len()
            || con.cones.len() != m.cone.len()
        {
            return None;
        }
        let mut per_node: Vec<NodeMultipliers> = (0..self.setup.nodes)
            .map(|_| NodeMultipliers::default())
            .collect();
        let node = |t: &Tag| match t.site {
            Site::Node(k) => Some(k),
            Site::Midpoint(_) => None,
        };
        for (t, l) in con.eq.tag.iter().zip(&m.eq) {
            if let Some(pn) = node(t).and_then(|k| per_node.get_mut(k)) {
                pn.eq.push(*l);
            }
        }
        for (t, l) in con.ineq.tag.iter().zip(&m.ineq) {
            if let Some(pn) = node(t).and_then(|k| per_node.get_mut(k)) {
                pn.ineq.push(*l);
            }
        }
        for (c, l) in con.cones.iter().zip(&m.cone) {
            if let Some(pn) = node(&c.tag).and_then(|k| per_node.get_mut(k)) {
                pn.cone.push(l.clone());
            }
        }
        Some(per_node)
    }

    /// The collision rows' curvature at node k (parry's distances have no
    /// closed-form second derivative): forward differences (step 1e-6 rad)
    /// of Σλ∇d for the multipliers `ineq`, symmetrised.
    fn collision_curvature(&mut self, q: &[f64], k: usize, ineq: &[f64]) -> nalgebra::DMatrix<f64> {
        let d = self.dof;
        let h = 1e-6;
        let (mut g0, mut g1) = (vec![0.0; d], vec![0.0; d]);
        let only = NodeMultipliers {
            ineq: ineq.to_vec(),
            ..NodeMultipliers::default()
        };
        self.weighted_gradient(q, k, &only, &mut g0);
        let mut hm = nalgebra::DMatrix::<f64>::zeros(d, d);
        for j in 0..d {
            let mut qp = q.to_vec();
            qp[j] += h;
            self.weighted_gradient(&qp, k, &only, &mut g1);
            for i in 0..d {
                hm[(i, j)] = (g1[i] - g0[i]) / h;
            }
        }
        (&hm + hm.transpose()) * 0.5
    }
}

/// The cost Hessian is diag(2Q_q) = `diag` plus PSD terms: a node block C
/// is kept as it is when C + diag(2Q_q) is positive definite (then the QP
/// stays convex); otherwise C + diag(2Q_q) is projected onto the PSD cone
/// (negative eigenvalues clipped) and diag(2Q_q) taken off again.
fn convexified(mut hs: nalgebra::DMatrix<f64>, diag: &[f64]) -> nalgebra::DMatrix<f64> {
    let d = diag.len();
    let mut shifted = hs.clone();
    for i in 0..d {
        shifted[(i, i)] += diag[i];
    }
    if shifted.clone().cholesky().is_none() {
        let eig = SymmetricEigen::new(shifted);
        let vals = eig.eigenvalues.map(|v| v.max(0.0));
        hs = &eig.eigenvectors
            * nalgebra::DMatrix::from_diagonal(&vals)
            * eig.eigenvectors.transpose();
        for i in 0..d {
            hs[(i, i)] -= diag[i];
        }
    }
    hs
}

/// Rotation helper for tests and reports: angle of R₁ᵀR₂, rad.
pub fn rotation_angle(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(a.transpose() * b))
        .angle()
}
