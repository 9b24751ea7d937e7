//! Self-collision: signed distances between checked link pairs, witness
//! points, normals and gradients. The only file that touches parry/glam.
//!
//! Capsule–capsule pairs (spheres are capsules with a zero-length core) use
//! the exact segment–segment closest-point solution minus the radii: exact,
//! ~0.1 µs, and correct when penetrating (parry's generic GJK/EPA path is
//! 100× slower there and returns 0 instead of −(r₁+r₂) for coincident cores).
//! Every other pair goes through parry's `contact` query.
//!
//! Sign convention: `distance` > 0 separated, < 0 penetrating; `normal`
//! points from body a to body b, and distance = normal · (point_b − point_a).
//! The gradient of the distance with respect to q is
//! ∂d/∂q = nᵀ (J_b(p_b) − J_a(p_a)), J the linear rows of the geometric
//! Jacobian at the witness points (the envelope theorem: the witness points
//! move along the surfaces, which does not change d to first order).

use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use parry3d_f64::shape::{Cuboid, Cylinder, Shape as ParryShape};

use super::kinematics::{Frames, Kinematics, Tree};
use super::shape::Shape;

/// A shape ready for queries: the exact capsule core where there is one,
/// and always a parry shape (with its pose in the link frame) for mixed pairs.
struct Compiled {
    capsule: Option<(Point3<f64>, Point3<f64>, f64)>,
    parry: Box<dyn ParryShape>,
    local: Isometry3<f64>,
    /// Bounding sphere (centre in the link frame, radius) for culling.
    bound: (Point3<f64>, f64),
    /// The shape in closed form for point distances (lower bounds).
    solid: Solid,
}

/// A shape in its link frame, for the distance from a point to it.
#[derive(Debug, Clone, Copy)]
enum Solid {
    /// Core segment and radius (a sphere has a zero-length core).
    Capsule(Point3<f64>, Point3<f64>, f64),
    /// Pose in the link frame and half extents.
    Cuboid(Isometry3<f64>, Vector3<f64>),
    /// Pose in the link frame (axis along its z), radius, half length.
    Cylinder(Isometry3<f64>, f64, f64),
}

