//! `padgrip execute` on the simulator: the paper's experiments' outcomes on
//! the committed plans, determinism, and bad plans refused before anything
//! moves (exit 2).
//!
//! Thresholds are the targets (force RMSE ≤ 0.2 N, slip ≤ 2 mm and
//! ≤ 2° for the hybrid controller); the measured figures are in
//! docs/experiments.md.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use crate::support::cli::padgrip;
use padgrip::exec::sim_target::{SimTarget, Support};
use padgrip::exec::{self, Controller, Outcome, Settings};
use serde_json::Value;

use crate::support::repo;
use repo::{root, sim_setup};

fn run(plan: &str, settings: Settings, support: Support, seed: u64) -> Outcome {
    let s = sim_setup(plan, seed);
    let mut target = SimTarget::new(
        s.robot.clone(),
        s.scene,
        s.plan.nodes[0].box_.to_isometry(),
        support,
    );
    exec::execute(
        exec::Job {
            robot: &s.robot,
            plan: &s.plan,
            calibration: &s.calibration,
            settings: &settings,
        },
        exec::RunIo::new(&mut target, &AtomicBool::new(false)),
    )
    .unwrap()
}

#[test]
fn exp1_tracks_two_newtons_and_keeps_the_box() {
    let o = run(
        "exp1_horizontal.plan.json",
        Settings::default(),
        Support::Release,
        1,
    );
    let m = &o.metrics;
    assert!(o.error.is_none(), "{:?}", o.error);
    let f = &m.force_after_grasp;
    assert!(f.rmse.unwrap() <= 0.2, "force RMSE {:?}", f.rmse);
    assert!((f.mean_reference.unwrap() - 2.0).abs() < 1e-9);
    assert!(!m.dropped);
    // Slip at the contacts, and the box frame's motion in the pads (which
    // includes rocking) too.
    let slip = m.slip.as_ref().unwrap();
    assert!(slip.sliding_max_m <= 2e-3, "{slip:?}");
    assert!(slip.twist_max_deg <= 2.0, "{slip:?}");
    let motion = m.box_motion_in_pad.as_ref().unwrap();
    assert!(motion.translation_max_m <= 2e-3, "{motion:?}");
    assert!(motion.rotation_max_deg <= 2.0, "{motion:?}");
    // The true CoP (what the pads really feel) stays within the 10 mm
    // threshold ≥ 95 % of the time after the grasp.
    for c in m.true_cop_after_grasp.as_ref().unwrap() {
        assert!(c.within_dead_zone.unwrap() >= 0.95, "{c:?}");
    }
    // Every tracking node met its hard rows.
    assert_eq!(m.tracking_least_squares, 0);
    assert!(m.tracking_max_hard_residual < 1e-8);
}

#[test]
fn exp2_reference_steps_up_and_down_and_the_force_follows() {
    let o = run(
        "exp2_vertical.plan.json",
        Settings::default(),
        Support::Release,
        1,
    );
    assert!(o.error.is_none(), "{:?}", o.error);
    let track: Vec<_> = o
        .samples
        .iter()
        .filter(|s| s.phase == "track" || s.phase == "hold")
        .collect();
    let (kmax, peak) = track
        .iter()
        .enumerate()
        .map(|(k, s)| (k, s.force_reference))
        .fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
    // The lowest reference before the peak (the live requirement follows
    // the measured CoPs, which settle during the first periods of the
    // track).
    let first = track[..=kmax]
        .iter()
        .map(|s| s.force_reference)
        .fold(f64::INFINITY, f64::min);
    let last = track.last().unwrap().force_reference;
    assert!(peak > first + 0.3, "reference {first} → peak {peak}");
    assert!(last < peak - 0.3, "reference peak {peak} → end {last}");
    // The measured mean force follows: within 0.25 N of the peak reference
    // over the last 0.3 s at the peak.
    let at_peak: Vec<f64> = track
        .iter()
        .take(kmax + 1)
        .rev()
        .take_while(|s| s.force_reference == peak)
        .map(|s| s.force_mean)
        .collect();
    let tail = &at_peak[..at_peak.len().min(25)];
    let mean = tail.iter().sum::<f64>() / tail.len() as f64;
    assert!(
        (mean - peak).abs() < 0.25,
        "force {mean} at reference {peak}"
    );
}

