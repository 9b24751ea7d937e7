//! The planner end to end through the library: the bundled tasks converge,
//! plans are deterministic, and collision constraints hold at and between
//! nodes when the unconstrained motion would violate them.

use std::path::Path;

use padgrip::plan::file::Plan;
use padgrip::plan::planner::{self, Options};
use padgrip::robot::Robot;
use padgrip::task;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn plan_file(path: &Path) -> (Plan, Robot) {
    let t = task::load(path).unwrap();
    let robot = Robot::load(&t.robot_path()).unwrap();
    (
        planner::plan(&t, &robot, &Options::default(), |_| {}).unwrap(),
        robot,
    )
}

#[test]
fn every_bundled_task_converges_with_tight_node_violation() {
    for name in [
        "exp1_horizontal",
        "exp2_vertical",
        "exp3_lift_vertical",
        "exp4_lift_tilted",
    ] {
        let (p, _) = plan_file(&root().join(format!("tasks/{name}.yaml")));
        assert_eq!(
            p.solver.status,
            padgrip::plan::sqp::Status::Converged,
            "{name}"
        );
        assert!(
            p.solver.max_violation <= 1e-8,
            "{name}: {}",
            p.solver.max_violation
        );
        assert_eq!(p.segments.len(), p.nodes.len() - 1);
        // Times increase; every segment's reference is at least the initial one.
        assert!(p.nodes.windows(2).all(|w| w[1].t > w[0].t), "{name}");
        assert!(
            p.segments
                .iter()
                .all(|s| s.force_reference >= p.initial_force),
            "{name}"
        );
        assert!(
            p.segments
                .iter()
                .all(|s| s.force_exact > 0.0 && s.force_paper > 0.0),
            "{name}"
        );
    }
}

#[test]
fn peer_fixture_through_the_planner_reaches_the_peer_cost() {
    // tasks/bench/peer_exp1.yaml through the whole pipeline: the paper's
    // cost 4.074239 at N = 20 (CasADi + IPOPT), to 1e-5 relative. Its end
    // nodes are the peer's rounded joint values (rows met to ~1e-6 only).
    let (p, _) = plan_file(&root().join("tasks/bench/peer_exp1.yaml"));
    assert_eq!(p.solver.status, padgrip::plan::sqp::Status::Converged);
    assert!(
        ((p.solver.cost - 4.074239) / 4.074239).abs() < 1e-5,
        "cost {}",
        p.solver.cost
    );
    assert!(p.solver.max_violation <= 1e-8);
}

#[test]
fn the_peer_problem_ends_with_its_rows_met_to_round_off() {
    // Issue 11 holds the node violation to 1e-10. At N = 20 the fourth
    // Newton step ended at 2.9e-10 and the fifth, a 1e-10 rad step, was
    // below `min_step`: the solve stopped there (converged by the SQP's
    // 1e-8 tolerance). A feasible point's last Newton step is now taken
    // however short (6e-16 after it).
    let src = std::fs::read_to_string(root().join("tasks/bench/peer_exp1.yaml")).unwrap();
    let dir = crate::support::tempdir().unwrap();
    for n in [10, 20, 40] {
        let text = src
            .lines()
            .map(|l| {
                if l.starts_with("nodes:") {
                    format!("nodes: {n}")
                } else {
                    l.replace(
                        "robot: peer_nao.yaml",
                        &format!(
                            "robot: {}",
                            root().join("tasks/bench/peer_nao.yaml").display()
                        ),
                    )
                }
            })
            .collect::<Vec<_>>()
            .join("\n");
        let path = dir.path().join(format!("peer_{n}.yaml"));
        std::fs::write(&path, text).unwrap();
        let (p, _) = plan_file(&path);
        assert!(
            p.solver.max_violation <= 1e-12,
            "N = {n}: node violation {}",
            p.solver.max_violation
        );
    }
}

#[test]
fn planning_is_deterministic() {
    let (a, _) = plan_file(&root().join("tasks/exp1_horizontal.yaml"));
    let (b, _) = plan_file(&root().join("tasks/exp1_horizontal.yaml"));
    assert_eq!(a.to_json(), b.to_json());
}

