//! The full scene against closed forms: a box resting on its support, free
//! fall, the servo's droop, the load cells against the contact, and the
//! dynamic mount against the quasi-static mount solver.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector2, Vector3};
use padgrip::control::tracking::{PadCommand, Settings, Tracker};
use padgrip::exec::sim_target::{bench_calibration, scene_params};
use padgrip::pad::Side;
use padgrip::plan::file::Plan;
use padgrip::robot::Robot;
use padgrip::sim::contact::{ContactModel, FacePlane};
use padgrip::sim::mount::{Against, Hand, Mount};
use padgrip::sim::scene::{Scene, SceneParams};
use padgrip::sim::servo::ServoParams;
use padgrip::sim::{BodyVelocity, SimError};

use crate::support::repo;

struct Setup {
    robot: Robot,
    plan: Plan,
    params: SceneParams,
}

fn setup(plan: &str) -> Setup {
    let robot = repo::nao();
    let plan = repo::plan(plan);
    let params = scene_params(&robot, &plan, 1);
    Setup {
        robot,
        plan,
        params,
    }
}

/// The plan's first node with both pads opened by `ds` (> 0) or squeezed.
fn posture(s: &Setup, ds: f64, rot: Matrix3<f64>) -> Vec<f64> {
    let mut tr = Tracker::new(&s.robot, Settings::default()).unwrap();
    let mut q = Vec::new();
    let c = PadCommand { ds, rotation: rot };
    tr.solve(&s.robot, &s.plan.nodes[0].q, &[c, c], &mut q)
        .unwrap();
    q
}

#[test]
fn a_box_on_its_support_rests_with_its_weight_on_it() {
    let s = setup("exp1_horizontal.plan.json");
    let q = posture(&s, 0.01, Matrix3::identity());
    let pose = s.plan.nodes[0].box_.to_isometry();
    let mut scene = Scene::new(&s.robot, s.params.clone(), &q, &pose).unwrap();
    scene.advance(&s.robot, 0.5).unwrap();
    let t = scene.truth();
    let w = s.plan.box_.mass * 9.81;
    // Static equilibrium: the support carries m g (to 1e-4 relative), the
    // box has not moved (< 1 µm) and the pads do not touch it.
    assert!(
        (t.support_force - w).abs() < 1e-4 * w,
        "{} vs {w}",
        t.support_force
    );
    assert!((t.box_pose.translation.vector - pose.translation.vector).norm() < 1e-6);
    assert_eq!(t.normal_force, [0.0, 0.0]);
}

#[test]
fn without_support_the_box_falls_at_g() {
    let s = setup("exp1_horizontal.plan.json");
    let q = posture(&s, 0.01, Matrix3::identity());
    let pose = s.plan.nodes[0].box_.to_isometry();
    let mut scene = Scene::new(&s.robot, s.params.clone(), &q, &pose).unwrap();
    scene.remove_support();
    let z0 = pose.translation.z;
    scene.advance(&s.robot, 0.2).unwrap();
    let t = scene.t;
    let fall = z0 - scene.truth().box_pose.translation.z;
    // ½ g t² (semi-implicit Euler: ½ g t² (1 + h/t), h/t = 0.5 %); 1 %.
    let exact = 0.5 * 9.81 * t * t;
    assert!(
        (fall - exact).abs() < 0.01 * exact,
        "fell {fall} vs {exact}"
    );
    assert!(scene.truth().box_linear_velocity.xy().norm() < 1e-9);
}

#[test]
fn a_diverging_step_is_reported_as_divergence_at_its_time() {
    let s = setup("exp1_horizontal.plan.json");
    let q = posture(&s, 0.01, Matrix3::identity());
    let pose = s.plan.nodes[0].box_.to_isometry();
    let mut scene = Scene::new(&s.robot, s.params.clone(), &q, &pose).unwrap();
    scene.advance(&s.robot, 0.01).unwrap();
    let t0 = scene.t;
    // A non-finite box velocity cannot give finite new velocities.
    scene.velocity = Vector3::new(f64::NAN, 0.0, 0.0);
    let e = scene.step(&s.robot).unwrap_err();
    assert_eq!(e, SimError::Diverged { t: t0 });
    assert!(e.to_string().contains("diverged"), "{e}");
    // The scene is left as it was before the failed step.
    assert_eq!(scene.t, t0);
}

