//! The plan file (`plans/NAME.plan.json`, format `padgrip.plan/1`).
//!
//! Byte-identical for identical inputs: no timestamps or timings; floats are
//! written by serde_json's shortest round-trip formatting. The optional
//! `run` section (wall-clock statistics, only with `padgrip plan
//! --timings`) is ignored by `padgrip diff`. The last field, `body_sha256`,
//! seals the rest: [`Plan::load`] refuses a file whose body no longer
//! matches it (`padgrip seal` re-seals a deliberate edit). Documented in
//! docs/plan-format.md.

use serde::{Deserialize, Serialize};

/// Current format identifier.
pub const FORMAT: &str = "padgrip.plan/1";

/// Quaternion {x, y, z, w}.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Quat {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

/// A pose: position (m) and orientation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pose {
    pub position: [f64; 3],
    pub quaternion: Quat,
}

impl Pose {
    pub fn from_isometry(p: &nalgebra::Isometry3<f64>) -> Self {
        let t = p.translation.vector;
        let q = p.rotation;
        Self {
            position: [t.x, t.y, t.z],
            quaternion: Quat {
                x: q.i,
                y: q.j,
                z: q.k,
                w: q.w,
            },
        }
    }

    pub fn to_isometry(&self) -> nalgebra::Isometry3<f64> {
        let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            self.quaternion.w,
            self.quaternion.x,
            self.quaternion.y,
            self.quaternion.z,
        ));
        nalgebra::Isometry3::from_parts(
            nalgebra::Translation3::new(self.position[0], self.position[1], self.position[2]),
            q,
        )
    }
}

/// A file the plan was made from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Input {
    /// As named (task: file name; robot and URDF: as written in the task
    /// and robot files).
    pub path: String,
    pub sha256: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Inputs {
    pub task: Input,
    pub robot: Input,
    pub urdf: Input,
}

/// The box, as planned.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxInfo {
    pub mass: f64,
    pub size: [f64; 3],
    pub com_offset: [f64; 3],
    pub side_tilt_deg: f64,
    pub mu: f64,
}

/// One node of the trajectory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Node {
    /// Time the node is due, s from the start.
    pub t: f64,
    /// Joint angles, rad, in the order of `joints`.
    pub q: Vec<f64>,
    pub left_pad: Pose,
    pub right_pad: Pose,
    /// Box pose (centre between the pads, rotating with the left pad).
    #[serde(rename = "box")]
    pub box_: Pose,
}

/// One segment (node k to k+1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Segment {
    pub from: usize,
    pub to: usize,
    /// Squeeze-force reference for the whole segment, N (the plan's method,
    /// with the safety factor and μ margin, never below the initial reference).
    pub force_reference: f64,
    /// Largest requirement over the segment by the exact limit surface, N.
    pub force_exact: f64,
    /// Largest requirement by the paper's control line, N.
    pub force_paper: f64,
    /// Largest grasp-constraint violation between the nodes (straight-line
    /// interpolation), m or rad as the family's unit.
    pub grasp_violation: f64,
    /// Family of that violation.
    pub grasp_violation_family: String,
    /// Smallest signed distance of the checked pairs over the segment, m
    /// (null when the task disables collision checking).
    pub min_distance: Option<f64>,
    /// The right pad's rotation about its normal relative to the left pad,
    /// since the grasp: the larger magnitude of the segment's two nodes,
    /// deg (docs/planner.md#relative-pad-twist). Absent in plan files
    /// written before the planner reported it (they still load and keep
    /// their seal).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pad_twist_deg: Option<f64>,
}

/// Violation of one constraint family: the largest over all nodes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FamilyViolation {
    pub family: String,
    pub unit: String,
    pub max: f64,
    /// Node (1-based) where it occurs.
    pub node: usize,
}

/// Solver report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolverReport {
    /// How the SQP ended (`converged`: a plan is only written then).
    pub status: super::sqp::Status,
    /// QP solves, summed over the legs.
    pub iterations: usize,
    /// Objective of the whole trajectory (the paper's cost, plus the rest
    /// and tilt terms when the task enables them), summed over the legs.
    pub cost: f64,
    /// Largest single constraint violation at any node.
    pub max_violation: f64,
    pub violations: Vec<FamilyViolation>,
}

/// Wall-clock statistics (optional; ignored by `diff`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Run {
    pub seconds: f64,
    pub padgrip_version: String,
    /// The planner's stages in order, with their wall-clock times.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub stages: Vec<StageTime>,
}

/// Wall-clock time of one planner stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageTime {
    pub stage: String,
    pub seconds: f64,
    /// QP solves in the stage (the SQP stages).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub qps: Option<usize>,
}

/// A plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Plan {
    pub format: String,
    pub inputs: Inputs,
    pub robot: String,
    pub joints: Vec<String>,
    pub mode: crate::task::Mode,
    pub force_method: crate::task::ForceMethod,
    #[serde(rename = "box")]
    pub box_: BoxInfo,
    /// Initial (squeeze) force reference, N.
    pub initial_force: f64,
    pub nodes: Vec<Node>,
    pub segments: Vec<Segment>,
    pub solver: SolverReport,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run: Option<Run>,
    /// SHA-256 of the plan's canonical JSON without this field (written by
    /// [`Plan::to_json`], checked by [`Plan::load`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub body_sha256: Option<String>,
}

