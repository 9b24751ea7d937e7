//! From a task to a plan: inverse kinematics of the start and of every
//! waypoint, direct collocation leg by leg, exact collision and
//! between-node checks, per-segment grip-force references, time
//! parameterisation.

use nalgebra::{Rotation3, UnitQuaternion, Vector3};

use super::checks::{self, BoxFrame};
use super::collocation::{Collocation, Constraints, Family, Grasp, Mode, Setup, Site, Tag};
use super::file::{self, BoxInfo, FamilyViolation, Input, Inputs, Plan, Pose, SolverReport};
use super::sqp::{self, IterationInfo, Status};
use crate::robot::{Robot, Side};
use crate::task::{LoadedTask, Task};

/// Why planning could not start or finish.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Bad input (exit 2).
    #[error("{0}")]
    Input(String),
    /// A pose the robot cannot reach (exit 1).
    #[error("{0}")]
    Unreachable(String),
    /// The optimisation failed: infeasible, iteration limit, or a collision
    /// found by the exact check (exit 1). The report says where.
    #[error("{0}")]
    Failed(String),
}

/// Progress events for the CLI.
pub enum Event<'a> {
    Stage(&'a str),
    Iteration(&'a IterationInfo),
}

/// Settings of the planner run that are not part of the task.
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// Record wall-clock statistics in the plan's `run` section.
    pub timings: bool,
}

const IK_TOL: f64 = 1e-8;

/// A waypoint's box centre within this of an earlier solved one (m) is a
/// return to it: its inverse kinematics starts there (see
/// `Planner::ik_start`).
const IK_REVISIT: f64 = 1e-3;

/// Largest row violation accepted at a fixed end node (see `plan`).
const END_NODE_TOL: f64 = 1e-5;

/// Where a leg of the motion ends.
enum Target {
    /// The box centre (the pads' midpoint), m, torso frame.
    BoxCentre(Vector3<f64>),
    /// Joint angles, rad, in the robot's order.
    Joints(Vec<f64>),
}

/// A leg's end, with the task field that gave it (for messages).
struct Waypoint {
    field: String,
    target: Target,
}

fn rpy_deg(r: [f64; 3]) -> Rotation3<f64> {
    Rotation3::from_euler_angles(r[0].to_radians(), r[1].to_radians(), r[2].to_radians())
}

fn vec3(v: [f64; 3]) -> Vector3<f64> {
    Vector3::new(v[0], v[1], v[2])
}

/// Pad targets and normals for a box pose: left pad on the box's +y face,
/// right on −y, at mid-height; normals into the box, tilted by the side tilt.
pub fn pad_targets(
    task: &Task,
    centre: &Vector3<f64>,
    rot: &Rotation3<f64>,
) -> ([Vector3<f64>; 2], [Vector3<f64>; 2]) {
    let w = task.box_.size[1] * 0.5;
    let t = task.box_.side_tilt_deg.to_radians();
    let pl = centre + rot * Vector3::new(0.0, w, 0.0);
    let pr = centre + rot * Vector3::new(0.0, -w, 0.0);
    let nl = rot * Vector3::new(0.0, -t.cos(), -t.sin());
    let nr = rot * Vector3::new(0.0, t.cos(), -t.sin());
    ([pl, pr], [nl, nr])
}

fn joints_from_map(
    robot: &Robot,
    map: &std::collections::BTreeMap<String, f64>,
    field: &str,
) -> Result<Vec<f64>, Error> {
    let mut q = vec![f64::NAN; robot.dof()];
    for (name, &v) in map {
        let i = robot.q_index(name).ok_or_else(|| {
            Error::Input(format!(
                "{field}: unknown joint `{name}` (joints: {})",
                robot.joint_names().join(", ")
            ))
        })?;
        if !v.is_finite() {
            return Err(Error::Input(format!("{field}.{name}: must be finite")));
        }
        q[i] = v;
    }
    if let Some(i) = q.iter().position(|v| v.is_nan()) {
        return Err(Error::Input(format!(
            "{field}: joint `{}` missing",
            robot.joint_names()[i]
        )));
    }
    if !robot.within_limits(&q, 1e-9) {
        let i = (0..q.len())
            .find(|&i| q[i] < robot.lower[i] - 1e-9 || q[i] > robot.upper[i] + 1e-9)
            .unwrap();
        return Err(Error::Unreachable(format!(
            "{field}: {} = {} rad is outside its limits [{}, {}]",
            robot.joint_names()[i],
            q[i],
            robot.lower[i],
            robot.upper[i]
        )));
    }
    Ok(q)
}