impl Solid {
    /// Distance from `p` (link frame) to the solid, 0 inside.
    fn point_distance(&self, p: &Point3<f64>) -> f64 {
        match self {
            Solid::Capsule(a, b, r) => {
                let ab = b - a;
                let l2 = ab.norm_squared();
                let t = if l2 > 0.0 {
                    ((p - a).dot(&ab) / l2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                ((p - (a + ab * t)).norm() - r).max(0.0)
            }
            Solid::Cuboid(pose, half) => {
                let l = pose.inverse_transform_point(p);
                Vector3::new(
                    (l.x.abs() - half.x).max(0.0),
                    (l.y.abs() - half.y).max(0.0),
                    (l.z.abs() - half.z).max(0.0),
                )
                .norm()
            }
            Solid::Cylinder(pose, r, hl) => {
                let l = pose.inverse_transform_point(p);
                let radial = (l.x.hypot(l.y) - r).max(0.0);
                let axial = (l.z.abs() - hl).max(0.0);
                radial.hypot(axial)
            }
        }
    }
}

impl Solid {
    /// Support function: max over the solid's points x of n·x, the solid on
    /// a link at pose `link` (base frame), `n` in the base frame.
    fn support(&self, link: &Isometry3<f64>, n: &Vector3<f64>) -> f64 {
        match self {
            Solid::Capsule(a, b, r) => {
                let (pa, pb) = (link * a, link * b);
                n.dot(&pa.coords).max(n.dot(&pb.coords)) + r
            }
            Solid::Cuboid(pose, half) => {
                let w = link * pose;
                let l = w.rotation.inverse_transform_vector(n);
                n.dot(&w.translation.vector)
                    + half.x * l.x.abs()
                    + half.y * l.y.abs()
                    + half.z * l.z.abs()
            }
            Solid::Cylinder(pose, r, hl) => {
                let w = link * pose;
                let l = w.rotation.inverse_transform_vector(n);
                n.dot(&w.translation.vector) + hl * l.z.abs() + r * l.x.hypot(l.y)
            }
        }
    }
}

impl std::fmt::Debug for Compiled {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Compiled")
            .field("capsule", &self.capsule)
            .field("local", &self.local)
            .finish_non_exhaustive()
    }
}

fn compile(shape: &Shape) -> Option<Compiled> {
    let bound = match shape {
        Shape::Capsule { a, b, radius } => (nalgebra::center(a, b), (b - a).norm() * 0.5 + radius),
        Shape::Cuboid { pose, half_extents } => (pose * Point3::origin(), half_extents.norm()),
        Shape::Cylinder {
            pose,
            radius,
            half_length,
        } => (pose * Point3::origin(), radius.hypot(*half_length)),
        Shape::Mesh { .. } => return None,
    };
    let solid = match shape {
        Shape::Capsule { a, b, radius } => Solid::Capsule(*a, *b, *radius),
        Shape::Cuboid { pose, half_extents } => Solid::Cuboid(*pose, *half_extents),
        Shape::Cylinder {
            pose,
            radius,
            half_length,
        } => Solid::Cylinder(*pose, *radius, *half_length),
        Shape::Mesh { .. } => return None,
    };
    Some(match shape {
        Shape::Capsule { a, b, radius } => Compiled {
            capsule: Some((*a, *b, *radius)),
            parry: if a == b {
                Box::new(parry3d_f64::shape::Ball::new(*radius))
            } else {
                Box::new(parry3d_f64::shape::Capsule::new(
                    to_parry_vec(&a.coords),
                    to_parry_vec(&b.coords),
                    *radius,
                ))
            },
            local: if a == b {
                Isometry3::translation(a.x, a.y, a.z)
            } else {
                Isometry3::identity()
            },
            bound,
            solid,
        },
        Shape::Cuboid { pose, half_extents } => Compiled {
            capsule: None,
            parry: Box::new(Cuboid::new(to_parry_vec(half_extents))),
            local: *pose,
            bound,
            solid,
        },
        Shape::Cylinder {
            pose,
            radius,
            half_length,
        } => Compiled {
            capsule: None,
            // parry's cylinder runs along y; ours along z: rotate y → z.
            parry: Box::new(Cylinder::new(*half_length, *radius)),
            local: pose
                * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2),
            bound,
            solid,
        },
        Shape::Mesh { .. } => return None,
    })
}

fn to_parry_vec(v: &Vector3<f64>) -> parry3d_f64::math::Vector {
    parry3d_f64::math::Vector::new(v.x, v.y, v.z)
}

fn from_parry_vec(v: parry3d_f64::math::Vector) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

#[derive(Debug)]
struct Body {
    link: usize,
    shape: Compiled,
}

/// Slack on [`CollisionModel::lower_bound`] when it prunes exact queries:
/// a pair is skipped only when its bound clears the threshold by this much,
/// far above the round-off of the exact distances (1 nm).
pub const LOWER_BOUND_SLACK: f64 = 1e-9;

/// A checked pair of links.
#[derive(Debug, Clone)]
pub struct Pair {
    pub link_a: usize,
    pub link_b: usize,
    bodies: Vec<(usize, usize)>,
}

/// Signed distance of one checked pair at one configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairDistance {
    /// Index into [`CollisionModel::pairs`].
    pub pair: usize,
    pub link_a: usize,
    pub link_b: usize,
    /// Signed distance, m (< 0 penetrating).
    pub distance: f64,
    /// Witness point on a's surface, base frame.
    pub point_a: Vector3<f64>,
    /// Witness point on b's surface, base frame.
    pub point_b: Vector3<f64>,
    /// Unit normal from a to b, base frame.
    pub normal: Vector3<f64>,
}

/// The collision bodies of a robot and the pairs to check.
#[derive(Debug)]
pub struct CollisionModel {
    bodies: Vec<Body>,
    pairs: Vec<Pair>,
}

