//! Stage 4 of planning: the exact checks of every segment between two nodes
//! at `force.steps` interpolated configurations — collision, the grasp rows
//! between the nodes, and the grip-force requirement — giving each
//! segment's force reference.
//!
//! Each segment in two steps:
//! 1. **Samples** ([`Sampler`]): kinematics, rows, distances and the
//!    closed-form force at every configuration.
//! 2. **Exact maximum** ([`Maxima`]): the exact minima of the samples whose
//!    bound could exceed the largest found, each bounded by the envelope of
//!    all minima before it and warm-started from the nearest one.
//!
//! Sequential on purpose: splitting the segments' samples among threads
//! gives the same bits (a segment's samples depend on its end nodes only:
//! a between-node sample's distance is exact below the segment's smallest
//! so far, and the carried collision bounds change how a distance is
//! found, never its value), but on a 2-core machine the first thread's
//! start (130–175 µs) costs as much as the samples it takes over
//! (docs/planner.md → *Speed*).

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector2, Vector3};

use super::collocation::{Collocation, Constraints, Family, Setup};
use super::file;
use super::planner::Error;
use crate::contact::Twist;
use crate::contact::grasp::{
    self, ExactEnvelope, GRAVITY, GraspInput, GraspRequirement, GraspSettings, PadContact, Prepared,
};
use crate::contact::rules::Method;
use crate::robot::collision::Coherence;
use crate::robot::{Robot, Side};
use crate::task::{ForceMethod, Task};

/// Relative tolerance of the exact-force bounds: a sample is left
/// unminimised when its bound is at most the segment's largest exact
/// squeeze found times (1 + this), so `force_exact` is the maximum over all
/// samples or below it by at most this fraction (plus the minima's own
/// error, ~1e-12). Without it, segments whose samples agree to ~1e-11 N
/// (most of the peer problem at N = 80) could never skip a sample.
const BOUND_TOLERANCE: f64 = 1e-9;

/// The start orientations a configuration's box pose follows.
#[derive(Debug, Clone, Copy)]
pub(super) struct BoxFrame {
    /// The start's left pad orientation.
    pub rot_left: UnitQuaternion<f64>,
    /// The start's box orientation.
    pub rot_box: UnitQuaternion<f64>,
}

impl BoxFrame {
    /// The box pose at a configuration: centred between the pads, rotating
    /// with the left pad from its start orientation.
    pub fn box_pose(&self, pl: &Isometry3<f64>, pr: &Isometry3<f64>) -> Isometry3<f64> {
        let c = (pl.translation.vector + pr.translation.vector) * 0.5;
        let r = pl.rotation * self.rot_left.inverse() * self.rot_box;
        Isometry3::from_parts(Translation3::from(c), r)
    }
}

/// Check the segments between consecutive `nodes` (each a configuration
/// of the legs' joints) and give their force references. `setup` is the
/// legs' constraint setup (its collision rows are dropped: collision is
/// checked exactly here). Only one segment's samples are alive at a time.
pub(super) fn check_segments(
    task: &Task,
    robot: &Robot,
    setup: &Setup,
    frame: BoxFrame,
    nodes: &[Vec<f64>],
) -> Result<Vec<file::Segment>, Error> {
    let context = Context::new(task, robot, setup, frame);
    let segments = nodes.len().saturating_sub(1);
    let mut sampler = context.sampler();
    let mut maxima = Maxima::new(&context);
    let mut out = Vec::with_capacity(segments);
    let mut window: Vec<Sample> = Vec::with_capacity(context.steps + 1);
    // Segment k's end sample is segment k + 1's start, with any minima.
    let mut end: Option<Sample> = None;
    for k in 0..segments {
        window.clear();
        sampler.segment(k, &nodes[k], &nodes[k + 1], end.take(), &mut window)?;
        out.push(maxima.segment(k, &mut window)?);
        end = window.pop();
    }
    Ok(out)
}

