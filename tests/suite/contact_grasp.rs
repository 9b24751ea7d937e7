//! Two-pad grasp requirement against hand-derived load sharing.

use clap::Parser;
use nalgebra::{Vector2, Vector3};
use padgrip::cli::{Cli, Command};
use padgrip::contact::Error;
use padgrip::contact::grasp::{self, GraspInput, GraspRequirement, GraspSettings};

const G: f64 = 9.81;

/// The `grip-force` set-up from command-line words.
fn setup(words: &[&str]) -> (GraspInput, GraspSettings) {
    let mut argv = vec!["padgrip", "grip-force"];
    argv.extend_from_slice(words);
    let cli = Cli::try_parse_from(argv).unwrap();
    let Command::GripForce(a) = cli.command else {
        panic!()
    };
    padgrip::cli::grip_force::build(&a).unwrap()
}

#[test]
fn centred_box_each_pad_carries_half_the_weight() {
    // m g split equally, friction along pad +y (up), no moment, no normal
    // share; uniform pressure: every rule gives (m g / 2)/μ.
    let (input, s) = setup(&["--mass", "0.2"]);
    let req = grasp::requirement(&input, &s).unwrap();
    let half = 0.2 * G / 2.0;
    for p in &req.pads {
        assert!(p.wrench.fx.abs() < 1e-12 && (p.wrench.fy - half).abs() < 1e-12);
        assert!(p.wrench.tau.abs() < 1e-14 && p.normal_share.abs() < 1e-12);
    }
    let expect = half / 0.8;
    for v in [
        req.squeeze.exact,
        req.squeeze.uniform_line,
        req.squeeze.cop_line.unwrap(),
        req.squeeze.ellipsoid,
        req.squeeze.edge,
    ] {
        assert!((v - expect).abs() < 1e-9 * expect, "{v} vs {expect}");
    }
}

#[test]
fn com_offset_gives_opposite_torsions() {
    // CoM dx forward: gravity moment about the grasp axis m g dx, half per
    // pad. Left pad normal −y: τ_left = +m g dx/2; right pad normal +y:
    // τ_right = −m g dx/2. Uniform line: f/μ + 3τ/(2μR).
    let (input, s) = setup(&["--mass", "0.2", "--com-offset", "0.02,0,0"]);
    let req = grasp::requirement(&input, &s).unwrap();
    let t = 0.2 * G * 0.02 / 2.0;
    assert!((req.pads[0].wrench.tau - t).abs() < 1e-12);
    assert!((req.pads[1].wrench.tau + t).abs() < 1e-12);
    let f = 0.2 * G / 2.0;
    let u = f / 0.8 + 1.5 * t / (0.8 * 0.025);
    assert!((req.squeeze.uniform_line - u).abs() < 1e-12 * u);
    // Centred CoP: both pads are mirror images; exact is the same for both.
    let (a, b) = (
        req.pads[0].normal_force.exact,
        req.pads[1].normal_force.exact,
    );
    assert!((a - b).abs() < 1e-9 * a);
}

#[test]
fn cop_side_decides_which_pad_limits() {
    // Same CoP (6.25 mm along pad x) on both pads: for the left pad it is on
    // the moment's side, for the right pad (x = world −x) it is opposed, so
    // the right pad needs more and the paper's cop-line is short for it.
    let (input, s) = setup(&[
        "--mass",
        "0.2",
        "--com-offset",
        "0.02,0,0",
        "--cop",
        "0.00625,0",
    ]);
    let req = grasp::requirement(&input, &s).unwrap();
    let (l, r) = (&req.pads[0].normal_force, &req.pads[1].normal_force);
    assert!(l.exact < r.exact);
    assert!(
        r.cop_line.unwrap() < r.exact,
        "paper short on the opposed pad"
    );
    assert!(
        l.cop_line.unwrap() > l.exact,
        "paper over-grips on the same-side pad"
    );
    assert_eq!(req.squeeze.exact, r.exact.max(l.exact));
}

