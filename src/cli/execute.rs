//! `padgrip execute PLAN`: run a plan on the simulator (or, later, the
//! robot) with the hybrid or force-only controller; print the metrics JSON.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use super::CliError;
use crate::contact::rules::Method;
use crate::control::alignment::DeadZone;
use crate::exec::log::RunLog;
use crate::exec::sim_target::{SimTarget, Support, bench_calibration, scene_params};
use crate::exec::target::{Observation, Target, TargetError};
use crate::exec::{self, Controller, Outcome, Progress, RunIo, RunObserver, Settings};
use crate::nao::pads::{PadSource, ReplayPads, SerialPads};
use crate::nao::protocol::render_command;
use crate::nao::{NaoConfig, NaoTarget};
use crate::plan::file::Plan;
use crate::robot::Robot;
use crate::sensing::reading::Calibration;
use crate::sim::scene::SceneParams;

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TargetKind {
    /// The simulator (`docs/simulation.md`).
    Sim,
    /// A NAO through `scripts/nao_bridge.py` (`docs/robot-protocol.md`).
    Nao,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ControllerArg {
    /// Force + CoP alignment + live limit-surface update (the paper's).
    Hybrid,
    /// The force integral loop alone.
    ForceOnly,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum DeadZoneArg {
    /// Δθ = K_c·max(0, |p_c| − 10 mm): continuous at the threshold.
    Shifted,
    /// Δθ = K_c·|p_c| beyond 10 mm, 0 inside (jumps at the threshold).
    Gate,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SupportArg {
    /// `table` when the plan lifts the box by 1 cm or more, else `release`.
    Auto,
    /// The box stays on its table.
    Table,
    /// The table is taken away once the grasp is established.
    Release,
}

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Plan file (`padgrip.plan/1`, from `padgrip plan`).
    pub plan: PathBuf,
    /// Where to run it.
    #[arg(long, value_enum, default_value_t = TargetKind::Sim)]
    pub target: TargetKind,
    /// Robot configuration the plan was made for (default:
    /// robots/nao.yaml in the current directory, else beside the plan's
    /// directory, i.e. the repository layout plans/ + robots/).
    #[arg(long)]
    pub robot_config: Option<PathBuf>,
    /// Controller.
    #[arg(long, value_enum, default_value_t = ControllerArg::Hybrid)]
    pub controller: ControllerArg,
    /// Simulator seed (load-cell errors and noise).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Initial misalignment: each pad's normal turned downward by this, deg.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub misalign_deg: f64,
    /// Per-pad force ceiling, N: above it the pads open and the run stops
    /// (default: the robot configuration's grip.force_ceiling, 15 N).
    #[arg(long)]
    pub force_ceiling: Option<f64>,
    /// Shape of the alignment loop's 10 mm dead zone.
    #[arg(long, value_enum, default_value_t = DeadZoneArg::Shifted)]
    pub align_dead_zone: DeadZoneArg,
    /// Rule of the live limit-surface requirement (hybrid): exact,
    /// uniform-line (the paper's LS equation), cop-line, ellipsoid, edge.
    #[arg(long, default_value = "exact", value_parser = parse_method)]
    pub ls_method: Method,
    /// Track this constant squeeze force, N, instead of the plan's references.
    #[arg(long, allow_negative_numbers = true)]
    pub force: Option<f64>,
    /// The box's support in the simulator.
    #[arg(long, value_enum, default_value_t = SupportArg::Auto)]
    pub support: SupportArg,
    /// Simulator study: the pad mounts' spring stiffness, N·m/rad, instead
    /// of the robot configuration's `pad.mount_stiffness` (0.5, an
    /// estimate).
    #[arg(long, allow_negative_numbers = true)]
    pub mount_stiffness: Option<f64>,
    /// Pad calibration (`padgrip calibrate`); sim default: a bench
    /// calibration of the simulated pads from the synthetic session of the
    /// same seed.
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// MCAP run log (Foxglove).
    #[arg(long)]
    pub log: Option<PathBuf>,
    /// Also write the metrics JSON to this file.
    #[arg(long)]
    pub metrics: Option<PathBuf>,
    /// Write the figure (force, CoP distance, slip against time): PNG (.png)
    /// or SVG (.svg), by the extension.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Title of the figure (default: the plan's file name).
    #[arg(long)]
    pub title: Option<String>,
    /// Write the per-period samples as CSV.
    #[arg(long)]
    pub samples: Option<PathBuf>,
    /// NAO target: the bridge, HOST[:PORT] (default port 9560).
    #[arg(long, value_name = "HOST[:PORT]")]
    pub robot: Option<String>,
    /// NAO target: serial port of the pad receiver (e.g. /dev/ttyACM0).
    #[arg(long)]
    pub pads: Option<String>,
    /// NAO target: replay a recorded pad byte stream instead of `--pads`.
    #[arg(long, conflicts_with = "pads")]
    pub pads_replay: Option<PathBuf>,
    /// Baud rate of `--pads`.
    #[arg(long, default_value_t = 115_200)]
    pub baud: u32,
    /// NAO target: print the bridge command lines that would be sent, one
    /// per control period, without connecting (the simulator stands in for
    /// the robot and its pads, with its own bench calibration).
    #[arg(long)]
    pub dry_run: bool,
    /// No progress bar.
    #[arg(short, long)]
    pub quiet: bool,
}

/// Wraps a target and prints every command as the bridge line that would
/// carry it (`--dry-run`).
struct Printing<T: Target> {
    inner: T,
    seq: u64,
    speed_fraction: f64,
}

impl<T: Target> Target for Printing<T> {
    fn name(&self) -> &str {
        "nao (dry run)"
    }
    fn joint_names(&self) -> &[String] {
        self.inner.joint_names()
    }
    fn begin(&mut self, q_start: &[f64]) -> Result<Observation, TargetError> {
        self.inner.begin(q_start)
    }
    fn command(&mut self, q: &[f64]) -> Result<(), TargetError> {
        self.seq += 1;
        let line = render_command(self.seq, q, self.speed_fraction)
            .map_err(|e| TargetError::Protocol(e.to_string()))?;
        let mut out = std::io::stdout().lock();
        out.write_all(line.trim_end().as_bytes())
            .and_then(|_| out.write_all(b"\n"))
            .map_err(|e| TargetError::Connection(format!("stdout: {e}")))?;
        self.inner.command(q)
    }
    fn tick(&mut self, dt: f64) -> Result<Observation, TargetError> {
        self.inner.tick(dt)
    }
    fn halt(&mut self, release: bool) -> Result<(), TargetError> {
        self.inner.halt(release)
    }
    fn truth(&self) -> Option<crate::sim::Truth> {
        self.inner.truth()
    }
    fn grasp_established(&mut self) {
        self.inner.grasp_established()
    }
}

fn parse_method(s: &str) -> Result<Method, String> {
    Method::from_name(s).ok_or_else(|| {
        let names: Vec<&str> = Method::ALL.iter().map(|m| m.name()).collect();
        format!("unknown method `{s}` (one of {})", names.join(", "))
    })
}

fn box_lift(plan: &Plan) -> f64 {
    let z0 = plan.nodes[0].box_.position[2];
    plan.nodes
        .iter()
        .map(|n| n.box_.position[2] - z0)
        .fold(0.0, f64::max)
}

impl SupportArg {
    /// The simulator's support for `plan`: `auto` keeps the table when the
    /// plan lifts the box by 1 cm or more (the table is then in the way of
    /// nothing), else takes it away once the grasp is established.
    pub fn resolve(self, plan: &Plan) -> Support {
        match self {
            SupportArg::Table => Support::Table,
            SupportArg::Release => Support::Release,
            SupportArg::Auto if box_lift(plan) >= 0.01 => Support::Table,
            SupportArg::Auto => Support::Release,
        }
    }
}

/// Progress bar on stderr: plan time elapsed.
fn bar(p: &Progress) -> String {
    let width = 30;
    let frac = if p.plan_duration > 0.0 {
        (p.plan_time / p.plan_duration).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let full = (frac * width as f64).round() as usize;
    format!(
        "\r[{}{}] {:5.2}/{:.2} s plan  {:7} seg {:>3}/{}  t {:6.2} s  f {:5.2}/{:4.2} N",
        "#".repeat(full),
        ".".repeat(width - full),
        p.plan_time,
        p.plan_duration,
        p.phase.name(),
        (p.segment + 1).min(p.segments),
        p.segments,
        p.t,
        p.f_mean,
        p.f_d
    )
}

pub fn samples_csv(o: &Outcome) -> String {
    let opt = |v: Option<f64>| v.map(|x| format!("{x:.6}")).unwrap_or_default();
    let mut s = String::from(
        "t,phase,force_left,force_right,force_mean,force_reference,cop_left_x,cop_left_y,cop_right_x,cop_right_y,cop_distance_left,cop_distance_right,true_force_left,true_force_right,slip_translation,slip_rotation_deg,box_z,box_z_planned,offset,align_step_left,align_step_right,live_requirement,tracking_met\n",
    );
    for r in &o.samples {
        let c = |i: usize, k: usize| opt(r.cop[i].map(|c| c[k]));
        s.push_str(&format!(
            "{:.6},{},{:.6},{:.6},{:.6},{:.6},{},{},{},{},{},{},{},{},{},{},{},{},{:.9},{:.9},{:.9},{},{}\n",
            r.t,
            r.phase,
            r.force[0],
            r.force[1],
            r.force_mean,
            r.force_reference,
            c(0, 0),
            c(0, 1),
            c(1, 0),
            c(1, 1),
            opt(r.cop_distance[0]),
            opt(r.cop_distance[1]),
            opt(r.true_force.map(|f| f[0])),
            opt(r.true_force.map(|f| f[1])),
            opt(r.slip_translation),
            opt(r.slip_rotation_deg),
            opt(r.box_z),
            opt(r.box_z_planned),
            r.offset,
            r.align_step[0],
            r.align_step[1],
            opt(r.live_requirement),
            r.tracking_met,
        ));
    }
    s
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<(), CliError> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|e| CliError::job(format!("{}: {e}", dir.display())))?;
    }
    crate::io::write_atomic(path, bytes)
        .map_err(|e| CliError::job(format!("{}: {e}", path.display())))
}

/// The target and the calibration the run reads its pads with.
fn build_target(
    a: &Args,
    robot: &Arc<Robot>,
    plan: &Plan,
    scene: &SceneParams,
    support: Support,
    rate: f64,
) -> Result<(Box<dyn Target>, Calibration), CliError> {
    let sim_calibration = |scene: &SceneParams| -> Result<Calibration, CliError> {
        match &a.calibration {
            Some(p) if a.target == TargetKind::Sim => Calibration::load(p).map_err(CliError::input),
            _ => bench_calibration(robot, scene).map_err(CliError::job),
        }
    };
    let sim = |scene: SceneParams| {
        SimTarget::new(
            robot.clone(),
            scene,
            plan.nodes[0].box_.to_isometry(),
            support,
        )
    };
    Ok(match a.target {
        TargetKind::Sim => (Box::new(sim(scene.clone())), sim_calibration(scene)?),
        TargetKind::Nao if a.dry_run => (
            Box::new(Printing {
                inner: sim(scene.clone()),
                seq: 0,
                speed_fraction: NaoConfig::new("localhost").speed_fraction,
            }),
            sim_calibration(scene)?,
        ),
        TargetKind::Nao => {
            let addr = a.robot.as_deref().expect("checked");
            let cal_path = a.calibration.as_ref().expect("checked");
            let calibration = Calibration::load(cal_path).map_err(CliError::input)?;
            let pads: Box<dyn PadSource> = match (&a.pads, &a.pads_replay) {
                (Some(port), _) => Box::new(SerialPads::open(port, a.baud).map_err(CliError::job)?),
                (None, Some(file)) => {
                    let bytes = std::fs::read(file)
                        .map_err(|e| CliError::input(format!("{}: {e}", file.display())))?;
                    Box::new(ReplayPads::from_wire(&bytes, rate).map_err(CliError::input)?)
                }
                (None, None) => unreachable!("checked"),
            };
            let t =
                NaoTarget::connect(NaoConfig::new(addr), &plan.joints, pads).map_err(
                    |e| match e {
                        TargetError::Refused(m) => CliError::input(m),
                        other => CliError::job(format!("nao target: {other}")),
                    },
                )?;
            (Box::new(t), calibration)
        }
    })
}

/// Everything the run is made of, once the inputs are checked.
struct Setup {
    plan: Plan,
    robot: Arc<Robot>,
    settings: Settings,
    scene: SceneParams,
    support: Support,
}

/// The run's log (from here on every failure is written into it and it is
/// closed before returning), its target and the calibration the pads are
/// read with.
struct Opened {
    log: Option<RunLog>,
    target: Box<dyn Target>,
    calibration: Calibration,
}

/// Stages: check the arguments and outputs, set up (load, preflight:
/// check the plan and print its notes, settings, simulator), open the log
/// and the target, drive the run, report.
pub fn run(a: Args) -> Result<(), CliError> {
    let plot_format = check_args(&a)?;
    let setup = setup(&a)?;
    let interrupt = interrupt_flag();
    let mut opened = open(&a, &setup)?;
    let (outcome, wall) = drive(&a, &setup, &mut opened, &interrupt)?;
    report(&a, &setup, plot_format, opened.log, outcome, wall)
}

/// The flag Ctrl-C sets.
fn interrupt_flag() -> Arc<AtomicBool> {
    let interrupt = Arc::new(AtomicBool::new(false));
    let flag = interrupt.clone();
    // A second handler cannot be installed (tests run several commands in
    // one process); the first one keeps working.
    let _ = ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed));
    interrupt
}