impl CollisionModel {
    /// Build from the tree's link shapes and the link pairs to check. Links
    /// in pairs must have at least one non-mesh shape (checked by the caller).
    pub(crate) fn new(tree: &Tree, link_pairs: &[(usize, usize)]) -> Self {
        let mut bodies = Vec::new();
        let mut first_body = vec![usize::MAX; tree.links.len()];
        let mut body_count = vec![0usize; tree.links.len()];
        let mut used: Vec<usize> = link_pairs.iter().flat_map(|&(a, b)| [a, b]).collect();
        used.sort_unstable();
        used.dedup();
        for l in used {
            first_body[l] = bodies.len();
            for s in &tree.links[l].shapes {
                if let Some(c) = compile(s) {
                    bodies.push(Body { link: l, shape: c });
                    body_count[l] += 1;
                }
            }
        }
        let pairs = link_pairs
            .iter()
            .map(|&(a, b)| {
                let mut bp = Vec::new();
                for i in first_body[a]..first_body[a] + body_count[a] {
                    for j in first_body[b]..first_body[b] + body_count[b] {
                        bp.push((i, j));
                    }
                }
                Pair {
                    link_a: a,
                    link_b: b,
                    bodies: bp,
                }
            })
            .collect();
        Self { bodies, pairs }
    }

    /// The checked pairs.
    pub fn pairs(&self) -> &[Pair] {
        &self.pairs
    }

    /// Signed distance of pair `index` (the minimum over its shape pairs).
    /// Exact capsule pairs go first; a parry query is skipped when the
    /// bounding spheres prove it cannot beat the best distance so far.
    pub fn distance(&self, frames: &Frames, index: usize) -> PairDistance {
        let pair = &self.pairs[index];
        let mut best: Option<Witness> = None;
        for pass in 0..2 {
            for &(i, j) in &pair.bodies {
                let (a, b) = (&self.bodies[i], &self.bodies[j]);
                let exact = a.shape.capsule.is_some() && b.shape.capsule.is_some();
                if exact != (pass == 0) {
                    continue;
                }
                if let Some(bd) = best
                    && !exact
                {
                    let ca = frames.poses[a.link] * a.shape.bound.0;
                    let cb = frames.poses[b.link] * b.shape.bound.0;
                    let lower = (cb - ca).norm() - a.shape.bound.1 - b.shape.bound.1;
                    if lower >= bd.0 {
                        continue;
                    }
                }
                let d = body_distance(a, b, frames);
                if best.is_none_or(|bd| d.0 < bd.0) {
                    best = Some(d);
                }
            }
        }
        let d = best.expect("every checked pair has shapes");
        PairDistance {
            pair: index,
            link_a: pair.link_a,
            link_b: pair.link_b,
            distance: d.0,
            point_a: d.1,
            point_b: d.2,
            normal: d.3,
        }
    }

    /// A lower bound on pair `index`'s signed distance at the link poses
    /// `frames`, far cheaper than [`CollisionModel::distance`] and much
    /// tighter than bounding spheres: per shape pair, the distance from one
    /// shape (in closed form) to the other's bounding-sphere centre minus
    /// that sphere's radius, the larger of the two ways, when positive
    /// (then the shapes are apart by at least that much); otherwise the
    /// bounding spheres' gap (always a bound, penetrating or not).
    pub fn lower_bound(&self, frames: &Frames, index: usize) -> f64 {
        let mut best = f64::INFINITY;
        for &(i, j) in &self.pairs[index].bodies {
            let (a, b) = (&self.bodies[i], &self.bodies[j]);
            let (pa, pb) = (&frames.poses[a.link], &frames.poses[b.link]);
            let ca = pa * a.shape.bound.0;
            let cb = pb * b.shape.bound.0;
            let spheres = (cb - ca).norm() - a.shape.bound.1 - b.shape.bound.1;
            let a_to_cb = a
                .shape
                .solid
                .point_distance(&pa.inverse_transform_point(&cb));
            let b_to_ca = b
                .shape
                .solid
                .point_distance(&pb.inverse_transform_point(&ca));
            let one_way = (a_to_cb - b.shape.bound.1).max(b_to_ca - a.shape.bound.1);
            let bound = if one_way > 0.0 {
                one_way.max(spheres)
            } else {
                spheres
            };
            best = best.min(bound);
        }
        best
    }

