//! The executor on the NAO target, end to end, without a robot: an
//! in-process fake bridge (a TCP server on 127.0.0.1 in a thread that
//! records every request line and plays back joint states,
//! `support/fake_bridge.rs`) stands in for `scripts/nao_bridge.py`.
//!
//! - The must-show of the robot issue: given the same pad readings, exp1's
//!   plan executed through `NaoTarget` and the bridge protocol sends exactly
//!   (bit for bit) the command sequence the simulator target gets.
//! - Faults through the `padgrip execute --target nao` CLI: pad data silent
//!   (watchdog), force ceiling, connection lost, garbage and out-of-order
//!   replies, a robot with other joint names. Each ends with a non-zero exit
//!   code, a message naming the cause, motion stopped (`stop`, stiffness
//!   off) where the connection allows it, and a closed, readable MCAP log.
//! - `--dry-run` prints one protocol `command` line per control period and
//!   never connects.

use std::io::ErrorKind;
use std::net::TcpListener;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use crate::support::cli::{Command, padgrip};
use padgrip::exec::sim_target::{SimTarget, Support};
use padgrip::exec::target::{Observation, PadSample, Target, TargetError};
use padgrip::exec::{self, Outcome, Settings};
use padgrip::nao::protocol::{self, Request};
use padgrip::nao::{NaoConfig, NaoTarget, ReplayPads};
use padgrip::pad::Side;
use padgrip::robot::Robot;
use padgrip::sensing::reading::Calibration;
use padgrip::sensing::wire::{Frame, encode};
use padgrip::sim::Truth;

use serde_json::Value;

use crate::support::fake_bridge;
use fake_bridge::{Fake, Fault, decode, kinds, spawn};

const PLAN: &str = "plans/exp1_horizontal.plan.json";
/// The CLI's simulator seed (its default) and so its bench calibration.
const SEED: u64 = 1;

use crate::support::repo;
use repo::{SimSetup as Setup, root};

/// exp1 on the default robot, with the scene and bench calibration the CLI
/// builds for `--seed 1`.
fn setup() -> Setup {
    repo::sim_setup(PLAN.trim_start_matches("plans/"), SEED)
}

/// A simulator run of exp1 (the box released once grasped, as the CLI's
/// `--support auto` does for a plan that does not lift), recording what
/// the target reported.
fn sim_run(s: &Setup) -> (Outcome, Recording<SimTarget>) {
    let mut rec = Recording {
        inner: SimTarget::new(
            s.robot.clone(),
            s.scene.clone(),
            s.plan.nodes[0].box_.to_isometry(),
            Support::Release,
        ),
        begin: None,
        ticks: Vec::new(),
    };
    let o = execute(s, &mut rec);
    (o, rec)
}

/// exp1 on `target` with the default settings, no log, no interrupt.
fn execute(s: &Setup, target: &mut dyn Target) -> Outcome {
    exec::execute(
        exec::Job {
            robot: &s.robot,
            plan: &s.plan,
            calibration: &s.calibration,
            settings: &Settings::default(),
        },
        exec::RunIo::new(target, &AtomicBool::new(false)),
    )
    .unwrap()
}

/// Forwards to a target and records every observation it reports.
struct Recording<T: Target> {
    inner: T,
    begin: Option<Observation>,
    ticks: Vec<Observation>,
}

impl<T: Target> Target for Recording<T> {
    fn name(&self) -> &str {
        self.inner.name()
    }
    fn joint_names(&self) -> &[String] {
        self.inner.joint_names()
    }
    fn begin(&mut self, q_start: &[f64]) -> Result<Observation, TargetError> {
        let o = self.inner.begin(q_start)?;
        self.begin = Some(o.clone());
        Ok(o)
    }
    fn command(&mut self, q: &[f64]) -> Result<(), TargetError> {
        self.inner.command(q)
    }
    fn tick(&mut self, dt: f64) -> Result<Observation, TargetError> {
        let o = self.inner.tick(dt)?;
        self.ticks.push(o.clone());
        Ok(o)
    }
    fn halt(&mut self, release: bool) -> Result<(), TargetError> {
        self.inner.halt(release)
    }
    fn truth(&self) -> Option<Truth> {
        self.inner.truth()
    }
    fn grasp_established(&mut self) {
        self.inner.grasp_established()
    }
}

