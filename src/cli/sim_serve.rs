//! `padgrip sim-serve PLAN`: the simulated body of the virtual NAO
//! (`scripts/virtual_nao.py`), for rehearsing the robot path without a
//! robot. It never talks to a robot: it steps the same [`Scene`] the
//! `--target sim` path uses (arms on servos, compliant pads, box, load
//! cells) on request over stdin/stdout, one JSON object per line, and
//! renders the load cells' samples as wire frames (docs/wire-format.md).
//!
//! Lines (`docs/robot-protocol.md`, "Rehearsal before a real robot"):
//! - first, unasked: `{"type":"ready", "joints", "q", "lower", "upper",
//!   "velocity", "effort", "dt", "sample_rate", "support", "initial_force",
//!   "box_z_final"}`; `q` is the approach posture the executor starts from
//!   (where `--target sim` places the arms);
//! - `{"op":"step","n":N,…}` → `{"t","q","setpoint","frames","box_z","normal_force"}`:
//!   optional fields applied before the N steps: `command` (rad per joint),
//!   `speed_limit` (rad/s per joint: ALMotion's `fractionMaxSpeed` × the
//!   joint's maximum speed), `torque_limit` (N·m per joint: the stiffness ×
//!   the joint's maximum torque; 0 = limp) and `hold` (joint indices whose
//!   command and setpoint are set to where the joint is: a joint becoming
//!   stiff holds its posture). `frames` are hex wire frames, one per load-cell
//!   conversion in the steps, oldest first;
//! - `{"op":"report"}` → the ground truth of the run: `grasp_time`, `slip`,
//!   `box_z`, `box_z_final`, `normal_force`, `held`; `{"op":"report","final":true}`
//!   also stops the slip accounting (the run is over: stiffness goes off).
//!
//! The experimenter watches the pad forces padgrip shows (the counts of the
//! frames through the executor's bench calibration and median filter) and
//! takes the grasp as established by the executor's own settle rule (mean
//! force within the settle band of the plan's `initial_force`, both CoPs
//! within the alignment dead zone unless `--force-only`, for the settle
//! time); then the box's support is taken away (`support: release`) and slip
//! is measured from that moment, as `exec::metrics` does from the
//! executor's grasp.

use std::io::{BufRead, Write};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use nalgebra::Isometry3;
use serde_json::{Value, json};

use super::CliError;
use crate::exec::sim_target::{Support, bench_calibration, scene_params};
use crate::exec::target::{Observation, Target, TargetError};
use crate::exec::{self, Settings};
use crate::pad::Side;
use crate::plan::file::Plan;
use crate::robot::Robot;
use crate::sensing::PadSample;
use crate::sensing::filter::PadMedian;
use crate::sensing::reading::{Calibration, PadReading};
use crate::sensing::wire::{Frame, encode};
use crate::sim::Truth;
use crate::sim::scene::Scene;

/// The box's support, as for `padgrip execute`.
pub use super::execute::SupportArg;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Plan file: the box, and the approach posture the arms start in.
    pub plan: PathBuf,
    /// Robot configuration.
    #[arg(long, default_value = "robots/nao.yaml")]
    pub robot_config: PathBuf,
    /// Simulator seed (load-cell errors and noise), as `padgrip execute --seed`.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Initial misalignment of the approach posture, deg (as `padgrip execute`).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub misalign_deg: f64,
    /// The box's support.
    #[arg(long, value_enum, default_value_t = SupportArg::Auto)]
    pub support: SupportArg,
    /// The run uses `--controller force-only` (the experimenter then waits
    /// for the force alone to settle, as the executor does).
    #[arg(long)]
    pub force_only: bool,
    /// Write the bench calibration of the simulated pads (what `padgrip
    /// calibrate` gives for this seed; `--target sim` uses the same) here.
    #[arg(long)]
    pub write_calibration: Option<PathBuf>,
}

/// Captures the executor's start posture and refuses to go on.
struct StartProbe {
    names: Vec<String>,
    q_start: Option<Vec<f64>>,
}

