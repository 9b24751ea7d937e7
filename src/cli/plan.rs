//! `padgrip plan TASK [-o FILE] [--mcap FILE] [--timings]`: plan a task and write the
//! plan file.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use super::CliError;
use crate::plan::planner::{self, Event, Options};
use crate::robot::Robot;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Task YAML (e.g. tasks/exp1_horizontal.yaml).
    pub task: PathBuf,
    /// Output plan file (default: for a task in a `tasks/` directory,
    /// `plans/TASK_NAME.plan.json` beside that directory; otherwise
    /// `TASK_NAME.plan.json` beside the task file).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Record wall-clock statistics in the plan's `run` section (makes the
    /// file differ between runs; `padgrip diff` ignores it).
    #[arg(long)]
    pub timings: bool,
    /// Also write the plan as an MCAP file for Foxglove (joint states, frame
    /// transforms, collision scene, force references; docs/plan-viewer.md).
    #[arg(long, value_name = "FILE")]
    pub mcap: Option<PathBuf>,
    /// No progress output.
    #[arg(short, long)]
    pub quiet: bool,
}

pub fn run(args: Args) -> Result<(), CliError> {
    let task = crate::task::load(&args.task).map_err(CliError::input)?;
    let robot = Robot::load(&task.robot_path())
        .map_err(|e| CliError::input(format!("{}: robot: {e}", args.task.display())))?;
    for note in &robot.notes {
        eprintln!("note: {note}");
    }
    let output = args
        .output
        .clone()
        .unwrap_or_else(|| default_output(&args.task));
    crate::io::check_output(&output, "--output").map_err(CliError::input)?;
    if let Some(m) = &args.mcap {
        crate::io::check_output(m, "--mcap").map_err(CliError::input)?;
    }
    let started = std::time::Instant::now();
    let options = Options {
        timings: args.timings,
    };
    let plan = planner::plan(&task, &robot, &options, progress(args.quiet))
        .map_err(|e| planning_error(e, &args.task, &task.task, &robot))?;
    check_capability(&plan, &robot, &args.task)?;
    crate::io::write_atomic(&output, plan.to_json().as_bytes())
        .map_err(|e| CliError::job(format!("cannot write {}: {e}", output.display())))?;
    if let Some(path) = &args.mcap {
        crate::plan::mcap::write_plan_mcap(&plan, &robot, path)
            .map_err(|e| CliError::job(format!("{}: {e}", path.display())))?;
    }
    print_summary(&plan, &output, started.elapsed());
    Ok(())
}

/// The planner's progress on stderr: stages unless `quiet`, QP iterations
/// when stderr is a terminal.
fn progress(quiet: bool) -> impl FnMut(Event<'_>) {
    let tty = std::io::stderr().is_terminal() && !quiet;
    move |e| match e {
        Event::Stage(s) if !quiet => eprintln!("padgrip plan: {s}"),
        Event::Iteration(i) if tty => eprintln!(
            "  qp {:>3}  merit {:>12.6}  cost {:>10.6}  violation {:>9.2e}  trust {:>8.2e}  penalty {:>7.0e}{}",
            i.iteration,
            i.merit,
            i.cost,
            i.violation,
            i.trust_radius,
            i.penalty,
            if i.accepted { "" } else { "  (rejected)" }
        ),
        _ => {}
    }
}

/// A planner error as the CLI reports it: bad input exits 2, an
/// unreachable pose (with the robot's reach) or a failed plan 1.
fn planning_error(
    e: planner::Error,
    task_path: &Path,
    task: &crate::task::Task,
    robot: &Robot,
) -> CliError {
    match e {
        planner::Error::Input(m) => CliError::input(format!("{}: {m}", task_path.display())),
        e @ planner::Error::Unreachable(_) => CliError::job(format!(
            "{}: {e}\n  {}",
            task_path.display(),
            reach_context(task, robot)
        )),
        e => CliError::job(format!("{}: {e}", task_path.display())),
    }
}

/// The two summary lines on stdout.
fn print_summary(plan: &crate::plan::file::Plan, output: &Path, elapsed: std::time::Duration) {
    let forces = plan.segments.iter().map(|s| s.force_reference);
    let fmax = forces.clone().fold(0.0f64, f64::max);
    let fmin = forces.fold(f64::INFINITY, f64::min);
    let worst_between = plan
        .segments
        .iter()
        .map(|s| s.grasp_violation)
        .fold(0.0f64, f64::max);
    let min_d = plan
        .segments
        .iter()
        .filter_map(|s| s.min_distance)
        .fold(f64::INFINITY, f64::min);
    let closest = if min_d.is_finite() {
        format!("closest pair {:.1} mm", min_d * 1e3)
    } else {
        "collision not checked".to_string()
    };
    println!(
        "{}: {} in {} QPs, {:.2} ms; {} nodes over {:.2} s; cost {:.6}; node violation {:.1e}",
        output.display(),
        plan.solver.status,
        plan.solver.iterations,
        elapsed.as_secs_f64() * 1e3,
        plan.nodes.len(),
        plan.nodes.last().map_or(0.0, |n| n.t),
        plan.solver.cost,
        plan.solver.max_violation
    );
    let twist = plan
        .segments
        .iter()
        .filter_map(|s| s.pad_twist_deg)
        .fold(0.0f64, f64::max);
    println!(
        "  force reference {fmin:.3}..{fmax:.3} N ({}); between-node grasp violation up to {worst_between:.2e}; {closest}; pad twist up to {twist:.1}°",
        plan.force_method,
    );
}