#[test]
fn servo_droop_is_load_over_stiffness_plus_backlash() {
    // Closed form of the backlash band b(e) = e − h tanh(e/h): a load τ
    // holds the joint where K b(e) = τ.
    let s = ServoParams::from_limits(1.329, 8.26797);
    let h = 0.5 * s.backlash;
    for tau in [0.05, 0.2, 0.6] {
        // Solve K (e − h tanh(e/h)) = τ by bisection; the torque model must
        // return exactly −τ... i.e. balance the load at that e.
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if s.stiffness * (mid - h * (mid / h).tanh()) < tau {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let e = 0.5 * (lo + hi);
        let (t, dq, dqd) = s.torque(e, 0.0, 0.0);
        assert!((t - tau).abs() < 1e-9, "{t} vs {tau}");
        // Far from the band the droop is τ/K + h (to 1e-6 rad).
        if tau > 0.3 {
            assert!((e - (tau / s.stiffness + h)).abs() < 1e-6, "{e}");
        }
        assert!(dq < 0.0 && dqd < 0.0);
    }
    // Saturation at the torque limit, no stiffness there.
    let (t, dq, _) = s.torque(1.0, 0.0, 0.0);
    assert_eq!(t, s.torque_limit);
    assert_eq!(dq, 0.0);
    // The setpoint moves at the speed limit.
    let sp = s.advance_setpoint(0.0, 1.0, 0.01);
    assert!((sp - s.speed_limit * 0.01).abs() < 1e-15);
}

#[test]
fn load_cells_report_the_contact_through_the_calibration() {
    let s = setup("exp3_lift_vertical.plan.json");
    let q0 = posture(&s, 0.0, Matrix3::identity());
    let pose = s.plan.nodes[0].box_.to_isometry();
    let mut scene = Scene::new(&s.robot, s.params.clone(), &q0, &pose).unwrap();
    let q = posture(&s, -0.004, Matrix3::identity());
    scene.set_command(&q);
    scene.advance(&s.robot, 1.0).unwrap();
    let cal = bench_calibration(&s.robot, &s.params).unwrap();
    let _ = scene.take_samples();
    scene.advance(&s.robot, 0.3).unwrap();
    let samples = scene.take_samples();
    let truth = scene.truth();
    for side in Side::BOTH {
        let i = side.index();
        let n = samples[i].len() as f64;
        // 0.3 s at 80 Hz: 24 samples.
        assert!((n - 24.0).abs() <= 1.0, "{n} samples");
        let (mut f, mut cx, mut cy) = (0.0, 0.0, 0.0);
        for smp in &samples[i] {
            let r = cal.pad(side).reading_i32(&smp.counts);
            f += r.force / n;
            let c = r.cop.unwrap();
            cx += c.x / n;
            cy += c.y / n;
        }
        let tf = truth.normal_force[i];
        let tc = truth.cop[i].unwrap();
        assert!(tf > 1.0, "squeezed: {tf} N");
        // Calibrated force within 0.02 N, CoP within 2 mm of the contact's
        // own (the calibration's held-out error is 0.46–0.58 mm mean, up to
        // ≈ 1.5 mm at some positions: docs/calibration.md).
        assert!((f - tf).abs() < 0.02, "{side:?}: {f} vs {tf}");
        let d = ((cx - tc[0]).powi(2) + (cy - tc[1]).powi(2)).sqrt();
        assert!(d < 2e-3, "{side:?}: CoP off by {d}");
    }
}

#[test]
fn the_dynamic_mount_settles_where_the_quasi_static_solver_does() {
    // Pads 10° misaligned, squeezed: the scene's mount tilt after settling
    // must be the quasi-static balance of `sim::mount` for the same hand
    // pose and box face (to 0.05°).
    let s = setup("exp3_lift_vertical.plan.json");
    let pose = s.plan.nodes[0].box_.to_isometry();
    let mut robot_ws = s.robot.workspace();
    s.robot.fk(&s.plan.nodes[0].q, &mut robot_ws).unwrap();
    let mis = |side: Side| padgrip::exec::misalignment(&s.robot.pad_pose(&robot_ws, side), 10.0);
    let mut tr = Tracker::new(&s.robot, Settings::default()).unwrap();
    let mut q = Vec::new();
    let cmd = |ds| {
        [
            PadCommand {
                ds,
                rotation: mis(Side::Left),
            },
            PadCommand {
                ds,
                rotation: mis(Side::Right),
            },
        ]
    };
    tr.solve(&s.robot, &s.plan.nodes[0].q, &cmd(0.003), &mut q)
        .unwrap();
    let mut scene = Scene::new(&s.robot, s.params.clone(), &q, &pose).unwrap();
    tr.solve(&s.robot, &s.plan.nodes[0].q, &cmd(-0.006), &mut q)
        .unwrap();
    scene.set_command(&q);
    scene.advance(&s.robot, 2.0).unwrap();
    let truth = scene.truth();
    let mount = Mount::new(s.params.mount.clone()).unwrap();
    let contact = ContactModel::new(&s.robot.pad, s.params.contact.clone()).unwrap();
    let d = s.params.mount.pivot_depth;
    for side in Side::BOTH {
        let i = side.index();
        let tilt = Vector2::new(truth.mount_tilt[i][0], truth.mount_tilt[i][1]);
        let r = Rotation3::from_axis_angle(&Vector3::x_axis(), tilt.x)
            * Rotation3::from_axis_angle(&Vector3::y_axis(), tilt.y);
        let local = Translation3::new(0.0, 0.0, -d)
            * Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_rotation_matrix(&r),
            )
            * Translation3::new(0.0, 0.0, d);
        let hand = truth.pad_poses[i] * local.inverse();
        let bp = truth.box_pose;
        let half = s.plan.box_.size[1] * 0.5;
        let sign = if side == Side::Left { 1.0 } else { -1.0 };
        let face = FacePlane {
            pose: bp
                * Isometry3::from_parts(
                    Translation3::new(0.0, sign * half, 0.0),
                    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
                        Matrix3::from_columns(&[
                            Vector3::x(),
                            Vector3::new(0.0, sign, 0.0).cross(&Vector3::x()),
                            Vector3::new(0.0, sign, 0.0),
                        ]),
                    )),
                ),
            half_extents: Vector2::new(0.05, 0.05),
        };
        let mut res = Default::default();
        let sol = mount.solve_contact(
            Hand {
                pose: &hand,
                velocity: &BodyVelocity::zero(),
            },
            Against {
                contact: &contact,
                face: &face,
                box_velocity: &BodyVelocity::zero(),
            },
            &tilt,
            &mut res,
        );
        assert!(sol.converged, "{sol:?}");
        let diff = (sol.tilt - tilt).abs().max().to_degrees();
        assert!(
            diff < 0.05,
            "{side:?}: scene {tilt:?} vs quasi-static {:?}",
            sol.tilt
        );
        assert!(tilt.abs().max().to_degrees() > 1.0, "the mount moved");
    }
}

