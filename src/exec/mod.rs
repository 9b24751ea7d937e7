//! The executor: Algorithm 1 of the paper (approach, squeeze, track the
//! plan segment by segment) closing the hybrid position-alignment-force
//! loop on a [`target::Target`].
//!
//! Per control period (85 Hz) the executor
//! 1. reads the target: measured joints and the pad samples that arrived,
//!    turned into force and CoP by the calibration (median-filtered);
//! 2. checks safety: pad data silent for `watchdog_periods` periods, a pad
//!    force above `force_ceiling`, the box lost;
//! 3. runs the loops: force (`control::force`, integral on the squeeze
//!    offset), alignment (`control::alignment`, hybrid only: the relative
//!    pad rotations), the live limit-surface requirement (hybrid only:
//!    raises the force reference when the measured CoPs need more);
//! 4. solves the tracking QP at the plan's interpolated node with the
//!    offset and rotations, clamps the result to the joint limits and speed
//!    limits, and sends it.
//!
//! Phases: `reach` (robot only: to the approach posture), `squeeze` (at
//! the plan's first node, pads `approach_gap` open and `misalign_deg`
//! turned, until the force has settled at the reference and, hybrid, the
//! CoPs are within the dead zone), `track` (segment by segment with the
//! plan's force references), `hold` (at the last node).

pub mod figure;
pub mod log;
pub mod metrics;
pub mod sim_target;
pub mod target;

use std::sync::atomic::{AtomicBool, Ordering};

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Unit, Vector2, Vector3};

use crate::check::{Invalid, ensure, invalid, rule};
use crate::contact::grasp::{GRAVITY, GraspInput, GraspSettings, PadContact};
use crate::control::tracking::{PadCommand, Tracker};
use crate::control::{alignment, force, ls_update, tracking};
use crate::pad::Side;
use crate::plan::file::Plan;
use crate::robot::Robot;
use crate::sensing::filter::PadMedian;
use crate::sensing::reading::{Calibration, PadReading};
use crate::sim::Truth;
use metrics::{Metrics, MetricsBuilder, Sample};
use target::{Observation, Target, TargetError};

/// Which controller closes the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Controller {
    /// Force + alignment + live limit-surface update (the paper's).
    Hybrid,
    /// The force integral loop alone (the paper's comparison controller).
    ForceOnly,
}

impl Controller {
    pub fn name(self) -> &'static str {
        match self {
            Controller::Hybrid => "hybrid",
            Controller::ForceOnly => "force-only",
        }
    }
}

/// The control rate, Hz: the paper's 85 Hz, the executor's default
/// [`Settings::rate`] and the robot target's tick.
pub const CONTROL_RATE_HZ: f64 = 85.0;

/// Executor settings (defaults in brackets; `docs/execute.md`).
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// [hybrid]
    pub controller: Controller,
    /// Control rate, Hz [85, the paper's: [`CONTROL_RATE_HZ`]].
    pub rate: f64,
    /// Gap the pads start open by along their normals, m [0.01].
    pub approach_gap: f64,
    /// Initial misalignment: each pad's normal turned downward by this, deg
    /// [0; the paper's experiments 3 and 4 use 10].
    pub misalign_deg: f64,
    /// A constant squeeze reference instead of the plan's references, N
    /// [None: the plan's `initial_force`, then each segment's reference].
    pub force_override: Option<f64>,
    pub force: force::Settings,
    pub alignment: alignment::Settings,
    pub ls: ls_update::Settings,
    pub tracking: tracking::Settings,
    /// Safety factor and μ margin of the live limit-surface requirement
    /// [1.5, 0.1: the task defaults the plan's references use].
    pub ls_safety_factor: f64,
    pub ls_mu_margin: f64,
    /// The grasp counts as established when the mean force has been within
    /// `settle_band` of the reference (and, hybrid, both CoPs within the
    /// alignment dead zone) for `settle_time` [0.1 N, 0.3 s].
    pub settle_band: f64,
    pub settle_time: f64,
    /// Give up squeezing after this long, s [10].
    pub squeeze_timeout: f64,
    /// Hold at the last node for this long, s [0.5].
    pub hold_time: f64,
    /// Per-pad force ceiling, N [15]: above it the executor opens the pads
    /// by `approach_gap` and stops.
    pub force_ceiling: f64,
    /// Longest time spent opening after a ceiling trip, s [0.3].
    pub retreat_time: f64,
    /// Pad-data watchdog: stop when a pad has sent nothing for this many
    /// control periods [3].
    pub watchdog_periods: u32,
    /// Joint speed limit of the commands as a fraction of the URDF's [1.0].
    pub speed_fraction: f64,
    /// Speed of the reach phase, rad/s per joint [0.3].
    pub reach_speed: f64,
    /// Median filter window over a pad's samples [3, the paper's median
    /// filter].
    pub median_window: usize,
    /// The box counts as dropped when it is this far below its planned
    /// height (ground truth), m [0.02].
    pub drop_distance: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            controller: Controller::Hybrid,
            rate: CONTROL_RATE_HZ,
            approach_gap: 0.01,
            misalign_deg: 0.0,
            force_override: None,
            force: force::Settings::default(),
            alignment: alignment::Settings::default(),
            ls: ls_update::Settings::default(),
            tracking: tracking::Settings::default(),
            ls_safety_factor: 1.5,
            ls_mu_margin: 0.1,
            settle_band: 0.1,
            settle_time: 0.3,
            squeeze_timeout: 10.0,
            hold_time: 0.5,
            force_ceiling: 15.0,
            retreat_time: 0.3,
            watchdog_periods: 3,
            speed_fraction: 1.0,
            reach_speed: 0.3,
            median_window: 3,
            drop_distance: 0.02,
        }
    }
}

