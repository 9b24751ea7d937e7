//! The simulator's pad–box contact against closed forms.
//!
//! Scene: the box face is the world plane z = 0 with outward normal +z
//! (the box below it); the flat pad faces down (pad +z = world −z, a 180°
//! turn about x) with its centre at depth δ below the face, so every point
//! penetrates δ and the pressure is uniform, p = k δ, N = k δ π R².

use std::f64::consts::PI;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector2, Vector3};
use padgrip::pad::PadGeometry;
use padgrip::sensing::model::{PadSensorModel, SensorParams};
use padgrip::sim::BodyVelocity;
use padgrip::sim::contact::{
    ContactModel, ContactParams, ContactResult, FacePlane, friction_on_pad,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const R: f64 = 0.025;

fn model(params: ContactParams) -> ContactModel {
    ContactModel::new(&PadGeometry::default(), params).unwrap()
}

fn face() -> FacePlane {
    FacePlane::unbounded(Isometry3::identity())
}

/// Pad centre at depth `depth` below the face, tipped by `tip` about its
/// own x axis.
fn pad_pose(depth: f64, tip: f64) -> Isometry3<f64> {
    let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI);
    let tipq = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), tip);
    Isometry3::from_parts(Translation3::new(0.0, 0.0, -depth), down * tipq)
}

/// Pad spinning at ω about the face normal through the world point `c`.
fn spin_about(c: Vector3<f64>, omega: f64) -> BodyVelocity {
    BodyVelocity {
        point: c,
        linear: Vector3::zeros(),
        angular: Vector3::new(0.0, 0.0, -omega), // along the pad normal (−z)
    }
}

/// Depth at which the pad tipped by `tip` carries `n` newtons (bisection;
/// N grows monotonically with depth).
fn depth_for(m: &ContactModel, tip: f64, n: f64) -> f64 {
    let (mut lo, mut hi) = (-R, R);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        let r = m.evaluate(
            &pad_pose(mid, tip),
            &BodyVelocity::zero(),
            &face(),
            &BodyVelocity::zero(),
        );
        if r.normal_force < n {
            lo = mid
        } else {
            hi = mid
        }
    }
    0.5 * (lo + hi)
}

fn world_cop(pose: &Isometry3<f64>, r: &ContactResult) -> Vector3<f64> {
    let c = r.cop.unwrap();
    (pose * nalgebra::Point3::new(c.x, c.y, 0.0)).coords
}

/// Torsional resistance: the moment about the face normal the box receives
/// when the pad spins about the face normal through its CoP.
fn torsion_about_cop(m: &ContactModel, pose: &Isometry3<f64>) -> (f64, ContactResult) {
    // The static contact (its CoP), then the spin about that CoP; the
    // static result is returned (while sliding, the tipped pad's loads also
    // carry the friction's component along the pad normal).
    let r0 = m.evaluate(pose, &BodyVelocity::zero(), &face(), &BodyVelocity::zero());
    let c = world_cop(pose, &r0);
    let r = m.evaluate(pose, &spin_about(c, 2.0), &face(), &BodyVelocity::zero());
    (-r.moment_on_box_about(&c).z, r0)
}

#[test]
fn flat_pad_pressure_is_uniform_and_sums_to_n() {
    // δ = 1 µm: p = kδ = 1500 Pa, N = kδπR² = 2.945 N (exact rule for a
    // constant: the weights sum to πR²).
    let m = model(ContactParams::default());
    let k = m.params.stiffness;
    let r = m.evaluate(
        &pad_pose(1e-6, 0.0),
        &BodyVelocity::zero(),
        &face(),
        &BodyVelocity::zero(),
    );
    let n = k * 1e-6 * PI * R * R;
    assert!(
        (r.normal_force - n).abs() < 1e-12 * n,
        "{} vs {n}",
        r.normal_force
    );
    assert_eq!(r.active_points, 192);
    assert!(
        r.pressures
            .iter()
            .all(|p| (p - k * 1e-6).abs() < 1e-9 * k * 1e-6)
    );
    assert!(r.cop.unwrap().norm() < 1e-12);
    // Force on the box straight into it (−z), no moment about the centre.
    assert!((r.force_on_box - Vector3::new(0.0, 0.0, -n)).norm() < 1e-12);
    assert!(r.moment_on_box.norm() < 1e-12 * n * R);
}