/// The options that need no file, and every output path, checked before
/// any work (nothing moves, no simulation runs, when one cannot be
/// written). Returns the figure's format.
fn check_args(a: &Args) -> Result<Option<crate::io::ImageFormat>, CliError> {
    if a.dry_run && a.target != TargetKind::Nao {
        return Err(CliError::input(
            "--dry-run is for --target nao (the simulator sends nothing)",
        ));
    }
    let plot_format = match &a.plot {
        Some(p) => Some(crate::io::ImageFormat::from_path(p, "--plot").map_err(CliError::input)?),
        None => None,
    };
    for (flag, path) in [
        ("--log", &a.log),
        ("--metrics", &a.metrics),
        ("--plot", &a.plot),
        ("--samples", &a.samples),
    ] {
        if let Some(p) = path {
            crate::io::check_output(p, flag).map_err(CliError::input)?;
        }
    }
    Ok(plot_format)
}

/// Load the plan and the robot, preflight, the settings, the simulator,
/// the target's options.
fn setup(a: &Args) -> Result<Setup, CliError> {
    let plan = Plan::load(&a.plan).map_err(CliError::input)?;
    let robot_config = resolve_robot_config(a.robot_config.as_deref(), &a.plan, &plan)?;
    let robot = Arc::new(Robot::load(&robot_config).map_err(CliError::input)?);
    preflight(&plan, &robot, &robot_config)?;
    let settings = settings(a, &robot);
    settings.validate().map_err(CliError::input)?;
    exec::check_forces(&plan, &settings)
        .map_err(|e| CliError::input(format!("{}: {e}", a.plan.display())))?;
    let scene = sim_scene(a, &robot, &plan)?;
    let support = a.support.resolve(&plan);
    check_target_args(a)?;
    Ok(Setup {
        plan,
        robot,
        settings,
        scene,
        support,
    })
}

