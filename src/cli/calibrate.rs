//! `padgrip calibrate RECORDING.csv -o calibration.json [--plot FILE.svg]`:
//! fit both pads' load cells and CoP correction, print Table 1 (plus the
//! leave-one-hole-out CoP error), write the calibration and the plot.

use std::path::PathBuf;

use sha2::{Digest, Sha256};

use super::CliError;
use crate::io::write_atomic;
use crate::pad::PadGeometry;
use crate::sensing::calibrate::{FitSettings, fit, table};
use crate::sensing::{plot, recording};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Calibration recording (CSV, docs/calibration.md).
    pub recording: PathBuf,
    /// Output calibration JSON.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Write a Fig. 6b-like plot (SVG).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Polynomial terms per cell of the CoP correction (powers d^0..d^(terms-1)).
    #[arg(long, default_value_t = 3)]
    pub terms: usize,
    /// Contact threshold, N: below it a reading has no CoP.
    #[arg(long, default_value_t = crate::sensing::reading::DEFAULT_CONTACT_THRESHOLD)]
    pub contact_threshold: f64,
    /// Print the report as JSON instead of the table.
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: Args) -> Result<(), CliError> {
    let bytes = std::fs::read(&a.recording)
        .map_err(|e| CliError::input(format!("reading {}: {e}", a.recording.display())))?;
    let text = std::str::from_utf8(&bytes)
        .map_err(|e| CliError::input(format!("{}: not UTF-8 text: {e}", a.recording.display())))?;
    let samples = recording::parse(text)
        .map_err(|e| CliError::input(format!("{}: {e}", a.recording.display())))?;
    let geometry = PadGeometry::default();
    let settings = FitSettings {
        terms: a.terms,
        contact_threshold: a.contact_threshold,
    };
    let fit = fit(&samples, &geometry, &settings)
        .map_err(|e| CliError::input(format!("{}: {e}", a.recording.display())))?;
    let digest: String = Sha256::digest(&bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    let cal = fit.to_calibration(&digest);
    let mut json = serde_json::to_string_pretty(&cal).map_err(CliError::job)?;
    json.push('\n');
    // Render everything before writing anything.
    let svg = a.plot.as_ref().map(|_| plot::svg(&fit, geometry.radius));
    write_atomic(&a.output, json.as_bytes())
        .map_err(|e| CliError::job(format!("writing {}: {e}", a.output.display())))?;
    if let (Some(p), Some(svg)) = (&a.plot, svg) {
        write_atomic(p, svg.as_bytes())
            .map_err(|e| CliError::job(format!("writing {}: {e}", p.display())))?;
    }
    let mut text = String::new();
    if a.json {
        text = serde_json::to_string(&cal.report).map_err(CliError::job)?;
        text.push('\n');
    } else {
        text.push_str(&table(&fit));
        for side in crate::sensing::Side::BOTH {
            let r = &fit.pad(side).report;
            text += &format!(
                "{}: {} loaded + {} unloaded samples, {} holes; linearity residual per cell (N rms): {:.4} {:.4} {:.4}\n",
                side.name(),
                r.loaded_samples,
                r.unloaded_samples,
                r.holes,
                r.linearity_residual_n[0],
                r.linearity_residual_n[1],
                r.linearity_residual_n[2]
            );
        }
    }
    // A closed pipe (e.g. `| head`) is not an error of the fit.
    let _ = std::io::Write::write_all(&mut std::io::stdout(), text.as_bytes());
    Ok(())
}