/// An observation's pad samples as one `ReplayPads::per_poll` batch
/// (left's then right's; order within a side is kept, which is all
/// `NaoTarget` preserves).
fn batch(o: &Observation) -> Vec<(Side, PadSample)> {
    Side::BOTH
        .into_iter()
        .flat_map(|side| o.pads[side.index()].iter().map(move |s| (side, *s)))
        .collect()
}

fn commanded(reqs: &[Request]) -> Vec<Vec<f64>> {
    reqs.iter()
        .filter_map(|r| match r {
            Request::Command { q, .. } => Some(q.clone()),
            _ => None,
        })
        .collect()
}

fn bits(qs: &[Vec<f64>]) -> Vec<Vec<u64>> {
    qs.iter()
        .map(|q| q.iter().map(|x| x.to_bits()).collect())
        .collect()
}

fn limits(robot: &Robot) -> Vec<[f64; 2]> {
    robot
        .lower
        .iter()
        .zip(&robot.upper)
        .map(|(&lo, &hi)| [lo, hi])
        .collect()
}

// ------------------------------------------------------------- 1. end to end

/// The must-show: the same pad samples in the same control periods give
/// the same commands on the wire as in the simulator, bit for bit (the
/// protocol writes floats in shortest round-trip form; serde_json parses
/// them back exactly), with the same length.
#[test]
fn exp1_through_the_bridge_sends_the_simulator_commands_bit_for_bit() {
    let s = setup();
    let (sim, rec) = sim_run(&s);
    assert!(
        sim.error.is_none(),
        "the sim run must complete: {:?}",
        sim.error
    );
    for phase in ["squeeze", "track", "hold"] {
        assert!(
            sim.samples.iter().any(|x| x.phase == phase),
            "the sim run has a {phase} phase"
        );
    }
    let begin = rec.begin.clone().unwrap();
    assert_eq!(rec.ticks.len(), sim.commands.len(), "one tick per command");

    let mut batches = vec![batch(&begin)];
    batches.extend(rec.ticks.iter().map(batch));
    let n_samples: usize = batches.iter().map(Vec::len).sum();
    assert!(
        n_samples > rec.ticks.len(),
        "pads sampled: {n_samples} samples"
    );
    let mut states = vec![begin.q.clone()];
    states.extend(rec.ticks.iter().map(|o| o.q.clone()));
    let bridge = spawn(Fake {
        limits: Some(limits(&s.robot)),
        states: states.clone(),
        rest: begin.q.clone(),
        ..Fake::new(&s.plan.joints)
    });
    let mut config = NaoConfig::new(&bridge.addr);
    // The run's timing is real (85 Hz), but a late reply on a loaded test
    // machine must not end it: the commands do not depend on time.
    config.read_timeout = Duration::from_secs(2);
    config.write_timeout = Duration::from_secs(2);
    let mut nao = NaoTarget::connect(
        config,
        &s.plan.joints,
        Box::new(ReplayPads::per_poll(batches)),
    )
    .unwrap();
    let nao_out = execute(&s, &mut nao);
    drop(nao);
    let reqs = decode(&bridge.finish());
    assert!(nao_out.error.is_none(), "{:?}", nao_out.error);

    // The session: hello, stiffness on, begin's state, (command, state) per
    // period, stop, stiffness off; seq 1, 2, 3, ...
    let k = kinds(&reqs);
    let n = sim.commands.len();
    let mut want = vec!["hello", "stiffness", "state"];
    for _ in 0..n {
        want.extend(["command", "state"]);
    }
    want.extend(["stop", "stiffness"]);
    assert_eq!(k, want);
    let seqs: Vec<u64> = reqs.iter().map(Request::seq).collect();
    assert_eq!(seqs, (1..=reqs.len() as u64).collect::<Vec<_>>());
    assert!(
        matches!(&reqs[1], Request::Stiffness { on: true, joints, .. } if *joints == s.plan.joints)
    );
    assert!(matches!(
        reqs.last().unwrap(),
        Request::Stiffness { on: false, .. }
    ));

    let wire = commanded(&reqs);
    assert_eq!(wire.len(), n);
    assert_eq!(
        bits(&wire),
        bits(&sim.commands),
        "wire commands = sim commands"
    );
    assert_eq!(bits(&nao_out.commands), bits(&sim.commands));
    // And the executor measured the same forces in every period.
    assert_eq!(nao_out.samples.len(), sim.samples.len());
    for (a, b) in nao_out.samples.iter().zip(&sim.samples) {
        assert_eq!(a.phase, b.phase);
        assert_eq!(a.force.map(f64::to_bits), b.force.map(f64::to_bits));
    }
}

