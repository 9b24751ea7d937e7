//! Exact minimum normal force: brute force, optimality, warm starts, the
//! paper's rules against it, bad inputs.

use crate::support::cases;
use nalgebra::Vector2;
use padgrip::contact::minimum::{
    MinSettings, brute_force_normal_force, min_normal_force_by_quadrature,
};
use padgrip::contact::wrench::QuadSettings;
use padgrip::contact::{
    Error, PressureField, Twist, Wrench, friction_wrench, min_normal_force, rules,
};

const R: f64 = 0.025;
const MU: f64 = 0.8;

fn cases() -> Vec<(PressureField, Wrench)> {
    let lin = PressureField::linear(R, Vector2::new(0.25 * R, 0.0)).unwrap();
    let lin2 = PressureField::linear(R, Vector2::new(-0.08 * R, 0.15 * R)).unwrap();
    let uni = PressureField::uniform(R).unwrap();
    let clip = PressureField::clipped(R, Vector2::new(0.0, 0.6 * R)).unwrap();
    let pts = PressureField::sampled(
        R,
        vec![
            Vector2::new(0.0, 0.0),
            Vector2::new(0.02, 0.0),
            Vector2::new(-0.01, 0.015),
            Vector2::new(-0.01, -0.02),
        ],
        vec![1.0, 0.5, 2.0, 0.7],
    )
    .unwrap();
    vec![
        (lin.clone(), Wrench::new(0.0, 1.0, -0.3 * R)),
        (lin.clone(), Wrench::new(0.0, 1.0, 0.4 * R)),
        (lin, Wrench::new(0.3, -0.8, 0.05 * R)),
        (lin2, Wrench::new(-0.5, 0.7, 0.2 * R)),
        (uni.clone(), Wrench::new(0.0, 1.0, 0.6 * R)),
        (uni, Wrench::new(0.0, 0.0, 1.0)),
        (clip.clone(), Wrench::new(0.0, 1.0, 0.0)),
        (clip, Wrench::new(0.4, 0.2, -0.3 * R)),
        (pts, Wrench::new(0.2, 1.0, 0.2 * R)),
    ]
}

#[test]
fn exact_never_below_brute_force_and_within_1e4() {
    // Brute force: max of (w·η)/(μ h(η)) over 1e5 unit twists (a lower bound
    // of the true maximum). Newton must reach at least it, and not exceed it
    // by more than the lattice's resolution (1e-4 relative).
    for (f, w) in cases() {
        let exact = min_normal_force(&f, &w, MU, None).unwrap();
        assert!(exact.converged);
        let brute = brute_force_normal_force(&f, &w, MU, 100_000).unwrap();
        assert!(
            exact.f_n >= brute * (1.0 - 1e-12),
            "{:?} {w:?}: exact {} < brute {brute}",
            f.kind(),
            exact.f_n
        );
        assert!(
            (exact.f_n - brute) / brute < 1e-4,
            "{:?} {w:?}: exact {} vs brute {brute}",
            f.kind(),
            exact.f_n
        );
    }
}

#[test]
fn slip_twist_produces_the_required_wrench() {
    // Optimality: at f_n*, the object sliding with the slip twist meets
    // friction exactly equal to the required wrench (w = −μ f_n* ∇h(−η*)).
    for (f, w) in cases() {
        let m = min_normal_force(&f, &w, MU, None).unwrap();
        let got = friction_wrench(&f, &m.twist, MU, m.f_n);
        let scale = w.force_norm() + w.tau.abs() / R;
        assert!((got.fx - w.fx).abs() < 1e-8 * scale, "{got:?} vs {w:?}");
        assert!((got.fy - w.fy).abs() < 1e-8 * scale, "{got:?} vs {w:?}");
        assert!(
            (got.tau - w.tau).abs() < 1e-8 * scale * R,
            "{got:?} vs {w:?}"
        );
        if let Some(c) = m.cor {
            let t = m.twist;
            // CoR: where v + ω ẑ×r = 0.
            assert!((t.vx - t.omega * c[1]).abs() < 1e-12 && (t.vy + t.omega * c[0]).abs() < 1e-12);
        }
    }
}

