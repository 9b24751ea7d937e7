//! `padgrip synth`: synthetic data built on the shared load-cell model.
//!
//! `padgrip synth calibration -o FILE [--seed N]` writes a calibration
//! recording CSV (docs/calibration.md); `padgrip synth wire -o FILE` writes
//! a byte stream of wire frames (docs/wire-format.md) for `sense --replay`.

use std::path::PathBuf;

use nalgebra::Vector2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::CliError;
use crate::io::write_atomic;
use crate::pad::PadGeometry;
use crate::sensing::model::{BiasKernel, GRAVITY, PadLoad, PadSensorModel, SensorParams};
use crate::sensing::session::{SessionSpec, generate};
use crate::sensing::wire::{Frame, encode};
use crate::sensing::{Side, recording};

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub what: What,
}

#[derive(Debug, clap::Subcommand)]
pub enum What {
    /// A calibration session: 19 holes x {0.2, 0.5, 1.0} kg on both pads.
    Calibration(CalibrationArgs),
    /// A wire byte stream of both pads under a slowly moving load.
    Wire(WireArgs),
}

#[derive(Debug, clap::Args)]
pub struct CalibrationArgs {
    /// Output CSV.
    #[arg(short, long)]
    pub output: PathBuf,
    /// RNG seed (ChaCha8).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Samples per (weight, hole) placement.
    #[arg(long, default_value_t = 40)]
    pub samples: usize,
    /// A perfect sensor (no gain/offset spread, linear, noiseless, no
    /// mounting error, no bias); counts are not rounded.
    #[arg(long)]
    pub perfect: bool,
    /// Load-path bias model: `clamped` (default; per-cell clamp terms,
    /// λ = 1, ℓ = 18.5 mm) or `softmax` (the earlier model, λ = 0.9,
    /// ℓ = 12 mm). See docs/calibration.md.
    #[arg(long, default_value = "clamped")]
    pub bias_kernel: String,
    /// Radius of the load cells' circle, m (default: the nominal pad's
    /// 0.017). When given, the recording's header states it
    /// (`# pad.load_cells.circle_radius: R`) so `calibrate` picks it up.
    #[arg(long)]
    pub cell_radius: Option<f64>,
    /// Unloaded blocks per pad: 1 = before the placements (default), K >= 2
    /// = before, after the last placement and K - 2 evenly in between.
    #[arg(long, default_value_t = 1)]
    pub tares: usize,
    /// Offset drift over the session, counts (warm-up curve, per-cell
    /// amplitude 0.5..1 times this with a random sign). Implies --times.
    #[arg(long, default_value_t = 0.0)]
    pub drift_counts: f64,
    /// Write a `t_s` column (80 SPS rows, 5 s to place each weight).
    #[arg(long)]
    pub times: bool,
    /// Write the unloaded rows to this file instead of the recording.
    #[arg(long)]
    pub tare_output: Option<PathBuf>,
    /// Write a held-out recording of off-grid loads to this file (recorded
    /// after the session, with its own tare block before and after).
    #[arg(long)]
    pub heldout_output: Option<PathBuf>,
    /// Off-grid placements per pad in the held-out recording.
    #[arg(long, default_value_t = 30)]
    pub heldout_loads: usize,
}

/// Upper bounds of the generator's counts (docs/calibration.md).
pub const MAX_SAMPLES_PER_PLACEMENT: usize = 10_000;
pub const MAX_TARES: usize = 100;
pub const MAX_HELDOUT_LOADS: usize = 10_000;
pub const MAX_DRIFT_COUNTS: f64 = 1e6;

#[derive(Debug, clap::Args)]
pub struct WireArgs {
    /// Output byte file.
    #[arg(short, long)]
    pub output: PathBuf,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Number of frames (at 85 Hz), at most 1 000 000 (3.3 h). The sensors
    /// are those of `synth calibration` with the same seed.
    #[arg(long, default_value_t = 850, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=1_000_000))]
    pub frames: usize,
    /// Load-path bias model, as for `synth calibration`.
    #[arg(long, default_value = "clamped")]
    pub bias_kernel: String,
}

