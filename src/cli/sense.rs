//! `padgrip sense`: stream both pads' force and CoP from the serial
//! receiver (`--port`) or a recorded byte file (`--replay`).

use std::io::{IsTerminal, Read, Write};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use super::CliError;
use crate::sensing::mcap_log::PadLog;
use crate::sensing::pipeline::{Output, Pipeline, PipelineSettings};
use crate::sensing::{Calibration, Side};

#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("source").required(true).args(["port", "replay"])))]
pub struct Args {
    /// Serial port of the receiver (e.g. /dev/ttyACM0).
    #[arg(long)]
    pub port: Option<String>,
    /// Baud rate.
    #[arg(long, default_value_t = 115_200)]
    pub baud: u32,
    /// Replay a recorded byte file instead of a port.
    #[arg(long)]
    pub replay: Option<PathBuf>,
    /// Calibration JSON (from `padgrip calibrate`); without it only counts are shown.
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// Robot configuration (e.g. robots/nao.yaml): refuse a calibration
    /// fitted for another pad geometry.
    #[arg(long, requires = "calibration")]
    pub robot: Option<PathBuf>,
    /// Log readings to an MCAP file (JSON messages, Foxglove-viewable).
    #[arg(long)]
    pub log: Option<PathBuf>,
    /// JSON lines on stdout instead of the human display.
    #[arg(long)]
    pub json: bool,
    /// Median window on the counts, samples.
    #[arg(long, default_value_t = 3)]
    pub median: usize,
    /// Keep every n-th sample.
    #[arg(long, default_value_t = 1)]
    pub decimate: usize,
    /// Frame rate used to time-stamp replayed frames, Hz.
    #[arg(long, default_value_t = 85.0)]
    pub rate_hz: f64,
    /// Stop after this many decoded frames.
    #[arg(long)]
    pub max_frames: Option<u64>,
}

/// Largest `--median` window, samples (the filter keeps the window).
pub const MAX_MEDIAN: usize = 255;
/// Largest `--decimate` factor.
pub const MAX_DECIMATE: usize = 1_000_000;

fn pad_json(out: &Output, side: Side) -> serde_json::Value {
    let k = side.index();
    let (force, cop) = match out.readings {
        Some(r) => (
            serde_json::json!(r[k].force),
            r[k].cop
                .map_or(serde_json::Value::Null, |p| serde_json::json!([p.x, p.y])),
        ),
        None => (serde_json::Value::Null, serde_json::Value::Null),
    };
    serde_json::json!({ "force": force, "cop": cop, "counts": out.counts[k] })
}

fn pad_line(out: &Output, side: Side) -> String {
    let k = side.index();
    let c = out.counts[k];
    let head = format!("{:<5} seq {:>5}", side.name(), out.seq);
    match out.readings {
        Some(r) => {
            let cop = match r[k].cop {
                Some(p) => format!("CoP ({:+6.2}, {:+6.2}) mm", p.x * 1e3, p.y * 1e3),
                None => "CoP   -- no contact --".to_string(),
            };
            format!("{head}  F {:7.3} N  {cop}", r[k].force)
        }
        None => format!(
            "{head}  counts {:>9.0} {:>9.0} {:>9.0}  (no calibration)",
            c[0], c[1], c[2]
        ),
    }
}

pub fn run(a: Args) -> Result<(), CliError> {
    check_args(&a)?;
    if let Some(p) = &a.log {
        crate::io::check_output(p, "--log").map_err(CliError::input)?;
    }
    let calibration = load_calibration(&a)?;
    let mut source = open_source(&a)?;
    let mut log = match &a.log {
        Some(p) => Some(PadLog::create(p).map_err(CliError::input)?),
        None => None,
    };
    let settings = PipelineSettings {
        median_window: a.median,
        decimate: a.decimate,
    };
    let mut pipeline = Pipeline::new(calibration, &settings);
    let stdout = std::io::stdout();
    let mut printer = Printer {
        tty: stdout.is_terminal() && !a.json,
        json: a.json,
        shown: false,
        w: std::io::BufWriter::new(stdout.lock()),
    };
    let mut sink = Sink {
        printer: &mut printer,
        log: log.as_mut(),
        err: None,
    };
    let processed = stream(&a, source.as_mut(), &mut pipeline, &mut sink);
    let err = sink.err;
    let _ = printer.w.flush();
    if let Some(e) = err {
        return Err(e);
    }
    if let Some(l) = log {
        l.finish().map_err(CliError::job)?;
    }
    let s = pipeline.stats();
    // The decoder works a read buffer at a time, so with --max-frames it may
    // have decoded frames past the last one shown: say both.
    eprintln!(
        "frames {processed} shown ({} decoded)  crc failures {}  sequence gaps {} ({} frames missing)  skipped bytes {}",
        s.frames, s.crc_failures, s.gaps, s.missing_frames, s.skipped_bytes
    );
    Ok(())
}

/// Where each decoded output goes: the log (when calibrated) and the
/// printer; `err` keeps the last failure.
struct Sink<'a, W: Write> {
    printer: &'a mut Printer<W>,
    log: Option<&'a mut PadLog>,
    err: Option<CliError>,
}

