//! The run log: an MCAP file of JSON messages with JSON Schemas, so
//! Foxglove can plot every numeric field (`docs/execute.md` lists the
//! channels). Written through `mcap_sink::FileSink` (a hidden
//! `.NAME.partial` moved into place by [`RunLog::finish`], which the
//! executor's caller runs on every exit path: a failed run still leaves a
//! closed, readable log). The log is one of the executor's
//! [`RunObserver`]s: it writes what the run reports, as it reports it.
//!
//! With [`RunLog::draw_3d`] the run also plays back in Foxglove's 3D panel
//! like the plan viewer export (`plan::mcap`): `/scene` (the collision
//! shapes and the box, once), `/tf` every period (the links from the
//! measured joints; the pads and the box from the simulator's ground truth
//! where there is one, else from the measured joints with the box between
//! the pads as planned), and `/pads/forces` (each pad's measured normal
//! force as an arrow at its measured CoP along the pad normal,
//! [`FORCE_ARROW_M_PER_N`] long per newton).

use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use nalgebra::{Isometry3, UnitQuaternion, Vector3 as NVector3};

use super::metrics::{Metrics, Sample};
use super::{Controller, PeriodRecord, RunError, RunObserver};
use crate::mcap_sink::foxglove::{
    ArrowPrimitive, Color, FrameTransform, FrameTransforms, Pose, Quaternion, SceneEntity,
    SceneUpdate, Vector3,
};
use crate::mcap_sink::{self, Channel, FileSink, JointState, Message, Time, message, nanos};
use crate::plan::file::Plan;
use crate::plan::mcap::{BOX_FRAME, PAD_FRAMES, drawn_links, frame_transforms, scene_update};
use crate::robot::{Robot, Workspace};
use crate::sensing::mcap_log::{PadMeasurement, TOPICS as PAD_TOPICS, Xy};
use crate::sim::Truth;

/// Length of a pad-force arrow's shaft per newton of normal force, m/N.
pub const FORCE_ARROW_M_PER_N: f64 = 0.01;
/// Topics of the 3D view (see the module doc).
pub const TOPIC_TF: &str = "/tf";
pub const TOPIC_SCENE: &str = "/scene";
pub const TOPIC_PAD_FORCES: &str = "/pads/forces";
/// Scene entity ids of the left and right pad-force arrows.
pub const FORCE_ENTITIES: [&str; 2] = ["force_left", "force_right"];
const FORCE_COLOR: Color = Color {
    r: 0.9,
    g: 0.1,
    b: 0.1,
    a: 1.0,
};

#[derive(Debug, thiserror::Error)]
pub enum LogError {
    #[error("run log {path}: {message}")]
    Io { path: String, message: String },
}

message! {
    /// Controller state of the command sent in one control period.
    pub struct ControlState as "padgrip.ControlState" {
        /// Target clock
        pub timestamp: Time,
        /// Executor phase (reach, squeeze, track, hold, ...)
        pub phase: String,
        /// Mean measured normal force of the two pads, N
        pub force_mean: f64,
        /// Force reference in effect, N
        pub force_reference: f64,
        /// force_mean − force_reference, N
        pub force_error: f64,
        /// Squeeze offset, m, > 0 open
        pub offset: f64,
        /// Alignment step of the left and right pad this period, deg
        pub align_step_deg: [f64; 2],
        /// Live limit-surface requirement, N (hybrid, tracking)
        pub live_requirement: Option<f64>,
        /// Whether the tracking QP met its hard rows
        pub tracking_met: bool,
    }
}

message! {
    /// Simulator ground truth at one control period.
    pub struct SimTruth as "padgrip.SimTruth" {
        /// Target clock
        pub timestamp: Time,
        /// Box frame origin, world, m
        pub box_position: Vector3,
        /// Box frame orientation, world
        pub box_orientation: Quaternion,
        /// Planned height of the box frame, m
        pub box_z_planned: Option<f64>,
        /// Box frame's translation in the pads since the grasp, m
        pub slip_translation: Option<f64>,
        /// Box frame's rotation in the pads since the grasp, deg
        pub slip_rotation_deg: Option<f64>,
        /// True normal force of the left and right contact, N
        pub normal_force: [f64; 2],
        /// True |CoP| of the left and right contact, m
        pub cop_distance: Option<[Option<f64>; 2]>,
        /// Mount tilts (α, β) of the left pad then the right pad, deg
        pub mount_tilt_deg: [f64; 4],
        /// Box weight carried by the support, N
        pub support_force: f64,
        /// Actual joint angles (servo output), rad
        pub q_actual: Vec<f64>,
    }
}

message! {
    /// A run event: begin, grasped, done, error, metrics (the metrics JSON
    /// as text).
    pub struct Event as "padgrip.Event" {
        /// Target clock
        pub timestamp: Time,
        /// Event kind
        pub kind: String,
        /// Event text
        pub text: String,
    }
}

/// The run log's channels.
struct Channels {
    command: Channel<JointState>,
    measured: Channel<JointState>,
    pads: [Channel<PadMeasurement>; 2],
    control: Channel<ControlState>,
    truth: Channel<SimTruth>,
    events: Channel<Event>,
}