    /// Per-pair bounds carried from one configuration to the next, for
    /// [`CollisionModel::closest_distance`]; `kin` is the kinematics whose
    /// link poses the frames will hold (the robot's).
    pub fn coherence(&self, tree: &Tree, kin: &Kinematics) -> Coherence {
        let mut reach: Vec<Option<Vec<(usize, f64)>>> = vec![Some(Vec::new()); tree.links.len()];
        let mut radius = vec![0.0f64; tree.links.len()];
        for b in &self.bodies {
            radius[b.link] = radius[b.link].max(b.shape.bound.0.coords.norm() + b.shape.bound.1);
        }
        let mut links: Vec<usize> = self
            .pairs
            .iter()
            .flat_map(|p| [p.link_a, p.link_b])
            .collect();
        links.sort_unstable();
        links.dedup();
        for &l in &links {
            reach[l] = link_reach(tree, kin, l, radius[l]);
        }
        Coherence {
            reach,
            links,
            pair_links: self.pairs.iter().map(|p| (p.link_a, p.link_b)).collect(),
            motion: vec![0.0; tree.links.len()],
            q: Vec::new(),
            bounds: vec![f64::NEG_INFINITY; self.pairs.len()],
            normals: vec![None; self.pairs.len()],
        }
    }

    /// The smallest signed distance of the checked pairs at `frames` (the
    /// link poses at configuration `q`), exact whenever it is at most
    /// `above` (pass ∞ for the exact smallest distance); otherwise some
    /// value above `above` (∞ when no distance is computed). The same number
    /// as the minimum of [`CollisionModel::distance`] over every pair
    /// wherever that minimum is at most `above`.
    ///
    /// Each pair's lower bound is the largest of (i) the bound carried in
    /// `co` from the last configuration it saw (see [`Coherence`]), (ii)
    /// [`CollisionModel::separation`] along the normal of the pair's last
    /// exact distance (tight to second order in the step: it only prunes
    /// when it clears the threshold by [`EXACT_MARGIN`], more than the
    /// exact distances' error), (iii) [`CollisionModel::lower_bound`], (iv)
    /// the exact distance; each less [`EXACT_MARGIN`] where it is kept for
    /// the next configuration, except (iii) (exact in closed form and loose
    /// by millimetres). (ii)–(iv) are computed lazily, only while the
    /// cheaper bounds do not clear the threshold t = min(`above`, smallest
    /// distance found) + [`LOWER_BOUND_SLACK`]. The pair with the smallest
    /// carried bound (usually the last configuration's closest pair) goes
    /// first, so that t is small early. A pair is left out only when one of
    /// its lower bounds exceeds t, so its distance is above the smallest
    /// one found or above `above`: whenever the minimum over all pairs is
    /// at most `above`, a pair attaining it is computed exactly.
    pub fn closest_distance(
        &self,
        frames: &Frames,
        q: &[f64],
        above: f64,
        co: &mut Coherence,
    ) -> f64 {
        co.advance(q);
        let mut min_d = f64::INFINITY;
        let n = self.pairs.len();
        let first = (0..n).fold(0, |best, i| {
            if co.bounds[i] < co.bounds[best] {
                i
            } else {
                best
            }
        });
        for i in std::iter::once(first).chain((0..n).filter(|&i| i != first)) {
            let t = above.min(min_d) + LOWER_BOUND_SLACK;
            if co.bounds[i] > t {
                continue;
            }
            if let Some(n) = co.normals[i] {
                let sat = self.separation(frames, i, &n);
                co.bounds[i] = co.bounds[i].max(sat - EXACT_MARGIN);
                if sat > t + EXACT_MARGIN {
                    continue;
                }
            }
            let lower = self.lower_bound(frames, i);
            co.bounds[i] = co.bounds[i].max(lower);
            if lower > t {
                continue;
            }
            let d = self.distance(frames, i);
            co.bounds[i] = co.bounds[i].max(d.distance - EXACT_MARGIN);
            co.normals[i] = Some(d.normal);
            min_d = min_d.min(d.distance);
        }
        min_d
    }