/// exp1 planned with the stage timings: the plan, and a stage's QP count by
/// its name (panics on a stage without one).
fn exp1_stage_qps() -> (Plan, impl Fn(&str) -> usize) {
    let t = task::load(&root().join("tasks/exp1_horizontal.yaml")).unwrap();
    let robot = Robot::load(&t.robot_path()).unwrap();
    let p = planner::plan(&t, &robot, &Options { timings: true }, |_| {}).unwrap();
    let stages = p
        .run
        .as_ref()
        .expect("--timings records the stages")
        .stages
        .clone();
    let qps = move |stage: &str| {
        stages
            .iter()
            .find(|s| s.stage == stage)
            .and_then(|s| s.qps)
            .unwrap_or_else(|| panic!("no stage {stage}: {stages:?}"))
    };
    (p, qps)
}

#[test]
fn a_leg_back_to_an_earlier_box_position_starts_its_inverse_kinematics_there() {
    // exp1 goes 4 cm sideways and back to the start's box centre. The return
    // leg's inverse kinematics starts on the start configuration (on the
    // rigid constraint set, box centre on target), not a leg's length away at
    // the via point: 2 Newton steps where it took 7 from the via point. Its
    // cost still pulls towards the via point's configuration, and the first
    // leg's is unchanged (nothing solved is nearer its target than the
    // start it already starts from: 4 steps since round 6, 9 before round 5).
    let (p, qps) = exp1_stage_qps();
    let run = p.run.as_ref().expect("--timings records the stages");
    assert!(
        qps("leg 1: inverse kinematics") > qps("leg 2: inverse kinematics"),
        "{:?}",
        run.stages
    );
    assert!(qps("leg 2: inverse kinematics") <= 2, "{:?}", run.stages);
    assert!(p.solver.max_violation <= 1e-8);
}

#[test]
fn exp1_newton_steps_are_corrected_where_the_constraints_curvature_bites() {
    // Round 6. Each collocation leg's first Newton step (0.12 rad from the
    // interpolated guess) is accepted with its trial point still violating
    // the rows by 1.1e-2 of 1.5e-2; its correction (same factorisation) by
    // 1.6e-3: 3 Newton steps per leg where it took 4. The via point's
    // inverse kinematics (a full step 0.04 -> 0.057) takes the second
    // correction (1.8e-2, then 3.4e-3, accepted) where one was rejected and
    // the line search cut the step to 1/8, and its Newton steps use the
    // exact curvature (its node block, projected to keep the QP convex,
    // has a reduced Hessian that is positive definite as it is):
    // quadratic convergence, 4 steps where it took 6.
    let (p, qps) = exp1_stage_qps();
    let run = p.run.as_ref().expect("--timings records the stages");
    assert!(qps("leg 1: collocation") <= 3, "{:?}", run.stages);
    assert!(qps("leg 2: collocation") <= 3, "{:?}", run.stages);
    assert!(qps("leg 1: inverse kinematics") <= 4, "{:?}", run.stages);
    let total: usize = run.stages.iter().filter_map(|s| s.qps).sum();
    assert!(total <= 12, "{:?}", run.stages);
    assert!(p.solver.max_violation <= 1e-8);
}

#[test]
fn a_converged_leg_stops_when_its_last_newton_step_is_rejected() {
    // A random rigid task (scripts/random_task_qps.py, seed 2, draw 12)
    // whose collocation reaches violation 5e-16 in 5 Newton steps; the
    // sixth step's model promises 1.2e-12 of a merit of 1.89 (just above
    // the absolute `min_model_improve`) and is rejected by round-off. That
    // point is converged: the solve ends there instead of shrinking the
    // trust region through six rejected Clarabel QPs (12 collocation QPs
    // and ~80 ms before).
    let dir = crate::support::tempdir().unwrap();
    let task = dir.path().join("random12.yaml");
    std::fs::write(
        &task,
        format!(
            "robot: {}
box: {{mass: 0.073, size: [0.10, 0.10, 0.10], mu: 0.8}}
\
             grasp: {{box_pose: {{position: [0.1753, 0.0217, 0.0323], rpy_deg: [0.0, 0.0, -0.54]}}}}
\
             motion: {{goal: {{translation: [-0.0147, -0.0318, -0.0031]}}}}
nodes: 20
\
             constraints: {{mode: rigid}}
force: {{initial: 2.0}}
",
            root().join("robots/nao.yaml").display()
        ),
    )
    .unwrap();
    let t = task::load(&task).unwrap();
    let robot = Robot::load(&t.robot_path()).unwrap();
    let p = planner::plan(&t, &robot, &Options { timings: true }, |_| {}).unwrap();
    assert_eq!(p.solver.status, padgrip::plan::sqp::Status::Converged);
    // (1.1e-12 since round 6's corrections: another path to the point.)
    assert!(
        p.solver.max_violation <= 1e-11,
        "{}",
        p.solver.max_violation
    );
    let run = p.run.as_ref().expect("--timings records the stages");
    let leg = run
        .stages
        .iter()
        .find(|s| s.stage == "leg 1: collocation")
        .and_then(|s| s.qps)
        .expect("leg 1");
    assert!(leg <= 7, "{leg} collocation QPs");
}

