//! Run metrics: what `padgrip execute` prints as JSON at the end, and the
//! per-period samples the plots are drawn from.
//!
//! Windows: force and CoP figures are taken **after the grasp is
//! established** (the end of the squeeze phase: the tracking and hold
//! phases), so the squeeze transient from the approach is not in them.
//!
//! Slip (ground truth, simulator only), per pad since that moment, taken
//! apart so that a pad rocking on its rim is not read as slip:
//! - **sliding**: the in-plane (pad x/y) displacement, in the pad's actual
//!   frame, of the box point that was under the pad's centre of pressure at
//!   the grasp — motion *at the contact*;
//! - **twist**: the box's rotation relative to the pad about the pad normal
//!   (the twist of the swing–twist decomposition of the relative rotation);
//! - **rocking**: the rest of that relative rotation (its swing: the pad face
//!   tilting against the box face, i.e. the pad rolling on its rim), and,
//!   separately, the change of the mount's tilt (the pad rocking on its
//!   mount, relative to the hand).
//!
//! The earlier single figure — the box frame's pose change relative to each
//! pad frame — is kept as `box_motion_in_pad`; it counts rocking (a rotation
//! about a rim contact 24 mm from the box frame's origin moves that origin)
//! as if it were slip.

use nalgebra::{Isometry3, Vector2};
use serde::Serialize;

use super::{Controller, Phase, RunObserver};
use crate::control::tracking::{Solution, Status};
pub use crate::math::swing_twist_z;
use crate::sensing::reading::PadReading;
use crate::sim::Truth;

/// One control period.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Sample {
    /// Target clock, s.
    pub t: f64,
    pub phase: &'static str,
    /// Measured (calibrated) normal forces, N, and their mean.
    pub force: [f64; 2],
    pub force_mean: f64,
    /// Force reference in effect, N.
    pub force_reference: f64,
    /// Measured CoP, pad frame, m (None below the contact threshold).
    pub cop: [Option<[f64; 2]>; 2],
    /// |CoP|, m.
    pub cop_distance: [Option<f64>; 2],
    /// Ground truth where known: contact normal forces (N), |CoP| (m),
    /// slip since the grasp (m, deg), box height and its planned height (m).
    pub true_force: Option<[f64; 2]>,
    pub true_cop_distance: Option<[Option<f64>; 2]>,
    pub slip_translation: Option<f64>,
    pub slip_rotation_deg: Option<f64>,
    pub box_z: Option<f64>,
    pub box_z_planned: Option<f64>,
    /// Controller state of the command sent this period: the squeeze
    /// offset (m, > 0 open), each pad's alignment step (rad), the live
    /// limit-surface requirement (N, hybrid, tracking), and whether the
    /// tracking QP met its hard rows.
    pub offset: f64,
    pub align_step: [f64; 2],
    pub live_requirement: Option<f64>,
    pub tracking_met: bool,
}

/// Mean, max and the fraction within the dead zone of a pad's |CoP|.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CopStats {
    pub mean_m: Option<f64>,
    pub max_m: Option<f64>,
    /// Fraction of periods (with a CoP) with |CoP| ≤ the dead zone.
    pub within_dead_zone: Option<f64>,
    /// Periods with a CoP reading.
    pub periods: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ForceStats {
    /// RMSE of the mean measured force against the reference, N.
    pub rmse: Option<f64>,
    pub max_abs_error: Option<f64>,
    pub mean_reference: Option<f64>,
    pub min_reference: Option<f64>,
    pub max_reference: Option<f64>,
    pub periods: usize,
}

/// The box frame's pose change relative to a pad's actual frame since the
/// grasp (the figure once reported as `slip`): includes the pad's rocking
/// on its rim.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BoxMotionStats {
    /// Largest translation / rotation of the box frame relative to a pad
    /// since the grasp, m / deg (the larger of the two pads).
    pub translation_max_m: f64,
    pub rotation_max_deg: f64,
    /// At the end of the run.
    pub translation_final_m: f64,
    pub rotation_final_deg: f64,
}

