//! Executor safety on the simulator: every fault stops the run with a clear
//! error, halts the target with stiffness released, and keeps the metrics.
//! A wrapper target injects the fault (silent pads, Ctrl-C) or the settings
//! make it (a low force ceiling).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use padgrip::exec::sim_target::{SimTarget, Support};
use padgrip::exec::target::{Observation, Target, TargetError};
use padgrip::exec::{self, Outcome, Retreat, RunError, Settings};
use padgrip::sim::Truth;

use crate::support::repo;

/// Forwards to the simulator; after `silence_after` s drops all pad
/// samples; after `interrupt_after` s raises the interrupt flag; records
/// halts.
struct Faulty {
    inner: SimTarget,
    silence_after: f64,
    interrupt_after: f64,
    /// After this, every cell reads 1e6 counts more (≈ 9 N per cell).
    spike_after: f64,
    interrupt: Arc<AtomicBool>,
    halts: Vec<bool>,
    commands_after_halt: usize,
}

impl Target for Faulty {
    fn name(&self) -> &str {
        "faulty sim"
    }
    fn joint_names(&self) -> &[String] {
        self.inner.joint_names()
    }
    fn begin(&mut self, q: &[f64]) -> Result<Observation, TargetError> {
        self.inner.begin(q)
    }
    fn command(&mut self, q: &[f64]) -> Result<(), TargetError> {
        if !self.halts.is_empty() {
            self.commands_after_halt += 1;
        }
        self.inner.command(q)
    }
    fn tick(&mut self, dt: f64) -> Result<Observation, TargetError> {
        let mut o = self.inner.tick(dt)?;
        if o.t > self.silence_after {
            o.pads = [Vec::new(), Vec::new()];
        }
        if o.t > self.spike_after {
            for pad in o.pads.iter_mut() {
                for smp in pad.iter_mut() {
                    smp.counts = smp.counts.map(|c| c + 1_000_000);
                }
            }
        }
        if o.t > self.interrupt_after {
            self.interrupt.store(true, Ordering::Relaxed);
        }
        Ok(o)
    }
    fn halt(&mut self, release: bool) -> Result<(), TargetError> {
        self.halts.push(release);
        self.inner.halt(release)
    }
    fn truth(&self) -> Option<Truth> {
        self.inner.truth()
    }
}

fn run(
    settings: Settings,
    silence_after: f64,
    interrupt_after: f64,
    spike_after: f64,
) -> (Outcome, Faulty) {
    let repo::SimSetup {
        robot,
        plan,
        scene,
        calibration: cal,
    } = repo::sim_setup("exp3_lift_vertical.plan.json", 1);
    let interrupt = Arc::new(AtomicBool::new(false));
    let mut target = Faulty {
        inner: SimTarget::new(
            robot.clone(),
            scene,
            plan.nodes[0].box_.to_isometry(),
            Support::Table,
        ),
        silence_after,
        interrupt_after,
        spike_after,
        interrupt: interrupt.clone(),
        halts: Vec::new(),
        commands_after_halt: 0,
    };
    let o = exec::execute(
        exec::Job {
            robot: &robot,
            plan: &plan,
            calibration: &cal,
            settings: &settings,
        },
        exec::RunIo::new(&mut target, &interrupt),
    )
    .unwrap();
    (o, target)
}

fn stopped(o: &Outcome, t: &Faulty, needle: &str) {
    let e = o.error.as_ref().expect("the run must fail").to_string();
    assert!(e.contains(needle), "{e}");
    assert_eq!(o.metrics.error.as_deref(), Some(e.as_str()));
    assert_eq!(t.halts, vec![true], "halted once, stiffness released");
    assert_eq!(t.commands_after_halt, 0, "nothing sent after the halt");
}

#[test]
fn silent_pads_trip_the_watchdog_after_three_periods() {
    let (o, t) = run(Settings::default(), 1.0, f64::INFINITY, f64::INFINITY);
    stopped(&o, &t, "watchdog");
    assert!(
        matches!(o.error, Some(RunError::Watchdog(_))),
        "{:?}",
        o.error
    );
    // Silent from t = 1 s: the trip comes 3 periods (35 ms) later, within
    // one more period for the phase of the 80 Hz samples.
    let end = o.samples.last().unwrap().t;
    assert!(
        end > 1.0 && end < 1.0 + 4.0 / 85.0 + 1e-9,
        "stopped at {end}"
    );
}

#[test]
fn the_force_ceiling_opens_and_stops() {
    // A load spike on both pads (≈ 27 N each) from t = 4 s, while tracking.
    let (o, t) = run(Settings::default(), f64::INFINITY, f64::INFINITY, 4.0);
    stopped(&o, &t, "ceiling");
    // The trip: the first period whose readings exceed 15 N, one or two
    // periods after the spike starts (the median filter needs 2 samples).
    let trip = o
        .samples
        .iter()
        .find(|s| s.force.iter().any(|f| *f > 15.0))
        .unwrap();
    assert!(
        trip.t > 4.0 && trip.t < 4.0 + 3.0 / 85.0 + 1e-9,
        "{}",
        trip.t
    );
    let e = o.error.as_ref().unwrap().to_string();
    assert!(e.contains("opened by 10 mm"), "{e}");
    assert!(
        matches!(
            o.error,
            Some(RunError::ForceCeiling {
                stop: Retreat::Opened { .. },
                ..
            })
        ),
        "{:?}",
        o.error
    );
    // The pads really opened: the true contact force of both pads is gone
    // by the end (ground truth, not the spiked readings).
    let end = t.inner.truth().unwrap();
    assert!(
        end.normal_force.iter().all(|f| *f < 0.05),
        "{:?}",
        end.normal_force
    );
}

#[test]
fn ctrl_c_stops_and_releases() {
    let (o, t) = run(Settings::default(), f64::INFINITY, 2.0, f64::INFINITY);
    stopped(&o, &t, "interrupted");
    assert!(
        matches!(
            o.error,
            Some(RunError::Target {
                source: TargetError::Interrupted,
                ..
            })
        ),
        "{:?}",
        o.error
    );
}

#[test]
fn a_run_without_faults_halts_once_at_the_end() {
    let (o, t) = run(
        Settings::default(),
        f64::INFINITY,
        f64::INFINITY,
        f64::INFINITY,
    );
    assert!(o.error.is_none(), "{:?}", o.error);
    assert_eq!(t.halts, vec![true]);
}
