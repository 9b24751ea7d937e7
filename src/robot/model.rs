//! [`Robot`]: a loaded configuration + URDF, ready for kinematic and
//! collision queries.

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Matrix6xX, Point3, Vector3};

use super::collision::{CollisionModel, PairDistance};
use super::config::{ArmConfig, RobotConfig, ShapeConfig};
use super::kinematics::{Frames, Kinematics, Tree};
use super::shape::Shape;
use super::{Error, urdf};
use crate::pad::PadGeometry;

pub use crate::pad::Side;

/// One arm of the loaded robot.
#[derive(Debug, Clone)]
pub struct Arm {
    pub side: Side,
    /// Joint names, base outwards.
    pub joints: Vec<String>,
    /// Range of this arm's coordinates in q.
    pub q_range: std::ops::Range<usize>,
    /// Link carrying the pad frame.
    pub pad_link: usize,
    /// Pad frame in `pad_link`'s frame.
    pub pad_offset: Isometry3<f64>,
}

/// Reusable buffers for queries at one configuration (no allocation per query).
#[derive(Debug, Clone)]
pub struct Workspace {
    pub frames: Frames,
    q: Vec<f64>,
}

impl Workspace {
    /// The configuration last passed to [`Robot::fk`].
    pub fn q(&self) -> &[f64] {
        &self.q
    }
}

/// A robot model: kinematic tree, the two arms with their pads, joint limits
/// and the collision model.
#[derive(Debug)]
pub struct Robot {
    /// The configuration file this was loaded from.
    pub config_path: PathBuf,
    /// The URDF file it names.
    pub urdf_path: PathBuf,
    pub config: RobotConfig,
    pub tree: Tree,
    pub kin: Kinematics,
    pub arms: [Arm; 2],
    pub pad: PadGeometry,
    pub collision: CollisionModel,
    /// Lower and upper joint limits (rad), maximum speeds (rad/s), in q order.
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
    pub velocity: Vec<f64>,
    /// Effort limits from the URDF (N·m), in q order.
    pub effort: Vec<f64>,
    /// The rest posture from the configuration (rad).
    pub home: Vec<f64>,
    /// One line per link whose URDF mesh collision was replaced or skipped.
    pub notes: Vec<String>,
    /// SHA-256 (hex) of the configuration and URDF file contents.
    pub config_digest: String,
    pub urdf_digest: String,
}

fn read(path: &Path, max_bytes: u64) -> Result<String, Error> {
    crate::io::read_text(path, max_bytes).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })
}

impl Robot {
    /// Load a robot configuration YAML and the URDF it names.
    pub fn load(config_path: &Path) -> Result<Self, Error> {
        let text = read(config_path, crate::io::MAX_YAML_BYTES)?;
        let config = RobotConfig::parse(&text, config_path)?;
        let dir = config_path.parent().unwrap_or(Path::new("."));
        let urdf_path = dir.join(&config.urdf);
        let urdf_text = read(&urdf_path, super::urdf_check::MAX_BYTES as u64)?;
        let tree = urdf::parse(&urdf_text, &urdf_path)?;
        let mut robot = Self::build(config, tree, config_path)?;
        robot.urdf_path = urdf_path;
        robot.config_digest = crate::digest::sha256_hex(text.as_bytes());
        robot.urdf_digest = crate::digest::sha256_hex(urdf_text.as_bytes());
        Ok(robot)
    }