/// One pad's slip since the grasp, taken apart (module documentation).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PadSlip {
    /// Sliding of the contact point in the pad plane, m: largest, final.
    pub sliding_max_m: f64,
    pub sliding_final_m: f64,
    /// Twist of the box relative to the pad about the pad normal, deg.
    pub twist_max_deg: f64,
    pub twist_final_deg: f64,
    /// Rocking: tilt of the box face relative to the pad face, deg.
    pub rocking_max_deg: f64,
    pub rocking_final_deg: f64,
    /// Change of the mount's tilt (α, β) since the grasp, deg (norm).
    pub mount_tilt_change_max_deg: f64,
    /// Contact point at the grasp (the true CoP), pad frame, m.
    pub contact_point_m: [f64; 2],
}

/// Slip at the contacts (ground truth): both pads' figures and the larger
/// of the two.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SlipStats {
    /// Largest sliding at either contact, m.
    pub sliding_max_m: f64,
    /// Largest twist about either pad normal, deg.
    pub twist_max_deg: f64,
    /// Largest rocking of either pad on its rim, deg.
    pub rocking_max_deg: f64,
    /// Left, right.
    pub pads: [PadSlip; 2],
}

/// The slip figures of one pad at one instant against the grasp:
/// `(sliding m, twist rad, rocking rad)`. `rel0`, `rel`: the box pose in
/// the pad's frame at the grasp and now; `c0`: the contact point (pad
/// frame) at the grasp.
pub fn pad_slip(rel0: &Isometry3<f64>, rel: &Isometry3<f64>, c0: &Vector2<f64>) -> (f64, f64, f64) {
    // The box point under the contact at the grasp, box frame, and where
    // it is now in the pad frame.
    let x_box = rel0.inverse_transform_point(&nalgebra::Point3::new(c0.x, c0.y, 0.0));
    let p = rel * x_box;
    let sliding = (p.x - c0.x).hypot(p.y - c0.y);
    // Box rotation since the grasp, expressed in the pad frame.
    let dq = rel.rotation * rel0.rotation.inverse();
    let (twist, swing) = swing_twist_z(&dq);
    (sliding, twist, swing)
}

/// The metrics JSON.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Metrics {
    pub controller: &'static str,
    /// Target time at the end, s.
    pub duration: f64,
    /// Target time the grasp was established, s (None: never).
    pub grasp_time: Option<f64>,
    /// Target time of first contact (the mean force above ξ, the force
    /// loop's switch to f_d2), s.
    pub contact_time: Option<f64>,
    /// RMSE of the mean force against the reference from first contact to
    /// the end (includes the squeeze transient), N.
    pub force_rmse_after_contact: Option<f64>,
    /// CoP dead zone the `within_dead_zone` fractions use, m.
    pub cop_dead_zone: f64,
    pub force_after_grasp: ForceStats,
    /// Per pad, left then right, measured.
    pub cop_after_grasp: [CopStats; 2],
    /// Ground truth (simulator only).
    pub true_cop_after_grasp: Option<[CopStats; 2]>,
    /// Slip at the contacts: sliding, twist, rocking per pad (simulator).
    pub slip: Option<SlipStats>,
    /// The box frame's motion relative to the pads (simulator): includes
    /// rocking, so it is not a slip figure.
    pub box_motion_in_pad: Option<BoxMotionStats>,
    pub dropped: bool,
    pub dropped_at: Option<f64>,
    /// Tracking-QP nodes solved with the hard rows met / in least squares,
    /// and the largest hard residual.
    pub tracking_met: usize,
    pub tracking_least_squares: usize,
    pub tracking_max_hard_residual: f64,
    /// Nodes where a joint limit was active (the Clarabel path).
    pub tracking_limits_active: usize,
    /// The live limit-surface requirement's largest value, N (hybrid).
    pub max_live_requirement: Option<f64>,
    /// Largest squeeze offset closed beyond the plan (negative = squeezed
    /// in), m.
    pub min_offset: f64,
    pub error: Option<String>,
}

#[derive(Debug, Default, Clone)]
struct CopAcc {
    sum: f64,
    max: f64,
    within: usize,
    n: usize,
}

impl CopAcc {
    fn push(&mut self, d: f64, dz: f64) {
        self.sum += d;
        self.max = self.max.max(d);
        self.within += usize::from(d <= dz);
        self.n += 1;
    }

