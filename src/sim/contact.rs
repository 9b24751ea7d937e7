//! Pad–box contact as a pressure field over the pad disk.
//!
//! **Model.** The pad's rubber face is an elastic (Winkler) foundation: at
//! each quadrature point `x_q` of the pad disk (radius R) the pressure is
//! `p_q = k · max(0, δ_q)`, `δ_q = (o − x_q) · n` the point's penetration
//! behind the box face (face point `o`, outward normal `n`), and zero if the
//! point lies outside the face's rectangle. Each point carries regularised
//! Coulomb friction: on the pad `−μ p_q dA_q · v_t / max(|v_t|, v_reg)`,
//! `v_t` the tangential (in-face) part of the pad point's velocity relative
//! to the box point under it; its magnitude is never above `μ p_q dA_q` and
//! it is continuous (linear) through zero slip velocity.
//!
//! **Quadrature** (contact-adapted polar Gauss). On a planar face the
//! penetration is affine over the pad disk, `δ = d0 + |g| r cos(θ − φ)`,
//! so along each ray from the pad centre the contact is one interval
//! `[r_a, r_b] ⊂ [0, R]`, known exactly. Each ray carries `rings`
//! Gauss–Legendre nodes on its own contact interval (the polar Jacobian `r`
//! folded into the weights). The rays: `spokes` equally spaced angles (the
//! trapezoid rule, spectrally accurate for periodic integrands) when the
//! pad centre is in contact; otherwise `spokes` Gauss–Legendre angles over
//! the arc `|θ − φ| < γ = acos(−d0 / (|g| R))` of rays that reach contact.
//! So every point lies in contact however thin the rim crescent of a
//! tipped pad is, and the cost is a fixed `rings × spokes` points (default
//! 8 × 24 = 192). In full contact the rule integrates `r^m cos(jθ)` exactly
//! for `m ≤ 2·rings − 2`, `|j| < spokes`: the flat-pad closed forms hold to
//! rounding. A finite face rectangle clips points individually (not the
//! rays), so a pad hanging over a face edge is integrated less accurately.
//!
//! **Load cells.** The contact plate rests on the pad's three cells; the
//! per-point load is the component of the box's force on the plate along
//! the pad's −z (compression positive). Rigid-plate statics sends the load
//! at `x_q` to cell `i` in the barycentric share `β_i(x_q)`; the shares are
//! precomputed per point. The plate is taken in the cells' plane (the
//! moment of friction about the cell plane through the plate thickness is
//! neglected). For the sensing model's biased load paths use
//! [`ContactResult::point_loads`] with
//! `PadSensorModel::cell_forces_distributed` (or [`ContactModel::raw_counts`]).

use nalgebra::{Isometry3, Matrix3, Vector2, Vector3};
use rand::Rng;

use super::{BodyVelocity, SimError, param};
use crate::contact::wrench::gauss_legendre;
use crate::pad::PadGeometry;
use crate::sensing::model::{PadSensorModel, three_cells};

/// Regularised Coulomb friction on the pad at one point: `−F_max · v_t /
/// max(|v_t|, v_reg)` with `F_max = μ p dA`, `v_t` the point's tangential
/// slip velocity (pad relative to box) and `speed = |v_t|`. Its magnitude is
/// `F_max · min(1, |v_t| / v_reg)`: bounded by `F_max`, linear (viscous)
/// below `v_reg`, hence continuous through zero slip.
#[inline]
pub fn friction_on_pad(f_max: f64, vt: &Vector3<f64>, speed: f64, v_reg: f64) -> Vector3<f64> {
    -vt * (f_max / speed.max(v_reg))
}

