//! Two-pad grasp requirement: the friction wrench each pad must supply to
//! hold a box against gravity and the squeeze force each method asks for.
//!
//! # Load sharing (statically indeterminate; this is padgrip's choice)
//! The gravity wrench of the box, force `G = m g` at the CoM, is taken about
//! the grasp centre `o` (midpoint of the two pad centres):
//! `M = (com − o) × G`. **Each pad supplies half**: force `F_i = −G/2` and
//! moment `−M/2` about `o`. Moved to the pad centre
//! (`M_i = −M/2 + (o − o_i) × F_i`) and expressed in the pad frame:
//! * `(f_x, f_y)` = in-plane components of `F_i`, `τ` = z component of `M_i`:
//!   the pad's **friction wrench** (on the object, about the pad centre);
//! * the z component of `F_i` is the pad's **normal share** `s_i`: pad i
//!   presses with `N_i = N + s_i`, where `N` is the **squeeze force** common
//!   to both pads (for opposed pads the squeeze cancels in the sum);
//! * the in-plane components of `M_i` are carried by the normal pressure
//!   distribution, i.e. by the CoP; padgrip takes the measured CoP as given
//!   (it only shapes the pressure field) and does not check them.
//!
//! # Squeeze force
//! For each method, pad i needs `N_i ≥ f_n,i` (its required normal force for
//! its friction wrench), so `N ≥ f_n,i − s_i`; the requirement is
//! `N = max(0, max_i (f_n,i − s_i))`.
//!
//! # Margins
//! * `safety_factor` k ≥ 1 scales the gravity load (equivalently the mass):
//!   every wrench, normal share and force is multiplied by k (f_n* is linear
//!   in the wrench).
//! * `mu_margin` m ∈ [0, 1): the friction coefficient used is `μ (1 − m)`.

use nalgebra::{Isometry3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use super::minimum::{MinForce, MinSettings, min_normal_force_with};
use super::pressure::{FieldKind, PressureField};
use super::rules::{Method, rule_normal_force};
use super::{Error, Twist, Wrench, finite, non_negative};

/// One pad's contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PadContact {
    /// Pad frame in the world (origin at the contact-face centre, +z the
    /// normal into the object).
    pub pose: Isometry3<f64>,
    /// Centre of pressure in the pad frame, m.
    pub cop: Vector2<f64>,
}

/// Box and pads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspInput {
    /// Box mass, kg.
    pub mass: f64,
    /// Box centre of mass in the world, m.
    pub com: Vector3<f64>,
    /// Gravity in the world, m/s² (usually `(0, 0, −9.81)`, see [`GRAVITY`]).
    pub gravity: Vector3<f64>,
    /// The two pads (order is kept in the output).
    pub pads: [PadContact; 2],
}

/// Standard gravity in the world frame (z up), m/s².
pub const GRAVITY: Vector3<f64> = Vector3::new(0.0, 0.0, -9.81);

/// Settings of the grasp requirement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspSettings {
    /// Friction coefficient pad–box (default 0.8).
    pub mu: f64,
    /// Pad radius R, m (default `PadGeometry::default().radius` = 0.025).
    pub radius: f64,
    /// Safety factor on the gravity load, ≥ 1 (default 1.0: no margin).
    pub safety_factor: f64,
    /// Relative μ-uncertainty margin in [0, 1): μ is reduced to μ(1 − m)
    /// (default 0.0).
    pub mu_margin: f64,
    /// Tilt angle θ of the edge-contact rule `μ f_n cos θ`, rad (default 0).
    pub edge_tilt: f64,
    /// Largest angle between the pad normals and anti-parallel, degrees
    /// (default 20).
    pub max_misalignment_deg: f64,
    /// Exact-minimum settings (default [`MinSettings::default`]).
    pub min: MinSettings,
}

impl Default for GraspSettings {
    fn default() -> Self {
        Self {
            mu: 0.8,
            radius: crate::pad::PadGeometry::default().radius,
            safety_factor: 1.0,
            mu_margin: 0.0,
            edge_tilt: 0.0,
            max_misalignment_deg: 20.0,
            min: MinSettings::default(),
        }
    }
}