// ------------------------------------------------------------ 2. CLI faults

/// Counts that `cal` reads as `force` N on `side`, spread evenly over the
/// three cells (f = c·S + d per cell, rounded to whole counts).
fn counts_for(cal: &Calibration, side: Side, force: f64) -> [i32; 3] {
    let cells = &cal.pad(side).cells;
    std::array::from_fn(|i| ((force / 3.0 - cells[i].d) / cells[i].c).round() as i32)
}

/// A wire recording of `frames` frames, every count fresh.
fn wire(frames: usize, left: [i32; 3], right: [i32; 3]) -> Vec<u8> {
    (0..frames)
        .flat_map(|i| {
            encode(&Frame {
                seq: i as u16,
                fresh: 0x3F,
                counts: [left, right],
            })
        })
        .collect()
}

struct Run {
    code: Option<i32>,
    stderr: String,
    reqs: Vec<Request>,
    dir: crate::support::TempDir,
    log: PathBuf,
}

/// The files of a CLI run in a fresh temp dir (calibration, pad replay,
/// log path) and the `padgrip execute exp1 --target nao` command for a
/// bridge at `addr`.
fn cli_command(
    s: &Setup,
    pads: &[u8],
    addr: &str,
) -> (crate::support::TempDir, PathBuf, std::process::Command) {
    let dir = crate::support::tempdir().unwrap();
    let cal_path = dir.path().join("cal.json");
    std::fs::write(&cal_path, serde_json::to_string(&s.calibration).unwrap()).unwrap();
    let pads_path = dir.path().join("pads.bin");
    std::fs::write(&pads_path, pads).unwrap();
    let log = dir.path().join("run.mcap");
    let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_padgrip"));
    cmd.current_dir(root())
        .args(["execute", PLAN, "--target", "nao", "--robot", addr])
        .arg("--calibration")
        .arg(&cal_path)
        .arg("--pads-replay")
        .arg(&pads_path)
        .arg("--log")
        .arg(&log);
    (dir, log, cmd)
}