#[test]
fn exp4_tilted_box_hybrid_holds_where_force_only_slips() {
    let hybrid = run(
        "exp4_lift_tilted.plan.json",
        Settings {
            misalign_deg: 10.0,
            force_override: Some(2.0),
            ..Settings::default()
        },
        Support::Table,
        1,
    );
    let force_only = run(
        "exp4_lift_tilted.plan.json",
        Settings {
            controller: Controller::ForceOnly,
            misalign_deg: 10.0,
            force_override: Some(2.0),
            ..Settings::default()
        },
        Support::Table,
        1,
    );
    let h = hybrid.metrics.slip.clone().unwrap();
    let f = force_only.metrics.slip.clone().unwrap();
    assert!(hybrid.error.is_none(), "{:?}", hybrid.error);
    assert!(h.sliding_max_m <= 2e-3 && h.twist_max_deg <= 2.0, "{h:?}");
    assert!(
        f.twist_max_deg > 5.0 && f.twist_max_deg > 3.0 * h.twist_max_deg,
        "force-only {f:?} vs hybrid {h:?}"
    );
}

/// Issue 16: exp1's measured CoP inside 10 mm ≥ 95 % of the time on both
/// pads for seeds 1–5 (other load-cell errors), with the slip at the
/// contacts within 2 mm / 2°: the aligner acts from 8 mm toward 4 mm.
#[test]
fn exp1_cop_stays_inside_the_band_on_five_seeds() {
    for seed in 1..=5 {
        let o = run(
            "exp1_horizontal.plan.json",
            Settings::default(),
            Support::Release,
            seed,
        );
        let m = &o.metrics;
        assert!(o.error.is_none(), "seed {seed}: {:?}", o.error);
        for c in &m.cop_after_grasp {
            assert!(c.within_dead_zone.unwrap() >= 0.95, "seed {seed}: {c:?}");
        }
        let slip = m.slip.as_ref().unwrap();
        assert!(
            slip.sliding_max_m <= 2e-3 && slip.twist_max_deg <= 2.0,
            "seed {seed}: {slip:?}"
        );
    }
}

/// Issue 16's squeeze spike: exp3 hybrid at 4 N with a 0.3 N·m/rad mount
/// and 10° misalignment stopped on a 24 N left-pad force. The squeeze ramp
/// and the capped alignment step keep every squeeze force, true and
/// measured, within 1.5× the reference, and the grasp is established.
#[test]
fn exp3_squeeze_with_a_soft_mount_stays_within_the_reference() {
    let mut s = sim_setup("exp3_lift_vertical.plan.json", 1);
    s.scene.mount.stiffness = 0.3;
    let mut target = SimTarget::new(
        s.robot.clone(),
        s.scene,
        s.plan.nodes[0].box_.to_isometry(),
        Support::Table,
    );
    let settings = Settings {
        misalign_deg: 10.0,
        force_override: Some(4.0),
        ..Settings::default()
    };
    let o = exec::execute(
        exec::Job {
            robot: &s.robot,
            plan: &s.plan,
            calibration: &s.calibration,
            settings: &settings,
        },
        exec::RunIo::new(&mut target, &AtomicBool::new(false)),
    )
    .unwrap();
    assert!(o.error.is_none(), "{:?}", o.error);
    assert!(o.metrics.grasp_time.is_some());
    let squeeze: Vec<_> = o.samples.iter().filter(|x| x.phase == "squeeze").collect();
    let true_peak = squeeze
        .iter()
        .filter_map(|x| x.true_force)
        .map(|f| f[0].max(f[1]))
        .fold(0.0, f64::max);
    let measured_peak = squeeze
        .iter()
        .map(|x| x.force[0].max(x.force[1]))
        .fold(0.0, f64::max);
    println!("squeeze peaks: true {true_peak:.2} N, measured {measured_peak:.2} N (reference 4 N)");
    assert!(true_peak <= 1.5 * 4.0 && measured_peak <= 1.5 * 4.0);
    // The reference in effect never steps: it rises at most `ramp` per period.
    assert!(
        squeeze
            .windows(2)
            .all(|w| w[1].force_reference - w[0].force_reference <= settings.force.ramp + 1e-9)
    );
}

