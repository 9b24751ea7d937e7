//! `padgrip calibrate RECORDING.csv -o calibration.json [--robot CONFIG]
//! [--tare FILE]... [--heldout FILE] [--plot FILE.svg|.png]`: fit both
//! pads' load cells and CoP correction, print Table 1 (with the
//! leave-one-hole-out CoP error, and the scores on a held-out recording),
//! write the calibration and the plot. `padgrip calibrate apply` reads a
//! recording with a calibration (`calibrate_apply.rs`).

use std::path::{Path, PathBuf};

use crate::digest::sha256_hex;

use super::CliError;
use crate::io::write_atomic;
use crate::pad::PadGeometry;
use crate::sensing::calibrate::{CalibrationFit, FitSettings, PadScore, fit, score, table};
use crate::sensing::recording::{self, HeaderGeometry, Recording, Sample};
use crate::sensing::{Calibration, Side, plot};

#[derive(Debug, clap::Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct Args {
    #[command(subcommand)]
    pub action: Option<Action>,
    /// Calibration recording (CSV, docs/calibration.md).
    #[arg(required = true)]
    pub recording: Option<PathBuf>,
    /// Output calibration JSON.
    #[arg(short, long, required = true)]
    pub output: Option<PathBuf>,
    /// Robot configuration whose `pad` section gives the geometry (e.g.
    /// robots/nao.yaml). Without it: the recording's header, the flags
    /// below, or the nominal pad.
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// Radius of the load cells' circle, m.
    #[arg(long)]
    pub cell_radius: Option<f64>,
    /// Angle of cell 0 from the pad's +x axis, degrees.
    #[arg(long)]
    pub cell_angle_deg: Option<f64>,
    /// Contact-face radius of the pad, m.
    #[arg(long)]
    pub pad_radius: Option<f64>,
    /// A recording of unloaded rows (tare) to add to the session's; may be
    /// given several times. Same columns as the recording (a `t_s` column
    /// exactly when the recording has one).
    #[arg(long)]
    pub tare: Vec<PathBuf>,
    /// A separate recording of known loads to score the calibration on
    /// (held out: not used by the fit).
    #[arg(long)]
    pub heldout: Option<PathBuf>,
    /// Write a plot: SVG (Fig. 6b-like CoP map) or PNG (CoP error against
    /// the load's distance from the centre), by the file's extension.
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

#[derive(Debug, clap::Subcommand)]
pub enum Action {
    /// Read a recording with a calibration: per-row force, raw and corrected CoP (CSV).
    Apply(super::calibrate_apply::Args),
}

/// Largest recording file accepted, bytes.
pub const MAX_RECORDING_BYTES: u64 = 512 << 20;

/// Read and parse a recording; `truth` = weight and hole columns required.
pub fn read_recording(path: &Path, truth: bool) -> Result<(Recording, Vec<u8>), CliError> {
    let meta = std::fs::metadata(path)
        .map_err(|e| CliError::input(format!("reading {}: {e}", path.display())))?;
    if meta.len() > MAX_RECORDING_BYTES {
        return Err(CliError::input(format!(
            "{}: {} bytes is larger than the {} MiB a recording may have",
            path.display(),
            meta.len(),
            MAX_RECORDING_BYTES >> 20
        )));
    }
    let bytes = std::fs::read(path)
        .map_err(|e| CliError::input(format!("reading {}: {e}", path.display())))?;
    let text = std::str::from_utf8(&bytes)
        .map_err(|e| CliError::input(format!("{}: not UTF-8 text: {e}", path.display())))?;
    let rec = if truth {
        recording::parse_recording(text)
    } else {
        recording::parse_counts(text)
    }
    .map_err(|e| CliError::input(format!("{}: {e}", path.display())))?;
    Ok((rec, bytes))
}

/// Tolerance when comparing geometry values from different sources.
const AGREE_TOL: f64 = 1e-9;