impl Channels {
    fn add(s: &mut mcap_sink::Sink<BufWriter<std::fs::File>>) -> Result<Self, mcap::McapError> {
        Ok(Self {
            command: s.channel("/joints/command")?,
            measured: s.channel("/joints/measured")?,
            pads: [s.channel(PAD_TOPICS[0])?, s.channel(PAD_TOPICS[1])?],
            control: s.channel("/control")?,
            truth: s.channel("/truth")?,
            events: s.channel("/events")?,
        })
    }
}

/// What the 3D view needs: the model, its drawn links and a workspace,
/// the box's rotation relative to the left pad, and the channels.
struct View3d {
    robot: Arc<Robot>,
    links: Vec<usize>,
    ws: Workspace,
    c_box: UnitQuaternion<f64>,
    tf: Channel<FrameTransforms>,
    forces: Channel<SceneUpdate>,
}

impl View3d {
    /// The transforms at one period, or `None` when the measured joints do
    /// not fit the model.
    fn transforms(
        &mut self,
        ts: Time,
        q: &[f64],
        truth: Option<&Truth>,
    ) -> Option<FrameTransforms> {
        self.robot.fk(q, &mut self.ws).ok()?;
        let mut tf = frame_transforms(&self.robot, &self.ws, &self.links, self.c_box, ts);
        if let Some(tr) = truth {
            let base = &self.robot.tree.links[self.robot.kin.base].name;
            let truth_frames = [
                (PAD_FRAMES[0], &tr.pad_poses[0]),
                (PAD_FRAMES[1], &tr.pad_poses[1]),
                (BOX_FRAME, &tr.box_pose),
            ];
            for t in tf.transforms.iter_mut() {
                if let Some((child, pose)) = truth_frames.iter().find(|f| f.0 == t.child_frame_id) {
                    *t = FrameTransform::new(ts, base, child, pose);
                }
            }
        }
        Some(tf)
    }
}

/// The pad-force arrows of one period: per pad an entity in its pad frame,
/// with an arrow from the measured CoP along +z (into the box), its shaft
/// [`FORCE_ARROW_M_PER_N`] · force long; no arrow without contact.
pub fn force_arrows(ts: Time, sample: &Sample) -> SceneUpdate {
    // Identity points an arrow along +x; a quarter turn about y takes +x to +z.
    let along_z =
        UnitQuaternion::from_axis_angle(&NVector3::y_axis(), -std::f64::consts::FRAC_PI_2);
    let entities = (0..2)
        .map(|i| {
            let mut e = SceneEntity::new(ts, PAD_FRAMES[i], FORCE_ENTITIES[i]);
            if let Some([x, y]) = sample.cop[i] {
                let tail = Isometry3::from_parts(NVector3::new(x, y, 0.0).into(), along_z);
                e.arrows.push(ArrowPrimitive {
                    pose: Pose::of(&tail),
                    shaft_length: FORCE_ARROW_M_PER_N * sample.force[i].max(0.0),
                    shaft_diameter: 0.003,
                    head_length: 0.006,
                    head_diameter: 0.008,
                    color: FORCE_COLOR,
                });
            }
            e
        })
        .collect();
    SceneUpdate {
        deletions: Vec::new(),
        entities,
    }
}

/// An open run log.
pub struct RunLog {
    file: FileSink,
    channels: Channels,
    view: Option<View3d>,
    /// The first write error; the log stops writing and `finish` reports it.
    failed: Option<String>,
}

impl RunLog {
    /// Open `path` (written as `.NAME.partial` until [`RunLog::finish`]).
    pub fn create(path: &Path) -> Result<Self, LogError> {
        let err = |m: String| LogError::Io {
            path: path.display().to_string(),
            message: m,
        };
        let mut file = FileSink::create(path).map_err(|e| err(e.cause()))?;
        match Channels::add(file.sink()) {
            Ok(channels) => Ok(Self {
                file,
                channels,
                view: None,
                failed: None,
            }),
            Err(e) => {
                file.abandon();
                Err(err(e.to_string()))
            }
        }
    }

    /// Draw the run in 3D from now on (see the module doc): adds `/tf`,
    /// `/scene` and `/pads/forces` and writes the scene (at t = 0). `plan`
    /// must be made for `robot` (`exec::check_plan`); the box's rotation
    /// relative to the left pad is taken from its first node.
    pub fn draw_3d(&mut self, robot: Arc<Robot>, plan: &Plan) {
        let Some(n0) = plan.nodes.first() else {
            return;
        };
        let c_box = n0.left_pad.to_isometry().rotation.inverse() * n0.box_.to_isometry().rotation;
        let links = drawn_links(&robot);
        let sink = self.file.sink();
        let channels = (|| {
            Ok::<_, mcap::McapError>((
                sink.channel::<SceneUpdate>(TOPIC_SCENE)?,
                sink.channel::<FrameTransforms>(TOPIC_TF)?,
                sink.channel::<SceneUpdate>(TOPIC_PAD_FORCES)?,
            ))
        })();
        let (scene, tf, forces) = match channels {
            Ok(c) => c,
            Err(e) => {
                self.failed.get_or_insert(e.to_string());
                return;
            }
        };
        let update = scene_update(plan, &robot, &links, 0);
        self.write(scene, 0, &update);
        self.view = Some(View3d {
            ws: robot.workspace(),
            robot,
            links,
            c_box,
            tf,
            forces,
        });
    }

