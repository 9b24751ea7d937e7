//! Task files (`tasks/*.yaml`): what to plan. Every field, unit and default
//! is documented in `docs/task-format.md`. Unknown fields are rejected and
//! parse errors name the file, line and column.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::plan::collocation::Mode;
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
    #[error("{path}: {field}: {message}")]
    Invalid {
        path: PathBuf,
        field: String,
        message: String,
    },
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
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Weight {
    All(f64),
    PerJoint(Vec<f64>),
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
    let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let task: Task = crate::yaml::from_str(&text).map_err(|message| Error::Yaml {
        path: path.to_path_buf(),
        message,
    })?;
    validate(&task).map_err(|(field, message)| Error::Invalid {
        path: path.to_path_buf(),
        field,
        message,
    })?;
    Ok(LoadedTask {
        path: path.to_path_buf(),
        digest: crate::robot::sha256_hex(text.as_bytes()),
        task,
    })
}

fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// Check values; the error names the field.
pub fn validate(t: &Task) -> Result<(), (String, String)> {
    let err = |f: &str, m: String| Err((f.to_string(), m));
    let b = &t.box_;
    if !(b.mass.is_finite() && b.mass > 0.0) {
        return err("box.mass", format!("must be > 0 kg, got {}", b.mass));
    }
    if !b.size.iter().all(|v| v.is_finite() && *v > 0.0) {
        return err(
            "box.size",
            format!("every edge must be > 0 m, got {:?}", b.size),
        );
    }
    if !finite(&b.com_offset) {
        return err("box.com_offset", "must be finite".into());
    }
    if !(b.side_tilt_deg.is_finite() && b.side_tilt_deg.abs() < 45.0) {
        return err(
            "box.side_tilt_deg",
            format!("must be within ±45°, got {}", b.side_tilt_deg),
        );
    }
    if !(b.mu.is_finite() && b.mu > 0.0) {
        return err("box.mu", format!("must be > 0, got {}", b.mu));
    }
    match (&t.grasp.box_pose, &t.grasp.joints) {
        (Some(_), Some(_)) => {
            return err("grasp", "give either box_pose or joints, not both".into());
        }
        (None, None) => return err("grasp", "give box_pose or joints".into()),
        (Some(p), None) if !finite(&p.position) || !finite(&p.rpy_deg) => {
            return err("grasp.box_pose", "must be finite".into());
        }
        _ => {}
    }
    match (&t.motion.goal, &t.motion.goal_joints) {
        (Some(_), Some(_)) => {
            return err("motion", "give either goal or goal_joints, not both".into());
        }
        (None, None) => return err("motion", "give goal or goal_joints".into()),
        _ => {}
    }
    for (i, v) in t.motion.via.iter().enumerate() {
        if !finite(&v.translation) {
            return err(&format!("motion.via[{i}]"), "must be finite".into());
        }
    }
    if t.motion.goal_joints.is_some() && !t.motion.via.is_empty() {
        return err(
            "motion.via",
            "via points need a box-pose goal (motion.goal)".into(),
        );
    }
    if t.nodes < 2 {
        return err(
            "nodes",
            format!("need at least 2 nodes (start and goal), got {}", t.nodes),
        );
    }
    if t.nodes > 1000 {
        return err("nodes", format!("at most 1000, got {}", t.nodes));
    }
    for (name, w) in [("weights.q", &t.weights.q), ("weights.u", &t.weights.u)] {
        let ok = match w {
            Weight::All(v) => v.is_finite() && *v >= 0.0,
            Weight::PerJoint(v) => v.iter().all(|x| x.is_finite() && *x >= 0.0),
        };
        if !ok {
            return err(name, "weights must be finite and >= 0".into());
        }
    }
    let c = &t.constraints;
    if !(c.max_tilt_deg > 0.0 && c.max_tilt_deg < 90.0) {
        return err(
            "constraints.max_tilt_deg",
            format!("must be in (0, 90), got {}", c.max_tilt_deg),
        );
    }
    if !(c.tilt_weight.is_finite() && c.tilt_weight >= 0.0) {
        return err("constraints.tilt_weight", "must be >= 0".into());
    }
    if !(c.collision_margin.is_finite() && c.collision_margin >= 0.0) {
        return err(
            "constraints.collision_margin",
            format!("must be >= 0 m, got {}", c.collision_margin),
        );
    }
    let f = &t.force;
    if f.steps == 0 {
        return err("force.steps", "must be >= 1".into());
    }
    if !(f.initial.is_finite() && f.initial > 0.0) {
        return err("force.initial", format!("must be > 0 N, got {}", f.initial));
    }
    if !(f.safety_factor.is_finite() && f.safety_factor >= 1.0) {
        return err(
            "force.safety_factor",
            format!("must be >= 1, got {}", f.safety_factor),
        );
    }
    if !(f.mu_margin.is_finite() && (0.0..1.0).contains(&f.mu_margin)) {
        return err(
            "force.mu_margin",
            format!("must be in [0, 1), got {}", f.mu_margin),
        );
    }
    let tm = &t.timing;
    if !(tm.speed_fraction > 0.0 && tm.speed_fraction <= 1.0) {
        return err(
            "timing.speed_fraction",
            format!("must be in (0, 1], got {}", tm.speed_fraction),
        );
    }
    if !(tm.min_segment_time.is_finite() && tm.min_segment_time > 0.0) {
        return err("timing.min_segment_time", "must be > 0 s".into());
    }
    t.solver.validate().map_err(|m| ("solver".to_string(), m))?;
    Ok(())
}
