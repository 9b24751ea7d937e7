//! The plan viewer export: a plan as an MCAP file in Foxglove's schemas, so
//! a person can watch the motion before running it (`padgrip plan TASK
//! --mcap FILE`; docs/plan-viewer.md).
//!
//! Channels (all JSON-encoded, each with a JSON Schema):
//!
//! | topic                    | schema                     | when                      |
//! |--------------------------|----------------------------|---------------------------|
//! | `/joint_states`          | `padgrip.JointState`       | every frame               |
//! | `/tf`                    | `foxglove.FrameTransforms` | every frame               |
//! | `/scene`                 | `foxglove.SceneUpdate`     | once, at the first node   |
//! | `/plan/force_reference`  | `padgrip.ForceReference`   | at each segment's start   |
//!
//! Frames are the plan's nodes plus, inside each segment, configurations
//! interpolated linearly in q at [`FRAME_RATE_HZ`] (forward kinematics
//! recomputed for each), so playback is smooth. Log and publish time of a
//! message = its plan time in ns.
//!
//! Every link the model evaluates that has a collision shape gets a frame
//! (`torso` → link) and a scene entity with its shapes (capsules as a
//! cylinder and two spheres); the pad frames are `l_pad_frame` and
//! `r_pad_frame`; the box is a cube in frame `box`, posed as the planner
//! does (centred between the pads, rotating with the left pad).
//!
//! The messages and their schemas are `mcap_sink`'s (the Foxglove ones
//! generated from `mcap_sink::foxglove`'s types, checked against the
//! published schemas by `scripts/check_foxglove_schemas.py`). Output is
//! byte-identical for identical inputs and written atomically.

use std::io::Cursor;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};

use super::file::Plan;
use crate::mcap_sink::foxglove::{
    Color, CubePrimitive, CylinderPrimitive, FrameTransform, FrameTransforms, KeyValuePair, Pose,
    SceneEntity, SceneUpdate, SpherePrimitive, Vector3 as Vec3,
};
use crate::mcap_sink::{JointState, Message, Sink, Time, message, nanos};
use crate::robot::{Robot, Shape, Side};

/// Rate of the interpolated frames inside a segment, Hz.
pub const FRAME_RATE_HZ: f64 = 30.0;
/// Frame of the pad on each side.
pub const PAD_FRAMES: [&str; 2] = ["l_pad_frame", "r_pad_frame"];
/// Frame of the box.
pub const BOX_FRAME: &str = "box";
/// Scene entity id of the box.
pub const BOX_ENTITY: &str = "box";

pub const TOPIC_JOINT_STATES: &str = "/joint_states";
pub const TOPIC_TF: &str = "/tf";
pub const TOPIC_SCENE: &str = "/scene";
pub const TOPIC_FORCE: &str = "/plan/force_reference";

pub const SCHEMA_JOINT_STATE: &str = JointState::NAME;
pub const SCHEMA_FRAME_TRANSFORMS: &str = FrameTransforms::NAME;
pub const SCHEMA_SCENE_UPDATE: &str = SceneUpdate::NAME;
pub const SCHEMA_FORCE_REFERENCE: &str = ForceReference::NAME;

/// Why the export failed. Each names the node, joint or file at fault.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("plan has no nodes")]
    Empty,
    #[error(
        "plan joint {index} is `{plan}` but the robot's is `{robot}` (plan made for another robot?)"
    )]
    Joint {
        index: usize,
        plan: String,
        robot: String,
    },
    #[error("plan has {plan} joints, the robot {robot}")]
    JointCount { plan: usize, robot: usize },
    #[error("node {node}: {field}: {message}")]
    Node {
        /// 1-based, as in the plan's reports.
        node: usize,
        field: &'static str,
        message: String,
    },
    #[error("segment {segment}: {message}")]
    Segment { segment: usize, message: String },
    #[error("cannot write {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("mcap: {0}")]
    Mcap(#[from] mcap::McapError),
}

/// One frame of the export: the plan time (s), the configuration, and the
/// index of the segment it lies in (the node index for a node frame).
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub t: f64,
    pub q: Vec<f64>,
    /// `Some(k)` when the frame is node k (0-based).
    pub node: Option<usize>,
}

