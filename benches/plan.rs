//! Planner benchmarks: `cargo bench --bench plan`.
//!
//! The peer study's problem (tasks/bench/peer_exp1.yaml: normal mode, the
//! peer's rows, Q_q = 1, Q_u = 100, linear-interpolation start) at
//! N = 10, 20, 40, 80: the SQP alone (comparable with the peer's solver
//! times: CasADi + IPOPT 7 ms at N = 20, 42 ms at N = 80) and the whole
//! `plan` pipeline (task → collocation → checks → force references).
//! Also the four bundled tasks end to end (rigid mode, collision rows),
//! and the plan file's text (`Plan::to_json`: serialising and sealing) of
//! the peer problem's plan, the part of `padgrip plan`'s printed time after
//! the planner.

use std::hint::black_box;
use std::path::Path;

use padgrip::plan::collocation::{Collocation, Setup};
use padgrip::plan::planner::{self, Options};
use padgrip::plan::sqp;
use padgrip::robot::Robot;
use padgrip::task;

fn main() {
    divan::main();
}

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

#[divan::bench(args = [10, 20, 40, 80])]
fn peer_sqp(bencher: divan::Bencher, nodes: usize) {
    let robot = Robot::load(&root().join("tasks/bench/peer_nao.yaml")).unwrap();
    let setup = Setup::peer(&robot, nodes);
    let settings = sqp::Settings::default();
    bencher.bench_local(|| {
        let mut p = Collocation::new(&robot, setup.clone());
        let x0 = p.interpolation();
        let out = sqp::solve(&mut p, &x0, &settings, |_| {});
        assert_eq!(out.status, sqp::Status::Converged);
        black_box(out.cost)
    });
}

#[divan::bench(args = [10, 20, 40, 80])]
fn peer_plan(bencher: divan::Bencher, nodes: usize) {
    let mut t = task::load(&root().join("tasks/bench/peer_exp1.yaml")).unwrap();
    t.task.nodes = nodes;
    let robot = Robot::load(&t.robot_path()).unwrap();
    bencher
        .bench_local(|| black_box(planner::plan(&t, &robot, &Options::default(), |_| {}).unwrap()));
}

/// The bundled tasks end to end (rigid mode, collision rows, start inverse
/// kinematics, waypoints).
#[divan::bench(args = ["exp1_horizontal", "exp2_vertical", "exp3_lift_vertical", "exp4_lift_tilted"])]
fn bundled_plan(bencher: divan::Bencher, name: &str) {
    let t = task::load(&root().join(format!("tasks/{name}.yaml"))).unwrap();
    let robot = Robot::load(&t.robot_path()).unwrap();
    bencher
        .bench_local(|| black_box(planner::plan(&t, &robot, &Options::default(), |_| {}).unwrap()));
}

/// The peer problem's plan as the file's text: serialisation and seal
/// (what `padgrip plan` does after the planner, before the write).
#[divan::bench(args = [20, 80])]
fn peer_plan_file(bencher: divan::Bencher, nodes: usize) {
    let mut t = task::load(&root().join("tasks/bench/peer_exp1.yaml")).unwrap();
    t.task.nodes = nodes;
    let robot = Robot::load(&t.robot_path()).unwrap();
    let plan = planner::plan(&t, &robot, &Options::default(), |_| {}).unwrap();
    bencher.bench_local(|| black_box(plan.to_json()));
}