/// Before anything is built: the plan fits the robot, then the notes
/// about the plan (on stderr).
fn preflight(plan: &Plan, robot: &Robot, robot_config: &Path) -> Result<(), CliError> {
    exec::check_plan(
        plan,
        robot,
        &robot
            .joint_names()
            .iter()
            .map(|s| s.to_string())
            .collect::<Vec<_>>(),
    )
    .map_err(CliError::input)?;
    if plan.inputs.robot.sha256 != robot.config_digest {
        eprintln!(
            "note: {} differs from the robot configuration the plan was made with (sha256 {}…)",
            robot_config.display(),
            &plan.inputs.robot.sha256[..plan.inputs.robot.sha256.len().min(12)]
        );
    }
    if let Some(note) = crate::plan::twist::preflight_note(&plan.nodes) {
        eprintln!("{note}");
    }
    Ok(())
}

/// The executor's settings from the arguments and the robot's grip limits.
fn settings(a: &Args, robot: &Robot) -> Settings {
    Settings {
        controller: match a.controller {
            ControllerArg::Hybrid => Controller::Hybrid,
            ControllerArg::ForceOnly => Controller::ForceOnly,
        },
        misalign_deg: a.misalign_deg,
        force_override: a.force,
        force_ceiling: a.force_ceiling.unwrap_or(robot.config.grip.force_ceiling),
        alignment: crate::control::alignment::Settings {
            shape: match a.align_dead_zone {
                DeadZoneArg::Shifted => DeadZone::Shifted,
                DeadZoneArg::Gate => DeadZone::Gate,
            },
            ..crate::control::alignment::Settings::default()
        },
        ls: crate::control::ls_update::Settings {
            method: a.ls_method,
            ..crate::control::ls_update::Settings::default()
        },
        ..Settings::default()
    }
}