/// Sensor parameters for a `--bias-kernel` name.
fn params_for(kernel: &str) -> Result<SensorParams, CliError> {
    match BiasKernel::from_name(kernel) {
        Some(BiasKernel::Clamped) => Ok(SensorParams::default()),
        Some(BiasKernel::Softmax) => Ok(SensorParams::softmax_bias()),
        None => Err(CliError::input(format!(
            "--bias-kernel: unknown kernel {kernel:?} (expected clamped or softmax)"
        ))),
    }
}

pub fn run(args: Args) -> Result<(), CliError> {
    match args.what {
        What::Calibration(a) => calibration(a),
        What::Wire(a) => wire(a),
    }
}

fn calibration(a: CalibrationArgs) -> Result<(), CliError> {
    check_calibration_args(&a)?;
    let mut geometry = PadGeometry::default();
    if let Some(r) = a.cell_radius {
        geometry.load_cells.circle_radius = r;
        geometry
            .validate()
            .map_err(|e| CliError::input(format!("--cell-radius: {e}")))?;
    }
    let biased = params_for(&a.bias_kernel)?;
    let spec = SessionSpec {
        samples_per_placement: a.samples,
        params: if a.perfect {
            SensorParams::perfect()
        } else {
            biased
        },
        tare_blocks: a.tares,
        drift_counts: a.drift_counts,
        times: a.times,
        heldout_loads: if a.heldout_output.is_some() {
            a.heldout_loads
        } else {
            0
        },
        ..SessionSpec::default()
    };
    let header = if a.cell_radius.is_some() {
        recording::HeaderGeometry {
            circle_radius: Some(geometry.load_cells.circle_radius),
            ..Default::default()
        }
    } else {
        recording::HeaderGeometry::default()
    };
    let (samples, heldout) = if a.perfect {
        (perfect_samples(&geometry, &spec)?, Vec::new())
    } else {
        let s = generate(&geometry, &spec, a.seed).map_err(CliError::input)?;
        (s.samples, s.heldout)
    };
    write_session(&a, &header, samples, heldout)
}

/// The outputs writable and the counts within their bounds; `--perfect`
/// alone.
fn check_calibration_args(a: &CalibrationArgs) -> Result<(), CliError> {
    for (flag, p) in [
        ("--output", Some(&a.output)),
        ("--tare-output", a.tare_output.as_ref()),
        ("--heldout-output", a.heldout_output.as_ref()),
    ] {
        if let Some(p) = p {
            crate::io::check_output(p, flag).map_err(CliError::input)?;
        }
    }
    if !(1..=MAX_SAMPLES_PER_PLACEMENT).contains(&a.samples) {
        return Err(CliError::input(format!(
            "--samples must be in [1, {MAX_SAMPLES_PER_PLACEMENT}], got {}",
            a.samples
        )));
    }
    if !(1..=MAX_TARES).contains(&a.tares) {
        return Err(CliError::input(format!(
            "--tares must be in [1, {MAX_TARES}], got {}",
            a.tares
        )));
    }
    if !(a.drift_counts.is_finite() && a.drift_counts.abs() <= MAX_DRIFT_COUNTS) {
        return Err(CliError::input(format!(
            "--drift-counts must be in [-{MAX_DRIFT_COUNTS}, {MAX_DRIFT_COUNTS}], got {}",
            a.drift_counts
        )));
    }
    if a.heldout_output.is_some() && !(1..=MAX_HELDOUT_LOADS).contains(&a.heldout_loads) {
        return Err(CliError::input(format!(
            "--heldout-loads must be in [1, {MAX_HELDOUT_LOADS}], got {}",
            a.heldout_loads
        )));
    }
    let extras = a.cell_radius.is_some()
        || a.tares != 1
        || a.drift_counts != 0.0
        || a.times
        || a.tare_output.is_some()
        || a.heldout_output.is_some();
    if a.perfect && extras {
        return Err(CliError::input(
            "--perfect writes the ideal session only: it takes none of --cell-radius, --tares, \
             --drift-counts, --times, --tare-output, --heldout-output",
        ));
    }
    Ok(())
}