/// Contact parameters (one `Default` per field documented).
#[derive(Debug, Clone, PartialEq)]
pub struct ContactParams {
    /// Foundation stiffness k, Pa/m = N/m³ (default 1.5e9: the pad's
    /// rubber layer E/t with E ≈ 3 MPa soft rubber and t ≈ 2 mm; an
    /// estimate, the paper gives no figure). Flat, 2 N → 0.87 µm.
    pub stiffness: f64,
    /// Coulomb friction coefficient μ, pad rubber on the box (default 0.8).
    pub friction: f64,
    /// Regularisation velocity v_reg, m/s (default 1e-3): below it the
    /// friction grows linearly with slip (viscous creep of 1 mm/s at the
    /// Coulomb limit).
    pub slip_velocity: f64,
    /// Gauss–Legendre nodes in radius (default 8, 1..=80).
    pub rings: usize,
    /// Rays (angles) of the rule (default 24, 3..=80).
    pub spokes: usize,
}

impl Default for ContactParams {
    fn default() -> Self {
        Self {
            stiffness: 1.5e9,
            friction: 0.8,
            slip_velocity: 1e-3,
            rings: 8,
            spokes: 24,
        }
    }
}

impl ContactParams {
    /// Check every field; the error names it.
    pub fn validate(&self) -> Result<(), SimError> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if !pos(self.stiffness) {
            return param(
                "stiffness",
                format!("must be > 0 N/m³, got {}", self.stiffness),
            );
        }
        if !(self.friction.is_finite() && self.friction >= 0.0) {
            return param("friction", format!("must be >= 0, got {}", self.friction));
        }
        if !pos(self.slip_velocity) {
            return param(
                "slip_velocity",
                format!("must be > 0 m/s, got {}", self.slip_velocity),
            );
        }
        if !(1..=80).contains(&self.rings) {
            return param("rings", format!("must be in 1..=80, got {}", self.rings));
        }
        if !(3..=80).contains(&self.spokes) {
            return param("spokes", format!("must be in 3..=80, got {}", self.spokes));
        }
        Ok(())
    }
}

/// The box face a pad presses on: `pose` maps face coordinates to world,
/// its origin on the face, +z the face's outward normal, x/y in the face;
/// the face is the rectangle |x| ≤ `half_extents.x`, |y| ≤ `half_extents.y`
/// (use infinities for an unbounded plane).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FacePlane {
    pub pose: Isometry3<f64>,
    pub half_extents: Vector2<f64>,
}

impl FacePlane {
    /// An unbounded plane.
    pub fn unbounded(pose: Isometry3<f64>) -> Self {
        Self {
            pose,
            half_extents: Vector2::new(f64::INFINITY, f64::INFINITY),
        }
    }

    /// Outward normal, world.
    pub fn normal(&self) -> Vector3<f64> {
        self.pose.rotation * Vector3::z()
    }
}

/// Everything one contact evaluation produces.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ContactResult {
    /// Total force the pad exerts on the box, N, world (the pad receives
    /// the opposite).
    pub force_on_box: Vector3<f64>,
    /// Total moment the pad exerts on the box about `moment_point`, N·m,
    /// world.
    pub moment_on_box: Vector3<f64>,
    /// The point the moment is taken about: the pad frame origin, world.
    pub moment_point: Vector3<f64>,
    /// Quadrature points of this evaluation, pad frame, m (the rule adapts
    /// to the contact region, see the module documentation).
    pub points: Vec<Vector2<f64>>,
    /// Pressure at each point, Pa (0 outside contact).
    pub pressures: Vec<f64>,
    /// Load at each quadrature point along the pad's −z (compression
    /// positive), N: what the contact plate passes to the cells.
    pub loads: Vec<f64>,
    /// Σ loads, N.
    pub normal_force: f64,
    /// Centre of pressure of `loads` in the pad frame, m (None without
    /// contact).
    pub cop: Option<Vector2<f64>>,
    /// Forces the three cells carry by rigid-plate statics, N.
    pub cell_forces: [f64; 3],
    /// Number of quadrature points in contact.
    pub active_points: usize,
    /// Moments of the contact's normal stiffness `k dA` over the active
    /// points (arms from the pad origin, world): the linearisation of the
    /// pressure field, for implicit integration and the mount Jacobian.
    pub stiffness_moments: PointMoments,
    /// Moments of the friction's viscous coefficient `μ p dA / max(|v_t|,
    /// v_reg)` (N·s/m per point): the linearisation of the friction with
    /// respect to the slip velocity (exact below `v_reg`; along the slip
    /// direction an upper bound above it).
    pub damping_moments: PointMoments,
}