/// The task, the robot and the checks' settings.
struct Context<'a> {
    task: &'a Task,
    robot: &'a Robot,
    /// The legs' rows without the collision rows.
    setup: Setup,
    grasp: GraspSettings,
    frame: BoxFrame,
    /// Intervals per segment (`force.steps`, at least 1).
    steps: usize,
}

impl<'a> Context<'a> {
    fn new(task: &'a Task, robot: &'a Robot, setup: &Setup, frame: BoxFrame) -> Self {
        let grasp = GraspSettings {
            mu: task.box_.mu,
            radius: robot.pad.radius,
            safety_factor: task.force.safety_factor,
            mu_margin: task.force.mu_margin,
            max_misalignment_deg: 2.0 * task.box_.side_tilt_deg.abs()
                + 2.0 * task.constraints.max_tilt_deg
                + 10.0,
            ..GraspSettings::default()
        };
        Self {
            task,
            robot,
            setup: Setup {
                collision_margin: None,
                ..setup.clone()
            },
            grasp,
            frame,
            steps: task.force.steps.max(1),
        }
    }

    fn sampler(&self) -> Sampler<'_, 'a> {
        Sampler {
            context: self,
            rows: Collocation::new(self.robot, self.setup.clone()),
            coherence: self
                .robot
                .collision
                .coherence(&self.robot.tree, &self.robot.kin),
            c: Constraints::default(),
        }
    }
}

/// The evaluator of the checks at one configuration.
struct Sampler<'s, 'a> {
    context: &'s Context<'a>,
    rows: Collocation<'a>,
    /// The pairs' lower bounds carried from sample to sample (see
    /// [`crate::robot::collision::CollisionModel::closest_distance`]).
    coherence: Coherence,
    c: Constraints,
}

impl Sampler<'_, '_> {
    /// Segment k's samples, from node `a` to node `b`, appended to `out`:
    /// `start` (node a's sample, computed when `None`) and `force.steps`
    /// more, the last at node b.
    fn segment(
        &mut self,
        k: usize,
        a: &[f64],
        b: &[f64],
        start: Option<Sample>,
        out: &mut Vec<Sample>,
    ) -> Result<(), Error> {
        let steps = self.context.steps;
        let mut segment_min = f64::INFINITY;
        let first = match start {
            Some(s) => {
                segment_min = s.min_d;
                out.push(s);
                1
            }
            None => 0,
        };
        for s in first..=steps {
            let q: Vec<f64> = if s == steps {
                b.to_vec()
            } else {
                let t = s as f64 / steps as f64;
                a.iter().zip(b).map(|(x, y)| x + (y - x) * t).collect()
            };
            let sample = self.sample(k, &q, s == 0 || s == steps, segment_min)?;
            segment_min = segment_min.min(sample.min_d);
            out.push(sample);
        }
        Ok(())
    }

    /// The checks at configuration q of segment k: at a node (`node`) the
    /// smallest distance over all pairs; between them only a distance below
    /// `segment_min` (the segment's smallest so far) matters. The exact
    /// minima are left to [`Maxima::segment`].
    fn sample(
        &mut self,
        k: usize,
        q: &[f64],
        node: bool,
        segment_min: f64,
    ) -> Result<Sample, Error> {
        let Context {
            task,
            robot,
            grasp,
            frame,
            ..
        } = self.context;
        self.c.clear();
        // node_rows evaluates the kinematics: reused below.
        self.rows.node_rows(q, 1, 0, false, &mut self.c);
        let ws = self.rows.workspace();
        let mut min_d = f64::INFINITY;
        if task.constraints.collision {
            let above = if node { f64::INFINITY } else { segment_min };
            min_d = robot
                .collision
                .closest_distance(&ws.frames, q, above, &mut self.coherence);
        }
        let mut worst = (0.0, None);
        for (tag, v) in self.c.violations() {
            if v > worst.0 {
                worst = (v, Some(tag.family));
            }
        }
        // Force requirement at this configuration (CoP centred).
        let pl = robot.pad_pose(ws, Side::Left);
        let pr = robot.pad_pose(ws, Side::Right);
        let box_pose = frame.box_pose(&pl, &pr);
        let com = box_pose * nalgebra::Point3::from(Vector3::from(task.box_.com_offset));
        let input = GraspInput {
            mass: task.box_.mass,
            com: com.coords,
            gravity: GRAVITY,
            pads: [
                PadContact {
                    pose: pl,
                    cop: Vector2::zeros(),
                },
                PadContact {
                    pose: pr,
                    cop: Vector2::zeros(),
                },
            ],
        };
        let prep = grasp::prepare(&input, grasp).map_err(|e| force_error(k, e))?;
        let paper = prep
            .rule_squeeze(Method::CopLine)
            .or_else(|| prep.rule_squeeze(Method::UniformLine))
            .unwrap_or(f64::NAN);
        Ok(Sample {
            min_d,
            worst,
            paper,
            prep,
            req: None,
        })
    }
}