/// The constraint settings of `task` in a collocation setup of N = task
/// nodes; the caller fills in the end nodes and the weights.
fn constraint_setup(task: &Task, mode: Mode, grasp: Grasp) -> Setup {
    let c = &task.constraints;
    Setup {
        nodes: task.nodes,
        q_init: Vec::new(),
        q_goal: Vec::new(),
        weight_q: Vec::new(),
        weight_u: Vec::new(),
        rest_smoothing: c.rest_smoothing,
        mode,
        grasp,
        max_tilt: c.max_tilt_deg.to_radians(),
        tilt_weight: c.tilt_weight,
        collision_margin: c.collision.then_some(c.collision_margin),
        collision_activation: 0.03,
        pad_targets: None,
        box_centre: None,
        midpoints: c.midpoints,
    }
}

/// A one-node problem (inverse kinematics) in the collocation machinery:
/// three nodes with q_init = q_goal = q_ref, so the cost is ‖q − q_ref‖²
/// (Q_q = 1, Q_u = 0) and only the middle node is free.
fn ik_setup(task: &Task, robot: &Robot, q_ref: &[f64], mode: Mode, grasp: Grasp) -> Setup {
    let dof = robot.dof();
    Setup {
        nodes: 3,
        q_init: q_ref.to_vec(),
        q_goal: q_ref.to_vec(),
        weight_q: vec![1.0; dof],
        weight_u: vec![0.0; dof],
        rest_smoothing: false,
        tilt_weight: 0.0,
        midpoints: false,
        ..constraint_setup(task, mode, grasp)
    }
}

fn worst(violations: &[(Tag, f64)]) -> Option<(Family, usize, f64)> {
    violations
        .iter()
        .filter(|v| v.1 > 0.0)
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(t, v)| (t.family, t.site.number(), *v))
}

fn solve_ik(
    setup: Setup,
    robot: &Robot,
    settings: &sqp::Settings,
    x0: &[f64],
) -> (Vec<f64>, sqp::Outcome<Tag>) {
    let mut p = Collocation::new(robot, setup);
    let out = sqp::solve(&mut p, x0, settings, |_| {});
    (out.x.clone(), out)
}

/// Per-family worst violation over all nodes (the first node of the
/// largest), in the families' order, from a constraint evaluation.
fn family_violations(violations: &[(Tag, f64)], scale_box: f64) -> Vec<FamilyViolation> {
    let mut best: std::collections::BTreeMap<Family, (f64, usize)> = Default::default();
    for (t, v) in violations {
        let v = if t.family == Family::BoxPosition {
            v / scale_box
        } else {
            *v
        };
        let entry = best.entry(t.family).or_insert((v, t.site.number()));
        if v > entry.0 {
            *entry = (v, t.site.number());
        }
    }
    best.into_iter()
        .map(|(f, (max, node))| FamilyViolation {
            family: f.to_string(),
            unit: f.unit().to_string(),
            max,
            node,
        })
        .collect()
}

/// The box position closest to `goal` that a constraint set reaches:
/// x = [q, s], min ‖s‖² + 1e-6‖q − q_ref‖² s.t. the set's rows at q and
/// c(q) − goal − s = 0 (c: the pads' midpoint). A quadratic cost in the
/// augmented variables, so the SQP applies as it is.
struct ClosestGoal<'a> {
    inner: Collocation<'a>,
    robot: &'a Robot,
    goal: Vector3<f64>,
    q_ref: Vec<f64>,
}

const CLOSEST_REG: f64 = 1e-6;