/// The simulator's parameters (also the dry run's stand-in robot).
fn sim_scene(a: &Args, robot: &Robot, plan: &Plan) -> Result<SceneParams, CliError> {
    let mut scene = scene_params(robot, plan, a.seed);
    if let Some(k) = a.mount_stiffness {
        if !(k.is_finite() && k > 0.0) {
            return Err(CliError::input(format!(
                "--mount-stiffness must be > 0 N·m/rad, got {k}"
            )));
        }
        scene.mount.stiffness = k;
    }
    scene
        .validate(robot.dof())
        .map_err(|e| CliError::input(format!("simulator: {e}")))?;
    Ok(scene)
}

/// Input checks of the NAO target's options (before any file is made).
fn check_target_args(a: &Args) -> Result<(), CliError> {
    if a.target == TargetKind::Nao && !a.dry_run {
        if a.robot.is_none() {
            return Err(CliError::input(
                "--target nao needs --robot HOST[:PORT] (the bridge)",
            ));
        }
        if a.calibration.is_none() {
            return Err(CliError::input(
                "--target nao needs --calibration FILE (padgrip calibrate)",
            ));
        }
        if a.pads.is_none() && a.pads_replay.is_none() {
            return Err(CliError::input(
                "--target nao needs --pads PORT (or --pads-replay FILE)",
            ));
        }
    }
    if a.dry_run && a.calibration.is_some() && !a.quiet {
        eprintln!(
            "note: --dry-run uses the simulated pads' own bench calibration, not --calibration"
        );
    }
    Ok(())
}

