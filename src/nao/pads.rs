//! Where a robot target gets its raw pad samples: the serial receiver
//! (`docs/wire-format.md`) read by a background thread, or an in-memory
//! replay for tests.
//!
//! Times: a [`PadSource`] is started with the target clock's origin (the
//! `Instant` of `Target::begin`) and stamps every sample in µs since that
//! origin. The serial source stamps a frame with the monotonic clock
//! (`Instant::now()`) right after the read that completed it.

use std::io::Read;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, TryRecvError, channel};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crate::exec::target::{PadSample, TargetError};
use crate::pad::Side;
use crate::sensing::wire::{Decoder, DecoderStats, Frame};

/// A stream of raw pad samples.
pub trait PadSource: Send {
    /// Start stamping samples against `origin`; samples that arrived
    /// before it are discarded. Called once, by `Target::begin`.
    fn start(&mut self, origin: Instant) -> Result<(), TargetError>;

    /// Samples that arrived since the previous poll, oldest first
    /// (non-decreasing `t_us` per side).
    fn poll(&mut self) -> Result<Vec<(Side, PadSample)>, TargetError>;
}

fn micros_since(origin: Instant, at: Instant) -> u64 {
    u64::try_from(at.saturating_duration_since(origin).as_micros()).unwrap_or(u64::MAX)
}

/// The samples one wire frame yields: a pad's sample is emitted when at
/// least one of its three cells is a fresh conversion (bits `3·pad ..
/// 3·pad+2` of `fresh`), so a stalled pad falls silent instead of
/// repeating its last counts forever.
pub fn frame_samples(frame: &Frame, t_us: u64) -> impl Iterator<Item = (Side, PadSample)> + '_ {
    Side::BOTH.into_iter().filter_map(move |side| {
        let k = side.index();
        (frame.fresh & (0b111 << (3 * k)) != 0).then_some((
            side,
            PadSample {
                t_us,
                counts: frame.counts[k],
            },
        ))
    })
}

enum Msg {
    Frame(Instant, Frame),
    Failed(String),
}

/// The pad receiver on a serial port (or any byte stream), decoded by a
/// background reader thread with [`Decoder`].
pub struct SerialPads {
    label: String,
    rx: Receiver<Msg>,
    stop: Arc<AtomicBool>,
    stats: Arc<Mutex<DecoderStats>>,
    origin: Option<Instant>,
    /// Frames received by `start` at or after the origin.
    pending: Vec<(Instant, Frame)>,
    failed: Option<String>,
}

/// Read timeout of the serial port: how often the reader thread checks
/// whether it should stop. Two frame periods at 85 Hz.
const SERIAL_READ_TIMEOUT: Duration = Duration::from_millis(25);

impl SerialPads {
    /// Open the receiver's serial port (8N1, `baud`, 115 200 for the
    /// paper's Arduino Mega) and start reading.
    pub fn open(port: &str, baud: u32) -> Result<Self, TargetError> {
        let sp = serialport::new(port, baud)
            .timeout(SERIAL_READ_TIMEOUT)
            .open()
            .map_err(|e| TargetError::Connection(format!("opening serial port {port}: {e}")))?;
        Ok(Self::from_reader(sp, port))
    }

    /// Read frames from any byte stream (a pipe or socket in tests). A read
    /// that times out is retried; end of stream or a read error makes every
    /// later [`PadSource::poll`] fail with `TargetError::Connection`.
    pub fn from_reader(mut reader: impl Read + Send + 'static, label: &str) -> Self {
        let (tx, rx) = channel();
        let stop = Arc::new(AtomicBool::new(false));
        let stats = Arc::new(Mutex::new(DecoderStats::default()));
        let (stop_t, stats_t) = (stop.clone(), stats.clone());
        std::thread::spawn(move || {
            let mut decoder = Decoder::new();
            let mut buf = [0u8; 1024];
            let mut frames = Vec::new();
            while !stop_t.load(Ordering::Relaxed) {
                match reader.read(&mut buf) {
                    Ok(0) => {
                        let _ = tx.send(Msg::Failed("end of stream".into()));
                        return;
                    }
                    Ok(n) => {
                        let at = Instant::now();
                        decoder.feed(&buf[..n], |f| frames.push(f));
                        if let Ok(mut s) = stats_t.lock() {
                            *s = decoder.stats();
                        }
                        for f in frames.drain(..) {
                            if tx.send(Msg::Frame(at, f)).is_err() {
                                return;
                            }
                        }
                    }
                    Err(e)
                        if matches!(
                            e.kind(),
                            std::io::ErrorKind::TimedOut
                                | std::io::ErrorKind::WouldBlock
                                | std::io::ErrorKind::Interrupted
                        ) => {}
                    Err(e) => {
                        let _ = tx.send(Msg::Failed(e.to_string()));
                        return;
                    }
                }
            }
        });
        Self {
            label: label.to_string(),
            rx,
            stop,
            stats,
            origin: None,
            pending: Vec::new(),
            failed: None,
        }
    }

    /// Decoder counters so far (frames, CRC failures, gaps, ...).
    pub fn stats(&self) -> DecoderStats {
        self.stats.lock().map(|s| *s).unwrap_or_default()
    }