/// The frames written for a plan: every node, and inside segment k the
/// configurations at t_k + i·Δt/m, i = 1..m−1, m = ⌈Δt·[`FRAME_RATE_HZ`] − 10⁻⁹⌉ (at least 1),
/// q interpolated linearly. Validates times (finite, ≥ 0, non-decreasing)
/// and q (finite, the plan's joint count).
pub fn frames(plan: &Plan) -> Result<Vec<Frame>, Error> {
    if plan.nodes.is_empty() {
        return Err(Error::Empty);
    }
    let dof = plan.joints.len();
    for (k, n) in plan.nodes.iter().enumerate() {
        let bad = |field, message: String| Error::Node {
            node: k + 1,
            field,
            message,
        };
        if !n.t.is_finite() || n.t < 0.0 {
            return Err(bad("t", format!("time {} s is not finite and ≥ 0", n.t)));
        }
        if k > 0 && n.t < plan.nodes[k - 1].t {
            return Err(bad(
                "t",
                format!(
                    "time {} s is before the previous node's {} s",
                    n.t,
                    plan.nodes[k - 1].t
                ),
            ));
        }
        if n.q.len() != dof {
            return Err(bad(
                "q",
                format!("{} values, the plan has {dof} joints", n.q.len()),
            ));
        }
        if let Some(j) = n.q.iter().position(|v| !v.is_finite()) {
            return Err(bad(
                "q",
                format!("joint `{}` is not finite", plan.joints[j]),
            ));
        }
    }
    let mut out = Vec::new();
    for (k, n) in plan.nodes.iter().enumerate() {
        out.push(Frame {
            t: n.t,
            q: n.q.clone(),
            node: Some(k),
        });
        let Some(next) = plan.nodes.get(k + 1) else {
            break;
        };
        let dt = next.t - n.t;
        // Tolerance: 0.1 s · 30 Hz is 3.0000000000000004 in floating point.
        let m = (dt * FRAME_RATE_HZ - 1e-9).ceil().max(1.0) as usize;
        for i in 1..m {
            let s = i as f64 / m as f64;
            out.push(Frame {
                t: n.t + s * dt,
                q: n.q
                    .iter()
                    .zip(&next.q)
                    .map(|(a, b)| a + s * (b - a))
                    .collect(),
                node: None,
            });
        }
    }
    Ok(out)
}

