//! The per-node tracking QP on robots/nao.yaml: priority constraints met on a
//! reachable command, graceful least squares on an unreachable one.

use nalgebra::{Matrix3, Rotation3, Vector2, Vector3};
use padgrip::control::alignment;
use padgrip::control::tracking::{PadCommand, Settings, Status, Tracker};
use padgrip::robot::{Robot, Side};

fn nao() -> Robot {
    Robot::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/robots/nao.yaml"
    )))
    .expect("robots/nao.yaml loads")
}

fn poses(robot: &Robot, q: &[f64]) -> [nalgebra::Isometry3<f64>; 2] {
    let mut ws = robot.workspace();
    robot.fk(q, &mut ws).unwrap();
    [
        robot.pad_pose(&ws, Side::Left),
        robot.pad_pose(&ws, Side::Right),
    ]
}

fn tilt(axis: Vector2<f64>, deg: f64) -> Matrix3<f64> {
    alignment::rodrigues(&axis.normalize(), deg.to_radians())
}

#[test]
fn home_pads_face_each_other() {
    let r = nao();
    let [l, rr] = poses(&r, &r.home);
    let d = (l.translation.vector - rr.translation.vector).norm();
    assert!((d - 0.10).abs() < 1e-3, "pad distance {d}");
    let nl = l.rotation * Vector3::z();
    let nr = rr.rotation * Vector3::z();
    assert!(nl.dot(&nr) < -0.999);
}

/// Both pads squeezed 2 mm (Δs = −2 mm) and tilted 3° about the pad-frame
/// axes `left`, `right`.
fn squeeze_and_tilt(left: Vector2<f64>, right: Vector2<f64>) -> [PadCommand; 2] {
    [left, right].map(|axis| PadCommand {
        ds: -0.002,
        rotation: tilt(axis, 3.0),
    })
}

#[test]
fn reachable_command_meets_the_priority_constraints() {
    // Squeeze 2 mm (Δs = −2 mm each pad) and tilt each pad 3°.
    let robot = nao();
    let mut tr = Tracker::new(&robot, Settings::default()).unwrap();
    let cmd = squeeze_and_tilt(Vector2::new(1.0, 0.0), Vector2::new(0.3, -1.0));
    let mut q = Vec::new();
    let sol = tr.solve(&robot, &robot.home, &cmd, &mut q).unwrap();
    assert_eq!(sol.status, Status::Met, "{sol:?}");
    assert!(robot.within_limits(&q, 0.0));
    let before = poses(&robot, &robot.home);
    let after = poses(&robot, &q);
    for i in 0..2 {
        let r0 = *before[i].rotation.to_rotation_matrix().matrix();
        let n0 = r0.column(2).into_owned();
        let target_r = r0 * cmd[i].rotation;
        let target_n = target_r.column(2).into_owned();
        let dp = after[i].translation.vector - before[i].translation.vector;
        // Squeeze along the target normal: the pad advanced 2 mm along its
        // normal (the target position is p − Δs n₀; its component along the
        // new normal n* must vanish).
        let target_p = before[i].translation.vector - cmd[i].ds * n0;
        let along = target_n.dot(&(after[i].translation.vector - target_p));
        assert!(along.abs() < 1e-9, "pad {i}: squeeze residual {along}");
        // And the pad moved about 2 mm toward the box.
        assert!(
            (dp.dot(&n0) - 0.002).abs() < 2e-4,
            "pad {i}: {}",
            dp.dot(&n0)
        );
        // The normal equals the commanded normal to 1e-9.
        let n1 = after[i].rotation * Vector3::z();
        assert!(
            (n1 - target_n).norm() < 1e-9,
            "pad {i}: normal error {}",
            (n1 - target_n).norm()
        );
        // The commanded tilt is 3° away from the old normal.
        let ang = n0.dot(&n1).clamp(-1.0, 1.0).acos().to_degrees();
        assert!((ang - 3.0).abs() < 1e-6, "pad {i}: tilt {ang}");
    }
    // The soft rows are small but the full 12-equation pose is not claimed.
    assert!(sol.lateral_error < 0.01, "{sol:?}");
    assert!(sol.hard_residual < 1e-9, "{sol:?}");
}