/// `padgrip execute exp1 --target nao` against `fake` with the pads of
/// `pads` (a wire recording replayed at 85 Hz) and the bench calibration.
fn cli_run(s: &Setup, fake: Fake, pads: &[u8]) -> Run {
    let bridge = spawn(fake);
    let (dir, log, cmd) = cli_command(s, pads, &bridge.addr);
    let out = Command::from_std(cmd)
        .timeout(Duration::from_secs(60))
        .output()
        .unwrap();
    let reqs = decode(&bridge.finish());
    Run {
        code: out.status.code(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
        reqs,
        dir,
        log,
    }
}

fn fake_for(s: &Setup, fault: Fault) -> Fake {
    Fake {
        limits: Some(limits(&s.robot)),
        // The robot stands at the plan's first posture.
        rest: s.plan.nodes[0].q.clone(),
        ..Fake::new(&s.plan.joints).fault(fault)
    }
}

/// The log is closed (summary readable, every message decodes), no
/// partial file is left, and its last `/events` are an `error` whose text
/// contains `cause`, then the metrics. Returns the `/pads/left` messages.
fn check_log(r: &Run, cause: &str) -> Vec<Value> {
    let bytes = std::fs::read(&r.log).unwrap_or_else(|e| panic!("{}: {e}", r.log.display()));
    let summary = mcap::Summary::read(&bytes)
        .expect("summary readable")
        .expect("log has a summary: closed");
    assert!(summary.channels.values().any(|c| c.topic == "/events"));
    let mut events = Vec::new();
    let mut pads_left = Vec::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.expect("every message decodes");
        let v: Value = serde_json::from_slice(&m.data).unwrap();
        match m.channel.topic.as_str() {
            "/events" => events.push(v),
            "/pads/left" => pads_left.push(v),
            _ => {}
        }
    }
    let ev: Vec<&str> = events.iter().map(|e| e["kind"].as_str().unwrap()).collect();
    assert_eq!(ev.first(), Some(&"begin"), "{ev:?}");
    assert_eq!(&ev[ev.len() - 2..], ["error", "metrics"], "{ev:?}");
    let text = events[ev.len() - 2]["text"].as_str().unwrap();
    assert!(text.contains(cause), "error event {text:?} names {cause:?}");
    let names: Vec<String> = std::fs::read_dir(r.dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(
        !names.iter().any(|n| n.ends_with(".partial")),
        "no partial log left: {names:?}"
    );
    pads_left
}

/// Motion stopped cleanly: the session began with hello and stiffness on,
/// ends with `stop` and stiffness off, and no command follows the stop.
fn check_stopped(r: &Run) {
    let k = kinds(&r.reqs);
    assert_eq!(&k[..3], ["hello", "stiffness", "state"], "{k:?}");
    assert_eq!(&k[k.len() - 2..], ["stop", "stiffness"], "{k:?}");
    assert!(matches!(
        r.reqs.last().unwrap(),
        Request::Stiffness { on: false, .. }
    ));
}

/// Pads go silent after 40 frames (0.47 s): the executor's watchdog stops
/// the run 3 control periods later.
#[test]
fn cli_pad_data_silent_trips_the_watchdog() {
    let s = setup();
    const FRAMES: usize = 40;
    let zero = |side| counts_for(&s.calibration, side, 0.0);
    let r = cli_run(
        &s,
        fake_for(&s, Fault::None),
        &wire(FRAMES, zero(Side::Left), zero(Side::Right)),
    );
    assert_eq!(r.code, Some(1), "{}", r.stderr);
    assert!(
        r.stderr
            .contains("watchdog: no left pad data for 3 control periods"),
        "{}",
        r.stderr
    );
    check_stopped(&r);
    let pads = check_log(&r, "watchdog");
    // Every period logged the samples it got: the replay's frames (less
    // those begin's observation took: 1 normally, up to 3 on a loaded
    // machine), then 3 silent periods; the 3rd trips the watchdog and is
    // logged too.
    let per: Vec<u64> = pads
        .iter()
        .map(|p| p["samples"].as_u64().unwrap())
        .collect();
    let total: u64 = per.iter().sum();
    assert!(
        (FRAMES as u64 - 3..=FRAMES as u64 - 1).contains(&total),
        "{total} samples logged in {per:?}"
    );
    assert_eq!(&per[per.len() - 3..], [0, 0, 0], "{per:?}");
    assert!(per[per.len() - 4] > 0, "{per:?}");
    assert_eq!(
        commanded(&r.reqs).len(),
        per.len(),
        "one command per logged period"
    );
}

/// The left pad reads 20 N from the first frame: above the 15 N ceiling
/// the executor opens the pads and stops after the first period.
#[test]
fn cli_force_above_the_ceiling_opens_and_stops() {
    let s = setup();
    let hot = counts_for(&s.calibration, Side::Left, 20.0);
    let f = s.calibration.pad(Side::Left).reading_i32(&hot).force;
    assert!((f - 20.0).abs() < 0.01 && f > 15.0, "{f}");
    let r = cli_run(
        &s,
        fake_for(&s, Fault::None),
        &wire(200, hot, counts_for(&s.calibration, Side::Right, 0.0)),
    );
    assert_eq!(r.code, Some(1), "{}", r.stderr);
    let msg = format!("left pad force {f:.2} N above the ceiling 15.00 N: opened by 10 mm in ");
    assert!(r.stderr.contains(&msg), "{msg} in {}", r.stderr);
    check_stopped(&r);
    let pads = check_log(&r, "ceiling");
    // One period ran, then the opening command was sent each period (the
    // fake robot follows it) until the arms were there, then the stop; one
    // command per logged period.
    let cmds = commanded(&r.reqs);
    assert!(pads.len() >= 2, "{}", pads.len());
    assert_eq!(cmds.len(), pads.len(), "{:?}", kinds(&r.reqs));
    // The opening commands move the arms monotonically toward one target.
    let last = cmds.last().unwrap();
    let dist = |q: &Vec<f64>| {
        q.iter()
            .zip(last)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    };
    for w in cmds[1..].windows(2) {
        assert!(dist(&w[1]) <= dist(&w[0]) + 1e-12);
    }
}

fn zero_pads(s: &Setup) -> Vec<u8> {
    wire(
        170,
        counts_for(&s.calibration, Side::Left, 0.0),
        counts_for(&s.calibration, Side::Right, 0.0),
    )
}

/// The bridge closes the socket after 10 commands: the run ends with a
/// connection error. The stop cannot reach a closed bridge (the real one
/// holds and releases the arms itself on a disconnect,
/// docs/robot-protocol.md); padgrip sends nothing more.
#[test]
fn cli_connection_lost_mid_plan() {
    let s = setup();
    let r = cli_run(
        &s,
        fake_for(&s, Fault::CloseAfterCommand(10)),
        &zero_pads(&s),
    );
    assert_eq!(r.code, Some(1), "{}", r.stderr);
    assert!(r.stderr.contains("nao target: connection:"), "{}", r.stderr);
    // EOF, or a reset (the fake closed with the state request unread), on
    // the read or on the write of that request.
    assert!(
        [
            "bridge closed the connection",
            "reading from the bridge",
            "to the bridge:"
        ]
        .iter()
        .any(|m| r.stderr.contains(m)),
        "{}",
        r.stderr
    );
    let k = kinds(&r.reqs);
    assert_eq!(commanded(&r.reqs).len(), 10, "{k:?}");
    assert_eq!(k.last(), Some(&"command"), "nothing after the close: {k:?}");
    check_log(&r, "connection");
}

/// A bridge fault from the 6th state request on: exit 1 with `needles` in
/// stderr, `log_cause` in the log's error event, then stop and stiffness
/// off still go out on the (framed, alive) connection; 5 commands were sent
/// (begin's state + 5 ticks; the 5th tick's reply was the fault).
fn bridge_fault(fault: Fault, needles: &[&str], log_cause: &str) {
    let s = setup();
    let r = cli_run(&s, fake_for(&s, fault), &zero_pads(&s));
    assert_eq!(r.code, Some(1), "{}", r.stderr);
    for n in needles {
        assert!(r.stderr.contains(n), "{n:?} in {}", r.stderr);
    }
    check_stopped(&r);
    check_log(&r, log_cause);
    assert_eq!(commanded(&r.reqs).len(), 5);
}

/// The 6th state reply is not JSON: protocol error.
#[test]
fn cli_garbage_reply_from_the_bridge() {
    bridge_fault(
        Fault::GarbageAtState(6),
        &["nao target: protocol: bridge reply", "garbage"],
        "bad JSON",
    );
}

/// The 6th state reply echoes the previous seq: out of order, refused.
#[test]
fn cli_out_of_order_reply_from_the_bridge() {
    bridge_fault(
        Fault::WrongSeqAtState(6),
        &["out of order or duplicated"],
        "out of order",
    );
}

/// The bridge stops answering state requests from the 6th on: after 3
/// control periods (35.3 ms) of silence the run ends with a timeout; stop
/// and stiffness off still go out (this bridge answers them).
#[test]
fn cli_bridge_silent_times_out() {
    bridge_fault(
        Fault::SilentFromState(6),
        &["nao target: timeout: bridge silent while waiting 35.3 ms for the state reply"],
        "bridge silent",
    );
}

/// A robot with LHand where the plan has LWristYaw: refused at hello, exit
/// 2, nothing but hello sent; the log (opened before connecting) is closed
/// with the refusal as its only event.
#[test]
fn cli_robot_with_other_joint_names_is_refused_before_motion() {
    let s = setup();
    let mut fake = fake_for(&s, Fault::None);
    let i = fake.joints.iter().position(|j| j == "LWristYaw").unwrap();
    fake.joints[i] = "LHand".into();
    let r = cli_run(&s, fake, &zero_pads(&s));
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(r.stderr.contains("refusing to move"), "{}", r.stderr);
    assert!(
        r.stderr.contains("LHand") && r.stderr.contains("LWristYaw"),
        "{}",
        r.stderr
    );
    assert_eq!(kinds(&r.reqs), ["hello"]);
    // The log is opened before connecting, so the refusal is in it: a
    // closed, readable file whose only event is the error.
    let bytes = std::fs::read(&r.log).expect("the log exists");
    mcap::Summary::read(&bytes)
        .expect("summary readable")
        .expect("closed");
    let events: Vec<Value> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == "/events")
        .map(|m| serde_json::from_slice(&m.data).unwrap())
        .collect();
    assert_eq!(events.len(), 1, "{events:?}");
    assert_eq!(events[0]["kind"], "error");
    assert!(
        events[0]["text"]
            .as_str()
            .unwrap()
            .contains("refusing to move")
    );
    let partial = std::fs::read_dir(r.dir.path()).unwrap().any(|e| {
        e.unwrap()
            .file_name()
            .to_string_lossy()
            .ends_with(".partial")
    });
    assert!(!partial, "no partial log left");
}