fn force_error(k: usize, e: impl std::fmt::Display) -> Error {
    Error::Failed(format!("segment {}: grip-force requirement: {e}", k + 1))
}

/// The exact phase: the segments' exact maxima in order.
struct Maxima<'s, 'a> {
    context: &'s Context<'a>,
    /// The last finished sample's slip twists.
    warm: [Option<Twist>; 2],
    /// The finished minima's envelope (see [`ExactEnvelope`]).
    envelope: ExactEnvelope,
}

impl<'s, 'a> Maxima<'s, 'a> {
    fn new(context: &'s Context<'a>) -> Self {
        Self {
            context,
            warm: [None, None],
            envelope: ExactEnvelope::new(),
        }
    }

    /// Segment k from its samples (its start node's through its end
    /// node's).
    ///
    /// The geometric checks and the closed-form (paper) force ran at every
    /// sample. The exact minima run only at the samples whose upper bound
    /// (see [`Maxima::exact_maximum`]) exceeds the segment's largest exact
    /// squeeze found by more than `BOUND_TOLERANCE`: the segment's maximum
    /// is the one from minimising at every sample, or below it by at most
    /// that tolerance.
    fn segment(&mut self, k: usize, samples: &mut [Sample]) -> Result<file::Segment, Error> {
        let task = self.context.task;
        let mut min_d = f64::INFINITY;
        let mut worst_v = 0.0f64;
        let mut worst_f = None;
        let mut req_paper = 0.0f64;
        for sample in samples.iter() {
            min_d = min_d.min(sample.min_d);
            if let (v, Some(f)) = sample.worst
                && v > worst_v
            {
                worst_v = v;
                worst_f = Some(f);
            }
            req_paper = req_paper.max(sample.paper);
        }
        if min_d < 0.0 {
            return Err(Error::Failed(format!(
                "exact collision check: the checked pairs penetrate by {:.1} mm between nodes {} and {}",
                -min_d * 1e3,
                k + 1,
                k + 2
            )));
        }
        let req_exact = self.exact_maximum(k, samples)?;
        let method_req = match task.force.method {
            ForceMethod::Exact => req_exact,
            ForceMethod::Paper => req_paper,
        };
        Ok(file::Segment {
            from: k,
            to: k + 1,
            force_reference: method_req.max(task.force.initial),
            force_exact: req_exact,
            force_paper: req_paper,
            grasp_violation: worst_v,
            grasp_violation_family: worst_f.map_or_else(String::new, |f| f.to_string()),
            min_distance: min_d.is_finite().then_some(min_d),
            // Filled from the nodes' pad poses by `twist::apply`.
            pad_twist_deg: None,
        })
    }