/// Zeroth, first and second moments of a per-point weight `c_q` over
/// points at arms `a_q` (world vectors from a reference point):
/// `m0 = Σ c_q`, `m1 = Σ c_q a_q`, `m2 = Σ c_q a_q a_qᵀ`. Any quadratic
/// form in the point position summed over the points is a function of
/// these alone ([`PointMoments::sigma_points`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PointMoments {
    pub m0: f64,
    pub m1: Vector3<f64>,
    pub m2: Matrix3<f64>,
}

impl PointMoments {
    #[inline]
    pub fn add(&mut self, c: f64, a: &Vector3<f64>) {
        self.m0 += c;
        self.m1 += a * c;
        self.m2 += (a * c) * a.transpose();
    }

    /// The same moments about the point `shift` away: arms `a_q − shift`.
    pub fn shifted(&self, shift: &Vector3<f64>) -> Self {
        let m1 = self.m1 - shift * self.m0;
        let m2 = self.m2 - self.m1 * shift.transpose() - shift * self.m1.transpose()
            + shift * shift.transpose() * self.m0;
        Self {
            m0: self.m0,
            m1,
            m2,
        }
    }

    /// Six weighted points `(weight, arm)` with the same moments up to the
    /// second (mean ± √3σ along the principal axes, weight m0/6 each): a
    /// sum of any quadratic function of the arm over the real points equals
    /// the sum over these. Empty when `m0 ≤ 0`.
    pub fn sigma_points(&self) -> Vec<(f64, Vector3<f64>)> {
        if self.m0 <= 0.0 || !self.m0.is_finite() {
            return Vec::new();
        }
        let mean = self.m1 / self.m0;
        let cov = self.m2 / self.m0 - mean * mean.transpose();
        let cov = (cov + cov.transpose()) * 0.5;
        let eig = nalgebra::SymmetricEigen::new(cov);
        let w = self.m0 / 6.0;
        let mut out = Vec::with_capacity(6);
        for i in 0..3 {
            let lam = eig.eigenvalues[i].max(0.0);
            let d = eig.eigenvectors.column(i) * (3.0 * lam).sqrt();
            out.push((w, mean + d));
            out.push((w, mean - d));
        }
        out
    }
}

/// `(sin, cos)` of `2π (j + ½) / spokes`, j < spokes.
fn ray_angles(spokes: usize) -> Vec<(f64, f64)> {
    (0..spokes)
        .map(|j| (std::f64::consts::TAU * (j as f64 + 0.5) / spokes as f64).sin_cos())
        .collect()
}

/// 2-D moments of a weight over pad-plane points: Σc, Σc p, Σc p pᵀ.
#[derive(Debug, Clone, Copy, Default)]
struct Moments2 {
    m0: f64,
    x: f64,
    y: f64,
    xx: f64,
    xy: f64,
    yy: f64,
}

impl Moments2 {
    #[inline]
    fn add(&mut self, c: f64, px: f64, py: f64) {
        self.m0 += c;
        let (cx, cy) = (c * px, c * py);
        self.x += cx;
        self.y += cy;
        self.xx += cx * px;
        self.xy += cx * py;
        self.yy += cy * py;
    }

    /// The moments of the world arms `e_x p_x + e_y p_y`.
    fn world(&self, ex: &Vector3<f64>, ey: &Vector3<f64>) -> PointMoments {
        let exy = ex * ey.transpose() * self.xy;
        PointMoments {
            m0: self.m0,
            m1: ex * self.x + ey * self.y,
            m2: ex * ex.transpose() * self.xx
                + exy
                + exy.transpose()
                + ey * ey.transpose() * self.yy,
        }
    }
}

impl ContactResult {
    /// Moment on the box about the world point `c`, N·m.
    pub fn moment_on_box_about(&self, c: &Vector3<f64>) -> Vector3<f64> {
        self.moment_on_box + (self.moment_point - c).cross(&self.force_on_box)
    }

