//! Signed distances against closed forms and parry, and the collision
//! gradient against finite differences on robots/nao.yaml.

use nalgebra::Vector3;
use padgrip::robot::Robot;
use padgrip::robot::collision::{capsule_capsule, closest_points_segments};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn v(x: f64, y: f64, z: f64) -> Vector3<f64> {
    Vector3::new(x, y, z)
}

const TOL: f64 = 1e-14;

#[test]
fn separated_parallel_capsules() {
    // Two parallel cores 0.5 apart along y: d = 0.5 - 0.1 - 0.15 = 0.25,
    // normal +y.
    let (d, pa, pb, n) = capsule_capsule(
        &v(0., 0., 0.),
        &v(1., 0., 0.),
        0.1,
        &v(0., 0.5, 0.),
        &v(1., 0.5, 0.),
        0.15,
    );
    assert!((d - 0.25).abs() < TOL);
    assert!((n - v(0., 1., 0.)).norm() < TOL);
    assert!((pa.y - 0.1).abs() < TOL && (pb.y - 0.35).abs() < TOL);
    assert!((n.dot(&(pb - pa)) - d).abs() < TOL);
}

#[test]
fn crossing_capsules_at_a_height() {
    // Core 1 along x through the origin, core 2 along y at height 0.3,
    // crossing above it: closest points (0,0,0) and (0,0,0.3):
    // d = 0.3 - 0.05 - 0.07, witness points (0,0,0.05) and (0,0,0.23).
    let (d, pa, pb, n) = capsule_capsule(
        &v(-1., 0., 0.),
        &v(1., 0., 0.),
        0.05,
        &v(0., -1., 0.3),
        &v(0., 1., 0.3),
        0.07,
    );
    assert!((d - 0.18).abs() < TOL);
    assert!((pa - v(0., 0., 0.05)).norm() < TOL);
    assert!((pb - v(0., 0., 0.23)).norm() < TOL);
    assert!((n - v(0., 0., 1.)).norm() < TOL);
}

#[test]
fn touching_and_penetrating_capsules() {
    // Offset equal to the radius sum: d = 0. Offset 0.1 with radii summing
    // to 0.25: d = -0.15 (penetration depth 0.15).
    let (d, ..) = capsule_capsule(
        &v(0., 0., 0.),
        &v(1., 0., 0.),
        0.1,
        &v(0., 0.25, 0.),
        &v(1., 0.25, 0.),
        0.15,
    );
    assert!(d.abs() < TOL);
    let (d, pa, pb, n) = capsule_capsule(
        &v(0., 0., 0.),
        &v(1., 0., 0.),
        0.1,
        &v(0., 0.1, 0.),
        &v(1., 0.1, 0.),
        0.15,
    );
    assert!((d + 0.15).abs() < TOL);
    assert!((n.dot(&(pb - pa)) - d).abs() < TOL);
}

#[test]
fn coincident_cores_give_minus_radius_sum() {
    // Identical cores: distance is -(r1 + r2) exactly, the normal is a unit
    // vector perpendicular to the core.
    let a = v(0.1, -0.2, 0.3);
    let b = v(0.4, 0.1, 0.2);
    let (d, _, _, n) = capsule_capsule(&a, &b, 0.02, &a, &b, 0.03);
    assert!((d + 0.05).abs() < TOL);
    assert!((n.norm() - 1.0).abs() < TOL);
    assert!(n.dot(&(b - a)).abs() < 1e-12);
    // Crossing cores (intersecting at a point): also -(r1 + r2).
    let (d, _, _, n) = capsule_capsule(
        &v(-1., 0., 0.),
        &v(1., 0., 0.),
        0.02,
        &v(0., -1., 0.),
        &v(0., 1., 0.),
        0.03,
    );
    assert!((d + 0.05).abs() < TOL);
    assert!((n.abs() - v(0., 0., 1.)).norm() < TOL);
}

#[test]
fn collinear_and_degenerate_segments() {
    // Collinear cores end to end with a 0.2 gap; spheres (zero-length cores).
    let (d, ..) = capsule_capsule(
        &v(0., 0., 0.),
        &v(1., 0., 0.),
        0.05,
        &v(1.2, 0., 0.),
        &v(2., 0., 0.),
        0.05,
    );
    assert!((d - 0.1).abs() < TOL);
    let c = v(0.3, 0.4, 0.0);
    let (d, ..) = capsule_capsule(&Vector3::zeros(), &Vector3::zeros(), 0.1, &c, &c, 0.2);
    assert!((d - 0.2).abs() < TOL); // |c| = 0.5
    // Point against segment interior.
    let (c1, c2) = closest_points_segments(
        &v(0.5, 1., 0.),
        &v(0.5, 1., 0.),
        &v(0., 0., 0.),
        &v(1., 0., 0.),
    );
    assert!((c1 - v(0.5, 1., 0.)).norm() < TOL && (c2 - v(0.5, 0., 0.)).norm() < TOL);
}

