//! [`NaoTarget`]: the executor's [`Target`] for a NAO reached through
//! `scripts/nao_bridge.py` (protocol in `docs/robot-protocol.md`) with pad
//! samples from a [`PadSource`].
//!
//! Sequence: [`NaoTarget::connect`] opens the TCP connection, exchanges
//! `hello` and refuses a robot whose joint names differ from the plan's
//! (nothing else has been sent then); `begin` turns stiffness on and reads
//! the first state; each `command` sends one `command` line; each `tick`
//! sleeps to the next period deadline, requests and reads the state and
//! drains the pads; `halt` sends `stop` and, with `release`, stiffness off.
//!
//! Timeouts: a state reply must arrive within `read_timeout` of the request
//! (default 3 control periods at 85 Hz = 35.3 ms), a write must complete
//! within `write_timeout` (same default). Connecting, `hello`, stiffness and
//! `stop` replies get `handshake_timeout` (2 s): they happen outside the
//! control loop and NAOqi may take a moment to switch stiffness.
//!
//! Not here (the executor's, for any target): joint and velocity clamps
//! before commands, the pad force ceiling, the pad-data watchdog. This
//! target only clamps to the limits the bridge announced, and exposes when
//! the last pad sample arrived.

use std::io::{ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpStream, ToSocketAddrs};
use std::time::{Duration, Instant};

use super::pads::PadSource;
use super::protocol::{self, MAX_LINE, Reply, Request};
use crate::check::{Invalid, ensure, invalid, rule};
use crate::exec::target::{Observation, PadSample, Target, TargetError};
use crate::pad::Side;

/// TCP port of `scripts/nao_bridge.py` when `HOST` has none (next to
/// NAOqi's own 9559).
pub const DEFAULT_PORT: u16 = 9560;

/// The executor's control rate, Hz (defined once, by the executor).
pub use crate::exec::CONTROL_RATE_HZ;

/// Control periods of bridge silence that end a run.
pub const SILENCE_PERIODS: f64 = 3.0;

/// Connection settings.
#[derive(Debug, Clone, PartialEq)]
pub struct NaoConfig {
    /// `HOST[:PORT]` of the bridge (IPv6 as `[::1]:9560`).
    pub addr: String,
    /// Control period, used to derive the defaults below and to check the
    /// bridge's heartbeat timeout, s.
    pub period: Duration,
    /// TCP connect timeout.
    pub connect_timeout: Duration,
    /// Wait for the hello, stiffness and stop replies.
    pub handshake_timeout: Duration,
    /// Wait for a state reply after its request (bridge silence).
    pub read_timeout: Duration,
    /// Wait for the socket to accept a line.
    pub write_timeout: Duration,
    /// ALMotion `fractionMaxSpeed` sent with every command, (0, 1]
    /// [1.0]. The executor's velocity clamp (`exec::Settings::speed_fraction`
    /// × the URDF velocity per period) is the speed limit and shapes the
    /// motion; ALMotion must be able to follow every clamped step within its
    /// period, as the simulator's servos do, or the force and alignment loops
    /// act on a plant that lags their commands: with 0.2 (≈ 1.5 rad/s for
    /// the shoulders and elbows) the squeeze of exp3 at 10° misalignment
    /// oscillated to the force ceiling or squeezed the box out in most
    /// rehearsals over the virtual NAO (docs/robot-protocol.md, "Rehearsal
    /// before a real robot").
    pub speed_fraction: f64,
    /// Sent in `hello`.
    pub client: String,
}

impl NaoConfig {
    /// Defaults for the 85 Hz control loop.
    pub fn new(addr: &str) -> Self {
        Self::with_period(addr, Duration::from_secs_f64(1.0 / CONTROL_RATE_HZ))
    }

    /// Defaults for another control period: read and write timeouts are
    /// [`SILENCE_PERIODS`] periods.
    pub fn with_period(addr: &str, period: Duration) -> Self {
        let silence = period.mul_f64(SILENCE_PERIODS);
        Self {
            addr: addr.to_string(),
            period,
            connect_timeout: Duration::from_secs(2),
            handshake_timeout: Duration::from_secs(2),
            read_timeout: silence,
            write_timeout: silence,
            speed_fraction: 1.0,
            client: format!("padgrip {}", env!("CARGO_PKG_VERSION")),
        }
    }

