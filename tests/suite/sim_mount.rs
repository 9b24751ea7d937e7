//! The compliant pad mount (universal joint, wave-disk spring, ±25° stop).

use std::f64::consts::PI;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector2, Vector3};
use padgrip::pad::PadGeometry;
use padgrip::sim::BodyVelocity;
use padgrip::sim::contact::{ContactModel, ContactParams, ContactResult, FacePlane};
use padgrip::sim::mount::{Against, Hand, Mount, MountParams};

const R: f64 = 0.025;

fn mount() -> Mount {
    Mount::new(MountParams::from_geometry(&PadGeometry::default())).unwrap()
}

#[test]
fn known_moment_gives_m_over_k_and_the_stop_above_it() {
    // A constant moment M (world) on the pad: the generalised moments are
    // M·a (a = hand x, the outer axis) and M·b (b = R_x(α) ŷ, the inner
    // axis); balance with the spring: K α = M·a, K β = M·b.
    let m = mount();
    let k = m.params.stiffness;
    let hand = Isometry3::identity();
    // About x only: α = M/K = 0.2 rad (< 25° = 0.436 rad), β = 0.
    let s = m.solve_with(&hand, &Vector2::zeros(), |_| Vector3::new(0.1, 0.0, 0.0));
    assert!(s.converged && s.at_stop == [false, false]);
    assert!(
        (s.tilt.x - 0.1 / k).abs() < 1e-9 && s.tilt.y.abs() < 1e-12,
        "{:?}",
        s.tilt
    );
    // Combined: α = M_x/K, then β = M_y cos α / K (b = (0, cos α, sin α)).
    let s = m.solve_with(&hand, &Vector2::zeros(), |_| Vector3::new(0.05, 0.08, 0.0));
    let a = 0.05 / k;
    assert!((s.tilt.x - a).abs() < 1e-9);
    assert!((s.tilt.y - 0.08 * a.cos() / k).abs() < 1e-9);
    // Above the limit: M/K = 0.6 rad > 0.436 rad, held at the stop.
    let lim = 25f64.to_radians();
    let s = m.solve_with(&hand, &Vector2::zeros(), |_| Vector3::new(-0.3, 0.02, 0.0));
    assert!(s.converged);
    assert_eq!(s.at_stop, [true, false]);
    assert!((s.tilt.x + lim).abs() < 1e-15);
    assert!((s.tilt.y - 0.02 * lim.cos() / k).abs() < 1e-9);
    // A rotated hand: the axes turn with it.
    let hand = Isometry3::rotation(Vector3::new(0.3, -0.2, 0.5));
    let mw = hand.rotation * Vector3::new(0.0, 0.07, 0.0);
    let s = m.solve_with(&hand, &Vector2::zeros(), |_| mw);
    assert!(s.tilt.x.abs() < 1e-9 && (s.tilt.y - 0.07 / k).abs() < 1e-9);
}

#[test]
fn pad_pose_pivots_behind_the_face() {
    // Tilting by α about the pivot d behind the face moves the face centre
    // to (0, d sin α, d cos α − d) in the hand frame (R_x(α) applied to
    // (0, 0, d)).
    let m = mount();
    let d = m.params.pivot_depth;
    let a = 0.3;
    let p = m.pad_pose(&Isometry3::identity(), &Vector2::new(a, 0.0));
    let c = p.translation.vector;
    assert!(
        (c - Vector3::new(0.0, -d * a.sin(), d * a.cos() - d)).norm() < 1e-15,
        "{c}"
    );
}

/// The face z = 0, outward +z; the hand's nominal pad frame faces down,
/// misaligned by `mis` about its x axis, its centre at depth `depth`.
fn hand_pose(depth: f64, mis: f64) -> Isometry3<f64> {
    let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI);
    let tip = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), mis);
    Isometry3::from_parts(Translation3::new(0.0, 0.0, -depth), down * tip)
}

struct Pressed {
    tilt_to_face: f64,
    cop: f64,
    mount_tilt: Vector2<f64>,
}