/// Independent reference: the distance from a point moving along segment A
/// to the convex segment B is a convex function of the position along A, so
/// a ternary search finds its minimum to machine precision.
fn reference_segment_distance(
    a0: &Vector3<f64>,
    a1: &Vector3<f64>,
    b0: &Vector3<f64>,
    b1: &Vector3<f64>,
) -> f64 {
    let f = |s: f64| {
        let p = a0 + (a1 - a0) * s;
        let db = b1 - b0;
        let t = ((p - b0).dot(&db) / db.dot(&db)).clamp(0.0, 1.0);
        (p - (b0 + db * t)).norm()
    };
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for _ in 0..200 {
        let m1 = lo + (hi - lo) / 3.0;
        let m2 = hi - (hi - lo) / 3.0;
        if f(m1) < f(m2) { hi = m2 } else { lo = m1 }
    }
    f(0.5 * (lo + hi)).min(f(0.0)).min(f(1.0))
}

#[test]
fn closed_form_agrees_with_reference_and_parry_on_random_capsules() {
    use parry3d_f64::math::{Pose, Vector};
    use parry3d_f64::shape::Capsule;
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut r3 = |s: f64| {
        v(
            rng.random_range(-s..s),
            rng.random_range(-s..s),
            rng.random_range(-s..s),
        )
    };
    let mut worst_parry = 0.0f64;
    for k in 0..400 {
        // Half the cases overlap (cores 0.1 apart on average), half are apart.
        let off = if k % 2 == 0 { 0.3 } else { 0.05 };
        let (a0, a1, b0, b1) = (
            r3(0.1),
            r3(0.1),
            r3(0.1) + v(off, 0., 0.),
            r3(0.1) + v(off, 0., 0.),
        );
        let (d, ..) = capsule_capsule(&a0, &a1, 0.02, &b0, &b1, 0.03);
        let reference = reference_segment_distance(&a0, &a1, &b0, &b1) - 0.05;
        assert!(
            (d - reference).abs() < 1e-12,
            "closed form {d} vs reference {reference}"
        );
        if d > 1e-3 {
            let pv = |x: Vector3<f64>| Vector::new(x.x, x.y, x.z);
            let ca = Capsule::new(pv(a0), pv(a1), 0.02);
            let cb = Capsule::new(pv(b0), pv(b1), 0.03);
            let dp = parry3d_f64::query::distance(&Pose::IDENTITY, &ca, &Pose::IDENTITY, &cb)
                .unwrap()
                .distance;
            worst_parry = worst_parry.max((d - dp).abs());
        }
    }
    // parry's GJK stops at a relative tolerance: measured up to ~2.5e-6 m
    // off on these capsules, which is why capsule pairs bypass it.
    assert!(worst_parry < 1e-5, "parry differs by {worst_parry}");
}

fn nao() -> Robot {
    Robot::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/robots/nao.yaml"
    )))
    .unwrap()
}