    fn check(&self) -> Result<(), Invalid> {
        for (name, d) in [
            ("period", self.period),
            ("connect_timeout", self.connect_timeout),
            ("handshake_timeout", self.handshake_timeout),
            ("read_timeout", self.read_timeout),
            ("write_timeout", self.write_timeout),
        ] {
            ensure(!d.is_zero(), || rule(name, "must be > 0").sentence())?;
        }
        ensure(
            self.speed_fraction > 0.0 && self.speed_fraction <= 1.0,
            || {
                invalid(
                    "speed_fraction",
                    "must be in (0, 1]".into(),
                    self.speed_fraction,
                )
                .sentence()
            },
        )
    }
}

/// Split `HOST[:PORT]` (default port [`DEFAULT_PORT`]).
pub fn parse_addr(addr: &str) -> Result<(String, u16), String> {
    let bad = || format!("bad bridge address {addr:?}: expected HOST[:PORT]");
    if addr.is_empty() {
        return Err(bad());
    }
    if let Ok(sa) = addr.parse::<SocketAddr>() {
        return Ok((sa.ip().to_string(), sa.port()));
    }
    if let Some(rest) = addr.strip_prefix('[') {
        let (host, tail) = rest.split_once(']').ok_or_else(bad)?;
        return match tail {
            "" => Ok((host.to_string(), DEFAULT_PORT)),
            t => {
                let port = t.strip_prefix(':').ok_or_else(bad)?;
                Ok((host.to_string(), port.parse().map_err(|_| bad())?))
            }
        };
    }
    match addr.rsplit_once(':') {
        // A bare IPv6 address has several colons and no port.
        Some((host, _)) if host.contains(':') => Ok((addr.to_string(), DEFAULT_PORT)),
        Some((host, port)) if !host.is_empty() => {
            Ok((host.to_string(), port.parse().map_err(|_| bad())?))
        }
        Some(_) => Err(bad()),
        None => Ok((addr.to_string(), DEFAULT_PORT)),
    }
}

/// What the bridge said in its `hello`.
#[derive(Debug, Clone, PartialEq)]
pub struct BridgeInfo {
    pub bridge: String,
    pub naoqi: String,
    pub joints: Vec<String>,
    /// `[lower, upper]` per joint, rad.
    pub limits: Option<Vec<[f64; 2]>>,
    /// Client silence after which the bridge releases stiffness, s.
    pub heartbeat_timeout: f64,
}

/// The NAO through its bridge.
pub struct NaoTarget {
    config: NaoConfig,
    info: BridgeInfo,
    writer: TcpStream,
    reader: TcpStream,
    rbuf: Vec<u8>,
    /// Drop bytes up to the next newline (after an over-long line).
    discarding: bool,
    /// The connection is known to be gone or unusable.
    dead: Option<String>,
    next_seq: u64,
    pads: Box<dyn PadSource>,
    origin: Option<Instant>,
    deadline: Option<Instant>,
    stiffness_may_be_on: bool,
    released: bool,
    last_bridge_t: Option<f64>,
    last_pad: [Option<u64>; 2],
    overruns: u64,
    last_command: Option<Vec<f64>>,
}

fn describe(line: &[u8]) -> String {
    const SHOW: usize = 80;
    let s = String::from_utf8_lossy(&line[..line.len().min(SHOW)]);
    let s = s.trim_end();
    if line.len() > SHOW {
        format!("{s:?}...")
    } else {
        format!("{s:?}")
    }
}

fn ms(d: Duration) -> String {
    format!("{:.1} ms", d.as_secs_f64() * 1e3)
}

/// Resolve the bridge's address and connect to the first address that
/// answers (the last failure when none does).
fn open_stream(config: &NaoConfig) -> Result<TcpStream, TargetError> {
    let (host, port) = parse_addr(&config.addr).map_err(TargetError::Connection)?;
    let addrs: Vec<SocketAddr> = (host.as_str(), port)
        .to_socket_addrs()
        .map_err(|e| TargetError::Connection(format!("resolving {}: {e}", config.addr)))?
        .collect();
    let mut last_err = format!("{} resolves to no address", config.addr);
    for a in &addrs {
        match TcpStream::connect_timeout(a, config.connect_timeout) {
            Ok(s) => return Ok(s),
            Err(e) => last_err = format!("connecting to bridge at {a}: {e}"),
        }
    }
    Err(TargetError::Connection(last_err))
}