impl sqp::Problem for ClosestGoal<'_> {
    type Tag = Tag;
    fn dim(&self) -> usize {
        self.robot.dof() + 3
    }
    fn hessian(&self) -> Vec<(usize, usize, f64)> {
        let d = self.robot.dof();
        (0..d)
            .map(|i| (i, i, 2.0 * CLOSEST_REG))
            .chain((d..d + 3).map(|i| (i, i, 2.0)))
            .collect()
    }
    fn cost(&mut self, x: &[f64]) -> f64 {
        let d = self.robot.dof();
        let reg: f64 = x[..d]
            .iter()
            .zip(&self.q_ref)
            .map(|(a, b)| (a - b).powi(2))
            .sum();
        CLOSEST_REG * reg + x[d..].iter().map(|v| v * v).sum::<f64>()
    }
    fn gradient(&mut self, x: &[f64], g: &mut [f64]) {
        let d = self.robot.dof();
        for i in 0..d {
            g[i] = 2.0 * CLOSEST_REG * (x[i] - self.q_ref[i]);
        }
        for i in d..d + 3 {
            g[i] = 2.0 * x[i];
        }
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let mut lo = self.robot.lower.clone();
        let mut hi = self.robot.upper.clone();
        lo.extend([-1.0; 3]);
        hi.extend([1.0; 3]);
        (lo, hi)
    }
    fn constraints(&mut self, x: &[f64], jacobian: bool, out: &mut Constraints) {
        let d = self.robot.dof();
        out.clear();
        let q = &x[..d];
        self.inner.node_rows(q, 1, 0, jacobian, out);
        let mut ws = self.robot.workspace();
        self.robot.fk(q, &mut ws).expect("dimension");
        let c = (self.robot.pad_pose(&ws, Side::Left).translation.vector
            + self.robot.pad_pose(&ws, Side::Right).translation.vector)
            * 0.5;
        let (mut jl, mut jr) = (self.robot.jacobian_buffer(), self.robot.jacobian_buffer());
        if jacobian {
            self.robot.pad_jacobian(&ws, Side::Left, &mut jl);
            self.robot.pad_jacobian(&ws, Side::Right, &mut jr);
        }
        let tag = Tag {
            family: Family::BoxPosition,
            site: Site::Node(1),
        };
        for i in 0..3 {
            let v = c[i] - self.goal[i] - x[d + i];
            if jacobian {
                let entries: Vec<(usize, f64)> = (0..d)
                    .map(|j| (j, 0.5 * (jl[(i, j)] + jr[(i, j)])))
                    .filter(|e| e.1 != 0.0)
                    .chain([(d + i, -1.0)])
                    .collect();
                out.eq.push(v, tag, entries);
            } else {
                out.eq.push(v, tag, std::iter::empty());
            }
        }
    }
}

/// The pads' midpoint (the box centre) at configuration q, m.
fn pad_midpoint(robot: &Robot, q: &[f64]) -> Vector3<f64> {
    let mut ws = robot.workspace();
    robot.fk(q, &mut ws).expect("dimension");
    (robot.pad_pose(&ws, Side::Left).translation.vector
        + robot.pad_pose(&ws, Side::Right).translation.vector)
        * 0.5
}