impl Settings {
    /// Check every field; the error names it.
    pub fn validate(&self) -> Result<(), SettingsError> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        let bad = |field: &str, expected: &str, value: f64| {
            invalid(field, expected.to_string(), value).sentence()
        };
        ensure(pos(self.rate) && self.rate <= 1000.0, || {
            bad("rate", "must be in (0, 1000] Hz", self.rate)
        })?;
        ensure(
            self.approach_gap.is_finite() && self.approach_gap > 0.0 && self.approach_gap <= 0.05,
            || bad("approach_gap", "must be in (0, 0.05] m", self.approach_gap),
        )?;
        ensure(
            self.misalign_deg.is_finite() && self.misalign_deg.abs() <= 30.0,
            || bad("misalign_deg", "must be within ±30", self.misalign_deg),
        )?;
        if let Some(f) = self.force_override {
            ensure(pos(f) && f > self.force.f_d1, || {
                let expected = format!("must be above f_d1 = {} N", self.force.f_d1);
                invalid("force", expected, f).sentence()
            })?;
        }
        for (name, v) in [
            ("settle_band", self.settle_band),
            ("settle_time", self.settle_time),
            ("squeeze_timeout", self.squeeze_timeout),
            ("force_ceiling", self.force_ceiling),
            ("retreat_time", self.retreat_time),
            ("speed_fraction", self.speed_fraction),
            ("reach_speed", self.reach_speed),
            ("drop_distance", self.drop_distance),
            ("ls_safety_factor", self.ls_safety_factor),
        ] {
            ensure(pos(v), || bad(name, "must be > 0", v))?;
        }
        ensure(self.hold_time.is_finite() && self.hold_time >= 0.0, || {
            bad("hold_time", "must be >= 0", self.hold_time)
        })?;
        ensure((0.0..1.0).contains(&self.ls_mu_margin), || {
            bad("ls_mu_margin", "must be in [0, 1)", self.ls_mu_margin)
        })?;
        ensure(self.watchdog_periods != 0, || {
            rule("watchdog_periods", "must be >= 1").sentence()
        })?;
        ensure(self.median_window != 0, || {
            rule("median_window", "must be >= 1").sentence()
        })?;
        self.force.validate()?;
        self.alignment.validate()?;
        self.ls.validate()?;
        self.tracking.validate()?;
        Ok(())
    }
}

/// Why [`Settings`] are refused: one of the executor's own fields, or a
/// control loop's (`Display` names the field).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SettingsError {
    #[error(transparent)]
    Invalid(#[from] Invalid),
    #[error(transparent)]
    Control(#[from] crate::control::Error),
}

/// Why a run could not start: the plan, settings or calibration do not fit
/// this robot or target (nothing was sent): exit 2. A run that fails after
/// it started says why in [`Outcome::error`] instead.
#[derive(Debug, thiserror::Error)]
pub enum ExecError {
    #[error("{0}")]
    Input(String),
}

/// Why a run that started ended early (exit 1). `Display` is the text the
/// CLI prints and the metrics JSON's `error` carries.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RunError {
    /// The target failed (connection, timeout, protocol, its own safety
    /// checks, simulation, Ctrl-C), or halting it did.
    #[error("{target} target: {source}")]
    Target { target: String, source: TargetError },
    /// A pad sent nothing for `watchdog_periods` control periods.
    #[error(transparent)]
    Watchdog(#[from] Watchdog),
    /// A pad's force went above the ceiling; the pads were opened
    /// (`stop` says how far that got) and the run stopped.
    #[error(
        "{target} target: safety stop: {} pad force {force:.2} N above the ceiling {ceiling:.2} N: {stop}",
        .side.name()
    )]
    ForceCeiling {
        target: String,
        side: Side,
        force: f64,
        ceiling: f64,
        stop: Retreat,
    },
    /// The squeeze did not settle within `squeeze_timeout`.
    #[error(
        "no grasp after {timeout:.1} s of squeezing: mean force {force:.2} N, reference {reference:.2} N"
    )]
    NoGrasp {
        timeout: f64,
        force: f64,
        reference: f64,
    },
    /// The box (ground truth) fell more than `drop_distance` below its
    /// planned height, `below_mm` mm.
    #[error("box dropped at t = {t:.2} s: {below_mm:.0} mm below its planned height")]
    BoxDropped { t: f64, below_mm: f64 },
    /// Both pad forces stayed below the contact threshold ξ for 3 periods.
    #[error("box lost at t = {t:.2} s: both pad forces below {xi} N")]
    BoxLost { t: f64, xi: f64 },
    /// A control loop refused its input.
    #[error("controller: {0}")]
    Controller(crate::control::Error),
    /// The tracking QP failed.
    #[error("tracking QP: {0}")]
    Tracking(crate::control::Error),
}