impl NaoTarget {
    /// Connect to the bridge, exchange `hello` and check that the robot's
    /// joints are exactly `plan_joints` (same names, same order). Nothing
    /// but `hello` is sent before that check passes. Errors:
    /// `Connection` (address, connect), `Timeout` (no hello reply),
    /// `Protocol` (garbage, wrong version, bad limits), `Remote` (the
    /// bridge refused), `Refused` (other joint names), `Safety` (a bridge heartbeat
    /// timeout shorter than the control period).
    pub fn connect(
        config: NaoConfig,
        plan_joints: &[String],
        pads: Box<dyn PadSource>,
    ) -> Result<Self, TargetError> {
        config
            .check()
            .map_err(|e| TargetError::Connection(format!("bridge settings: {e}")))?;
        let writer = open_stream(&config)?;
        let io = |e: std::io::Error| TargetError::Connection(format!("bridge socket: {e}"));
        writer.set_nodelay(true).map_err(io)?;
        writer
            .set_write_timeout(Some(config.write_timeout))
            .map_err(io)?;
        let reader = writer.try_clone().map_err(io)?;
        let mut t = Self {
            info: BridgeInfo {
                bridge: String::new(),
                naoqi: String::new(),
                joints: Vec::new(),
                limits: None,
                heartbeat_timeout: 0.0,
            },
            writer,
            reader,
            rbuf: Vec::with_capacity(2 * MAX_LINE),
            discarding: false,
            dead: None,
            next_seq: 1,
            pads,
            origin: None,
            deadline: None,
            stiffness_may_be_on: false,
            released: false,
            last_bridge_t: None,
            last_pad: [None, None],
            overruns: 0,
            last_command: None,
            config,
        };
        t.hello()?;
        t.check_hello(plan_joints)?;
        Ok(t)
    }

    /// Send `hello` and keep the bridge's reply in `info`.
    fn hello(&mut self) -> Result<(), TargetError> {
        let seq = self.send(&Request::Hello {
            seq: 0,
            client: self.config.client.clone(),
        })?;
        let timeout = self.config.handshake_timeout;
        match self.await_reply(seq, "hello", timeout, false)? {
            Reply::Hello {
                bridge,
                naoqi,
                joints,
                limits,
                heartbeat_timeout,
                ..
            } => {
                self.info = BridgeInfo {
                    bridge,
                    naoqi,
                    joints,
                    limits,
                    heartbeat_timeout,
                };
                Ok(())
            }
            other => unreachable!("await_reply checked the kind: {other:?}"),
        }
    }

    fn check_hello(&self, plan_joints: &[String]) -> Result<(), TargetError> {
        let info = &self.info;
        if info.joints != plan_joints {
            let missing: Vec<&String> = plan_joints
                .iter()
                .filter(|j| !info.joints.contains(j))
                .collect();
            let extra: Vec<&String> = info
                .joints
                .iter()
                .filter(|j| !plan_joints.contains(j))
                .collect();
            let detail = if missing.is_empty() && extra.is_empty() {
                "same names in another order".to_string()
            } else {
                format!("not on the robot: {missing:?}; not in the plan: {extra:?}")
            };
            return Err(TargetError::Refused(format!(
                "refusing to move: the robot's joints {:?} differ from the plan's {:?} ({detail})",
                info.joints, plan_joints
            )));
        }
        if let Some(l) = &info.limits {
            if l.len() != info.joints.len() {
                return Err(TargetError::Protocol(format!(
                    "bridge hello has {} joint limits for {} joints",
                    l.len(),
                    info.joints.len()
                )));
            }
            if let Some((j, [lo, hi])) = info.joints.iter().zip(l).find(|(_, [lo, hi])| lo > hi) {
                return Err(TargetError::Protocol(format!(
                    "bridge hello: limits of {j} are [{lo}, {hi}] (lower > upper)"
                )));
            }
        }
        let period = self.config.period.as_secs_f64();
        if info.heartbeat_timeout <= period {
            return Err(TargetError::Safety(format!(
                "bridge releases stiffness after {} s of silence, not longer than the {} s control period",
                info.heartbeat_timeout, period
            )));
        }
        Ok(())
    }

