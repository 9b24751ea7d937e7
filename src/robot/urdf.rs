//! URDF → [`Tree`]: the only file that touches `urdf-rs` types.
//!
//! Supported: revolute, continuous, prismatic and fixed joints; collision
//! geometry box, cylinder, sphere, capsule (urdf-rs extension: axis z,
//! `length` = cylindrical part) and mesh (recorded by file name only: meshes
//! are never read, a configuration must replace them with primitives).

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Isometry3, Rotation3, Translation3, Unit, UnitQuaternion, Vector3};

use super::Error;
use super::kinematics::{Joint, JointKind, Limits, Link, Tree};
use super::shape::Shape;

/// Read and convert a URDF file.
pub fn load(path: &Path) -> Result<Tree, Error> {
    let io = |source| Error::Io {
        path: path.to_path_buf(),
        source,
    };
    // Refuse an oversized file before reading it into memory.
    let len = std::fs::metadata(path).map_err(io)?.len();
    if len > super::urdf_check::MAX_BYTES as u64 {
        return Err(Error::Urdf {
            path: path.to_path_buf(),
            message: format!(
                "file is {len} bytes, above the limit of {} bytes",
                super::urdf_check::MAX_BYTES
            ),
        });
    }
    let text = std::fs::read_to_string(path).map_err(io)?;
    parse(&text, path)
}

/// Convert URDF text; `path` is used in error messages only.
pub fn parse(text: &str, path: &Path) -> Result<Tree, Error> {
    super::urdf_check::check(text).map_err(|message| Error::Urdf {
        path: path.to_path_buf(),
        message,
    })?;
    let robot = urdf_rs::read_from_string(text).map_err(|e| Error::Urdf {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    convert(&robot, path)
}

/// URDF pose (xyz, rpy with R = Rz(yaw)·Ry(pitch)·Rx(roll)) → isometry.
pub fn pose(xyz: [f64; 3], rpy: [f64; 3]) -> Isometry3<f64> {
    let r = Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]);
    Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_rotation_matrix(&r),
    )
}

fn convert_pose(p: &urdf_rs::Pose) -> Isometry3<f64> {
    pose(p.xyz.0, p.rpy.0)
}

fn convert_geometry(origin: &Isometry3<f64>, g: &urdf_rs::Geometry) -> Shape {
    match g {
        urdf_rs::Geometry::Box { size } => Shape::Cuboid {
            pose: *origin,
            half_extents: Vector3::from(size.0) * 0.5,
        },
        urdf_rs::Geometry::Cylinder { radius, length } => Shape::Cylinder {
            pose: *origin,
            radius: *radius,
            half_length: length * 0.5,
        },
        urdf_rs::Geometry::Capsule { radius, length } => Shape::Capsule {
            a: origin * nalgebra::Point3::new(0.0, 0.0, -length * 0.5),
            b: origin * nalgebra::Point3::new(0.0, 0.0, length * 0.5),
            radius: *radius,
        },
        urdf_rs::Geometry::Sphere { radius } => {
            let c = origin * nalgebra::Point3::origin();
            Shape::Capsule {
                a: c,
                b: c,
                radius: *radius,
            }
        }
        urdf_rs::Geometry::Mesh { filename, .. } => Shape::Mesh {
            filename: filename.clone(),
        },
    }
}

fn convert(robot: &urdf_rs::Robot, path: &Path) -> Result<Tree, Error> {
    let (mut links, link_index) = convert_links(robot, path)?;
    let mut joint_names: HashMap<&str, ()> = HashMap::new();
    let mut joints = Vec::with_capacity(robot.joints.len());
    for j in &robot.joints {
        if joint_names.insert(j.name.as_str(), ()).is_some() {
            return Err(Error::Duplicate {
                path: path.to_path_buf(),
                what: "joint",
                name: j.name.clone(),
            });
        }
        let joint = convert_joint(j, &link_index, path)?;
        let child = joint.child;
        let index = joints.len();
        if let Some(first) = links[child].parent_joint {
            let first: &Joint = &joints[first];
            return Err(Error::TwoParents {
                path: path.to_path_buf(),
                link: links[child].name.clone(),
                first: first.name.clone(),
                second: j.name.clone(),
            });
        }
        links[child].parent_joint = Some(index);
        joints.push(joint);
    }
    check_tree(&links, &joints, path)?;
    Ok(Tree::new(robot.name.clone(), links, joints))
}

