//! Task files (`tasks/*.yaml`): what to plan. Every field, unit and default
//! is documented in `docs/task-format.md`. Unknown fields are rejected and
//! parse errors name the file, line and column.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// A task field that does not hold what it must (`field: expected, got value`).
pub use crate::check::Invalid;
use crate::check::{ensure, invalid, rule};
use crate::plan::sqp;

/// Errors reading or validating a task.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("cannot read {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Yaml { path: PathBuf, message: String },
    #[error("{path}: {source}")]
    Invalid { path: PathBuf, source: Invalid },
}

/// A planning task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Task {
    /// Robot configuration YAML, relative to the task file.
    pub robot: String,
    /// The gripped box.
    #[serde(rename = "box")]
    pub box_: BoxSpec,
    /// Where the box is held at the start.
    pub grasp: GraspSpec,
    /// Where it goes.
    pub motion: MotionSpec,
    /// Collocation nodes N per leg of the motion, start and goal included
    /// (default 20, at least 2).
    #[serde(default = "default_nodes")]
    pub nodes: usize,
    #[serde(default)]
    pub weights: Weights,
    #[serde(default)]
    pub constraints: ConstraintSpec,
    #[serde(default)]
    pub force: ForceSpec,
    #[serde(default)]
    pub timing: TimingSpec,
    #[serde(default)]
    pub solver: sqp::Settings,
}

fn default_nodes() -> usize {
    20
}

/// The box: a rectangular block (or one with tilted side faces).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxSpec {
    /// Mass, kg.
    pub mass: f64,
    /// Edge lengths in the box frame, m: x depth, y width between the gripped
    /// faces (measured at mid-height), z height.
    pub size: [f64; 3],
    /// Centre of mass in the box frame, m (default 0: the geometric centre).
    #[serde(default)]
    pub com_offset: [f64; 3],
    /// Tilt of each gripped side face from vertical, degrees (0: vertical
    /// sides; > 0: the box narrows towards the top).
    #[serde(default)]
    pub side_tilt_deg: f64,
    /// Pad–box friction coefficient μ (default 0.8).
    #[serde(default = "default_mu")]
    pub mu: f64,
}

fn default_mu() -> f64 {
    0.8
}

/// A pose: position (m) and roll-pitch-yaw (degrees, URDF convention).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseSpec {
    pub position: [f64; 3],
    #[serde(default)]
    pub rpy_deg: [f64; 3],
}

/// The start: a box pose (solved by inverse kinematics) or joint angles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraspSpec {
    /// Box pose in the torso frame (its centre between the pads).
    #[serde(default)]
    pub box_pose: Option<PoseSpec>,
    /// Joint angles, rad, by name (every arm joint).
    #[serde(default)]
    pub joints: Option<BTreeMap<String, f64>>,
}

/// A displacement of the box centre, m, in the torso frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Displacement {
    pub translation: [f64; 3],
}

/// The motion: via points then a goal, each a displacement of the box centre
/// from its start (or goal joint angles).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotionSpec {
    /// Intermediate box displacements, visited in order.
    #[serde(default)]
    pub via: Vec<Displacement>,
    /// Final box displacement from the start.
    #[serde(default)]
    pub goal: Option<Displacement>,
    /// Final joint angles, rad, by name (instead of `goal`).
    #[serde(default)]
    pub goal_joints: Option<BTreeMap<String, f64>>,
}

/// A cost weight: one value for every joint, or one per joint (q order).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Weight {
    All(f64),
    PerJoint(Vec<f64>),
}

impl<'de> Deserialize<'de> for Weight {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Weight;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a number or a list of numbers (one per joint)")
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<Weight, E> {
                Ok(Weight::All(v))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<Weight, E> {
                Ok(Weight::All(v as f64))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Weight, E> {
                Ok(Weight::All(v as f64))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut a: A) -> Result<Weight, A::Error> {
                let mut v = Vec::new();
                while let Some(x) = a.next_element::<f64>()? {
                    if v.len() >= MAX_JOINT_VALUES {
                        return Err(serde::de::Error::custom(format!(
                            "at most {MAX_JOINT_VALUES} values"
                        )));
                    }
                    v.push(x);
                }
                Ok(Weight::PerJoint(v))
            }
        }
        d.deserialize_any(V)
    }
}

