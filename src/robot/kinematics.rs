//! Kinematic tree, forward kinematics and geometric Jacobians.

use std::collections::HashMap;

use nalgebra::{Isometry3, Matrix6xX, Translation3, Unit, UnitQuaternion, Vector3};

use super::shape::Shape;

/// Joint type. Only single-DOF and fixed joints are supported.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    Revolute,
    Continuous,
    Prismatic,
    Fixed,
}

impl JointKind {
    /// Whether the joint has a degree of freedom.
    pub fn is_movable(self) -> bool {
        !matches!(self, JointKind::Fixed)
    }
}

/// Joint limits: position (rad or m), speed (rad/s or m/s), effort (N·m or N).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    pub lower: f64,
    pub upper: f64,
    pub velocity: f64,
    pub effort: f64,
}

/// A joint between two links.
#[derive(Debug, Clone)]
pub struct Joint {
    pub name: String,
    pub kind: JointKind,
    /// Pose of the joint frame in the parent link frame.
    pub origin: Isometry3<f64>,
    /// Motion axis in the joint frame (unit).
    pub axis: Unit<Vector3<f64>>,
    /// Parent link index.
    pub parent: usize,
    /// Child link index.
    pub child: usize,
    pub limits: Limits,
}

/// A rigid link.
#[derive(Debug, Clone)]
pub struct Link {
    pub name: String,
    /// The joint whose child this link is (`None` for the tree's root).
    pub parent_joint: Option<usize>,
    /// Collision geometry in the link frame (from the URDF or an override).
    pub shapes: Vec<Shape>,
}

/// A kinematic tree: links and the joints connecting them.
#[derive(Debug, Clone)]
pub struct Tree {
    pub name: String,
    pub links: Vec<Link>,
    pub joints: Vec<Joint>,
    link_by_name: HashMap<String, usize>,
    joint_by_name: HashMap<String, usize>,
}

impl Tree {
    /// Build from links and joints whose names have already been checked unique
    /// and whose parent/child indices are valid.
    pub(crate) fn new(name: String, links: Vec<Link>, joints: Vec<Joint>) -> Self {
        let link_by_name = links
            .iter()
            .enumerate()
            .map(|(i, l)| (l.name.clone(), i))
            .collect();
        let joint_by_name = joints
            .iter()
            .enumerate()
            .map(|(i, j)| (j.name.clone(), i))
            .collect();
        Self {
            name,
            links,
            joints,
            link_by_name,
            joint_by_name,
        }
    }

    /// Index of a link by name.
    pub fn link(&self, name: &str) -> Option<usize> {
        self.link_by_name.get(name).copied()
    }

    /// Index of a joint by name.
    pub fn joint(&self, name: &str) -> Option<usize> {
        self.joint_by_name.get(name).copied()
    }

    /// Parent link of a link, if any.
    pub fn parent_link(&self, link: usize) -> Option<usize> {
        self.links[link].parent_joint.map(|j| self.joints[j].parent)
    }

    /// Links from `base` down to `tip` (inclusive), or `None` when `tip` is
    /// not a descendant of `base`.
    pub fn path(&self, base: usize, tip: usize) -> Option<Vec<usize>> {
        let mut path = vec![tip];
        let mut cur = tip;
        while cur != base {
            cur = self.parent_link(cur)?;
            path.push(cur);
            if path.len() > self.links.len() {
                return None; // a cycle: never reaches the base
            }
        }
        path.reverse();
        Some(path)
    }

    /// Whether two links are directly connected by a joint.
    pub fn adjacent(&self, a: usize, b: usize) -> bool {
        self.parent_link(a) == Some(b) || self.parent_link(b) == Some(a)
    }
}

/// Link poses in the base frame for one configuration (indexed by link).
/// Only the links the model evaluates are valid; others hold the identity.
#[derive(Debug, Clone)]
pub struct Frames {
    pub poses: Vec<Isometry3<f64>>,
}