/// The pad geometry of a calibration: the robot configuration's `pad`
/// section (`--robot`) or the nominal pad, with what the recording header
/// and the flags state laid over it. Every value stated by more than one
/// source must agree. Returns the geometry and where it came from.
pub fn resolve_geometry(
    robot: Option<&Path>,
    header: &HeaderGeometry,
    recording: &Path,
    flags: &HeaderGeometry,
) -> Result<(PadGeometry, String), CliError> {
    let mut g = PadGeometry::default();
    let mut from = Vec::new();
    let robot_stated = match robot {
        Some(p) => {
            let cfg = crate::robot::RobotConfig::load(p).map_err(CliError::input)?;
            cfg.pad
                .validate()
                .map_err(|e| CliError::input(format!("{}: {e}", p.display())))?;
            g = cfg.pad;
            from.push(format!("the pad section of {}", p.display()));
            HeaderGeometry::of(&g)
        }
        None => HeaderGeometry::default(),
    };
    let sources = [
        (
            format!(
                "--robot {}",
                robot.map(|p| p.display().to_string()).unwrap_or_default()
            ),
            robot_stated,
        ),
        (format!("the header of {}", recording.display()), *header),
        ("the command-line flag".to_string(), *flags),
    ];
    let keys = recording::HEADER_KEYS;
    for (k, key) in keys.iter().enumerate() {
        let stated: Vec<(&str, f64)> = sources
            .iter()
            .filter_map(|(name, h)| {
                let v = [h.radius, h.circle_radius, h.first_angle_deg][k];
                v.map(|v| (name.as_str(), v))
            })
            .collect();
        if let Some((first, v0)) = stated.first() {
            if let Some((other, v1)) = stated
                .iter()
                .skip(1)
                .find(|(_, v)| (v - v0).abs() > AGREE_TOL)
            {
                return Err(CliError::input(format!(
                    "{key}: {first} says {v0}, {other} says {v1}; they must agree (a calibration is for one pad geometry)"
                )));
            }
            match k {
                0 => g.radius = *v0,
                1 => g.load_cells.circle_radius = *v0,
                _ => g.load_cells.first_angle_deg = *v0,
            }
        }
    }
    if !header.is_empty() {
        from.push(format!("the header of {}", recording.display()));
    }
    if !flags.is_empty() {
        from.push("command-line flags".to_string());
    }
    g.validate().map_err(CliError::input)?;
    let src = if from.is_empty() {
        "the nominal pad: no --robot, header or flag".to_string()
    } else {
        from.join(", ")
    };
    Ok((g, src))
}

/// A further recording (tare or held-out) must not state another geometry.
fn check_header(path: &Path, header: &HeaderGeometry, g: &PadGeometry) -> Result<(), CliError> {
    let want = HeaderGeometry::of(g);
    let w = [want.radius, want.circle_radius, want.first_angle_deg];
    let h = [header.radius, header.circle_radius, header.first_angle_deg];
    for (k, key) in recording::HEADER_KEYS.iter().enumerate() {
        if let (Some(v), Some(x)) = (h[k], w[k])
            && (v - x).abs() > AGREE_TOL
        {
            return Err(CliError::input(format!(
                "{}: header {key} is {v}, the calibration's geometry has {x}",
                path.display()
            )));
        }
    }
    Ok(())
}

pub fn describe(g: &PadGeometry) -> String {
    format!(
        "{} load cells on a {:.3} mm circle, first at {}°, pad radius {:.3} mm",
        g.load_cells.count,
        g.load_cells.circle_radius * 1e3,
        g.load_cells.first_angle_deg,
        g.radius * 1e3
    )
}

fn heldout_table(scores: &[Option<PadScore>; 2]) -> String {
    let mut s =
        String::from("pad    CoP measured (mm)  CoP corrected (mm)  normal force (N)  samples\n");
    for side in Side::BOTH {
        match &scores[side.index()] {
            Some(p) => {
                let r = &p.report;
                s += &format!(
                    "{:<6} {:>17}  {:>18}  {:>16}  {:>7}\n",
                    side.name(),
                    format!(
                        "{:.2} ± {:.2}",
                        r.cop_measured_mae_mm, r.cop_measured_std_mm
                    ),
                    format!(
                        "{:.2} ± {:.2}",
                        r.cop_corrected_mae_mm, r.cop_corrected_std_mm
                    ),
                    format!("{:.3} ± {:.3}", r.force_mae_n, r.force_std_n),
                    r.loaded_samples
                );
            }
            None => s += &format!("{:<6} (no loaded rows)\n", side.name()),
        }
    }
    s
}