/// Create the log (with the 3D view) and build the target; a target that
/// cannot be built is written into the log, which is closed.
fn open(a: &Args, s: &Setup) -> Result<Opened, CliError> {
    let mut log = match &a.log {
        Some(p) => Some(RunLog::create(p).map_err(CliError::input)?),
        None => None,
    };
    if let Some(l) = log.as_mut() {
        l.draw_3d(s.robot.clone(), &s.plan);
    }
    let built =
        build_target(a, &s.robot, &s.plan, &s.scene, s.support, s.settings.rate).and_then(|b| {
            crate::sensing::reading::check_geometry(&b.1, &s.robot.pad).map_err(CliError::input)?;
            Ok(b)
        });
    match built {
        Ok((target, calibration)) => Ok(Opened {
            log,
            target,
            calibration,
        }),
        Err(err) => {
            if let Some(mut l) = log {
                l.event(0.0, "error", &err.message);
                let _ = l.finish(None);
            }
            Err(err)
        }
    }
}

/// The progress line on stderr: drawn on a terminal only, at most every
/// 100 ms.
struct ProgressLine {
    tty: bool,
    last_draw: std::time::Instant,
}

impl RunObserver for ProgressLine {
    fn progress(&mut self, p: &Progress) {
        if self.tty && self.last_draw.elapsed().as_millis() >= 100 {
            self.last_draw = std::time::Instant::now();
            eprint!("{}", bar(p));
            let _ = std::io::stderr().flush();
        }
    }
}

/// Run the plan, reporting to the log and the progress line. Returns the
/// outcome and when the run started (wall clock).
fn drive(
    a: &Args,
    s: &Setup,
    opened: &mut Opened,
    interrupt: &AtomicBool,
) -> Result<(Outcome, std::time::Instant), CliError> {
    let tty = std::io::stderr().is_terminal() && !a.quiet && !a.dry_run;
    let mut line = ProgressLine {
        tty,
        last_draw: std::time::Instant::now(),
    };
    if !a.quiet {
        eprintln!(
            "executing {} on {} ({}, support {}, seed {}, misalignment {}°)",
            a.plan.display(),
            opened.target.name(),
            s.settings.controller.name(),
            s.support.name(),
            a.seed,
            a.misalign_deg
        );
    }
    let wall = std::time::Instant::now();
    let job = exec::Job {
        robot: &s.robot,
        plan: &s.plan,
        calibration: &opened.calibration,
        settings: &s.settings,
    };
    let mut io = RunIo::new(opened.target.as_mut(), interrupt);
    if let Some(l) = opened.log.as_mut() {
        io = io.observe(l);
    }
    let result = exec::execute(job, io.observe(&mut line));
    if tty {
        eprintln!();
    }
    match result {
        Ok(o) => Ok((o, wall)),
        Err(e) => {
            if let Some(mut l) = opened.log.take() {
                l.event(0.0, "error", &e.to_string());
                let _ = l.finish(None);
            }
            Err(CliError::input(e))
        }
    }
}