    fn stats(&self) -> CopStats {
        let some = self.n > 0;
        CopStats {
            mean_m: some.then(|| self.sum / self.n as f64),
            max_m: some.then_some(self.max),
            within_dead_zone: some.then(|| self.within as f64 / self.n as f64),
            periods: self.n,
        }
    }
}

/// What one control period's sample is taken from.
#[derive(Debug, Clone, Copy)]
pub struct Period<'a> {
    /// Target clock, s.
    pub t: f64,
    pub phase: Phase,
    /// The force loop has latched first contact.
    pub in_contact: bool,
    /// The pads' filtered readings.
    pub readings: &'a [PadReading; 2],
    /// The force reference, N.
    pub f_d: f64,
    /// Ground truth, where the target has it.
    pub truth: Option<&'a Truth>,
    /// The planned box pose (tracking and hold).
    pub box_node: Option<&'a Isometry3<f64>>,
}

/// Accumulates the metrics while the run goes.
#[derive(Debug, Clone)]
pub struct MetricsBuilder {
    controller: Controller,
    dead_zone: f64,
    t: f64,
    grasp_time: Option<f64>,
    contact_time: Option<f64>,
    c_sq: f64,
    c_n: usize,
    rel0: Option<[Isometry3<f64>; 2]>,
    contact0: [Vector2<f64>; 2],
    tilt0: [[f64; 2]; 2],
    f_sq: f64,
    f_max_err: f64,
    f_ref_sum: f64,
    f_ref_min: f64,
    f_ref_max: f64,
    f_n: usize,
    cop: [CopAcc; 2],
    true_cop: [CopAcc; 2],
    has_truth: bool,
    slip: Option<SlipStats>,
    motion: Option<BoxMotionStats>,
    dropped_at: Option<f64>,
    met: usize,
    ls: usize,
    max_res: f64,
    limits: usize,
    max_req: Option<f64>,
    min_offset: f64,
    last_control: (f64, [f64; 2], Option<f64>),
    last_met: bool,
}

fn relative(truth: &Truth) -> [Isometry3<f64>; 2] {
    [
        truth.pad_poses[0].inverse() * truth.box_pose,
        truth.pad_poses[1].inverse() * truth.box_pose,
    ]
}

impl MetricsBuilder {
    pub fn new(controller: Controller, dead_zone: f64) -> Self {
        Self {
            controller,
            dead_zone,
            t: 0.0,
            grasp_time: None,
            contact_time: None,
            c_sq: 0.0,
            c_n: 0,
            rel0: None,
            contact0: [Vector2::zeros(); 2],
            tilt0: [[0.0; 2]; 2],
            f_sq: 0.0,
            f_max_err: 0.0,
            f_ref_sum: 0.0,
            f_ref_min: f64::INFINITY,
            f_ref_max: 0.0,
            f_n: 0,
            cop: Default::default(),
            true_cop: Default::default(),
            has_truth: false,
            slip: None,
            motion: None,
            dropped_at: None,
            met: 0,
            ls: 0,
            max_res: 0.0,
            limits: 0,
            max_req: None,
            min_offset: f64::INFINITY,
            last_control: (0.0, [0.0; 2], None),
            last_met: true,
        }
    }

    pub fn grasp_established(&mut self, t: f64, truth: Option<&Truth>) {
        self.grasp_time = Some(t);
        self.rel0 = truth.map(relative);
        if let Some(tr) = truth {
            // The contact point: the true CoP, or the pad centre without
            // contact.
            self.contact0 = tr
                .cop
                .map(|c| c.map_or(Vector2::zeros(), |p| Vector2::new(p[0], p[1])));
            self.tilt0 = tr.mount_tilt;
        }
    }

    pub fn control(&mut self, _f_d: f64, f_req: Option<f64>, offset: f64, angles: [f64; 2]) {
        self.last_control = (offset, angles, f_req);
        if let Some(r) = f_req {
            self.max_req = Some(self.max_req.map_or(r, |m: f64| m.max(r)));
        }
        self.min_offset = self.min_offset.min(offset);
    }

    pub fn tracking(&mut self, sol: &Solution) {
        self.last_met = sol.status == Status::Met;
        match sol.status {
            Status::Met => self.met += 1,
            Status::LeastSquares => self.ls += 1,
        }
        self.max_res = self.max_res.max(sol.hard_residual);
        self.limits += usize::from(sol.limits_active);
    }