#[test]
fn uniform_closed_form_limits() {
    // Pure force on the uniform field: f_n* = |f|/μ (translation); pure
    // moment: τ/(⅔ μ R); slip is a translation against the force / a rotation
    // about the centre.
    let f = PressureField::uniform(R).unwrap();
    let m = min_normal_force(&f, &Wrench::new(0.3, 0.4, 0.0), MU, None).unwrap();
    assert!((m.f_n - 0.5 / MU).abs() < 1e-9 * m.f_n);
    assert!(m.twist.omega.abs() < 1e-9 / R);
    assert!((m.twist.vx + 0.6).abs() < 1e-9 && (m.twist.vy + 0.8).abs() < 1e-9);
    let tau = 0.01;
    let m = min_normal_force(&f, &Wrench::new(0.0, 0.0, tau), MU, None).unwrap();
    let expect = tau / (2.0 / 3.0 * MU * R);
    assert!((m.f_n - expect).abs() < 1e-9 * expect);
    let c = m.cor.unwrap();
    assert!(c[0].abs() < 1e-9 * R && c[1].abs() < 1e-9 * R);
    // A zero wrench needs no force.
    let z = min_normal_force(&f, &Wrench::new(0.0, 0.0, 0.0), MU, None).unwrap();
    assert_eq!(z.f_n, 0.0);
}

#[test]
fn point_contacts() {
    // One point force at (0.01, 0): friction f_y = 1 needs τ = x f_y = 0.01
    // exactly (then f_n = 1/μ); any other moment, or pure torsion, cannot be
    // carried at all.
    let one = PressureField::sampled(R, vec![Vector2::new(0.01, 0.0)], vec![1.0]).unwrap();
    let m = min_normal_force(&one, &Wrench::new(0.0, 1.0, 0.01), MU, None).unwrap();
    assert!((m.f_n - 1.0 / MU).abs() < 1e-12);
    for w in [Wrench::new(0.0, 0.0, 0.01), Wrench::new(0.0, 1.0, 0.0)] {
        let m = min_normal_force(&one, &w, MU, None).unwrap();
        assert!(m.f_n.is_infinite(), "{w:?}: {}", m.f_n);
    }
    // Two equal points at (±0.01, 0): (f_y, τ) = (1, 0.01) must come from the
    // +x point alone (f₁ + f₂ = 1, 0.01 (f₁ − f₂) = 0.01), which carries
    // μ f_n / 2: f_n = 2/μ. Pure torsion τ = 0.01 (f₁ = −f₂ = 1/2): f_n = 1/μ.
    let two = PressureField::sampled(
        R,
        vec![Vector2::new(0.01, 0.0), Vector2::new(-0.01, 0.0)],
        vec![1.0, 1.0],
    )
    .unwrap();
    let m = min_normal_force(&two, &Wrench::new(0.0, 1.0, 0.01), MU, None).unwrap();
    assert!((m.f_n - 2.0 / MU).abs() < 1e-9, "{}", m.f_n);
    let m = min_normal_force(&two, &Wrench::new(0.0, 0.0, 0.01), MU, None).unwrap();
    assert!((m.f_n - 1.0 / MU).abs() < 1e-9, "{}", m.f_n);
}

#[test]
fn warm_start_gives_the_same_answer() {
    for (f, w) in cases() {
        let cold = min_normal_force(&f, &w, MU, None).unwrap();
        let w2 = Wrench::new(w.fx * 1.01, w.fy * 0.99, w.tau * 1.02);
        let c2 = min_normal_force(&f, &w2, MU, None).unwrap();
        let warm = min_normal_force(&f, &w2, MU, Some(cold.twist)).unwrap();
        assert!((warm.f_n - c2.f_n).abs() < 1e-12 * c2.f_n);
        // A useless warm start (opposite direction) falls back to cold.
        let bad = Twist::new(-cold.twist.vx, -cold.twist.vy, -cold.twist.omega);
        let m = min_normal_force(&f, &w, MU, Some(bad)).unwrap();
        assert!((m.f_n - cold.f_n).abs() < 1e-12 * cold.f_n);
    }
}