/// The implicit step's contact stiffness and damping, from the pressure
/// field's moments in closed form, against their definition summed point
/// by point: `K = −Σ k dA (L T)ᵀ(L T)`, `D = −Σ c (H T)ᵀ P_t (H T)` with
/// `L = [n, (a + e_b) × n, −n, −a × n]`, `H = [−I, [a + e_b]×, I, −[a]×]`,
/// `T = diag(I₆, jp)`, over 40 scattered points of a tipped pad.
#[test]
fn contact_linearisation_is_the_per_point_sum() {
    use nalgebra::{Matrix3, SMatrix};
    use padgrip::math::skew;
    use padgrip::sim::contact::PointMoments;
    use padgrip::sim::scene::{ContactBlock, MAX_CONTACT_COLUMNS, contact_linearisation};
    let n = Vector3::new(0.1, -0.98, 0.17).normalize();
    let e_b = Vector3::new(0.004, 0.06, -0.01);
    let m = 7;
    let jp = SMatrix::<f64, 6, 10>::from_fn(|r, c| ((r * 7 + c * 3) % 11) as f64 * 0.01 - 0.05);
    let ex = Vector3::new(1.0, 0.05, 0.0).normalize();
    let ey = n.cross(&ex).normalize();
    let mut pts = Vec::new();
    for i in 0..40 {
        let t = i as f64 * 0.37;
        let arm = ex * (0.02 * t.cos()) + ey * (0.024 - 0.002 * t.sin().abs()) + n * 1e-4 * t.sin();
        pts.push((1e3 * (1.0 + (i % 5) as f64), 0.5 + (i % 3) as f64, arm));
    }
    let mut sk = PointMoments::default();
    let mut sd = PointMoments::default();
    for (w, c, a) in &pts {
        sk.add(*w, a);
        sd.add(*c, a);
    }
    let (k, d) = contact_linearisation(&sk, &sd, &n, &e_b, &jp, m);
    let mut t = SMatrix::<f64, 12, MAX_CONTACT_COLUMNS>::zeros();
    for i in 0..6 {
        t[(i, i)] = 1.0;
    }
    for r in 0..6 {
        for c in 0..m {
            t[(6 + r, 6 + c)] = jp[(r, c)];
        }
    }
    let pt = Matrix3::identity() - n * n.transpose();
    let mut k_ref = ContactBlock::zeros();
    let mut d_ref = ContactBlock::zeros();
    for (w, c, a) in &pts {
        let rb = a + e_b;
        let mut l = SMatrix::<f64, 1, 12>::zeros();
        let (c1, c2) = (rb.cross(&n), a.cross(&n));
        for q in 0..3 {
            l[q] = n[q];
            l[3 + q] = c1[q];
            l[6 + q] = -n[q];
            l[9 + q] = -c2[q];
        }
        let lt = l * t;
        k_ref -= lt.transpose() * lt * *w;
        let mut h = SMatrix::<f64, 3, 12>::zeros();
        h.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(-Matrix3::identity()));
        h.fixed_view_mut::<3, 3>(0, 3).copy_from(&skew(&rb));
        h.fixed_view_mut::<3, 3>(0, 6)
            .copy_from(&Matrix3::identity());
        h.fixed_view_mut::<3, 3>(0, 9).copy_from(&(-skew(a)));
        let ht = h * t;
        d_ref -= ht.transpose() * pt * ht * *c;
    }
    let ek = (k - k_ref).abs().max() / k_ref.abs().max();
    let ed = (d - d_ref).abs().max() / d_ref.abs().max();
    println!("closed-form contact linearisation vs per-point sums: K {ek:.1e}, D {ed:.1e}");
    assert!(ek < 1e-12 && ed < 1e-12, "K {ek}, D {ed}");
}
