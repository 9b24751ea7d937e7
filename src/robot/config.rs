//! The robot configuration file (`robots/nao.yaml`): which URDF, which
//! base, the two arm chains by joint name, the pad frames and geometry,
//! the collision pairs to check and shape overrides. Format documented in
//! `docs/robot-config.md`. Unknown fields are rejected.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::Error;
use crate::check::{Invalid, ensure, invalid};
use crate::pad::PadGeometry;

/// Top level of a robot configuration file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// URDF file, relative to this file's directory.
    pub urdf: String,
    /// The link fixed to the world (NAO: `torso`).
    pub base_link: String,
    /// The two arms.
    pub arms: Arms,
    /// Pad geometry (defaults: see `PadGeometry::default`).
    #[serde(default)]
    pub pad: PadGeometry,
    /// Named joint angles (rad) of a rest posture; joints not named are at
    /// zero clamped into their limits.
    #[serde(default)]
    pub home: BTreeMap<String, f64>,
    /// Self-collision checking.
    #[serde(default)]
    pub collision: CollisionConfig,
    /// What the pads can safely squeeze.
    #[serde(default)]
    pub grip: GripLimits,
}

/// The pads' force capability: the planner refuses a plan whose force
/// references exceed [`GripLimits::REFERENCE_FRACTION`] of the ceiling, and
/// the executor opens the pads above the ceiling.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GripLimits {
    /// Per-pad normal-force ceiling, N (default 15: the NAO pads' load cells
    /// are rated to ~20 N each pad; 15 N keeps a margin).
    pub force_ceiling: f64,
}

impl GripLimits {
    /// Largest force reference a plan may carry, as a fraction of the
    /// ceiling: the force loop's overshoot needs the margin.
    pub const REFERENCE_FRACTION: f64 = 0.8;
    /// Ceilings accepted in a configuration, N.
    pub const CEILING_RANGE: (f64, f64) = (1.0, 200.0);

    /// The largest force reference a plan may carry, N.
    pub fn max_reference(&self) -> f64 {
        Self::REFERENCE_FRACTION * self.force_ceiling
    }

    /// Check the values; the error names the field.
    pub fn validate(&self) -> Result<(), Invalid> {
        let (lo, hi) = Self::CEILING_RANGE;
        ensure(
            self.force_ceiling.is_finite() && (lo..=hi).contains(&self.force_ceiling),
            || {
                invalid(
                    "grip.force_ceiling",
                    format!("must be in [{lo}, {hi}] N"),
                    self.force_ceiling,
                )
                .sentence()
            },
        )
    }
}

impl Default for GripLimits {
    fn default() -> Self {
        Self {
            force_ceiling: 15.0,
        }
    }
}

/// The left and right arm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Arms {
    pub left: ArmConfig,
    pub right: ArmConfig,
}

/// One arm: its joints from the base outwards, and its pad frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmConfig {
    /// Joint names from the base to the hand (these are the configuration).
    pub joints: Vec<String>,
    /// The pad frame: a link, optionally with a fixed offset.
    pub pad: FrameConfig,
}

/// A frame fixed to a link: `link` pose × (xyz, rpy).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameConfig {
    pub link: String,
    /// Offset in the link frame, m (default 0).
    #[serde(default)]
    pub xyz: [f64; 3],
    /// Rotation roll-pitch-yaw, rad, URDF convention (default 0).
    #[serde(default)]
    pub rpy: [f64; 3],
}

/// Which link pairs to check and collision shapes that replace the URDF's.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CollisionConfig {
    /// Link pairs to check (adjacent links are rejected: they always touch).
    #[serde(default)]
    pub pairs: Vec<[String; 2]>,
    /// Per-link shapes replacing the URDF collision geometry (needed for
    /// links whose URDF collision is a mesh).
    #[serde(default)]
    pub shapes: BTreeMap<String, Vec<ShapeConfig>>,
}

/// A primitive collision shape in a link frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase", deny_unknown_fields)]
pub enum ShapeConfig {
    /// Segment a–b swept by a sphere of `radius` (m).
    Capsule {
        a: [f64; 3],
        b: [f64; 3],
        radius: f64,
    },
    /// Sphere of `radius` (m) at `center`.
    Sphere { center: [f64; 3], radius: f64 },
    /// Box with full edge lengths `size` (m), centred at `xyz`, rotated by `rpy`.
    Box {
        size: [f64; 3],
        #[serde(default)]
        xyz: [f64; 3],
        #[serde(default)]
        rpy: [f64; 3],
    },
    /// Cylinder of `radius` and full `length` (m) along the z axis of (xyz, rpy).
    Cylinder {
        radius: f64,
        length: f64,
        #[serde(default)]
        xyz: [f64; 3],
        #[serde(default)]
        rpy: [f64; 3],
    },
}

impl RobotConfig {
    /// Read and parse a configuration file. YAML errors name the file, line
    /// and column.
    pub fn load(path: &Path) -> Result<Self, Error> {
        let text =
            crate::io::read_text(path, crate::io::MAX_YAML_BYTES).map_err(|source| Error::Io {
                path: path.to_path_buf(),
                source,
            })?;
        Self::parse(&text, path)
    }

    /// Parse configuration text; `path` is used in messages only.
    pub fn parse(text: &str, path: &Path) -> Result<Self, Error> {
        crate::yaml::from_file_text(text, path).map_err(|message| Error::Yaml {
            path: path.to_path_buf(),
            message,
        })
    }
}
