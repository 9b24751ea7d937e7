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

use nalgebra::{Matrix3, Matrix6xX, Rotation3, SymmetricEigen, UnitQuaternion, Vector3};

use super::sqp::{self, Cone, Multipliers, Problem};

/// Constraint rows named by [`Tag`].
pub type Constraints = sqp::Constraints<Tag>;
/// Sparse rows named by [`Tag`].
pub type Rows = sqp::Rows<Tag>;
use crate::math::skew;
use crate::robot::{ChainJoint, Kinematics, PairDistance, Robot, Side, Workspace};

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

/// c(θ) of J_l⁻¹ = I − ½K + c(θ)K² (its series below θ = 1e-6).
fn lji_c(t: f64) -> f64 {
    if t < 1e-6 {
        1.0 / 12.0 + t * t / 720.0
    } else {
        1.0 / (t * t) - (1.0 + t.cos()) / (2.0 * t * t.sin())
    }
}

/// c′(θ)/θ (see [`left_jacobian_inverse_derivative`]).
fn lji_dc_over_t(t: f64) -> f64 {
    if t < 0.05 {
        let t2 = t * t;
        1.0 / 360.0 + t2 / 7560.0 + t2 * t2 / 201_600.0
    } else {
        let h = 0.5 * t;
        let (s, co) = h.sin_cos();
        -2.0 / t.powi(4) + 1.0 / (4.0 * t * t * s * s) + co / (s * 2.0 * t.powi(3))
    }
}

/// Inverse of the left Jacobian of SO(3) at rotation vector φ: the rotation
/// vector of exp([ω]×dt)·exp([φ]×) moves by J_l⁻¹(φ)·ω·dt.
pub fn left_jacobian_inverse(phi: &Vector3<f64>) -> Matrix3<f64> {
    let t = phi.norm();
    let k = skew(phi);
    Matrix3::identity() - 0.5 * k + lji_c(t) * k * k
}

/// Directional derivative of [`left_jacobian_inverse`] at φ along δ:
/// d/dt J_l⁻¹(φ + tδ) at t = 0. With K = [φ]×, θ = ‖φ‖ and
/// J_l⁻¹ = I − ½K + c(θ)K², it is −½[δ]× + (c′(θ)/θ)(φ·δ)K² +
/// c(θ)([δ]×K + K[δ]×), where c′(θ)/θ = −2/θ⁴ + csc²(θ/2)/(4θ²) +
/// cot(θ/2)/(2θ³) (its series 1/360 + θ²/7560 + θ⁴/201600 below θ = 0.05,
/// where the closed form loses digits to cancellation).
pub fn left_jacobian_inverse_derivative(phi: &Vector3<f64>, delta: &Vector3<f64>) -> Matrix3<f64> {
    LeftJacobianInverse::new(phi).derivative(delta)
}

/// J_l⁻¹(φ) with what its directional derivatives need, evaluated once
/// per φ (the trigonometric factors) for the curvature's many directions.
struct LeftJacobianInverse {
    phi: Vector3<f64>,
    /// K = [φ]×.
    k: Matrix3<f64>,
    c: f64,
    dc_over_t: f64,
    matrix: Matrix3<f64>,
}

impl LeftJacobianInverse {
    fn new(phi: &Vector3<f64>) -> Self {
        let t = phi.norm();
        let k = skew(phi);
        let c = lji_c(t);
        Self {
            phi: *phi,
            k,
            c,
            dc_over_t: lji_dc_over_t(t),
            matrix: Matrix3::identity() - 0.5 * k + c * k * k,
        }
    }

    /// d/dt J_l⁻¹(φ + tδ) at t = 0.
    fn derivative(&self, delta: &Vector3<f64>) -> Matrix3<f64> {
        let (k, d) = (self.k, skew(delta));
        -0.5 * d + (self.dc_over_t * self.phi.dot(delta)) * k * k + self.c * (d * k + k * d)
    }
}

fn log_so3(r: &Matrix3<f64>) -> Vector3<f64> {
    crate::math::rotation_vector(r)
}

/// The pads' kinematics at one configuration: everything its rows, the
/// rigid mode's tilt cost and the node curvature are built from
/// ([`Collocation::evaluate`]).
#[derive(Debug, Clone)]
struct NodeKinematics {
    /// Orientations and origins, world.
    rl: Matrix3<f64>,
    rr: Matrix3<f64>,
    tl: Vector3<f64>,
    tr: Vector3<f64>,
    /// Whether `jl`, `jr` and the chains hold this configuration's.
    jacobian: bool,
    /// The pads' geometric Jacobians (6 × dof).
    jl: Matrix6xX<f64>,
    jr: Matrix6xX<f64>,
    /// The joints moving each pad (their axes and origins: ∂J/∂q).
    chain_l: Vec<ChainJoint>,
    chain_r: Vec<ChainJoint>,
    /// log(R_L R_L[1]ᵀ): the exact mode's left orientation row, the rigid
    /// mode's box tilt (zero in the other modes).
    phi_left: Vector3<f64>,
    /// Exact mode: log(R_R R_R[1]ᵀ).
    phi_right: Vector3<f64>,
    /// Rigid mode: E = R_R G R_Lᵀ (G = relative_rotationᵀ) and log E.
    relative: Matrix3<f64>,
    phi_relative: Vector3<f64>,
}

impl NodeKinematics {
    /// No configuration yet (no Jacobian storage).
    fn empty() -> Self {
        Self {
            rl: Matrix3::identity(),
            rr: Matrix3::identity(),
            tl: Vector3::zeros(),
            tr: Vector3::zeros(),
            jacobian: false,
            jl: Matrix6xX::zeros(0),
            jr: Matrix6xX::zeros(0),
            chain_l: Vec::new(),
            chain_r: Vec::new(),
            phi_left: Vector3::zeros(),
            phi_right: Vector3::zeros(),
            relative: Matrix3::identity(),
            phi_relative: Vector3::zeros(),
        }
    }
}