impl GraspSettings {
    /// Check the settings; the error names the field.
    pub fn validate(&self) -> Result<(), Error> {
        super::in_range("mu", self.mu, super::MU_RANGE)?;
        super::in_range("radius", self.radius, super::RADIUS_RANGE_M)?;
        finite("safety_factor", self.safety_factor)?;
        if !(1.0..=100.0).contains(&self.safety_factor) {
            return Err(Error::OutOfRange {
                field: "safety_factor".into(),
                range: "[1, 100]".into(),
                value: self.safety_factor,
            });
        }
        finite("mu_margin", self.mu_margin)?;
        if !(0.0..1.0).contains(&self.mu_margin) {
            return Err(Error::OutOfRange {
                field: "mu_margin".into(),
                range: "[0, 1)".into(),
                value: self.mu_margin,
            });
        }
        finite("edge_tilt", self.edge_tilt)?;
        finite("max_misalignment_deg", self.max_misalignment_deg)?;
        if !(0.0..=90.0).contains(&self.max_misalignment_deg) {
            return Err(Error::OutOfRange {
                field: "max_misalignment_deg".into(),
                range: "[0, 90]".into(),
                value: self.max_misalignment_deg,
            });
        }
        self.min.validate()
    }
}

/// Normal force by every method, N. `inf` means the method says no normal
/// force suffices (edge contact with a moment); `None` that the method is
/// undefined for this CoP (cop-line with |P| ≥ 2R/3).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MethodForces {
    pub exact: f64,
    pub uniform_line: f64,
    pub cop_line: Option<f64>,
    pub ellipsoid: f64,
    pub edge: f64,
}

impl MethodForces {
    /// The value of one method.
    pub fn get(&self, m: Method) -> Option<f64> {
        match m {
            Method::Exact => Some(self.exact),
            Method::UniformLine => Some(self.uniform_line),
            Method::CopLine => self.cop_line,
            Method::Ellipsoid => Some(self.ellipsoid),
            Method::Edge => Some(self.edge),
        }
    }
    fn map2(&self, o: &Self, f: impl Fn(f64, f64) -> f64) -> Self {
        Self {
            exact: f(self.exact, o.exact),
            uniform_line: f(self.uniform_line, o.uniform_line),
            cop_line: match (self.cop_line, o.cop_line) {
                (Some(a), Some(b)) => Some(f(a, b)),
                _ => None,
            },
            ellipsoid: f(self.ellipsoid, o.ellipsoid),
            edge: f(self.edge, o.edge),
        }
    }
    fn map(&self, f: impl Fn(f64) -> f64) -> Self {
        self.map2(self, |a, _| f(a))
    }
}

/// One pad's part of the requirement.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PadRequirement {
    /// Friction wrench the pad must apply to the object (pad frame, about the
    /// pad centre), including the safety factor, N and N·m.
    pub wrench: Wrench,
    /// Normal share `s_i` (pad presses with squeeze + s_i), N, with the
    /// safety factor.
    pub normal_share: f64,
    /// CoP used, pad frame, m.
    pub cop: [f64; 2],
    /// Pressure model of that CoP.
    pub field: FieldKind,
    /// Normal force this pad needs for its wrench, by method, N.
    pub normal_force: MethodForces,
    /// Exact minimum with its incipient slip twist and CoR (at μ_eff).
    pub exact: MinForce,
}

/// Result of [`requirement`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GraspRequirement {
    /// Friction coefficient used, μ(1 − margin).
    pub mu_effective: f64,
    /// Safety factor used.
    pub safety_factor: f64,
    /// Angle between the pad normals and anti-parallel, degrees.
    pub misalignment_deg: f64,
    /// Per pad, in input order.
    pub pads: [PadRequirement; 2],
    /// Required squeeze force by method, N (`max(0, max_i(f_n,i − s_i))`).
    pub squeeze: MethodForces,
}

/// Two-pad requirement (cold start).
pub fn requirement(
    input: &GraspInput,
    settings: &GraspSettings,
) -> Result<GraspRequirement, Error> {
    requirement_warm(input, settings, [None, None])
}