/// Close the log, print the metrics, write the files, say how long it
/// took; a run that ended early fails here, after all of it.
fn report(
    a: &Args,
    s: &Setup,
    plot_format: Option<crate::io::ImageFormat>,
    log: Option<RunLog>,
    outcome: Outcome,
    wall: std::time::Instant,
) -> Result<(), CliError> {
    let json = serde_json::to_string_pretty(&outcome.metrics).expect("json") + "\n";
    if let Some(l) = log {
        match l.finish(Some(&outcome.metrics)) {
            Ok(p) if !a.quiet => eprintln!("log: {}", p.display()),
            Ok(_) => {}
            Err(e) => eprintln!("error: {e}"),
        }
    }
    // The metrics go to stdout first, so a failed file write (rare after
    // the checks above) never hides them.
    if !a.dry_run {
        print!("{json}");
        let _ = std::io::stdout().flush();
    }
    if let Some(p) = &a.metrics {
        write_file(p, json.as_bytes())?;
    }
    if let (Some(p), Some(format)) = (&a.plot, plot_format) {
        write_plot(a, p, format, &outcome, s.settings.alignment.dead_zone)?;
    }
    if let Some(p) = &a.samples {
        write_file(p, samples_csv(&outcome).as_bytes())?;
    }
    if !a.quiet {
        let wall = wall.elapsed().as_secs_f64();
        if a.target == TargetKind::Sim || a.dry_run {
            eprintln!(
                "{:.1} s simulated in {wall:.2} s wall ({:.0}× real time)",
                outcome.metrics.duration,
                outcome.metrics.duration / wall.max(1e-9)
            );
        } else {
            eprintln!("ran {:.1} s on the robot", outcome.metrics.duration);
        }
    }
    match outcome.error {
        Some(e) => Err(CliError::job(e)),
        None => Ok(()),
    }
}

/// The run figure (`--plot`), titled `--title` or the plan's file name.
fn write_plot(
    a: &Args,
    path: &Path,
    format: crate::io::ImageFormat,
    outcome: &Outcome,
    dead_zone: f64,
) -> Result<(), CliError> {
    let title = a.title.clone().unwrap_or_else(|| {
        a.plan
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default()
    });
    let bytes = match format {
        crate::io::ImageFormat::Png => crate::exec::figure::png(outcome, &title, dead_zone),
        crate::io::ImageFormat::Svg => {
            crate::exec::figure::svg(outcome, &title, dead_zone).map(String::into_bytes)
        }
    }
    .map_err(|e| CliError::job(format!("--plot {}: {e}", path.display())))?;
    write_file(path, &bytes)
}

/// The robot configuration: `--robot-config` as given, else the default
/// `robots/nao.yaml` looked up in the current directory and then beside the
/// plan's directory (plans/ and robots/ are siblings in a checkout). The
/// error says which default it was and how to set it.
fn resolve_robot_config(
    given: Option<&Path>,
    plan: &Path,
    loaded: &Plan,
) -> Result<PathBuf, CliError> {
    if let Some(p) = given {
        return Ok(p.to_path_buf());
    }
    let default = Path::new("robots").join("nao.yaml");
    let beside_plan = plan
        .parent()
        .map(|d| d.join("..").join(&default))
        .unwrap_or_else(|| default.clone());
    for candidate in [&default, &beside_plan] {
        if candidate.is_file() {
            return Ok(candidate.clone());
        }
    }
    Err(CliError::input(format!(
        "no robot configuration: --robot-config defaults to {} (looked in the current directory and at {}); give --robot-config FILE, the configuration the plan was made with ({})",
        default.display(),
        beside_plan.display(),
        loaded.inputs.robot.path
    )))
}
