//! `padgrip calibrate apply CAL.json RECORDING.csv -o OUT.csv [--median N]
//! [--keep-offsets] [--robot CONFIG]`: read every row of a recording with a
//! calibration and write its force and raw/corrected CoP (no filtering
//! unless `--median` asks for it). With known loads (weight and hole
//! columns) it also prints the errors per pad.

use std::fmt::Write as _;
use std::path::PathBuf;

use super::CliError;
use super::calibrate::{describe, read_recording};
use crate::io::write_atomic;
use crate::pad::PadGeometry;
use crate::sensing::calibrate::{AppliedRow, apply, score};
use crate::sensing::reading::check_geometry;
use crate::sensing::recording::Recording;
use crate::sensing::{Calibration, Side};

/// Largest `--median` window, rows.
pub const MAX_MEDIAN: usize = 1001;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Calibration JSON (from `padgrip calibrate`).
    pub calibration: PathBuf,
    /// Recording to read (CSV as for `calibrate`; the weight and hole
    /// columns are optional here).
    pub recording: PathBuf,
    /// Output CSV: one row per input row.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Running median over this many consecutive rows of a pad, on the
    /// counts (1 = no filtering).
    #[arg(long, default_value_t = 1)]
    pub median: usize,
    /// Use the calibration's offsets even when the recording has unloaded
    /// rows (by default those re-tare the pads, as in the fit).
    #[arg(long)]
    pub keep_offsets: bool,
    /// Refuse unless the calibration was fitted for this robot's pads.
    #[arg(long)]
    pub robot: Option<PathBuf>,
}

/// The output columns.
pub const OUTPUT_COLUMNS: &str = "line,pad,force_n,cop_raw_x_m,cop_raw_y_m,cop_x_m,cop_y_m";

pub fn run(a: Args) -> Result<(), CliError> {
    if !(1..=MAX_MEDIAN).contains(&a.median) {
        return Err(CliError::input(format!(
            "--median must be in [1, {MAX_MEDIAN}], got {}",
            a.median
        )));
    }
    crate::io::check_output(&a.output, "--output").map_err(CliError::input)?;
    let cal = Calibration::load(&a.calibration).map_err(CliError::input)?;
    if let Some(p) = &a.robot {
        let cfg = crate::robot::RobotConfig::load(p).map_err(CliError::input)?;
        check_geometry(&cal, &cfg.pad)
            .map_err(|e| CliError::input(format!("{}: {e}", a.calibration.display())))?;
    }
    let (rec, _) = read_recording(&a.recording, false)?;
    check_header_geometry(&a, &cal, &rec)?;
    // Without weight columns no row is known to be unloaded: the
    // calibration's offsets are used.
    let keep = a.keep_offsets || !rec.has_truth;
    let rows = apply(&cal, &rec.samples, keep, a.median)
        .map_err(|e| CliError::input(format!("{}: {e}", a.recording.display())))?;
    let out = render(&rows, &rec);
    write_atomic(&a.output, out.as_bytes())
        .map_err(|e| CliError::job(format!("writing {}: {e}", a.output.display())))?;
    let mut msg = format!("wrote {} rows to {}", rows.len(), a.output.display());
    if rec.has_truth && a.median == 1 {
        let sc = score(&cal, &rec.samples, a.keep_offsets)
            .map_err(|e| CliError::input(format!("{}: {e}", a.recording.display())))?;
        for side in Side::BOTH {
            if let Some(p) = &sc[side.index()] {
                let r = &p.report;
                let _ = write!(
                    msg,
                    "\n{}: {} loaded rows, CoP {:.2} -> {:.2} mm (raw -> corrected), force {:.3} N (mean abs error); offsets from the {}",
                    side.name(),
                    r.loaded_samples,
                    r.cop_measured_mae_mm,
                    r.cop_corrected_mae_mm,
                    r.force_mae_n,
                    r.offsets
                );
            }
        }
    }
    eprintln!("{msg}");
    Ok(())
}

/// A recording that states its pad geometry must match the calibration's.
fn check_header_geometry(a: &Args, cal: &Calibration, rec: &Recording) -> Result<(), CliError> {
    if rec.header.is_empty() {
        return Ok(());
    }
    let mut g = PadGeometry::default();
    if let Some(cg) = &cal.geometry {
        g.radius = cg.radius;
        g.load_cells = cg.load_cells.clone();
    }
    if let Some(r) = rec.header.radius {
        g.radius = r;
    }
    if let Some(r) = rec.header.circle_radius {
        g.load_cells.circle_radius = r;
    }
    if let Some(r) = rec.header.first_angle_deg {
        g.load_cells.first_angle_deg = r;
    }
    check_geometry(cal, &g).map_err(|e| {
        CliError::input(format!(
            "{} (header: {}) vs {}: {e}",
            a.recording.display(),
            describe(&g),
            a.calibration.display()
        ))
    })
}

/// The output CSV: one row per input row.
fn render(rows: &[AppliedRow], rec: &Recording) -> String {
    let mut out = String::new();
    if rec.has_time {
        out.push_str("t_s,");
    }
    out.push_str(OUTPUT_COLUMNS);
    if rec.has_truth {
        out.push_str(",weight_kg,hole_x_m,hole_y_m");
    }
    out.push('\n');
    let opt = |v: Option<f64>| v.map_or(String::new(), |x| format!("{x:.7}"));
    for (r, s) in rows.iter().zip(&rec.samples) {
        if let Some(t) = r.t_s {
            let _ = write!(out, "{t},");
        }
        let _ = write!(
            out,
            "{},{},{:.6},{},{},{},{}",
            r.line,
            r.pad.name(),
            r.raw.force,
            opt(r.raw.cop.map(|p| p.x)),
            opt(r.raw.cop.map(|p| p.y)),
            opt(r.cop.map(|p| p.x)),
            opt(r.cop.map(|p| p.y)),
        );
        if rec.has_truth {
            let _ = write!(out, ",{},{},{}", s.weight_kg, s.hole[0], s.hole[1]);
        }
        out.push('\n');
    }
    out
}