/// Two-pad requirement, warm-starting each pad's exact minimum from a
/// previous answer's `pads[i].exact.twist`: [`prepare`], then
/// [`Prepared::finish`].
pub fn requirement_warm(
    input: &GraspInput,
    settings: &GraspSettings,
    warm: [Option<Twist>; 2],
) -> Result<GraspRequirement, Error> {
    prepare(input, settings)?.finish(settings, warm)
}

/// One pad's part of a [`Prepared`] requirement.
#[derive(Debug, Clone, PartialEq)]
struct PadPrepared {
    wrench: Wrench,
    normal_share: f64,
    cop: [f64; 2],
    field: PressureField,
    uniform_line: f64,
    cop_line: Option<f64>,
    ellipsoid: f64,
    edge: f64,
}

/// A two-pad requirement up to its exact minima: the input's checks (every
/// refusal of [`requirement`] but the exact minimum's own, which only
/// settings already checked here can cause), the pads' friction wrenches
/// and normal shares, and the closed-form rules. [`Prepared::finish`] adds
/// the exact minima; [`Prepared::squeeze_exact_bound`] bounds them from two
/// finished neighbours without computing them.
#[derive(Debug, Clone, PartialEq)]
pub struct Prepared {
    mu: f64,
    safety_factor: f64,
    misalignment_deg: f64,
    pads: [PadPrepared; 2],
}

/// The requirement's checks, wrenches, shares and rules (see [`Prepared`]).
pub fn prepare(input: &GraspInput, settings: &GraspSettings) -> Result<Prepared, Error> {
    let misalignment_deg = check_input(input, settings)?;

    let k = settings.safety_factor;
    let mu = settings.mu * (1.0 - settings.mu_margin);
    let r = settings.radius;
    let o = (input.pads[0].pose.translation.vector + input.pads[1].pose.translation.vector) / 2.0;
    let g_force = input.gravity * (input.mass * k);
    let g_moment = (input.com - o).cross(&g_force);
    let share_f = -g_force / 2.0;
    let share_m = -g_moment / 2.0;

    let mut pads = Vec::with_capacity(2);
    for (i, p) in input.pads.iter().enumerate() {
        let oi = p.pose.translation.vector;
        let m_i = share_m + (o - oi).cross(&share_f);
        let f_loc = p.pose.rotation.inverse() * share_f;
        let m_loc = p.pose.rotation.inverse() * m_i;
        let wrench = Wrench::new(f_loc.x, f_loc.y, m_loc.z);
        // The exact minimum's own check of its wrench (its field names are
        // built only for an error).
        if !(wrench.fx.is_finite() && wrench.fy.is_finite() && wrench.tau.is_finite()) {
            wrench.validate("wrench")?;
        }
        let field = PressureField::from_cop(r, p.cop).map_err(|e| rename_cop(e, i))?;
        let pd = p.cop.norm();
        let rule = |m: Method| {
            rule_normal_force(m, &wrench, mu, r, pd, settings.edge_tilt).unwrap_or(f64::NAN)
        };
        pads.push(PadPrepared {
            wrench,
            normal_share: f_loc.z,
            cop: [p.cop.x, p.cop.y],
            field,
            uniform_line: rule(Method::UniformLine),
            cop_line: rule_normal_force(Method::CopLine, &wrench, mu, r, pd, settings.edge_tilt),
            ellipsoid: rule(Method::Ellipsoid),
            edge: rule(Method::Edge),
        });
    }
    // The exact minimum's check of the friction coefficient it is given.
    super::in_range("mu", mu, super::MU_RANGE)?;
    let [p0, p1]: [PadPrepared; 2] = pads.try_into().expect("two pads");
    Ok(Prepared {
        mu,
        safety_factor: k,
        misalignment_deg,
        pads: [p0, p1],
    })
}