impl Target for StartProbe {
    fn name(&self) -> &str {
        "start probe"
    }
    fn joint_names(&self) -> &[String] {
        &self.names
    }
    fn begin(&mut self, q_start: &[f64]) -> Result<Observation, TargetError> {
        self.q_start = Some(q_start.to_vec());
        Err(TargetError::Refused("start posture captured".into()))
    }
    fn command(&mut self, _q: &[f64]) -> Result<(), TargetError> {
        Err(TargetError::Refused("probe".into()))
    }
    fn tick(&mut self, _dt: f64) -> Result<Observation, TargetError> {
        Err(TargetError::Refused("probe".into()))
    }
    fn halt(&mut self, _release: bool) -> Result<(), TargetError> {
        Ok(())
    }
}

/// The approach posture `padgrip execute` starts from (the executor's own
/// computation, stopped at `Target::begin`).
fn start_posture(
    robot: &Robot,
    plan: &Plan,
    calibration: &Calibration,
    misalign_deg: f64,
) -> Result<Vec<f64>, CliError> {
    let settings = Settings {
        misalign_deg,
        ..Settings::default()
    };
    settings.validate().map_err(CliError::input)?;
    let mut probe = StartProbe {
        names: robot.joint_names().iter().map(|s| s.to_string()).collect(),
        q_start: None,
    };
    let stop = AtomicBool::new(false);
    let job = exec::Job {
        robot,
        plan,
        calibration,
        settings: &settings,
    };
    let _ = exec::execute(job, exec::RunIo::new(&mut probe, &stop)).map_err(CliError::input)?;
    probe
        .q_start
        .ok_or_else(|| CliError::job("the executor did not reach its start posture"))
}

fn relative(truth: &Truth) -> [Isometry3<f64>; 2] {
    [
        truth.pad_poses[0].inverse() * truth.box_pose,
        truth.pad_poses[1].inverse() * truth.box_pose,
    ]
}

struct Body {
    robot: Arc<Robot>,
    scene: Scene,
    support: Support,
    seq: u16,
    initial_force: f64,
    settle_band: f64,
    settle_time: f64,
    dead_zone: f64,
    force_only: bool,
    calibration: Calibration,
    median: [PadMedian; 2],
    reading: [PadReading; 2],
    drop_distance: f64,
    box_z_final: f64,
    firm_since: Option<f64>,
    grasp_time: Option<f64>,
    rel0: Option<[Isometry3<f64>; 2]>,
    slip: [f64; 2],
    slip_open: bool,
}

fn f64s(v: &Value, field: &str, n: usize) -> Result<Option<Vec<f64>>, String> {
    match v.get(field) {
        None | Some(Value::Null) => Ok(None),
        Some(Value::Array(a)) if a.len() == n => a
            .iter()
            .map(|x| {
                x.as_f64()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| format!("{field}: not a finite number"))
            })
            .collect::<Result<Vec<_>, _>>()
            .map(Some),
        Some(_) => Err(format!("{field}: needs {n} numbers")),
    }
}

impl Body {
    fn watch(&mut self, samples: &[Vec<PadSample>; 2]) {
        for side in Side::BOTH {
            let i = side.index();
            for smp in &samples[i] {
                let c = self.median[i].push(&smp.counts.map(f64::from));
                self.reading[i] = self.calibration.pad(side).reading(&c);
            }
        }
        let tr = self.scene.truth();
        if self.grasp_time.is_none() {
            // The executor's settle rule (`exec::Settings::settle_band`,
            // `settle_time`, the CoPs within the alignment dead zone unless
            // force-only) on the pad readings padgrip shows: the bench
            // calibration and median filter of the executor, on the counts
            // the frames carry.
            let mean = 0.5 * (self.reading[0].force + self.reading[1].force);
            let firm = (mean - self.initial_force).abs() <= self.settle_band
                && (self.force_only
                    || self
                        .reading
                        .iter()
                        .all(|r| r.cop.is_some_and(|p| p.norm() <= self.dead_zone)));
            let t = self.scene.t;
            match (firm, self.firm_since) {
                (true, None) => self.firm_since = Some(t),
                (true, Some(t0)) if t - t0 >= self.settle_time => {
                    self.grasp_time = Some(t);
                    self.rel0 = Some(relative(&tr));
                    if self.support == Support::Release {
                        self.scene.release_support();
                    }
                }
                (false, _) => self.firm_since = None,
                _ => {}
            }
        } else if self.slip_open
            && let Some(rel0) = &self.rel0
        {
            let rel = relative(&tr);
            for i in 0..2 {
                let d = rel0[i].inverse() * rel[i];
                self.slip[0] = self.slip[0].max(d.translation.vector.norm());
                self.slip[1] = self.slip[1].max(d.rotation.angle().to_degrees());
            }
        }
    }