    /// The separating-axis lower bound of pair `index` along the unit
    /// vector `n`: the minimum over its shape pairs (A on link a, B on b) of
    /// min_{y∈B} n·y − max_{x∈A} n·x, from the shapes' support functions in
    /// closed form. For convex shapes the signed distance (separated or
    /// penetrating) is the maximum of this over all unit n, so it never
    /// exceeds [`CollisionModel::distance`] (up to the exact distances'
    /// error); along the normal of a nearby configuration's exact distance
    /// it is tight to second order.
    pub fn separation(&self, frames: &Frames, index: usize, n: &Vector3<f64>) -> f64 {
        let mut best = f64::INFINITY;
        for &(i, j) in &self.pairs[index].bodies {
            let (a, b) = (&self.bodies[i], &self.bodies[j]);
            let ha = a.shape.solid.support(&frames.poses[a.link], n);
            let hb = b.shape.solid.support(&frames.poses[b.link], &-n);
            best = best.min(-hb - ha);
        }
        best
    }

    /// Gradient of a pair's signed distance with respect to q, written into
    /// `grad` (length dof, overwritten).
    pub fn gradient(
        &self,
        tree: &Tree,
        kin: &Kinematics,
        frames: &Frames,
        d: &PairDistance,
        grad: &mut [f64],
    ) {
        grad.fill(0.0);
        kin.add_point_gradient(tree, frames, d.link_b, &d.point_b, &d.normal, grad);
        kin.add_point_gradient(tree, frames, d.link_a, &d.point_a, &-d.normal, grad);
    }
}

/// Margin on an exact distance ([`CollisionModel::distance`]) when it
/// becomes a lower bound carried to the next configuration: 10 µm, above
/// the error of parry's GJK distances (its relative stopping tolerance,
/// ~1e-8 m on the NAO's pairs and at most 2.5e-6 m measured on random
/// capsules twice its size) and still far below the millimetres the
/// bounds decide on.
pub const EXACT_MARGIN: f64 = 1e-5;

/// Lower bounds on each checked pair's signed distance, carried from one
/// configuration to the next (made by [`CollisionModel::coherence`], used
/// by [`CollisionModel::closest_distance`]).
///
/// **The bound.** Let link l's shapes lie within the sphere of radius ρ_l
/// about the link frame's origin, and let the configuration joints j on
/// l's path from the base have reach R_lj = ρ_l + Σ_k |t_k|, the sum over
/// the joints k below j on the path down to l (t_k the translation of k's
/// origin in its parent link; joints that are not coordinates are held at
/// zero, so fixed). A point p of l's shapes is, in joint j's child frame
/// (whose origin o_j lies on j's axis), p = T_k1(T_k2(… p_l)) with each
/// T_k a rotation about its own origin followed by t_k, so
/// |p − o_j| ≤ R_lj at every configuration. Along the straight line from
/// q′ to q in joint space, ṗ = Σ_j ω_j × (p − o_j) Δq_j with |ω_j| = 1,
/// so |p(q) − p(q′)| ≤ Σ_j R_lj |Δq_j| =: m_l. For convex shapes the
/// signed distance (penetrating or not) is max over unit n of
/// min_{y∈B} n·y − max_{x∈A} n·x, and every term moves by at most
/// m_a + m_b when each point of A moves by at most m_a and each of B by at
/// most m_b; a pair's distance is the minimum over its shape pairs, so
/// d(q) ≥ d(q′) − (m_a + m_b). The carried bound is thus any lower bound
/// at q′ less m_a + m_b; the links on a path with a prismatic joint (whose
/// reach has no bound) carry −∞. The bounds only prune: a pair is still
/// computed exactly whenever it could be the closest.
#[derive(Debug, Clone)]
pub struct Coherence {
    /// Per link (pair links only): (coordinate, reach R_lj) of each
    /// configuration joint on its path, `None` when it has no bound.
    reach: Vec<Option<Vec<(usize, f64)>>>,
    /// The links in pairs.
    links: Vec<usize>,
    pair_links: Vec<(usize, usize)>,
    /// Per link: the motion bound m_l of the last step.
    motion: Vec<f64>,
    /// The configuration the bounds hold at (empty: none yet).
    q: Vec<f64>,
    /// Per pair: a lower bound on its signed distance at `q`.
    bounds: Vec<f64>,
    /// Per pair: the normal of its last exact distance.
    normals: Vec<Option<Vector3<f64>>>,
}