/// Errors reading a plan file.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("cannot read {path}: {source}")]
    Io {
        path: std::path::PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: not a plan file: {message}")]
    Parse {
        path: std::path::PathBuf,
        message: String,
    },
    #[error("{path}: unknown plan format `{found}` (this padgrip reads `{FORMAT}`)")]
    Version {
        path: std::path::PathBuf,
        found: String,
    },
    #[error("{path}: {message}")]
    Invalid {
        path: std::path::PathBuf,
        message: String,
    },
    #[error(
        "{path}: plan file modified or corrupt: its body no longer matches body_sha256 (re-plan it with `padgrip plan`, or, if the edit is deliberate, re-seal it with `padgrip seal {path}`)"
    )]
    Modified { path: std::path::PathBuf },
    #[error(
        "{path}: plan file has no body_sha256 seal (written by hand or by an older padgrip): check it, then seal it with `padgrip seal {path}`"
    )]
    Unsealed { path: std::path::PathBuf },
}

/// What [`Plan::read`] checks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Seal {
    /// The body must match `body_sha256` (every command that uses a plan).
    Verify,
    /// Read without checking the seal (`padgrip seal` only).
    Ignore,
}

impl Plan {
    /// Pretty JSON with a trailing newline (the file's exact bytes), sealed:
    /// the last field is the SHA-256 of the same JSON without it.
    ///
    /// The body is serialised once: `body_sha256` is the object's last
    /// field, so the sealed text is the body's with that member inserted
    /// before the closing brace, exactly as serde_json's pretty printer
    /// writes it (a test compares the two).
    pub fn to_json(&self) -> String {
        let mut s = self.body_json();
        let digest = crate::digest::sha256_hex(s.as_bytes());
        let close = s.rfind("\n}").expect("a JSON object ends with a brace");
        s.truncate(close);
        s.push_str(",\n  \"body_sha256\": \"");
        s.push_str(&digest);
        s.push_str("\"\n}\n");
        s
    }

    /// The plan's canonical JSON without its seal.
    fn body_json(&self) -> String {
        // A node is ~1.25 kB of pretty JSON, a segment ~0.35 kB, the rest
        // ~2 kB: one allocation of about the right size instead of a dozen
        // doublings, each copying what was written.
        let estimate = 4096 + 1300 * self.nodes.len() + 400 * self.segments.len();
        let mut out = Vec::with_capacity(estimate);
        if self.body_sha256.is_none() {
            serde_json::to_writer_pretty(&mut out, self).expect("plans serialise");
        } else {
            let mut body = self.clone();
            body.body_sha256 = None;
            serde_json::to_writer_pretty(&mut out, &body).expect("plans serialise");
        }
        String::from_utf8(out).expect("serde_json writes UTF-8")
    }

    /// SHA-256 (hex) of the canonical JSON of the plan without its seal.
    pub fn body_digest(&self) -> String {
        crate::digest::sha256_hex(self.body_json().as_bytes())
    }

    /// Read a plan, checking the format version, its seal and the node
    /// dimensions.
    pub fn load(path: &std::path::Path) -> Result<Self, Error> {
        Self::read(path, Seal::Verify)
    }

    /// Largest plan file read, bytes (a 1000-node, 32-leg plan is ~40 MB).
    pub const MAX_BYTES: u64 = 64 << 20;

    /// Read a plan; `seal` says whether `body_sha256` must match.
    pub fn read(path: &std::path::Path, seal: Seal) -> Result<Self, Error> {
        let io = |source| Error::Io {
            path: path.to_path_buf(),
            source,
        };
        let len = std::fs::metadata(path).map_err(io)?.len();
        if len > Self::MAX_BYTES {
            return Err(Error::Invalid {
                path: path.to_path_buf(),
                message: format!(
                    "file is {len} bytes, above the plan-file limit of {} bytes",
                    Self::MAX_BYTES
                ),
            });
        }
        let text = std::fs::read_to_string(path).map_err(io)?;
        let value: serde_json::Value = serde_json::from_str(&text).map_err(|e| Error::Parse {
            path: path.to_path_buf(),
            message: not_a_plan_hint(path, &text, e.to_string()),
        })?;
        let format = value.get("format").and_then(|f| f.as_str()).unwrap_or("");
        if format != FORMAT {
            return Err(Error::Version {
                path: path.to_path_buf(),
                found: format.to_string(),
            });
        }
        let plan: Plan = serde_json::from_value(value).map_err(|e| Error::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        for (k, n) in plan.nodes.iter().enumerate() {
            if n.q.len() != plan.joints.len() {
                return Err(Error::Invalid {
                    path: path.to_path_buf(),
                    message: format!(
                        "node {} has {} joint values, the plan has {} joints",
                        k + 1,
                        n.q.len(),
                        plan.joints.len()
                    ),
                });
            }
        }
        if plan.nodes.len() >= 2 && plan.segments.len() != plan.nodes.len() - 1 {
            return Err(Error::Invalid {
                path: path.to_path_buf(),
                message: format!(
                    "{} nodes but {} segments",
                    plan.nodes.len(),
                    plan.segments.len()
                ),
            });
        }
        // The seal last: a plan broken in its structure gets the specific
        // message above, an intact but edited one this.
        if seal == Seal::Verify {
            match &plan.body_sha256 {
                None => {
                    return Err(Error::Unsealed {
                        path: path.to_path_buf(),
                    });
                }
                Some(d) if *d != plan.body_digest() => {
                    return Err(Error::Modified {
                        path: path.to_path_buf(),
                    });
                }
                Some(_) => {}
            }
        }
        Ok(plan)
    }
}

/// The JSON parser's message, with what to do when the file is a task (or
/// other YAML) rather than a plan.
fn not_a_plan_hint(path: &std::path::Path, text: &str, message: String) -> String {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    let yaml = matches!(ext.as_deref(), Some("yaml" | "yml"))
        || text.lines().any(|l| l.starts_with("robot:"));
    if yaml {
        format!(
            "this looks like a task file (YAML); plan it first: `padgrip plan {}` writes the plan file to execute",
            path.display()
        )
    } else {
        message
    }
}