/// Where a plan goes without `-o`: `plans/` beside the `tasks/` directory
/// the task lies in (the repository layout), else next to the task file.
/// Never depends on the current directory.
pub fn default_output(task: &Path) -> PathBuf {
    let stem = task
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "plan".into());
    let name = format!("{stem}.plan.json");
    let dir = task.parent().unwrap_or(Path::new(""));
    let repo_plans = dir
        .file_name()
        .is_some_and(|n| n == "tasks")
        .then(|| dir.parent().unwrap_or(Path::new("")).join("plans"));
    match repo_plans {
        Some(p) => p.join(name),
        None => dir.join(name),
    }
}

/// Refuse a plan whose squeeze-force references the pads cannot deliver
/// with the executor's margin (`grip.force_ceiling` of the robot
/// configuration): exit 1, naming the box mass, the segment and the limit.
fn check_capability(
    plan: &crate::plan::file::Plan,
    robot: &Robot,
    task: &Path,
) -> Result<(), CliError> {
    let grip = &robot.config.grip;
    let limit = grip.max_reference();
    let worst = plan
        .segments
        .iter()
        .max_by(|a, b| a.force_reference.total_cmp(&b.force_reference));
    let (what, f) = match worst {
        Some(s) if s.force_reference >= plan.initial_force => (
            format!("segment {}→{} needs a squeeze force of", s.from, s.to),
            s.force_reference,
        ),
        _ => (
            "its initial force reference is".to_string(),
            plan.initial_force,
        ),
    };
    if f <= limit {
        return Ok(());
    }
    // The requirement is proportional to the box's weight (the references
    // are max(requirement, initial)), so this is the heaviest box of the
    // same shape and friction the pads hold within the limit.
    let heaviest = plan.box_.mass * limit / f;
    Err(CliError::job(format!(
        "{}: the pads cannot hold this box: with box.mass {} kg and box.mu {}, {what} {f:.2} N, above {:.0} % of the pads' force ceiling {:.1} N ({limit:.2} N; grip.force_ceiling in {}). A box of this shape and friction up to about {heaviest:.3} kg fits, or one with a higher friction coefficient; no plan was written",
        task.display(),
        plan.box_.mass,
        plan.box_.mu,
        crate::robot::config::GripLimits::REFERENCE_FRACTION * 100.0,
        grip.force_ceiling,
        robot.config_path.display(),
    )))
}

/// What an unreachable box is up against, in the task's terms: its width
/// between the pads, the pads' separation at the robot's home posture, and
/// the largest separation of the pad origins over seeded samples of the
/// joint space (an upper bound on any box the arms could span).
fn reach_context(task: &crate::task::Task, robot: &Robot) -> String {
    use rand::{Rng, SeedableRng};
    const SAMPLES: usize = 20_000;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let mut ws = robot.workspace();
    let separation = |q: &[f64], ws: &mut crate::robot::Workspace| -> Option<f64> {
        robot.fk(q, ws).ok()?;
        let l = robot.pad_pose(ws, crate::robot::Side::Left);
        let r = robot.pad_pose(ws, crate::robot::Side::Right);
        Some((r.translation.vector - l.translation.vector).norm())
    };
    let home = separation(&robot.home, &mut ws).unwrap_or(f64::NAN);
    let mut widest = 0.0f64;
    let mut q = vec![0.0; robot.dof()];
    for _ in 0..SAMPLES {
        for (i, v) in q.iter_mut().enumerate() {
            *v = rng.random_range(robot.lower[i]..=robot.upper[i]);
        }
        if let Some(d) = separation(&q, &mut ws) {
            widest = widest.max(d);
        }
    }
    let width = task.box_.size[1];
    let verdict = if width > widest {
        ": a box this wide cannot be held"
    } else {
        ""
    };
    format!(
        "the box is {width:.3} m wide between the pads (box.size[1]); the pads are {home:.3} m apart at the robot's home posture and at most {widest:.3} m apart anywhere in the joint limits ({SAMPLES} seeded samples){verdict}"
    )
}