/// Render the plot by the file's extension: the CoP maps as SVG, the CoP
/// error charts as PNG.
fn render_plot(
    path: &Path,
    fit: &CalibrationFit,
    heldout: Option<&[Option<PadScore>; 2]>,
) -> Result<Vec<u8>, CliError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let bytes = match ext.as_deref() {
        Some("svg") => {
            let (w, h) = plot::COP_MAP_SIZE;
            let charts = plot::cop_maps(fit, fit.geometry.radius, heldout);
            crate::plot::stack_svg(&charts, w, h).map(String::into_bytes)
        }
        Some("png") => {
            let (w, h) = plot::ERROR_CHART_SIZE;
            crate::plot::stack_png(&plot::error_charts(fit, heldout), w, h)
        }
        _ => {
            return Err(CliError::input(format!(
                "--plot {}: the file must end in .svg or .png",
                path.display()
            )));
        }
    };
    bytes.map_err(CliError::job)
}

pub fn run(a: Args) -> Result<(), CliError> {
    if let Some(Action::Apply(x)) = a.action {
        return super::calibrate_apply::run(x);
    }
    let (Some(rec_path), Some(output)) = (a.recording.as_ref(), a.output.as_ref()) else {
        return Err(CliError::input("calibrate needs RECORDING and -o OUTPUT"));
    };
    // Output paths before any work (the plot's extension too).
    crate::io::check_output(output, "--output").map_err(CliError::input)?;
    if let Some(p) = &a.plot {
        crate::io::ImageFormat::from_path(p, "--plot").map_err(CliError::input)?;
        crate::io::check_output(p, "--plot").map_err(CliError::input)?;
    }
    let (rec, bytes) = read_recording(rec_path, true)?;
    let flags = HeaderGeometry {
        radius: a.pad_radius,
        circle_radius: a.cell_radius,
        first_angle_deg: a.cell_angle_deg,
    };
    let (geometry, geometry_source) =
        resolve_geometry(a.robot.as_deref(), &rec.header, rec_path, &flags)?;
    let mut samples = rec.samples;
    let tare_files = read_tares(&a.tare, rec.has_time, rec_path, &geometry, &mut samples)?;
    let settings = FitSettings {
        terms: a.terms,
        contact_threshold: a.contact_threshold,
    };
    let fit = fit(&samples, &geometry, &settings)
        .map_err(|e| CliError::input(format!("{}: {e}", rec_path.display())))?;
    let mut cal = fit.to_calibration(&sha256_hex(&bytes));
    // What `sense` and `execute` would refuse is not written either.
    cal.validate(&output.display().to_string()).map_err(|e| {
        CliError::job(format!(
            "{}: the fit is outside the allowed ranges: {e}",
            rec_path.display()
        ))
    })?;
    let heldout = match &a.heldout {
        Some(p) => Some(score_heldout(p, &cal, &geometry)?),
        None => None,
    };
    cal.report = report(&fit, &geometry_source, tare_files, heldout.as_ref());
    let mut json = serde_json::to_string_pretty(&cal).map_err(CliError::job)?;
    json.push('\n');
    // Render everything before writing anything.
    let scores = heldout.as_ref().map(|h| &h.2);
    let figure = match &a.plot {
        Some(p) => Some(render_plot(p, &fit, scores)?),
        None => None,
    };
    write_atomic(output, json.as_bytes())
        .map_err(|e| CliError::job(format!("writing {}: {e}", output.display())))?;
    if let (Some(p), Some(bytes)) = (&a.plot, figure) {
        write_atomic(p, &bytes)
            .map_err(|e| CliError::job(format!("writing {}: {e}", p.display())))?;
    }
    let text = if a.json {
        let mut t = serde_json::to_string(&cal.report).map_err(CliError::job)?;
        t.push('\n');
        t
    } else {
        summary(&fit, &geometry, &geometry_source, heldout.as_ref())
    };
    // A closed pipe (e.g. `| head`) is not an error of the fit.
    let _ = std::io::Write::write_all(&mut std::io::stdout(), text.as_bytes());
    Ok(())
}

/// A held-out recording scored with the new calibration: its path, digest
/// and per-pad scores.
type Heldout<'a> = (&'a PathBuf, String, [Option<PadScore>; 2]);