#[test]
fn flat_pad_resists_torsion_two_thirds_mu_n_r() {
    // Uniform p = N/(πR²) sliding in rotation about the centre: each point
    // slips at ω r tangentially, so T = ∫ μ p r dA = μ N/(πR²) ∫₀^R 2π r² dr
    // = ⅔ μ N R. Regularisation only softens points with ω r < v_reg
    // (r < 0.5 mm at ω = 2 rad/s, v_reg = 1 mm/s): a deficit of order
    // (0.5/25)³, far below the 3% tolerance.
    let m = model(ContactParams::default());
    let mu = m.params.friction;
    let pose = pad_pose(1e-6, 0.0);
    let r = m.evaluate(
        &pose,
        &spin_about(Vector3::new(0.0, 0.0, -1e-6), 2.0),
        &face(),
        &BodyVelocity::zero(),
    );
    let n = r.normal_force;
    let expected = 2.0 / 3.0 * mu * n * R;
    // The box is dragged along the pad's spin (−z): moment −T about z.
    let t = -r.moment_on_box.z;
    let rel = (t - expected).abs() / expected;
    println!("flat torsion {t:.6e} vs 2/3 mu N R {expected:.6e}: rel err {rel:.2e}");
    assert!(rel < 0.03, "rel err {rel}");
    // Pure torsion: no net tangential force.
    assert!(r.force_on_box.xy().norm() < 1e-9 * n);
}

#[test]
fn flat_pad_resists_translation_mu_n() {
    // Uniform slip v ≫ v_reg at every point: F = ∫ μ p dA = μ N, along v.
    let m = model(ContactParams::default());
    let mu = m.params.friction;
    let pose = pad_pose(1e-6, 0.0);
    let v = BodyVelocity {
        point: Vector3::zeros(),
        linear: Vector3::new(0.03, -0.04, 0.0),
        angular: Vector3::zeros(),
    };
    let r = m.evaluate(&pose, &v, &face(), &BodyVelocity::zero());
    let f_t = r.force_on_box.xy();
    let expected = mu * r.normal_force;
    let rel = (f_t.norm() - expected).abs() / expected;
    println!(
        "flat translation {:.6e} vs mu N {expected:.6e}: rel err {rel:.2e}",
        f_t.norm()
    );
    assert!(rel < 0.03);
    assert!((f_t.normalize() - Vector2::new(0.6, -0.8)).norm() < 1e-12);
    // The same slip of the box under a still pad gives the opposite force.
    let r2 = m.evaluate(&pose, &BodyVelocity::zero(), &face(), &v);
    assert!((r2.force_on_box.xy() + f_t).norm() < 1e-12);
}

#[test]
fn tipped_pad_loses_most_torsion_and_cop_moves_to_rim() {
    // Tipped 10° about its x axis and pressed to the same N = 2 N, the pad
    // touches only a thin crescent at its rim (δ linear in y, clipped at 0:
    // partial contact, DESIGN.md note 4). Spun about the face normal through
    // its CoP, the crescent's points are all within a few mm of the CoP,
    // so the torsion it resists is a small fraction of the flat pad's
    // ⅔ μ N R. A fine rule (40 × 80) is the reference for the default's
    // accuracy on this clipped field.
    let n = 2.0;
    let m = model(ContactParams::default());
    let fine = model(ContactParams {
        rings: 40,
        spokes: 80,
        ..ContactParams::default()
    });
    let mu = m.params.friction;
    let flat = 2.0 / 3.0 * mu * n * R;
    let tip = 10f64.to_radians();
    let mut out = Vec::new();
    for mm in [&m, &fine] {
        let pose = pad_pose(depth_for(mm, tip, n), tip);
        let (t, r) = torsion_about_cop(mm, &pose);
        let cop = r.cop.unwrap();
        println!(
            "tipped 10°, {} points: N {:.4} N, torsion {:.4e} N·m = {:.3} of flat, |CoP| {:.2} mm, {} in contact",
            mm.params.rings * mm.params.spokes,
            r.normal_force,
            t,
            t / flat,
            cop.norm() * 1e3,
            r.active_points
        );
        assert!((r.normal_force - n).abs() < 1e-6);
        out.push((t, cop));
    }
    // Spun about the pad *centre* instead, the crescent slides at ≈ ω R:
    // the moment about the centre is ≈ μ N |CoP| (a force at a lever arm,
    // not torsional resistance).
    let pose = pad_pose(depth_for(&m, tip, n), tip);
    let centre = pose.translation.vector;
    let r = m.evaluate(
        &pose,
        &spin_about(centre, 2.0),
        &face(),
        &BodyVelocity::zero(),
    );
    let about_centre = -r.moment_on_box_about(&centre).z;
    println!(
        "tipped 10°, spun about the centre: {:.4e} N·m = {:.3} μ N R",
        about_centre,
        about_centre / (mu * n * R)
    );
    assert!(about_centre > 0.9 * mu * n * R);
    let (t, cop) = out[0];
    let (t_ref, cop_ref) = out[1];
    // Measured: 0.157 of the flat value (k = 1.5e9 N/m³, μ = 0.8).
    assert!(t / flat < 0.2, "kept {} of the flat torsion", t / flat);
    assert!(t_ref / flat < 0.2);
    // Default rule within 2% of the fine rule on the clipped field
    // (measured 0.4%), CoP within 0.05 mm.
    assert!((t - t_ref).abs() < 0.02 * t_ref, "{t} vs {t_ref}");
    assert!((cop - cop_ref).norm() < 5e-5);
    // The CoP moves to the rim on the pad's y axis (the tip is about x),
    // x = 0 by symmetry.
    assert!(cop.y.abs() > 0.95 * R && cop.x.abs() < 1e-9, "{cop}");
}