/// The pad-data watchdog's trip: no data from `side` for `periods` control
/// periods.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error(
    "pads target: safety stop: watchdog: no {} pad data for {periods} control periods",
    .side.name()
)]
pub struct Watchdog {
    pub side: Side,
    pub periods: u32,
}

/// How the opening after a force-ceiling trip ended.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Retreat {
    #[error("stopped (no opening command: tracking QP failed)")]
    NoOpening,
    #[error("stopped (the opening command failed)")]
    CommandFailed,
    #[error("stopped while opening ({0})")]
    TickFailed(TargetError),
    #[error("stopped while opening ({0})")]
    Watchdog(Watchdog),
    /// The arms reached the opening command: by `mm` mm in `periods`.
    #[error("opened by {mm:.0} mm in {periods} periods and stopped")]
    Opened { mm: f64, periods: usize },
    /// `retreat_time` passed before the arms got there.
    #[error("opening for {seconds:.2} s, then stopped")]
    TimedOut { seconds: f64 },
}

/// Control phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    Reach,
    Squeeze,
    Track,
    Hold,
}

impl Phase {
    pub fn name(self) -> &'static str {
        match self {
            Phase::Reach => "reach",
            Phase::Squeeze => "squeeze",
            Phase::Track => "track",
            Phase::Hold => "hold",
        }
    }
}

/// What the progress observers ([`RunObserver::progress`]) see once per
/// control period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    pub phase: Phase,
    /// Plan time reached, s (0 until tracking starts).
    pub plan_time: f64,
    /// The plan's duration, s.
    pub plan_duration: f64,
    /// Target clock, s.
    pub t: f64,
    /// Segment being tracked (0-based) and the segment count.
    pub segment: usize,
    pub segments: usize,
    /// Mean measured force and its reference, N.
    pub f_mean: f64,
    pub f_d: f64,
}

/// A finished (or failed-but-logged) run.
#[derive(Debug, Clone)]
pub struct Outcome {
    pub metrics: Metrics,
    /// One row per control period, for plots.
    pub samples: Vec<Sample>,
    /// Every joint command sent, in order.
    pub commands: Vec<Vec<f64>>,
    /// The error that ended the run early, if any.
    pub error: Option<RunError>,
}

/// One control period as the observers see it: the command sent, the
/// observation that followed, its metrics sample and the ground truth.
#[derive(Debug, Clone, Copy)]
pub struct PeriodRecord<'a> {
    pub obs: &'a Observation,
    pub command: &'a [f64],
    pub sample: &'a Sample,
    pub truth: Option<&'a Truth>,
    /// The plan's joint names, the order of `command` and `obs.q`.
    pub joints: &'a [String],
}

/// What a run reports as it goes: the run log, the CLI's progress line and
/// the metrics builder implement it. Every method defaults to nothing.
/// The executor calls the metrics builder first, then the observers in the
/// order they were given, each call as soon as its event happens:
/// `begin`, then per period `period` and (not while opening after a
/// force-ceiling trip) `progress`, `grasped` once the squeeze settled,
/// `dropped` before a box-dropped or box-lost stop, `done` at the end of
/// the plan, `error` when the run ended early.
pub trait RunObserver {
    /// The target's first observation, at `t`.
    fn begin(&mut self, _t: f64, _target: &str, _controller: Controller) {}
    /// One control period.
    fn period(&mut self, _p: &PeriodRecord<'_>) {}
    /// The progress of the period just reported.
    fn progress(&mut self, _p: &Progress) {}
    /// The grasp is established at `t` after `squeeze` s of squeezing.
    fn grasped(&mut self, _t: f64, _squeeze: f64, _truth: Option<&Truth>) {}
    /// The box was dropped or lost at `t`.
    fn dropped(&mut self, _t: f64) {}
    /// The plan is complete at `t`.
    fn done(&mut self, _t: f64) {}
    /// The run ended early at `t` (after the target was halted).
    fn error(&mut self, _t: f64, _e: &RunError) {}
}

/// What a run executes.
#[derive(Debug, Clone, Copy)]
pub struct Job<'a> {
    pub robot: &'a Robot,
    pub plan: &'a Plan,
    pub calibration: &'a Calibration,
    pub settings: &'a Settings,
}

/// What a run drives and reports to: the target, the observers, and the
/// flag that stops it (Ctrl-C).
pub struct RunIo<'a> {
    pub target: &'a mut dyn Target,
    pub observers: Vec<&'a mut dyn RunObserver>,
    pub interrupt: &'a AtomicBool,
}

impl<'a> RunIo<'a> {
    /// `target` with no observers.
    pub fn new(target: &'a mut dyn Target, interrupt: &'a AtomicBool) -> Self {
        Self {
            target,
            observers: Vec::new(),
            interrupt,
        }
    }

    /// Also report to `observer` (after the ones already added).
    pub fn observe(mut self, observer: &'a mut dyn RunObserver) -> Self {
        self.observers.push(observer);
        self
    }
}