impl Coherence {
    /// Move the bounds from the last configuration to `q`.
    fn advance(&mut self, q: &[f64]) {
        if self.q.len() != q.len() {
            self.q = q.to_vec();
            self.bounds.fill(f64::NEG_INFINITY);
            return;
        }
        for &l in &self.links {
            self.motion[l] = self.link_motion(l, &self.q, q);
        }
        for (b, &(la, lb)) in self.bounds.iter_mut().zip(&self.pair_links) {
            *b -= self.motion[la] + self.motion[lb];
        }
        self.q.copy_from_slice(q);
    }

    /// m_l: how far any point of link `l`'s shapes can move from
    /// configuration `from` to `to` (∞ without a bound).
    fn link_motion(&self, l: usize, from: &[f64], to: &[f64]) -> f64 {
        match &self.reach[l] {
            Some(r) => r.iter().map(|&(c, rj)| rj * (to[c] - from[c]).abs()).sum(),
            None => f64::INFINITY,
        }
    }

    /// m_a + m_b of pair `pair` from configuration `from` to `to`: its
    /// signed distance at `to` is at least the one at `from` less this (see
    /// [`Coherence`]).
    pub fn motion_bound(&self, pair: usize, from: &[f64], to: &[f64]) -> f64 {
        let (a, b) = self.pair_links[pair];
        self.link_motion(a, from, to) + self.link_motion(b, from, to)
    }

    /// Forget the carried bounds (the next configuration starts afresh).
    pub fn reset(&mut self) {
        self.q.clear();
    }
}

/// The reach of each configuration joint on link `l`'s path from the base
/// (see [`Coherence`]), `rho` the radius about l's origin holding its
/// shapes; `None` when the path has a prismatic coordinate or does not
/// reach the base.
fn link_reach(tree: &Tree, kin: &Kinematics, l: usize, rho: f64) -> Option<Vec<(usize, f64)>> {
    let mut out = Vec::new();
    let mut below = rho;
    let mut link = l;
    while link != kin.base {
        let j = tree.links[link].parent_joint?;
        let joint = &tree.joints[j];
        if let Some(c) = kin.q_index(j) {
            if joint.kind == super::kinematics::JointKind::Prismatic {
                return None;
            }
            out.push((c, below));
        }
        below += joint.origin.translation.vector.norm();
        link = joint.parent;
    }
    Some(out)
}

/// (distance, point on a, point on b, normal a→b), base frame.
type Witness = (f64, Vector3<f64>, Vector3<f64>, Vector3<f64>);

fn body_distance(a: &Body, b: &Body, frames: &Frames) -> Witness {
    let pa = &frames.poses[a.link];
    let pb = &frames.poses[b.link];
    if let (Some((a0, a1, ra)), Some((b0, b1, rb))) = (&a.shape.capsule, &b.shape.capsule) {
        return capsule_capsule(
            &(pa * a0).coords,
            &(pa * a1).coords,
            *ra,
            &(pb * b0).coords,
            &(pb * b1).coords,
            *rb,
        );
    }
    let wa: parry3d_f64::math::Pose = (pa * a.shape.local).into();
    let wb: parry3d_f64::math::Pose = (pb * b.shape.local).into();
    // A prediction larger than any robot keeps separated pairs reported.
    let c = parry3d_f64::query::contact(
        &wa,
        a.shape.parry.as_ref(),
        &wb,
        b.shape.parry.as_ref(),
        1.0e3,
    )
    .ok()
    .flatten()
    .expect("primitive shapes are supported by parry's contact query");
    let (pa, pb) = (from_parry_vec(c.point1), from_parry_vec(c.point2));
    let gap = pb - pa;
    // When separated, the witness points' difference is a more accurate
    // normal than GJK's last search direction.
    let n = if c.dist > 1e-9 && gap.norm() > 1e-9 {
        gap.normalize()
    } else {
        from_parry_vec(c.normal1)
    };
    (n.dot(&gap), pa, pb, n)
}