    /// The largest exact squeeze force over segment k's samples, minimising
    /// (largest bound first) every sample whose bound exceeds the largest
    /// found in the segment by more than `BOUND_TOLERANCE`. A sample's bound
    /// is the smaller of the plan's envelope of finished minima
    /// ([`ExactEnvelope::squeeze_bound`]) and, between two finished samples
    /// of the segment, [`Prepared::squeeze_exact_bound`]; a sample with
    /// neither is minimised, the one with the largest torsion ratio first
    /// (it extends the envelope furthest). Minima are warm-started from the
    /// nearest finished sample of the segment (the last finished one
    /// before the segment when there is none).
    fn exact_maximum(&mut self, k: usize, samples: &mut [Sample]) -> Result<f64, Error> {
        let n = samples.len() - 1;
        let exact = |s: &Sample| s.req.as_ref().map(|r| r.squeeze.exact);
        let mut best = exact(&samples[0]).unwrap_or(0.0);
        loop {
            // The unfinished sample with the largest (bound, torsion ratio).
            let mut pick: Option<(f64, f64, usize)> = None;
            for j in 0..=n {
                if samples[j].req.is_some() {
                    continue;
                }
                let mut bound = self
                    .envelope
                    .squeeze_bound(&samples[j].prep)
                    .unwrap_or(f64::INFINITY);
                let left = (0..j).rev().find(|&i| samples[i].req.is_some());
                let right = (j + 1..=n).find(|&i| samples[i].req.is_some());
                if let (Some(l), Some(r)) = (left, right) {
                    let lambda = (r - j) as f64 / (r - l) as f64;
                    let (sl, sr) = (&samples[l], &samples[r]);
                    if let Some(b) = samples[j].prep.squeeze_exact_bound(
                        (&sl.prep, sl.req.as_ref().expect("finished")),
                        (&sr.prep, sr.req.as_ref().expect("finished")),
                        lambda,
                    ) {
                        bound = bound.min(b);
                    }
                }
                if bound > best * (1.0 + BOUND_TOLERANCE) {
                    let rho = ExactEnvelope::torsion_ratio(&samples[j].prep);
                    if pick.is_none_or(|(b, r, _)| bound > b || (bound == b && rho > r)) {
                        pick = Some((bound, rho, j));
                    }
                }
            }
            let Some((_, _, j)) = pick else {
                return Ok(best);
            };
            let near = (0..=n)
                .filter(|&i| samples[i].req.is_some())
                .min_by_key(|&i| i.abs_diff(j));
            let warm = near.map_or(self.warm, |i| samples[i].warm());
            let s = &mut samples[j];
            let r = s
                .prep
                .finish(&self.context.grasp, warm)
                .map_err(|e| force_error(k, e))?;
            self.envelope.add(&s.prep, &r);
            s.req = Some(r);
            self.warm = s.warm();
            best = best.max(exact(s).unwrap_or(0.0));
        }
    }
}

/// The checks at one interpolated configuration.
struct Sample {
    /// Smallest signed distance of the checked pairs (∞ when unchecked).
    min_d: f64,
    /// Largest grasp-row violation and its family.
    worst: (f64, Option<Family>),
    /// Squeeze force required by the paper's line.
    paper: f64,
    /// The grip-force requirement up to its exact minima, and with them
    /// once computed.
    prep: Prepared,
    req: Option<GraspRequirement>,
}