    /// Moment on the pad about `c` (the opposite of the box's), N·m.
    pub fn moment_on_pad_about(&self, c: &Vector3<f64>) -> Vector3<f64> {
        -self.moment_on_box_about(c)
    }
}

/// One pad's contact model: the quadrature, the parameters and the
/// load-cell statics of its geometry.
#[derive(Debug, Clone, PartialEq)]
pub struct ContactModel {
    pub params: ContactParams,
    pub radius: f64,
    /// Nominal cell positions, pad frame, m.
    pub cells: [Vector2<f64>; 3],
    /// Inverse of the statics matrix [1 1 1; s_x; s_y]: barycentric shares
    /// β(p) = inv · (1, p_x, p_y).
    statics_inv: Matrix3<f64>,
    /// `(sin, cos)` of the full-contact rays' angles from φ, `2π (j + ½) /
    /// spokes` (for `params.spokes` at construction).
    ring: Vec<(f64, f64)>,
}

/// What one contact evaluation sums up, written into its
/// [`ContactResult`]: the force and moment on the box (the moment about
/// `origin`, the pad frame's origin), the total normal load and its
/// first moment `cop` (pad frame; the CoP is `cop / normal`), the cells'
/// shares and the number of points in contact.
/// The pad plane's axes e_x, e_y, the face normal n, and the penetration
/// and in-face slip as affine functions of the pad-plane point p:
/// δ(p) = d0 + g_x p_x + g_y p_y, vt(p) = vt0 + vtx p_x + vty p_y (their
/// e_z components vt0z, vtxz, vtyz), and n·e_z.
#[derive(Clone, Copy)]
struct PadPlaneFields {
    ex: Vector3<f64>,
    ey: Vector3<f64>,
    n: Vector3<f64>,
    d0: f64,
    gx: f64,
    gy: f64,
    vt0: Vector3<f64>,
    vtx: Vector3<f64>,
    vty: Vector3<f64>,
    vt0z: f64,
    vtxz: f64,
    vtyz: f64,
    nz: f64,
}

/// The contact interval [r_a, r_b] ⊂ [0, R] of a ray along which the
/// penetration is δ(r) = d0 + slope·r (r_a = r_b = R: none).
#[inline]
fn ray_contact(d0: f64, slope: f64, radius: f64) -> (f64, f64) {
    if d0 > 0.0 {
        if slope < 0.0 {
            (0.0, (-d0 / slope).min(radius))
        } else {
            (0.0, radius)
        }
    } else if slope > 0.0 {
        ((-d0 / slope).min(radius), radius)
    } else {
        (radius, radius)
    }
}

struct Resultant {
    force: Vector3<f64>,
    moment: Vector3<f64>,
    origin: Vector3<f64>,
    normal: f64,
    cop: Vector2<f64>,
    cells: [f64; 3],
    active: usize,
}

impl ContactModel {
    pub fn new(geometry: &PadGeometry, params: ContactParams) -> Result<Self, SimError> {
        geometry.validate().map_err(|e| SimError::Param {
            field: "pad",
            reason: e.to_string(),
        })?;
        params.validate()?;
        let cells = three_cells(geometry)?;
        let m = Matrix3::new(
            1.0, 1.0, 1.0, cells[0].x, cells[1].x, cells[2].x, cells[0].y, cells[1].y, cells[2].y,
        );
        let inv = m.try_inverse().ok_or(SimError::Param {
            field: "pad.load_cells",
            reason: "cells are collinear".into(),
        })?;
        Ok(Self {
            radius: geometry.radius,
            cells,
            statics_inv: inv,
            ring: ray_angles(params.spokes),
            params,
        })
    }

    /// Evaluate the contact into a fresh result.
    pub fn evaluate(
        &self,
        pad_pose: &Isometry3<f64>,
        pad_velocity: &BodyVelocity,
        face: &FacePlane,
        box_velocity: &BodyVelocity,
    ) -> ContactResult {
        let mut out = ContactResult::default();
        self.evaluate_into(pad_pose, pad_velocity, face, box_velocity, &mut out);
        out
    }