/// The kinematics of every free node at the x of the last
/// [`Problem::constraints`] call, so that the cost, its gradient and the
/// curvature at the same x (the SQP asks for all of them right after the
/// constraints) evaluate no kinematics again. Keyed on x's exact bits and
/// on the setup fields [`Collocation::evaluate`] reads.
#[derive(Debug, Default)]
struct NodeCache {
    x: Vec<f64>,
    /// Whether the nodes were evaluated with their Jacobians.
    jacobian: bool,
    key: Option<CacheKey>,
    nodes: Vec<NodeKinematics>,
}

/// The mode and the grasp's reference rotations.
type CacheKey = (Mode, [Matrix3<f64>; 3]);

impl NodeCache {
    fn key(setup: &Setup) -> CacheKey {
        let g = &setup.grasp;
        (
            setup.mode,
            [g.rotation_left, g.rotation_right, g.relative_rotation],
        )
    }

    /// Mark the nodes as evaluated at x (the caller fills them).
    fn set(&mut self, x: &[f64], jacobian: bool, setup: &Setup) {
        self.x.clear();
        self.x.extend_from_slice(x);
        self.jacobian = jacobian;
        self.key = Some(Self::key(setup));
    }

    /// Whether the cache holds x's kinematics (with Jacobians if asked).
    fn holds(&self, x: &[f64], jacobian: bool, setup: &Setup) -> bool {
        (self.jacobian || !jacobian)
            && self.x.len() == x.len()
            && self
                .x
                .iter()
                .zip(x)
                .all(|(a, b)| a.to_bits() == b.to_bits())
            && self.key == Some(Self::key(setup))
    }
}

/// One configuration's kinematics and where its rows go.
struct Pads<'k> {
    kin: &'k NodeKinematics,
    site: Site,
    /// First gradient column.
    col0: usize,
}

impl Pads<'_> {
    fn tag(&self, family: Family) -> Tag {
        Tag {
            family,
            site: self.site,
        }
    }
}

/// Three rows of value `v` with gradient columns `cols` (one 3-vector per
/// joint; zero entries left out), or without gradients.
fn push3(rows: &mut Rows, tag: Tag, v: Vector3<f64>, cols: Option<&[Vector3<f64>]>, col0: usize) {
    for i in 0..3 {
        match cols {
            Some(m) => rows.push(
                v[i],
                tag,
                m.iter().enumerate().filter_map(|(c, x)| {
                    let x = x[i];
                    (x != 0.0).then_some((col0 + c, x))
                }),
            ),
            None => rows.push(v[i], tag, std::iter::empty()),
        }
    }
}

/// `f(c)` for every joint c, into `buf` (three rows' gradient columns).
fn columns(
    buf: &mut Vec<Vector3<f64>>,
    dof: usize,
    f: impl Fn(usize) -> Vector3<f64>,
) -> &[Vector3<f64>] {
    buf.clear();
    buf.extend((0..dof).map(f));
    buf
}

/// The pads' Jacobians and their derivatives at one configuration (what
/// [`Collocation::node_lagrangian_hessian`] works from), with the columns
/// each pad's chain moves: outside them a pad's Jacobian and its
/// derivatives are zero, so the terms of one pad only touch its chain's
/// block.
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
    /// Chain columns of the left pad, the right pad, and of either.
    cl: &'a [usize],
    cr: &'a [usize],
    both: &'a [usize],
}