// ---------------------------------------------------------------- 3. dry run

/// `--dry-run` prints one protocol command line per control period (seq
/// 1, 2, 3, ...), the same commands the simulator run gets, exits 0 and
/// never connects to the `--robot` given.
#[test]
fn dry_run_prints_one_command_line_per_period_and_never_connects() {
    let s = setup();
    let (sim, _) = sim_run(&s);
    assert!(sim.error.is_none());
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap().to_string();
    let out = padgrip()
        .current_dir(root())
        .args(["execute", "-q", PLAN, "--target", "nao", "--dry-run"])
        .args(["--robot", &addr])
        .timeout(Duration::from_secs(60))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    let stdout = String::from_utf8(out.stdout).unwrap();
    let mut qs = Vec::new();
    for (k, line) in stdout.lines().enumerate() {
        match protocol::decode_request(line.as_bytes()) {
            Ok(Request::Command {
                seq,
                q,
                speed_fraction,
            }) => {
                assert_eq!(seq, k as u64 + 1, "{line}");
                assert_eq!(speed_fraction, NaoConfig::new("x").speed_fraction);
                assert_eq!(
                    protocol::render_command(seq, &q, speed_fraction).unwrap(),
                    format!("{line}\n"),
                    "canonical encoding"
                );
                qs.push(q);
            }
            other => panic!("line {}: {other:?}: {line}", k + 1),
        }
    }
    // One line per control period = per logged sample of the run.
    assert_eq!(qs.len(), sim.samples.len());
    assert_eq!(bits(&qs), bits(&sim.commands));
    listener.set_nonblocking(true).unwrap();
    match listener.accept() {
        Err(e) if e.kind() == ErrorKind::WouldBlock => {}
        other => panic!("dry run connected to the bridge: {other:?}"),
    }
}

/// Ctrl-C (SIGINT) mid-run: the executor stops at the next period, the
/// bridge gets `stop` and stiffness off, exit 1, the log is closed with an
/// `interrupted` error.
#[cfg(unix)]
#[test]
fn cli_ctrl_c_releases_stiffness_and_closes_the_log() {
    let s = setup();
    // 10 s of unloaded pads: the squeeze never reaches contact, so only the
    // interrupt can end the run before its 10 s timeout.
    let zero = |side| counts_for(&s.calibration, side, 0.0);
    let bridge = spawn(fake_for(&s, Fault::None));
    let (dir, log, mut cmd) = cli_command(
        &s,
        &wire(850, zero(Side::Left), zero(Side::Right)),
        &bridge.addr,
    );
    let child = cmd
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let killed = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("interrupted"), "{stderr}");
    let r = Run {
        code: out.status.code(),
        stderr,
        reqs: decode(&bridge.finish()),
        dir,
        log,
    };
    check_stopped(&r);
    check_log(&r, "interrupted");
    // Stopped within a second of the signal: at most 1.5 s + 1 s of periods.
    assert!(
        commanded(&r.reqs).len() < (2.5 * 85.0) as usize,
        "{}",
        commanded(&r.reqs).len()
    );
}