    pub fn dropped(&mut self, t: f64) {
        self.dropped_at = Some(t);
    }

    /// Record one period; returns its sample.
    pub fn sample(&mut self, p: &Period) -> Sample {
        self.t = p.t;
        let readings = p.readings;
        let f_mean = 0.5 * (readings[0].force + readings[1].force);
        let cop = readings.map(|r| r.cop.map(|c| [c.x, c.y]));
        let cop_distance = readings.map(|r| r.cop.map(|c| c.norm()));
        let after = self.grasp_time.is_some() && matches!(p.phase, Phase::Track | Phase::Hold);
        self.record_force(p, f_mean, &cop_distance, after);
        let mut s = Sample {
            t: p.t,
            phase: p.phase.name(),
            force: [readings[0].force, readings[1].force],
            force_mean: f_mean,
            force_reference: p.f_d,
            cop,
            cop_distance,
            true_force: None,
            true_cop_distance: None,
            slip_translation: None,
            slip_rotation_deg: None,
            box_z: None,
            box_z_planned: p.box_node.map(|b| b.translation.z),
            offset: self.last_control.0,
            align_step: self.last_control.1,
            live_requirement: self.last_control.2,
            tracking_met: self.last_met,
        };
        if let Some(tr) = p.truth {
            self.record_truth(tr, after, &mut s);
        }
        s
    }

    /// The force error (from the first contact, and after the grasp) and
    /// the measured CoP distances after the grasp.
    fn record_force(
        &mut self,
        p: &Period,
        f_mean: f64,
        cop_distance: &[Option<f64>; 2],
        after: bool,
    ) {
        if p.in_contact {
            if self.contact_time.is_none() {
                self.contact_time = Some(p.t);
            }
            let e = f_mean - p.f_d;
            self.c_sq += e * e;
            self.c_n += 1;
        }
        if after {
            let e = f_mean - p.f_d;
            self.f_sq += e * e;
            self.f_max_err = self.f_max_err.max(e.abs());
            self.f_ref_sum += p.f_d;
            self.f_ref_min = self.f_ref_min.min(p.f_d);
            self.f_ref_max = self.f_ref_max.max(p.f_d);
            self.f_n += 1;
            for (acc, d) in self.cop.iter_mut().zip(cop_distance) {
                if let Some(d) = *d {
                    acc.push(d, self.dead_zone);
                }
            }
        }
    }

    /// The ground truth's part of the sample: true forces, CoPs, box height
    /// and, once the grasp is established, the box's motion in the pads.
    fn record_truth(&mut self, tr: &Truth, after: bool, s: &mut Sample) {
        self.has_truth = true;
        let tcd = tr.cop.map(|c| c.map(|p| p[0].hypot(p[1])));
        s.true_force = Some(tr.normal_force);
        s.true_cop_distance = Some(tcd);
        s.box_z = Some(tr.box_pose.translation.z);
        if after {
            for (acc, d) in self.true_cop.iter_mut().zip(tcd) {
                if let Some(d) = d {
                    acc.push(d, self.dead_zone);
                }
            }
        }
        let Some(rel0) = self.rel0 else {
            return;
        };
        let rel = relative(tr);
        let mut tr_max = 0.0f64;
        let mut rot_max = 0.0f64;
        for i in 0..2 {
            let d = rel0[i].inverse() * rel[i];
            tr_max = tr_max.max(d.translation.vector.norm());
            rot_max = rot_max.max(d.rotation.angle().to_degrees());
        }
        s.slip_translation = Some(tr_max);
        s.slip_rotation_deg = Some(rot_max);
        let bm = self.motion.get_or_insert(BoxMotionStats {
            translation_max_m: 0.0,
            rotation_max_deg: 0.0,
            translation_final_m: 0.0,
            rotation_final_deg: 0.0,
        });
        bm.translation_max_m = bm.translation_max_m.max(tr_max);
        bm.rotation_max_deg = bm.rotation_max_deg.max(rot_max);
        bm.translation_final_m = tr_max;
        bm.rotation_final_deg = rot_max;
        self.record_slip(tr, &rel0, &rel);
    }