    fn step(&mut self, req: &Value) -> Result<Value, String> {
        let dof = self.robot.dof();
        let n = req
            .get("n")
            .and_then(Value::as_u64)
            .filter(|n| *n <= 100_000)
            .ok_or("step: n must be an integer in [0, 100000]")?;
        if let Some(hold) = req.get("hold").and_then(Value::as_array) {
            for j in hold {
                let j = j
                    .as_u64()
                    .map(|j| j as usize)
                    .filter(|j| *j < dof)
                    .ok_or("hold: joint indices")?;
                let q = self.scene.q[j];
                self.scene.command[j] = q;
                self.scene.setpoint[j] = q;
            }
        }
        if let Some(c) = f64s(req, "command", dof)? {
            self.scene.set_command(&c);
        }
        if let Some(v) = f64s(req, "speed_limit", dof)? {
            if v.iter().any(|x| *x <= 0.0) {
                return Err("speed_limit: must be > 0".into());
            }
            for (s, x) in self.scene.params.servos.iter_mut().zip(v) {
                s.speed_limit = x;
            }
        }
        if let Some(v) = f64s(req, "torque_limit", dof)? {
            if v.iter().any(|x| *x < 0.0) {
                return Err("torque_limit: must be >= 0".into());
            }
            for (s, x) in self.scene.params.servos.iter_mut().zip(v) {
                s.torque_limit = x;
            }
        }
        let mut frames = Vec::new();
        if n > 0 {
            let dt = self.scene.params.dt;
            self.scene
                .advance(&self.robot, n as f64 * dt)
                .map_err(|e| e.to_string())?;
            // Both pads' HX711s convert together: one frame per conversion.
            let samples = self.scene.take_samples();
            self.watch(&samples);
            let [l, r] = &samples;
            for (a, b) in l.iter().zip(r) {
                let frame = Frame {
                    seq: self.seq,
                    fresh: 0b11_1111,
                    counts: [a.counts, b.counts],
                };
                self.seq = self.seq.wrapping_add(1);
                frames.push(Value::String(
                    encode(&frame).iter().map(|b| format!("{b:02x}")).collect(),
                ));
            }
        }
        let tr = self.scene.truth();
        Ok(json!({
            "t": self.scene.t,
            "q": self.scene.q,
            "setpoint": self.scene.setpoint,
            "frames": frames,
            "box_z": tr.box_pose.translation.z,
            "normal_force": tr.normal_force,
        }))
    }

    fn report(&mut self, req: &Value) -> Value {
        if req.get("final").and_then(Value::as_bool) == Some(true) {
            self.slip_open = false;
        }
        let tr = self.scene.truth();
        let z = tr.box_pose.translation.z;
        let held = self.grasp_time.is_some()
            && z >= self.box_z_final - self.drop_distance
            && tr.normal_force.iter().all(|f| *f > 0.0);
        json!({
            "t": self.scene.t,
            "grasp_time": self.grasp_time,
            "slip": self.rel0.map(|_| json!({
                "translation_max_m": self.slip[0],
                "rotation_max_deg": self.slip[1],
            })),
            "box_z": z,
            "box_z_final": self.box_z_final,
            "normal_force": tr.normal_force,
            "support": self.support.name(),
            "held": held,
        })
    }
}