/// Closest points of segments p1–q1 and p2–q2 (Ericson, Real-Time Collision
/// Detection §5.1.9): returns (c1, c2).
pub fn closest_points_segments(
    p1: &Vector3<f64>,
    q1: &Vector3<f64>,
    p2: &Vector3<f64>,
    q2: &Vector3<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    const EPS: f64 = 1e-18;
    let d1 = q1 - p1;
    let d2 = q2 - p2;
    let r = p1 - p2;
    let a = d1.dot(&d1);
    let e = d2.dot(&d2);
    let f = d2.dot(&r);
    let (s, t);
    if a <= EPS && e <= EPS {
        s = 0.0;
        t = 0.0;
    } else if a <= EPS {
        s = 0.0;
        t = (f / e).clamp(0.0, 1.0);
    } else {
        let c = d1.dot(&r);
        if e <= EPS {
            t = 0.0;
            s = (-c / a).clamp(0.0, 1.0);
        } else {
            let b = d1.dot(&d2);
            let denom = a * e - b * b;
            let s0 = if denom > EPS * a * e {
                ((b * f - c * e) / denom).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let t0 = (b * s0 + f) / e;
            if t0 < 0.0 {
                t = 0.0;
                s = (-c / a).clamp(0.0, 1.0);
            } else if t0 > 1.0 {
                t = 1.0;
                s = ((b - c) / a).clamp(0.0, 1.0);
            } else {
                t = t0;
                s = s0;
            }
        }
    }
    (p1 + d1 * s, p2 + d2 * t)
}

/// Signed distance between two capsules (segment p–q, radius r), with the
/// witness points on the surfaces and the unit normal from 1 to 2. When the
/// core segments intersect, the normal is taken perpendicular to both
/// segments (or to the first if they are parallel): any unit vector is a
/// valid separating direction there and the distance is −(r₁+r₂).
pub fn capsule_capsule(
    p1: &Vector3<f64>,
    q1: &Vector3<f64>,
    r1: f64,
    p2: &Vector3<f64>,
    q2: &Vector3<f64>,
    r2: f64,
) -> (f64, Vector3<f64>, Vector3<f64>, Vector3<f64>) {
    let (c1, c2) = closest_points_segments(p1, q1, p2, q2);
    let delta = c2 - c1;
    let len = delta.norm();
    let n = if len > 1e-14 {
        delta / len
    } else {
        fallback_normal(&(q1 - p1), &(q2 - p2))
    };
    (len - r1 - r2, c1 + n * r1, c2 - n * r2, n)
}

fn fallback_normal(d1: &Vector3<f64>, d2: &Vector3<f64>) -> Vector3<f64> {
    let c = d1.cross(d2);
    if c.norm() > 1e-12 {
        return c.normalize();
    }
    let base = if d1.norm() > 1e-14 {
        d1.normalize()
    } else {
        Vector3::z()
    };
    // The coordinate axis least aligned with the segment, made perpendicular.
    let axis = if base.x.abs() <= base.y.abs() && base.x.abs() <= base.z.abs() {
        Vector3::x()
    } else if base.y.abs() <= base.z.abs() {
        Vector3::y()
    } else {
        Vector3::z()
    };
    base.cross(&axis).normalize()
}

#[cfg(test)]
mod tests {
    use crate::robot::Robot;

    /// The pruning bound never exceeds the exact distance (separated or
    /// penetrating), over random configurations within the joint limits.
    #[test]
    fn lower_bound_never_exceeds_the_distance() {
        let robot = Robot::load(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/robots/nao.yaml"
        )))
        .unwrap();
        let mut ws = robot.workspace();
        let mut seed = 0x9e37_79b9_7f4a_7c15_u64;
        let mut unit = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut pruned, mut penetrating) = (0, 0);
        for _ in 0..400 {
            let q: Vec<f64> = (0..robot.dof())
                .map(|j| robot.lower[j] + (robot.upper[j] - robot.lower[j]) * unit())
                .collect();
            robot.fk(&q, &mut ws).unwrap();
            for i in 0..robot.collision.pairs().len() {
                let d = robot.collision.distance(&ws.frames, i).distance;
                let b = robot.collision.lower_bound(&ws.frames, i);
                assert!(b <= d + 1e-12, "pair {i}: bound {b} > distance {d}");
                pruned += usize::from(b > 0.0);
                penetrating += usize::from(d < 0.0);
            }
        }
        // The bound is informative (positive for most separated pairs), and
        // the sample includes penetrating pairs.
        assert!(pruned > 400 * 27 / 2, "positive bounds: {pruned}");
        assert!(penetrating > 0);
    }
}