/// Press the hand until the pad carries `n` (bisection on the hand depth),
/// with the compliant mount or rigidly.
fn press(n: f64, mis: f64, compliant: bool) -> Pressed {
    let c = ContactModel::new(&PadGeometry::default(), ContactParams::default()).unwrap();
    let m = mount();
    let face = FacePlane::unbounded(Isometry3::identity());
    let z = BodyVelocity::zero();
    let mut res = ContactResult::default();
    let mut eval = |depth: f64| {
        let hand = hand_pose(depth, mis);
        if compliant {
            let s = m.solve_contact(
                Hand {
                    pose: &hand,
                    velocity: &z,
                },
                Against {
                    contact: &c,
                    face: &face,
                    box_velocity: &z,
                },
                &Vector2::zeros(),
                &mut res,
            );
            assert!(s.converged, "mount did not converge: {s:?}");
            // The returned contact is the one at the solution's pad pose.
            let fresh = c.evaluate(&s.pad_pose, &z, &face, &z);
            assert_eq!(fresh.normal_force, res.normal_force);
            (s.pad_pose, s.tilt, res.normal_force, res.cop)
        } else {
            c.evaluate_into(&hand, &z, &face, &z, &mut res);
            (hand, Vector2::zeros(), res.normal_force, res.cop)
        }
    };
    let (mut lo, mut hi) = (-0.02, 0.02);
    for _ in 0..80 {
        let mid = 0.5 * (lo + hi);
        if eval(mid).2 < n { lo = mid } else { hi = mid }
    }
    let (pose, tilt, f, cop) = eval(0.5 * (lo + hi));
    assert!((f - n).abs() < 1e-3 * n);
    let pad_z = pose.rotation * Vector3::z();
    Pressed {
        tilt_to_face: pad_z.angle(&-Vector3::z()),
        cop: cop.unwrap().norm(),
        mount_tilt: tilt,
    }
}

#[test]
fn misaligned_pad_tilts_toward_alignment() {
    // 10° misaligned: a rigid pad touches at its rim (CoP ≈ R); on the
    // mount the rim force's moment about the pivot (≈ N R) turns the pad
    // toward the face against K, so its tilt to the face drops below 10°
    // and the CoP moves inward. At 8 N, N R/K = 0.4 rad > 10°: the spring
    // cannot hold the misalignment and the pad lies flat (the contact
    // moment needed is only K·10° = 0.087 N·m). Measured: 2 N → pad 4.73°
    // to the face, CoP 24.43 → 24.23 mm (the stiff rubber still touches
    // only at the rim); 8 N → 0.01°, CoP 24.00 → 10.90 mm.
    let mis = 10f64.to_radians();
    for n in [2.0, 8.0] {
        let rigid = press(n, mis, false);
        let soft = press(n, mis, true);
        println!(
            "N {n} N: rigid tilt {:.2}° CoP {:.2} mm | mount tilt {:.2}° (joint {:.2}°, {:.2}°) CoP {:.2} mm",
            rigid.tilt_to_face.to_degrees(),
            rigid.cop * 1e3,
            soft.tilt_to_face.to_degrees(),
            soft.mount_tilt.x.to_degrees(),
            soft.mount_tilt.y.to_degrees(),
            soft.cop * 1e3
        );
        assert!((rigid.tilt_to_face - mis).abs() < 1e-9);
        assert!(rigid.cop > 0.9 * R);
        assert!(soft.tilt_to_face < rigid.tilt_to_face - 1f64.to_radians());
        assert!(soft.cop < rigid.cop - 1e-4);
        if n == 8.0 {
            // Flat on the face (pad tilt to face < 0.1°), the spring still
            // twisted by the full 10°: the contact must supply K·10° about
            // the pivot, all from the normal pressure (static, no friction),
            // so CoP = K·10°/N = 0.5·0.1745/8 = 10.9 mm.
            assert!(soft.tilt_to_face < 0.1f64.to_radians());
            let k = mount().params.stiffness;
            assert!((soft.cop - k * mis / n).abs() < 2e-4, "{}", soft.cop);
        }
    }
}

#[test]
fn bad_parameters_name_the_field() {
    let base = MountParams::from_geometry(&PadGeometry::default());
    for (p, field) in [
        (
            MountParams {
                stiffness: -1.0,
                ..base.clone()
            },
            "stiffness",
        ),
        (
            MountParams {
                limit: 2.0,
                ..base.clone()
            },
            "limit",
        ),
        (
            MountParams {
                pivot_depth: f64::NAN,
                ..base.clone()
            },
            "pivot_depth",
        ),
        (
            MountParams {
                tolerance: 0.0,
                ..base.clone()
            },
            "tolerance",
        ),
        (
            MountParams {
                max_iterations: 0,
                ..base.clone()
            },
            "max_iterations",
        ),
    ] {
        let e = Mount::new(p).unwrap_err().to_string();
        assert!(e.contains(field), "{e}");
    }
}