impl Prepared {
    /// The requirement with its exact minima, warm-started from a previous
    /// answer's `pads[i].exact.twist`.
    pub fn finish(
        &self,
        settings: &GraspSettings,
        warm: [Option<Twist>; 2],
    ) -> Result<GraspRequirement, Error> {
        let mut pads = Vec::with_capacity(2);
        for (i, p) in self.pads.iter().enumerate() {
            let exact =
                min_normal_force_with(&p.field, &p.wrench, self.mu, warm[i], &settings.min)?;
            pads.push(PadRequirement {
                wrench: p.wrench,
                normal_share: p.normal_share,
                cop: p.cop,
                field: p.field.kind(),
                normal_force: MethodForces {
                    exact: exact.f_n,
                    uniform_line: p.uniform_line,
                    cop_line: p.cop_line,
                    ellipsoid: p.ellipsoid,
                    edge: p.edge,
                },
                exact,
            });
        }
        let need = |p: &PadRequirement| p.normal_force.map(|f| f - p.normal_share);
        let squeeze = need(&pads[0]).map2(&need(&pads[1]), |a, b| a.max(b).max(0.0));
        Ok(GraspRequirement {
            mu_effective: self.mu,
            safety_factor: self.safety_factor,
            misalignment_deg: self.misalignment_deg,
            pads: [pads[0], pads[1]],
            squeeze,
        })
    }

    /// The squeeze force of a closed-form rule (`None` for
    /// [`Method::Exact`], which needs [`Prepared::finish`], and where the
    /// rule is undefined): the same value as the finished requirement's
    /// `squeeze.get(method)`.
    pub fn rule_squeeze(&self, method: Method) -> Option<f64> {
        let f = |p: &PadPrepared| match method {
            Method::Exact => None,
            Method::UniformLine => Some(p.uniform_line),
            Method::CopLine => p.cop_line,
            Method::Ellipsoid => Some(p.ellipsoid),
            Method::Edge => Some(p.edge),
        };
        let [a, b] = &self.pads;
        let (fa, fb) = (f(a)?, f(b)?);
        Some((fa - a.normal_share).max(fb - b.normal_share).max(0.0))
    }

    /// An upper bound on this requirement's exact squeeze force from two
    /// finished requirements `a` and `b` (each with its [`Prepared`]), with
    /// weight `lambda` ∈ [0, 1] on `a`; `None` when no bound holds (a field
    /// that is not the uniform disk, different fields or μ, a non-finite
    /// value).
    ///
    /// Per pad, `g(w, s) = f_n*(w) − s` is convex in the wrench `w` and the
    /// normal share `s` (`f_n*` is the support function of a convex set: a
    /// maximum of functions linear in `w`), and `f_n*` is subadditive. On
    /// the uniform disk (rotationally and mirror symmetric) `f_n*` depends
    /// on `|f|` and `|τ|` only, so with `y = (|f|, |τ|, s)`,
    /// `g = g̃(y) = f_n*(|f|, 0, |τ|) − s`, again convex. With
    /// `y = λ y_a + (1 − λ) y_b + d`,
    /// `g ≤ λ g_a + (1 − λ) g_b + f_n*(d_f, 0, d_τ) − d_s`, and
    /// `f_n*(d_f, 0, d_τ) ≤ |d_f|/μ + |d_τ|/(μ m₁)`, `m₁ = ∫ p₁ |r| dA = 2R/3`
    /// (the minima of a pure force and of a pure moment, both equalities).
    ///
    /// A second bound, the smaller of the two is returned: by homogeneity
    /// `f_n* = |f| Φ(ρ)` with `ρ = |τ|/|f|`, `Φ(ρ) = f_n*(1, 0, ρ)` convex and
    /// even, hence nondecreasing in `ρ ≥ 0`. When this sample's `ρ` is at
    /// most the larger of the neighbours', `Φ(ρ)` is at most the neighbours'
    /// chord in `ρ` (or the smaller neighbour's `Φ` below both), all other
    /// terms exact: `g ≤ |f| Φ̂ − s`. (The first bound is loose where `τ` is
    /// small, `Φ` flat and `f_n*` almost `|f|/μ`; this one is not.)
    ///
    /// The squeeze is `max(0, max_i g_i)`.
    pub fn squeeze_exact_bound(
        &self,
        a: (&Prepared, &GraspRequirement),
        b: (&Prepared, &GraspRequirement),
        lambda: f64,
    ) -> Option<f64> {
        if !(0.0..=1.0).contains(&lambda) || a.0.mu != self.mu || b.0.mu != self.mu {
            return None;
        }
        let mu = self.mu;
        let mut bound = 0.0f64;
        for (i, p) in self.pads.iter().enumerate() {
            let (pa, pb) = (&a.0.pads[i], &b.0.pads[i]);
            if pa.field != p.field || pb.field != p.field {
                return None;
            }
            let m1 = p.field.symmetric_radial_moment()?;
            let ga = a.1.pads[i].normal_force.exact - pa.normal_share;
            let gb = b.1.pads[i].normal_force.exact - pb.normal_share;
            let mix = |x: f64, y: f64| lambda * x + (1.0 - lambda) * y;
            let f = |w: &Wrench| w.fx.hypot(w.fy);
            let df = f(&p.wrench) - mix(f(&pa.wrench), f(&pb.wrench));
            let dtau = p.wrench.tau.abs() - mix(pa.wrench.tau.abs(), pb.wrench.tau.abs());
            let ds = p.normal_share - mix(pa.normal_share, pb.normal_share);
            let mut gi = mix(ga, gb) + df.abs() / mu + dtau.abs() / (mu * m1) - ds;
            let fj = f(&p.wrench);
            let ratio = |p: &PadPrepared, fn_: f64| {
                let f = f(&p.wrench);
                (f > 0.0).then(|| (p.wrench.tau.abs() / f, fn_ / f))
            };
            if let (Some(x), Some(y)) = (
                ratio(pa, a.1.pads[i].normal_force.exact),
                ratio(pb, b.1.pads[i].normal_force.exact),
            ) && fj > 0.0
            {
                let ((r1, phi1), (r2, phi2)) = if x.0 <= y.0 { (x, y) } else { (y, x) };
                let rj = p.wrench.tau.abs() / fj;
                let phi = if rj <= r1 {
                    Some(phi1)
                } else if rj <= r2 {
                    let t = (rj - r1) / (r2 - r1);
                    Some(phi1.max(phi2).min(phi1 + (phi2 - phi1) * t))
                } else {
                    None
                };
                if let Some(phi) = phi {
                    gi = gi.min(fj * phi - p.normal_share);
                }
            }
            if !gi.is_finite() {
                return None;
            }
            bound = bound.max(gi);
        }
        Some(bound)
    }
}