/// One configuration joint of a link's chain at a configuration (see
/// [`Kinematics::chain`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChainJoint {
    /// World axis (unit) and origin of the joint.
    pub axis: Vector3<f64>,
    pub origin: Vector3<f64>,
    /// Revolute or continuous (else prismatic).
    pub revolute: bool,
    /// The joint's configuration coordinate (its Jacobian column).
    pub col: usize,
}

/// Forward kinematics over the part of a tree that matters: the links from
/// the base to every link of interest, with the chosen joints as the
/// configuration and every other movable joint held at zero.
#[derive(Debug, Clone)]
pub struct Kinematics {
    /// Base link index (its pose is the identity).
    pub base: usize,
    /// Joint index of each configuration coordinate.
    pub dof_joints: Vec<usize>,
    /// Configuration index of each joint (None: fixed or held at zero).
    q_of_joint: Vec<Option<usize>>,
    /// Links evaluated, parents before children (base excluded).
    order: Vec<usize>,
    /// For each link: the configuration joints on its path from the base.
    ancestors: Vec<Vec<usize>>,
    /// Whether each link is evaluated.
    evaluated: Vec<bool>,
}

impl Kinematics {
    /// Prepare FK for `targets` (and their ancestors up to `base`); all must
    /// be descendants of `base` (checked by the caller).
    pub(crate) fn new(tree: &Tree, base: usize, dof_joints: Vec<usize>, targets: &[usize]) -> Self {
        let n_links = tree.links.len();
        let mut evaluated = vec![false; n_links];
        evaluated[base] = true;
        let mut q_of_joint = vec![None; tree.joints.len()];
        for (i, &j) in dof_joints.iter().enumerate() {
            q_of_joint[j] = Some(i);
        }
        let mut depth_links: Vec<(usize, usize)> = Vec::new();
        for &t in targets {
            if let Some(path) = tree.path(base, t) {
                for (d, &l) in path.iter().enumerate() {
                    if !evaluated[l] {
                        evaluated[l] = true;
                        depth_links.push((d, l));
                    }
                }
            }
        }
        // Parents before children: sort by depth, ties by index (deterministic).
        depth_links.sort();
        let order: Vec<usize> = depth_links.into_iter().map(|(_, l)| l).collect();
        let mut ancestors = vec![Vec::new(); n_links];
        for &l in &order {
            let j = tree.links[l]
                .parent_joint
                .expect("non-base link has a parent");
            let parent = tree.joints[j].parent;
            let mut a = ancestors[parent].clone();
            if q_of_joint[j].is_some() {
                a.push(j);
            }
            ancestors[l] = a;
        }
        Self {
            base,
            dof_joints,
            q_of_joint,
            order,
            ancestors,
            evaluated,
        }
    }

    /// Number of configuration coordinates.
    pub fn dof(&self) -> usize {
        self.dof_joints.len()
    }

    /// Whether a link's pose is computed by [`Kinematics::fk`].
    pub fn is_evaluated(&self, link: usize) -> bool {
        self.evaluated[link]
    }

    /// Configuration index of a joint, if it is one of the model's coordinates.
    pub fn q_index(&self, joint: usize) -> Option<usize> {
        self.q_of_joint[joint]
    }

    /// A fresh frame buffer for this tree.
    pub fn frames(&self, tree: &Tree) -> Frames {
        Frames {
            poses: vec![Isometry3::identity(); tree.links.len()],
        }
    }

    /// Forward kinematics: every evaluated link's pose in the base frame.
    pub fn fk(&self, tree: &Tree, q: &[f64], frames: &mut Frames) {
        debug_assert_eq!(q.len(), self.dof());
        frames.poses[self.base] = Isometry3::identity();
        for &l in &self.order {
            let j = &tree.joints[tree.links[l].parent_joint.unwrap()];
            let parent = frames.poses[j.parent];
            let value = self.q_of_joint[tree.links[l].parent_joint.unwrap()].map_or(0.0, |i| q[i]);
            let motion = joint_motion(j, value);
            frames.poses[l] = parent * j.origin * motion;
        }
    }