/// The uniform disk's closed form (`contact::uniform`) against the general
/// Newton on quadratures, over force directions, moment signs and CoR
/// distances from the centre (pure torsion) to 10⁴ R (nearly pure force):
/// f_n to 1e-13 relative (measured: 1.5e-15 at most), the slip twist to
/// 1e-7, each with and without a warm start.
#[test]
fn uniform_disk_closed_form_matches_the_quadrature() {
    let field = PressureField::uniform(R).unwrap();
    let settings = MinSettings::default();
    cases::check(
        "uniform_disk_closed_form_matches_the_quadrature",
        200,
        |g| {
            let angle = g.f64_in(-3.2, 3.2);
            let f = g.f64_in(0.01, 5.0);
            // |τ|/(|f| R) from 1e-4 (CoR ~2500 R away) to 1e3 (CoR ~1e-3 R).
            let ratio = 10f64.powf(g.f64_in(-4.0, 3.0));
            let sign = if g.f64_in(-1.0, 1.0) < 0.0 { -1.0 } else { 1.0 };
            let mu = g.f64_in(0.2, 1.5);
            let w = Wrench::new(f * angle.cos(), f * angle.sin(), sign * ratio * f * R);
            let closed = min_normal_force(&field, &w, mu, None).unwrap();
            let quad = min_normal_force_by_quadrature(&field, &w, mu, None, &settings).unwrap();
            assert!(closed.converged && quad.converged);
            assert!(
                (closed.f_n - quad.f_n).abs() < 1e-13 * quad.f_n,
                "{w:?}: closed {} quadrature {}",
                closed.f_n,
                quad.f_n
            );
            let (a, b) = (closed.twist, quad.twist);
            let dt = (a.vx - b.vx)
                .hypot(a.vy - b.vy)
                .hypot(R * (a.omega - b.omega));
            assert!(dt < 1e-7, "{w:?}: twist {a:?} vs {b:?}");
            // Warm from a nearby wrench's answer: the same f_n.
            let w2 = Wrench::new(w.fx * 1.05, w.fy * 0.97, w.tau * 1.1);
            let near = min_normal_force(&field, &w2, mu, None).unwrap();
            let warm = min_normal_force(&field, &w, mu, Some(near.twist)).unwrap();
            assert!(warm.converged);
            assert!((warm.f_n - closed.f_n).abs() < 1e-14 * closed.f_n);
        },
    );
}

/// Warm starts that are poor guesses: a previous answer to a nearly pure
/// force (CoR up to 1e25 R away) or a nearly pure moment, used for queries
/// near the rim. Each still converges to the cold answer (1e-14) in at most
/// as many evaluations as cold plus two.
#[test]
fn uniform_disk_survives_far_warm_starts() {
    let field = PressureField::uniform(R).unwrap();
    let settings = MinSettings::default();
    for prev in [1e-3, 1e-10, 1e-18, 1e-25, 1e3, 1e10, 1e25] {
        let old = min_normal_force(&field, &Wrench::new(0.0, 1.0, prev * R), MU, None).unwrap();
        for ratio in [0.05, 0.3, 1.0 / 3.0, 0.5, 5.0] {
            for sign in [1.0, -1.0] {
                let w = Wrench::new(0.2, 0.9, sign * ratio * 0.9220 * R);
                let cold = min_normal_force(&field, &w, MU, None).unwrap();
                let warm = min_normal_force(&field, &w, MU, Some(old.twist)).unwrap();
                let quad = min_normal_force_by_quadrature(&field, &w, MU, None, &settings).unwrap();
                assert!(
                    cold.converged && warm.converged,
                    "prev {prev} ratio {ratio}"
                );
                assert!(
                    (warm.f_n - cold.f_n).abs() < 1e-14 * cold.f_n,
                    "prev {prev} ratio {ratio}: warm {} cold {}",
                    warm.f_n,
                    cold.f_n
                );
                assert!((cold.f_n - quad.f_n).abs() < 1e-13 * quad.f_n);
                assert!(
                    warm.evaluations <= cold.evaluations + 2,
                    "prev {prev} ratio {ratio}: {} evaluations warm, {} cold",
                    warm.evaluations,
                    cold.evaluations
                );
            }
        }
    }
}