/// Upper bounds on the exact squeeze force of [`Prepared`] requirements
/// from finished ones, over any set of requirements with the same uniform
/// disk field and friction coefficient (a plan's segment checks).
///
/// By homogeneity `f_n* = |f| Φ(ρ)`, `ρ = |τ|/|f|`, with `Φ(ρ) =
/// f_n*(1, 0, ρ)` convex and even (the disk's rotational and mirror
/// symmetry), hence nondecreasing in `ρ ≥ 0`, and `Φ(0) = 1/μ` (a pure
/// force). Each finished pad gives a point of Φ; between two points Φ lies
/// below their chord, so for a requirement whose `ρ` is within the points'
/// range (`[0, the largest ρ seen]`) `f_n* − s ≤ |f| Φ̂(ρ) − s`, with `Φ̂`
/// the chord of the nearest points on either side.
#[derive(Debug, Clone, Default)]
pub struct ExactEnvelope {
    /// μ and the field every point is of (the first added).
    key: Option<(f64, PressureField)>,
    /// `(ρ, Φ)` sorted by ρ, from `(0, 1/μ)`; one point per ρ (the larger Φ).
    points: Vec<(f64, f64)>,
}

impl ExactEnvelope {
    /// No points yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Points of Φ so far (the pure-force point included).
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether no requirement was added yet.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Add a finished requirement's pads (those on the uniform disk with
    /// the first added μ and field; others are left out).
    pub fn add(&mut self, prep: &Prepared, req: &GraspRequirement) {
        for (p, r) in prep.pads.iter().zip(&req.pads) {
            if p.field.symmetric_radial_moment().is_none() {
                continue;
            }
            match &self.key {
                None => {
                    self.key = Some((prep.mu, p.field.clone()));
                    self.points.push((0.0, 1.0 / prep.mu));
                }
                Some((mu, field)) if *mu == prep.mu && *field == p.field => {}
                Some(_) => continue,
            }
            let f = p.wrench.fx.hypot(p.wrench.fy);
            let f_n = r.normal_force.exact;
            if !(f > 0.0 && f_n.is_finite()) {
                continue;
            }
            let point = (p.wrench.tau.abs() / f, f_n / f);
            let at = self.points.partition_point(|q| q.0 < point.0);
            match self.points.get_mut(at) {
                Some(q) if q.0 == point.0 => q.1 = q.1.max(point.1),
                _ => self.points.insert(at, point),
            }
        }
    }