    /// Evaluate the contact, reusing `out`'s buffers (no allocation after
    /// the first call).
    ///
    /// Still over 80 lines on purpose: the per-evaluation setup and the
    /// point loop are the simulator's hottest code (every step, every mount
    /// iteration), and splitting them into a per-evaluation field and a
    /// sums struct with the same operations measured 4 % slower (`cargo
    /// bench --bench sim`, `contact_flat` median 8.77 → 9.13 µs, back to
    /// back). The ray's contact interval ([`ray_contact`]) and the closing
    /// sums ([`ContactModel::resultant`]) are their own functions (valgrind:
    /// 1.8642 M → 1.8649 M instructions per `scene_control_period`).
    pub fn evaluate_into(
        &self,
        pad_pose: &Isometry3<f64>,
        pad_velocity: &BodyVelocity,
        face: &FacePlane,
        box_velocity: &BodyVelocity,
        out: &mut ContactResult,
    ) {
        let rot = pad_pose.rotation.to_rotation_matrix();
        let rm = rot.matrix();
        let ex: Vector3<f64> = rm.column(0).into();
        let ey: Vector3<f64> = rm.column(1).into();
        let ez: Vector3<f64> = rm.column(2).into();
        let origin = pad_pose.translation.vector;
        let frot = face.pose.rotation.to_rotation_matrix();
        let fm = frot.matrix();
        let fx: Vector3<f64> = fm.column(0).into();
        let fy: Vector3<f64> = fm.column(1).into();
        let n: Vector3<f64> = fm.column(2).into();
        let fo = face.pose.translation.vector;
        let bounded = face.half_extents.x.is_finite() || face.half_extents.y.is_finite();
        let (k, mu, vreg) = (
            self.params.stiffness,
            self.params.friction,
            self.params.slip_velocity,
        );
        let mut active = 0;
        let radius = self.radius;
        // Penetration is affine over the pad disk:
        // δ(p) = d0 − p_x (e_x·n) − p_y (e_y·n) = d0 + |g| r cos(θ − φ).
        let d0 = (fo - origin).dot(&n);
        let (gx, gy) = (-ex.dot(&n), -ey.dot(&n));
        let gm = gx.hypot(gy);
        let phi = gy.atan2(gx);
        // Relative velocity field (pad − box): v(x) = c + w × x.
        let w_rel = pad_velocity.angular - box_velocity.angular;
        let c_rel = pad_velocity.linear
            - pad_velocity.angular.cross(&pad_velocity.point)
            - box_velocity.linear
            + box_velocity.angular.cross(&box_velocity.point);
        let rings = self.params.rings;
        let spokes = self.params.spokes;
        let (gl_x, gl_w) = gauss_legendre(rings);
        let (ga_x, ga_w) = gauss_legendre(spokes);
        // Angular rule: the whole circle (periodic trapezoid) when the
        // centre is in contact, else Gauss–Legendre over the arc of rays
        // that reach positive penetration, |θ − φ| < γ.
        let arc = if d0 > 0.0 {
            None
        } else if gm * radius > -d0 {
            Some((-d0 / (gm * radius)).clamp(-1.0, 1.0).acos())
        } else {
            // No ray reaches the face: no contact.
            out.points.clear();
            out.stiffness_moments = PointMoments::default();
            out.damping_moments = PointMoments::default();
            Self::finish(
                out,
                &Resultant {
                    force: Vector3::zeros(),
                    moment: Vector3::zeros(),
                    origin,
                    normal: 0.0,
                    cop: Vector2::zeros(),
                    cells: [0.0; 3],
                    active: 0,
                },
            );
            return;
        };
        // Full contact: the rays' directions by the angle sum from φ's (a
        // table of the fixed offsets; directly if `params.spokes` changed).
        let (sin_phi, cos_phi) = phi.sin_cos();
        let ring = (self.ring.len() == spokes).then_some(&self.ring);
        let n_pts = rings * spokes;
        out.points.clear();
        out.points.resize(n_pts, Vector2::zeros());
        out.pressures.clear();
        out.pressures.resize(n_pts, 0.0);
        out.loads.clear();
        out.loads.resize(n_pts, 0.0);
        // Everything per point is affine in the point's pad-plane position
        // p = (p_x, p_y) (world x = origin + e_x p_x + e_y p_y), so it is
        // precomputed here and the sums are taken in the pad plane: the
        // relative velocity's in-face part vt(p) = vt0 + p_x vtx + p_y vty,
        // the face-rectangle coordinates, and the moments' 2-D sums.
        let tangential = |v: Vector3<f64>| v - n * v.dot(&n);
        let vt0 = tangential(c_rel + w_rel.cross(&origin));
        let vtx = tangential(w_rel.cross(&ex));
        let vty = tangential(w_rel.cross(&ey));
        let (vt0z, vtxz, vtyz) = (vt0.dot(&ez), vtx.dot(&ez), vty.dot(&ez));
        let nz = n.dot(&ez);
        let r0 = origin - fo;
        let (fx0, fxx, fxy) = (r0.dot(&fx), ex.dot(&fx), ey.dot(&fx));
        let (fy0, fyx, fyy) = (r0.dot(&fy), ex.dot(&fy), ey.dot(&fy));
        // The loop sums only the 2-D moments of the stiffness weight k dA
        // and of friction's coefficient c = μ p dA / max(|vt|, v_reg); the
        // force, moment, normal load and CoP sums follow from them (below),
        // because the penetration, the slip and the load are affine in p.
        let mut st = Moments2::default();
        let mut sd = Moments2::default();
        let mut q = 0;
        for j in 0..spokes {
            let (theta, wth) = match arc {
                None => (
                    phi + std::f64::consts::TAU * (j as f64 + 0.5) / spokes as f64,
                    std::f64::consts::TAU / spokes as f64,
                ),
                Some(g) => (phi + g * ga_x[j], g * ga_w[j]),
            };
            let (sn, cs) = match (arc, ring) {
                (None, Some(ring)) => {
                    let (sa, ca) = ring[j];
                    (sin_phi * ca + cos_phi * sa, cos_phi * ca - sin_phi * sa)
                }
                _ => theta.sin_cos(),
            };
            // Along the ray δ(r) = d0 + s r, s = |g| cos(θ − φ): contact
            // where that is positive, clipped to [0, R].
            let slope = gx * cs + gy * sn;
            let (ra, rb) = ray_contact(d0, slope, radius);
            let half = 0.5 * (rb - ra);
            if half <= 0.0 {
                q += rings;
                continue;
            }
            for (xi, wi) in gl_x.iter().zip(gl_w) {
                let r = ra + half * (xi + 1.0);
                let w = wth * half * wi * r;
                let (px, py) = (r * cs, r * sn);
                out.points[q] = Vector2::new(px, py);
                let delta = d0 + slope * r;
                if delta <= 0.0 {
                    q += 1;
                    continue;
                }
                if bounded
                    && ((fx0 + px * fxx + py * fxy).abs() > face.half_extents.x
                        || (fy0 + px * fyx + py * fyy).abs() > face.half_extents.y)
                {
                    q += 1;
                    continue;
                }
                let pressure = k * delta;
                let fnorm = pressure * w;
                let vt = vt0 + vtx * px + vty * py;
                let speed = vt.norm();
                // Force on the box at x: pushed in (−n), dragged along the
                // pad's relative slip (minus `friction_on_pad`).
                let c = mu * fnorm / speed.max(vreg);
                st.add(k * w, px, py);
                sd.add(c, px, py);
                out.pressures[q] = pressure;
                out.loads[q] = -fnorm * nz + c * (vt0z + vtxz * px + vtyz * py);
                active += 1;
                q += 1;
            }
        }
        let fields = PadPlaneFields {
            ex,
            ey,
            n,
            d0,
            gx,
            gy,
            vt0,
            vtx,
            vty,
            vt0z,
            vtxz,
            vtyz,
            nz,
        };
        let resultant = self.resultant(&st, &sd, &fields, origin, active);
        out.stiffness_moments = st.world(&ex, &ey);
        out.damping_moments = sd.world(&ex, &ey);
        Self::finish(out, &resultant);
    }