#[test]
fn collision_gradient_equals_central_differences() {
    // ∂d/∂q = nᵀ(J_b(p_b) − J_a(p_a)) against (d(q+h e_i) − d(q−h e_i))/2h.
    // Capsule pairs are exact to rounding (tolerance 1e-6 with h = 1e-6).
    // Pairs through parry's GJK carry its stopping tolerance (relative
    // sqrt(10·eps) ≈ 5e-8, i.e. ~2e-9 m here), which with h = 1e-5 would be
    // 2e-4 of finite-difference noise: they use h = 1e-4 (noise ~2e-5,
    // truncation ~h²·|d'''| < 1e-6). Their witness points and normal come
    // from GJK and are good to ~1e-4 (a distance error δ leaves the normal
    // off by ~sqrt(2δ/d)), so the gradient is checked to 1e-3 (measured
    // worst: 5.6e-4, printed by this test). Configurations where the
    // closest shape pair of a link pair switches inside ±h are skipped
    // (the distance is not differentiable there).
    let r = nao();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut ws = r.workspace();
    let mut grad = vec![0.0; r.dof()];
    let mut dists = Vec::new();
    let mut compared = 0;
    let mut worst = 0.0f64;
    for _ in 0..40 {
        let q: Vec<f64> = (0..r.dof())
            .map(|i| rng.random_range(r.lower[i]..=r.upper[i]))
            .collect();
        r.fk(&q, &mut ws).unwrap();
        r.distances(&ws, &mut dists);
        for d in dists.clone() {
            r.distance_gradient(&ws, &d, &mut grad);
            let a = &r.tree.links[d.link_a].shapes;
            let b = &r.tree.links[d.link_b].shapes;
            let capsules = a.len() == 1
                && b.len() == 1
                && matches!(a[0], padgrip::robot::Shape::Capsule { .. })
                && matches!(b[0], padgrip::robot::Shape::Capsule { .. });
            let (h, tol) = if capsules { (1e-6, 1e-6) } else { (1e-4, 1e-3) };
            for i in 0..r.dof() {
                let eval = |dq: f64, ws: &mut padgrip::robot::Workspace| {
                    let mut qq = q.clone();
                    qq[i] += dq;
                    r.fk(&qq, ws).unwrap();
                    r.collision.distance(&ws.frames, d.pair)
                };
                let dp = eval(h, &mut ws);
                let dm = eval(-h, &mut ws);
                if (dp.point_a - d.point_a).norm() > 1e-3 || (dm.point_a - d.point_a).norm() > 1e-3
                {
                    continue; // witness jumped to another shape pair
                }
                let fd = (dp.distance - dm.distance) / (2.0 * h);
                let d0 = d.distance;
                let (fwd, bwd) = ((dp.distance - d0) / h, (d0 - dm.distance) / h);
                let err = if capsules {
                    (fd - grad[i]).abs()
                } else {
                    let (lo, hi) = (fwd.min(bwd), fwd.max(bwd));
                    (grad[i] - grad[i].clamp(lo, hi))
                        .abs()
                        .min((fd - grad[i]).abs())
                };
                if !capsules {
                    worst = worst.max(err);
                }
                assert!(
                    err < tol,
                    "{}-{} (d = {}) dq{i}: analytic {} vs fd {fd}",
                    r.link_name(d.link_a),
                    r.link_name(d.link_b),
                    d.distance,
                    grad[i]
                );
                compared += 1;
            }
            r.fk(&q, &mut ws).unwrap();
        }
    }
    eprintln!("worst parry-pair gradient error: {worst:.3e}");
    assert!(compared > 5000, "compared {compared}");
}

#[test]
fn witness_points_are_consistent_on_nao() {
    let r = nao();
    let mut ws = r.workspace();
    let mut dists = Vec::new();
    r.fk(&r.home, &mut ws).unwrap();
    r.distances(&ws, &mut dists);
    assert_eq!(dists.len(), 27);
    for d in &dists {
        assert!((d.normal.norm() - 1.0).abs() < 1e-9);
        assert!((d.normal.dot(&(d.point_b - d.point_a)) - d.distance).abs() < 1e-9);
    }
}

#[test]
fn forearms_driven_together_collide() {
    // Swing both shoulders inwards (roll) and bend the elbows: the forearms
    // must report penetration (negative distance), not zero.
    let r = nao();
    let mut ws = r.workspace();
    let mut q = r.home.clone();
    q[r.q_index("LShoulderRoll").unwrap()] = -0.314;
    q[r.q_index("RShoulderRoll").unwrap()] = 0.314;
    q[r.q_index("LElbowRoll").unwrap()] = -1.54;
    q[r.q_index("RElbowRoll").unwrap()] = 1.54;
    r.fk(&q, &mut ws).unwrap();
    let c = r.closest_pair(&ws).unwrap();
    assert!(
        c.distance < 0.0,
        "closest {} - {} at {}",
        r.link_name(c.link_a),
        r.link_name(c.link_b),
        c.distance
    );
}

/// A random configuration within the joint limits.
fn random_q(r: &Robot, rng: &mut ChaCha8Rng) -> Vec<f64> {
    (0..r.dof())
        .map(|i| rng.random_range(r.lower[i]..=r.upper[i]))
        .collect()
}

/// A small random step from q (each joint by up to `step` rad), within the
/// joint limits.
fn step_q(r: &Robot, q: &[f64], step: f64, rng: &mut ChaCha8Rng) -> Vec<f64> {
    q.iter()
        .enumerate()
        .map(|(i, x)| (x + rng.random_range(-step..=step)).clamp(r.lower[i], r.upper[i]))
        .collect()
}

