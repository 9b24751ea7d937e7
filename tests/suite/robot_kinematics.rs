//! Forward kinematics and Jacobians of robots/nao.yaml against closed forms
//! and finite differences.

use nalgebra::{Matrix6xX, Vector3};
use padgrip::math::rotation_vector;
use padgrip::robot::{Kinematics, Robot, Side};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn nao() -> Robot {
    Robot::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/robots/nao.yaml"
    )))
    .expect("robots/nao.yaml loads")
}

fn q_named(robot: &Robot, named: &[(&str, f64)]) -> Vec<f64> {
    let mut q = vec![0.0; robot.dof()];
    for (n, v) in named {
        q[robot.q_index(n).unwrap()] = *v;
    }
    q
}

fn assert_vec(a: &Vector3<f64>, b: &Vector3<f64>, tol: f64, what: &str) {
    assert!((a - b).norm() < tol, "{what}: got {a:?}, expected {b:?}");
}

// NAO V5 dimensions (robots/nao.urdf): shoulder (0, ±0.098, 0.1); upper arm
// 0.105 with elbow offset ±0.015 in y; forearm 0.05595; hand offset
// (0.05775, 0, -0.01231); pad contact face 0.070 along the gripper's -z,
// pad axes = gripper axes rotated by π about x (pad +z = gripper -z).
const SH_Y: f64 = 0.098;
const SH_Z: f64 = 0.1;
const UPPER: f64 = 0.105;
const ELBOW_Y: f64 = 0.015;
const LOWER: f64 = 0.05595;
const HAND_X: f64 = 0.05775;
const HAND_Z: f64 = 0.01231;
const PAD: f64 = 0.07;

#[test]
fn fk_at_zero_matches_hand_computation() {
    // All joints zero: every frame is axis-aligned with the torso, so the
    // offsets simply add. Left pad: x = 0.105 + 0.05595 + 0.05775,
    // y = 0.098 + 0.015, z = 0.1 - 0.01231 - 0.07; normal = Rx(π)·z = -z.
    // The right arm mirrors y.
    let r = nao();
    let mut ws = r.workspace();
    r.fk(&vec![0.0; r.dof()], &mut ws).unwrap();
    for (side, s) in [(Side::Left, 1.0), (Side::Right, -1.0)] {
        let p = r.pad_pose(&ws, side);
        let expected = Vector3::new(
            UPPER + LOWER + HAND_X,
            s * (SH_Y + ELBOW_Y),
            SH_Z - HAND_Z - PAD,
        );
        assert_vec(
            &p.translation.vector,
            &expected,
            1e-12,
            "pad position at zero",
        );
        assert_vec(
            &(p.rotation * Vector3::z()),
            &-Vector3::z(),
            1e-12,
            "pad normal at zero",
        );
        assert_vec(
            &(p.rotation * Vector3::x()),
            &Vector3::x(),
            1e-12,
            "pad x at zero",
        );
        // Wrist frame origin.
        let wrist = r
            .tree
            .link(if s > 0.0 { "l_wrist" } else { "r_wrist" })
            .unwrap();
        let w = r.link_pose(&ws, wrist).unwrap().translation.vector;
        assert_vec(
            &w,
            &Vector3::new(UPPER + LOWER, s * (SH_Y + ELBOW_Y), SH_Z),
            1e-12,
            "wrist at zero",
        );
    }
}

#[test]
fn fk_shoulder_pitch_down_matches_hand_computation() {
    // LShoulderPitch = π/2 about +y: Ry(π/2) maps x → -z and z → +x. The
    // arm hangs down: elbow = S + (0, 0.015, -0.105), wrist 0.05595 lower,
    // gripper = wrist + Ry·(0.05775, 0, -0.01231) = wrist + (-0.01231, 0, -0.05775),
    // pad = gripper + Ry·(0, 0, -0.07) = gripper + (-0.07, 0, 0),
    // normal = Ry·(0, 0, -1) = (-1, 0, 0): the palm faces backwards.
    let r = nao();
    let mut ws = r.workspace();
    let q = q_named(&r, &[("LShoulderPitch", std::f64::consts::FRAC_PI_2)]);
    r.fk(&q, &mut ws).unwrap();
    let p = r.pad_pose(&ws, Side::Left);
    let expected = Vector3::new(-HAND_Z - PAD, SH_Y + ELBOW_Y, SH_Z - UPPER - LOWER - HAND_X);
    assert_vec(
        &p.translation.vector,
        &expected,
        1e-12,
        "pad position, pitch down",
    );
    assert_vec(
        &(p.rotation * Vector3::z()),
        &-Vector3::x(),
        1e-12,
        "pad normal, pitch down",
    );
}