/// Check that `plan` fits `robot` and `target` before anything moves.
pub fn check_plan(plan: &Plan, robot: &Robot, target_joints: &[String]) -> Result<(), ExecError> {
    let names: Vec<&str> = robot.joint_names();
    if plan
        .joints
        .iter()
        .map(String::as_str)
        .ne(names.iter().copied())
    {
        return Err(ExecError::Input(format!(
            "the plan's joints [{}] are not this robot's [{}]: plan made for another robot (`{}`)",
            plan.joints.join(", "),
            names.join(", "),
            plan.robot
        )));
    }
    if target_joints
        .iter()
        .map(String::as_str)
        .ne(names.iter().copied())
    {
        return Err(ExecError::Input(format!(
            "the target's joints [{}] are not the plan's [{}]",
            target_joints.join(", "),
            plan.joints.join(", ")
        )));
    }
    if plan.nodes.len() < 2 {
        return Err(ExecError::Input("the plan has fewer than 2 nodes".into()));
    }
    for (k, n) in plan.nodes.iter().enumerate() {
        if n.q.iter().any(|v| !v.is_finite()) || !n.t.is_finite() {
            return Err(ExecError::Input(format!("plan node {k}: non-finite value")));
        }
        if !robot.within_limits(&n.q, 1e-9) {
            return Err(ExecError::Input(format!(
                "plan node {k}: joint angles outside this robot's limits"
            )));
        }
        if k > 0 && n.t < plan.nodes[k - 1].t {
            return Err(ExecError::Input(format!(
                "plan node {k}: time goes backwards"
            )));
        }
    }
    for s in &plan.segments {
        if !(s.force_reference.is_finite() && s.force_reference > 0.0) {
            return Err(ExecError::Input(format!(
                "plan segment {}: force_reference must be > 0 N",
                s.from
            )));
        }
    }
    Ok(())
}

/// Check that the force references the run will track stay below 80 % of
/// the force ceiling (the margin the force loop's overshoot needs) and
/// above the approach reference f_d1 (the two-level reference needs
/// f_d1 < f_d2).
pub fn check_forces(plan: &Plan, settings: &Settings) -> Result<(), ExecError> {
    let limit = crate::robot::config::GripLimits::REFERENCE_FRACTION * settings.force_ceiling;
    let refs: Vec<(String, f64)> = match settings.force_override {
        Some(f) => vec![("--force".into(), f)],
        None => std::iter::once(("initial_force".to_string(), plan.initial_force))
            .chain(plan.segments.iter().map(|s| {
                (
                    format!("segment {} force_reference", s.from),
                    s.force_reference,
                )
            }))
            .collect(),
    };
    for (what, f) in refs {
        if f > limit {
            return Err(ExecError::Input(format!(
                "{what} {f:.2} N is above 80 % of the force ceiling {:.2} N ({:.2} N): the pads cannot track it with the margin the force loop needs. Re-plan with a lighter box or a higher box.mu (`padgrip plan` refuses such plans against the robot configuration's grip.force_ceiling), or run with a smaller --force; raise --force-ceiling only if the pads are rated for it",
                settings.force_ceiling, limit
            )));
        }
        if f <= settings.force.f_d1 {
            return Err(ExecError::Input(format!(
                "{what} {f:.2} N is not above the approach reference f_d1 = {:.2} N",
                settings.force.f_d1
            )));
        }
    }
    Ok(())
}

/// One pad's measurement state.
struct PadState {
    median: PadMedian,
    reading: PadReading,
    silent: u32,
    seen: bool,
}

/// The misalignment rotation of a pad (pad frame): its normal turned
/// downward (toward world −z) by `deg`.
pub fn misalignment(pad: &Isometry3<f64>, deg: f64) -> Matrix3<f64> {
    if deg == 0.0 {
        return Matrix3::identity();
    }
    let n = pad.rotation * Vector3::z();
    let axis_w = n.cross(&-Vector3::z());
    match Unit::try_new(axis_w, 1e-9) {
        Some(a) => {
            let axis_p = Unit::new_normalize(pad.rotation.inverse() * a.into_inner());
            *Rotation3::from_axis_angle(&axis_p, deg.to_radians()).matrix()
        }
        None => Matrix3::identity(),
    }
}

fn lerp(a: &[f64], b: &[f64], s: f64) -> Vec<f64> {
    a.iter().zip(b).map(|(x, y)| x + (y - x) * s).collect()
}

/// Run `job` on `io.target`, reporting to `io.observers`; `io.interrupt`
/// stops the run (Ctrl-C). The target is halted (stiffness released) on
/// every exit path. Errors before the first command are
/// `ExecError::Input`; a run that fails after moving returns `Ok` with
/// `Outcome::error` set, so its metrics and log survive.
pub fn execute<'a>(job: Job<'a>, io: RunIo<'a>) -> Result<Outcome, ExecError> {
    job.settings
        .validate()
        .map_err(|e| ExecError::Input(e.to_string()))?;
    check_plan(job.plan, job.robot, io.target.joint_names())?;
    check_forces(job.plan, job.settings)?;
    Ok(Run::new(job, io)?.execute())
}