    fn write<M: Message>(&mut self, channel: Channel<M>, t_ns: u64, msg: &M) {
        if self.failed.is_some() {
            return;
        }
        if let Err(e) = self.file.sink().write(channel, t_ns, msg) {
            self.failed = Some(e.to_string());
        }
    }

    /// A run event (begin, grasped, done, error).
    pub fn event(&mut self, t: f64, kind: &str, text: &str) {
        let ns = nanos(t);
        let msg = Event {
            timestamp: Time::from_nanos(ns),
            kind: kind.to_string(),
            text: text.to_string(),
        };
        self.write(self.channels.events, ns, &msg);
    }

    /// The metrics as the last event, then close and move into place.
    pub fn finish(mut self, metrics: Option<&Metrics>) -> Result<PathBuf, LogError> {
        if let Some(m) = metrics {
            let text = serde_json::to_string(m).expect("json");
            self.event(m.duration, "metrics", &text);
        }
        let path = self.file.path().to_path_buf();
        let err = |m: String| LogError::Io {
            path: path.display().to_string(),
            message: m,
        };
        if let Some(f) = self.failed {
            self.file.abandon();
            return Err(err(f));
        }
        self.file.finish().map_err(|e| err(e.cause()))
    }
}

/// The log's channels are written in the order the executor reports:
/// `/events` for begin, grasped, done and error, every period's channels
/// for `period`.
impl RunObserver for RunLog {
    fn begin(&mut self, t: f64, target: &str, controller: Controller) {
        self.event(
            t,
            "begin",
            &format!("target {target} controller {}", controller.name()),
        );
    }

    fn period(&mut self, p: &PeriodRecord<'_>) {
        let PeriodRecord {
            obs,
            command,
            sample,
            truth,
            joints,
        } = *p;
        let ns = nanos(obs.t);
        let ts = Time::from_nanos(ns);
        let joint_state = |q: &[f64]| JointState {
            timestamp: ts,
            name: joints.to_vec(),
            position: q.to_vec(),
        };
        self.write(self.channels.command, ns, &joint_state(command));
        self.write(self.channels.measured, ns, &joint_state(&obs.q));
        for i in 0..2 {
            let msg = PadMeasurement {
                timestamp: ts,
                force: sample.force[i],
                in_contact: sample.cop[i].is_some(),
                cop: sample.cop[i].map(|c| Xy { x: c[0], y: c[1] }),
                cop_distance: sample.cop_distance[i],
                counts: obs.pads[i]
                    .last()
                    .map(|s| s.counts.map(f64::from).to_vec())
                    .unwrap_or_default(),
                seq: None,
                samples: obs.pads[i].len() as u32,
            };
            self.write(self.channels.pads[i], ns, &msg);
        }
        let control = ControlState {
            timestamp: ts,
            phase: sample.phase.to_string(),
            force_mean: sample.force_mean,
            force_reference: sample.force_reference,
            force_error: sample.force_mean - sample.force_reference,
            offset: sample.offset,
            align_step_deg: sample.align_step.map(f64::to_degrees),
            live_requirement: sample.live_requirement,
            tracking_met: sample.tracking_met,
        };
        self.write(self.channels.control, ns, &control);
        if let Some(tr) = truth {
            let [[a0, b0], [a1, b1]] = tr.mount_tilt;
            let msg = SimTruth {
                timestamp: ts,
                box_position: Vector3::of(&tr.box_pose.translation.vector),
                box_orientation: Quaternion::of(&tr.box_pose.rotation),
                box_z_planned: sample.box_z_planned,
                slip_translation: sample.slip_translation,
                slip_rotation_deg: sample.slip_rotation_deg,
                normal_force: tr.normal_force,
                cop_distance: sample.true_cop_distance,
                mount_tilt_deg: [a0, b0, a1, b1].map(f64::to_degrees),
                support_force: tr.support_force,
                q_actual: tr.q_actual.clone(),
            };
            self.write(self.channels.truth, ns, &msg);
        }
        if let Some(mut view) = self.view.take() {
            if let Some(tf) = view.transforms(ts, &obs.q, truth) {
                self.write(view.tf, ns, &tf);
            }
            self.write(view.forces, ns, &force_arrows(ts, sample));
            self.view = Some(view);
        }
    }

    fn grasped(&mut self, t: f64, squeeze: f64, _truth: Option<&Truth>) {
        self.event(t, "grasped", &format!("after {squeeze:.2} s"));
    }

    fn done(&mut self, t: f64) {
        self.event(t, "done", "plan complete");
    }

    fn error(&mut self, t: f64, e: &RunError) {
        self.event(t, "error", &e.to_string());
    }
}