impl<W: Write> Sink<'_, W> {
    fn take(&mut self, out: &Output, t_ns: u64) {
        if let (Some(l), Some(r)) = (self.log.as_mut(), out.readings) {
            for side in Side::BOTH {
                let i = side.index();
                if let Err(e) = l.write(t_ns, side, out.seq, &r[i], &out.counts[i]) {
                    self.err = Some(CliError::job(e));
                }
            }
        }
        if let Err(e) = self.printer.show(out, t_ns) {
            self.err = Some(CliError::job(format!("writing output: {e}")));
        }
    }
}

/// Read the source through the pipeline into `sink` until it ends, fails,
/// or `--max-frames` frames were shown; the number shown.
fn stream<W: Write>(
    a: &Args,
    source: &mut dyn Read,
    pipeline: &mut Pipeline,
    sink: &mut Sink<'_, W>,
) -> u64 {
    let live = a.replay.is_none();
    let start = Instant::now();
    let mut buf = [0u8; 4096];
    let max = a.max_frames.unwrap_or(u64::MAX);
    let mut processed: u64 = 0;
    loop {
        let n = match read_chunk(source, &mut buf) {
            Ok(Some(0)) => break,
            Ok(Some(n)) => n,
            Ok(None) => continue,
            Err(e) => {
                sink.err = Some(e);
                break;
            }
        };
        let mut stop = false;
        pipeline.feed(&buf[..n], |out| {
            if stop || sink.err.is_some() {
                return;
            }
            processed += 1;
            if out.frame_index + 1 >= max {
                stop = true;
            }
            let t_ns = if live {
                start.elapsed().as_nanos() as u64
            } else {
                (out.frame_index as f64 / a.rate_hz * 1e9).round() as u64
            };
            sink.take(out, t_ns);
        });
        if stop || sink.err.is_some() {
            break;
        }
    }
    processed
}

/// One read from the source: `Some(0)` at its end, `None` when a serial
/// port's read timed out or was interrupted (read again).
fn read_chunk(source: &mut dyn Read, buf: &mut [u8]) -> Result<Option<usize>, CliError> {
    match source.read(buf) {
        Ok(n) => Ok(Some(n)),
        Err(e)
            if e.kind() == std::io::ErrorKind::TimedOut
                || e.kind() == std::io::ErrorKind::Interrupted =>
        {
            Ok(None)
        }
        Err(e) => Err(CliError::job(format!("reading input: {e}"))),
    }
}

/// The numeric options within their documented bounds (docs/limits.md).
fn check_args(a: &Args) -> Result<(), CliError> {
    if !(1..=MAX_MEDIAN).contains(&a.median) {
        return Err(CliError::input(format!(
            "--median must be in 1..={MAX_MEDIAN} samples, got {}",
            a.median
        )));
    }
    if !(1..=MAX_DECIMATE).contains(&a.decimate) {
        return Err(CliError::input(format!(
            "--decimate must be in 1..={MAX_DECIMATE}, got {}",
            a.decimate
        )));
    }
    if !(a.rate_hz.is_finite() && a.rate_hz > 0.0 && a.rate_hz <= 10_000.0) {
        return Err(CliError::input(format!(
            "--rate-hz must be in (0, 10000] Hz, got {}",
            a.rate_hz
        )));
    }
    Ok(())
}

/// `--calibration`, checked against `--robot`'s pad geometry when both are
/// given.
fn load_calibration(a: &Args) -> Result<Option<Calibration>, CliError> {
    let Some(p) = &a.calibration else {
        return Ok(None);
    };
    let cal = Calibration::load(p).map_err(CliError::input)?;
    if let Some(r) = &a.robot {
        let cfg = crate::robot::RobotConfig::load(r).map_err(CliError::input)?;
        crate::sensing::reading::check_geometry(&cal, &cfg.pad)
            .map_err(|e| CliError::input(format!("{}: {e}", p.display())))?;
    }
    Ok(Some(cal))
}

/// The recording to replay, or the receiver's serial port.
fn open_source(a: &Args) -> Result<Box<dyn Read>, CliError> {
    if let Some(p) = &a.replay {
        let f = std::fs::File::open(p)
            .map_err(|e| CliError::input(format!("opening {}: {e}", p.display())))?;
        return Ok(Box::new(f));
    }
    let port = a.port.as_deref().unwrap_or_default();
    let sp = serialport::new(port, a.baud)
        .timeout(Duration::from_millis(200))
        .open()
        .map_err(|e| CliError::input(format!("opening serial port {port}: {e}")))?;
    Ok(Box::new(sp))
}

/// Where the readings go: JSON lines, two lines redrawn in place on a
/// terminal, or two plain lines per frame.
struct Printer<W: Write> {
    w: W,
    tty: bool,
    json: bool,
    shown: bool,
}

impl<W: Write> Printer<W> {
    fn show(&mut self, out: &Output, t_ns: u64) -> std::io::Result<()> {
        let w = &mut self.w;
        if self.json {
            let v = serde_json::json!({
                "seq": out.seq,
                "t": t_ns as f64 * 1e-9,
                "left": pad_json(out, Side::Left),
                "right": pad_json(out, Side::Right),
            });
            writeln!(w, "{v}")
        } else if self.tty {
            let up = if self.shown { "\x1b[2F" } else { "" };
            self.shown = true;
            write!(
                w,
                "{up}\x1b[2K{}\n\x1b[2K{}\n",
                pad_line(out, Side::Left),
                pad_line(out, Side::Right)
            )
            .and_then(|_| w.flush())
        } else {
            writeln!(
                w,
                "{}\n{}",
                pad_line(out, Side::Left),
                pad_line(out, Side::Right)
            )
        }
    }
}