/// The slip decomposition against closed forms: a box rolling on the
/// contact point (rocking), turning about the pad normal through it
/// (twist) and sliding in the pad plane, each alone and combined.
#[test]
fn slip_is_taken_apart_into_sliding_twist_and_rocking() {
    use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector2, Vector3};
    use padgrip::exec::metrics::pad_slip;
    // Box frame 30 mm in front of the pad, contact on the rim at (0, −24) mm.
    let rel0 = Isometry3::from_parts(
        Translation3::new(0.002, 0.001, 0.03),
        UnitQuaternion::from_euler_angles(0.1, -0.05, 0.3),
    );
    let c0 = Vector2::new(0.0, -0.024);
    let c = Point3::new(c0.x, c0.y, 0.0);
    // A motion of the box given in the pad frame about the point c.
    let about = |r: UnitQuaternion<f64>, t: Vector3<f64>| {
        Isometry3::from_parts(Translation3::from(t + c.coords), r)
            * Isometry3::from_parts(Translation3::from(-c.coords), UnitQuaternion::identity())
            * rel0
    };
    let a = 3f64.to_radians();
    // Rocking about the rim tangent (pad x) through the contact.
    let (s, tw, rk) = pad_slip(
        &rel0,
        &about(
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), a),
            Vector3::zeros(),
        ),
        &c0,
    );
    assert!(s < 1e-12 && tw.abs() < 1e-12 && (rk - a).abs() < 1e-12);
    // The old figure reads this rocking as translation of the box origin.
    let rel = about(
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), a),
        Vector3::zeros(),
    );
    let moved = (rel0.inverse() * rel).translation.vector.norm();
    assert!(moved > 1e-3, "{moved}");
    // Twist about the pad normal through the contact.
    let (s, tw, rk) = pad_slip(
        &rel0,
        &about(
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -a),
            Vector3::zeros(),
        ),
        &c0,
    );
    assert!(s < 1e-12 && (tw + a).abs() < 1e-12 && rk.abs() < 1e-12);
    // Sliding in the plane (the normal component is not sliding).
    let (s, tw, rk) = pad_slip(
        &rel0,
        &about(UnitQuaternion::identity(), Vector3::new(3e-4, -4e-4, 2e-4)),
        &c0,
    );
    assert!((s - 5e-4).abs() < 1e-12 && tw.abs() < 1e-12 && rk.abs() < 1e-12);
    // All three: swing (rocking) after twist, composed as q = swing · twist.
    let q = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 2.0 * a)
        * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), a);
    let (s, tw, rk) = pad_slip(&rel0, &about(q, Vector3::new(1e-3, 0.0, 0.0)), &c0);
    assert!((s - 1e-3).abs() < 1e-12, "{s}");
    assert!(
        (tw - a).abs() < 1e-12 && (rk - 2.0 * a).abs() < 1e-12,
        "{tw} {rk}"
    );
}

fn execute(plan: &Path) -> (Option<i32>, String, String) {
    let out = padgrip()
        .current_dir(root())
        .args(["execute", "-q"])
        .arg(plan)
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn the_same_seed_gives_the_same_run() {
    let plan = root().join("plans/exp3_lift_vertical.plan.json");
    let (c1, a, e1) = execute(&plan);
    let (c2, b, _) = execute(&plan);
    assert_eq!(c1, Some(0), "{e1}");
    assert_eq!(c2, Some(0));
    assert_eq!(a, b);
    let m: Value = serde_json::from_str(&a).unwrap();
    assert_eq!(m["dropped"], false);
}

fn edited_plan(edit: impl Fn(&mut Value)) -> (crate::support::TempDir, PathBuf) {
    let text = std::fs::read_to_string(root().join("plans/exp1_horizontal.plan.json")).unwrap();
    let mut v: Value = serde_json::from_str(&text).unwrap();
    edit(&mut v);
    // A deliberate edit, re-sealed (as `padgrip seal` does), so the
    // executor's own checks are what refuses it.
    v.as_object_mut().unwrap().remove("body_sha256");
    let dir = crate::support::tempdir().unwrap();
    let p = dir.path().join("plan.json");
    let sealed = match serde_json::from_value::<padgrip::plan::file::Plan>(v.clone()) {
        Ok(plan) => plan.to_json(),
        Err(_) => serde_json::to_string_pretty(&v).unwrap(),
    };
    std::fs::write(&p, sealed).unwrap();
    (dir, p)
}

#[test]
fn a_plan_for_another_robot_is_refused_before_motion() {
    let (_d, p) = edited_plan(|v| {
        v["joints"][0] = Value::from("LShoulderYaw");
    });
    let (code, out, err) = execute(&p);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("another robot"), "{err}");
    assert!(err.contains("LShoulderYaw"), "{err}");
    assert!(out.is_empty(), "nothing ran: {out}");
}

