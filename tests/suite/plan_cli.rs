//! `padgrip plan` and `padgrip diff` from the outside: every class of bad
//! task (exit 2, the cause named), infeasible and unreachable goals (exit 1,
//! the waypoint named), the bundled tasks, determinism, and that nothing is
//! written when planning fails.

use std::path::{Path, PathBuf};

use crate::support::cli::padgrip;
use serde_json::Value;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The NAO configuration of the repository, by absolute path (the tasks
/// below live in a temp dir).
fn robot() -> String {
    root().join("robots/nao.yaml").display().to_string()
}

/// A small valid task (2 cm sideways, N = 10) with `edit` applied to its text.
fn task_text(edit: impl Fn(String) -> String) -> String {
    let text = format!(
        "robot: {}\n\
         box:\n  mass: 0.1\n  size: [0.10, 0.10, 0.10]\n\
         grasp:\n  box_pose: {{position: [0.16, 0.0, 0.02]}}\n\
         motion:\n  goal:\n    translation: [0.0, -0.02, 0.0]\n\
         nodes: 10\n",
        robot()
    );
    edit(text)
}

/// `padgrip diff plans/NAME.plan.json OUTPUT` passes (exit 0, default
/// tolerances).
fn assert_diff_clean(name: &str, output: &Path) {
    let d = padgrip()
        .arg("diff")
        .arg(root().join(format!("plans/{name}.plan.json")))
        .arg(output)
        .output()
        .unwrap();
    assert_eq!(
        d.status.code(),
        Some(0),
        "{name}: {}",
        String::from_utf8_lossy(&d.stdout)
    );
}

struct Run {
    code: Option<i32>,
    stdout: String,
    stderr: String,
    output: PathBuf,
    _dir: crate::support::TempDir,
}

/// Write `text` as `task.yaml` in a fresh temp dir and plan it into
/// `out/plan.json` there.
fn plan_text(text: &str) -> Run {
    let dir = crate::support::tempdir().unwrap();
    let task = dir.path().join("task.yaml");
    std::fs::write(&task, text).unwrap();
    plan_file(&task, dir)
}

fn plan_file(task: &Path, dir: crate::support::TempDir) -> Run {
    let output = dir.path().join("out").join("plan.json");
    let out = padgrip()
        .arg("plan")
        .arg("-q")
        .arg(task)
        .arg("-o")
        .arg(&output)
        .output()
        .unwrap();
    Run {
        code: out.status.code(),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
        output,
        _dir: dir,
    }
}

/// Planning `text` fails with `code`, every needle is in stderr, and no
/// plan file was written.
fn fails(text: &str, code: i32, needles: &[&str]) -> Run {
    let r = plan_text(text);
    assert_eq!(r.code, Some(code), "stderr: {}", r.stderr);
    for n in needles {
        assert!(r.stderr.contains(n), "`{n}` not in: {}", r.stderr);
    }
    assert!(!r.output.exists(), "a plan was written despite exit {code}");
    r
}

/// The number printed between `before` and `after` in `text`.
fn number_between(text: &str, before: &str, after: &str) -> f64 {
    text.split(before)
        .nth(1)
        .and_then(|s| s.split(after).next())
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or_else(|| panic!("no number between `{before}` and `{after}` in: {text}"))
}

fn read_plan(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn vec3(v: &Value) -> [f64; 3] {
    let a = v.as_array().unwrap();
    [0, 1, 2].map(|i| a[i].as_f64().unwrap())
}

// ---------------------------------------------------------------- bad tasks

#[test]
fn small_task_plans() {
    // The base task of the failure tests is itself valid: each failure below
    // is caused by its one edit.
    let r = plan_text(&task_text(|t| t));
    assert_eq!(r.code, Some(0), "stderr: {}", r.stderr);
    assert!(r.stdout.contains("converged"), "{}", r.stdout);
    let p = read_plan(&r.output);
    assert_eq!(p["nodes"].as_array().unwrap().len(), 10);
}

#[test]
fn unknown_top_level_field_names_line_and_column() {
    fails(
        &task_text(|t| t + "colour: red\n"),
        2,
        &["task.yaml", "unknown field `colour`", "line 11 column 1"],
    );
}

#[test]
fn unknown_nested_field_names_line_and_column() {
    fails(
        &task_text(|t| t.replace("box:\n", "box:\n  weight_kg: 0.1\n")),
        2,
        &["unknown field `weight_kg`", "line 3 column 3", "mass"],
    );
}

#[test]
fn wrong_type_names_line_and_column() {
    fails(
        &task_text(|t| t.replace("mass: 0.1", "mass: \"heavy\"")),
        2,
        &["task.yaml", "line 3 column 9"],
    );
    fails(
        &task_text(|t| t.replace("nodes: 10", "nodes: ten")),
        2,
        &["task.yaml", "line 10"],
    );
}

#[test]
fn negative_mass_is_rejected() {
    fails(
        &task_text(|t| t.replace("mass: 0.1", "mass: -0.1")),
        2,
        &["box.mass", "must be in (0, 100] kg", "-0.1"],
    );
}

#[test]
fn too_few_nodes_are_rejected() {
    // N < 2: there must be a start and a goal node (N = 2 is valid: the
    // straight line between them, checked like any plan).
    fails(
        &task_text(|t| t.replace("nodes: 10", "nodes: 1")),
        2,
        &["nodes", "2..=1000", "got 1"],
    );
}

#[test]
fn missing_robot_file_is_named() {
    fails(
        &task_text(|t| t.replace(&robot(), "no_such_robot.yaml")),
        2,
        &["no_such_robot.yaml", "cannot read"],
    );
}

#[test]
fn unknown_grasp_joint_is_named() {
    fails(
        &task_text(|t| {
            t.replace(
                "box_pose: {position: [0.16, 0.0, 0.02]}",
                "joints: {LShoulderPitch: 1.0, LFoo: 0.0}",
            )
        }),
        2,
        &["grasp.joints", "unknown joint `LFoo`", "LShoulderPitch"],
    );
}

#[test]
fn both_grasp_forms_are_rejected() {
    fails(
        &task_text(|t| {
            t.replace(
                "box_pose: {position: [0.16, 0.0, 0.02]}",
                "box_pose: {position: [0.16, 0.0, 0.02]}\n  joints: {LShoulderPitch: 1.0}",
            )
        }),
        2,
        &["grasp", "not both"],
    );
}

#[test]
fn out_of_range_solver_setting_is_named() {
    fails(
        &task_text(|t| t + "solver:\n  shrink: 1.5\n"),
        2,
        &["solver.shrink", "(0, 1)"],
    );
}

// ------------------------------------------------------- infeasible goals

#[test]
fn unreachable_goal_names_the_waypoint() {
    // 0.3 m up is far outside NAO's reach with a 0.10 m box between the pads.
    let r = fails(
        &task_text(|t| t.replace("[0.0, -0.02, 0.0]", "[0.0, 0.0, 0.3]")),
        1,
        &["motion.goal", "unreachable", "box_position"],
    );
    // The target is the start centre (0.16, 0, 0.02) m plus 0.3 m in z.
    assert!(r.stderr.contains("0.320] m"), "{}", r.stderr);
}

#[test]
fn unreachable_via_point_names_the_via() {
    let r = fails(
        &task_text(|t| {
            t.replace(
                "  goal:\n",
                "  via:\n    - translation: [0.3, 0.0, 0.0]\n  goal:\n",
            )
        }),
        1,
        &["motion.via[0]", "unreachable"],
    );
    assert!(!r.stderr.contains("motion.goal"), "{}", r.stderr);
}

#[test]
fn a_failed_plan_leaves_an_existing_output_alone() {
    let dir = crate::support::tempdir().unwrap();
    let task = dir.path().join("task.yaml");
    std::fs::write(
        &task,
        task_text(|t| t.replace("[0.0, -0.02, 0.0]", "[0.0, 0.0, 0.3]")),
    )
    .unwrap();
    let output = dir.path().join("old.plan.json");
    std::fs::write(&output, "previous contents").unwrap();
    let out = padgrip()
        .args(["plan", "-q"])
        .arg(&task)
        .arg("-o")
        .arg(&output)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(
        std::fs::read_to_string(&output).unwrap(),
        "previous contents"
    );
}

/// exp1 with its relative `robot:` path made absolute and `edit` applied.
fn exp1_text(edit: impl Fn(String) -> String) -> String {
    let text = std::fs::read_to_string(root().join("tasks/exp1_horizontal.yaml")).unwrap();
    assert!(text.contains("robot: ../robots/nao.yaml\n"));
    edit(text.replace("robot: ../robots/nao.yaml", &format!("robot: {}", robot())))
}

#[test]
fn exact_mode_on_exp1_reports_the_miss() {
    // The paper's constraint set (9 rows on 10 joints) only lets the grasp
    // move forward-and-up along a circle: a 4 cm sideways move cannot be
    // approached at all, so the miss is the whole 40 mm (peer study: 40 mm).
    let text = exp1_text(|t| t.replace("mode: rigid", "mode: exact"));
    assert!(text.contains("mode: exact"));
    let r = fails(
        &text,
        1,
        &[
            "motion.via[0]",
            "infeasible in exact mode",
            "box_position",
            "node 20",
            "misses by",
        ],
    );
    let miss = number_between(&r.stderr, "misses by ", " mm");
    assert!((miss - 40.0).abs() < 1.0, "miss {miss} mm");
}

/// The largest `pad_twist_deg` over a plan's segments.
fn max_pad_twist(plan: &Value) -> f64 {
    plan["segments"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["pad_twist_deg"].as_f64().unwrap())
        .fold(0.0, f64::max)
}

#[test]
fn normal_mode_twist_beyond_the_limit_is_refused_with_node_and_angle() {
    // exp1 in normal mode: the pads spin independently, their relative
    // rotation about the normal reaches 19.1° (docs/planner.md), which the
    // tilt-only mounts cannot follow. The default limit is 1°.
    let text = exp1_text(|t| t.replace("mode: rigid", "mode: normal"));
    let r = fails(
        &text,
        1,
        &[
            "constraints.max_pad_twist_deg",
            "about its normal",
            "at node",
            "limit 1°",
            "mode `rigid`",
        ],
    );
    let deg = number_between(&r.stderr, "right pad by ", "°");
    assert!((deg - 19.1).abs() < 0.5, "twist {deg}°");
}

#[test]
fn an_accepted_twist_is_planned_and_reported_per_segment() {
    let text = exp1_text(|t| t.replace("mode: rigid", "mode: normal\n  max_pad_twist_deg: 30"));
    let r = plan_text(&text);
    assert_eq!(r.code, Some(0), "stderr: {}", r.stderr);
    let plan = read_plan(&r.output);
    let twist = max_pad_twist(&plan);
    assert!((twist - 19.1).abs() < 0.5, "largest pad twist {twist}°");
    assert!(
        r.stdout.contains(&format!("pad twist up to {twist:.1}°")),
        "{}",
        r.stdout
    );
    // The first segment starts at the grasp: no twist at node 1.
    let first = plan["segments"][0]["pad_twist_deg"].as_f64().unwrap();
    assert!(first < twist, "first segment {first}° vs largest {twist}°");
    // The executor says so before any motion (a dry run moves nothing).
    let out = padgrip()
        .args([
            "execute",
            "--quiet",
            "--target",
            "nao",
            "--dry-run",
            "--robot-config",
        ])
        .arg(robot())
        .arg(&r.output)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    assert!(
        stderr.contains(&format!(
            "note: this plan turns the right pad by {twist:.1}°"
        )),
        "{stderr}"
    );
}

#[test]
fn a_rigid_plan_executes_without_a_twist_note() {
    let out = padgrip()
        .args(["execute", "--quiet", "--target", "nao", "--dry-run"])
        .arg(root().join("plans/exp1_horizontal.plan.json"))
        .current_dir(root())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    assert!(!stderr.contains("turns the right pad"), "{stderr}");
}

#[test]
fn out_of_range_twist_limit_is_bad_input() {
    let text = exp1_text(|t| t.replace("mode: rigid", "mode: normal\n  max_pad_twist_deg: -1"));
    fails(&text, 2, &["constraints.max_pad_twist_deg", "[0, 180]"]);
}

// ------------------------------------------------------------ bundled tasks

const BUNDLED: [&str; 4] = [
    "exp1_horizontal",
    "exp2_vertical",
    "exp3_lift_vertical",
    "exp4_lift_tilted",
];

/// Plan a bundled task in place (its relative robot path as committed).
fn plan_bundled(name: &str, output: &Path) -> std::process::Output {
    padgrip()
        .arg("plan")
        .arg("-q")
        .arg(root().join(format!("tasks/{name}.yaml")))
        .arg("-o")
        .arg(output)
        .output()
        .unwrap()
}

#[test]
fn bundled_tasks_plan_and_match_the_committed_plans() {
    let dir = crate::support::tempdir().unwrap();
    for name in BUNDLED {
        let output = dir.path().join(format!("{name}.plan.json"));
        let out = plan_bundled(name, &output);
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert_eq!(
            out.status.code(),
            Some(0),
            "{name}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(stdout.contains("converged"), "{name}: {stdout}");
        let p = read_plan(&output);
        assert_eq!(p["format"], "padgrip.plan/1");
        assert_eq!(p["solver"]["status"], "converged");
        assert!(p["solver"]["max_violation"].as_f64().unwrap() <= 1e-8);
        let nodes = p["nodes"].as_array().unwrap();
        let segments = p["segments"].as_array().unwrap();
        assert_eq!(segments.len(), nodes.len() - 1, "{name}");
        // Rigid mode holds the pads' relative pose on every node (rows
        // converged to 1e-8 rad): no relative twist.
        assert!(
            max_pad_twist(&p) < 1e-5,
            "{name}: pad twist {}°",
            max_pad_twist(&p)
        );
        let initial = p["initial_force"].as_f64().unwrap();
        for (k, s) in segments.iter().enumerate() {
            // Every segment keeps the task's 10 mm collision margin, and its
            // reference is the larger of the requirement and the initial one.
            assert!(s["min_distance"].as_f64().unwrap() >= 0.01, "{name} {k}");
            let f = s["force_reference"].as_f64().unwrap();
            let exact = s["force_exact"].as_f64().unwrap();
            assert!((f - exact.max(initial)).abs() < 1e-12, "{name} {k}");
            // Node times increase by at least timing.min_segment_time (0.1 s).
            let dt = nodes[k + 1]["t"].as_f64().unwrap() - nodes[k]["t"].as_f64().unwrap();
            assert!(dt >= 0.1 - 1e-12, "{name} {k}: dt {dt}");
        }
        // `.ci/run`'s check: the fresh plan equals the committed one within
        // padgrip diff's default tolerances.
        assert_diff_clean(name, &output);
    }
}

#[test]
fn exp1_reaches_its_waypoints_and_needs_the_closed_form_force() {
    let dir = crate::support::tempdir().unwrap();
    let output = dir.path().join("exp1.plan.json");
    let out = plan_bundled("exp1_horizontal", &output);
    assert_eq!(out.status.code(), Some(0));
    let p = read_plan(&output);
    let nodes = p["nodes"].as_array().unwrap();
    // Two legs of N = 20 sharing the via node: 39 nodes, the via at node 20.
    assert_eq!(nodes.len(), 39);
    let box_at = |k: usize| vec3(&nodes[k]["box"]["position"]);
    let start = box_at(0);
    // The start grasp is solved by IK to 1e-8: the box centre is at the
    // task's (0.16, 0, 0.02) m.
    for (a, b) in start.iter().zip([0.16, 0.0, 0.02]) {
        assert!((a - b).abs() < 1e-6, "start {start:?}");
    }
    let via = box_at(19);
    let goal = box_at(38);
    for i in 0..3 {
        let want = start[i] + [0.0, -0.04, 0.0][i];
        assert!((via[i] - want).abs() < 1e-6, "via {via:?}");
        assert!((goal[i] - start[i]).abs() < 1e-6, "goal {goal:?}");
    }
    // Force: a 100 g box with its CoM at the centre, pads facing along ±y.
    // Each pad carries half the weight in pure shear, so the minimum squeeze
    // is m g / (2 μ (1 − margin)) = 0.1·9.81 / (2·0.8·0.9) = 0.68125 N, times
    // the safety factor 1.5 = 1.021875 N. The box tilts by a few degrees
    // along the motion (rigid mode), which changes this by well under 1 %.
    let segments = p["segments"].as_array().unwrap();
    for s in segments {
        let exact = s["force_exact"].as_f64().unwrap();
        assert!((exact / 1.021875 - 1.0).abs() < 0.01, "{exact}");
        // Below the 2 N initial reference, which is kept.
        assert_eq!(s["force_reference"].as_f64().unwrap(), 2.0);
    }
}

// ------------------------------------------------------ determinism, diff

#[test]
fn two_runs_are_byte_identical_and_diff_accepts_them() {
    let dir = crate::support::tempdir().unwrap();
    let a = dir.path().join("a.plan.json");
    let b = dir.path().join("b.plan.json");
    for out in [&a, &b] {
        assert_eq!(plan_bundled("exp1_horizontal", out).status.code(), Some(0));
    }
    assert!(std::fs::read(&a).unwrap() == std::fs::read(&b).unwrap());
    let same = padgrip().arg("diff").arg(&a).arg(&b).output().unwrap();
    let stdout = String::from_utf8_lossy(&same.stdout);
    assert_eq!(same.status.code(), Some(0), "{stdout}");
    assert!(stdout.contains("same within tolerance"), "{stdout}");

    // exp2 is a different motion: joints deviate far beyond 1e-6 rad.
    let other = padgrip()
        .arg("diff")
        .arg(&a)
        .arg(root().join("plans/exp2_vertical.plan.json"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&other.stdout);
    assert_eq!(other.status.code(), Some(1), "{stdout}");
    assert!(stdout.contains("> tol"), "{stdout}");
    assert!(stdout.contains("changed: task digest"), "{stdout}");
    assert!(
        String::from_utf8_lossy(&other.stderr).contains("beyond tolerance"),
        "{}",
        String::from_utf8_lossy(&other.stderr)
    );
}

#[test]
fn diff_with_loose_tolerances_accepts_a_different_plan() {
    // exp3 and exp4 differ only by the side tilt: the same joints within a
    // radian, pads within 1 m and 90°, forces within 10 N, times within 1 s.
    let out = padgrip()
        .arg("diff")
        .arg(root().join("plans/exp3_lift_vertical.plan.json"))
        .arg(root().join("plans/exp4_lift_tilted.plan.json"))
        .args([
            "--tol-rad",
            "1",
            "--tol-m",
            "1",
            "--tol-n",
            "10",
            "--tol-deg",
            "90",
            "--tol-s",
            "1",
        ])
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
}

#[test]
fn timings_go_to_the_run_section_which_diff_ignores() {
    let dir = crate::support::tempdir().unwrap();
    let output = dir.path().join("exp3.plan.json");
    let out = padgrip()
        .args(["plan", "-q", "--timings"])
        .arg(root().join("tasks/exp3_lift_vertical.yaml"))
        .arg("-o")
        .arg(&output)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    let p = read_plan(&output);
    assert!(p["run"]["seconds"].as_f64().unwrap() > 0.0);
    assert_eq!(p["run"]["padgrip_version"], env!("CARGO_PKG_VERSION"));
    // The committed plan has no `run` section.
    let committed = read_plan(&root().join("plans/exp3_lift_vertical.plan.json"));
    assert!(committed.get("run").is_none());
    assert_diff_clean("exp3_lift_vertical", &output);
}

#[test]
fn default_output_is_beside_a_task_outside_a_tasks_directory() {
    let dir = crate::support::tempdir().unwrap();
    let task = dir.path().join("small.yaml");
    std::fs::write(&task, task_text(|t| t)).unwrap();
    let out = padgrip()
        .current_dir(dir.path())
        .args(["plan", "-q", "small.yaml"])
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(!dir.path().join("plans").exists());
    let p = read_plan(&dir.path().join("small.plan.json"));
    assert_eq!(p["inputs"]["task"]["path"], "small.yaml");
}

fn diff_fails_on(text: &str, needles: &[&str]) {
    let dir = crate::support::tempdir().unwrap();
    let bad = dir.path().join("bad.plan.json");
    std::fs::write(&bad, text).unwrap();
    let good = root().join("plans/exp1_horizontal.plan.json");
    for (a, b) in [(&good, &bad), (&bad, &good)] {
        let out = padgrip().arg("diff").arg(a).arg(b).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{stderr}");
        for n in needles {
            assert!(stderr.contains(n), "`{n}` not in: {stderr}");
        }
    }
}

#[test]
fn diff_rejects_a_corrupt_plan() {
    diff_fails_on(
        "{\"format\": \"padgrip.plan/1\", \"nodes\": [",
        &["bad.plan.json", "not a plan file"],
    );
    let good = std::fs::read_to_string(root().join("plans/exp1_horizontal.plan.json")).unwrap();
    // Valid JSON, right format, a node missing a joint value.
    let mut v: Value = serde_json::from_str(&good).unwrap();
    v["nodes"][3]["q"].as_array_mut().unwrap().pop();
    diff_fails_on(
        &serde_json::to_string(&v).unwrap(),
        &["node 4 has 9 joint values", "10 joints"],
    );
}

#[test]
fn diff_rejects_an_unknown_format() {
    let good = std::fs::read_to_string(root().join("plans/exp1_horizontal.plan.json")).unwrap();
    assert!(good.contains("\"format\": \"padgrip.plan/1\""));
    diff_fails_on(
        &good.replace(
            "\"format\": \"padgrip.plan/1\"",
            "\"format\": \"padgrip.plan/9\"",
        ),
        &["unknown plan format `padgrip.plan/9`"],
    );
}

#[test]
fn diff_rejects_missing_files_and_negative_tolerances() {
    let good = root().join("plans/exp1_horizontal.plan.json");
    let out = padgrip()
        .arg("diff")
        .arg(&good)
        .arg("no_such.plan.json")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no_such.plan.json"));
    let out = padgrip()
        .arg("diff")
        .arg(&good)
        .arg(&good)
        .arg("--tol-m=-1")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--tol-m"));
}

// ------------------------------------------------------------- end nodes

/// `motion.goal_joints` is q[N]: the planner checks the fixed end nodes
/// against the grasp rows too, so a goal that breaks the closed chain exits
/// 1 naming `motion.goal_joints` (it used to pass as "converged").
#[test]
fn goal_joints_that_break_the_grasp_are_rejected() {
    // The robot's home posture (pads facing 0.10 m apart), and the same
    // with LShoulderPitch lowered by 0.2 rad: the left pad alone moves.
    let home = "{LShoulderPitch: 1.087419, LShoulderRoll: 0.187506, LElbowYaw: -1.490980, \
                LElbowRoll: -1.172975, LWristYaw: -0.203603, RShoulderPitch: 1.087681, \
                RShoulderRoll: -0.185713, RElbowYaw: 1.491916, RElbowRoll: 1.173664, \
                RWristYaw: 0.201593}";
    let moved = home.replace("LShoulderPitch: 1.087419", "LShoulderPitch: 0.887419");
    let text = task_text(|t| {
        t.replace(
            "box_pose: {position: [0.16, 0.0, 0.02]}",
            &format!("joints: {home}"),
        )
        .replace(
            "goal:\n    translation: [0.0, -0.02, 0.0]",
            &format!("goal_joints: {moved}"),
        )
    });
    assert!(text.contains("goal_joints"));
    fails(&text, 1, &["motion.goal_joints"]);
}
