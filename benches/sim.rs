//! Simulator physics core speed: one pad–box contact evaluation (flat full
//! contact while sliding, and a pad tipped 10° onto its rim) and one
//! compliant-mount solve (10° misaligned pad pressed to 2 N, cold and
//! warm-started from the previous step's tilt).
//!
//! Run: `cargo bench --bench sim`.

use std::f64::consts::PI;

use divan::black_box;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector2, Vector3};
use padgrip::pad::PadGeometry;
use padgrip::sim::BodyVelocity;
use padgrip::sim::contact::{ContactModel, ContactParams, ContactResult, FacePlane};
use padgrip::sim::mount::{Against, Hand, Mount, MountParams};

#[path = "../tests/suite/support/repo.rs"]
mod repo;

fn main() {
    divan::main();
}

fn pose(depth: f64, tip: f64) -> Isometry3<f64> {
    let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI);
    let t = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), tip);
    Isometry3::from_parts(Translation3::new(0.0, 0.0, -depth), down * t)
}

fn model() -> ContactModel {
    ContactModel::new(&PadGeometry::default(), ContactParams::default()).unwrap()
}

fn sliding() -> BodyVelocity {
    BodyVelocity {
        point: Vector3::zeros(),
        linear: Vector3::new(0.01, 0.002, 0.0),
        angular: Vector3::new(0.0, 0.0, 0.3),
    }
}

#[divan::bench]
fn contact_flat(b: divan::Bencher) {
    let m = model();
    let face = FacePlane::unbounded(Isometry3::identity());
    let p = pose(1e-6, 0.0);
    let v = sliding();
    let mut out = ContactResult::default();
    b.bench_local(|| {
        m.evaluate_into(black_box(&p), &v, &face, &BodyVelocity::zero(), &mut out);
        black_box(out.normal_force)
    });
}

#[divan::bench]
fn contact_tipped_rim(b: divan::Bencher) {
    let m = model();
    let face = FacePlane::unbounded(Isometry3::identity());
    // Pressed to 2 N at 10° tip (the rim crescent of the tests).
    let tip = 10f64.to_radians();
    let depth = bisect(|d| {
        m.evaluate(
            &pose(d, tip),
            &BodyVelocity::zero(),
            &face,
            &BodyVelocity::zero(),
        )
        .normal_force
    });
    let p = pose(depth, tip);
    let v = sliding();
    let mut out = ContactResult::default();
    b.bench_local(|| {
        m.evaluate_into(black_box(&p), &v, &face, &BodyVelocity::zero(), &mut out);
        black_box(out.normal_force)
    });
}

/// Depth at which `force(depth)` (increasing) reaches 2 N.
fn bisect(mut force: impl FnMut(f64) -> f64) -> f64 {
    let (mut lo, mut hi) = (-0.02, 0.02);
    for _ in 0..80 {
        let mid = 0.5 * (lo + hi);
        if force(mid) < 2.0 { lo = mid } else { hi = mid }
    }
    let d = 0.5 * (lo + hi);
    assert!((force(d) - 2.0).abs() < 1e-3);
    d
}

fn against<'a>(m: &'a ContactModel, face: &'a FacePlane, z: &'a BodyVelocity) -> Against<'a> {
    Against {
        contact: m,
        face,
        box_velocity: z,
    }
}

fn mount_setup() -> (ContactModel, Mount, FacePlane, Isometry3<f64>) {
    let m = model();
    let mount = Mount::new(MountParams::from_geometry(&PadGeometry::default())).unwrap();
    let face = FacePlane::unbounded(Isometry3::identity());
    // Nominal pad 10° misaligned, pressed to 2 N on the mount (as in
    // tests/suite/sim_mount.rs).
    let mis = 10f64.to_radians();
    let z = BodyVelocity::zero();
    let mut out = ContactResult::default();
    let depth = bisect(|d| {
        let s = mount.solve_contact(
            Hand {
                pose: &pose(d, mis),
                velocity: &z,
            },
            against(&m, &face, &z),
            &Vector2::zeros(),
            &mut out,
        );
        assert!(s.converged);
        out.normal_force
    });
    let hand = pose(depth, mis);
    (m, mount, face, hand)
}

#[divan::bench]
fn mount_solve_cold(b: divan::Bencher) {
    let (m, mount, face, hand) = mount_setup();
    let z = BodyVelocity::zero();
    let mut out = ContactResult::default();
    b.bench_local(|| {
        let s = mount.solve_contact(
            Hand {
                pose: black_box(&hand),
                velocity: &z,
            },
            against(&m, &face, &z),
            &Vector2::zeros(),
            &mut out,
        );
        black_box(s.tilt)
    });
}

#[divan::bench]
fn mount_solve_warm(b: divan::Bencher) {
    let (m, mount, face, hand) = mount_setup();
    let z = BodyVelocity::zero();
    let mut out = ContactResult::default();
    let sol = mount.solve_contact(
        Hand {
            pose: &hand,
            velocity: &z,
        },
        against(&m, &face, &z),
        &Vector2::zeros(),
        &mut out,
    );
    // The hand moved 1 µm deeper since the last step (1 mm/s at 1 kHz).
    let hand2 = Translation3::new(0.0, 0.0, -1e-6) * hand;
    b.bench_local(|| {
        let s = mount.solve_contact(
            Hand {
                pose: black_box(&hand2),
                velocity: &z,
            },
            against(&m, &face, &z),
            &sol.tilt,
            &mut out,
        );
        black_box(s.tilt)
    });
}

/// The full scene (both arms on their servos, both mounted pads squeezing
/// the exp3 box on its table, the box, the load cells), settled first:
/// one integration step (1/1020 s) and one 85 Hz control period (12 steps).
fn full_scene() -> (padgrip::robot::Robot, padgrip::sim::scene::Scene) {
    use padgrip::control::tracking::{PadCommand, Settings, Tracker};
    use padgrip::exec::sim_target::scene_params;
    use padgrip::sim::scene::Scene;
    let robot = repo::nao();
    let plan = repo::plan("exp3_lift_vertical.plan.json");
    let params = scene_params(&robot, &plan, 1);
    let mut tr = Tracker::new(&robot, Settings::default()).unwrap();
    let mut q = Vec::new();
    let cmd = |ds| PadCommand {
        ds,
        rotation: nalgebra::Matrix3::identity(),
    };
    tr.solve(&robot, &plan.nodes[0].q, &[cmd(0.0), cmd(0.0)], &mut q)
        .unwrap();
    let mut scene = Scene::new(&robot, params, &q, &plan.nodes[0].box_.to_isometry()).unwrap();
    tr.solve(
        &robot,
        &plan.nodes[0].q,
        &[cmd(-0.005), cmd(-0.005)],
        &mut q,
    )
    .unwrap();
    scene.set_command(&q);
    scene.advance(&robot, 1.0).unwrap();
    assert!(scene.truth().normal_force.iter().all(|f| *f > 1.0));
    (robot, scene)
}

#[divan::bench]
fn scene_step(b: divan::Bencher) {
    let (robot, scene) = full_scene();
    b.with_inputs(|| scene.clone())
        .bench_local_refs(|s| s.step(black_box(&robot)).unwrap());
}

#[divan::bench]
fn scene_control_period(b: divan::Bencher) {
    let (robot, scene) = full_scene();
    b.with_inputs(|| scene.clone())
        .bench_local_refs(|s| s.advance(black_box(&robot), 1.0 / 85.0).unwrap());
}
