//! The robot model: a URDF kinematic tree with the two arm chains and their
//! gripping pads, forward kinematics, geometric Jacobians, joint limits, and
//! self-collision distances with their gradients.
//!
//! * [`urdf`] is the only place that touches `urdf-rs` types.
//! * [`shape`] holds a link's collision primitives as plain data.
//! * [`collision`] is the only place that touches parry/glam types.
//! * [`config`] reads the robot configuration YAML (`robots/nao.yaml`).
//! * [`Robot`] ties them together: `Robot::load("robots/nao.yaml")`.
//!
//! Conventions: the base link (NAO torso) is the world frame, x forward,
//! y left, z up. A configuration `q` lists the left arm's joints then the
//! right arm's, in the order the configuration file gives them. Jacobians are
//! geometric: rows 0..3 the linear velocity of a point, rows 3..6 the angular
//! velocity, both in the world frame.

pub mod collision;
pub mod config;
pub mod kinematics;
mod model;
pub mod shape;
pub mod urdf;
pub mod urdf_check;

pub use collision::PairDistance;
pub use config::RobotConfig;
pub use kinematics::{ChainJoint, Frames, Joint, JointKind, Kinematics, Limits, Link, Tree};
pub use model::{Arm, Robot, Side, Workspace};
pub use shape::Shape;

use std::path::PathBuf;

/// Errors from loading or querying a robot model. Each names the file,
/// link, joint or field at fault.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("cannot read {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: malformed URDF: {message}")]
    Urdf { path: PathBuf, message: String },
    #[error("{path}: {message}")]
    Yaml { path: PathBuf, message: String },
    #[error("{path}: duplicate {what} name `{name}`")]
    Duplicate {
        path: PathBuf,
        what: &'static str,
        name: String,
    },
    #[error("{path}: joint `{joint}` refers to unknown link `{link}`")]
    JointLink {
        path: PathBuf,
        joint: String,
        link: String,
    },
    #[error("{path}: link `{link}` has two parent joints (`{first}` and `{second}`)")]
    TwoParents {
        path: PathBuf,
        link: String,
        first: String,
        second: String,
    },
    #[error("{path}: joint `{joint}`: {message}")]
    BadJoint {
        path: PathBuf,
        joint: String,
        message: String,
    },
    #[error("{path}: unknown {what} `{name}` (field {field})")]
    Unknown {
        path: PathBuf,
        what: &'static str,
        name: String,
        field: String,
    },
    #[error("{path}: chain `{chain}` does not connect base `{base}` to `{tip}`: {message}")]
    Chain {
        path: PathBuf,
        chain: String,
        base: String,
        tip: String,
        message: String,
    },
    #[error(
        "{path}: link `{link}` is in a collision pair but its URDF collision is a mesh ({mesh}) and the config gives no shape override (collision.shapes.{link})"
    )]
    MeshWithoutOverride {
        path: PathBuf,
        link: String,
        mesh: String,
    },
    #[error(
        "{path}: {field}: link `{link}` has no collision shape (add one under collision.shapes.{link})"
    )]
    NoShape {
        path: PathBuf,
        link: String,
        field: String,
    },
    #[error("{path}: {field}: {message}")]
    Invalid {
        path: PathBuf,
        field: String,
        message: String,
    },
    #[error("configuration has {got} values, the model has {expected} joints")]
    Dof { expected: usize, got: usize },
    #[error("collision query unsupported between `{a}` and `{b}`")]
    Unsupported { a: String, b: String },
}