impl Weight {
    /// Expand to one value per joint.
    pub fn expand(&self, dof: usize) -> Option<Vec<f64>> {
        match self {
            Weight::All(v) => Some(vec![*v; dof]),
            Weight::PerJoint(v) if v.len() == dof => Some(v.clone()),
            Weight::PerJoint(_) => None,
        }
    }
}

/// Cost weights Q_q (distance to the goal) and Q_u (control smoothness).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Weights {
    #[serde(default = "one")]
    pub q: Weight,
    #[serde(default = "hundred")]
    pub u: Weight,
}

fn one() -> Weight {
    Weight::All(1.0)
}
fn hundred() -> Weight {
    Weight::All(100.0)
}

impl Default for Weights {
    fn default() -> Self {
        Self {
            q: one(),
            u: hundred(),
        }
    }
}

/// Constraint settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ConstraintSpec {
    /// `rigid` (default), `normal` or `exact` (docs/planner.md).
    pub mode: Mode,
    /// Rigid mode: largest box rotation from its start, degrees (default 15).
    pub max_tilt_deg: f64,
    /// Rigid mode: cost weight on the squared box rotation (rad²) per node (default 1).
    pub tilt_weight: f64,
    /// Check self-collision (default true).
    pub collision: bool,
    /// Minimum signed distance between checked pairs, m (default 0.01).
    pub collision_margin: f64,
    /// Penalise u[0] = u[N] = 0 (start and end at rest; default true).
    pub rest_smoothing: bool,
    /// Also impose the collision rows at every segment midpoint, so the
    /// straight-line motion between nodes keeps the margin too (default false).
    pub midpoints: bool,
    /// Override of T_L − T_R held on every node, m (normal/exact modes;
    /// default: its value at the start).
    pub relative_translation: Option<[f64; 3]>,
    /// Override of the reference pad normals (normal mode; default: start).
    pub normals: Option<NormalsSpec>,
    /// Largest twist of the right pad about its normal relative to the left
    /// pad that a plan may ask for, degrees (default 1): the pads' mounts
    /// tilt but do not spin, so the box turns on a pad face by that much.
    /// Only `normal` mode plans twist; a larger value accepts it.
    pub max_pad_twist_deg: f64,
}

/// `constraints.max_pad_twist_deg`'s default, deg: the relative pad twist
/// the pads can follow (docs/planner.md#relative-pad-twist).
pub const DEFAULT_MAX_PAD_TWIST_DEG: f64 = 1.0;

/// Which closed-chain constraint set holds on every node (docs/planner.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// The paper's set: T_L − T_R and both pad orientations fixed.
    Exact,
    /// T_L − T_R fixed, each pad free to spin about its normal.
    Normal,
    /// The box rigid in the left pad's frame (default).
    Rigid,
}

/// Reference pad normals in the torso frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NormalsSpec {
    pub left: [f64; 3],
    pub right: [f64; 3],
}

impl Default for ConstraintSpec {
    fn default() -> Self {
        Self {
            mode: Mode::Rigid,
            max_tilt_deg: 15.0,
            tilt_weight: 1.0,
            collision: true,
            collision_margin: 0.01,
            rest_smoothing: true,
            midpoints: false,
            relative_translation: None,
            normals: None,
            max_pad_twist_deg: DEFAULT_MAX_PAD_TWIST_DEG,
        }
    }
}

/// How grip-force references are computed per segment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ForceMethod {
    /// The exact minimum normal force of the limit surface (default).
    Exact,
    /// The paper's CoP-dependent control line.
    Paper,
}

/// The serde name of a unit variant: the one spelling for files and
/// messages.
fn write_serde_name(v: &impl Serialize, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
    match serde_json::to_value(v) {
        Ok(serde_json::Value::String(s)) => f.write_str(&s),
        _ => Err(std::fmt::Error),
    }
}

impl std::fmt::Display for Mode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write_serde_name(self, f)
    }
}

impl std::fmt::Display for ForceMethod {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write_serde_name(self, f)
    }
}

/// Force-reference settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ForceSpec {
    /// `exact` (default) or `paper`.
    pub method: ForceMethod,
    /// Configurations interpolated per segment to find its largest need (default 10).
    pub steps: usize,
    /// Initial (squeeze) reference, N (default 2).
    pub initial: f64,
    /// Multiplier on the computed requirement (default 1.5).
    pub safety_factor: f64,
    /// Relative μ uncertainty: requirements use μ·(1 − margin) (default 0.1).
    pub mu_margin: f64,
}