/// Plan a loaded task on its robot: the stages [`start`], [`waypoints`],
/// [`Planner::solve_legs`] (inverse kinematics of each leg's end, then its
/// collocation), [`checks::check_segments`] (exact collision, between-node
/// and force checks), [`time_segments`] and [`assemble`].
pub fn plan(
    task_file: &LoadedTask,
    robot: &Robot,
    options: &Options,
    mut progress: impl FnMut(Event<'_>),
) -> Result<Plan, Error> {
    let started = std::time::Instant::now();
    let mut watch = Stopwatch::new();
    let task = &task_file.task;
    let weights = leg_weights(task, robot.dof())?;
    progress(Event::Stage("start configuration"));
    let start = start(task, robot)?;
    watch.lap("start configuration".into(), None);
    let mut planner = Planner::new(task, robot, weights, &start.q, watch);
    let waypoints = waypoints(task, robot, &start.centre)?;
    let trajectory = planner.solve_legs(&start.q, &waypoints, &mut progress)?;

    progress(Event::Stage("exact collision and between-node checks"));
    let checker_setup = planner.leg_setup(start.q.clone(), trajectory.goal.clone());
    let mut segments = checks::check_segments(
        task,
        robot,
        &checker_setup,
        start.frame(),
        &trajectory.nodes,
    )?;
    let times = time_segments(task, robot, &trajectory.nodes);
    let mut watch = planner.watch;
    watch.lap("checks and force references".into(), None);

    let nodes = plan_nodes(robot, &trajectory.nodes, &times, &start);
    let twist_limit = task.constraints.max_pad_twist_deg;
    super::twist::apply(&nodes, &mut segments, twist_limit).map_err(Error::Failed)?;
    let solver = SolverReport {
        status: Status::Converged,
        iterations: planner.iterations,
        cost: trajectory.cost,
        max_violation: trajectory.violations.iter().fold(0.0f64, |m, v| m.max(v.1)),
        violations: family_violations(&trajectory.violations, 1.0),
    };
    let run = options.timings.then(|| {
        watch.lap("assembly".into(), None);
        file::Run {
            seconds: started.elapsed().as_secs_f64(),
            padgrip_version: env!("CARGO_PKG_VERSION").to_string(),
            stages: watch.stages,
        }
    });
    Ok(assemble(task_file, robot, nodes, segments, solver, run))
}

/// The cost weights Q_q and Q_u, one per joint.
fn leg_weights(task: &Task, dof: usize) -> Result<[Vec<f64>; 2], Error> {
    let expand = |w: &crate::task::Weight, field: &str| {
        w.expand(dof).ok_or_else(|| {
            Error::Input(format!("{field}: give one value or {dof} (one per joint)"))
        })
    };
    Ok([
        expand(&task.weights.q, "weights.q")?,
        expand(&task.weights.u, "weights.u")?,
    ])
}

/// The start of the motion.
struct Start {
    /// Joint angles, rad.
    q: Vec<f64>,
    /// The box centre (the pads' midpoint), m.
    centre: Vector3<f64>,
    /// The left pad's orientation.
    rot_left: UnitQuaternion<f64>,
    /// The box's orientation (identity when the task gives joints).
    rot_box: UnitQuaternion<f64>,
}

impl Start {
    /// The orientations a configuration's box pose follows.
    fn frame(&self) -> BoxFrame {
        BoxFrame {
            rot_left: self.rot_left,
            rot_box: self.rot_box,
        }
    }
}

/// Stage 1: the start configuration, given as joints or found by inverse
/// kinematics of the pads on the box's faces.
fn start(task: &Task, robot: &Robot) -> Result<Start, Error> {
    let (q, rot_box) = if let Some(map) = &task.grasp.joints {
        (joints_from_map(robot, map, "grasp.joints")?, None)
    } else {
        let pose = task
            .grasp
            .box_pose
            .as_ref()
            .ok_or_else(|| Error::Input("grasp: give box_pose or joints".into()))?;
        let rot = rpy_deg(pose.rpy_deg);
        (
            start_ik(task, robot, &vec3(pose.position), &rot)?,
            Some(rot),
        )
    };
    let mut ws = robot.workspace();
    robot.fk(&q, &mut ws).expect("dimension");
    let centre = (robot.pad_pose(&ws, Side::Left).translation.vector
        + robot.pad_pose(&ws, Side::Right).translation.vector)
        * 0.5;
    Ok(Start {
        centre,
        rot_left: robot.pad_pose(&ws, Side::Left).rotation,
        rot_box: rot_box
            .map(|r| UnitQuaternion::from_rotation_matrix(&r))
            .unwrap_or_else(UnitQuaternion::identity),
        q,
    })
}

/// Inverse kinematics of the start grasp: the pads on the faces of the box
/// at `centre`, `rot`, from the robot's home configuration.
fn start_ik(
    task: &Task,
    robot: &Robot,
    centre: &Vector3<f64>,
    rot: &Rotation3<f64>,
) -> Result<Vec<f64>, Error> {
    let (pads, normals) = pad_targets(task, centre, rot);
    let mut grasp = Grasp::at(robot, &robot.home);
    grasp.normal_left = normals[0];
    grasp.normal_right = normals[1];
    let mut setup = ik_setup(task, robot, &robot.home, Mode::Grasp, grasp);
    setup.pad_targets = Some(pads);
    let (q, out) = solve_ik(setup, robot, &task.solver, &robot.home);
    if out.status != Status::Converged || out.max_violation > IK_TOL {
        let (f, _, v) =
            worst(&out.violations).unwrap_or((Family::LeftPosition, 1, out.max_violation));
        return Err(Error::Unreachable(format!(
            "grasp.box_pose: the start grasp is unreachable: {} residual {:.3e} {} (box at [{:.3}, {:.3}, {:.3}] m)",
            f,
            v,
            f.unit(),
            centre.x,
            centre.y,
            centre.z
        )));
    }
    Ok(q)
}

/// Stage 2: the legs' ends, in order: the via points, then the goal.
fn waypoints(task: &Task, robot: &Robot, centre0: &Vector3<f64>) -> Result<Vec<Waypoint>, Error> {
    let box_at = |field: String, t: [f64; 3]| Waypoint {
        field,
        target: Target::BoxCentre(centre0 + vec3(t)),
    };
    let mut out: Vec<Waypoint> = (task.motion.via.iter().enumerate())
        .map(|(i, v)| box_at(format!("motion.via[{i}]"), v.translation))
        .collect();
    if let Some(g) = &task.motion.goal {
        out.push(box_at("motion.goal".into(), g.translation));
    } else if let Some(map) = &task.motion.goal_joints {
        out.push(Waypoint {
            field: "motion.goal_joints".into(),
            target: Target::Joints(joints_from_map(robot, map, "motion.goal_joints")?),
        });
    }
    Ok(out)
}

/// The legs solved one after the other.
struct Trajectory {
    /// Every node's joint angles, the start first.
    nodes: Vec<Vec<f64>>,
    /// Every row's violation, tagged with its node in the whole trajectory.
    violations: Vec<(Tag, f64)>,
    /// Summed over the legs.
    cost: f64,
    /// The last leg's goal (the start before any leg).
    goal: Vec<f64>,
}

/// What the leg stages share: the task, the robot, the grasp references
/// every node holds, and the running counts.
struct Planner<'a> {
    task: &'a Task,
    robot: &'a Robot,
    /// The task's mode as the collocation's.
    mode: Mode,
    grasp: Grasp,
    /// Q_q and Q_u, one per joint.
    weights: [Vec<f64>; 2],
    /// QP solves so far.
    iterations: usize,
    watch: Stopwatch,
    /// The configurations solved so far (the start, then each leg's goal)
    /// with their box centres.
    solved: Vec<(Vec<f64>, Vector3<f64>)>,
}