#[test]
fn carried_bound_never_exceeds_the_distance() {
    // The temporal-coherence bounds of the segment checks: a pair's signed
    // distance at q2 is at least its distance (and its closed-form lower
    // bound) at q1 less the pair's motion bound from q1 to q2, and at least
    // its separating-axis bound along q1's normal (or any direction), over
    // 2000 random configurations and small random steps (penetrating pairs
    // included).
    let r = nao();
    let co = r.collision.coherence(&r.tree, &r.kin);
    let mut rng = ChaCha8Rng::seed_from_u64(23);
    let mut ws = r.workspace();
    let n = r.collision.pairs().len();
    let (mut tightest, mut penetrating) = (f64::INFINITY, 0);
    let mut worst_sat = f64::INFINITY;
    for k in 0..2000 {
        let q1 = random_q(&r, &mut rng);
        let step = [0.002, 0.02, 0.1][k % 3];
        let q2 = step_q(&r, &q1, step, &mut rng);
        r.fk(&q1, &mut ws).unwrap();
        let d1: Vec<f64> = (0..n)
            .map(|i| r.collision.distance(&ws.frames, i).distance)
            .collect();
        let l1: Vec<f64> = (0..n)
            .map(|i| r.collision.lower_bound(&ws.frames, i))
            .collect();
        let n1: Vec<Vector3<f64>> = (0..n)
            .map(|i| r.collision.distance(&ws.frames, i).normal)
            .collect();
        r.fk(&q2, &mut ws).unwrap();
        for i in 0..n {
            let d2 = r.collision.distance(&ws.frames, i).distance;
            let m = co.motion_bound(i, &q1, &q2);
            assert!(m.is_finite() && m >= 0.0);
            let carried = (d1[i] - padgrip::robot::collision::EXACT_MARGIN).max(l1[i]) - m;
            assert!(
                carried <= d2 + 1e-12,
                "pair {i}: carried {carried} > distance {d2} (step {step})"
            );
            // The motion bound alone holds with parry's round-off (1e-8).
            assert!(d1[i] - m <= d2 + 1e-8, "pair {i}: {} - {m} > {d2}", d1[i]);
            // The separating-axis bound along q1's normal (as the checks
            // use it) and along a random direction, within parry's error.
            let along = r.collision.separation(&ws.frames, i, &n1[i]);
            assert!(along <= d2 + 1e-8, "pair {i}: separation {along} > {d2}");
            let u = Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            if u.norm() > 1e-3 {
                let any = r.collision.separation(&ws.frames, i, &u.normalize());
                assert!(any <= d2 + 1e-8, "pair {i}: separation {any} > {d2}");
            }
            worst_sat = worst_sat.min(d2 - along);
            tightest = tightest.min(d2 - (d1[i] - m));
            penetrating += usize::from(d2 < 0.0);
        }
    }
    eprintln!(
        "tightest slack: motion bound {tightest:.3e} m, separation along the last normal {worst_sat:.3e} m"
    );
    assert!(penetrating > 0);
}

#[test]
fn closest_distance_equals_the_minimum_over_all_pairs() {
    // With the carried bounds, the lower bounds and the pruning, the
    // smallest distance is the minimum over all pairs computed exactly,
    // bit for bit, whenever that minimum is at most `above`, and above
    // `above` otherwise: along random walks of small steps (as between the
    // samples of a segment) with random jumps, at ∞ (nodes) and at
    // thresholds near the minimum (between nodes).
    let r = nao();
    let mut co = r.collision.coherence(&r.tree, &r.kin);
    let mut rng = ChaCha8Rng::seed_from_u64(29);
    let mut ws = r.workspace();
    let n = r.collision.pairs().len();
    let mut q = random_q(&r, &mut rng);
    let (mut exact, mut above_count) = (0, 0);
    for k in 0..3000 {
        q = if k % 50 == 0 {
            random_q(&r, &mut rng)
        } else {
            step_q(&r, &q, [0.001, 0.01, 0.05][k % 3], &mut rng)
        };
        r.fk(&q, &mut ws).unwrap();
        let all = (0..n)
            .map(|i| r.collision.distance(&ws.frames, i).distance)
            .fold(f64::INFINITY, f64::min);
        let above = match k % 4 {
            0 => f64::INFINITY,
            1 => all + rng.random_range(-0.01..0.01),
            2 => all,
            _ => all + rng.random_range(-1e-3..1e-3),
        };
        let got = r.collision.closest_distance(&ws.frames, &q, above, &mut co);
        if all <= above {
            assert_eq!(got.to_bits(), all.to_bits(), "step {k}: {got} vs {all}");
            exact += 1;
        } else {
            assert!(got > above, "step {k}: {got} <= {above} (minimum {all})");
            above_count += 1;
        }
    }
    assert!(exact > 1000 && above_count > 300, "{exact} {above_count}");
}