#[test]
fn a_corrupt_plan_is_refused() {
    let dir = crate::support::tempdir().unwrap();
    let p = dir.path().join("plan.json");
    let text = std::fs::read_to_string(root().join("plans/exp1_horizontal.plan.json")).unwrap();
    std::fs::write(&p, &text[..text.len() / 2]).unwrap();
    let (code, out, err) = execute(&p);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("plan.json"), "{err}");
    assert!(out.is_empty());
}

#[test]
fn an_unknown_plan_format_is_refused() {
    let (_d, p) = edited_plan(|v| {
        v["format"] = Value::from("padgrip.plan/9");
    });
    let (code, _, err) = execute(&p);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("padgrip.plan/9"), "{err}");
}

#[test]
fn a_plan_outside_the_joint_limits_is_refused() {
    let (_d, p) = edited_plan(|v| {
        v["nodes"][3]["q"][0] = Value::from(3.0);
    });
    let (code, _, err) = execute(&p);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("node 3"), "{err}");
}

#[test]
fn the_run_log_is_written_and_closed() {
    let bytes = crate::support::cli::run_log("exp3_lift_vertical.plan.json");
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let topics: Vec<String> = summary.channels.values().map(|c| c.topic.clone()).collect();
    for t in [
        "/joints/command",
        "/pads/left",
        "/control",
        "/truth",
        "/events",
    ] {
        assert!(topics.iter().any(|x| x == t), "{t} in {topics:?}");
    }
    let n = mcap::MessageStream::new(&bytes).unwrap().count();
    assert!(n > 500, "{n} messages");
    // No partial file left behind: `run_log` asserts the log is the only
    // file in its directory.
}

/// Bad options are refused before anything runs (exit 2, the cause named).
#[test]
fn bad_options_are_refused() {
    let cases: [(&[&str], &str); 6] = [
        (&["--force", "0.2"], "f_d1"),
        (&["--force", "-1"], "f_d1"),
        (&["--mount-stiffness", "-1"], "--mount-stiffness"),
        (&["--force-ceiling", "3"], "ceiling"),
        (&["--dry-run"], "--target nao"),
        (&["--target", "nao"], "--robot"),
    ];
    for (args, needle) in cases {
        let out = padgrip()
            .current_dir(root())
            .args(["execute", "-q", "plans/exp3_lift_vertical.plan.json"])
            .args(args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(out.stdout.is_empty(), "{args:?}: nothing ran");
    }
}

/// `--plot` writes the three-panel figure (force, CoP, slip: 900 × 900 px)
/// and `--samples` one CSV row per control period, the same count the
/// metrics report for the tracked periods plus the squeeze.
#[test]
fn the_figure_and_the_samples_are_written() {
    let dir = crate::support::tempdir().unwrap();
    let png = dir.path().join("figs/run.png");
    let csv = dir.path().join("run.csv");
    let out = padgrip()
        .current_dir(root())
        .args([
            "execute",
            "-q",
            "plans/exp3_lift_vertical.plan.json",
            "--plot",
        ])
        .arg(&png)
        .arg("--samples")
        .arg(&csv)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    let img = tiny_skia::Pixmap::decode_png(&std::fs::read(&png).unwrap()).unwrap();
    assert_eq!((img.width(), img.height()), (900, 900));
    let m: Value = serde_json::from_slice(&out.stdout).unwrap();
    let text = std::fs::read_to_string(&csv).unwrap();
    let rows: Vec<&str> = text.lines().skip(1).collect();
    let tracked = rows
        .iter()
        .filter(|r| r.contains(",track,") || r.contains(",hold,"))
        .count();
    assert_eq!(
        tracked as u64,
        m["force_after_grasp"]["periods"].as_u64().unwrap()
    );
    assert!(rows.iter().any(|r| r.contains(",squeeze,")));
    assert!(text.starts_with("t,phase,force_left,force_right,"));
}