/// The links (no parent joints yet) and their indices by name; a name
/// given twice is an error.
fn convert_links<'a>(
    robot: &'a urdf_rs::Robot,
    path: &Path,
) -> Result<(Vec<Link>, HashMap<&'a str, usize>), Error> {
    let mut link_index: HashMap<&str, usize> = HashMap::new();
    let mut links = Vec::with_capacity(robot.links.len());
    for l in &robot.links {
        if link_index.insert(l.name.as_str(), links.len()).is_some() {
            return Err(Error::Duplicate {
                path: path.to_path_buf(),
                what: "link",
                name: l.name.clone(),
            });
        }
        let shapes = l
            .collision
            .iter()
            .map(|c| convert_geometry(&convert_pose(&c.origin), &c.geometry))
            .collect();
        links.push(Link {
            name: l.name.clone(),
            parent_joint: None,
            shapes,
        });
    }
    Ok((links, link_index))
}

/// One joint: its links by name, a supported type, a non-zero axis (when
/// it moves) and ordered limits.
fn convert_joint(
    j: &urdf_rs::Joint,
    link_index: &HashMap<&str, usize>,
    path: &Path,
) -> Result<Joint, Error> {
    let find = |name: &str| {
        link_index
            .get(name)
            .copied()
            .ok_or_else(|| Error::JointLink {
                path: path.to_path_buf(),
                joint: j.name.clone(),
                link: name.to_string(),
            })
    };
    let bad = |message: String| Error::BadJoint {
        path: path.to_path_buf(),
        joint: j.name.clone(),
        message,
    };
    let parent = find(&j.parent.link)?;
    let child = find(&j.child.link)?;
    let kind = match j.joint_type {
        urdf_rs::JointType::Revolute => JointKind::Revolute,
        urdf_rs::JointType::Continuous => JointKind::Continuous,
        urdf_rs::JointType::Prismatic => JointKind::Prismatic,
        urdf_rs::JointType::Fixed => JointKind::Fixed,
        ref other => return Err(bad(format!("unsupported joint type {other:?}"))),
    };
    let axis = Vector3::from(j.axis.xyz.0);
    let axis = if kind.is_movable() {
        Unit::try_new(axis, 1e-12).ok_or_else(|| bad("axis has zero length".into()))?
    } else {
        Vector3::x_axis()
    };
    let limits = match kind {
        JointKind::Continuous => Limits {
            lower: f64::NEG_INFINITY,
            upper: f64::INFINITY,
            velocity: j.limit.velocity,
            effort: j.limit.effort,
        },
        _ => Limits {
            lower: j.limit.lower,
            upper: j.limit.upper,
            velocity: j.limit.velocity,
            effort: j.limit.effort,
        },
    };
    if kind.is_movable()
        && (limits.lower > limits.upper || limits.lower.is_nan() || limits.upper.is_nan())
    {
        return Err(bad(format!(
            "lower limit {} above upper {}",
            limits.lower, limits.upper
        )));
    }
    Ok(Joint {
        name: j.name.clone(),
        kind,
        origin: convert_pose(&j.origin),
        axis,
        parent,
        child,
        limits,
    })
}

/// A URDF is a tree: exactly one root link (no parent joint), and every
/// link reachable from it (a cycle leaves its links unreachable).
fn check_tree(links: &[Link], joints: &[Joint], path: &Path) -> Result<(), Error> {
    let bad = |message: String| Error::Urdf {
        path: path.to_path_buf(),
        message,
    };
    let roots: Vec<&str> = links
        .iter()
        .filter(|l| l.parent_joint.is_none())
        .map(|l| l.name.as_str())
        .collect();
    match roots.as_slice() {
        [] if links.is_empty() => return Err(bad("no links".into())),
        [] => return Err(bad("no root link: the joints form a cycle".into())),
        [_] => {}
        [a, b, ..] => {
            return Err(bad(format!(
                "{} root links (`{a}`, `{b}`, ...): a URDF has exactly one link without a parent joint",
                roots.len()
            )));
        }
    }
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); links.len()];
    for j in joints {
        children[j.parent].push(j.child);
    }
    let root = links.iter().position(|l| l.parent_joint.is_none());
    let mut seen = vec![false; links.len()];
    let mut todo: Vec<usize> = root.into_iter().collect();
    while let Some(l) = todo.pop() {
        if !std::mem::replace(&mut seen[l], true) {
            todo.extend(&children[l]);
        }
    }
    if let Some(l) = seen.iter().position(|s| !s) {
        return Err(bad(format!(
            "link `{}` is not connected to the root `{}`: its joints form a cycle",
            links[l].name, roots[0]
        )));
    }
    Ok(())
}