    /// The resultant from the loop's two moment sums, exact in exact
    /// arithmetic: with δ(p) = d0 + g_x p_x + g_y p_y, the normal force
    /// Σ k dA δ (1, p_x, p_y); with vt(p) = vt0 + vtx p_x + vty p_y, the
    /// friction Σ c vt (1, p_x, p_y); the load is −n·e_z k dA δ + c vt·e_z.
    #[inline]
    fn resultant(
        &self,
        st: &Moments2,
        sd: &Moments2,
        f: &PadPlaneFields,
        origin: Vector3<f64>,
        active: usize,
    ) -> Resultant {
        let PadPlaneFields {
            ex,
            ey,
            n,
            d0,
            gx,
            gy,
            vt0,
            vtx,
            vty,
            vt0z,
            vtxz,
            vtyz,
            nz,
        } = *f;
        let sp = d0 * st.m0 + gx * st.x + gy * st.y;
        let spx = d0 * st.x + gx * st.xx + gy * st.xy;
        let spy = d0 * st.y + gx * st.xy + gy * st.yy;
        let sv = vt0 * sd.m0 + vtx * sd.x + vty * sd.y;
        let svx = vt0 * sd.x + vtx * sd.xx + vty * sd.xy;
        let svy = vt0 * sd.y + vtx * sd.xy + vty * sd.yy;
        let normal = -nz * sp + (vt0z * sd.m0 + vtxz * sd.x + vtyz * sd.y);
        let cop = Vector2::new(
            -nz * spx + (vt0z * sd.x + vtxz * sd.xx + vtyz * sd.xy),
            -nz * spy + (vt0z * sd.y + vtxz * sd.xy + vtyz * sd.yy),
        );
        // Rigid-plate statics is linear in the load's position: the cells'
        // shares of all the loads are those of their resultant.
        let b = self.statics_inv * Vector3::new(normal, cop.x, cop.y);
        Resultant {
            force: -n * sp + sv,
            moment: ex.cross(&(-n * spx + svx)) + ey.cross(&(-n * spy + svy)),
            origin,
            normal,
            cop,
            cells: [b[0], b[1], b[2]],
            active,
        }
    }