#[test]
fn fk_shoulder_roll_and_wrist_yaw_match_hand_computation() {
    // LShoulderRoll = θ about +z and LWristYaw = π/2 about the forearm (+x):
    // the arm stays horizontal along u = (cos θ, sin θ, 0), lateral
    // v = (-sin θ, cos θ, 0). Rx(π/2) maps z → -y, so the hand's -z offset
    // and the pad's -z offset both turn into +v:
    // pad = S + (0.105 + 0.05595 + 0.05775) u + (0.015 + 0.01231 + 0.07) v,
    // normal = Rz(θ)·Rx(π/2)·(0, 0, -1) = Rz(θ)·(0, 1, 0) = v.
    let r = nao();
    let mut ws = r.workspace();
    let theta: f64 = 0.5;
    let q = q_named(
        &r,
        &[
            ("LShoulderRoll", theta),
            ("LWristYaw", std::f64::consts::FRAC_PI_2),
        ],
    );
    r.fk(&q, &mut ws).unwrap();
    let u = Vector3::new(theta.cos(), theta.sin(), 0.0);
    let v = Vector3::new(-theta.sin(), theta.cos(), 0.0);
    let s = Vector3::new(0.0, SH_Y, SH_Z);
    let expected = s + (UPPER + LOWER + HAND_X) * u + (ELBOW_Y + HAND_Z + PAD) * v;
    let p = r.pad_pose(&ws, Side::Left);
    assert_vec(
        &p.translation.vector,
        &expected,
        1e-12,
        "pad position, roll + yaw",
    );
    assert_vec(
        &(p.rotation * Vector3::z()),
        &v,
        1e-12,
        "pad normal, roll + yaw",
    );
}

#[test]
fn home_posture_holds_pads_facing_each_other() {
    // The home posture (the peer study's grasp) puts the pads 0.10 m apart
    // around (0.16, 0, 0.02) with normals -y (left) and +y (right). Rounded
    // to 6 decimals (and computed with upstream's right-hand offset 0.01213),
    // so it holds to ~0.5 mm here.
    let r = nao();
    let mut ws = r.workspace();
    r.fk(&r.home, &mut ws).unwrap();
    let l = r.pad_pose(&ws, Side::Left);
    let rr = r.pad_pose(&ws, Side::Right);
    assert_vec(
        &l.translation.vector,
        &Vector3::new(0.16, 0.05, 0.02),
        5e-4,
        "left pad",
    );
    assert_vec(
        &rr.translation.vector,
        &Vector3::new(0.16, -0.05, 0.02),
        5e-4,
        "right pad",
    );
    assert_vec(
        &(l.rotation * Vector3::z()),
        &-Vector3::y(),
        1e-4,
        "left normal",
    );
    assert_vec(
        &(rr.rotation * Vector3::z()),
        &Vector3::y(),
        1e-4,
        "right normal",
    );
    assert!(r.closest_pair(&ws).unwrap().distance > 0.01);
}

fn random_q(r: &Robot, rng: &mut impl Rng) -> Vec<f64> {
    (0..r.dof())
        .map(|i| rng.random_range(r.lower[i]..=r.upper[i]))
        .collect()
}