    fn fail(&mut self, why: String) -> TargetError {
        let e = TargetError::Connection(format!("pad receiver {}: {why}", self.label));
        self.failed = Some(why);
        e
    }
}

impl Drop for SerialPads {
    fn drop(&mut self) {
        // The thread exits after its current read returns (at most the
        // serial read timeout for a port).
        self.stop.store(true, Ordering::Relaxed);
    }
}

impl PadSource for SerialPads {
    fn start(&mut self, origin: Instant) -> Result<(), TargetError> {
        self.origin = Some(origin);
        // Discard what arrived before the origin.
        loop {
            match self.rx.try_recv() {
                Ok(Msg::Frame(at, _)) if at < origin => {}
                Ok(Msg::Frame(at, f)) => self.pending.push((at, f)),
                Ok(Msg::Failed(why)) => return Err(self.fail(why)),
                Err(TryRecvError::Empty) => return Ok(()),
                Err(TryRecvError::Disconnected) => {
                    return Err(self.fail("reader thread ended".into()));
                }
            }
        }
    }

    fn poll(&mut self) -> Result<Vec<(Side, PadSample)>, TargetError> {
        if let Some(why) = &self.failed {
            return Err(TargetError::Connection(format!(
                "pad receiver {}: {why}",
                self.label
            )));
        }
        let origin = self.origin.ok_or_else(|| {
            TargetError::Connection(format!("pad receiver {}: polled before start", self.label))
        })?;
        let mut out: Vec<(Side, PadSample)> = Vec::new();
        for (at, f) in std::mem::take(&mut self.pending) {
            out.extend(frame_samples(&f, micros_since(origin, at)));
        }
        loop {
            match self.rx.try_recv() {
                Ok(Msg::Frame(at, f)) => out.extend(frame_samples(&f, micros_since(origin, at))),
                Ok(Msg::Failed(why)) => return Err(self.fail(why)),
                Err(TryRecvError::Empty) => return Ok(out),
                Err(TryRecvError::Disconnected) => {
                    return Err(self.fail("reader thread ended".into()));
                }
            }
        }
    }
}

/// Recorded pad samples played back in memory.
#[derive(Debug, Clone)]
pub struct ReplayPads {
    mode: ReplayMode,
    origin: Option<Instant>,
}

#[derive(Debug, Clone)]
enum ReplayMode {
    /// One batch per poll (the first poll is `begin`'s observation).
    PerPoll {
        batches: Vec<Vec<(Side, PadSample)>>,
        next: usize,
    },
    /// Samples released when the wall clock since `start` passes their
    /// `t_us`.
    Timed {
        samples: Vec<(Side, PadSample)>,
        next: usize,
    },
}

impl ReplayPads {
    /// Poll `k` returns `batches[k]` (then nothing): deterministic, for
    /// tests that must see the same samples in the same control periods as
    /// a simulator run. The target polls once in `begin` and once per
    /// `tick`.
    pub fn per_poll(batches: Vec<Vec<(Side, PadSample)>>) -> Self {
        Self {
            mode: ReplayMode::PerPoll { batches, next: 0 },
            origin: None,
        }
    }

    /// Each sample is released by the first poll at least `t_us` after
    /// `start` (real time); samples are sorted by `t_us` (stable).
    pub fn timed(mut samples: Vec<(Side, PadSample)>) -> Self {
        samples.sort_by_key(|(_, s)| s.t_us);
        Self {
            mode: ReplayMode::Timed { samples, next: 0 },
            origin: None,
        }
    }

    /// A recorded wire byte stream (`padgrip sense`/`synth wire` format)
    /// replayed in real time, frame `i` at `i / rate_hz` s.
    pub fn from_wire(bytes: &[u8], rate_hz: f64) -> Result<Self, TargetError> {
        if !(rate_hz.is_finite() && rate_hz > 0.0) {
            return Err(TargetError::Connection(format!(
                "pad replay rate must be > 0 Hz, got {rate_hz}"
            )));
        }
        let mut frames = Vec::new();
        Decoder::new().feed(bytes, |f| frames.push(f));
        let samples = frames
            .iter()
            .enumerate()
            .flat_map(|(i, f)| {
                let t_us = (i as f64 / rate_hz * 1e6).round() as u64;
                frame_samples(f, t_us).collect::<Vec<_>>()
            })
            .collect();
        Ok(Self::timed(samples))
    }
}

impl PadSource for ReplayPads {
    fn start(&mut self, origin: Instant) -> Result<(), TargetError> {
        self.origin = Some(origin);
        Ok(())
    }

    fn poll(&mut self) -> Result<Vec<(Side, PadSample)>, TargetError> {
        let origin = self
            .origin
            .ok_or_else(|| TargetError::Connection("pad replay polled before start".into()))?;
        Ok(match &mut self.mode {
            ReplayMode::PerPoll { batches, next } => {
                let b = batches.get(*next).cloned().unwrap_or_default();
                *next += 1;
                b
            }
            ReplayMode::Timed { samples, next } => {
                let now = micros_since(origin, Instant::now());
                let end = *next + samples[*next..].partition_point(|(_, s)| s.t_us <= now);
                let out = samples[*next..end].to_vec();
                *next = end;
                out
            }
        })
    }
}