    /// What the bridge announced.
    pub fn info(&self) -> &BridgeInfo {
        &self.info
    }

    pub fn config(&self) -> &NaoConfig {
        &self.config
    }

    /// Target-clock time, µs since `begin`, of the newest sample of a pad
    /// (`None` before the first one). The executor's pad watchdog compares
    /// it with the observation time.
    pub fn last_pad_sample_us(&self, side: Side) -> Option<u64> {
        self.last_pad[side.index()]
    }

    /// Bridge clock of the last state reply, s.
    pub fn last_bridge_time(&self) -> Option<f64> {
        self.last_bridge_t
    }

    /// Ticks that started more than one period late (the deadline was
    /// reset instead of trying to catch up).
    pub fn overruns(&self) -> u64 {
        self.overruns
    }

    /// The last command actually sent (after clamping to the bridge's
    /// limits), rad.
    pub fn last_command(&self) -> Option<&[f64]> {
        self.last_command.as_deref()
    }

    /// Seq the next request will carry.
    pub fn next_seq(&self) -> u64 {
        self.next_seq
    }

    /// Round trip a `heartbeat` (for idle moments outside the loop);
    /// returns the round-trip time.
    pub fn heartbeat(&mut self) -> Result<Duration, TargetError> {
        let t0 = Instant::now();
        let seq = self.send(&Request::Heartbeat { seq: 0 })?;
        self.await_reply(seq, "heartbeat", self.config.read_timeout, false)?;
        Ok(t0.elapsed())
    }

    fn mark_dead(&mut self, why: String) -> TargetError {
        self.dead = Some(why.clone());
        TargetError::Connection(why)
    }