#[test]
fn zero_command_returns_the_node() {
    let robot = nao();
    let mut tr = Tracker::new(&robot, Settings::default()).unwrap();
    let mut q = Vec::new();
    let sol = tr
        .solve(&robot, &robot.home, &[PadCommand::hold(); 2], &mut q)
        .unwrap();
    assert_eq!(sol.status, Status::Met);
    let dq = q
        .iter()
        .zip(&robot.home)
        .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
    assert!(dq < 1e-12, "{dq}");
}

#[test]
fn unreachable_full_pose_degrades_to_least_squares_on_the_soft_rows() {
    // Tilt 3° on both pads and turn both by 20° about the grip axis (+20°
    // about the left normal, −20° about the opposed right one: a rigid turn
    // of the box, the pads' common spin): with 10 joints the 12 pose
    // equations cannot all hold. The hard rows (squeeze, normals) are still
    // met; the common spin is met only in least squares.
    let robot = nao();
    let mut tr = Tracker::new(&robot, Settings::default()).unwrap();
    let spin =
        |deg: f64| *Rotation3::from_axis_angle(&Vector3::z_axis(), deg.to_radians()).matrix();
    let cmd = [
        PadCommand {
            ds: -0.002,
            rotation: tilt(Vector2::new(1.0, 0.0), 3.0) * spin(20.0),
        },
        PadCommand {
            ds: -0.002,
            rotation: tilt(Vector2::new(0.0, 1.0), 3.0) * spin(-20.0),
        },
    ];
    let mut q = Vec::new();
    let sol = tr.solve(&robot, &robot.home, &cmd, &mut q).unwrap();
    assert_eq!(sol.status, Status::Met, "{sol:?}");
    assert!(sol.hard_residual < 1e-9);
    assert!(sol.spin_error > 1e-3 || sol.lateral_error > 1e-4, "{sol:?}");
    assert!(robot.within_limits(&q, 0.0));
}

#[test]
fn unreachable_squeeze_degrades_gracefully() {
    // Squeeze each pad 0.3 m: far beyond the arms' reach. No error, no
    // NaN, joints inside their limits, reported as least squares, and the
    // pads still moved toward each other.
    let robot = nao();
    let mut tr = Tracker::new(&robot, Settings::default()).unwrap();
    let cmd = [PadCommand {
        ds: -0.3,
        rotation: Matrix3::identity(),
    }; 2];
    let mut q = Vec::new();
    let sol = tr.solve(&robot, &robot.home, &cmd, &mut q).unwrap();
    assert_eq!(sol.status, Status::LeastSquares, "{sol:?}");
    assert!(sol.hard_residual > 1e-3);
    assert!(q.iter().all(|v| v.is_finite()));
    assert!(robot.within_limits(&q, 1e-12));
    let before = poses(&robot, &robot.home);
    let after = poses(&robot, &q);
    let d0 = (before[0].translation.vector - before[1].translation.vector).norm();
    let d1 = (after[0].translation.vector - after[1].translation.vector).norm();
    assert!(d1 < d0, "{d1} vs {d0}");
}

#[test]
fn bad_command_is_refused_naming_the_field() {
    let robot = nao();
    let mut tr = Tracker::new(&robot, Settings::default()).unwrap();
    let mut cmd = [PadCommand::hold(); 2];
    cmd[1].ds = f64::NAN;
    let e = tr
        .solve(&robot, &robot.home, &cmd, &mut Vec::new())
        .unwrap_err();
    assert!(e.to_string().contains("right.ds"), "{e}");
    let bad = Settings {
        max_iterations: 0,
        ..Settings::default()
    };
    assert!(
        Tracker::new(&robot, bad)
            .unwrap_err()
            .to_string()
            .contains("tracking.max_iterations")
    );
}