#[test]
fn roll_puts_gravity_on_the_normals() {
    // Grasp rolled by φ about world x: per pad tangential m g cos φ / 2 and
    // normal share ∓ m g sin φ / 2 (upper pad presses less). Squeeze =
    // max_i (f_n,i − share_i) = (m g/2)(cos φ/μ + sin φ).
    let phi: f64 = 12f64.to_radians();
    let (input, s) = setup(&["--mass", "0.3", "--roll-deg", "12"]);
    let req = grasp::requirement(&input, &s).unwrap();
    let h = 0.3 * G / 2.0;
    assert!((req.pads[0].normal_share + h * phi.sin()).abs() < 1e-12);
    assert!((req.pads[1].normal_share - h * phi.sin()).abs() < 1e-12);
    let expect = h * (phi.cos() / 0.8 + phi.sin());
    assert!((req.squeeze.exact - expect).abs() < 1e-9 * expect);
    // Force balance in the world: Σ R_i (f_x, f_y, share) = −m g.
    let mut sum = Vector3::zeros();
    for (p, c) in req.pads.iter().zip(&input.pads) {
        sum += c.pose.rotation * Vector3::new(p.wrench.fx, p.wrench.fy, p.normal_share);
    }
    assert!((sum + input.gravity * 0.3).norm() < 1e-12);
}

#[test]
fn margins_scale_as_documented() {
    let (input, mut s) = setup(&[
        "--mass",
        "0.2",
        "--com-offset",
        "0.01,0,0.02",
        "--tilt-deg",
        "30",
        "--cop",
        "0.003,-0.002",
    ]);
    let base = grasp::requirement(&input, &s).unwrap();
    s.safety_factor = 1.5;
    let k = grasp::requirement(&input, &s).unwrap();
    assert!((k.squeeze.exact - 1.5 * base.squeeze.exact).abs() < 1e-9 * k.squeeze.exact);
    s.safety_factor = 1.0;
    s.mu_margin = 0.2;
    let m = grasp::requirement(&input, &s).unwrap();
    assert!((m.mu_effective - 0.64).abs() < 1e-15);
    let want = base.pads[1].normal_force.exact / 0.8;
    assert!((m.pads[1].normal_force.exact - want).abs() < 1e-9 * want);
    // Warm start from the previous answer: same result.
    let w = grasp::requirement_warm(
        &input,
        &s,
        [Some(m.pads[0].exact.twist), Some(m.pads[1].exact.twist)],
    )
    .unwrap();
    assert!((w.squeeze.exact - m.squeeze.exact).abs() < 1e-12 * m.squeeze.exact);
}

#[test]
fn bad_grasp_inputs() {
    let (mut input, s) = setup(&["--mass", "0.2"]);
    input.mass = -1.0;
    let e = grasp::requirement(&input, &s).unwrap_err();
    assert!(
        matches!(&e, Error::Negative { field, .. } if field == "mass"),
        "{e}"
    );
    let (mut input, s) = setup(&["--mass", "0.2"]);
    input.pads[1].cop = Vector2::new(0.0, 0.026);
    let e = grasp::requirement(&input, &s).unwrap_err();
    assert!(e.to_string().contains("pads[1].cop"), "{e}");
    let (mut input, s) = setup(&["--mass", "0.2"]);
    input.pads[1].pose = input.pads[0].pose; // same normal: not a squeeze
    let e = grasp::requirement(&input, &s).unwrap_err();
    assert!(matches!(e, Error::PadsNotOpposed { .. }), "{e}");
    let (input, mut s) = setup(&["--mass", "0.2"]);
    s.mu = 0.0;
    assert!(
        grasp::requirement(&input, &s)
            .unwrap_err()
            .to_string()
            .contains("mu")
    );
    s.mu = 0.8;
    s.safety_factor = 0.5;
    assert!(
        grasp::requirement(&input, &s)
            .unwrap_err()
            .to_string()
            .contains("safety_factor")
    );
}