/// One run: the job, its I/O and the executor's state.
struct Run<'a> {
    robot: &'a Robot,
    plan: &'a Plan,
    calibration: &'a Calibration,
    s: &'a Settings,
    target: &'a mut dyn Target,
    observers: Vec<&'a mut dyn RunObserver>,
    interrupt: &'a AtomicBool,
    dt: f64,
    tracker: Tracker,
    force: force::ForceLoop,
    ls: ls_update::LsUpdate,
    grasp: GraspSettings,
    pads: [PadState; 2],
    /// Squeeze offset (> 0 open), m, and relative pad rotations.
    offset: f64,
    rel: [Matrix3<f64>; 2],
    /// Each pad's alignment law (band with hysteresis).
    aligners: [alignment::Aligner; 2],
    last_cmd: Vec<f64>,
    q_buf: Vec<f64>,
    t: f64,
    metrics: MetricsBuilder,
    samples: Vec<Sample>,
    commands: Vec<Vec<f64>>,
    ws: crate::robot::Workspace,
    lost_ticks: u32,
    /// The plan node of the latest command.
    last_node: Vec<f64>,
    /// Pad radius, m.
    radius: f64,
    /// What the progress observers see (updated every period).
    progress: Progress,
}

/// A tracking (or hold) period's plan reference: the node, the segment's
/// force reference and the planned box pose.
struct NodeRef<'n> {
    q: &'n [f64],
    f_ref: f64,
    box_pose: &'n Isometry3<f64>,
}

impl<'a> Run<'a> {
    fn new(job: Job<'a>, io: RunIo<'a>) -> Result<Self, ExecError> {
        let Job {
            robot,
            plan,
            calibration,
            settings: s,
        } = job;
        let input = |e: crate::control::Error| ExecError::Input(e.to_string());
        let tracker = Tracker::new(robot, s.tracking).map_err(input)?;
        let f0 = s.force_override.unwrap_or(plan.initial_force);
        let force = force::ForceLoop::new(force::Settings {
            f_d2: f0,
            ..s.force
        })
        .map_err(input)?;
        let ls = ls_update::LsUpdate::new(s.ls).map_err(input)?;
        let grasp = GraspSettings {
            mu: plan.box_.mu,
            radius: robot.pad.radius,
            safety_factor: s.ls_safety_factor,
            mu_margin: s.ls_mu_margin,
            max_misalignment_deg: 45.0,
            ..GraspSettings::default()
        };
        let pad = || PadState {
            median: PadMedian::new(s.median_window),
            reading: PadReading {
                force: 0.0,
                cop: None,
            },
            silent: 0,
            seen: false,
        };
        Ok(Self {
            robot,
            plan,
            calibration,
            s,
            target: io.target,
            observers: io.observers,
            interrupt: io.interrupt,
            dt: 1.0 / s.rate,
            tracker,
            progress: Progress {
                phase: Phase::Reach,
                plan_time: 0.0,
                plan_duration: plan.nodes.last().map(|n| n.t).unwrap_or(0.0),
                t: 0.0,
                segment: 0,
                segments: plan.segments.len(),
                f_mean: 0.0,
                f_d: force.desired(),
            },
            force,
            ls,
            grasp,
            pads: [pad(), pad()],
            offset: s.approach_gap,
            rel: [Matrix3::identity(); 2],
            aligners: [alignment::Aligner::new(); 2],
            last_cmd: plan.nodes[0].q.clone(),
            q_buf: Vec::new(),
            t: 0.0,
            metrics: MetricsBuilder::new(s.controller, s.alignment.dead_zone),
            samples: Vec::new(),
            commands: Vec::new(),
            ws: robot.workspace(),
            lost_ticks: 0,
            last_node: plan.nodes[0].q.clone(),
            radius: robot.pad.radius,
        })
    }

    /// Run, halt the target, report the error, finish the metrics.
    fn execute(mut self) -> Outcome {
        let result = self.run();
        let halted = self.target.halt(true);
        let mut error = result.err();
        if let (None, Err(e)) = (&error, halted) {
            error = Some(self.target_err(e));
        }
        if let Some(e) = &error {
            let t = self.t;
            self.notify(|o| o.error(t, e));
        }
        let metrics = self.metrics.finish(error.as_ref().map(|e| e.to_string()));
        Outcome {
            metrics,
            samples: self.samples,
            commands: self.commands,
            error,
        }
    }

    /// Call `f` on the metrics builder, then on every observer in order.
    fn notify(&mut self, mut f: impl FnMut(&mut dyn RunObserver)) {
        f(&mut self.metrics);
        for o in self.observers.iter_mut() {
            f(&mut **o);
        }
    }

    fn target_err(&self, e: TargetError) -> RunError {
        RunError::Target {
            target: self.target.name().into(),
            source: e,
        }
    }

    /// The command at `q_node` with the current offset and rotations.
    fn solve(&mut self, q_node: &[f64]) -> Result<tracking::Solution, RunError> {
        let cmd = [
            PadCommand {
                ds: self.offset,
                rotation: self.rel[0],
            },
            PadCommand {
                ds: self.offset,
                rotation: self.rel[1],
            },
        ];
        self.tracker
            .solve(self.robot, q_node, &cmd, &mut self.q_buf)
            .map_err(RunError::Tracking)
    }

    /// Clamp to the joint limits and the per-period speed limit.
    fn clamp(&self, q: &mut [f64]) {
        for (j, v) in q.iter_mut().enumerate() {
            let step = self.robot.velocity[j] * self.s.speed_fraction * self.dt;
            let prev = self.last_cmd[j];
            *v = v
                .clamp(prev - step, prev + step)
                .clamp(self.robot.lower[j], self.robot.upper[j]);
        }
    }