    /// Sliding at the contact point, twist and rocking per pad (from the
    /// box poses in the pad frames at the grasp, `rel0`, and now, `rel`).
    fn record_slip(&mut self, tr: &Truth, rel0: &[Isometry3<f64>; 2], rel: &[Isometry3<f64>; 2]) {
        let c0 = self.contact0;
        let sl = self.slip.get_or_insert_with(|| SlipStats {
            sliding_max_m: 0.0,
            twist_max_deg: 0.0,
            rocking_max_deg: 0.0,
            pads: std::array::from_fn(|i| PadSlip {
                sliding_max_m: 0.0,
                sliding_final_m: 0.0,
                twist_max_deg: 0.0,
                twist_final_deg: 0.0,
                rocking_max_deg: 0.0,
                rocking_final_deg: 0.0,
                mount_tilt_change_max_deg: 0.0,
                contact_point_m: [c0[i].x, c0[i].y],
            }),
        });
        for i in 0..2 {
            let (sliding, twist, rocking) = pad_slip(&rel0[i], &rel[i], &c0[i]);
            let (twist, rocking) = (twist.abs().to_degrees(), rocking.to_degrees());
            let dt = (tr.mount_tilt[i][0] - self.tilt0[i][0])
                .hypot(tr.mount_tilt[i][1] - self.tilt0[i][1])
                .to_degrees();
            let p = &mut sl.pads[i];
            p.sliding_max_m = p.sliding_max_m.max(sliding);
            p.twist_max_deg = p.twist_max_deg.max(twist);
            p.rocking_max_deg = p.rocking_max_deg.max(rocking);
            p.mount_tilt_change_max_deg = p.mount_tilt_change_max_deg.max(dt);
            p.sliding_final_m = sliding;
            p.twist_final_deg = twist;
            p.rocking_final_deg = rocking;
        }
        sl.sliding_max_m = sl.pads[0].sliding_max_m.max(sl.pads[1].sliding_max_m);
        sl.twist_max_deg = sl.pads[0].twist_max_deg.max(sl.pads[1].twist_max_deg);
        sl.rocking_max_deg = sl.pads[0].rocking_max_deg.max(sl.pads[1].rocking_max_deg);
    }

    pub fn finish(&self, error: Option<String>) -> Metrics {
        let some = self.f_n > 0;
        Metrics {
            controller: self.controller.name(),
            duration: self.t,
            grasp_time: self.grasp_time,
            contact_time: self.contact_time,
            force_rmse_after_contact: (self.c_n > 0).then(|| (self.c_sq / self.c_n as f64).sqrt()),
            cop_dead_zone: self.dead_zone,
            force_after_grasp: ForceStats {
                rmse: some.then(|| (self.f_sq / self.f_n as f64).sqrt()),
                max_abs_error: some.then_some(self.f_max_err),
                mean_reference: some.then(|| self.f_ref_sum / self.f_n as f64),
                min_reference: some.then_some(self.f_ref_min),
                max_reference: some.then_some(self.f_ref_max),
                periods: self.f_n,
            },
            cop_after_grasp: [self.cop[0].stats(), self.cop[1].stats()],
            true_cop_after_grasp: self
                .has_truth
                .then(|| [self.true_cop[0].stats(), self.true_cop[1].stats()]),
            slip: self.slip.clone(),
            box_motion_in_pad: self.motion.clone(),
            dropped: self.dropped_at.is_some(),
            dropped_at: self.dropped_at,
            tracking_met: self.met,
            tracking_least_squares: self.ls,
            tracking_max_hard_residual: self.max_res,
            tracking_limits_active: self.limits,
            max_live_requirement: self.max_req,
            min_offset: if self.min_offset.is_finite() {
                self.min_offset
            } else {
                0.0
            },
            error,
        }
    }
}

/// The metrics' events: the grasp (the slip and after-grasp windows start)
/// and a dropped or lost box. The per-period accounting is
/// [`MetricsBuilder::sample`], whose sample the other observers get.
impl RunObserver for MetricsBuilder {
    fn grasped(&mut self, t: f64, _squeeze: f64, truth: Option<&Truth>) {
        self.grasp_established(t, truth);
    }

    fn dropped(&mut self, t: f64) {
        self.dropped_at = Some(t);
    }
}