#[test]
fn pad_jacobians_equal_central_differences() {
    // Linear rows: d(position)/dq_i; angular rows: the rotation vector of
    // R(q + h e_i) R(q - h e_i)ᵀ divided by 2h. Central differences with
    // h = 1e-6 have truncation error ~h² and rounding ~1e-16/h: 1e-7 is safe.
    let r = nao();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut ws = r.workspace();
    let mut j = Matrix6xX::zeros(r.dof());
    let h = 1e-6;
    for _ in 0..50 {
        let q = random_q(&r, &mut rng);
        for side in Side::BOTH {
            r.fk(&q, &mut ws).unwrap();
            r.pad_jacobian(&ws, side, &mut j);
            for i in 0..r.dof() {
                let mut qp = q.clone();
                qp[i] += h;
                let mut qm = q.clone();
                qm[i] -= h;
                r.fk(&qp, &mut ws).unwrap();
                let pp = r.pad_pose(&ws, side);
                r.fk(&qm, &mut ws).unwrap();
                let pm = r.pad_pose(&ws, side);
                let dv = (pp.translation.vector - pm.translation.vector) / (2.0 * h);
                let dr = (pp.rotation * pm.rotation.inverse()).to_rotation_matrix();
                let dw = rotation_vector(dr.matrix()) / (2.0 * h);
                for k in 0..3 {
                    assert!(
                        (j[(k, i)] - dv[k]).abs() < 1e-7,
                        "linear row {k} col {i}: {} vs {}",
                        j[(k, i)],
                        dv[k]
                    );
                    assert!(
                        (j[(k + 3, i)] - dw[k]).abs() < 1e-7,
                        "angular row {k} col {i}: {} vs {}",
                        j[(k + 3, i)],
                        dw[k]
                    );
                }
            }
        }
    }
}

#[test]
fn chain_jacobian_is_the_jacobian_to_the_bit() {
    // `Kinematics::chain` + `chain_jacobian` (what the collocation keeps per
    // node for its curvature) give the same numbers as `jacobian`, and
    // `chain_jacobian_derivatives` as `jacobian_derivatives`: the same
    // operations, so the same bits, for both pads and a point off a pad.
    let r = nao();
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let mut ws = r.workspace();
    let (mut j, mut jc) = (Matrix6xX::zeros(r.dof()), Matrix6xX::zeros(r.dof()));
    let (mut dj, mut djc) = (
        vec![Matrix6xX::zeros(r.dof()); r.dof()],
        vec![Matrix6xX::zeros(r.dof()); r.dof()],
    );
    let mut chain = Vec::new();
    for _ in 0..20 {
        let q = random_q(&r, &mut rng);
        r.fk(&q, &mut ws).unwrap();
        for side in Side::BOTH {
            let link = r.arm(side).pad_link;
            for p in [
                r.pad_pose(&ws, side).translation.vector,
                Vector3::new(0.1, -0.2, 0.3),
            ] {
                r.point_jacobian(&ws, link, &p, &mut j);
                r.kin.chain(&r.tree, &ws.frames, link, &mut chain);
                assert_eq!(chain.len(), 5, "{side:?}: the arm's five joints");
                jc.fill(f64::NAN);
                Kinematics::chain_jacobian(&chain, &p, &mut jc);
                assert_eq!(j, jc, "{side:?}");
                r.kin
                    .jacobian_derivatives(&r.tree, &ws.frames, link, &p, &j, &mut dj);
                for m in djc.iter_mut() {
                    m.fill(f64::NAN);
                }
                Kinematics::chain_jacobian_derivatives(&chain, &p, &j, &mut djc);
                assert_eq!(dj, djc, "{side:?}");
            }
        }
    }
}

#[test]
fn arms_are_independent() {
    // The left pad's Jacobian has zero columns for the right arm's joints.
    let r = nao();
    let mut ws = r.workspace();
    let mut j = Matrix6xX::zeros(r.dof());
    r.fk(&r.home, &mut ws).unwrap();
    r.pad_jacobian(&ws, Side::Left, &mut j);
    for i in r.arm(Side::Right).q_range.clone() {
        assert!(j.column(i).norm() == 0.0);
    }
    for i in r.arm(Side::Left).q_range.clone() {
        assert!(j.column(i).norm() > 1e-3);
    }
}

#[test]
fn fk_rejects_wrong_length() {
    let r = nao();
    let mut ws = r.workspace();
    assert!(r.fk(&[0.0; 3], &mut ws).is_err());
}