/// Write `plan` (made for `robot`) as an MCAP file at `path`, atomically.
pub fn write_plan_mcap(plan: &Plan, robot: &Robot, path: &Path) -> Result<(), Error> {
    let bytes = plan_mcap_bytes(plan, robot)?;
    crate::io::write_atomic(path, &bytes).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// The MCAP file's bytes (what [`write_plan_mcap`] writes).
pub fn plan_mcap_bytes(plan: &Plan, robot: &Robot) -> Result<Vec<u8>, Error> {
    check_joints(plan, robot)?;
    let frames = frames(plan)?;
    for (k, s) in plan.segments.iter().enumerate() {
        if s.from >= plan.nodes.len() {
            return Err(Error::Segment {
                segment: k,
                message: format!("starts at node {} of {}", s.from, plan.nodes.len()),
            });
        }
    }

    let links = drawn_links(robot);

    // The box rotates with the left pad: R_box = R_left · C with C constant
    // (the planner's `BoxFrame::box_pose`); recover C from the first node.
    let n0 = &plan.nodes[0];
    let c_box = n0.left_pad.to_isometry().rotation.inverse() * n0.box_.to_isometry().rotation;

    let mut sink = Sink::new(Cursor::new(Vec::new()))?;
    let c_joint = sink.channel::<JointState>(TOPIC_JOINT_STATES)?;
    let c_tf = sink.channel::<FrameTransforms>(TOPIC_TF)?;
    let c_scene = sink.channel::<SceneUpdate>(TOPIC_SCENE)?;
    let c_force = sink.channel::<ForceReference>(TOPIC_FORCE)?;

    // The scene, once, at the first node's time.
    let t0 = nanos(frames[0].t);
    let scene = scene_update(plan, robot, &links, t0);
    sink.write(c_scene, t0, &scene)?;

    let mut ws = robot.workspace();
    for f in &frames {
        let t_ns = nanos(f.t);
        let stamp = Time::from_nanos(t_ns);
        robot.fk(&f.q, &mut ws).map_err(|e| Error::Node {
            node: f.node.map_or(0, |k| k + 1),
            field: "q",
            message: e.to_string(),
        })?;
        let joints = JointState {
            timestamp: stamp,
            name: plan.joints.clone(),
            position: f.q.clone(),
        };
        sink.write(c_joint, t_ns, &joints)?;
        let transforms = frame_transforms(robot, &ws, &links, c_box, stamp);
        sink.write(c_tf, t_ns, &transforms)?;

        if let Some(k) = f.node {
            for msg in force_references(plan, k, stamp) {
                sink.write(c_force, t_ns, &msg)?;
            }
        }
    }
    Ok(sink.finish()?.into_inner())
}

/// The plan's joints are the robot's, by name and in order.
fn check_joints(plan: &Plan, robot: &Robot) -> Result<(), Error> {
    let names = robot.joint_names();
    if names.len() != plan.joints.len() {
        return Err(Error::JointCount {
            plan: plan.joints.len(),
            robot: names.len(),
        });
    }
    for (i, (p, r)) in plan.joints.iter().zip(&names).enumerate() {
        if p != r {
            return Err(Error::Joint {
                index: i,
                plan: p.clone(),
                robot: r.to_string(),
            });
        }
    }
    Ok(())
}

/// The force references of the segments that start at node `k`.
fn force_references(plan: &Plan, k: usize, stamp: Time) -> impl Iterator<Item = ForceReference> {
    plan.segments
        .iter()
        .enumerate()
        .filter(move |(_, s)| s.from == k)
        .map(move |(i, s)| ForceReference {
            timestamp: stamp,
            segment: i,
            from: s.from,
            to: s.to,
            method: plan.force_method.to_string(),
            reference: s.force_reference,
            exact: s.force_exact,
            paper: s.force_paper,
        })
}

/// The transforms of one frame (FK evaluated in `ws`): every drawn link
/// but the base, both pads and the box (centred between the pads, rotating
/// with the left pad as `R_left · c_box`), all in the base frame.
pub fn frame_transforms(
    robot: &Robot,
    ws: &crate::robot::Workspace,
    links: &[usize],
    c_box: UnitQuaternion<f64>,
    stamp: Time,
) -> FrameTransforms {
    let base = robot.kin.base;
    let base_name = &robot.tree.links[base].name;
    let mut transforms = Vec::with_capacity(links.len() + 3);
    for &l in links {
        if l == base {
            continue;
        }
        let pose = robot.link_pose(ws, l).expect("drawn links are evaluated");
        transforms.push(FrameTransform::new(
            stamp,
            base_name,
            &robot.tree.links[l].name,
            &pose,
        ));
    }
    let pl = robot.pad_pose(ws, Side::Left);
    let pr = robot.pad_pose(ws, Side::Right);
    transforms.push(FrameTransform::new(stamp, base_name, PAD_FRAMES[0], &pl));
    transforms.push(FrameTransform::new(stamp, base_name, PAD_FRAMES[1], &pr));
    let centre = (pl.translation.vector + pr.translation.vector) * 0.5;
    let box_pose = Isometry3::from_parts(centre.into(), pl.rotation * c_box);
    transforms.push(FrameTransform::new(stamp, base_name, BOX_FRAME, &box_pose));
    FrameTransforms { transforms }
}

/// Links drawn and framed: evaluated by the model, with at least one
/// non-mesh collision shape (meshes are never loaded), in tree order.
pub fn drawn_links(robot: &Robot) -> Vec<usize> {
    (0..robot.tree.links.len())
        .filter(|&l| {
            robot.kin.is_evaluated(l)
                && robot.tree.links[l]
                    .shapes
                    .iter()
                    .any(|s| !matches!(s, Shape::Mesh { .. }))
        })
        .collect()
}

message! {
    /// Squeeze-force reference of one plan segment, published at its start.
    pub struct ForceReference as "padgrip.ForceReference" {
        /// Plan time of the segment's first node
        pub timestamp: Time,
        /// segment index (0-based)
        pub segment: usize,
        /// first node (0-based)
        pub from: usize,
        /// last node (0-based)
        pub to: usize,
        /// method the reference was set by (exact | paper)
        pub method: String,
        /// reference squeeze force for the segment, N
        pub reference: f64,
        /// largest requirement over the segment by the exact limit surface, N
        pub exact: f64,
        /// largest requirement by the paper's control line, N
        pub paper: f64,
    }
}

const LINK_COLOR: Color = Color {
    r: 0.72,
    g: 0.74,
    b: 0.78,
    a: 0.85,
};
const PAD_COLOR: Color = Color {
    r: 0.95,
    g: 0.55,
    b: 0.15,
    a: 0.9,
};
const BOX_COLOR: Color = Color {
    r: 0.2,
    g: 0.45,
    b: 0.9,
    a: 0.6,
};

/// The collision scene: one entity per drawn link (in its frame) and the
/// box (a cube in frame `box`).
pub fn scene_update(plan: &Plan, robot: &Robot, links: &[usize], t_ns: u64) -> SceneUpdate {
    let stamp = Time::from_nanos(t_ns);
    let pad_links = [
        robot.arm(Side::Left).pad_link,
        robot.arm(Side::Right).pad_link,
    ];
    let mut entities = Vec::with_capacity(links.len() + 1);
    for &l in links {
        let link = &robot.tree.links[l];
        let color = if pad_links.contains(&l) {
            PAD_COLOR
        } else {
            LINK_COLOR
        };
        let mut e = SceneEntity::new(stamp, &link.name, &link.name);
        let kinds: Vec<&str> = link.shapes.iter().map(|s| s.kind()).collect();
        e.metadata.push(KeyValuePair {
            key: "collision_shapes".into(),
            value: kinds.join(", "),
        });
        for s in &link.shapes {
            add_shape(&mut e, s, color);
        }
        entities.push(e);
    }
    let mut b = SceneEntity::new(stamp, BOX_FRAME, BOX_ENTITY);
    let [sx, sy, sz] = plan.box_.size;
    b.cubes.push(CubePrimitive {
        pose: Pose::of(&Isometry3::identity()),
        size: Vec3 {
            x: sx,
            y: sy,
            z: sz,
        },
        color: BOX_COLOR,
    });
    for (key, value) in [
        ("mass_kg", plan.box_.mass),
        ("side_tilt_deg", plan.box_.side_tilt_deg),
        ("mu", plan.box_.mu),
    ] {
        b.metadata.push(KeyValuePair {
            key: key.into(),
            value: format!("{value}"),
        });
    }
    entities.push(b);
    SceneUpdate {
        deletions: Vec::new(),
        entities,
    }
}

/// Add the primitives of collision shape `s` to `e`.
pub fn add_shape(e: &mut SceneEntity, s: &Shape, color: Color) {
    match s {
        Shape::Capsule { a, b, radius } => {
            let d = 2.0 * radius;
            let ball = |p: &Point3<f64>| SpherePrimitive {
                pose: Pose::of(&Isometry3::translation(p.x, p.y, p.z)),
                size: Vec3 { x: d, y: d, z: d },
                color,
            };
            e.spheres.push(ball(a));
            if a != b {
                e.spheres.push(ball(b));
                let axis = b - a;
                let len = axis.norm();
                // Rotate the cylinder's z axis onto a→b (π about x when
                // antiparallel, where rotation_between has no answer).
                let rot =
                    UnitQuaternion::rotation_between(&Vector3::z(), &axis).unwrap_or_else(|| {
                        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
                    });
                let mid = nalgebra::center(a, b);
                e.cylinders.push(CylinderPrimitive {
                    pose: Pose::of(&Isometry3::from_parts(mid.into(), rot)),
                    size: Vec3 { x: d, y: d, z: len },
                    bottom_scale: 1.0,
                    top_scale: 1.0,
                    color,
                });
            }
        }
        Shape::Cuboid { pose, half_extents } => e.cubes.push(CubePrimitive {
            pose: Pose::of(pose),
            size: Vec3::of(&(half_extents * 2.0)),
            color,
        }),
        Shape::Cylinder {
            pose,
            radius,
            half_length,
        } => e.cylinders.push(CylinderPrimitive {
            pose: Pose::of(pose),
            size: Vec3 {
                x: 2.0 * radius,
                y: 2.0 * radius,
                z: 2.0 * half_length,
            },
            bottom_scale: 1.0,
            top_scale: 1.0,
            color,
        }),
        Shape::Mesh { .. } => {}
    }
}