    /// Give `req` the next seq, encode and write it; returns the seq.
    fn send(&mut self, req: &Request) -> Result<u64, TargetError> {
        if let Some(why) = &self.dead {
            return Err(TargetError::Connection(format!(
                "bridge connection unusable ({why})"
            )));
        }
        let seq = self.next_seq;
        let mut req = req.clone();
        match &mut req {
            Request::Hello { seq: s, .. }
            | Request::Stiffness { seq: s, .. }
            | Request::Command { seq: s, .. }
            | Request::State { seq: s }
            | Request::Heartbeat { seq: s }
            | Request::Stop { seq: s } => *s = seq,
        }
        let line = protocol::encode_request(&req)
            .map_err(|e| TargetError::Protocol(format!("encoding {}: {e}", req.kind())))?;
        self.next_seq += 1;
        match self.writer.write_all(line.as_bytes()) {
            Ok(()) => Ok(seq),
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                // A partial line may be in the socket: the stream is no
                // longer framed.
                self.dead = Some("a write timed out mid-line".into());
                Err(TargetError::Timeout(format!(
                    "bridge did not accept the {} request (seq {seq}) within {}",
                    req.kind(),
                    ms(self.config.write_timeout)
                )))
            }
            Err(e) => Err(self.mark_dead(format!(
                "sending {} (seq {seq}) to the bridge: {e}",
                req.kind()
            ))),
        }
    }

    /// Next complete line, waiting until `deadline`.
    fn read_line(&mut self, deadline: Instant, what: &str) -> Result<Vec<u8>, TargetError> {
        let mut tmp = [0u8; 4096];
        loop {
            if let Some(pos) = self.rbuf.iter().position(|&b| b == b'\n') {
                let line: Vec<u8> = self.rbuf.drain(..=pos).collect();
                if self.discarding {
                    self.discarding = false;
                    continue;
                }
                return Ok(line);
            }
            if self.rbuf.len() > MAX_LINE {
                let len = self.rbuf.len();
                self.rbuf.clear();
                self.discarding = true;
                return Err(TargetError::Protocol(format!(
                    "bridge sent a line longer than {MAX_LINE} bytes ({len} so far) while {what}"
                )));
            }
            if self.discarding {
                self.rbuf.clear();
            }
            if let Some(why) = &self.dead {
                return Err(TargetError::Connection(format!(
                    "bridge connection unusable ({why})"
                )));
            }
            let now = Instant::now();
            if now >= deadline {
                return Err(TargetError::Timeout(format!("bridge silent while {what}")));
            }
            let io = |e: std::io::Error| format!("bridge socket: {e}");
            if let Err(e) = self.reader.set_read_timeout(Some(deadline - now)) {
                return Err(self.mark_dead(io(e)));
            }
            match self.reader.read(&mut tmp) {
                Ok(0) => {
                    return Err(
                        self.mark_dead(format!("bridge closed the connection while {what}"))
                    );
                }
                Ok(n) => self.rbuf.extend_from_slice(&tmp[..n]),
                Err(e)
                    if matches!(
                        e.kind(),
                        ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted
                    ) => {}
                Err(e) => {
                    return Err(
                        self.mark_dead(format!("reading from the bridge while {what}: {e}"))
                    );
                }
            }
        }
    }

    /// Wait for the reply to request `seq` of type `kind`. With
    /// `skip_stale`, replies to earlier requests are dropped (used by
    /// `halt`, which may follow an error that left replies in flight);
    /// otherwise any other seq is a protocol error. An `error` reply is a
    /// `Remote` error.
    fn await_reply(
        &mut self,
        seq: u64,
        kind: &str,
        timeout: Duration,
        skip_stale: bool,
    ) -> Result<Reply, TargetError> {
        let deadline = Instant::now() + timeout;
        let what = format!("waiting {} for the {kind} reply to seq {seq}", ms(timeout));
        loop {
            let line = self.read_line(deadline, &what)?;
            let reply = protocol::decode_reply(&line).map_err(|e| {
                TargetError::Protocol(format!("bridge reply {}: {e}", describe(&line)))
            })?;
            let rseq = reply.seq();
            if let Some(r) = rseq
                && r >= self.next_seq
            {
                return Err(TargetError::Protocol(format!(
                    "bridge replied to seq {r}, which was never sent (last sent {})",
                    self.next_seq - 1
                )));
            }
            if skip_stale && rseq.is_some_and(|r| r < seq) {
                continue;
            }
            if let Reply::Error { code, message, .. } = &reply {
                let about = rseq.map_or("an unparseable request".to_string(), |r| {
                    format!("request seq {r}")
                });
                return Err(TargetError::Remote(format!(
                    "bridge error {code} ({about}): {message}"
                )));
            }
            if rseq != Some(seq) {
                return Err(TargetError::Protocol(format!(
                    "bridge {} reply carries seq {}, expected {seq} for {kind}: out of order or duplicated",
                    reply.kind(),
                    rseq.map_or("null".into(), |r| r.to_string())
                )));
            }
            if reply.kind() != kind {
                return Err(TargetError::Protocol(format!(
                    "bridge answered the {kind} request seq {seq} with a {} reply",
                    reply.kind()
                )));
            }
            return Ok(reply);
        }
    }

    fn set_stiffness(&mut self, on: bool) -> Result<(), TargetError> {
        let joints = self.info.joints.clone();
        if on {
            self.stiffness_may_be_on = true;
        }
        let seq = self.send(&Request::Stiffness {
            seq: 0,
            on,
            joints: joints.clone(),
        })?;
        match self.await_reply(seq, "stiffness", self.config.handshake_timeout, !on)? {
            Reply::Stiffness {
                on: r_on,
                joints: r_joints,
                ..
            } if r_on == on && r_joints == joints => Ok(()),
            other => Err(TargetError::Protocol(format!(
                "bridge confirmed another stiffness than requested (on {on}, {} joints): {other:?}",
                joints.len()
            ))),
        }
    }

    /// Request and read the measured joints; poll the pads.
    fn observe(&mut self) -> Result<Observation, TargetError> {
        let seq = self.send(&Request::State { seq: 0 })?;
        let reply = self.await_reply(seq, "state", self.config.read_timeout, false)?;
        let Reply::State { t: tb, q, .. } = reply else {
            unreachable!("await_reply checked the kind")
        };
        if q.len() != self.info.joints.len() {
            return Err(TargetError::Protocol(format!(
                "bridge state seq {seq} has {} joint values for {} joints",
                q.len(),
                self.info.joints.len()
            )));
        }
        if let Some(prev) = self.last_bridge_t
            && tb < prev
        {
            return Err(TargetError::Protocol(format!(
                "bridge clock went backwards ({prev} s, then {tb} s at seq {seq})"
            )));
        }
        self.last_bridge_t = Some(tb);
        let mut pads: [Vec<PadSample>; 2] = [Vec::new(), Vec::new()];
        for (side, s) in self.pads.poll()? {
            let k = side.index();
            self.last_pad[k] = Some(self.last_pad[k].map_or(s.t_us, |p| p.max(s.t_us)));
            pads[k].push(s);
        }
        let origin = self.origin.expect("observe after begin");
        Ok(Observation {
            t: origin.elapsed().as_secs_f64(),
            q,
            pads,
        })
    }

    fn clamp(&self, q: &[f64]) -> Vec<f64> {
        match &self.info.limits {
            Some(l) => q
                .iter()
                .zip(l)
                .map(|(&x, &[lo, hi])| x.clamp(lo, hi))
                .collect(),
            None => q.to_vec(),
        }
    }
}