/// Extreme wrenches on the uniform disk: |τ|/(|f| R) from 1e-300 to 1e300,
/// subnormal forces and moments, forces of 1e-300 and 1e300 N. The answer
/// is finite, converged, its slip twist normalised (1e-12), and equal to
/// the pure-force |f|/μ or pure-moment 3|τ|/(2μR) limit to 1e-14 once the
/// other part is below 1e-8 of it (the limit surface is smooth there, so
/// the correction is second order).
#[test]
fn uniform_disk_handles_extreme_wrenches() {
    let field = PressureField::uniform(R).unwrap();
    let check = |w: Wrench| {
        let m = min_normal_force(&field, &w, MU, None).unwrap();
        let t = m.twist;
        let norm = t.vx.hypot(t.vy).hypot(R * t.omega);
        assert!(m.f_n.is_finite() && m.converged, "{w:?}: {m:?}");
        assert!((norm - 1.0).abs() < 1e-12, "{w:?}: twist {t:?}");
        let (f, tau) = (w.force_norm(), w.tau.abs());
        let ratio = (tau / R) / f;
        if ratio < 1e-8 {
            let limit = f / MU;
            assert!(
                (m.f_n - limit).abs() <= 1e-14 * limit,
                "{w:?}: {} vs {limit}",
                m.f_n
            );
        } else if ratio > 1e8 {
            let limit = 3.0 * tau / (2.0 * MU * R);
            assert!(
                (m.f_n - limit).abs() <= 1e-14 * limit,
                "{w:?}: {} vs {limit}",
                m.f_n
            );
        }
        m
    };
    for e in (-300..=300).step_by(25) {
        let ratio = 10f64.powi(e);
        check(Wrench::new(0.6, -0.8, ratio * R));
        check(Wrench::new(0.6, -0.8, -ratio * R));
    }
    check(Wrench::new(5e-324, 0.0, 0.01));
    check(Wrench::new(1e-300, 0.0, 1e10));
    check(Wrench::new(1.0, 0.0, 5e-324));
    check(Wrench::new(1e3, 0.0, 1e-305));
    check(Wrench::new(1e300, 0.0, 0.5 * 1e300 * R));
    check(Wrench::new(1e-300, 0.0, 0.5 * 1e-300 * R));
    // The magnitude does not change the answer's scale: f_n is homogeneous.
    let a = check(Wrench::new(0.3, 0.4, 0.2 * R));
    let b = check(Wrench::new(0.3e200, 0.4e200, 0.2e200 * R));
    assert!((b.f_n / 1e200 - a.f_n).abs() < 1e-14 * a.f_n);
}

#[test]
fn f_n_star_is_resolution_independent() {
    let fine = MinSettings {
        quad: QuadSettings {
            gauss_points: 30,
            max_panel: 0.05,
            first_panel: 0.25,
            far_ratio: 20.0,
            far_points: 30,
        },
        ..MinSettings::default()
    };
    // By quadrature for every field (min_normal_force_with solves the
    // uniform disk in closed form, which has no resolution).
    for (f, w) in cases() {
        let a = min_normal_force_by_quadrature(&f, &w, MU, None, &MinSettings::default()).unwrap();
        let b = min_normal_force_by_quadrature(&f, &w, MU, None, &fine).unwrap();
        assert!(
            (a.f_n - b.f_n).abs() < 1e-11 * a.f_n,
            "{} vs {}",
            a.f_n,
            b.f_n
        );
    }
}

#[test]
fn paper_claim_b_n_inside_is_false() {
    // B_n (f = 0) must be outside: the exact f_n* of the wrench (0, 0, B_n)
    // exceeds f_n for every CoP offset above zero.
    for frac in [0.01, 0.05, 0.1, 0.15, 0.2, 0.25] {
        let p = frac * R;
        let f = PressureField::linear(R, Vector2::new(p, 0.0)).unwrap();
        let (_, tb) = rules::point_b_n(MU, 1.0, R, p);
        let m = min_normal_force(&f, &Wrench::new(0.0, 0.0, tb), MU, None).unwrap();
        assert!(m.f_n > 1.0 + 1e-6, "frac {frac}: f_n* {}", m.f_n);
    }
    // And at p = 0 B_0 = ⅔ μ f_n R is exactly on the curve.
    let f = PressureField::uniform(R).unwrap();
    let (_, tb) = rules::point_b_n(MU, 1.0, R, 0.0);
    let m = min_normal_force(&f, &Wrench::new(0.0, 0.0, tb), MU, None).unwrap();
    assert!((m.f_n - 1.0).abs() < 1e-9);
}