/// Reusable buffers of the node curvature.
#[derive(Debug, Default)]
struct HessianScratch {
    djl: Vec<Matrix6xX<f64>>,
    djr: Vec<Matrix6xX<f64>>,
    cl: Vec<usize>,
    cr: Vec<usize>,
    both: Vec<usize>,
    /// Per joint: an angular-velocity column, and a second per-joint vector.
    w: Vec<Vector3<f64>>,
    v: Vec<Vector3<f64>>,
    /// The node block and the Cholesky test's copy.
    h: nalgebra::DMatrix<f64>,
    shifted: nalgebra::DMatrix<f64>,
    /// The node block before [`convexify`] projected it.
    exact: nalgebra::DMatrix<f64>,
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

/// Whether every component of v is zero: a cross or matrix product with it
/// is zero, and adding that changes at most a zero's sign.
fn is_zero(v: &Vector3<f64>) -> bool {
    v.x == 0.0 && v.y == 0.0 && v.z == 0.0
}

/// Rows row..row + 3 of column c.
fn v3(m: &Matrix6xX<f64>, row: usize, c: usize) -> Vector3<f64> {
    let s = &m.as_slice()[6 * c + row..6 * c + row + 3];
    Vector3::new(s[0], s[1], s[2])
}

/// λᵀ J_l⁻¹(φ) ω_j(q) with ω's columns `w` (one per joint) and their
/// derivatives `dw(j, k)`: Hessian entries into h over the columns `cols`
/// (outside them ω and its derivatives are zero).
fn rotation_term(
    h: &mut nalgebra::DMatrix<f64>,
    cols: &[usize],
    lam: &Vector3<f64>,
    phi: &Vector3<f64>,
    w: &[Vector3<f64>],
    dw: impl Fn(usize, usize) -> Vector3<f64>,
) {
    let jinv = LeftJacobianInverse::new(phi);
    let lj = jinv.matrix.transpose() * lam;
    for &k in cols {
        let phik = jinv.matrix * w[k];
        let dl = jinv.derivative(&phik).transpose() * lam;
        for &j in cols {
            h[(j, k)] += lj.dot(&dw(j, k)) + dl.dot(&w[j]);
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

/// The peer problem's start configuration (the peer's rounded joint values
/// of `tasks/bench/peer_exp1.yaml`'s `grasp.joints`), in the robot's joint
/// order: left arm, then right arm.
pub const PEER_Q_INIT: [f64; 10] = [
    1.087419, 0.187506, -1.490980, -1.172975, -0.203603, 1.087681, -0.185713, 1.491916, 1.173664,
    0.201593,
];
/// The peer problem's goal configuration (`motion.goal_joints`).
pub const PEER_Q_GOAL: [f64; 10] = [
    1.108213, -0.195569, -1.637736, -1.245161, 0.206569, 0.879530, -0.631967, 0.948424, 0.898343,
    0.855849,
];

impl Setup {
    /// The peer problem (`tasks/bench/peer_exp1.yaml` as one collocation,
    /// without the planner around it) at `nodes` nodes, for the benchmarks
    /// and the KKT tests: normal mode, T_L − T_R = (0, 0.10, 0) m and the
    /// pad normals (0, ∓1, 0) held, Q_q = 1, Q_u = 100, no rest smoothing,
    /// no collision rows, between the peer's rounded end configurations.
    /// `robot` is `tasks/bench/peer_nao.yaml`'s.
    pub fn peer(robot: &Robot, nodes: usize) -> Self {
        let mut grasp = Grasp::at(robot, &PEER_Q_INIT);
        grasp.relative_translation = Vector3::new(0.0, 0.10, 0.0);
        grasp.normal_left = Vector3::new(0.0, -1.0, 0.0);
        grasp.normal_right = Vector3::new(0.0, 1.0, 0.0);
        Setup {
            nodes,
            q_init: PEER_Q_INIT.to_vec(),
            q_goal: PEER_Q_GOAL.to_vec(),
            weight_q: vec![1.0; 10],
            weight_u: vec![100.0; 10],
            rest_smoothing: false,
            mode: Mode::Normal,
            grasp,
            max_tilt: 0.3,
            tilt_weight: 0.0,
            collision_margin: None,
            collision_activation: 0.03,
            pad_targets: None,
            box_centre: None,
            midpoints: false,
        }
    }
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
    /// The free nodes' kinematics at the last `constraints` call's x.
    cache: NodeCache,
    /// Kinematics of a configuration outside the cache (midpoints, checks).
    scratch: NodeKinematics,
    /// Gradient columns of three rows.
    cols: Vec<Vector3<f64>>,
    hessian: HessianScratch,
    /// The last multipliers split by node (curvature).
    by_node: Vec<NodeMultipliers>,
    /// What the last `curvature` call's projections left out of the exact
    /// node blocks (upper triangle; [`Problem::curvature_left_out`]).
    left_out: Vec<(usize, usize, f64)>,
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
            cache: NodeCache::default(),
            scratch: NodeKinematics::empty(),
            cols: Vec::with_capacity(dof),
            hessian: HessianScratch {
                djl: vec![robot.jacobian_buffer(); dof],
                djr: vec![robot.jacobian_buffer(); dof],
                h: nalgebra::DMatrix::zeros(dof, dof),
                shifted: nalgebra::DMatrix::zeros(dof, dof),
                ..HessianScratch::default()
            },
            by_node: Vec::new(),
            left_out: Vec::new(),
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

    /// Node k's configuration (k: 0-based over all nodes).
    fn node<'b>(&'b self, x: &'b [f64], k: usize) -> &'b [f64] {
        if k == 0 {
            &self.setup.q_init
        } else if k == self.setup.nodes - 1 {
            &self.setup.q_goal
        } else {
            &x[(k - 1) * self.dof..k * self.dof]
        }
    }

    fn tilt_cost_active(&self) -> bool {
        self.setup.mode == Mode::Rigid && self.setup.tilt_weight > 0.0
    }

    /// Forward kinematics at q (into the workspace: collision rows and
    /// [`Collocation::workspace`] read it), the pads' poses, the mode's
    /// rotation errors and, with `jacobian`, the pads' Jacobians and chains,
    /// into `kin`.
    fn evaluate(&mut self, q: &[f64], jacobian: bool, kin: &mut NodeKinematics) {
        let robot = self.robot;
        robot.fk(q, &mut self.ws).expect("dimension checked");
        let l = robot.pad_pose(&self.ws, Side::Left);
        let r = robot.pad_pose(&self.ws, Side::Right);
        kin.rl = *l.rotation.to_rotation_matrix().matrix();
        kin.rr = *r.rotation.to_rotation_matrix().matrix();
        kin.tl = l.translation.vector;
        kin.tr = r.translation.vector;
        kin.jacobian = jacobian;
        if jacobian {
            if kin.jl.ncols() != self.dof {
                kin.jl = robot.jacobian_buffer();
                kin.jr = robot.jacobian_buffer();
            }
            for (side, p, j, chain) in [
                (Side::Left, kin.tl, &mut kin.jl, &mut kin.chain_l),
                (Side::Right, kin.tr, &mut kin.jr, &mut kin.chain_r),
            ] {
                let link = robot.arm(side).pad_link;
                robot.kin.chain(&robot.tree, &self.ws.frames, link, chain);
                Kinematics::chain_jacobian(chain, &p, j);
            }
        }
        let g = &self.setup.grasp;
        match self.setup.mode {
            Mode::Exact => {
                kin.phi_left = log_so3(&(kin.rl * g.rotation_left.transpose()));
                kin.phi_right = log_so3(&(kin.rr * g.rotation_right.transpose()));
            }
            Mode::Rigid => {
                kin.relative = kin.rr * g.relative_rotation.transpose() * kin.rl.transpose();
                kin.phi_relative = log_so3(&kin.relative);
                kin.phi_left = log_so3(&(kin.rl * g.rotation_left.transpose()));
            }
            Mode::Normal | Mode::Grasp => {}
        }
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
        let mut kin = std::mem::replace(&mut self.scratch, NodeKinematics::empty());
        self.evaluate(q, jacobian, &mut kin);
        self.rows_from(
            &Pads {
                kin: &kin,
                site,
                col0,
            },
            out,
        );
        self.scratch = kin;
    }

    /// The rows of the configuration [`Collocation::evaluate`] left in
    /// `at.kin` (and in the workspace).
    fn rows_from(&mut self, at: &Pads, out: &mut Constraints) {
        let mut cols = std::mem::take(&mut self.cols);
        self.position_rows(at, &mut cols, out);
        self.orientation_rows(at, &mut cols, out);
        self.cols = cols;
        if let Some(margin) = self.setup.collision_margin {
            self.collision_rows(at, margin, out);
        }
    }

    /// The translation rows: T_L − T_R (exact, normal), the pad targets and
    /// the box centre target.
    fn position_rows(&self, at: &Pads, cols: &mut Vec<Vector3<f64>>, out: &mut Constraints) {
        let kin = at.kin;
        let (jl, jr, jacobian, dof) = (&kin.jl, &kin.jr, kin.jacobian, self.dof);
        let g = &self.setup.grasp;
        match self.setup.mode {
            Mode::Exact | Mode::Normal => {
                let v = kin.tl - kin.tr - g.relative_translation;
                let m = jacobian.then(|| columns(cols, dof, |c| v3(jl, 0, c) - v3(jr, 0, c)));
                push3(
                    &mut out.eq,
                    at.tag(Family::RelativeTranslation),
                    v,
                    m,
                    at.col0,
                );
            }
            Mode::Rigid | Mode::Grasp => {}
        }
        if let Some([pl, pr]) = self.setup.pad_targets {
            let m = jacobian.then(|| columns(cols, dof, |c| v3(jl, 0, c)));
            push3(
                &mut out.eq,
                at.tag(Family::LeftPosition),
                kin.tl - pl,
                m,
                at.col0,
            );
            let m = jacobian.then(|| columns(cols, dof, |c| v3(jr, 0, c)));
            push3(
                &mut out.eq,
                at.tag(Family::RightPosition),
                kin.tr - pr,
                m,
                at.col0,
            );
        }
        if let Some((c, scale)) = self.setup.box_centre {
            let v = ((kin.tl + kin.tr) * 0.5 - c) * scale;
            let m = jacobian
                .then(|| columns(cols, dof, |c| (v3(jl, 0, c) + v3(jr, 0, c)) * (0.5 * scale)));
            push3(&mut out.eq, at.tag(Family::BoxPosition), v, m, at.col0);
        }
    }

    /// The rotation rows of the mode: both orientations (exact), both
    /// normals (normal, grasp), the relative pose and the tilt cone (rigid).
    fn orientation_rows(&self, at: &Pads, cols: &mut Vec<Vector3<f64>>, out: &mut Constraints) {
        let kin = at.kin;
        let (jl, jr, jacobian, dof) = (&kin.jl, &kin.jr, kin.jacobian, self.dof);
        match self.setup.mode {
            Mode::Exact => {
                for (f, phi, j) in [
                    (Family::LeftOrientation, kin.phi_left, jl),
                    (Family::RightOrientation, kin.phi_right, jr),
                ] {
                    let m = jacobian.then(|| {
                        let jinv = left_jacobian_inverse(&phi);
                        columns(cols, dof, |c| jinv * v3(j, 3, c))
                    });
                    push3(&mut out.eq, at.tag(f), phi, m, at.col0);
                }
            }
            Mode::Normal | Mode::Grasp => {
                for (f, rot, (e1, e2), j) in [
                    (Family::LeftNormal, kin.rl, self.e_left, jl),
                    (Family::RightNormal, kin.rr, self.e_right, jr),
                ] {
                    let n: Vector3<f64> = rot.column(2).into();
                    let tag = at.tag(f);
                    for e in [e1, e2] {
                        let row = n.cross(&e);
                        if jacobian {
                            out.eq.push(
                                n.dot(&e),
                                tag,
                                (0..dof).filter_map(|c| {
                                    let x = row.dot(&v3(j, 3, c));
                                    (x != 0.0).then_some((at.col0 + c, x))
                                }),
                            );
                        } else {
                            out.eq.push(n.dot(&e), tag, std::iter::empty());
                        }
                    }
                }
            }
            Mode::Rigid => self.rigid_rows(at, cols, out),
        }
    }

    /// Rigid mode: the pads' relative pose (R_Lᵀ(T_R − T_L), R_Lᵀ R_R) and
    /// the cone on the box's rotation from its start.
    fn rigid_rows(&self, at: &Pads, cols: &mut Vec<Vector3<f64>>, out: &mut Constraints) {
        let kin = at.kin;
        let (jl, jr, jacobian, dof) = (&kin.jl, &kin.jr, kin.jacobian, self.dof);
        let (rl, e) = (kin.rl, kin.relative);
        let g = &self.setup.grasp;
        let d = kin.tr - kin.tl;
        let v = rl.transpose() * d - g.relative_translation_local;
        let m = jacobian.then(|| {
            let (rlt, dx) = (rl.transpose(), skew(&d));
            columns(cols, dof, |c| {
                rlt * ((v3(jr, 0, c) - v3(jl, 0, c)) + dx * v3(jl, 3, c))
            })
        });
        push3(
            &mut out.eq,
            at.tag(Family::RelativeTranslationLocal),
            v,
            m,
            at.col0,
        );
        let phi = kin.phi_relative;
        let m = jacobian.then(|| {
            let jinv = left_jacobian_inverse(&phi);
            columns(cols, dof, |c| jinv * (v3(jr, 3, c) - e * v3(jl, 3, c)))
        });
        push3(
            &mut out.eq,
            at.tag(Family::RelativeRotation),
            phi,
            m,
            at.col0,
        );
        // Box rotation cone.
        let phi = kin.phi_left;
        let mut rows = Rows::default();
        let m = jacobian.then(|| {
            let jinv = left_jacobian_inverse(&phi);
            columns(cols, dof, |c| jinv * v3(jl, 3, c))
        });
        push3(&mut rows, at.tag(Family::Tilt), phi, m, at.col0);
        out.cones.push(Cone {
            radius: self.setup.max_tilt,
            tag: at.tag(Family::Tilt),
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
            if at.kin.jacobian {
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
            let q: Vec<f64> = a.iter().zip(b).map(|(u, v)| 0.5 * (u + v)).collect();
            tmp.clear();
            self.rows_at(&q, Site::Midpoint(k), 0, jacobian, &mut tmp);
            let cols: Vec<usize> = [k, k + 1]
                .into_iter()
                .filter(|&j| j >= 1 && j + 1 < n)
                .map(|j| (j - 1) * d)
                .collect();
            for i in 0..tmp.ineq.len() {
                let split = tmp
                    .ineq
                    .entries(i)
                    .flat_map(|(c, v)| cols.iter().map(move |&off| (off + c, 0.5 * v)));
                out.ineq.push(tmp.ineq.value[i], tmp.ineq.tag[i], split);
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
        let mut kin = std::mem::replace(&mut self.scratch, NodeKinematics::empty());
        self.evaluate(q, true, &mut kin);
        let mut s = std::mem::take(&mut self.hessian);
        self.node_hessian(&kin, eq, cone, tilt_weight, &mut s);
        let h = s.h.clone();
        self.hessian = s;
        self.scratch = kin;
        h
    }

    /// [`Collocation::node_lagrangian_hessian`] at the configuration `kin`
    /// holds (with its Jacobians), into `s.h`.
    fn node_hessian(
        &self,
        kin: &NodeKinematics,
        eq: &[f64],
        cone: &[f64],
        tilt_weight: f64,
        s: &mut HessianScratch,
    ) {
        debug_assert!(kin.jacobian);
        let dof = self.dof;
        Kinematics::chain_jacobian_derivatives(&kin.chain_l, &kin.tl, &kin.jl, &mut s.djl);
        Kinematics::chain_jacobian_derivatives(&kin.chain_r, &kin.tr, &kin.jr, &mut s.djr);
        s.cl.clear();
        s.cl.extend(kin.chain_l.iter().map(|c| c.col));
        s.cr.clear();
        s.cr.extend(kin.chain_r.iter().map(|c| c.col));
        s.both.clear();
        s.both
            .extend((0..dof).filter(|c| s.cl.contains(c) || s.cr.contains(c)));
        if s.h.nrows() != dof {
            s.h = nalgebra::DMatrix::zeros(dof, dof);
        }
        let mut h = std::mem::replace(&mut s.h, nalgebra::DMatrix::zeros(0, 0));
        h.as_mut_slice().fill(0.0);
        let (mut w, mut v) = (std::mem::take(&mut s.w), std::mem::take(&mut s.v));
        let k = PadDerivatives {
            jl: &kin.jl,
            jr: &kin.jr,
            djl: &s.djl,
            djr: &s.djr,
            rl: kin.rl,
            rr: kin.rr,
            pl: kin.tl,
            pr: kin.tr,
            cl: &s.cl,
            cr: &s.cr,
            both: &s.both,
        };
        let mut lam = Cursor { eq, at: 0 };
        self.translation_hessian(&k, &mut lam, &mut h);
        match self.setup.mode {
            Mode::Exact => self.orientation_hessian(&k, kin, &mut lam, &mut w, &mut h),
            Mode::Normal | Mode::Grasp => self.normal_hessian(&k, &mut lam, &mut h),
            Mode::Rigid => {
                self.rigid_hessian(&k, kin, &mut lam, (&mut w, &mut v), &mut h);
                self.tilt_hessian(&k, kin, cone, tilt_weight, (&mut w, &mut v), &mut h);
            }
        }
        // Exact second derivatives are symmetric; symmetrise the round-off.
        for a in 0..dof {
            for b in a..dof {
                let m = (h[(a, b)] + h[(b, a)]) * 0.5;
                h[(a, b)] = m;
                h[(b, a)] = m;
            }
        }
        (s.w, s.v, s.h) = (w, v, h);
    }

    /// The translation rows' curvature: T_L − T_R (exact, normal), the pad
    /// targets and the box centre target. Each pad's point only moves with
    /// its chain: its second derivatives fill that chain's block.
    fn translation_hessian(
        &self,
        k: &PadDerivatives<'_>,
        lam: &mut Cursor<'_>,
        h: &mut nalgebra::DMatrix<f64>,
    ) {
        let point = |h: &mut nalgebra::DMatrix<f64>,
                     lam: Vector3<f64>,
                     dj: &[Matrix6xX<f64>],
                     cols: &[usize]| {
            for &k in cols {
                for &j in cols {
                    h[(j, k)] += lam.dot(&v3(&dj[k], 0, j));
                }
            }
        };
        match self.setup.mode {
            Mode::Exact | Mode::Normal => {
                let lam = lam.take(3);
                point(h, lam, k.djl, k.cl);
                point(h, -lam, k.djr, k.cr);
            }
            Mode::Rigid | Mode::Grasp => {}
        }
        if self.setup.pad_targets.is_some() {
            point(h, lam.take(3), k.djl, k.cl);
            point(h, lam.take(3), k.djr, k.cr);
        }
        if let Some((_, scale)) = self.setup.box_centre {
            let lam = lam.take(3) * (0.5 * scale);
            point(h, lam, k.djl, k.cl);
            point(h, lam, k.djr, k.cr);
        }
    }

    /// Exact mode: both pad orientations' curvature.
    fn orientation_hessian(
        &self,
        k: &PadDerivatives<'_>,
        kin: &NodeKinematics,
        lam: &mut Cursor<'_>,
        w: &mut Vec<Vector3<f64>>,
        h: &mut nalgebra::DMatrix<f64>,
    ) {
        for (phi, jx, djx, cols) in [
            (kin.phi_left, k.jl, k.djl, k.cl),
            (kin.phi_right, k.jr, k.djr, k.cr),
        ] {
            let lam = lam.take(3);
            columns(w, self.dof, |j| v3(jx, 3, j));
            rotation_term(h, cols, &lam, &phi, w, |j, k| v3(&djx[k], 3, j));
        }
    }

    /// Normal and grasp modes: both pad normals' curvature.
    fn normal_hessian(
        &self,
        k: &PadDerivatives<'_>,
        lam: &mut Cursor<'_>,
        h: &mut nalgebra::DMatrix<f64>,
    ) {
        for (rot, (e1, e2), jx, djx, cols) in [
            (k.rl, self.e_left, k.jl, k.djl, k.cl),
            (k.rr, self.e_right, k.jr, k.djr, k.cr),
        ] {
            let lam = lam.take(2);
            let w = e1 * lam[0] + e2 * lam[1];
            let n: Vector3<f64> = rot.column(2).into();
            for &k in cols {
                let akn = v3(jx, 3, k).cross(&n);
                for &j in cols {
                    h[(j, k)] +=
                        v3(&djx[k], 3, j).cross(&n).dot(&w) + v3(jx, 3, j).cross(&akn).dot(&w);
                }
            }
        }
    }

    /// Rigid mode: the relative pose rows' curvature (they couple the two
    /// chains: every column of either).
    fn rigid_hessian(
        &self,
        k: &PadDerivatives<'_>,
        kin: &NodeKinematics,
        lam: &mut Cursor<'_>,
        (w, v): (&mut Vec<Vector3<f64>>, &mut Vec<Vector3<f64>>),
        h: &mut nalgebra::DMatrix<f64>,
    ) {
        let (jl, jr, djl, djr, both) = (k.jl, k.jr, k.djl, k.djr, k.both);
        let dof = self.dof;
        // R_Lᵀ(T_R − T_L): with μ = R_L λ and d = T_R − T_L, the
        // weighted gradient is μ·(∂d_j + d × ω_L,j).
        let mu = k.rl * lam.take(3);
        let d = k.pr - k.pl;
        // Per column j: ∂d_j + d × ω_L,j.
        columns(v, dof, |j| {
            (v3(jr, 0, j) - v3(jl, 0, j)) + d.cross(&v3(jl, 3, j))
        });
        for &k in both {
            let dk = v3(jr, 0, k) - v3(jl, 0, k);
            let dmu = v3(jl, 3, k).cross(&mu);
            for &j in both {
                // ∂²d_j/∂q_k + ∂d_k × ω_L,j + d × ∂ω_L,j/∂q_k; the cross
                // products with a zero column (the other arm's, and ∂ω_j/∂q_k
                // for j not after k) are zero and left out.
                let (alj, dalj) = (v3(jl, 3, j), v3(&djl[k], 3, j));
                let mut t = v3(&djr[k], 0, j) - v3(&djl[k], 0, j);
                if !is_zero(&alj) {
                    t += dk.cross(&alj);
                }
                if !is_zero(&dalj) {
                    t += d.cross(&dalj);
                }
                h[(j, k)] += dmu.dot(&v[j]) + mu.dot(&t);
            }
        }
        // log(R_R G R_Lᵀ) (G = relative_rotationᵀ): ω_E = ω_R − E ω_L.
        let lam = lam.take(3);
        let e = kin.relative;
        columns(v, dof, |j| e * v3(jl, 3, j));
        columns(w, dof, |j| v3(jr, 3, j) - v[j]);
        let (we, ejl) = (&*w, &*v);
        let dwe = |j: usize, k: usize| {
            let mut r = v3(&djr[k], 3, j);
            if !is_zero(&ejl[j]) {
                r -= we[k].cross(&ejl[j]);
            }
            let dalj = v3(&djl[k], 3, j);
            if !is_zero(&dalj) {
                r -= e * dalj;
            }
            r
        };
        rotation_term(h, both, &lam, &kin.phi_relative, we, dwe);
    }

    /// Rigid mode: the tilt cone's multipliers `cone` and the tilt cost.
    fn tilt_hessian(
        &self,
        k: &PadDerivatives<'_>,
        kin: &NodeKinematics,
        cone: &[f64],
        tilt_weight: f64,
        (w, v): (&mut Vec<Vector3<f64>>, &mut Vec<Vector3<f64>>),
        h: &mut nalgebra::DMatrix<f64>,
    ) {
        let (jl, djl, cl) = (k.jl, k.djl, k.cl);
        let phi = kin.phi_left;
        let mut lam = Vector3::zeros();
        for i in 0..3 {
            lam[i] = cone.get(i).copied().unwrap_or(0.0);
        }
        lam += phi * (2.0 * tilt_weight);
        columns(w, self.dof, |j| v3(jl, 3, j));
        rotation_term(h, cl, &lam, &phi, w, |j, k| v3(&djl[k], 3, j));
        if tilt_weight > 0.0 {
            // 2w J_φᵀJ_φ with J_φ = J_l⁻¹(φ) J_ω,L.
            let jinv = left_jacobian_inverse(&phi);
            let jphi = columns(v, self.dof, |j| jinv * w[j]);
            for &b in cl {
                for &a in cl {
                    h[(a, b)] += jphi[a].dot(&jphi[b]) * (2.0 * tilt_weight);
                }
            }
        }
    }

    /// Σ λᵢ ∇gᵢ at q over one node's inequality (collision) rows with the
    /// multipliers `ineq`, into `g` (length dof).
    fn weighted_gradient(&mut self, q: &[f64], node: usize, ineq: &[f64], g: &mut [f64]) {
        let mut c = Constraints::default();
        self.node_rows(q, node, 0, true, &mut c);
        g.fill(0.0);
        if c.ineq.len() == ineq.len() {
            for (i, &l) in ineq.iter().enumerate() {
                for (col, v) in c.ineq.entries(i) {
                    g[col] += l * v;
                }
            }
        }
    }
}

/// One node's multipliers (curvature).
#[derive(Default)]
struct NodeMultipliers {
    eq: Vec<f64>,
    ineq: Vec<f64>,
    /// The node's first cone's (rigid mode: the tilt cone).
    cone: Vec<f64>,
    cones: usize,
}

impl NodeMultipliers {
    fn clear(&mut self) {
        self.eq.clear();
        self.ineq.clear();
        self.cone.clear();
        self.cones = 0;
    }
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
        for k in 0..n {
            let q = self.node(x, k);
            for j in 0..d {
                f += s.weight_q[j] * (s.q_goal[j] - q[j]).powi(2);
            }
        }
        for k in 0..n.saturating_sub(2) {
            let (a, b, c) = (self.node(x, k), self.node(x, k + 1), self.node(x, k + 2));
            for j in 0..d {
                f += s.weight_u[j] * (c[j] - 2.0 * b[j] + a[j]).powi(2);
            }
        }
        if s.rest_smoothing && n >= 2 {
            let (a, b) = (self.node(x, 0), self.node(x, 1));
            let (y, z) = (self.node(x, n - 2), self.node(x, n - 1));
            for j in 0..d {
                f += s.weight_u[j] * (b[j] - a[j]).powi(2);
                f += s.weight_u[j] * (z[j] - y[j]).powi(2);
            }
        }
        if self.tilt_cost_active() {
            let w = self.setup.tilt_weight;
            let hit = self.cache.holds(x, false, &self.setup);
            let mut kin = std::mem::replace(&mut self.scratch, NodeKinematics::empty());
            for k in 1..n - 1 {
                let node = if hit {
                    &self.cache.nodes[k - 1]
                } else {
                    self.evaluate(&x[(k - 1) * d..k * d], false, &mut kin);
                    &kin
                };
                f += w * node.phi_left.norm_squared();
            }
            self.scratch = kin;
        }
        f
    }

    fn gradient(&mut self, x: &[f64], g: &mut [f64]) {
        let n = self.setup.nodes;
        let d = self.dof;
        let s = &self.setup;
        g.fill(0.0);
        let free = |k: usize| k >= 1 && k + 1 < n;
        let col = |k: usize, j: usize| (k - 1) * d + j;
        for k in 0..n {
            if free(k) {
                let q = self.node(x, k);
                for j in 0..d {
                    g[col(k, j)] += -2.0 * s.weight_q[j] * (s.q_goal[j] - q[j]);
                }
            }
        }
        let mut diff = |terms: &[(usize, f64)]| {
            for j in 0..d {
                let r: f64 = terms.iter().map(|&(k, c)| c * self.node(x, k)[j]).sum();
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
            // 2w J_φᵀφ with J_φ = J_l⁻¹(φ) J_ω,L.
            let w = self.setup.tilt_weight;
            let hit = self.cache.holds(x, true, &self.setup);
            let mut kin = std::mem::replace(&mut self.scratch, NodeKinematics::empty());
            for k in 1..n - 1 {
                let node = if hit {
                    &self.cache.nodes[k - 1]
                } else {
                    self.evaluate(&x[(k - 1) * d..k * d], true, &mut kin);
                    &kin
                };
                let phi = node.phi_left;
                let jinv = left_jacobian_inverse(&phi);
                for c in 0..d {
                    g[col(k, c)] += (jinv * v3(&node.jl, 3, c)).dot(&phi) * (2.0 * w);
                }
            }
            self.scratch = kin;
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
        let d = self.dof;
        // Every node's kinematics go into the cache (keyed on x), for the
        // cost, gradient and curvature at the same x.
        let mut cache = std::mem::take(&mut self.cache);
        cache.set(x, jacobian, &self.setup);
        cache
            .nodes
            .resize_with(self.free_nodes(), NodeKinematics::empty);
        for k in 1..self.setup.nodes.saturating_sub(1) {
            let kin = &mut cache.nodes[k - 1];
            self.evaluate(&x[(k - 1) * d..k * d], jacobian, kin);
            let at = Pads {
                kin,
                site: Site::Node(k),
                col0: (k - 1) * d,
            };
            self.rows_from(&at, out);
        }
        self.cache = cache;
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
        // forward differences where their multipliers are nonzero. The
        // kinematics are the last `constraints` call's when it was at this
        // x (the SQP's linearisation), evaluated again otherwise.
        let d = self.dof;
        let mut out = Vec::new();
        self.left_out.clear();
        if !self.split_multipliers(con, m) {
            return out;
        }
        let tilt_weight = if self.tilt_cost_active() {
            self.setup.tilt_weight
        } else {
            0.0
        };
        let diag: Vec<f64> = self.setup.weight_q.iter().map(|w| 2.0 * w).collect();
        let hit = self.cache.holds(x, true, &self.setup);
        let cache = std::mem::take(&mut self.cache);
        let by_node = std::mem::take(&mut self.by_node);
        let mut s = std::mem::take(&mut self.hessian);
        let mut fresh = NodeKinematics::empty();
        out.reserve(self.free_nodes() * d * (d + 1) / 2);
        for k in 1..self.setup.nodes.saturating_sub(1) {
            let q = &x[(k - 1) * d..k * d];
            let nm = &by_node[k];
            let kin = if hit {
                &cache.nodes[k - 1]
            } else {
                self.evaluate(q, true, &mut fresh);
                &fresh
            };
            let cone = if nm.cones > 0 { &nm.cone[..] } else { &[] };
            self.node_hessian(kin, &nm.eq, cone, tilt_weight, &mut s);
            if nm.ineq.iter().any(|l| *l != 0.0) {
                s.h += self.collision_curvature(q, k, &nm.ineq);
            }
            if convexify(&mut s, &diag) {
                for a in 0..d {
                    for b in a..d {
                        let v = s.exact[(a, b)] - s.h[(a, b)];
                        if v != 0.0 {
                            self.left_out.push(((k - 1) * d + a, (k - 1) * d + b, v));
                        }
                    }
                }
            }
            for a in 0..d {
                for b in a..d {
                    let v = s.h[(a, b)];
                    if v != 0.0 {
                        out.push(((k - 1) * d + a, (k - 1) * d + b, v));
                    }
                }
            }
        }
        (self.cache, self.by_node, self.hessian) = (cache, by_node, s);
        out
    }

    fn curvature_left_out(&mut self) -> Vec<(usize, usize, f64)> {
        std::mem::take(&mut self.left_out)
    }
}

impl Collocation<'_> {
    /// The flat multipliers split by node into `self.by_node`, following
    /// the row tags of `con` (the linearisation at x the SQP just made: no
    /// re-evaluation); false when they do not match its rows. Midpoint rows
    /// contribute no curvature.
    fn split_multipliers(&mut self, con: &Constraints, m: &Multipliers) -> bool {
        if con.eq.len() != m.eq.len()
            || con.ineq.len() != m.ineq.len()
            || con.cones.len() != m.cone.len()
        {
            return false;
        }
        let per_node = &mut self.by_node;
        per_node.resize_with(self.setup.nodes, NodeMultipliers::default);
        for pn in per_node.iter_mut() {
            pn.clear();
        }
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
                if pn.cones == 0 {
                    pn.cone.extend_from_slice(l);
                }
                pn.cones += 1;
            }
        }
        true
    }

    /// The collision rows' curvature at node k (parry's distances have no
    /// closed-form second derivative): forward differences (step 1e-6 rad)
    /// of Σλ∇d for the multipliers `ineq`, symmetrised.
    fn collision_curvature(&mut self, q: &[f64], k: usize, ineq: &[f64]) -> nalgebra::DMatrix<f64> {
        let d = self.dof;
        let h = 1e-6;
        let (mut g0, mut g1) = (vec![0.0; d], vec![0.0; d]);
        self.weighted_gradient(q, k, ineq, &mut g0);
        let mut hm = nalgebra::DMatrix::<f64>::zeros(d, d);
        for j in 0..d {
            let mut qp = q.to_vec();
            qp[j] += h;
            self.weighted_gradient(&qp, k, ineq, &mut g1);
            for i in 0..d {
                hm[(i, j)] = (g1[i] - g0[i]) / h;
            }
        }
        (&hm + hm.transpose()) * 0.5
    }
}

/// The cost Hessian is diag(2Q_q) = `diag` plus PSD terms: a node block C
/// (`s.h`) is kept as it is when C + diag(2Q_q) is positive definite (then
/// the QP stays convex); otherwise C + diag(2Q_q) is projected onto the PSD
/// cone (negative eigenvalues clipped) and diag(2Q_q) taken off again,
/// the block as it was kept in `s.exact`: true then.
fn convexify(s: &mut HessianScratch, diag: &[f64]) -> bool {
    let d = diag.len();
    if s.shifted.shape() != s.h.shape() {
        s.shifted = s.h.clone();
    } else {
        s.shifted.copy_from(&s.h);
    }
    for i in 0..d {
        s.shifted[(i, i)] += diag[i];
    }
    if cholesky_exists(&mut s.shifted) {
        return false;
    }
    if s.exact.shape() != s.h.shape() {
        s.exact = s.h.clone();
    } else {
        s.exact.copy_from(&s.h);
    }
    let mut shifted = s.h.clone();
    for i in 0..d {
        shifted[(i, i)] += diag[i];
    }
    let eig = SymmetricEigen::new(shifted);
    let vals = eig.eigenvalues.map(|v| v.max(0.0));
    s.h =
        &eig.eigenvectors * nalgebra::DMatrix::from_diagonal(&vals) * eig.eigenvectors.transpose();
    for i in 0..d {
        s.h[(i, i)] -= diag[i];
    }
    true
}

/// Whether the symmetric matrix `m` (its lower triangle) has a Cholesky
/// factor: nalgebra's `Cholesky::new` step for step (the same operations,
/// so the same verdict), in place, without its allocations.
fn cholesky_exists(m: &mut nalgebra::DMatrix<f64>) -> bool {
    let n = m.nrows();
    for j in 0..n {
        for k in 0..j {
            let factor = -m[(j, k)];
            for i in j..n {
                m[(i, j)] += factor * m[(i, k)];
            }
        }
        let diag = m[(j, j)];
        // Cholesky::new: a zero pivot, or one with no real square root.
        if diag == 0.0 || diag.is_nan() || diag < 0.0 {
            return false;
        }
        let denom = diag.sqrt();
        m[(j, j)] = denom;
        for i in j + 1..n {
            m[(i, j)] /= denom;
        }
    }
    true
}

/// Rotation helper for tests and reports: angle of R₁ᵀR₂, rad.
pub fn rotation_angle(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(a.transpose() * b))
        .angle()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn cholesky_test_agrees_with_nalgebra() {
        // Random symmetric 10 × 10 matrices around the PSD boundary (a PSD
        // product shifted by a multiple of the identity that straddles its
        // smallest eigenvalue), and the two exact failures (a zero pivot,
        // NaN): the in-place test gives nalgebra's verdict every time.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let (mut yes, mut no) = (0, 0);
        for _ in 0..400 {
            let a: nalgebra::DMatrix<f64> =
                nalgebra::DMatrix::from_fn(10, 10, |_, _| rng.random_range(-1.0..1.0));
            let s = &a * a.transpose();
            let low = SymmetricEigen::new(s.clone()).eigenvalues.min();
            let shift = low * rng.random_range(-1.5..0.5);
            let m: nalgebra::DMatrix<f64> = s - nalgebra::DMatrix::identity(10, 10) * (low + shift);
            let expected = m.clone().cholesky().is_some();
            assert_eq!(cholesky_exists(&mut m.clone()), expected);
            if expected { yes += 1 } else { no += 1 }
        }
        assert!(yes > 50 && no > 50, "{yes} definite, {no} not");
        let mut zero = nalgebra::DMatrix::<f64>::identity(4, 4);
        zero[(2, 2)] = 0.0;
        assert!(zero.clone().cholesky().is_none() && !cholesky_exists(&mut zero));
        let mut nan = nalgebra::DMatrix::<f64>::identity(4, 4);
        nan[(1, 1)] = f64::NAN;
        assert!(nan.clone().cholesky().is_none() && !cholesky_exists(&mut nan));
    }
}