#[test]
fn experiment2_reference_steps_up_and_down_with_the_moment() {
    // The box pitches as it is lifted, its CoM lever arm about the pads grows
    // and shrinks again: the per-segment reference must rise above the
    // initial 2 N and come back down.
    let (p, _) = plan_file(&root().join("tasks/exp2_vertical.yaml"));
    let f: Vec<f64> = p.segments.iter().map(|s| s.force_reference).collect();
    let (imax, fmax) = f
        .iter()
        .enumerate()
        .fold((0, 0.0f64), |b, (i, v)| if *v > b.1 { (i, *v) } else { b });
    assert!(fmax > f[0] + 0.2, "reference {f:?}");
    assert!(*f.last().unwrap() < fmax - 0.2, "reference {f:?}");
    assert!(imax > 0 && imax < f.len() - 1);
}

/// A narrow box held close to the body and moved sideways: the forearms and
/// hands come within 2 cm of each other unless the collision rows push them
/// apart.
fn forearm_task(dir: &Path, collision: bool) -> std::path::PathBuf {
    let text = format!(
        "robot: {}\nbox: {{mass: 0.1, size: [0.08, 0.05, 0.08]}}\ngrasp: {{box_pose: {{position: [0.15, 0.0, 0.02]}}}}\n\
         motion:\n  via: [{{translation: [0.0, -0.03, 0.0]}}]\n  goal: {{translation: [0.0, 0.02, 0.0]}}\nnodes: 15\n\
         constraints: {{mode: rigid, collision: {collision}, collision_margin: 0.02, max_tilt_deg: 20, midpoints: true}}\n",
        root().join("robots/nao.yaml").display()
    );
    let p = dir.join(format!("forearms_{collision}.yaml"));
    std::fs::write(&p, text).unwrap();
    p
}