    /// Take the observation's pad samples; `count_silence` = false for the
    /// begin observation (the watchdog counts control periods).
    fn read_pads(&mut self, obs: &Observation, count_silence: bool) -> Result<(), Watchdog> {
        for side in Side::BOTH {
            let i = side.index();
            let cal = self.calibration.pad(side);
            let st = &mut self.pads[i];
            if obs.pads[i].is_empty() {
                st.silent += u32::from(count_silence);
            } else {
                st.silent = 0;
                st.seen = true;
                for smp in &obs.pads[i] {
                    let c = st.median.push(&smp.counts.map(f64::from));
                    st.reading = cal.reading(&c);
                    // A CoP outside the pad disk is impossible; the CoP
                    // correction, fitted on the calibration holes, can
                    // extrapolate there for rim contact. Clamp to R.
                    if let Some(p) = st.reading.cop
                        && p.norm() > self.radius
                    {
                        st.reading.cop = Some(p * (self.radius / p.norm()));
                    }
                }
            }
            if st.silent >= self.s.watchdog_periods {
                return Err(Watchdog {
                    side,
                    periods: st.silent,
                });
            }
        }
        Ok(())
    }

    /// Algorithm 1: begin, reach, squeeze, track, hold.
    fn run(&mut self) -> Result<(), RunError> {
        let q0 = self.plan.nodes[0].q.clone();
        let (q_start, q_from) = self.begin(&q0)?;
        self.reach(&q_from, &q_start)?;
        self.squeeze(&q0)?;
        self.track()?;
        self.hold()?;
        let t = self.t;
        self.notify(|o| o.done(t));
        Ok(())
    }

    /// The approach posture (pads open by the gap, turned by the
    /// misalignment) and the target's first observation; returns the
    /// approach posture and the measured joints.
    fn begin(&mut self, q0: &[f64]) -> Result<(Vec<f64>, Vec<f64>), RunError> {
        self.robot.fk(q0, &mut self.ws).expect("checked");
        for side in Side::BOTH {
            let pose = self.robot.pad_pose(&self.ws, side);
            self.rel[side.index()] = misalignment(&pose, self.s.misalign_deg);
        }
        self.solve(q0)?;
        let q_start = self.q_buf.clone();
        let obs = self
            .target
            .begin(&q_start)
            .map_err(|e| self.target_err(e))?;
        self.t = obs.t;
        self.read_pads(&obs, false)?;
        let (t, controller) = (obs.t, self.s.controller);
        let target = self.target.name().to_string();
        self.notify(|o| o.begin(t, &target, controller));
        self.progress.t = obs.t;
        self.last_cmd = obs.q.clone();
        Ok((q_start, obs.q))
    }

    /// Reach: move from wherever the target is to the approach posture.
    fn reach(&mut self, q_from: &[f64], q_start: &[f64]) -> Result<(), RunError> {
        let reach_steps = q_from
            .iter()
            .zip(q_start)
            .map(|(a, b)| ((b - a).abs() / (self.s.reach_speed * self.dt)).ceil() as usize)
            .max()
            .unwrap_or(0);
        for k in 1..=reach_steps {
            let mut q = lerp(q_from, q_start, k as f64 / reach_steps as f64);
            self.clamp(&mut q);
            self.send(&q, Phase::Reach, None)?;
        }
        Ok(())
    }

    /// Squeeze at the first node until the force has settled (and, hybrid,
    /// the CoPs are within the dead zone); then the grasp is established.
    fn squeeze(&mut self, q0: &[f64]) -> Result<(), RunError> {
        let mut settled = 0.0;
        let t_squeeze = self.t;
        loop {
            if self.t - t_squeeze > self.s.squeeze_timeout {
                return Err(RunError::NoGrasp {
                    timeout: self.s.squeeze_timeout,
                    force: 0.5 * (self.pads[0].reading.force + self.pads[1].reading.force),
                    reference: self.force.desired(),
                });
            }
            self.control_step(q0, None)?;
            let mut q = self.q_buf.clone();
            self.clamp(&mut q);
            settled = if self.settling() {
                settled + self.dt
            } else {
                0.0
            };
            self.send(&q, Phase::Squeeze, None)?;
            if settled >= self.s.settle_time {
                break;
            }
        }
        self.target.grasp_established();
        let (t, squeeze, truth) = (self.t, self.t - t_squeeze, self.target.truth());
        self.notify(|o| o.grasped(t, squeeze, truth.as_ref()));
        Ok(())
    }

    /// Whether this period counts toward the squeeze's settle time.
    fn settling(&self) -> bool {
        self.force.latched()
            && (0.5 * (self.pads[0].reading.force + self.pads[1].reading.force)
                - self.force.desired())
            .abs()
                <= self.s.settle_band
            && (self.s.controller == Controller::ForceOnly
                || self.pads.iter().all(|p| {
                    p.reading
                        .cop
                        .is_some_and(|c| c.norm() <= self.s.alignment.dead_zone)
                }))
    }