#[test]
fn joint_limit_is_kept_by_the_inequality_path() {
    // Put the joint the free solve moves most onto the bound it moves
    // toward: the solve must keep q̃ inside the limits (the active-set path,
    // Clarabel as its fallback) and
    // still meet the hard rows if the remaining joints can, else report
    // least squares.
    let robot = nao();
    let mut tr = Tracker::new(&robot, Settings::default()).unwrap();
    let cmd = squeeze_and_tilt(Vector2::new(1.0, 0.0), Vector2::new(0.0, 1.0));
    let mut free = Vec::new();
    tr.solve(&robot, &robot.home, &cmd, &mut free).unwrap();
    let (j, d) = free
        .iter()
        .zip(&robot.home)
        .map(|(a, b)| a - b)
        .enumerate()
        .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
        .unwrap();
    let mut q0 = robot.home.clone();
    q0[j] = if d > 0.0 {
        robot.upper[j]
    } else {
        robot.lower[j]
    };
    let mut q = Vec::new();
    let sol = tr.solve(&robot, &q0, &cmd, &mut q).unwrap();
    println!("at the limit: {sol:?}");
    assert!(sol.limits_active, "{sol:?}");
    assert!(robot.within_limits(&q, 0.0));
    assert!(
        (sol.status == Status::Met && sol.hard_residual < 1e-9)
            || sol.status == Status::LeastSquares,
        "{sol:?}"
    );
    eprintln!("joint {j} at its bound: {sol:?}");
}

/// The right pad's rotation in the left pad's frame, split by swing–twist
/// about the pad normal: the relative twist (rad) between `q0` and `q`,
/// from forward kinematics alone.
fn relative_twist(robot: &Robot, q0: &[f64], q: &[f64]) -> f64 {
    let rel = |q: &[f64]| {
        let [l, r] = poses(robot, q);
        l.rotation.inverse() * r.rotation
    };
    padgrip::math::swing_twist_z(&(rel(q0).inverse() * rel(q))).0
}

#[test]
fn a_tilt_the_arm_cannot_meet_turns_both_pads_not_the_box() {
    // One pad tilted 3° (the alignment loop's command), the other held, with
    // the 2 mm squeeze: 12 pose equations on 10 joints, so the spins about
    // the normals are met only in least squares. Weighted on the pads'
    // relative twist (the default), the error goes into the pads' common
    // spin, which turns the box with both pads; weighted per pad as before
    // (relative twist 500/rad², common 2000/rad²), the box turns on a pad
    // face. Measured independently of the tracker's rows: the twist of the
    // right pad's rotation in the left pad's frame, by forward kinematics.
    let robot = nao();
    let cmd = [
        PadCommand {
            ds: -0.002,
            rotation: tilt(Vector2::new(0.6, -0.8), 3.0),
        },
        PadCommand {
            ds: -0.002,
            rotation: Matrix3::identity(),
        },
    ];
    let solve = |settings: Settings| {
        let mut tr = Tracker::new(&robot, settings).unwrap();
        let mut q = Vec::new();
        let sol = tr.solve(&robot, &robot.home, &cmd, &mut q).unwrap();
        assert_eq!(sol.status, Status::Met, "{sol:?}");
        assert!(sol.hard_residual < 1e-9, "{sol:?}");
        (sol, relative_twist(&robot, &robot.home, &q))
    };
    let (sol, twist) = solve(Settings::default());
    let (old, old_twist) = solve(Settings {
        weight_twist: 500.0,
        ..Settings::default()
    });
    // The tracker's own twist row agrees with the forward-kinematics twist.
    assert!(
        (sol.twist_error - twist.abs()).abs() < 1e-4,
        "{sol:?} {twist}"
    );
    assert!(
        twist.abs().to_degrees() < 0.05,
        "relative twist {}°",
        twist.to_degrees()
    );
    assert!(
        old_twist.abs() > 10.0 * twist.abs(),
        "per-pad weights: {}°, relative: {}°",
        old_twist.to_degrees(),
        twist.to_degrees()
    );
    // The error went into the common spin and the lateral rows instead.
    assert!(sol.spin_error > old.spin_error.min(1e-4) || sol.lateral_error > old.lateral_error);
}

#[test]
fn negative_relative_mode_weights_are_refused_naming_the_field() {
    let robot = nao();
    for (field, settings) in [
        (
            "tracking.weight_twist",
            Settings {
                weight_twist: -1.0,
                ..Settings::default()
            },
        ),
        (
            "tracking.weight_sliding",
            Settings {
                weight_sliding: f64::NAN,
                ..Settings::default()
            },
        ),
    ] {
        let err = Tracker::new(&robot, settings).unwrap_err().to_string();
        assert!(err.contains(field), "{err}");
    }
}