/// Read the `--tare` recordings into `samples` (unloaded rows only, with or
/// without times like the main recording); their file names and digests for
/// the report.
fn read_tares(
    tares: &[PathBuf],
    has_time: bool,
    rec_path: &Path,
    geometry: &PadGeometry,
    samples: &mut Vec<Sample>,
) -> Result<Vec<serde_json::Value>, CliError> {
    let mut tare_files = Vec::new();
    for p in tares {
        let (t, tb) = read_recording(p, true)?;
        check_header(p, &t.header, geometry)?;
        if t.has_time != has_time {
            return Err(CliError::input(format!(
                "--tare {}: {} t_s column but {} {}; give both times or neither",
                p.display(),
                if t.has_time { "has a" } else { "has no" },
                rec_path.display(),
                if has_time { "has one" } else { "has none" },
            )));
        }
        if let Some(s) = t.samples.iter().find(|s| s.weight_kg != 0.0) {
            return Err(CliError::input(format!(
                "--tare {}: line {}, column weight_kg: {} kg; a tare file holds unloaded rows only (weight_kg = 0)",
                p.display(),
                s.line,
                s.weight_kg
            )));
        }
        samples.extend(t.samples);
        tare_files.push(
            serde_json::json!({ "file": p.display().to_string(), "sha256": sha256_hex(&tb) }),
        );
    }
    Ok(tare_files)
}

/// Score `--heldout` with the new calibration; a recording without loaded
/// rows is refused.
fn score_heldout<'a>(
    p: &'a PathBuf,
    cal: &Calibration,
    geometry: &PadGeometry,
) -> Result<Heldout<'a>, CliError> {
    let (h, hb) = read_recording(p, true)?;
    check_header(p, &h.header, geometry)?;
    let sc = score(cal, &h.samples, false)
        .map_err(|e| CliError::input(format!("--heldout {}: {e}", p.display())))?;
    if sc.iter().all(Option::is_none) {
        return Err(CliError::input(format!(
            "--heldout {}: no loaded rows (weight_kg > 0) to score",
            p.display()
        )));
    }
    Ok((p, sha256_hex(&hb), sc))
}

/// The calibration file's report: per pad the session figures (in-sample
/// and leave-one-hole-out) and the held-out scores, and what each one is.
fn report(
    fit: &CalibrationFit,
    geometry_source: &str,
    tare_files: Vec<serde_json::Value>,
    heldout: Option<&Heldout>,
) -> serde_json::Value {
    let pad_report = |side: Side| {
        let mut v = serde_json::to_value(&fit.pad(side).report).unwrap_or_default();
        if let Some((_, _, sc)) = heldout {
            v["heldout"] = sc[side.index()]
                .as_ref()
                .map_or(serde_json::Value::Null, |p| {
                    serde_json::to_value(&p.report).unwrap_or_default()
                });
        }
        v
    };
    let mut report = serde_json::json!({
        "geometry_source": geometry_source,
        "figures": {
            "cop_measured": "raw CoP error on the session's own loaded rows",
            "cop_corrected": "corrected CoP error on the session's own loaded rows (in-sample)",
            "cop_loho": "leave-one-hole-out on the session: the correction refitted without each hole, applied to it",
            "heldout": "scored on a separate recording (--heldout) with this calibration; offsets from that recording's own unloaded rows",
        },
        "tare_files": tare_files,
        "left": pad_report(Side::Left),
        "right": pad_report(Side::Right),
    });
    if let Some((p, sha, _)) = heldout {
        report["heldout_file"] =
            serde_json::json!({ "file": p.display().to_string(), "sha256": sha });
    }
    report
}

/// The human summary: the accuracy table, per pad its samples, linearity
/// and offset model, the geometry, and the held-out table.
fn summary(
    fit: &CalibrationFit,
    geometry: &PadGeometry,
    geometry_source: &str,
    heldout: Option<&Heldout>,
) -> String {
    let mut text = String::new();
    text.push_str(&table(fit));
    for side in Side::BOTH {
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
        if r.offset_model == "interpolated" {
            let d = r.offset_drift_counts;
            text += &format!(
                "{}: offsets interpolated in time over {} tare blocks (drift per cell {:.0} {:.0} {:.0} counts)\n",
                side.name(),
                r.offset_knots,
                d[0],
                d[1],
                d[2]
            );
        }
    }
    text += &format!(
        "geometry: {} (from {geometry_source})\n",
        describe(geometry)
    );
    text.push_str("LOHO = leave-one-hole-out on this session");
    if let Some((p, _, sc)) = heldout {
        text += &format!(
            "; held out = {} (a separate recording):\n{}",
            p.display(),
            heldout_table(sc)
        );
    } else {
        text.push('\n');
    }
    text
}