pub fn run(a: Args) -> Result<(), CliError> {
    let plan = Plan::load(&a.plan).map_err(CliError::input)?;
    let robot = Arc::new(Robot::load(&a.robot_config).map_err(CliError::input)?);
    let params = scene_params(&robot, &plan, a.seed);
    params
        .validate(robot.dof())
        .map_err(|e| CliError::input(format!("simulator: {e}")))?;
    let calibration = bench_calibration(&robot, &params).map_err(CliError::job)?;
    if let Some(p) = &a.write_calibration {
        let text = serde_json::to_string_pretty(&calibration).map_err(CliError::job)? + "\n";
        crate::io::write_atomic(p, text.as_bytes())
            .map_err(|e| CliError::job(format!("{}: {e}", p.display())))?;
    }
    let q_start = start_posture(&robot, &plan, &calibration, a.misalign_deg)?;
    let support = a.support.resolve(&plan);
    let scene = Scene::new(
        &robot,
        params.clone(),
        &q_start,
        &plan.nodes[0].box_.to_isometry(),
    )
    .map_err(|e| CliError::input(format!("simulator: {e}")))?;
    let body = Body::new(&a, &plan, robot.clone(), scene, support, calibration);
    let ready = json!({
        "type": "ready",
        "joints": robot.joint_names(),
        "q": q_start,
        "lower": robot.lower,
        "upper": robot.upper,
        "velocity": robot.velocity,
        "effort": robot.effort,
        "dt": params.dt,
        "sample_rate": params.sample_rate,
        "support": support.name(),
        "initial_force": plan.initial_force,
        "box_z_final": body.box_z_final,
    });
    serve(body, &ready)
}

impl Body {
    /// The body at the start posture (`scene`), its settle rule the
    /// executor's default settings'.
    fn new(
        a: &Args,
        plan: &Plan,
        robot: Arc<Robot>,
        scene: Scene,
        support: Support,
        calibration: Calibration,
    ) -> Self {
        let settings = Settings::default();
        Self {
            robot,
            scene,
            support,
            seq: 0,
            initial_force: plan.initial_force,
            settle_band: settings.settle_band,
            settle_time: settings.settle_time,
            dead_zone: settings.alignment.dead_zone,
            force_only: a.force_only,
            calibration,
            median: [
                PadMedian::new(settings.median_window),
                PadMedian::new(settings.median_window),
            ],
            reading: [PadReading {
                force: 0.0,
                cop: None,
            }; 2],
            drop_distance: settings.drop_distance,
            box_z_final: plan.nodes.last().expect("checked").box_.position[2],
            firm_since: None,
            grasp_time: None,
            rel0: None,
            slip: [0.0; 2],
            slip_open: true,
        }
    }
}

/// Write `ready`, then answer each request line on stdin until it ends.
fn serve(mut body: Body, ready: &Value) -> Result<(), CliError> {
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    let io_err = |e: std::io::Error| CliError::job(format!("stdout: {e}"));
    writeln!(out, "{ready}").map_err(io_err)?;
    out.flush().map_err(io_err)?;
    for line in std::io::stdin().lock().lines() {
        let line = line.map_err(|e| CliError::job(format!("stdin: {e}")))?;
        if line.trim().is_empty() {
            continue;
        }
        let reply = match serde_json::from_str::<Value>(&line) {
            Err(e) => json!({"error": format!("bad JSON: {e}")}),
            Ok(req) => match req.get("op").and_then(Value::as_str) {
                Some("step") => body
                    .step(&req)
                    .unwrap_or_else(|e| json!({"error": format!("step: {e}")})),
                Some("report") => body.report(&req),
                other => json!({"error": format!("unknown op {other:?} (step, report)")}),
            },
        };
        writeln!(out, "{reply}").map_err(io_err)?;
        out.flush().map_err(io_err)?;
    }
    Ok(())
}