/// Split off the unloaded rows (with `--tare-output`), render every file,
/// then write them.
fn write_session(
    a: &CalibrationArgs,
    header: &recording::HeaderGeometry,
    samples: Vec<recording::Sample>,
    heldout: Vec<recording::Sample>,
) -> Result<(), CliError> {
    let (samples, tare): (Vec<_>, Vec<_>) = match &a.tare_output {
        Some(_) => samples.into_iter().partition(|s| s.weight_kg > 0.0),
        None => (samples, Vec::new()),
    };
    // Render everything, then write.
    let mut files = vec![(
        &a.output,
        recording::to_csv_with(&samples, header),
        samples.len(),
    )];
    if let Some(p) = &a.tare_output {
        files.push((p, recording::to_csv_with(&tare, header), tare.len()));
    }
    if let Some(p) = &a.heldout_output {
        files.push((p, recording::to_csv_with(&heldout, header), heldout.len()));
    }
    for (p, text, n) in files {
        write_atomic(p, text.as_bytes())
            .map_err(|e| CliError::job(format!("writing {}: {e}", p.display())))?;
        eprintln!("wrote {n} samples to {}", p.display());
    }
    Ok(())
}

/// The perfect sensor's counts unrounded (rounding would add quantisation).
fn perfect_samples(
    g: &PadGeometry,
    spec: &SessionSpec,
) -> Result<Vec<recording::Sample>, CliError> {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let model = PadSensorModel::sample(g, &spec.params, &mut rng).map_err(CliError::input)?;
    let mut out = Vec::new();
    for side in Side::BOTH {
        let mut push = |w: f64, h: Vector2<f64>| {
            let load = PadLoad {
                normal_force: w * GRAVITY,
                cop: h,
            };
            let counts = model.ideal_counts(&model.cell_forces(&load));
            out.push(recording::Sample {
                line: 0,
                pad: side,
                weight_kg: w,
                hole: [h.x, h.y],
                counts,
                t_s: None,
            });
        };
        for _ in 0..spec.unloaded_samples.min(10) {
            push(0.0, Vector2::zeros());
        }
        for &w in &spec.weights_kg {
            for h in g.hole_positions() {
                push(w, h);
            }
        }
    }
    Ok(out)
}

fn wire(a: WireArgs) -> Result<(), CliError> {
    crate::io::check_output(&a.output, "--output").map_err(CliError::input)?;
    let g = PadGeometry::default();
    let sensors = crate::sensing::session::sensors(&g, &params_for(&a.bias_kernel)?, a.seed)
        .map_err(CliError::input)?;
    // Sample noise from its own stream (0), sensors as in the session.
    let mut rng = ChaCha8Rng::seed_from_u64(a.seed);
    let mut bytes = Vec::with_capacity(a.frames * crate::sensing::wire::FRAME_LEN);
    for k in 0..a.frames {
        let t = k as f64 / 85.0;
        // Squeeze ramps to 3 N over 2 s; the CoP circles 5 mm off-centre.
        let f = 3.0 * (t / 2.0).min(1.0);
        let cop = Vector2::new(0.005 * (0.5 * t).cos(), 0.005 * (0.5 * t).sin());
        let counts = sensors.each_ref().map(|s| {
            s.raw_counts(
                &PadLoad {
                    normal_force: f,
                    cop,
                },
                &mut rng,
            )
        });
        bytes.extend_from_slice(&encode(&Frame {
            seq: k as u16,
            fresh: 0x3F,
            counts,
        }));
    }
    write_atomic(&a.output, &bytes)
        .map_err(|e| CliError::job(format!("writing {}: {e}", a.output.display())))?;
    eprintln!("wrote {} frames to {}", a.frames, a.output.display());
    Ok(())
}