impl<'a> Planner<'a> {
    /// The grasp references at the start, with the task's overrides.
    fn new(
        task: &'a Task,
        robot: &'a Robot,
        weights: [Vec<f64>; 2],
        q_start: &[f64],
        watch: Stopwatch,
    ) -> Self {
        let mut grasp = Grasp::at(robot, q_start);
        if let Some(t) = task.constraints.relative_translation {
            grasp.relative_translation = vec3(t);
        }
        if let Some(n) = &task.constraints.normals {
            grasp.normal_left = vec3(n.left).normalize();
            grasp.normal_right = vec3(n.right).normalize();
        }
        Self {
            task,
            robot,
            mode: task.constraints.mode.into(),
            grasp,
            weights,
            iterations: 0,
            watch,
            solved: vec![(q_start.to_vec(), pad_midpoint(robot, q_start))],
        }
    }

    /// The collocation setup of a leg from `q_init` to `q_goal`.
    fn leg_setup(&self, q_init: Vec<f64>, q_goal: Vec<f64>) -> Setup {
        Setup {
            q_init,
            q_goal,
            weight_q: self.weights[0].clone(),
            weight_u: self.weights[1].clone(),
            ..constraint_setup(self.task, self.mode, self.grasp.clone())
        }
    }

    /// Stage 3: every leg, its end by inverse kinematics, then its
    /// collocation.
    fn solve_legs(
        &mut self,
        q_start: &[f64],
        waypoints: &[Waypoint],
        progress: &mut dyn FnMut(Event<'_>),
    ) -> Result<Trajectory, Error> {
        let mut trajectory = Trajectory {
            nodes: vec![q_start.to_vec()],
            violations: Vec::new(),
            cost: 0.0,
            goal: q_start.to_vec(),
        };
        for (leg, waypoint) in waypoints.iter().enumerate() {
            progress(Event::Stage(&format!(
                "leg {} of {}: inverse kinematics of {}",
                leg + 1,
                waypoints.len(),
                waypoint.field
            )));
            let leg_start = self.iterations;
            let goal_node = trajectory.nodes.len() + self.task.nodes - 1;
            let q_goal = self.leg_goal(leg, waypoint, &trajectory.goal, goal_node)?;
            self.watch.lap(
                format!("leg {}: inverse kinematics", leg + 1),
                Some(self.iterations - leg_start),
            );
            progress(Event::Stage(&format!(
                "leg {} of {}: collocation, N = {}",
                leg + 1,
                waypoints.len(),
                self.task.nodes
            )));
            self.solved
                .push((q_goal.clone(), pad_midpoint(self.robot, &q_goal)));
            self.solve_leg(leg, waypoint, q_goal, &mut trajectory, progress)?;
        }
        Ok(trajectory)
    }

    /// The joint angles a leg ends at.
    fn leg_goal(
        &mut self,
        leg: usize,
        waypoint: &Waypoint,
        q_prev: &[f64],
        goal_node: usize,
    ) -> Result<Vec<f64>, Error> {
        match &waypoint.target {
            Target::Joints(q) => Ok(q.clone()),
            Target::BoxCentre(c) if self.mode == Mode::Exact => {
                self.closest_goal(leg, waypoint, q_prev, c, goal_node)
            }
            Target::BoxCentre(c) => self.box_centre_ik(waypoint, q_prev, c),
        }
    }

    /// Exact mode: the paper's constraint set leaves ~1 DOF: find the box
    /// position it reaches closest to the goal (least squares, with the
    /// chain rows hard), and fail precisely when that is not the requested
    /// one.
    fn closest_goal(
        &mut self,
        leg: usize,
        waypoint: &Waypoint,
        q_prev: &[f64],
        c: &Vector3<f64>,
        goal_node: usize,
    ) -> Result<Vec<f64>, Error> {
        let (robot, dof) = (self.robot, self.robot.dof());
        let setup = ik_setup(self.task, robot, q_prev, Mode::Exact, self.grasp.clone());
        let mut closest = ClosestGoal {
            inner: Collocation::new(robot, setup),
            robot,
            goal: *c,
            q_ref: q_prev.to_vec(),
        };
        let mut x0 = q_prev.to_vec();
        x0.extend([0.0; 3]);
        x0[dof..].copy_from_slice((pad_midpoint(robot, q_prev) - c).as_slice());
        let out = sqp::solve(&mut closest, &x0, &self.task.solver, |_| {});
        self.iterations += out.iterations;
        let q = out.x[..dof].to_vec();
        let reached = pad_midpoint(robot, &q);
        let miss = (reached - c).norm();
        let chain = out
            .violations
            .iter()
            .filter(|(t, _)| t.family != Family::BoxPosition)
            .fold(0.0f64, |m, v| m.max(v.1));
        if miss > 1e-6 || chain > IK_TOL {
            return Err(Error::Failed(format!(
                "{}: infeasible in exact mode: box_position at node {goal_node} (the goal of leg {}) misses by {:.1} mm\n  \
                 the exact constraint set (T_L − T_R, R_L and R_R fixed: 9 rows on {dof} joints) reaches at best box centre \
                 [{:.4}, {:.4}, {:.4}] m for the requested [{:.4}, {:.4}, {:.4}] m (closed-chain residual there {chain:.1e})\n  \
                 use mode `rigid` or `normal` (docs/planner.md)",
                waypoint.field,
                leg + 1,
                miss * 1e3,
                reached.x,
                reached.y,
                reached.z,
                c.x,
                c.y,
                c.z
            )));
        }
        Ok(q)
    }

    /// Where a box centre's inverse kinematics starts when not at the
    /// previous goal: a solved configuration (start or an earlier leg's
    /// goal, all on the mode's constraint set) whose box centre is within
    /// [`IK_REVISIT`] of `c`, the nearest (the first of equals). A leg back
    /// to an earlier box position then starts on a feasible point instead of
    /// a leg's length away (exp1's return leg: 7 → 2 Newton steps,
    /// docs/planner.md); its cost still pulls towards the previous goal.
    /// Farther away the previous goal is the better start: the cost's
    /// minimum is near it (a random task's return leg from a start 28 mm
    /// off its goal took 41 steps against 5).
    fn ik_start(&self, c: &Vector3<f64>) -> Option<&[f64]> {
        self.solved
            .iter()
            .map(|(q, centre)| ((centre - c).norm(), q))
            .filter(|(d, _)| *d <= IK_REVISIT)
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map(|(_, q)| q.as_slice())
    }

    /// Rigid and normal modes: inverse kinematics of the box centre with
    /// the mode's rows, from [`Self::ik_start`].
    fn box_centre_ik(
        &mut self,
        waypoint: &Waypoint,
        q_prev: &[f64],
        c: &Vector3<f64>,
    ) -> Result<Vec<f64>, Error> {
        let mut setup = ik_setup(self.task, self.robot, q_prev, self.mode, self.grasp.clone());
        setup.box_centre = Some((*c, 1.0));
        let x0 = self.ik_start(c).unwrap_or(q_prev);
        let (q, out) = solve_ik(setup, self.robot, &self.task.solver, x0);
        self.iterations += out.iterations;
        if out.status != Status::Converged || out.max_violation > IK_TOL {
            let (f, _, v) =
                worst(&out.violations).unwrap_or((Family::BoxPosition, 1, out.max_violation));
            return Err(Error::Unreachable(format!(
                "{}: box centre [{:.3}, {:.3}, {:.3}] m is unreachable in {} mode: {} residual {:.3e} {}",
                waypoint.field,
                c.x,
                c.y,
                c.z,
                self.task.constraints.mode,
                f,
                v,
                f.unit()
            )));
        }
        Ok(q)
    }

    /// A leg's collocation from the trajectory's last goal to `q_goal`,
    /// appended to `trajectory`.
    fn solve_leg(
        &mut self,
        leg: usize,
        waypoint: &Waypoint,
        q_goal: Vec<f64>,
        trajectory: &mut Trajectory,
        progress: &mut dyn FnMut(Event<'_>),
    ) -> Result<(), Error> {
        let setup = self.leg_setup(trajectory.goal.clone(), q_goal.clone());
        let mut problem = Collocation::new(self.robot, setup);
        let x0 = problem.interpolation();
        let out = sqp::solve(&mut problem, &x0, &self.task.solver, |i| {
            progress(Event::Iteration(i))
        });
        self.iterations += out.iterations;
        self.watch.lap(
            format!("leg {}: collocation", leg + 1),
            Some(out.iterations),
        );
        if out.status != Status::Converged {
            return Err(self.not_converged(waypoint, &out));
        }
        let first_node = trajectory.nodes.len() - 1;
        self.check_end_nodes(
            &mut problem,
            waypoint,
            first_node,
            [&trajectory.goal, &q_goal],
        )?;
        trajectory.cost += out.cost;
        let nodes = problem.nodes_from(&out.x);
        trajectory
            .violations
            .extend(out.violations.iter().map(|(t, v)| {
                let site = t.site.shifted(first_node);
                (Tag { site, ..*t }, *v)
            }));
        trajectory.nodes.extend(nodes.into_iter().skip(1));
        trajectory.goal = q_goal;
        Ok(())
    }

    /// The error of a leg whose collocation did not converge: the status
    /// and every family beyond tolerance, with its worst node.
    fn not_converged(&self, waypoint: &Waypoint, out: &sqp::Outcome<Tag>) -> Error {
        let mut msg = format!(
            "{}: collocation {} after {} QPs",
            waypoint.field,
            out.status.describe(),
            out.iterations
        );
        let fam = family_violations(&out.violations, 1.0);
        for f in fam
            .iter()
            .filter(|f| f.max > self.task.solver.constraint_tol)
        {
            msg.push_str(&format!(
                "\n  {} violated by {:.3e} {} (worst at node {} of {})",
                f.family, f.max, f.unit, f.node, self.task.nodes
            ));
        }
        Error::Failed(msg)
    }

    /// The fixed end nodes hold the same rows (goal joints given by the
    /// task, or a start that collides, would otherwise slip through).
    /// Joint angles written in a file are rounded (6 decimals ≈ 5e-7 rad
    /// leaves residuals of ~1e-6), hence END_NODE_TOL; end nodes found by
    /// inverse kinematics meet constraint_tol anyway.
    fn check_end_nodes(
        &self,
        problem: &mut Collocation<'_>,
        waypoint: &Waypoint,
        first_node: usize,
        [q_start, q_goal]: [&Vec<f64>; 2],
    ) -> Result<(), Error> {
        for (k, q) in [(0usize, q_start), (self.task.nodes - 1, q_goal)] {
            let mut c = Constraints::default();
            problem.node_rows(q, k, 0, false, &mut c);
            if let Some((f, _, v)) = worst(&c.violations())
                && v > END_NODE_TOL.max(self.task.solver.constraint_tol)
            {
                return Err(Error::Failed(format!(
                    "{}: the {} configuration (node {}) violates {} by {v:.3e} {}",
                    waypoint.field,
                    if k == 0 { "start" } else { "goal" },
                    first_node + k + 1,
                    f,
                    f.unit()
                )));
            }
        }
        Ok(())
    }
}

/// Stage 5: the node times, s: each segment as long as its slowest joint
/// needs at the speed fraction, never shorter than `min_segment_time`.
fn time_segments(task: &Task, robot: &Robot, nodes: &[Vec<f64>]) -> Vec<f64> {
    let mut times = vec![0.0];
    for k in 0..nodes.len() - 1 {
        let (a, b) = (&nodes[k], &nodes[k + 1]);
        let dt = (0..robot.dof())
            .map(|j| (b[j] - a[j]).abs() / (task.timing.speed_fraction * robot.velocity[j]))
            .fold(task.timing.min_segment_time, f64::max);
        times.push(times[k] + dt);
    }
    times
}

/// The plan's nodes: times, joints, pad and box poses.
fn plan_nodes(robot: &Robot, nodes: &[Vec<f64>], times: &[f64], start: &Start) -> Vec<file::Node> {
    let mut ws = robot.workspace();
    nodes
        .iter()
        .zip(times)
        .map(|(q, &t)| {
            robot.fk(q, &mut ws).expect("dimension");
            let pl = robot.pad_pose(&ws, Side::Left);
            let pr = robot.pad_pose(&ws, Side::Right);
            file::Node {
                t,
                q: q.clone(),
                left_pad: Pose::from_isometry(&pl),
                right_pad: Pose::from_isometry(&pr),
                box_: Pose::from_isometry(&start.frame().box_pose(&pl, &pr)),
            }
        })
        .collect()
}

/// Stage 6: the plan file's content.
fn assemble(
    task_file: &LoadedTask,
    robot: &Robot,
    nodes: Vec<file::Node>,
    segments: Vec<file::Segment>,
    solver: SolverReport,
    run: Option<file::Run>,
) -> Plan {
    let task = &task_file.task;
    let name_of = |p: &std::path::Path| {
        p.file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    };
    Plan {
        format: file::FORMAT.to_string(),
        inputs: Inputs {
            task: Input {
                path: name_of(&task_file.path),
                sha256: task_file.digest.clone(),
            },
            robot: Input {
                path: task.robot.clone(),
                sha256: robot.config_digest.clone(),
            },
            urdf: Input {
                path: robot.config.urdf.clone(),
                sha256: robot.urdf_digest.clone(),
            },
        },
        robot: robot.tree.name.clone(),
        joints: robot.joint_names().iter().map(|s| s.to_string()).collect(),
        mode: task.constraints.mode,
        force_method: task.force.method,
        box_: BoxInfo {
            mass: task.box_.mass,
            size: task.box_.size,
            com_offset: task.box_.com_offset,
            side_tilt_deg: task.box_.side_tilt_deg,
            mu: task.box_.mu,
        },
        initial_force: task.force.initial,
        nodes,
        segments,
        solver,
        run,
        body_sha256: None,
    }
}

/// Stage timings for `--timings`.
struct Stopwatch {
    last: std::time::Instant,
    stages: Vec<file::StageTime>,
}

impl Stopwatch {
    fn new() -> Self {
        Self {
            last: std::time::Instant::now(),
            stages: Vec::new(),
        }
    }
    /// Close the stage `name` (time since the previous one).
    fn lap(&mut self, name: String, qps: Option<usize>) {
        let now = std::time::Instant::now();
        self.stages.push(file::StageTime {
            stage: name,
            seconds: (now - self.last).as_secs_f64(),
            qps,
        });
        self.last = now;
    }
}