    /// Geometric Jacobian (6 × dof) of a point fixed to `link`, given in the
    /// base frame: rows 0..3 map q̇ to the point's linear velocity, rows 3..6
    /// to the link's angular velocity. `out` must be 6 × dof.
    pub fn jacobian(
        &self,
        tree: &Tree,
        frames: &Frames,
        link: usize,
        point: &Vector3<f64>,
        out: &mut Matrix6xX<f64>,
    ) {
        out.fill(0.0);
        for &j in &self.ancestors[link] {
            let joint = &tree.joints[j];
            let col = self.q_of_joint[j].unwrap();
            let (axis, origin) = joint_axis_world(joint, frames);
            match joint.kind {
                JointKind::Prismatic => {
                    out.fixed_view_mut::<3, 1>(0, col).copy_from(&axis);
                }
                _ => {
                    let v = axis.cross(&(point - origin));
                    out.fixed_view_mut::<3, 1>(0, col).copy_from(&v);
                    out.fixed_view_mut::<3, 1>(3, col).copy_from(&axis);
                }
            }
        }
    }

    /// The configuration joints that move `link`, base → tip, at the link
    /// poses `frames` (after `fk`): each one's world axis and origin, kind
    /// and coordinate, into `out` (cleared first). What
    /// [`Kinematics::chain_jacobian`] and
    /// [`Kinematics::chain_jacobian_derivatives`] work from, so one chain
    /// serves both.
    pub fn chain(&self, tree: &Tree, frames: &Frames, link: usize, out: &mut Vec<ChainJoint>) {
        out.clear();
        out.extend(self.ancestors[link].iter().map(|&j| {
            let joint = &tree.joints[j];
            let (axis, origin) = joint_axis_world(joint, frames);
            ChainJoint {
                axis,
                origin,
                revolute: joint.kind != JointKind::Prismatic,
                col: self.q_of_joint[j].expect("chain joints are coordinates"),
            }
        }));
    }

    /// The geometric Jacobian of a point fixed to the chain's last link, as
    /// [`Kinematics::jacobian`] computes it (the same operations), from the
    /// chain of [`Kinematics::chain`]. `out` must be 6 × dof.
    pub fn chain_jacobian(chain: &[ChainJoint], point: &Vector3<f64>, out: &mut Matrix6xX<f64>) {
        out.as_mut_slice().fill(0.0);
        for c in chain {
            if c.revolute {
                let v = c.axis.cross(&(point - c.origin));
                out.fixed_view_mut::<3, 1>(0, c.col).copy_from(&v);
                out.fixed_view_mut::<3, 1>(3, c.col).copy_from(&c.axis);
            } else {
                out.fixed_view_mut::<3, 1>(0, c.col).copy_from(&c.axis);
            }
        }
    }

    /// Derivatives ∂J/∂q_k, k = 0..dof, of the geometric Jacobian `jac` of a
    /// point fixed to `link` (as [`Kinematics::jacobian`] computed it, after
    /// `fk`), in closed form, into `out[k]` (each 6 × dof; zero when q_k
    /// does not move the link). With the chain ordered base → tip, aᵢ the
    /// world axis and oᵢ the origin of joint i and p the point:
    ///
    /// - ∂p/∂q_k = J_v[:, k];
    /// - for joints i up to and including k: ∂aᵢ = 0, ∂oᵢ = 0;
    /// - for joints i after k: ∂aᵢ = a_k × aᵢ and ∂oᵢ = a_k × (oᵢ − o_k) when
    ///   k is revolute, ∂aᵢ = 0 and ∂oᵢ = a_k when it is prismatic;
    /// - a revolute column (vᵢ = aᵢ × (p − oᵢ), ωᵢ = aᵢ) moves by
    ///   ∂vᵢ = ∂aᵢ × (p − oᵢ) + aᵢ × (∂p − ∂oᵢ), ∂ωᵢ = ∂aᵢ; a prismatic one
    ///   (vᵢ = aᵢ, ωᵢ = 0) by ∂vᵢ = ∂aᵢ.
    ///
    /// For a revolute chain this is ∂vᵢ/∂q_k = a_min × v_max and
    /// ∂ωᵢ/∂q_k = [k before i] a_k × aᵢ, symmetric in (i, k) as second
    /// derivatives must be.
    pub fn jacobian_derivatives(
        &self,
        tree: &Tree,
        frames: &Frames,
        link: usize,
        point: &Vector3<f64>,
        jac: &Matrix6xX<f64>,
        out: &mut [Matrix6xX<f64>],
    ) {
        debug_assert_eq!(out.len(), self.dof());
        let mut chain = Vec::new();
        self.chain(tree, frames, link, &mut chain);
        Self::chain_jacobian_derivatives(&chain, point, jac, out);
    }

