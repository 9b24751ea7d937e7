//! `padgrip plan TASK [-o FILE] [--mcap FILE] [--timings]`: plan a task and write the
//! plan file.

use std::io::IsTerminal;
use std::path::PathBuf;

use super::CliError;
use crate::plan::planner::{self, Event, Options};
use crate::robot::Robot;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Task YAML (e.g. tasks/exp1_horizontal.yaml).
    pub task: PathBuf,
    /// Output plan file (default: plans/TASK_NAME.plan.json).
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
    let output = args.output.clone().unwrap_or_else(|| {
        let stem = args
            .task
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "plan".into());
        PathBuf::from("plans").join(format!("{stem}.plan.json"))
    });
    let tty = std::io::stderr().is_terminal() && !args.quiet;
    let quiet = args.quiet;
    let started = std::time::Instant::now();
    let result = planner::plan(
        &task,
        &robot,
        &Options {
            timings: args.timings,
        },
        |e| match e {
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
        },
    );
    let plan = match result {
        Ok(p) => p,
        Err(planner::Error::Input(m)) => {
            return Err(CliError::input(format!("{}: {m}", args.task.display())));
        }
        Err(e) => return Err(CliError::job(format!("{}: {e}", args.task.display()))),
    };
    if let Some(dir) = output.parent()
        && !dir.as_os_str().is_empty()
    {
        std::fs::create_dir_all(dir)
            .map_err(|e| CliError::job(format!("cannot create {}: {e}", dir.display())))?;
    }
    crate::io::write_atomic(&output, plan.to_json().as_bytes())
        .map_err(|e| CliError::job(format!("cannot write {}: {e}", output.display())))?;
    if let Some(path) = &args.mcap {
        crate::plan::mcap::write_plan_mcap(&plan, &robot, path)
            .map_err(|e| CliError::job(format!("{}: {e}", path.display())))?;
    }
    let fmax = plan
        .segments
        .iter()
        .map(|s| s.force_reference)
        .fold(0.0f64, f64::max);
    let fmin = plan
        .segments
        .iter()
        .map(|s| s.force_reference)
        .fold(f64::INFINITY, f64::min);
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
        "{}: {} in {} QPs, {:.1} ms; {} nodes over {:.2} s; cost {:.6}; node violation {:.1e}",
        output.display(),
        plan.solver.status,
        plan.solver.iterations,
        started.elapsed().as_secs_f64() * 1e3,
        plan.nodes.len(),
        plan.nodes.last().map_or(0.0, |n| n.t),
        plan.solver.cost,
        plan.solver.max_violation
    );
    println!(
        "  force reference {fmin:.3}..{fmax:.3} N ({}); between-node grasp violation up to {worst_between:.2e}; {closest}",
        plan.force_method,
    );
    Ok(())
}