fn check_cells(m: &ContactModel, r: &ContactResult) {
    // Rigid-plate statics: Σ f_i = N and Σ f_i s_i = N·CoP, exactly (the
    // barycentric shares are affine in the point and reproduce 1, x, y).
    let f = r.cell_forces;
    let sum: f64 = f.iter().sum();
    assert!((sum - r.normal_force).abs() < 1e-12 * r.normal_force.max(1.0));
    let moment: Vector2<f64> = (0..3).map(|i| m.cells[i] * f[i]).sum();
    let cop_cells = moment / sum;
    assert!(
        (cop_cells - r.cop.unwrap()).norm() < 1e-12,
        "{cop_cells} vs {:?}",
        r.cop
    );
}

#[test]
fn load_cells_report_the_contact_force_and_cop() {
    let m = model(ContactParams::default());
    // Flat (CoP at the centre: equal thirds), tipped 3° (an inclined
    // full-contact field), tipped 10° (rim crescent), each while sliding.
    let slide = BodyVelocity {
        point: Vector3::zeros(),
        linear: Vector3::new(0.01, 0.0, 0.0),
        angular: Vector3::new(0.0, 0.0, 0.5),
    };
    for (tip, n) in [
        (0.0, 3.0),
        (3f64.to_radians(), 5.0),
        (10f64.to_radians(), 2.0),
    ] {
        let pose = pad_pose(depth_for(&m, tip, n), tip);
        let r = m.evaluate(&pose, &slide, &face(), &BodyVelocity::zero());
        check_cells(&m, &r);
        if tip == 0.0 {
            for f in r.cell_forces {
                assert!((f - r.normal_force / 3.0).abs() < 1e-9);
            }
        }
    }
}

#[test]
fn sensing_model_turns_the_field_into_counts() {
    let m = model(ContactParams::default());
    let tip = 3f64.to_radians();
    let pose = pad_pose(depth_for(&m, tip, 4.0), tip);
    let r = m.evaluate(&pose, &BodyVelocity::zero(), &face(), &BodyVelocity::zero());
    let g = PadGeometry::default();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    // A perfect sensor (nominal cells, no bias, no noise, no offsets) is the
    // rigid plate: carried = cell_forces, counts = 110 000 counts/N × f_i.
    let perfect = PadSensorModel::sample(&g, &SensorParams::perfect(), &mut rng).unwrap();
    let carried = perfect.cell_forces_distributed(&m.point_loads(&r));
    for (c, f) in carried.iter().zip(&r.cell_forces) {
        assert!((c - f).abs() < 1e-12);
    }
    let counts = m.raw_counts(&r, &perfect, &mut rng);
    for i in 0..3 {
        let ideal = 110_000.0 * r.cell_forces[i];
        assert!(
            (f64::from(counts[i]) - ideal).abs() <= 0.5 + 1e-6,
            "{counts:?}"
        );
    }
    // The default (biased) sensor still carries the whole load (Σ G_i = 1)
    // but pulls the apparent CoP toward the cells.
    let biased = PadSensorModel::sample(&g, &SensorParams::default(), &mut rng).unwrap();
    let carried = biased.cell_forces_distributed(&m.point_loads(&r));
    let sum: f64 = carried.iter().sum();
    assert!((sum - r.normal_force).abs() < 1e-9);
    let apparent: Vector2<f64> = (0..3)
        .map(|i| biased.nominal_positions[i] * carried[i])
        .sum::<Vector2<f64>>()
        / sum;
    assert!((apparent - r.cop.unwrap()).norm() > 1e-4);
}