    /// An upper bound on `prep`'s exact squeeze force, `None` where the
    /// points give none (another μ or field, a pad's `ρ` beyond the largest
    /// point's, no in-plane force).
    pub fn squeeze_bound(&self, prep: &Prepared) -> Option<f64> {
        let (mu, field) = self.key.as_ref()?;
        if *mu != prep.mu {
            return None;
        }
        let mut bound = 0.0f64;
        for p in &prep.pads {
            if p.field != *field {
                return None;
            }
            let f = p.wrench.fx.hypot(p.wrench.fy);
            if f.is_nan() || f <= 0.0 {
                return None;
            }
            let rho = p.wrench.tau.abs() / f;
            let hi = self.points.partition_point(|q| q.0 < rho);
            let &(r2, phi2) = self.points.get(hi)?;
            let phi = if r2 == rho || hi == 0 {
                phi2
            } else {
                let (r1, phi1) = self.points[hi - 1];
                let t = (rho - r1) / (r2 - r1);
                (phi1 + (phi2 - phi1) * t).min(phi1.max(phi2))
            };
            let g = f * phi - p.normal_share;
            if !g.is_finite() {
                return None;
            }
            bound = bound.max(g);
        }
        Some(bound)
    }

    /// The larger of the pads' `ρ = |τ|/|f|` (∞ without an in-plane force).
    pub fn torsion_ratio(prep: &Prepared) -> f64 {
        prep.pads
            .iter()
            .map(|p| {
                let f = p.wrench.fx.hypot(p.wrench.fy);
                if f > 0.0 {
                    p.wrench.tau.abs() / f
                } else {
                    f64::INFINITY
                }
            })
            .fold(0.0, f64::max)
    }
}

/// The input's checks (mass, CoM, gravity, pad poses and CoPs), and the
/// pads' misalignment (the angle between one normal and the other's
/// opposite, deg), refused beyond `settings.max_misalignment_deg`.
fn check_input(input: &GraspInput, settings: &GraspSettings) -> Result<f64, Error> {
    settings.validate()?;
    non_negative("mass", input.mass)?;
    super::in_range("mass", input.mass, (0.0, super::MAX_MASS_KG))?;
    for (k, v) in ["com.x", "com.y", "com.z"].iter().zip(input.com.iter()) {
        super::in_range(k, *v, (-super::MAX_COM_M, super::MAX_COM_M))?;
    }
    for (k, v) in ["gravity.x", "gravity.y", "gravity.z"]
        .iter()
        .zip(input.gravity.iter())
    {
        super::in_range(k, *v, (-super::MAX_GRAVITY, super::MAX_GRAVITY))?;
    }
    for (i, p) in input.pads.iter().enumerate() {
        let t = p.pose.translation.vector;
        let q = p.pose.rotation.coords;
        if !(t.iter().all(|x| x.is_finite()) && q.iter().all(|x| x.is_finite())) {
            return Err(Error::NotFinite {
                field: format!("pads[{i}].pose"),
                value: f64::NAN,
            });
        }
        if !super::pressure::cop_ok(&p.cop, settings.radius) {
            super::cop_inside(&format!("pads[{i}].cop"), &p.cop, settings.radius)?;
        }
    }
    let n0 = input.pads[0].pose.rotation * Vector3::z();
    let n1 = input.pads[1].pose.rotation * Vector3::z();
    let misalignment_deg = (-n0.dot(&n1)).clamp(-1.0, 1.0).acos().to_degrees();
    if misalignment_deg > settings.max_misalignment_deg {
        return Err(Error::PadsNotOpposed {
            angle_deg: misalignment_deg,
            limit_deg: settings.max_misalignment_deg,
        });
    }
    Ok(misalignment_deg)
}

fn rename_cop(e: Error, i: usize) -> Error {
    match e {
        Error::CopOutsidePad {
            x, y, norm, radius, ..
        } => Error::CopOutsidePad {
            field: format!("pads[{i}].cop"),
            x,
            y,
            norm,
            radius,
        },
        other => other,
    }
}