    /// Assemble from a parsed configuration and tree (`path` for messages).
    pub fn build(config: RobotConfig, mut tree: Tree, path: &Path) -> Result<Self, Error> {
        let p = || path.to_path_buf();
        config.pad.validate().map_err(|m| Error::Invalid {
            path: p(),
            field: "pad".into(),
            message: m.to_string(),
        })?;
        config.grip.validate().map_err(|m| Error::Invalid {
            path: p(),
            field: "grip".into(),
            message: m.to_string(),
        })?;
        let base = tree.link(&config.base_link).ok_or_else(|| Error::Unknown {
            path: p(),
            what: "link",
            name: config.base_link.clone(),
            field: "base_link".into(),
        })?;

        let (dof_joints, arms) = check_arms(&config, &tree, base, path)?;
        let mut notes = apply_shape_overrides(&config, &mut tree, path)?;
        let pairs = check_pairs(&config, &tree, base, path)?;
        notes.extend(skipped_meshes(&config, &tree));
        let mut targets: Vec<usize> = arms.iter().map(|a| a.pad_link).collect();
        targets.extend(pairs.iter().flat_map(|&(a, b)| [a, b]));
        for &j in &dof_joints {
            targets.push(tree.joints[j].child);
        }
        let kin = Kinematics::new(&tree, base, dof_joints.clone(), &targets);
        let collision = CollisionModel::new(&tree, &pairs);

        let lower: Vec<f64> = dof_joints
            .iter()
            .map(|&j| tree.joints[j].limits.lower)
            .collect();
        let upper: Vec<f64> = dof_joints
            .iter()
            .map(|&j| tree.joints[j].limits.upper)
            .collect();
        let velocity = dof_joints
            .iter()
            .map(|&j| tree.joints[j].limits.velocity)
            .collect();
        let effort = dof_joints
            .iter()
            .map(|&j| tree.joints[j].limits.effort)
            .collect();
        let home = home_of(&config, &tree, &dof_joints, (&lower, &upper), path)?;
        let arms: [Arm; 2] = arms.try_into().expect("two arms");
        Ok(Self {
            config_path: path.to_path_buf(),
            urdf_path: PathBuf::new(),
            pad: config.pad.clone(),
            config,
            tree,
            kin,
            arms,
            collision,
            lower,
            upper,
            velocity,
            effort,
            home,
            notes,
            config_digest: String::new(),
            urdf_digest: String::new(),
        })
    }

    /// Number of configuration coordinates (both arms).
    pub fn dof(&self) -> usize {
        self.kin.dof()
    }

    /// Joint names in q order.
    pub fn joint_names(&self) -> Vec<&str> {
        self.kin
            .dof_joints
            .iter()
            .map(|&j| self.tree.joints[j].name.as_str())
            .collect()
    }

    /// The arm on `side`.
    pub fn arm(&self, side: Side) -> &Arm {
        &self.arms[side.index()]
    }

    /// Fresh query buffers.
    pub fn workspace(&self) -> Workspace {
        Workspace {
            frames: self.kin.frames(&self.tree),
            q: vec![0.0; self.dof()],
        }
    }

    /// Forward kinematics at `q` into `ws`.
    pub fn fk(&self, q: &[f64], ws: &mut Workspace) -> Result<(), Error> {
        if q.len() != self.dof() {
            return Err(Error::Dof {
                expected: self.dof(),
                got: q.len(),
            });
        }
        self.kin.fk(&self.tree, q, &mut ws.frames);
        ws.q.copy_from_slice(q);
        Ok(())
    }

    /// Pose of a link in the base frame (after [`Robot::fk`]); `None` for a
    /// link the model does not evaluate.
    pub fn link_pose(&self, ws: &Workspace, link: usize) -> Option<Isometry3<f64>> {
        self.kin.is_evaluated(link).then(|| ws.frames.poses[link])
    }

    /// Pad frame pose in the base frame (after [`Robot::fk`]).
    pub fn pad_pose(&self, ws: &Workspace, side: Side) -> Isometry3<f64> {
        let arm = self.arm(side);
        ws.frames.poses[arm.pad_link] * arm.pad_offset
    }

    /// Geometric Jacobian (6 × dof) of the pad frame origin (after
    /// [`Robot::fk`]). `out` must be 6 × dof.
    pub fn pad_jacobian(&self, ws: &Workspace, side: Side, out: &mut Matrix6xX<f64>) {
        let arm = self.arm(side);
        let p = self.pad_pose(ws, side).translation.vector;
        self.kin
            .jacobian(&self.tree, &ws.frames, arm.pad_link, &p, out);
    }

    /// Geometric Jacobian (6 × dof) of a point fixed to `link`, given in the
    /// base frame (after [`Robot::fk`]).
    pub fn point_jacobian(
        &self,
        ws: &Workspace,
        link: usize,
        point: &Vector3<f64>,
        out: &mut Matrix6xX<f64>,
    ) {
        self.kin.jacobian(&self.tree, &ws.frames, link, point, out);
    }