#[test]
fn friction_is_continuous_through_zero_and_bounded_pointwise() {
    // Pointwise: |f| = F_max min(1, |v|/v_reg) ≤ F_max, opposite to v.
    let (fmax, vreg) = (0.3, 1e-3);
    for k in -40..=40 {
        let v = Vector3::new(k as f64 * 1e-4, 0.5 * k as f64 * 1e-4, 0.0);
        let f = friction_on_pad(fmax, &v, v.norm(), vreg);
        let expected = fmax * (v.norm() / vreg).min(1.0);
        assert!((f.norm() - expected).abs() < 1e-12);
        assert!(f.norm() <= fmax * (1.0 + 1e-12));
        assert!(f.dot(&v) <= 0.0);
    }
    assert_eq!(
        friction_on_pad(fmax, &Vector3::zeros(), 0.0, vreg),
        Vector3::zeros()
    );
    // Whole pad sliding at v through zero: F(v) = μ N v / v_reg for
    // |v| ≤ v_reg (every point slips at v), μ N beyond; continuous, and
    // |F_t| ≤ μ N for any twist.
    let m = model(ContactParams::default());
    let mu = m.params.friction;
    let pose = pad_pose(1e-6, 0.0);
    let mut prev: Option<f64> = None;
    for k in -300..=300 {
        let v = k as f64 * 1e-5; // −3 .. 3 mm/s in 10 µm/s steps
        let vel = BodyVelocity {
            point: Vector3::zeros(),
            linear: Vector3::new(v, 0.0, 0.0),
            angular: Vector3::zeros(),
        };
        let r = m.evaluate(&pose, &vel, &face(), &BodyVelocity::zero());
        let fx = r.force_on_box.x;
        let n = r.normal_force;
        let expected = mu * n * (v / 1e-3).clamp(-1.0, 1.0);
        assert!((fx - expected).abs() < 1e-12, "v {v}: {fx} vs {expected}");
        if let Some(p) = prev {
            // Lipschitz: |ΔF| ≤ μ N Δv / v_reg.
            assert!((fx - p).abs() <= mu * n * 1e-5 / 1e-3 + 1e-12);
        }
        prev = Some(fx);
    }
    for (vx, w) in [(0.01, 3.0), (-0.002, 0.1), (0.0004, -0.05)] {
        let vel = BodyVelocity {
            point: Vector3::new(0.004, -0.01, 0.0),
            linear: Vector3::new(vx, 0.3 * vx, 0.0),
            angular: Vector3::new(0.0, 0.0, w),
        };
        let r = m.evaluate(&pose, &vel, &face(), &BodyVelocity::zero());
        assert!(r.force_on_box.xy().norm() <= mu * r.normal_force * (1.0 + 1e-12));
    }
}

#[test]
fn no_contact_and_face_edges() {
    let m = model(ContactParams::default());
    // Pad 1 mm in front of the face: nothing.
    let r = m.evaluate(
        &pad_pose(-1e-3, 0.0),
        &BodyVelocity::zero(),
        &face(),
        &BodyVelocity::zero(),
    );
    assert_eq!(r.active_points, 0);
    assert!(r.cop.is_none() && r.normal_force == 0.0 && r.force_on_box == Vector3::zeros());
    // A face ending at world x = 0 (half-width 0.1 centred at x = −0.1):
    // only the pad's half with x < 0 touches, so N halves (the rule is
    // symmetric under x → −x, no point on x = 0 for 24 spokes staggered...
    // the points at x = 0 exactly count as inside) and the CoP moves to −x.
    let half = FacePlane {
        pose: Isometry3::translation(-0.1, 0.0, 0.0),
        half_extents: Vector2::new(0.1, 0.1),
    };
    let full = m.evaluate(
        &pad_pose(1e-6, 0.0),
        &BodyVelocity::zero(),
        &face(),
        &BodyVelocity::zero(),
    );
    let r = m.evaluate(
        &pad_pose(1e-6, 0.0),
        &BodyVelocity::zero(),
        &half,
        &BodyVelocity::zero(),
    );
    assert!(r.normal_force < 0.6 * full.normal_force && r.normal_force > 0.4 * full.normal_force);
    // Uniform half disk: CoP at 4R/(3π) from the cut, on the face side.
    let cop = r.cop.unwrap();
    assert!((cop.x.abs() - 4.0 * R / (3.0 * PI)).abs() < 0.1 * R);
}