/// Documented case: CoP 0.25 R along +x, friction along +y (f > 0), so a
/// moment on the CoP's side is τ > 0. With the moment opposed (τ ≤ 0) the
/// paper's CoP control line asks for less than the exact minimum: it would
/// let the box slip. This is the property, not a bug.
#[test]
fn paper_line_is_short_for_opposed_moment() {
    cases::check("paper_line_is_short_for_opposed_moment", 64, |g| {
        let (f, ratio, mu) = (g.f64_in(0.05, 5.0), g.f64_in(0.0, 2.0), g.f64_in(0.2, 1.5));
        let p = 0.25 * R;
        let field = PressureField::linear(R, Vector2::new(p, 0.0)).unwrap();
        let tau = -ratio * f * R;
        let exact = min_normal_force(&field, &Wrench::new(0.0, f, tau), mu, None).unwrap();
        let paper = rules::cop_line(f, tau.abs(), mu, R, p).unwrap();
        assert!(paper < exact.f_n, "paper {} exact {}", paper, exact.f_n);
    });
}

/// Exact f_n* scales linearly with the wrench and with 1/μ.
#[test]
fn exact_is_homogeneous() {
    cases::check("exact_is_homogeneous", 64, |g| {
        let (fx, fy, t) = (
            g.f64_in(-1.0, 1.0),
            g.f64_in(-1.0, 1.0),
            g.f64_in(-1.0, 1.0),
        );
        let k = g.f64_in(0.1, 10.0);
        if fx.abs() + fy.abs() + t.abs() <= 1e-3 {
            return;
        }
        let field = PressureField::linear(R, Vector2::new(0.1 * R, -0.05 * R)).unwrap();
        let w = Wrench::new(fx, fy, t * R);
        let a = min_normal_force(&field, &w, MU, None).unwrap();
        let b = min_normal_force(
            &field,
            &Wrench::new(k * fx, k * fy, k * t * R),
            MU / 2.0,
            None,
        )
        .unwrap();
        assert!(
            (b.f_n - 2.0 * k * a.f_n).abs() < 1e-9 * b.f_n,
            "{} vs 2k·{}",
            b.f_n,
            a.f_n
        );
    });
}

#[test]
fn bad_inputs_name_the_parameter() {
    let e = PressureField::uniform(0.0).unwrap_err();
    assert!(
        matches!(&e, Error::OutOfRange { field, .. } if field == "radius"),
        "{e}"
    );
    let e = PressureField::uniform(-1.0).unwrap_err();
    assert!(e.to_string().contains("radius"));
    let e = PressureField::from_cop(R, Vector2::new(0.03, 0.0)).unwrap_err();
    assert!(matches!(e, Error::CopOutsidePad { .. }), "{e}");
    let e = PressureField::from_cop(R, Vector2::new(f64::NAN, 0.0)).unwrap_err();
    assert!(e.to_string().contains("cop.x"), "{e}");
    let e = PressureField::linear(R, Vector2::new(0.3 * R, 0.0)).unwrap_err();
    assert!(e.to_string().contains("R/4"), "{e}");
    let f = PressureField::uniform(R).unwrap();
    for mu in [0.0, -0.5, f64::NAN] {
        let e = min_normal_force(&f, &Wrench::new(1.0, 0.0, 0.0), mu, None).unwrap_err();
        assert!(e.to_string().starts_with("mu "), "{e}");
    }
    let e = min_normal_force(&f, &Wrench::new(1.0, f64::NAN, 0.0), MU, None).unwrap_err();
    assert!(e.to_string().contains("wrench.fy"), "{e}");
    let e = PressureField::sampled(R, vec![Vector2::zeros()], vec![-1.0]).unwrap_err();
    assert!(e.to_string().contains("forces[0]"), "{e}");
    let e = padgrip::contact::limit_curve::limit_curve(&f, MU, -2.0, 36, &MinSettings::default())
        .unwrap_err();
    assert!(
        matches!(&e, Error::Negative { field, .. } if field == "normal_force"),
        "{e}"
    );
}