    /// Track the plan, segment by segment.
    fn track(&mut self) -> Result<(), RunError> {
        let plan = self.plan;
        for (k, seg) in plan.segments.iter().enumerate() {
            let a = &plan.nodes[seg.from];
            let b = &plan.nodes[seg.to];
            let f_ref = self.s.force_override.unwrap_or(seg.force_reference);
            let m = (((b.t - a.t) * self.s.rate).ceil() as usize).max(1);
            self.progress.segment = k;
            for step in 1..=m {
                let frac = step as f64 / m as f64;
                let q_node = lerp(&a.q, &b.q, frac);
                self.progress.plan_time = a.t + (b.t - a.t) * frac;
                let box_node = interpolate_pose(&a.box_.to_isometry(), &b.box_.to_isometry(), frac);
                self.tracked_period(
                    &NodeRef {
                        q: &q_node,
                        f_ref,
                        box_pose: &box_node,
                    },
                    Phase::Track,
                )?;
            }
        }
        Ok(())
    }

    /// Hold at the last node.
    fn hold(&mut self) -> Result<(), RunError> {
        let plan = self.plan;
        let last = plan.nodes.last().expect("checked");
        let box_last = last.box_.to_isometry();
        let f_last = self.s.force_override.unwrap_or(
            plan.segments
                .last()
                .map(|s| s.force_reference)
                .unwrap_or(1.0),
        );
        let node = NodeRef {
            q: &last.q,
            f_ref: f_last,
            box_pose: &box_last,
        };
        let hold = (self.s.hold_time * self.s.rate).round() as usize;
        for _ in 0..hold {
            self.tracked_period(&node, Phase::Hold)?;
        }
        Ok(())
    }

    /// One tracking (or hold) period at the plan node: the loops with the
    /// node's force reference, the clamps, the command.
    fn tracked_period(&mut self, node: &NodeRef<'_>, phase: Phase) -> Result<(), RunError> {
        self.control_step(node.q, Some((node.f_ref, node.box_pose)))?;
        let mut q = self.q_buf.clone();
        self.clamp(&mut q);
        self.send(&q, phase, Some(node.box_pose))
    }

    /// The loops for one period at `q_node`; `track` = (segment force
    /// reference, planned box pose) once tracking. Leaves the command in
    /// `q_buf`.
    fn control_step(
        &mut self,
        q_node: &[f64],
        track: Option<(f64, &Isometry3<f64>)>,
    ) -> Result<(), RunError> {
        let hybrid = self.s.controller == Controller::Hybrid;
        let (fl, fr) = (self.pads[0].reading.force, self.pads[1].reading.force);
        let mut f_req = None;
        if let Some((f_ref, box_node)) = track {
            let mut f = f_ref;
            if hybrid && let Some(r) = self.live_requirement(q_node, box_node) {
                f_req = Some(r);
                f = f.max(r);
            }
            let f =
                f.min(self.s.force_ceiling * crate::robot::config::GripLimits::REFERENCE_FRACTION);
            if (f - self.force.settings().f_d2).abs() > 1e-12 {
                self.force.set_reference(f).map_err(RunError::Controller)?;
            }
        }
        let st = self.force.step(fl, fr).map_err(RunError::Controller)?;
        self.offset += st.ds;
        let mut angles = [0.0; 2];
        if hybrid {
            for (i, angle) in angles.iter_mut().enumerate() {
                if let Some(c) = self.pads[i].reading.cop {
                    let a = self.aligners[i]
                        .step(&Vector2::new(c.x, c.y), &self.s.alignment)
                        .map_err(RunError::Controller)?;
                    *angle = a.angle;
                    let r = Rotation3::from_matrix_unchecked(self.rel[i]);
                    self.rel[i] = *alignment::apply(&r, &a).matrix();
                }
            }
        }
        self.metrics.control(st.f_d, f_req, self.offset, angles);
        self.last_node.clear();
        self.last_node.extend_from_slice(q_node);
        let sol = self.solve(q_node)?;
        self.metrics.tracking(&sol);
        Ok(())
    }

    /// The live limit-surface requirement at the plan node from the
    /// measured CoPs, N (None without both CoPs or when it has no
    /// solution).
    fn live_requirement(&mut self, q_node: &[f64], box_node: &Isometry3<f64>) -> Option<f64> {
        let (Some(cl), Some(cr)) = (self.pads[0].reading.cop, self.pads[1].reading.cop) else {
            return None;
        };
        self.robot.fk(q_node, &mut self.ws).expect("checked");
        let com = box_node * Point3::from(Vector3::from(self.plan.box_.com_offset));
        let input = GraspInput {
            mass: self.plan.box_.mass,
            com: com.coords,
            gravity: GRAVITY,
            pads: [
                PadContact {
                    pose: self.robot.pad_pose(&self.ws, Side::Left),
                    cop: cl,
                },
                PadContact {
                    pose: self.robot.pad_pose(&self.ws, Side::Right),
                    cop: cr,
                },
            ],
        };
        self.ls.required(&input, &self.grasp).ok().map(|r| r.force)
    }