#[test]
fn bad_parameters_name_the_field() {
    let g = PadGeometry::default();
    for (p, field) in [
        (
            ContactParams {
                stiffness: 0.0,
                ..Default::default()
            },
            "stiffness",
        ),
        (
            ContactParams {
                friction: -1.0,
                ..Default::default()
            },
            "friction",
        ),
        (
            ContactParams {
                slip_velocity: f64::NAN,
                ..Default::default()
            },
            "slip_velocity",
        ),
        (
            ContactParams {
                rings: 0,
                ..Default::default()
            },
            "rings",
        ),
        (
            ContactParams {
                spokes: 2,
                ..Default::default()
            },
            "spokes",
        ),
    ] {
        let e = ContactModel::new(&g, p).unwrap_err().to_string();
        assert!(e.contains(field), "{e}");
    }
}

/// Reference for a pad tipped onto its rim, independent of the contact
/// module's polar rule: the Winkler field `p = k (d0 + g u)⁺` over the disk
/// (u along the tip direction, v across it, pad-plane coordinates), in
/// closed form for the pressure's integral `P` and its centroid `u_c`, and
/// for the torsional friction moment about the face normal through the
/// centroid (full sliding spin) with the integral across the patch exact,
/// `∫_{−h}^{h} √(a² + v²) dv = h √(a² + h²) + a² asinh(h/|a|)`, and the one
/// along u by composite Simpson (on `u = R − s²` next to the rim, which
/// removes the chord's square-root end). Also the second moment
/// `J = ∫ p ρ² dA` (ρ the in-face distance from the centroid), which sets
/// the regularised law's creep: a torque below the limit turns the pad at
/// `ω = T v_reg / (μ J)` while every point slips slower than `v_reg`.
struct RimReference {
    pressure: f64,
    centroid: f64,
    torsion: f64,
    second_moment: f64,
    /// Patch depth `e = R − u0` and half-length `L = √(R² − u0²)`, m.
    depth: f64,
    half_length: f64,
}

fn rim_reference(k: f64, mu: f64, d0: f64, g: f64, tip: f64) -> RimReference {
    let u0 = (-d0 / g).max(-R);
    assert!(u0 < R, "no contact");
    let r2 = R * R;
    let root = (r2 - u0 * u0).sqrt();
    let asin0 = (u0 / R).asin();
    // ∫ 2√(R²−u²) du, ∫ 2u√(R²−u²) du, ∫ 2u²√(R²−u²) du over [u0, R].
    let s0 = r2 * PI / 2.0 - u0 * root - r2 * asin0;
    let s1 = 2.0 / 3.0 * root.powi(3);
    let s2 = (r2 * r2 * PI / 2.0 - (u0 * (2.0 * u0 * u0 - r2) * root + r2 * r2 * asin0)) / 4.0;
    let pressure = k * (d0 * s0 + g * s1);
    let centroid = k * (d0 * s1 + g * s2) / pressure;
    let c = tip.cos();
    // Per unit u: the torsion and second-moment integrands across the chord.
    let strip = |u: f64| -> (f64, f64) {
        let p = k * (d0 + g * u).max(0.0);
        let h = (r2 - u * u).max(0.0).sqrt();
        let a = (u - centroid) * c;
        let f = if a == 0.0 {
            h * h
        } else {
            h * (a * a + h * h).sqrt() + a * a * (h / a.abs()).asinh()
        };
        (p * f, p * (2.0 * h * a * a + 2.0 / 3.0 * h.powi(3)))
    };
    let simpson = |f: &dyn Fn(f64) -> (f64, f64), a: f64, b: f64, n: usize| -> (f64, f64) {
        let hh = (b - a) / n as f64;
        let (mut t, mut j) = (0.0, 0.0);
        for i in 0..=n {
            let w = if i == 0 || i == n {
                1.0
            } else if i % 2 == 1 {
                4.0
            } else {
                2.0
            };
            let (x, y) = f(a + i as f64 * hh);
            t += w * x;
            j += w * y;
        }
        (t * hh / 3.0, j * hh / 3.0)
    };
    let n = 200_000;
    let (t1, j1) = simpson(&strip, u0, centroid, n);
    let smax = (R - centroid).sqrt();
    let (t2, j2) = simpson(
        &|s: f64| {
            let (x, y) = strip(R - s * s);
            (x * 2.0 * s, y * 2.0 * s)
        },
        0.0,
        smax,
        n,
    );
    RimReference {
        pressure,
        centroid,
        torsion: mu * (t1 + t2),
        second_moment: j1 + j2,
        depth: R - u0,
        half_length: root,
    }
}