fn min_node_distance(plan: &Plan, robot: &Robot) -> f64 {
    let mut ws = robot.workspace();
    plan.nodes
        .iter()
        .map(|n| {
            robot.fk(&n.q, &mut ws).unwrap();
            robot.closest_pair(&ws).unwrap().distance
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn forearms_driven_together_keep_the_margin_at_and_between_nodes() {
    let dir = crate::support::tempdir().unwrap();
    // Without collision rows the motion comes closer than the margin...
    let (free, robot) = plan_file(&forearm_task(dir.path(), false));
    let free_min = min_node_distance(&free, &robot);
    assert!(
        free_min < 0.02 - 1e-3,
        "unconstrained closest pair {free_min}"
    );
    // ...with them every node keeps it (to the SQP tolerance), and with the
    // midpoint rows the straight-line motion between nodes dips below it by
    // at most 1e-6 m (measured 7e-8: second order between node and midpoint).
    let (p, robot) = plan_file(&forearm_task(dir.path(), true));
    let node_min = min_node_distance(&p, &robot);
    assert!(node_min >= 0.02 - 1e-8, "nodes: {node_min}");
    let between = p
        .segments
        .iter()
        .filter_map(|s| s.min_distance)
        .fold(f64::INFINITY, f64::min);
    assert!(between >= 0.02 - 1e-6, "between nodes: {between}");
    assert!(
        between < 0.02 + 1e-4,
        "the margin should be active: {between}"
    );
}

// ------------------------------------------------------- relative pad twist

mod pad_twist {
    use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
    use padgrip::plan::file::{Node, Pose};
    use padgrip::plan::twist;

    const TOL: f64 = 1e-12;

    fn node(left: UnitQuaternion<f64>, right: UnitQuaternion<f64>) -> Node {
        let pose = |y: f64, r| {
            Pose::from_isometry(&Isometry3::from_parts(Translation3::new(0.16, y, 0.0), r))
        };
        Node {
            t: 0.0,
            q: vec![],
            left_pad: pose(0.05, left),
            right_pad: pose(-0.05, right),
            box_: pose(0.0, UnitQuaternion::identity()),
        }
    }

    /// NAO's grasp: the left pad's normal (+z) along −y, the right's along +y.
    fn grasp() -> (UnitQuaternion<f64>, UnitQuaternion<f64>) {
        let l = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2);
        let r = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), -std::f64::consts::FRAC_PI_2);
        (l, r)
    }

    fn spin(q: UnitQuaternion<f64>, a: f64) -> UnitQuaternion<f64> {
        q * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), a)
    }

    #[test]
    fn a_rigid_motion_of_both_pads_has_no_twist() {
        let (l, r) = grasp();
        let g = UnitQuaternion::from_euler_angles(0.3, -0.2, 0.7);
        let (tw, sw) = twist::relative(&node(l, r), &node(g * l, g * r));
        assert!(tw.abs() < TOL && sw.abs() < TOL, "twist {tw}, swing {sw}");
    }

    #[test]
    fn spins_about_the_opposed_normals_add_up() {
        // Left turns by a about its normal (−y), right by b about its (+y):
        // the right pad turns by a + b relative to where the left one would
        // carry it; a = −b is a rigid turn of the box about y.
        let (l, r) = grasp();
        for (a, b) in [(0.1, 0.2), (0.25, -0.25), (-0.3, 0.05)] {
            let (tw, sw) = twist::relative(&node(l, r), &node(spin(l, a), spin(r, b)));
            assert!((tw - (a + b)).abs() < TOL, "a {a} b {b}: twist {tw}");
            assert!(sw.abs() < TOL, "swing {sw}");
        }
    }

    #[test]
    fn a_tilt_of_one_pad_is_swing_not_twist() {
        let (l, r) = grasp();
        let tilted = r * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.2);
        let (tw, sw) = twist::relative(&node(l, r), &node(l, tilted));
        assert!(tw.abs() < TOL, "twist {tw}");
        assert!((sw - 0.2).abs() < TOL, "swing {sw}");
    }

    #[test]
    fn the_limit_refuses_and_names_the_node() {
        let (l, r) = grasp();
        let nodes: Vec<Node> = (0..5).map(|k| node(l, spin(r, 0.01 * k as f64))).collect();
        let seg = |k: usize| padgrip::plan::file::Segment {
            from: k,
            to: k + 1,
            force_reference: 1.0,
            force_exact: 1.0,
            force_paper: 1.0,
            grasp_violation: 0.0,
            grasp_violation_family: String::new(),
            min_distance: None,
            pad_twist_deg: None,
        };
        let mut segments: Vec<_> = (0..4).map(seg).collect();
        twist::apply(&nodes, &mut segments, 3.0).unwrap();
        // Segment k spans nodes k and k+1: the larger twist is at k+1.
        for (k, s) in segments.iter().enumerate() {
            let want = (0.01 * (k + 1) as f64).to_degrees();
            let got = s.pad_twist_deg.unwrap();
            assert!((got - want).abs() < 1e-9, "segment {k}: {got}");
        }
        let err = twist::apply(&nodes, &mut segments, 2.0).unwrap_err();
        assert!(
            err.contains("by 2.3° ") && err.contains("at node 5") && err.contains("limit 2°"),
            "{err}"
        );
    }
}

#[test]
fn to_json_is_serdes_pretty_sealed_plan_byte_for_byte() {
    // `Plan::to_json` splices the seal into the body's text instead of
    // serialising twice: it must give what serde_json writes for the sealed
    // plan, for every bundled plan as committed and with a `run` section.
    for name in [
        "exp1_horizontal",
        "exp2_vertical",
        "exp3_lift_vertical",
        "exp4_lift_tilted",
    ] {
        let path = root().join("plans").join(format!("{name}.plan.json"));
        let plan = Plan::load(&path).unwrap();
        assert_eq!(
            plan.to_json(),
            std::fs::read_to_string(&path).unwrap(),
            "{name}"
        );
    }
    let t = task::load(&root().join("tasks/exp3_lift_vertical.yaml")).unwrap();
    let robot = Robot::load(&t.robot_path()).unwrap();
    let timed = Options { timings: true };
    let plan = planner::plan(&t, &robot, &timed, |_| {}).unwrap();
    assert!(plan.run.is_some());
    let mut sealed = plan.clone();
    sealed.body_sha256 = Some(plan.body_digest());
    let reference = serde_json::to_string_pretty(&sealed).unwrap() + "\n";
    assert_eq!(plan.to_json(), reference);
}