    /// Take in one period's observation: the pad readings (the watchdog's
    /// verdict is returned, not raised, so the period is reported either
    /// way), the metrics sample, the observers.
    #[allow(clippy::type_complexity)]
    fn observe(
        &mut self,
        obs: &Observation,
        q: &[f64],
        phase: Phase,
        box_node: Option<&Isometry3<f64>>,
    ) -> (Result<(), Watchdog>, [PadReading; 2], Option<Truth>) {
        self.t = obs.t;
        let pads = self.read_pads(obs, true);
        let truth = self.target.truth();
        let readings = [self.pads[0].reading, self.pads[1].reading];
        let sample = self.metrics.sample(&metrics::Period {
            t: obs.t,
            phase,
            in_contact: self.force.latched(),
            readings: &readings,
            f_d: self.force.desired(),
            truth: truth.as_ref(),
            box_node,
        });
        let plan = self.plan;
        let record = PeriodRecord {
            obs,
            command: q,
            sample: &sample,
            truth: truth.as_ref(),
            joints: &plan.joints,
        };
        self.notify(|o| o.period(&record));
        self.samples.push(sample);
        (pads, readings, truth)
    }

    /// After a force-ceiling trip: open both pads by the approach gap along
    /// their normals at the plan node of the last command, sending the
    /// (speed-clamped) opening command each period until the arms are
    /// there (0.01 rad, above the servos' backlash) or `retreat_time` has
    /// passed. Says what happened.
    fn retreat(&mut self) -> Retreat {
        self.offset += self.s.approach_gap;
        let node = self.last_node.clone();
        if self.solve(&node).is_err() {
            return Retreat::NoOpening;
        }
        let open = self.q_buf.clone();
        let periods = (self.s.retreat_time * self.s.rate).ceil() as usize;
        for k in 1..=periods {
            let mut q = open.clone();
            self.clamp(&mut q);
            if self.target.command(&q).is_err() {
                return Retreat::CommandFailed;
            }
            self.last_cmd.copy_from_slice(&q);
            self.commands.push(q.clone());
            let obs = match self.target.tick(self.dt) {
                Ok(o) => o,
                Err(e) => return Retreat::TickFailed(e),
            };
            let (pads, _, _) = self.observe(&obs, &q, Phase::Hold, None);
            if let Err(w) = pads {
                return Retreat::Watchdog(w);
            }
            let reached = obs.q.iter().zip(&open).all(|(a, b)| (a - b).abs() <= 0.01);
            if reached {
                return Retreat::Opened {
                    mm: self.s.approach_gap * 1e3,
                    periods: k,
                };
            }
        }
        Retreat::TimedOut {
            seconds: self.s.retreat_time,
        }
    }

    /// Send `q`, wait a period, read and check; report and record.
    fn send(
        &mut self,
        q: &[f64],
        phase: Phase,
        box_node: Option<&Isometry3<f64>>,
    ) -> Result<(), RunError> {
        if self.interrupt.load(Ordering::Relaxed) {
            return Err(self.target_err(TargetError::Interrupted));
        }
        self.target.command(q).map_err(|e| self.target_err(e))?;
        self.last_cmd.copy_from_slice(q);
        self.commands.push(q.to_vec());
        let obs = self.target.tick(self.dt).map_err(|e| self.target_err(e))?;
        let (pads, readings, truth) = self.observe(&obs, q, phase, box_node);
        self.progress.phase = phase;
        self.progress.t = obs.t;
        self.progress.f_mean = 0.5 * (readings[0].force + readings[1].force);
        self.progress.f_d = self.force.desired();
        let progress = self.progress;
        self.notify(|o| o.progress(&progress));
        pads?;
        self.check_ceiling(&readings)?;
        if matches!(phase, Phase::Track | Phase::Hold) {
            self.check_box(obs.t, &readings, truth.as_ref(), box_node)?;
        }
        Ok(())
    }

    /// Safety: a pad force above the ceiling opens the pads and stops.
    fn check_ceiling(&mut self, readings: &[PadReading; 2]) -> Result<(), RunError> {
        for side in Side::BOTH {
            let f = readings[side.index()].force;
            if f > self.s.force_ceiling {
                let stop = self.retreat();
                return Err(RunError::ForceCeiling {
                    target: self.target.name().into(),
                    side,
                    force: f,
                    ceiling: self.s.force_ceiling,
                    stop,
                });
            }
        }
        Ok(())
    }

    /// The box: dropped (truth) or lost (no force on either pad for 3
    /// periods).
    fn check_box(
        &mut self,
        t: f64,
        readings: &[PadReading; 2],
        truth: Option<&Truth>,
        box_node: Option<&Isometry3<f64>>,
    ) -> Result<(), RunError> {
        if let (Some(tr), Some(bn)) = (truth, box_node)
            && tr.box_pose.translation.z < bn.translation.z - self.s.drop_distance
        {
            self.notify(|o| o.dropped(t));
            return Err(RunError::BoxDropped {
                t,
                below_mm: (bn.translation.z - tr.box_pose.translation.z) * 1e3,
            });
        }
        let xi = self.s.force.xi;
        if readings.iter().all(|r| r.force < xi) {
            self.lost_ticks += 1;
            if self.lost_ticks >= 3 {
                self.notify(|o| o.dropped(t));
                return Err(RunError::BoxLost { t, xi });
            }
        } else {
            self.lost_ticks = 0;
        }
        Ok(())
    }
}

/// Pose interpolation: linear in position, slerp in rotation.
pub fn interpolate_pose(a: &Isometry3<f64>, b: &Isometry3<f64>, s: f64) -> Isometry3<f64> {
    a.lerp_slerp(b, s)
}
