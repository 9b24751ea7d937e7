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
use super::collision::Shape;
use super::kinematics::{Joint, JointKind, Limits, Link, Tree};

/// Read and convert a URDF file.
pub fn load(path: &Path) -> Result<Tree, Error> {
    let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse(&text, path)
}

/// Convert URDF text; `path` is used in error messages only.
pub fn parse(text: &str, path: &Path) -> Result<Tree, Error> {
    check_xml(text).map_err(|message| Error::Urdf {
        path: path.to_path_buf(),
        message,
    })?;
    let robot = urdf_rs::read_from_string(text).map_err(|e| Error::Urdf {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    convert(&robot, path)
}

/// Well-formedness pre-check that reports the line and column of the first
/// XML error (urdf-rs's own messages carry no position).
fn check_xml(text: &str) -> Result<(), String> {
    let mut reader = quick_xml::Reader::from_str(text);
    let mut depth = 0usize;
    loop {
        let before = reader.buffer_position() as usize;
        match reader.read_event() {
            Ok(quick_xml::events::Event::Start(_)) => depth += 1,
            Ok(quick_xml::events::Event::End(_)) => depth = depth.saturating_sub(1),
            Ok(quick_xml::events::Event::Eof) => {
                return if depth == 0 {
                    Ok(())
                } else {
                    let (l, c) = line_col(text, text.len());
                    Err(format!(
                        "line {l}, column {c}: unexpected end of file ({depth} element(s) not closed)"
                    ))
                };
            }
            Ok(_) => {}
            Err(e) => {
                let at = (reader.error_position() as usize)
                    .max(before)
                    .min(text.len());
                let (l, c) = line_col(text, at);
                return Err(format!("line {l}, column {c}: {e}"));
            }
        }
    }
}

/// 1-based line and column (in characters) of a byte offset.
fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let mut off = offset.min(text.len());
    while !text.is_char_boundary(off) {
        off -= 1;
    }
    let before = &text[..off];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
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
        let parent = find(&j.parent.link)?;
        let child = find(&j.child.link)?;
        let kind = match j.joint_type {
            urdf_rs::JointType::Revolute => JointKind::Revolute,
            urdf_rs::JointType::Continuous => JointKind::Continuous,
            urdf_rs::JointType::Prismatic => JointKind::Prismatic,
            urdf_rs::JointType::Fixed => JointKind::Fixed,
            ref other => {
                return Err(Error::BadJoint {
                    path: path.to_path_buf(),
                    joint: j.name.clone(),
                    message: format!("unsupported joint type {other:?}"),
                });
            }
        };
        let axis = Vector3::from(j.axis.xyz.0);
        let axis = if kind.is_movable() {
            Unit::try_new(axis, 1e-12).ok_or_else(|| Error::BadJoint {
                path: path.to_path_buf(),
                joint: j.name.clone(),
                message: "axis has zero length".into(),
            })?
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
            return Err(Error::BadJoint {
                path: path.to_path_buf(),
                joint: j.name.clone(),
                message: format!("lower limit {} above upper {}", limits.lower, limits.upper),
            });
        }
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
        joints.push(Joint {
            name: j.name.clone(),
            kind,
            origin: convert_pose(&j.origin),
            axis,
            parent,
            child,
            limits,
        });
    }
    Ok(Tree::new(robot.name.clone(), links, joints))
}