    /// A 6 × dof matrix for Jacobians.
    pub fn jacobian_buffer(&self) -> Matrix6xX<f64> {
        Matrix6xX::zeros(self.dof())
    }

    /// Signed distances of every checked pair (after [`Robot::fk`]).
    pub fn distances(&self, ws: &Workspace, out: &mut Vec<PairDistance>) {
        out.clear();
        for i in 0..self.collision.pairs().len() {
            out.push(self.collision.distance(&ws.frames, i));
        }
    }

    /// Gradient of a pair's signed distance with respect to q (length dof).
    pub fn distance_gradient(&self, ws: &Workspace, d: &PairDistance, grad: &mut [f64]) {
        self.collision
            .gradient(&self.tree, &self.kin, &ws.frames, d, grad);
    }

    /// The closest checked pair (after [`Robot::fk`]), if any pair is checked.
    pub fn closest_pair(&self, ws: &Workspace) -> Option<PairDistance> {
        (0..self.collision.pairs().len())
            .map(|i| self.collision.distance(&ws.frames, i))
            .min_by(|a, b| a.distance.total_cmp(&b.distance))
    }

    /// Name of a link.
    pub fn link_name(&self, link: usize) -> &str {
        &self.tree.links[link].name
    }

    /// Index of the q coordinate of a joint by name.
    pub fn q_index(&self, joint: &str) -> Option<usize> {
        self.tree.joint(joint).and_then(|j| self.kin.q_index(j))
    }

    /// Whether q is within the joint limits (inclusive, with tolerance `tol`).
    pub fn within_limits(&self, q: &[f64], tol: f64) -> bool {
        q.iter()
            .zip(self.lower.iter().zip(&self.upper))
            .all(|(&v, (&lo, &hi))| v >= lo - tol && v <= hi + tol)
    }
}

/// Both arms: joints exist, are movable and lie on the base→pad path in
/// order, and no joint is in both. Returns the DOF joints (left then
/// right) and the arms.
fn check_arms(
    config: &RobotConfig,
    tree: &Tree,
    base: usize,
    path: &Path,
) -> Result<(Vec<usize>, Vec<Arm>), Error> {
    let p = || path.to_path_buf();
    let mut dof_joints = Vec::new();
    let mut arms = Vec::new();
    for (side, arm) in [
        (Side::Left, &config.arms.left),
        (Side::Right, &config.arms.right),
    ] {
        let start = dof_joints.len();
        let (pad_link, joints) = check_arm(tree, base, side, arm, &config.base_link, path)?;
        for j in joints {
            if dof_joints.contains(&j) {
                return Err(Error::Duplicate {
                    path: p(),
                    what: "arm joint",
                    name: tree.joints[j].name.clone(),
                });
            }
            dof_joints.push(j);
        }
        arms.push(Arm {
            side,
            joints: arm.joints.clone(),
            q_range: start..dof_joints.len(),
            pad_link,
            pad_offset: urdf::pose(arm.pad.xyz, arm.pad.rpy),
        });
    }

    Ok((dof_joints, arms))
}