impl Target for NaoTarget {
    fn name(&self) -> &str {
        "nao"
    }

    fn joint_names(&self) -> &[String] {
        &self.info.joints
    }

    fn begin(&mut self, q_start: &[f64]) -> Result<Observation, TargetError> {
        if self.origin.is_some() {
            return Err(TargetError::Safety("begin called twice".into()));
        }
        if q_start.len() != self.info.joints.len() || q_start.iter().any(|x| !x.is_finite()) {
            return Err(TargetError::Safety(format!(
                "start posture must be {} finite angles, got {:?}",
                self.info.joints.len(),
                q_start
            )));
        }
        self.set_stiffness(true)?;
        let origin = Instant::now();
        self.origin = Some(origin);
        self.deadline = Some(origin);
        self.pads.start(origin)?;
        self.observe()
    }

    fn command(&mut self, q: &[f64]) -> Result<(), TargetError> {
        if self.origin.is_none() {
            return Err(TargetError::Safety("command before begin".into()));
        }
        if self.released {
            return Err(TargetError::Safety(
                "command after stiffness was released".into(),
            ));
        }
        if q.len() != self.info.joints.len() {
            return Err(TargetError::Safety(format!(
                "command has {} joint values for {} joints",
                q.len(),
                self.info.joints.len()
            )));
        }
        if let Some((j, x)) = self.info.joints.iter().zip(q).find(|(_, x)| !x.is_finite()) {
            return Err(TargetError::Safety(format!("command for {j} is {x}")));
        }
        let q = self.clamp(q);
        self.send(&Request::Command {
            seq: 0,
            q: q.clone(),
            speed_fraction: self.config.speed_fraction,
        })?;
        self.last_command = Some(q);
        Ok(())
    }

    fn tick(&mut self, dt: f64) -> Result<Observation, TargetError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(TargetError::Safety(format!(
                "tick period must be > 0, got {dt}"
            )));
        }
        let Some(prev) = self.deadline else {
            return Err(TargetError::Safety("tick before begin".into()));
        };
        let step = Duration::from_secs_f64(dt);
        let mut deadline = prev + step;
        let now = Instant::now();
        if deadline + step < now {
            self.overruns += 1;
            deadline = now;
        }
        self.deadline = Some(deadline);
        if deadline > now {
            std::thread::sleep(deadline - now);
        }
        self.observe()
    }

    fn halt(&mut self, release: bool) -> Result<(), TargetError> {
        let timeout = self.config.handshake_timeout;
        let stop = self
            .send(&Request::Stop { seq: 0 })
            .and_then(|seq| self.await_reply(seq, "stop", timeout, true).map(|_| ()));
        let mut result = stop;
        if release && self.stiffness_may_be_on {
            self.released = true;
            let off = self.set_stiffness(false);
            if off.is_ok() {
                self.stiffness_may_be_on = false;
            }
            result = result.and(off);
        }
        result
    }
}