    /// [`Kinematics::jacobian_derivatives`] from the chain of
    /// [`Kinematics::chain`] (no kinematics evaluated): `out` holds one
    /// 6 × dof matrix per coordinate; only the chain's columns of the chain's
    /// matrices are nonzero.
    pub fn chain_jacobian_derivatives(
        chain: &[ChainJoint],
        point: &Vector3<f64>,
        jac: &Matrix6xX<f64>,
        out: &mut [Matrix6xX<f64>],
    ) {
        for m in out.iter_mut() {
            m.as_mut_slice().fill(0.0);
        }
        for (pos, k) in chain.iter().enumerate() {
            let (ak, ok) = (k.axis, k.origin);
            let dp: Vector3<f64> = jac.fixed_view::<3, 1>(0, k.col).into_owned();
            let m = &mut out[k.col];
            for (idx, i) in chain.iter().enumerate() {
                let (a, o) = (i.axis, i.origin);
                let (da, d_o) = if idx <= pos {
                    (Vector3::zeros(), Vector3::zeros())
                } else if k.revolute {
                    (ak.cross(&a), ak.cross(&(o - ok)))
                } else {
                    (Vector3::zeros(), ak)
                };
                if i.revolute {
                    let dv = da.cross(&(point - o)) + a.cross(&(dp - d_o));
                    m.fixed_view_mut::<3, 1>(0, i.col).copy_from(&dv);
                    m.fixed_view_mut::<3, 1>(3, i.col).copy_from(&da);
                } else {
                    m.fixed_view_mut::<3, 1>(0, i.col).copy_from(&da);
                }
            }
        }
    }

    /// Add `nᵀ J_p` (the gradient of n·p for a point p fixed to `link`, n
    /// held constant) into `grad` (length dof). Used for collision gradients.
    pub fn add_point_gradient(
        &self,
        tree: &Tree,
        frames: &Frames,
        link: usize,
        point: &Vector3<f64>,
        n: &Vector3<f64>,
        grad: &mut [f64],
    ) {
        for &j in &self.ancestors[link] {
            let joint = &tree.joints[j];
            let col = self.q_of_joint[j].unwrap();
            let (axis, origin) = joint_axis_world(joint, frames);
            let v = match joint.kind {
                JointKind::Prismatic => axis,
                _ => axis.cross(&(point - origin)),
            };
            grad[col] += n.dot(&v);
        }
    }

    /// The configuration joints that move `link` (joint indices).
    pub fn ancestors(&self, link: usize) -> &[usize] {
        &self.ancestors[link]
    }
}

/// World axis and origin of a joint, from its child link's pose (the child
/// frame is the joint frame after the motion, which leaves the axis fixed).
fn joint_axis_world(joint: &Joint, frames: &Frames) -> (Vector3<f64>, Vector3<f64>) {
    let child = &frames.poses[joint.child];
    (
        child.rotation * joint.axis.into_inner(),
        child.translation.vector,
    )
}

fn joint_motion(j: &Joint, value: f64) -> Isometry3<f64> {
    match j.kind {
        JointKind::Fixed => Isometry3::identity(),
        JointKind::Revolute | JointKind::Continuous => {
            if value == 0.0 {
                Isometry3::identity()
            } else {
                Isometry3::from_parts(
                    Translation3::identity(),
                    UnitQuaternion::from_axis_angle(&j.axis, value),
                )
            }
        }
        JointKind::Prismatic => Isometry3::from_parts(
            Translation3::from(j.axis.into_inner() * value),
            UnitQuaternion::identity(),
        ),
    }
}