/// Shape overrides replace the URDF collision of a link; a replaced mesh is
/// noted.
fn apply_shape_overrides(
    config: &RobotConfig,
    tree: &mut Tree,
    path: &Path,
) -> Result<Vec<String>, Error> {
    let p = || path.to_path_buf();
    let mut notes = Vec::new();
    for (link_name, shapes) in &config.collision.shapes {
        let l = tree.link(link_name).ok_or_else(|| Error::Unknown {
            path: p(),
            what: "link",
            name: link_name.clone(),
            field: format!("collision.shapes.{link_name}"),
        })?;
        let converted = shapes
            .iter()
            .enumerate()
            .map(|(i, s)| {
                convert_shape(s).map_err(|m| Error::Invalid {
                    path: p(),
                    field: format!("collision.shapes.{link_name}[{i}]"),
                    message: m,
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let old = std::mem::replace(&mut tree.links[l].shapes, converted);
        if let Some(Shape::Mesh { filename }) = old.iter().find(|s| matches!(s, Shape::Mesh { .. }))
        {
            notes.push(format!(
                "link {link_name}: mesh {filename} replaced by {} override shape(s)",
                shapes.len()
            ));
        }
    }

    Ok(notes)
}

/// The checked collision pairs: links below the base, neither the same nor
/// adjacent, each with a primitive shape.
fn check_pairs(
    config: &RobotConfig,
    tree: &Tree,
    base: usize,
    path: &Path,
) -> Result<Vec<(usize, usize)>, Error> {
    let p = || path.to_path_buf();
    let mut pairs = Vec::new();
    for (i, [a, b]) in config.collision.pairs.iter().enumerate() {
        let field = format!("collision.pairs[{i}]");
        let mut idx = [0usize; 2];
        for (k, name) in [a, b].into_iter().enumerate() {
            let l = tree.link(name).ok_or_else(|| Error::Unknown {
                path: p(),
                what: "link",
                name: name.clone(),
                field: field.clone(),
            })?;
            if tree.path(base, l).is_none() {
                return Err(Error::Invalid {
                    path: p(),
                    field: field.clone(),
                    message: format!(
                        "link `{name}` is not below the base link `{}`",
                        config.base_link
                    ),
                });
            }
            idx[k] = l;
        }
        if idx[0] == idx[1] || tree.adjacent(idx[0], idx[1]) {
            return Err(Error::Invalid {
                path: p(),
                field,
                message: format!(
                    "`{a}` and `{b}` are the same or adjacent links (they always touch): remove the pair"
                ),
            });
        }
        for (&l, name) in idx.iter().zip([a, b]) {
            let shapes = &tree.links[l].shapes;
            if !shapes.iter().any(|s| !matches!(s, Shape::Mesh { .. })) {
                return Err(match shapes.first() {
                    Some(Shape::Mesh { filename }) => Error::MeshWithoutOverride {
                        path: p(),
                        link: name.clone(),
                        mesh: filename.clone(),
                    },
                    _ => Error::NoShape {
                        path: p(),
                        link: name.clone(),
                        field: field.clone(),
                    },
                });
            }
        }
        pairs.push((idx[0], idx[1]));
    }
    Ok(pairs)
}

/// Notes for the meshes neither replaced nor used (they are skipped).
fn skipped_meshes(config: &RobotConfig, tree: &Tree) -> Vec<String> {
    let mut notes = Vec::new();
    for l in &tree.links {
        if let Some(Shape::Mesh { filename }) =
            l.shapes.iter().find(|s| matches!(s, Shape::Mesh { .. }))
            && !config.collision.shapes.contains_key(&l.name)
        {
            notes.push(format!(
                "link {}: mesh {filename} skipped (not loaded; the link is in no checked pair)",
                l.name
            ));
        }
    }

    notes
}

/// The home configuration: 0 clamped into the limits, then the
/// configuration's `home` values (finite, within the limits).
fn home_of(
    config: &RobotConfig,
    tree: &Tree,
    dof_joints: &[usize],
    (lower, upper): (&[f64], &[f64]),
    path: &Path,
) -> Result<Vec<f64>, Error> {
    let p = || path.to_path_buf();
    let mut home: Vec<f64> = lower
        .iter()
        .zip(upper)
        .map(|(&lo, &hi)| 0.0f64.clamp(lo, hi))
        .collect();
    for (name, &v) in &config.home {
        let i = dof_joints
            .iter()
            .position(|&j| tree.joints[j].name == *name)
            .ok_or_else(|| Error::Unknown {
                path: p(),
                what: "arm joint",
                name: name.clone(),
                field: "home".into(),
            })?;
        let (lo, hi) = (lower[i], upper[i]);
        if !(v.is_finite() && v >= lo && v <= hi) {
            return Err(Error::Invalid {
                path: p(),
                field: format!("home.{name}"),
                message: format!("must be a finite angle within [{lo}, {hi}] rad, got {v}"),
            });
        }
        home[i] = v;
    }
    Ok(home)
}

fn check_arm(
    tree: &Tree,
    base: usize,
    side: Side,
    arm: &ArmConfig,
    base_name: &str,
    path: &Path,
) -> Result<(usize, Vec<usize>), Error> {
    let p = || path.to_path_buf();
    let chain = format!("arms.{}", side.name());
    let pad_link = tree.link(&arm.pad.link).ok_or_else(|| Error::Unknown {
        path: p(),
        what: "link",
        name: arm.pad.link.clone(),
        field: format!("{chain}.pad.link"),
    })?;
    let links = tree.path(base, pad_link).ok_or_else(|| Error::Chain {
        path: p(),
        chain: chain.clone(),
        base: base_name.to_string(),
        tip: arm.pad.link.clone(),
        message: format!("`{}` is not below `{base_name}`", arm.pad.link),
    })?;
    // Joints along the path, base outwards.
    let path_joints: Vec<usize> = links[1..]
        .iter()
        .map(|&l| tree.links[l].parent_joint.unwrap())
        .collect();
    if arm.joints.is_empty() {
        return Err(Error::Invalid {
            path: p(),
            field: format!("{chain}.joints"),
            message: "an arm needs at least one joint".into(),
        });
    }
    let mut joints = Vec::new();
    let mut last_pos = None;
    for (i, name) in arm.joints.iter().enumerate() {
        let j = tree.joint(name).ok_or_else(|| Error::Unknown {
            path: p(),
            what: "joint",
            name: name.clone(),
            field: format!("{chain}.joints[{i}]"),
        })?;
        if !tree.joints[j].kind.is_movable() {
            return Err(Error::BadJoint {
                path: p(),
                joint: name.clone(),
                message: format!("is fixed and cannot be an arm coordinate ({chain}.joints[{i}])"),
            });
        }
        let pos = path_joints
            .iter()
            .position(|&x| x == j)
            .ok_or_else(|| Error::Chain {
                path: p(),
                chain: chain.clone(),
                base: base_name.to_string(),
                tip: arm.pad.link.clone(),
                message: format!("joint `{name}` is not on the path from the base to the pad"),
            })?;
        if last_pos.is_some_and(|lp| pos <= lp) {
            return Err(Error::Chain {
                path: p(),
                chain: chain.clone(),
                base: base_name.to_string(),
                tip: arm.pad.link.clone(),
                message: format!(
                    "joint `{name}` is listed out of order (list joints base outwards)"
                ),
            });
        }
        last_pos = Some(pos);
        joints.push(j);
    }
    Ok((pad_link, joints))
}

fn convert_shape(s: &ShapeConfig) -> Result<Shape, String> {
    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
    let positive = |name: &str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(format!("{name} must be > 0 m, got {v}"))
        }
    };
    match s {
        ShapeConfig::Capsule { a, b, radius } => {
            positive("radius", *radius)?;
            if !finite(a) || !finite(b) {
                return Err("capsule end points must be finite".into());
            }
            Ok(Shape::Capsule {
                a: Point3::from(*a),
                b: Point3::from(*b),
                radius: *radius,
            })
        }
        ShapeConfig::Sphere { center, radius } => {
            positive("radius", *radius)?;
            if !finite(center) {
                return Err("sphere center must be finite".into());
            }
            Ok(Shape::Capsule {
                a: Point3::from(*center),
                b: Point3::from(*center),
                radius: *radius,
            })
        }
        ShapeConfig::Box { size, xyz, rpy } => {
            for &v in size {
                positive("size", v)?;
            }
            if !finite(xyz) || !finite(rpy) {
                return Err("box pose must be finite".into());
            }
            Ok(Shape::Cuboid {
                pose: urdf::pose(*xyz, *rpy),
                half_extents: Vector3::from(*size) * 0.5,
            })
        }
        ShapeConfig::Cylinder {
            radius,
            length,
            xyz,
            rpy,
        } => {
            positive("radius", *radius)?;
            positive("length", *length)?;
            if !finite(xyz) || !finite(rpy) {
                return Err("cylinder pose must be finite".into());
            }
            Ok(Shape::Cylinder {
                pose: urdf::pose(*xyz, *rpy),
                radius: *radius,
                half_length: length * 0.5,
            })
        }
    }
}