impl Sample {
    /// The exact minima's slip twists, to warm-start the next minima.
    fn warm(&self) -> [Option<Twist>; 2] {
        match &self.req {
            Some(r) => [Some(r.pads[0].exact.twist), Some(r.pads[1].exact.twist)],
            None => [None, None],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    /// exp2 (collision checked) and its committed plan's nodes.
    fn exp2() -> (Task, Robot, Vec<Vec<f64>>) {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let t = crate::task::load(&root.join("tasks/exp2_vertical.yaml")).unwrap();
        let robot = Robot::load(&t.robot_path()).unwrap();
        let plan = file::Plan::load(&root.join("plans/exp2_vertical.plan.json")).unwrap();
        let nodes = plan.nodes.into_iter().map(|n| n.q).collect();
        (t.task, robot, nodes)
    }

    fn frame() -> BoxFrame {
        BoxFrame {
            rot_left: UnitQuaternion::identity(),
            rot_box: UnitQuaternion::identity(),
        }
    }

    #[test]
    fn the_box_turns_with_the_left_pad_in_the_world_frame() {
        // Start: left pad at R_l0, box at R_b0. A configuration whose left
        // pad is turned by G in the world (R_l = G·R_l0) carries the box to
        // G·R_b0, centred between the pads. G, R_l0 and R_b0 do not commute,
        // so a composition in another order fails (tolerance 1e-12).
        let r_l0 = UnitQuaternion::from_euler_angles(0.3, -0.4, 1.1);
        let r_b0 = UnitQuaternion::from_euler_angles(-0.2, 0.5, 0.7);
        let g = UnitQuaternion::from_euler_angles(0.6, 0.1, -0.9);
        let frame = BoxFrame {
            rot_left: r_l0,
            rot_box: r_b0,
        };
        let pl = Isometry3::from_parts(Translation3::new(0.16, 0.05, 0.02), g * r_l0);
        let pr = Isometry3::from_parts(
            Translation3::new(0.14, -0.05, 0.04),
            UnitQuaternion::from_euler_angles(1.0, 0.0, 0.0),
        );
        let b = frame.box_pose(&pl, &pr);
        assert!(b.rotation.angle_to(&(g * r_b0)) < 1e-12);
        assert!((b.translation.vector - Vector3::new(0.15, 0.0, 0.03)).norm() < 1e-12);
        // At the start configuration the box is where it started.
        let start = Isometry3::from_parts(Translation3::new(0.16, 0.05, 0.02), r_l0);
        let b0 = frame.box_pose(&start, &pr);
        assert!(b0.rotation.angle_to(&r_b0) < 1e-12);
    }

    #[test]
    fn each_segments_exact_force_is_the_maximum_over_all_its_samples() {
        // The reference minimises at every sample, cold-started; the check
        // skips the samples its bounds clear, so its maximum is the
        // reference's or below it by at most BOUND_TOLERANCE (plus the
        // minima's own error, ~1e-12 N).
        let (task, robot, nodes) = exp2();
        let setup = Setup::peer(&robot, nodes.len());
        let segments = check_segments(&task, &robot, &setup, frame(), &nodes).unwrap();
        assert_eq!(segments.len(), nodes.len() - 1);
        let context = Context::new(&task, &robot, &setup, frame());
        let mut sampler = context.sampler();
        let steps = context.steps;
        for (k, seg) in segments.iter().enumerate() {
            let mut samples = Vec::new();
            sampler
                .segment(k, &nodes[k], &nodes[k + 1], None, &mut samples)
                .unwrap();
            assert_eq!(samples.len(), steps + 1);
            let reference = samples
                .iter()
                .map(|s| {
                    let r = s.prep.finish(&context.grasp, [None, None]).unwrap();
                    r.squeeze.exact
                })
                .fold(0.0f64, f64::max);
            let tol = BOUND_TOLERANCE * reference + 1e-9;
            assert!(
                seg.force_exact <= reference + tol && seg.force_exact >= reference - tol,
                "segment {k}: {} against {reference}",
                seg.force_exact
            );
            let min_d = samples
                .iter()
                .map(|s| s.min_d)
                .fold(f64::INFINITY, f64::min);
            assert_eq!(seg.min_distance, Some(min_d), "segment {k}");
        }
    }

    #[test]
    fn a_failing_segment_names_the_first_that_fails() {
        // Node 27's (1-based) left wrist turned by 1.5 rad: its pad no longer
        // faces the right one, so neither segment 26 nor 27 can be held, and
        // the first is named.
        let (task, robot, mut nodes) = exp2();
        nodes[26][4] += 1.5;
        let setup = Setup::peer(&robot, nodes.len());
        let err = check_segments(&task, &robot, &setup, frame(), &nodes).unwrap_err();
        let msg = err.to_string();
        assert!(
            msg.starts_with("segment 26: grip-force requirement") && msg.contains("opposed"),
            "{msg}"
        );
    }
}