    /// Write one evaluation's resultant into `out` (both exits of
    /// [`ContactModel::evaluate_into`]).
    #[inline]
    fn finish(out: &mut ContactResult, r: &Resultant) {
        out.force_on_box = r.force;
        out.moment_on_box = r.moment;
        out.moment_point = r.origin;
        out.normal_force = r.normal;
        out.cop = (r.active > 0 && r.normal > 0.0).then(|| r.cop / r.normal);
        out.cell_forces = r.cells;
        out.active_points = r.active;
        if r.active == 0 {
            out.pressures.clear();
            out.loads.clear();
            out.points.clear();
        }
    }

    /// The per-point loads as `(position in the pad frame m, load N)` for
    /// the points in contact, the input of
    /// `PadSensorModel::cell_forces_distributed`.
    pub fn point_loads(&self, result: &ContactResult) -> Vec<(Vector2<f64>, f64)> {
        result
            .points
            .iter()
            .zip(&result.loads)
            .filter(|(_, l)| **l != 0.0)
            .map(|(p, l)| (*p, *l))
            .collect()
    }

    /// Raw HX711 counts of the pad's cells under this contact, through the
    /// sensing model's load paths (bias) and transduction (noise from `rng`).
    pub fn raw_counts(
        &self,
        result: &ContactResult,
        sensor: &PadSensorModel,
        rng: &mut impl Rng,
    ) -> [i32; 3] {
        let carried = sensor.cell_forces_distributed(&self.point_loads(result));
        sensor.raw_counts_from_carried(&carried, rng)
    }
}