impl Default for ForceSpec {
    fn default() -> Self {
        Self {
            method: ForceMethod::Exact,
            steps: 10,
            initial: 2.0,
            safety_factor: 1.5,
            mu_margin: 0.1,
        }
    }
}

/// Time parameterisation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TimingSpec {
    /// Fraction of each joint's maximum speed used (default 0.1).
    pub speed_fraction: f64,
    /// Shortest time between nodes, s (default 0.1).
    pub min_segment_time: f64,
}

impl Default for TimingSpec {
    fn default() -> Self {
        Self {
            speed_fraction: 0.1,
            min_segment_time: 0.1,
        }
    }
}

/// A task read from disk, with its directory for relative paths.
#[derive(Debug, Clone)]
pub struct LoadedTask {
    pub path: PathBuf,
    pub task: Task,
    /// SHA-256 of the file's bytes.
    pub digest: String,
}

impl LoadedTask {
    /// The robot configuration path, resolved against the task's directory.
    pub fn robot_path(&self) -> PathBuf {
        self.path
            .parent()
            .unwrap_or(Path::new("."))
            .join(&self.task.robot)
    }
}

/// Read, parse and validate a task file.
pub fn load(path: &Path) -> Result<LoadedTask, Error> {
    let text =
        crate::io::read_text(path, crate::io::MAX_YAML_BYTES).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
    let task: Task = crate::yaml::from_file_text(&text, path).map_err(|message| Error::Yaml {
        path: path.to_path_buf(),
        message,
    })?;
    validate(&task).map_err(|source| Error::Invalid {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(LoadedTask {
        path: path.to_path_buf(),
        digest: crate::digest::sha256_hex(text.as_bytes()),
        task,
    })
}

fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// Bounds on a task's counts and sizes (docs/task-format.md, "Limits"):
/// checked before anything is allocated or planned.
/// Most collocation nodes per leg.
pub const MAX_NODES: usize = 1000;
/// Most via points.
pub const MAX_VIA: usize = 32;
/// Most configurations interpolated per segment for the force reference.
pub const MAX_FORCE_STEPS: usize = 100;
/// Most values in a per-joint list (weights, joint maps).
pub const MAX_JOINT_VALUES: usize = 64;
/// Largest box position or displacement component, m (the NAO's arms reach
/// ~0.3 m from the torso).
pub const MAX_REACH_M: f64 = 2.0;
/// Largest box edge, m.
pub const MAX_BOX_EDGE_M: f64 = 1.0;
/// Largest box mass, kg (what the pads can hold is checked at plan time).
pub const MAX_BOX_MASS_KG: f64 = 100.0;
/// Most SQP iterations (QPs) per leg.
pub const MAX_SQP_ITERATIONS: usize = 1000;
/// Largest cost weight.
pub const MAX_WEIGHT: f64 = 1e6;

fn within(v: &[f64], bound: f64) -> bool {
    v.iter().all(|x| x.is_finite() && x.abs() <= bound)
}

/// A position or displacement (m) within ±[`MAX_REACH_M`].
fn reach(field: &str, v: &[f64; 3]) -> Result<(), Invalid> {
    ensure(within(v, MAX_REACH_M), || {
        invalid(
            field,
            format!("every component must be finite and within ±{MAX_REACH_M} m"),
            format!("{v:?}"),
        )
    })
}

/// Check values; the error names the field. The sections in file order.
pub fn validate(t: &Task) -> Result<(), Invalid> {
    validate_box(&t.box_)?;
    validate_grasp(&t.grasp)?;
    validate_joint_maps(t)?;
    validate_motion(&t.motion)?;
    ensure((2..=MAX_NODES).contains(&t.nodes), || {
        invalid(
            "nodes",
            format!("must be in 2..={MAX_NODES} (start and goal included)"),
            t.nodes,
        )
    })?;
    validate_weights(&t.weights)?;
    validate_constraints(&t.constraints)?;
    validate_force(&t.force)?;
    validate_timing(&t.timing)?;
    validate_solver(&t.solver)
}

fn validate_box(b: &BoxSpec) -> Result<(), Invalid> {
    ensure(
        b.mass.is_finite() && b.mass > 0.0 && b.mass <= MAX_BOX_MASS_KG,
        || {
            invalid(
                "box.mass",
                format!("must be in (0, {MAX_BOX_MASS_KG}] kg"),
                b.mass,
            )
        },
    )?;
    ensure(
        b.size
            .iter()
            .all(|v| v.is_finite() && *v > 0.0 && *v <= MAX_BOX_EDGE_M),
        || {
            invalid(
                "box.size",
                format!("every edge must be in (0, {MAX_BOX_EDGE_M}] m"),
                format!("{:?}", b.size),
            )
        },
    )?;
    ensure(
        (0..3).all(|i| b.com_offset[i].is_finite() && b.com_offset[i].abs() <= 0.5 * b.size[i]),
        || {
            invalid(
                "box.com_offset",
                format!(
                    "the centre of mass must lie inside the box (|offset| <= size / 2 = [{}, {}, {}] m)",
                    0.5 * b.size[0],
                    0.5 * b.size[1],
                    0.5 * b.size[2]
                ),
                format!("{:?}", b.com_offset),
            )
        },
    )?;
    ensure(
        b.side_tilt_deg.is_finite() && b.side_tilt_deg.abs() < 45.0,
        || {
            invalid(
                "box.side_tilt_deg",
                "must be within ±45°".into(),
                b.side_tilt_deg,
            )
        },
    )?;
    ensure(b.mu.is_finite() && b.mu > 0.0 && b.mu <= 5.0, || {
        invalid("box.mu", "must be in (0, 5]".into(), b.mu)
    })
}

fn validate_grasp(g: &GraspSpec) -> Result<(), Invalid> {
    match (&g.box_pose, &g.joints) {
        (Some(_), Some(_)) => Err(rule("grasp", "give either box_pose or joints, not both")),
        (None, None) => Err(rule("grasp", "give box_pose or joints")),
        (Some(p), None) => {
            reach("grasp.box_pose.position", &p.position)?;
            ensure(within(&p.rpy_deg, 360.0), || {
                invalid(
                    "grasp.box_pose.rpy_deg",
                    "every angle must be finite and within ±360°".into(),
                    format!("{:?}", p.rpy_deg),
                )
            })
        }
        (None, Some(_)) => Ok(()),
    }
}

fn validate_joint_maps(t: &Task) -> Result<(), Invalid> {
    for (field, joints) in [
        ("grasp.joints", &t.grasp.joints),
        ("motion.goal_joints", &t.motion.goal_joints),
    ] {
        let Some(j) = joints else { continue };
        ensure(j.len() <= MAX_JOINT_VALUES, || {
            invalid(field, format!("at most {MAX_JOINT_VALUES} joints"), j.len())
        })?;
        if let Some((name, v)) = j.iter().find(|(_, v)| !(v.is_finite() && v.abs() <= 10.0)) {
            return Err(invalid(
                &format!("{field}.{name}"),
                "must be a finite angle within ±10 rad".into(),
                v,
            ));
        }
    }
    Ok(())
}

fn validate_motion(m: &MotionSpec) -> Result<(), Invalid> {
    match (&m.goal, &m.goal_joints) {
        (Some(_), Some(_)) => {
            return Err(rule("motion", "give either goal or goal_joints, not both"));
        }
        (None, None) => return Err(rule("motion", "give goal or goal_joints")),
        (Some(g), None) => reach("motion.goal.translation", &g.translation)?,
        (None, Some(_)) => {}
    }
    ensure(m.via.len() <= MAX_VIA, || {
        invalid(
            "motion.via",
            format!("at most {MAX_VIA} via points"),
            m.via.len(),
        )
    })?;
    for (i, v) in m.via.iter().enumerate() {
        reach(&format!("motion.via[{i}].translation"), &v.translation)?;
    }
    ensure(m.goal_joints.is_none() || m.via.is_empty(), || {
        rule(
            "motion.via",
            "via points need a box-pose goal (motion.goal)",
        )
    })
}

fn validate_weights(w: &Weights) -> Result<(), Invalid> {
    for (name, w) in [("weights.q", &w.q), ("weights.u", &w.u)] {
        let ok = |x: f64| x.is_finite() && (0.0..=MAX_WEIGHT).contains(&x);
        let ok = match w {
            Weight::All(v) => ok(*v),
            Weight::PerJoint(v) => v.iter().all(|x| ok(*x)),
        };
        ensure(ok, || {
            rule(
                name,
                format!("weights must be finite and in [0, {MAX_WEIGHT:e}]"),
            )
        })?;
    }
    Ok(())
}

fn validate_constraints(c: &ConstraintSpec) -> Result<(), Invalid> {
    ensure(c.max_tilt_deg > 0.0 && c.max_tilt_deg < 90.0, || {
        invalid(
            "constraints.max_tilt_deg",
            "must be in (0, 90)".into(),
            c.max_tilt_deg,
        )
    })?;
    ensure(
        c.tilt_weight.is_finite() && (0.0..=MAX_WEIGHT).contains(&c.tilt_weight),
        || {
            invalid(
                "constraints.tilt_weight",
                format!("must be in [0, {MAX_WEIGHT:e}]"),
                c.tilt_weight,
            )
        },
    )?;
    ensure(
        c.collision_margin.is_finite() && (0.0..=0.1).contains(&c.collision_margin),
        || {
            invalid(
                "constraints.collision_margin",
                "must be in [0, 0.1] m".into(),
                c.collision_margin,
            )
        },
    )?;
    ensure((0.0..=180.0).contains(&c.max_pad_twist_deg), || {
        invalid(
            "constraints.max_pad_twist_deg",
            "must be in [0, 180]".into(),
            c.max_pad_twist_deg,
        )
    })?;
    if let Some(r) = &c.relative_translation {
        reach("constraints.relative_translation", r)?;
    }
    if let Some(n) = &c.normals {
        for (side, v) in [("left", &n.left), ("right", &n.right)] {
            let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
            ensure(finite(v) && norm > 1e-6 && norm < 1e6, || {
                invalid(
                    &format!("constraints.normals.{side}"),
                    "must be a finite non-zero vector".into(),
                    format!("{v:?}"),
                )
            })?;
        }
    }
    Ok(())
}

fn validate_force(f: &ForceSpec) -> Result<(), Invalid> {
    ensure((1..=MAX_FORCE_STEPS).contains(&f.steps), || {
        invalid(
            "force.steps",
            format!("must be in 1..={MAX_FORCE_STEPS}"),
            f.steps,
        )
    })?;
    ensure(
        f.initial.is_finite() && f.initial > 0.0 && f.initial <= 100.0,
        || invalid("force.initial", "must be in (0, 100] N".into(), f.initial),
    )?;
    ensure(
        f.safety_factor.is_finite() && (1.0..=10.0).contains(&f.safety_factor),
        || {
            invalid(
                "force.safety_factor",
                "must be in [1, 10]".into(),
                f.safety_factor,
            )
        },
    )?;
    ensure(
        f.mu_margin.is_finite() && (0.0..1.0).contains(&f.mu_margin),
        || invalid("force.mu_margin", "must be in [0, 1)".into(), f.mu_margin),
    )
}

fn validate_timing(tm: &TimingSpec) -> Result<(), Invalid> {
    ensure((0.01..=1.0).contains(&tm.speed_fraction), || {
        invalid(
            "timing.speed_fraction",
            "must be in [0.01, 1]".into(),
            tm.speed_fraction,
        )
    })?;
    ensure(
        tm.min_segment_time.is_finite() && (0.001..=10.0).contains(&tm.min_segment_time),
        || {
            invalid(
                "timing.min_segment_time",
                "must be in [0.001, 10] s".into(),
                tm.min_segment_time,
            )
        },
    )
}

fn validate_solver(s: &sqp::Settings) -> Result<(), Invalid> {
    s.validate().map_err(|m| rule("solver", m))?;
    ensure((1..=1000).contains(&s.qp_max_iter), || {
        invalid(
            "solver.qp_max_iter",
            "must be in 1..=1000".into(),
            s.qp_max_iter,
        )
    })?;
    ensure(s.line_search.len() <= 16, || {
        invalid(
            "solver.line_search",
            "at most 16 fractions".into(),
            s.line_search.len(),
        )
    })?;
    ensure(s.max_iterations <= MAX_SQP_ITERATIONS, || {
        invalid(
            "solver.max_iterations",
            format!("must be in 1..={MAX_SQP_ITERATIONS}"),
            s.max_iterations,
        )
    })
}