#[test]
fn pure_moment_on_the_uniform_disk_needs_three_halves_tau_over_mu_r() {
    // Pure torsion about the centre of a uniform disk: the CoR is the
    // centre, h = |ω| ∫ p |r| dA = |ω| 2R/3, so f_n* = 3|τ|/(2μR); and the
    // field reports that moment as its symmetric radial moment.
    use padgrip::contact::{PressureField, Wrench, min_normal_force};
    let r = 0.025;
    let field = PressureField::from_cop(r, Vector2::zeros()).unwrap();
    assert_eq!(field.symmetric_radial_moment(), Some(2.0 * r / 3.0));
    for tau in [1e-3, -4e-3] {
        let m = min_normal_force(&field, &Wrench::new(0.0, 0.0, tau), 0.8, None).unwrap();
        let want = 1.5 * tau.abs() / (0.8 * r);
        assert!((m.f_n - want).abs() < 1e-9 * want, "{} vs {want}", m.f_n);
    }
    let off = PressureField::from_cop(r, Vector2::new(0.002, 0.0)).unwrap();
    assert_eq!(off.symmetric_radial_moment(), None);
}

/// The input with both pads turned by `rot` about the grasp centre, and the
/// CoM moved by `dc`.
fn turned(input: &GraspInput, rot: nalgebra::UnitQuaternion<f64>, dc: Vector3<f64>) -> GraspInput {
    let o = (input.pads[0].pose.translation.vector + input.pads[1].pose.translation.vector) / 2.0;
    let mut out = *input;
    for p in &mut out.pads {
        let t = o + rot * (p.pose.translation.vector - o);
        p.pose = nalgebra::Isometry3::from_parts(t.into(), rot * p.pose.rotation);
    }
    out.com = o + rot * (input.com - o) + dc;
    out
}

#[test]
fn prepared_requirement_is_the_requirement_and_its_bound_holds() {
    use padgrip::contact::rules::Method;
    let (input, s) = setup(&["--mass", "0.3", "--com-offset", "0.01,0.005,0.02"]);
    let rot = |x: f64, y: f64, z: f64| nalgebra::UnitQuaternion::from_euler_angles(x, y, z);
    // Three grasps along a turning, shifting path; the middle one bounded
    // from the other two for several weights (the bound is rigorous for any
    // λ in [0, 1]), and tight when both neighbours are the grasp itself.
    let path = [
        turned(&input, rot(0.0, 0.0, 0.0), Vector3::zeros()),
        turned(
            &input,
            rot(0.10, -0.05, 0.3),
            Vector3::new(0.002, 0.0, -0.004),
        ),
        turned(
            &input,
            rot(0.25, -0.02, 0.7),
            Vector3::new(0.0, 0.006, 0.003),
        ),
        turned(
            &input,
            rot(-0.2, 0.15, -0.4),
            Vector3::new(-0.01, 0.0, 0.01),
        ),
    ];
    let (prep, fin) = prepared_and_finished(&path, &s);
    for (i, (p, f)) in path.iter().zip(&fin).enumerate() {
        // Same operations as requirement: the same numbers to the bit.
        assert_eq!(&grasp::requirement(p, &s).unwrap(), f, "grasp {i}");
        for m in [
            Method::UniformLine,
            Method::CopLine,
            Method::Ellipsoid,
            Method::Edge,
        ] {
            assert_eq!(prep[i].rule_squeeze(m), f.squeeze.get(m), "{m:?}");
        }
        assert_eq!(prep[i].rule_squeeze(Method::Exact), None);
        let tight = prep[i]
            .squeeze_exact_bound((&prep[i], f), (&prep[i], f), 0.4)
            .unwrap();
        assert!((tight - f.squeeze.exact).abs() < 1e-12 * f.squeeze.exact);
    }
    for x in 0..path.len() {
        for a in 0..path.len() {
            for b in 0..path.len() {
                for lambda in [0.0, 0.25, 0.5, 0.9, 1.0] {
                    let ub = prep[x]
                        .squeeze_exact_bound((&prep[a], &fin[a]), (&prep[b], &fin[b]), lambda)
                        .unwrap();
                    let exact = fin[x].squeeze.exact;
                    assert!(
                        ub >= exact * (1.0 - 1e-12),
                        "{x} from {a},{b} at {lambda}: {ub} < {exact}"
                    );
                }
            }
        }
    }
    assert!(
        prep[1]
            .squeeze_exact_bound((&prep[0], &fin[0]), (&prep[2], &fin[2]), 1.5)
            .is_none()
    );
    // Not the uniform disk: no bound.
    let mut off = path[1];
    off.pads[0].cop = Vector2::new(0.002, 0.001);
    let po = grasp::prepare(&off, &s).unwrap();
    let fo = po.finish(&s, [None, None]).unwrap();
    assert!(
        po.squeeze_exact_bound((&po, &fo), (&po, &fo), 0.5)
            .is_none()
    );
    // The refusals are prepare's.
    let mut bad = path[0];
    bad.pads[1].pose = bad.pads[0].pose;
    assert!(matches!(
        grasp::prepare(&bad, &s).unwrap_err(),
        Error::PadsNotOpposed { .. }
    ));
}