#[test]
fn tipped_rim_patch_matches_an_independent_closed_form() {
    // The rim-contact question (issue 16): does the contact's polar rule
    // resolve a tipped pad's thin rim crescent — its pressure, CoP and the
    // torsional friction about the face normal — or does it over- or
    // under-state the twist the crescent resists? Against the independent
    // reference above, at the scene's parameters (v_reg = 1e-5 m/s, spin
    // ω = 2 rad/s: the points slower than v_reg lie within 5 µm of the
    // centroid), for tips 5–20° and 1–8 N, the default 8 × 24 rule.
    let params = ContactParams {
        slip_velocity: 1e-5,
        ..ContactParams::default()
    };
    let m = model(params.clone());
    let (k, mu) = (params.stiffness, params.friction);
    let mut worst: f64 = 0.0;
    for tip_deg in [5.0f64, 10.0, 15.0, 20.0] {
        let tip = tip_deg.to_radians();
        for n in [1.0, 2.0, 3.0, 8.0] {
            let pose = pad_pose(depth_for(&m, tip, n), tip);
            let r0 = m.evaluate(&pose, &BodyVelocity::zero(), &face(), &BodyVelocity::zero());
            let nrm = face().normal();
            let d0 = (face().pose.translation.vector - pose.translation.vector).dot(&nrm);
            let ey = pose.rotation * Vector3::y();
            let gy = -ey.dot(&nrm);
            let rf = rim_reference(k, mu, d0, gy.abs(), tip);
            // Pressure integral: the box's force along −n.
            let p = -r0.force_on_box.dot(&nrm);
            let cop_u = r0.cop.unwrap().y * gy.signum();
            let (t, _) = torsion_about_cop(&m, &pose);
            let rel_p = (p - rf.pressure).abs() / rf.pressure;
            let rel_t = (t - rf.torsion).abs() / rf.torsion;
            let thin = 5.0 / 16.0 * mu * rf.pressure * rf.half_length;
            println!(
                "tip {tip_deg:>4}°, N {n} N: patch depth {:.2} mm, half-length {:.2} mm; \
                 P {:.5} vs {:.5} N ({rel_p:.1e}); CoP {:.3} vs {:.3} mm; torsion {:.4e} vs \
                 {:.4e} N·m ({rel_t:.1e}; thin-crescent (5/16) μ P L {:.4e}); creep at the \
                 limit T v_reg/(μ J) = {:.2e} rad/s",
                rf.depth * 1e3,
                rf.half_length * 1e3,
                p,
                rf.pressure,
                cop_u * 1e3,
                rf.centroid * 1e3,
                t,
                rf.torsion,
                thin,
                rf.torsion * params.slip_velocity / (mu * rf.second_moment),
            );
            // Pressure and CoP: exact up to the rule's error on the
            // clipped (kinked) field.
            assert!(rel_p < 1e-3, "pressure {p} vs {}", rf.pressure);
            assert!(
                (cop_u - rf.centroid).abs() < 2e-5,
                "CoP {cop_u} vs {}",
                rf.centroid
            );
            // Torsion within 1 %: the rule neither loses nor adds twist
            // resistance at the rim.
            assert!(rel_t < 0.01, "torsion {t} vs {}", rf.torsion);
            if d0 < 0.0 && rf.depth < 0.1 * R {
                // Thin crescent: T → (5/16) μ P L as e/R → 0 (the line
                // load (1 − y²/L²)² along the rim).
                assert!((t - thin).abs() < 0.1 * thin, "{t} vs thin {thin}");
            }
            worst = worst.max(rel_t);
        }
    }
    println!("worst torsion error of the default rule: {worst:.2e}");
}

/// The evaluation's force, moment, normal load and CoP (formed from the
/// 2-D moments of `k dA` and of friction's coefficient) against their
/// definition summed point by point over the same quadrature points: the
/// normal force per point `k δ dA` read from a frictionless evaluation
/// (its load is `−n·e_z k δ dA`), the slip and friction per point from the
/// velocity fields. A tipped pad off its centre (the arc rule) and a
/// pressed one (full contact), both sliding and spinning over a moving box
/// and clipped by a face edge.
#[test]
fn contact_sums_are_the_per_point_sums() {
    let params = ContactParams::default();
    let mu = params.friction;
    let vreg = params.slip_velocity;
    let frictionless = model(ContactParams {
        friction: 0.0,
        ..params.clone()
    });
    let m = model(params);
    // A face ending at world x = 0.01 (0.11 wide), normal +z.
    let face = FacePlane {
        pose: Isometry3::translation(-0.045, 0.0, 0.0),
        half_extents: Vector2::new(0.055, 0.1),
    };
    let pad_v = BodyVelocity {
        point: Vector3::new(0.003, -0.002, 0.0),
        linear: Vector3::new(2e-3, -1e-3, 5e-5),
        angular: Vector3::new(0.05, -0.02, 0.4),
    };
    let box_v = BodyVelocity {
        point: Vector3::new(0.0, 0.01, -0.03),
        linear: Vector3::new(-4e-4, 6e-4, 0.0),
        angular: Vector3::new(0.01, 0.03, -0.1),
    };
    let at = |v: &BodyVelocity, x: &Vector3<f64>| v.linear + v.angular.cross(&(x - v.point));
    for (depth, tip) in [(-2e-3, 8f64.to_radians()), (4e-4, 3f64.to_radians())] {
        let pose = pad_pose(depth, tip);
        let normal = frictionless.evaluate(&pose, &pad_v, &face, &box_v);
        let r = m.evaluate(&pose, &pad_v, &face, &box_v);
        assert!(r.active_points > 50 && r.active_points < r.points.len());
        assert_eq!(r.points, normal.points);
        let rot = pose.rotation.to_rotation_matrix();
        let (ex, ey, ez) = (
            rot.matrix().column(0).into_owned(),
            rot.matrix().column(1).into_owned(),
            rot.matrix().column(2).into_owned(),
        );
        let n = face.normal();
        let o = pose.translation.vector;
        let (mut force, mut moment, mut total, mut first) =
            (Vector3::zeros(), Vector3::zeros(), 0.0, Vector2::zeros());
        for (q, p) in r.points.iter().enumerate() {
            let fnorm = -normal.loads[q] / n.dot(&ez);
            if fnorm == 0.0 {
                assert_eq!(r.loads[q], 0.0);
                continue;
            }
            let arm = ex * p.x + ey * p.y;
            let v = at(&pad_v, &(o + arm)) - at(&box_v, &(o + arm));
            let vt = v - n * v.dot(&n);
            let c = mu * fnorm / vt.norm().max(vreg);
            let f = -n * fnorm + vt * c;
            let load = -fnorm * n.dot(&ez) + c * vt.dot(&ez);
            assert!(
                (r.loads[q] - load).abs() <= 1e-12 * load.abs().max(1e-9),
                "load {q}"
            );
            force += f;
            moment += arm.cross(&f);
            total += load;
            first += p * load;
        }
        let rel = |a: Vector3<f64>, b: Vector3<f64>| (a - b).norm() / b.norm();
        let (ef, em) = (rel(r.force_on_box, force), rel(r.moment_on_box, moment));
        let en = (r.normal_force - total).abs() / total;
        let ec = (r.cop.unwrap() - first / total).norm() / R;
        println!(
            "depth {depth:+.0e} m, tip {:.0}°, {} points in contact: force {ef:.1e}, moment {em:.1e}, normal load {en:.1e}, CoP {ec:.1e} (relative, CoP / R)",
            tip.to_degrees(),
            r.active_points
        );
        assert!(ef < 1e-12 && em < 1e-12 && en < 1e-12 && ec < 1e-12);
    }
}