#[test]
fn exact_envelope_bounds_the_squeeze_from_finished_requirements() {
    use padgrip::contact::grasp::ExactEnvelope;
    let (input, s) = setup(&["--mass", "0.3", "--com-offset", "0.01,0.005,0.02"]);
    let rot = |x: f64, y: f64, z: f64| nalgebra::UnitQuaternion::from_euler_angles(x, y, z);
    let path: Vec<_> = (0..12)
        .map(|i| {
            let t = i as f64 / 11.0;
            turned(
                &input,
                rot(0.3 * t, -0.1 * t * t, 0.8 * t - 0.2),
                Vector3::new(0.01 * t, -0.004 * t, 0.006 * t * t),
            )
        })
        .collect();
    let (prep, fin) = prepared_and_finished(&path, &s);
    let mut env = ExactEnvelope::new();
    assert!(env.is_empty() && env.squeeze_bound(&prep[0]).is_none());
    // Finish every third; every requirement whose torsion ratio is within
    // the points' range is bounded, from above, and tightly at the points.
    for i in (0..path.len()).step_by(3) {
        env.add(&prep[i], &fin[i]);
    }
    assert!(env.len() >= 2);
    let mut bounded = 0;
    for (i, (p, f)) in prep.iter().zip(&fin).enumerate() {
        if let Some(b) = env.squeeze_bound(p) {
            bounded += 1;
            assert!(
                b >= f.squeeze.exact * (1.0 - 1e-12),
                "{i}: {b} < {}",
                f.squeeze.exact
            );
            if i % 3 == 0 {
                assert!(
                    (b - f.squeeze.exact).abs() <= 1e-12 * f.squeeze.exact,
                    "{i}"
                );
            }
        }
    }
    assert!(bounded > path.len() / 3, "{bounded}");
    // A pure force: Φ(0) = 1/μ is a point from the start, so a grasp with no
    // torsion is bounded by the first added requirement alone, exactly.
    let (flat, s0) = setup(&["--mass", "0.2"]);
    let pf = grasp::prepare(&flat, &s0).unwrap();
    let ff = pf.finish(&s0, [None, None]).unwrap();
    let mut e0 = ExactEnvelope::new();
    e0.add(&pf, &ff);
    let b = e0.squeeze_bound(&pf).unwrap();
    assert!((b - ff.squeeze.exact).abs() <= 1e-12 * ff.squeeze.exact);
    // Another μ: no bound.
    let mut s1 = s0;
    s1.mu = 0.5;
    assert!(
        e0.squeeze_bound(&grasp::prepare(&flat, &s1).unwrap())
            .is_none()
    );
}

/// Each input prepared, and each preparation finished cold.
fn prepared_and_finished(
    path: &[GraspInput],
    s: &GraspSettings,
) -> (Vec<grasp::Prepared>, Vec<GraspRequirement>) {
    let prep: Vec<_> = path.iter().map(|i| grasp::prepare(i, s).unwrap()).collect();
    let fin = prep
        .iter()
        .map(|p| p.finish(s, [None, None]).unwrap())
        .collect();
    (prep, fin)
}
