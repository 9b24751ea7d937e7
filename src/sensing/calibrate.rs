//! Fitting a calibration from a recording: per-cell offsets from the
//! unloaded rows (one mean, or interpolated in time when the recording has
//! a `t_s` column: [`OffsetModel`]), per-cell scales by least squares on the force balance
//! (Σ_i c_i (S_i − S₀_i) = G for every loaded sample), the CoP correction by
//! linear least squares, and the accuracy report (paper Table 1 plus the
//! leave-one-hole-out CoP error).
//!
//! Why only the force balance for the scales: with three cells, force and
//! the two moment equations give each cell's force from the weight and the
//! hole position *for a rigid plate*. The plate's load-path bias (the very
//! CoP error §3.3 corrects) breaks that, so fitting the moment equations
//! would bend the scales to absorb the bias and spoil the force. The force
//! balance is exact whatever the plate does, and the scales are identifiable
//! because the holes load the cells in different ratios.

use std::collections::BTreeMap;

use nalgebra::{DMatrix, DVector, Vector2};
use serde::Serialize;

use super::Side;
use super::correction::{CopCorrection, CorrectionError};
use super::loadcell::CellFit;
use super::model::{GRAVITY, three_cells};
use super::reading::{
    CALIBRATION_FORMAT, CONTACT_THRESHOLD_RANGE, Calibration, CalibrationGeometry,
    DEFAULT_CONTACT_THRESHOLD, PadCalibration, PadReading, force_and_cop,
};
use super::recording::Sample;
use crate::pad::PadGeometry;

/// Settings of the calibration fit.
#[derive(Debug, Clone, PartialEq)]
pub struct FitSettings {
    /// Polynomial terms per cell of the CoP correction (default 3, the
    /// paper's d⁰, d¹, d²).
    pub terms: usize,
    /// Contact threshold written into the calibration, N (default 0.2).
    pub contact_threshold: f64,
}

impl Default for FitSettings {
    fn default() -> Self {
        Self {
            terms: 3,
            contact_threshold: DEFAULT_CONTACT_THRESHOLD,
        }
    }
}

/// Why a recording cannot be calibrated. Names the pad and line/column.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrateError {
    #[error("pad geometry: {0}")]
    Geometry(String),
    #[error("settings: terms must be in 1..=6, got {0}")]
    Terms(usize),
    #[error("settings: contact_threshold must be in [0.001, 100] N, got {0}")]
    Threshold(f64),
    #[error("pad {pad}: no rows in the recording")]
    NoRows { pad: &'static str },
    #[error("pad {pad}: no unloaded rows (weight_kg = 0) to take the offsets from")]
    NoUnloaded { pad: &'static str },
    #[error("pad {pad}: no loaded rows (every weight_kg is 0)")]
    NoLoad { pad: &'static str },
    #[error(
        "pad {pad}: line {line} has no t_s but other rows of the pad do: offsets cannot be \
         placed in time (give every row a time, or none)"
    )]
    MixedTime { pad: &'static str, line: usize },
    #[error(
        "pad {pad}: loads at {holes} distinct hole position(s) cannot determine the fit: the CoP \
         correction has 3 cells x {terms} terms = {needed} coefficients per axis and each hole \
         gives one equation per axis, so at least {needed} distinct holes are needed"
    )]
    TooFewHoles {
        pad: &'static str,
        holes: usize,
        needed: usize,
        terms: usize,
    },
    #[error(
        "pad {pad}: all {holes} loaded holes lie on one line (spread across it {spread_mm:.3} mm, \
         at least {min_mm:.3} mm needed): the three cell scales and the CoP correction across \
         the line are undetermined; load holes off that line"
    )]
    Collinear {
        pad: &'static str,
        holes: usize,
        spread_mm: f64,
        min_mm: f64,
    },
    #[error(
        "pad {pad}: {samples} loaded samples are fewer than the {params} parameters per axis \
         of the fit (3 cells x {terms} terms)"
    )]
    TooFewSamples {
        pad: &'static str,
        samples: usize,
        params: usize,
        terms: usize,
    },
    #[error(
        "recording line {line}, column {column}: hole at {r_mm:.2} mm from the centre is outside the pad (radius {radius_mm:.2} mm)"
    )]
    HoleOutside {
        line: usize,
        column: &'static str,
        r_mm: f64,
        radius_mm: f64,
    },
    #[error(
        "pad {pad}, column {column}: the loaded counts do not change with the load (the cell cannot be scaled)"
    )]
    Degenerate {
        pad: &'static str,
        column: &'static str,
    },
    #[error(
        "recording line {line}: measured force {force:.4} N is below the contact threshold, no CoP"
    )]
    NoContact { line: usize, force: f64 },
    #[error("pad {pad}: {source}")]
    Correction {
        pad: &'static str,
        source: CorrectionError,
    },
}

/// Accuracy of one pad, mm and N; "± std" is the population standard
/// deviation of the absolute errors.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PadReport {
    pub loaded_samples: usize,
    pub unloaded_samples: usize,
    pub holes: usize,
    pub cop_measured_mae_mm: f64,
    pub cop_measured_std_mm: f64,
    pub cop_corrected_mae_mm: f64,
    pub cop_corrected_std_mm: f64,
    /// Leave-one-hole-out: correction fitted without the hole, applied to
    /// it. `None` with fewer than two holes or too few remaining samples.
    pub cop_loho_mae_mm: Option<f64>,
    pub cop_loho_std_mm: Option<f64>,
    pub force_mae_n: f64,
    pub force_std_n: f64,
    /// Per cell, N rms (see `CellFit::linearity_residual_n`).
    pub linearity_residual_n: [f64; 3],
    /// Offset model: "constant" (one mean) or "interpolated" (in time).
    pub offset_model: &'static str,
    /// Unloaded blocks the offsets were taken from (1 for "constant").
    pub offset_knots: usize,
    /// Per cell, largest minus smallest offset over the knots, counts.
    pub offset_drift_counts: [f64; 3],
}

/// One evaluated loaded sample (for plots).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Evaluated {
    pub weight_kg: f64,
    pub truth: Vector2<f64>,
    pub measured: Vector2<f64>,
    pub corrected: Vector2<f64>,
    pub force: f64,
}

/// One pad's fit.
#[derive(Debug, Clone, PartialEq)]
pub struct PadFit {
    pub calibration: PadCalibration,
    pub report: PadReport,
    pub samples: Vec<Evaluated>,
}

/// Both pads.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationFit {
    pub left: PadFit,
    pub right: PadFit,
    /// The geometry the fit was made for.
    pub geometry: PadGeometry,
}

impl CalibrationFit {
    pub fn pad(&self, side: Side) -> &PadFit {
        match side {
            Side::Left => &self.left,
            Side::Right => &self.right,
        }
    }

    /// The calibration file content.
    pub fn to_calibration(&self, recording_sha256: &str) -> Calibration {
        let report = serde_json::json!({
            "left": self.left.report,
            "right": self.right.report,
        });
        Calibration {
            format: CALIBRATION_FORMAT.to_string(),
            recording_sha256: recording_sha256.to_string(),
            geometry: Some(CalibrationGeometry::of(&self.geometry)),
            left: self.left.calibration.clone(),
            right: self.right.calibration.clone(),
            report,
        }
    }
}

const COUNT_COLUMNS: [&str; 3] = ["count_0", "count_1", "count_2"];

fn mean_std(v: &[f64]) -> (f64, f64) {
    if v.is_empty() {
        return (0.0, 0.0);
    }
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n;
    (m, var.sqrt())
}

fn hole_key(h: &[f64; 2]) -> (i64, i64) {
    // Holes are identified to the micrometre.
    ((h[0] * 1e6).round() as i64, (h[1] * 1e6).round() as i64)
}

/// Fit both pads.
pub fn fit(
    samples: &[Sample],
    geometry: &PadGeometry,
    settings: &FitSettings,
) -> Result<CalibrationFit, CalibrateError> {
    geometry
        .validate()
        .map_err(|e| CalibrateError::Geometry(e.to_string()))?;
    let cells = three_cells(geometry).map_err(|e| CalibrateError::Geometry(e.to_string()))?;
    if !(1..=6).contains(&settings.terms) {
        return Err(CalibrateError::Terms(settings.terms));
    }
    let (tlo, thi) = CONTACT_THRESHOLD_RANGE;
    if !(settings.contact_threshold.is_finite()
        && (tlo..=thi).contains(&settings.contact_threshold))
    {
        return Err(CalibrateError::Threshold(settings.contact_threshold));
    }
    for s in samples {
        if s.weight_kg > 0.0 {
            let r = (s.hole[0].powi(2) + s.hole[1].powi(2)).sqrt();
            if r > geometry.radius {
                let column = if s.hole[0].abs() >= s.hole[1].abs() {
                    "hole_x_m"
                } else {
                    "hole_y_m"
                };
                return Err(CalibrateError::HoleOutside {
                    line: s.line,
                    column,
                    r_mm: r * 1e3,
                    radius_mm: geometry.radius * 1e3,
                });
            }
        }
    }
    let left = fit_pad(Side::Left, samples, &cells, settings)?;
    let right = fit_pad(Side::Right, samples, &cells, settings)?;
    Ok(CalibrationFit {
        left,
        right,
        geometry: geometry.clone(),
    })
}

/// Fit one pad from the samples of that pad (others are ignored), in four
/// steps: zero offsets, cell scales (least squares), the raw readings of the
/// loaded samples, then the CoP correction with its leave-one-hole-out
/// check.
pub fn fit_pad(
    side: Side,
    all: &[Sample],
    cells: &[Vector2<f64>; 3],
    settings: &FitSettings,
) -> Result<PadFit, CalibrateError> {
    let pad = side.name();
    let rows = PadRows::of(side, all)?;
    let offsets = OffsetModel::from_rows(side, &rows.mine)?;
    let loaded = &rows.loaded;
    let params = 3 * settings.terms;
    if loaded.len() < params.max(3) {
        return Err(CalibrateError::TooFewSamples {
            pad,
            samples: loaded.len(),
            params: params.max(3),
            terms: settings.terms,
        });
    }
    // The fit needs loads at enough distinct, non-collinear holes.
    let mut by_hole: BTreeMap<(i64, i64), Vec<usize>> = BTreeMap::new();
    for (k, s) in loaded.iter().enumerate() {
        by_hole.entry(hole_key(&s.hole)).or_default().push(k);
    }
    check_holes(pad, loaded, by_hole.len(), settings.terms)?;
    // 1. Offsets: unloaded means (or their interpolation in time); `s0` is
    // the offset written into the calibration (the session's last).
    let s0 = offsets.last();
    // Counts with the drift removed: S − (S₀(t) − S₀) (exactly S for one
    // offset).
    let detrended: Vec<[f64; 3]> = loaded
        .iter()
        .map(|s| offsets.detrend(&s.counts, s.t_s))
        .collect();
    // 2. Scales.
    let scales = ScaleFit::solve(pad, loaded, &detrended, &s0)?;
    let mut cal = PadCalibration {
        cell_positions: *cells,
        cells: scales.cell_fits(&s0, &by_hole),
        cop_correction: CopCorrection::zero(3, settings.terms),
        contact_threshold: settings.contact_threshold,
    };
    // 3. Raw readings of the loaded samples.
    let raw = RawReadings::read(&cal, loaded, &detrended, &scales.g, settings)?;
    // 4. CoP correction, in-sample and leave-one-hole-out.
    let corr = CopCorrection::fit(&raw.measured, &raw.truth, cells, settings.terms)
        .map_err(|source| CalibrateError::Correction { pad, source })?;
    let loho_err = leave_one_hole_out(pad, &raw, &by_hole, cells, settings.terms)?;
    let (evaluated, acc) = evaluate(&rows.loaded, &raw, &corr, cells, loho_err.as_deref());
    cal.cop_correction = corr;
    let report = PadReport {
        loaded_samples: rows.loaded.len(),
        unloaded_samples: rows.unloaded,
        holes: by_hole.len(),
        cop_measured_mae_mm: acc.cop_measured.0,
        cop_measured_std_mm: acc.cop_measured.1,
        cop_corrected_mae_mm: acc.cop_corrected.0,
        cop_corrected_std_mm: acc.cop_corrected.1,
        cop_loho_mae_mm: acc.cop_loho.map(|m| m.0),
        cop_loho_std_mm: acc.cop_loho.map(|m| m.1),
        force_mae_n: acc.force.0,
        force_std_n: acc.force.1,
        linearity_residual_n: std::array::from_fn(|i| cal.cells[i].linearity_residual_n),
        offset_model: offsets.name(),
        offset_knots: offsets.knots(),
        offset_drift_counts: offsets.drift(),
    };
    Ok(PadFit {
        calibration: cal,
        report,
        samples: evaluated,
    })
}

/// Mean and standard deviation of a pad's errors: CoP raw and corrected
/// (mm), force (N), and leave-one-hole-out CoP (mm) when it could be fitted.
struct Accuracy {
    cop_measured: (f64, f64),
    cop_corrected: (f64, f64),
    force: (f64, f64),
    cop_loho: Option<(f64, f64)>,
}

/// Each loaded sample as read raw and corrected, and the pad's accuracy.
fn evaluate(
    loaded: &[&Sample],
    raw: &RawReadings,
    corr: &CopCorrection,
    cells: &[Vector2<f64>; 3],
    loho_err: Option<&[f64]>,
) -> (Vec<Evaluated>, Accuracy) {
    let n = loaded.len();
    let mut evaluated = Vec::with_capacity(n);
    let mut raw_err = Vec::with_capacity(n);
    let mut cor_err = Vec::with_capacity(n);
    for (k, s) in loaded.iter().enumerate() {
        let pc = corr.apply(&raw.measured[k], cells);
        raw_err.push((raw.measured[k] - raw.truth[k]).norm() * 1e3);
        cor_err.push((pc - raw.truth[k]).norm() * 1e3);
        evaluated.push(Evaluated {
            weight_kg: s.weight_kg,
            truth: raw.truth[k],
            measured: raw.measured[k],
            corrected: pc,
            force: raw.forces[k],
        });
    }
    let acc = Accuracy {
        cop_measured: mean_std(&raw_err),
        cop_corrected: mean_std(&cor_err),
        force: mean_std(&raw.force_err),
        cop_loho: loho_err.map(mean_std),
    };
    (evaluated, acc)
}

/// One pad's rows: all of them, and the loaded ones (a pad needs both
/// unloaded and loaded rows).
struct PadRows<'a> {
    mine: Vec<&'a Sample>,
    loaded: Vec<&'a Sample>,
    unloaded: usize,
}

impl<'a> PadRows<'a> {
    fn of(side: Side, all: &'a [Sample]) -> Result<Self, CalibrateError> {
        let pad = side.name();
        let mine: Vec<&Sample> = all.iter().filter(|s| s.pad == side).collect();
        if mine.is_empty() {
            return Err(CalibrateError::NoRows { pad });
        }
        let unloaded = mine.iter().filter(|s| s.weight_kg == 0.0).count();
        let loaded: Vec<&Sample> = mine.iter().copied().filter(|s| s.weight_kg > 0.0).collect();
        if unloaded == 0 {
            return Err(CalibrateError::NoUnloaded { pad });
        }
        if loaded.is_empty() {
            return Err(CalibrateError::NoLoad { pad });
        }
        Ok(PadRows {
            mine,
            loaded,
            unloaded,
        })
    }
}

/// The cell scales: least squares on Σ c_i ΔS_i = G with the columns
/// normalised. `a` holds ΔS (one row per loaded sample), `g` the weights'
/// forces, `c` the scales.
struct ScaleFit {
    a: DMatrix<f64>,
    g: DVector<f64>,
    c: [f64; 3],
}

impl ScaleFit {
    fn solve(
        pad: &'static str,
        loaded: &[&Sample],
        detrended: &[[f64; 3]],
        s0: &[f64; 3],
    ) -> Result<Self, CalibrateError> {
        let n = loaded.len();
        let mut a = DMatrix::<f64>::zeros(n, 3);
        let mut g = DVector::<f64>::zeros(n);
        for (k, s) in loaded.iter().enumerate() {
            for i in 0..3 {
                a[(k, i)] = detrended[k][i] - s0[i];
            }
            g[k] = s.weight_kg * GRAVITY;
        }
        let norms: [f64; 3] = std::array::from_fn(|i| a.column(i).norm());
        for i in 0..3 {
            if !(norms[i] > 0.0 && norms[i].is_finite()) {
                return Err(CalibrateError::Degenerate {
                    pad,
                    column: COUNT_COLUMNS[i],
                });
            }
        }
        let mut an = a.clone();
        for (i, nrm) in norms.iter().enumerate() {
            an.column_mut(i).unscale_mut(*nrm);
        }
        let svd = an.svd(true, true);
        let sv = &svd.singular_values;
        if sv.min() < 1e-9 * sv.max() {
            // The weakest direction is dominated by the cell whose column
            // lies most in it.
            let (imin, _) =
                sv.iter().enumerate().fold(
                    (0, f64::INFINITY),
                    |b, (k, v)| if *v < b.1 { (k, *v) } else { b },
                );
            let vt = svd.v_t.as_ref().expect("v_t computed");
            let cell = (0..3)
                .max_by(|&x, &y| vt[(imin, x)].abs().total_cmp(&vt[(imin, y)].abs()))
                .unwrap_or(0);
            return Err(CalibrateError::Degenerate {
                pad,
                column: COUNT_COLUMNS[cell],
            });
        }
        let x = svd.solve(&g, 0.0).map_err(|e| CalibrateError::Correction {
            pad,
            source: CorrectionError::Solve(e.to_string()),
        })?;
        let c: [f64; 3] = std::array::from_fn(|i| x[i] / norms[i]);
        Ok(ScaleFit { a, g, c })
    }

    /// The cells' fits with their linearity residual: per hole, ΔS_i ∝ G
    /// through the origin.
    fn cell_fits(&self, s0: &[f64; 3], by_hole: &BTreeMap<(i64, i64), Vec<usize>>) -> [CellFit; 3] {
        let (a, g, c) = (&self.a, &self.g, &self.c);
        let mut fits: [CellFit; 3] = std::array::from_fn(|i| CellFit::from_scale(s0[i], c[i]));
        for (i, fit) in fits.iter_mut().enumerate() {
            let mut ss = 0.0;
            for ks in by_hole.values() {
                let num: f64 = ks.iter().map(|&k| a[(k, i)] * g[k]).sum();
                let den: f64 = ks.iter().map(|&k| g[k] * g[k]).sum();
                let slope = num / den;
                ss += ks
                    .iter()
                    .map(|&k| (c[i] * (a[(k, i)] - slope * g[k])).powi(2))
                    .sum::<f64>();
            }
            fit.linearity_residual_n = (ss / a.nrows() as f64).sqrt();
        }
        fits
    }
}

/// What the scales alone read for each loaded sample: the CoP, the hole it
/// was placed at, the force and its error against the weight.
struct RawReadings {
    measured: Vec<Vector2<f64>>,
    truth: Vec<Vector2<f64>>,
    force_err: Vec<f64>,
    forces: Vec<f64>,
}

impl RawReadings {
    fn read(
        cal: &PadCalibration,
        loaded: &[&Sample],
        detrended: &[[f64; 3]],
        g: &DVector<f64>,
        settings: &FitSettings,
    ) -> Result<Self, CalibrateError> {
        let n = loaded.len();
        let mut raw = RawReadings {
            measured: Vec::with_capacity(n),
            truth: Vec::with_capacity(n),
            force_err: Vec::with_capacity(n),
            forces: Vec::with_capacity(n),
        };
        for (k, s) in loaded.iter().enumerate() {
            let r = force_and_cop(
                &cal.cell_forces(&detrended[k]),
                &cal.cell_positions,
                settings.contact_threshold,
            );
            let p = r.cop.ok_or(CalibrateError::NoContact {
                line: s.line,
                force: r.force,
            })?;
            raw.measured.push(p);
            raw.truth.push(Vector2::new(s.hole[0], s.hole[1]));
            raw.force_err.push((r.force - g[k]).abs());
            raw.forces.push(r.force);
        }
        Ok(raw)
    }
}

/// CoP errors, mm, of corrections fitted without each hole in turn and
/// applied to that hole's samples; `None` when there are too few holes (or
/// samples) left to fit without one.
fn leave_one_hole_out(
    pad: &'static str,
    raw: &RawReadings,
    by_hole: &BTreeMap<(i64, i64), Vec<usize>>,
    cells: &[Vector2<f64>; 3],
    terms: usize,
) -> Result<Option<Vec<f64>>, CalibrateError> {
    if by_hole.len() < 2 {
        return Ok(None);
    }
    let n = raw.measured.len();
    let mut err = Vec::with_capacity(n);
    for ks in by_hole.values() {
        let mut keep = vec![true; n];
        for &k in ks {
            keep[k] = false;
        }
        let m: Vec<_> = (0..n)
            .filter(|&k| keep[k])
            .map(|k| raw.measured[k])
            .collect();
        let t: Vec<_> = (0..n).filter(|&k| keep[k]).map(|k| raw.truth[k]).collect();
        match CopCorrection::fit(&m, &t, cells, terms) {
            Ok(cc) => {
                for &k in ks {
                    err.push((cc.apply(&raw.measured[k], cells) - raw.truth[k]).norm() * 1e3);
                }
            }
            Err(CorrectionError::TooFewSamples { .. }) => return Ok(None),
            Err(source) => return Err(CalibrateError::Correction { pad, source }),
        }
    }
    Ok(Some(err))
}

/// A pad's zero offsets S₀ over the session.
///
/// Without a time column: one offset per cell, the mean of the pad's
/// unloaded rows. With one (`t_s` on every row): the pad's rows are sorted
/// by time, each run of unloaded rows not interrupted by a loaded row of
/// the pad is a *tare block*, and each block gives a knot (mean time, mean
/// counts); the offset at time t is the piecewise-linear interpolation of
/// the knots, held constant before the first and after the last.
#[derive(Debug, Clone, PartialEq)]
pub enum OffsetModel {
    Constant([f64; 3]),
    /// Knots (time s, offsets counts), sorted by time, at least one.
    Interpolated(Vec<(f64, [f64; 3])>),
}

impl OffsetModel {
    /// The model from one pad's rows (loaded and unloaded; other pads'
    /// rows must not be given). Needs at least one unloaded row.
    pub fn from_rows(side: Side, rows: &[&Sample]) -> Result<Self, CalibrateError> {
        let pad = side.name();
        let unloaded: Vec<&Sample> = rows
            .iter()
            .copied()
            .filter(|s| s.weight_kg == 0.0)
            .collect();
        if unloaded.is_empty() {
            return Err(CalibrateError::NoUnloaded { pad });
        }
        let timed = rows.iter().filter(|s| s.t_s.is_some()).count();
        if timed == 0 {
            return Ok(Self::Constant(std::array::from_fn(|i| {
                unloaded.iter().map(|s| s.counts[i]).sum::<f64>() / unloaded.len() as f64
            })));
        }
        if let Some(s) = rows.iter().find(|s| s.t_s.is_none()) {
            return Err(CalibrateError::MixedTime { pad, line: s.line });
        }
        let t = |s: &Sample| s.t_s.unwrap_or(0.0);
        let mut order: Vec<&Sample> = rows.to_vec();
        order.sort_by(|a, b| t(a).total_cmp(&t(b)));
        let mut knots: Vec<(f64, [f64; 3])> = Vec::new();
        let mut block: Vec<&Sample> = Vec::new();
        let close = |block: &mut Vec<&Sample>, knots: &mut Vec<(f64, [f64; 3])>| {
            if block.is_empty() {
                return;
            }
            let n = block.len() as f64;
            let tm = block.iter().map(|s| t(s)).sum::<f64>() / n;
            let c: [f64; 3] =
                std::array::from_fn(|i| block.iter().map(|s| s.counts[i]).sum::<f64>() / n);
            match knots.last_mut() {
                // Two blocks at the same mean time (rows with equal times):
                // one knot.
                Some((t0, c0)) if *t0 == tm => {
                    for i in 0..3 {
                        c0[i] = 0.5 * (c0[i] + c[i]);
                    }
                }
                _ => knots.push((tm, c)),
            }
            block.clear();
        };
        for s in order {
            if s.weight_kg == 0.0 {
                block.push(s);
            } else {
                close(&mut block, &mut knots);
            }
        }
        close(&mut block, &mut knots);
        Ok(Self::Interpolated(knots))
    }

    /// Offsets at time `t` (`None`: the last knot's).
    pub fn at(&self, t: Option<f64>) -> [f64; 3] {
        match self {
            Self::Constant(c) => *c,
            Self::Interpolated(k) => {
                let Some(t) = t else {
                    return self.last();
                };
                let j = k.partition_point(|(tk, _)| *tk <= t);
                if j == 0 {
                    return k[0].1;
                }
                if j == k.len() {
                    return k[j - 1].1;
                }
                let ((t0, c0), (t1, c1)) = (k[j - 1], k[j]);
                let w = (t - t0) / (t1 - t0);
                std::array::from_fn(|i| c0[i] + w * (c1[i] - c0[i]))
            }
        }
    }

    /// The offsets at the end of the session (what the calibration keeps).
    pub fn last(&self) -> [f64; 3] {
        match self {
            Self::Constant(c) => *c,
            Self::Interpolated(k) => k.last().map_or([0.0; 3], |x| x.1),
        }
    }

    /// `counts − (S₀(t) − S₀(end))`: the counts as if recorded with the
    /// last offsets. Exactly `counts` for a constant model.
    pub fn detrend(&self, counts: &[f64; 3], t: Option<f64>) -> [f64; 3] {
        match self {
            Self::Constant(_) => *counts,
            Self::Interpolated(_) => {
                let (now, end) = (self.at(t), self.last());
                std::array::from_fn(|i| counts[i] - (now[i] - end[i]))
            }
        }
    }

    pub fn name(&self) -> &'static str {
        match self {
            Self::Constant(_) => "constant",
            Self::Interpolated(_) => "interpolated",
        }
    }

    pub fn knots(&self) -> usize {
        match self {
            Self::Constant(_) => 1,
            Self::Interpolated(k) => k.len(),
        }
    }

    /// Per cell, largest minus smallest knot, counts.
    pub fn drift(&self) -> [f64; 3] {
        match self {
            Self::Constant(_) => [0.0; 3],
            Self::Interpolated(k) => std::array::from_fn(|i| {
                let (lo, hi) = k
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
                        (lo.min(x.1[i]), hi.max(x.1[i]))
                    });
                hi - lo
            }),
        }
    }
}

/// Smallest spread of the loaded holes across their best-fit line, as a
/// fraction of the cell circle's radius, below which they count as one line.
pub const MIN_HOLE_SPREAD: f64 = 0.02;

/// Refuse hole sets that cannot determine the fit: fewer distinct holes
/// than the 3·terms correction coefficients per axis, or all on one line.
fn check_holes(
    pad: &'static str,
    loaded: &[&Sample],
    holes: usize,
    terms: usize,
) -> Result<(), CalibrateError> {
    let needed = 3 * terms;
    if holes < needed {
        return Err(CalibrateError::TooFewHoles {
            pad,
            holes,
            needed,
            terms,
        });
    }
    let mut seen = BTreeMap::new();
    for s in loaded {
        seen.entry(hole_key(&s.hole)).or_insert(s.hole);
    }
    let pts: Vec<[f64; 2]> = seen.into_values().collect();
    let n = pts.len() as f64;
    let mx = pts.iter().map(|p| p[0]).sum::<f64>() / n;
    let my = pts.iter().map(|p| p[1]).sum::<f64>() / n;
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for p in &pts {
        let (dx, dy) = (p[0] - mx, p[1] - my);
        sxx += dx * dx / n;
        syy += dy * dy / n;
        sxy += dx * dy / n;
    }
    // Smallest eigenvalue of the 2×2 covariance.
    let tr = 0.5 * (sxx + syy);
    let det = sxx * syy - sxy * sxy;
    let lmin = (tr - (tr * tr - det).max(0.0).sqrt()).max(0.0);
    let spread = lmin.sqrt();
    // Cells are not known here; the holes' own extent scales the test, with
    // the nominal 17 mm circle as a floor for tiny patterns.
    let reach = pts
        .iter()
        .map(|p| (p[0] * p[0] + p[1] * p[1]).sqrt())
        .fold(0.017, f64::max);
    let min = MIN_HOLE_SPREAD * reach;
    if spread < min {
        return Err(CalibrateError::Collinear {
            pad,
            holes,
            spread_mm: spread * 1e3,
            min_mm: min * 1e3,
        });
    }
    Ok(())
}

/// Accuracy of a calibration on a separate recording (one pad).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScoreReport {
    pub loaded_samples: usize,
    pub unloaded_samples: usize,
    /// Where the offsets came from: "recording" (its own unloaded rows,
    /// modelled as in the fit) or "calibration" (the file's `s0`).
    pub offsets: &'static str,
    pub offset_knots: usize,
    pub cop_measured_mae_mm: f64,
    pub cop_measured_std_mm: f64,
    pub cop_corrected_mae_mm: f64,
    pub cop_corrected_std_mm: f64,
    pub force_mae_n: f64,
    pub force_std_n: f64,
}

/// A scored pad: the report and the evaluated loaded rows.
#[derive(Debug, Clone, PartialEq)]
pub struct PadScore {
    pub report: ScoreReport,
    pub samples: Vec<Evaluated>,
}

/// Offsets for reading one pad's rows of a recording with a calibration:
/// the recording's own unloaded rows when it has any and `keep` is false,
/// else the calibration's.
fn reading_offsets(
    side: Side,
    rows: &[&Sample],
    keep: bool,
) -> Result<Option<OffsetModel>, CalibrateError> {
    if keep || !rows.iter().any(|s| s.weight_kg == 0.0) {
        return Ok(None);
    }
    OffsetModel::from_rows(side, rows).map(Some)
}

/// Counts of one row with the chosen offsets, in the calibration's terms
/// (so `PadCalibration::reading` applies): `S − (S₀(t) − s0)`.
fn shifted(cal: &PadCalibration, offsets: &Option<OffsetModel>, s: &Sample) -> [f64; 3] {
    match offsets {
        None => s.counts,
        Some(m) => {
            let o = m.at(s.t_s);
            std::array::from_fn(|i| s.counts[i] - (o[i] - cal.cells[i].s0))
        }
    }
}

/// Score a calibration on a recording with known loads (e.g. a held-out
/// set): per pad, force and CoP error (raw and corrected) of its loaded
/// rows. A pad without loaded rows gives `None`.
pub fn score(
    cal: &Calibration,
    samples: &[Sample],
    keep_offsets: bool,
) -> Result<[Option<PadScore>; 2], CalibrateError> {
    let mut out = [None, None];
    for side in Side::BOTH {
        let pc = cal.pad(side);
        let rows: Vec<&Sample> = samples.iter().filter(|s| s.pad == side).collect();
        let loaded: Vec<&Sample> = rows.iter().copied().filter(|s| s.weight_kg > 0.0).collect();
        if loaded.is_empty() {
            continue;
        }
        let offsets = reading_offsets(side, &rows, keep_offsets)?;
        let mut raw_err = Vec::with_capacity(loaded.len());
        let mut cor_err = Vec::with_capacity(loaded.len());
        let mut force_err = Vec::with_capacity(loaded.len());
        let mut evaluated = Vec::with_capacity(loaded.len());
        for s in &loaded {
            let r = pc.raw_reading(&shifted(pc, &offsets, s));
            let p = r.cop.ok_or(CalibrateError::NoContact {
                line: s.line,
                force: r.force,
            })?;
            let pcor = pc.cop_correction.apply(&p, &pc.cell_positions);
            let truth = Vector2::new(s.hole[0], s.hole[1]);
            raw_err.push((p - truth).norm() * 1e3);
            cor_err.push((pcor - truth).norm() * 1e3);
            force_err.push((r.force - s.weight_kg * GRAVITY).abs());
            evaluated.push(Evaluated {
                weight_kg: s.weight_kg,
                truth,
                measured: p,
                corrected: pcor,
                force: r.force,
            });
        }
        let (rm, rs) = mean_std(&raw_err);
        let (cm, cs) = mean_std(&cor_err);
        let (fm, fs) = mean_std(&force_err);
        out[side.index()] = Some(PadScore {
            report: ScoreReport {
                loaded_samples: loaded.len(),
                unloaded_samples: rows.len() - loaded.len(),
                offsets: if offsets.is_some() {
                    "recording"
                } else {
                    "calibration"
                },
                offset_knots: offsets.as_ref().map_or(0, OffsetModel::knots),
                cop_measured_mae_mm: rm,
                cop_measured_std_mm: rs,
                cop_corrected_mae_mm: cm,
                cop_corrected_std_mm: cs,
                force_mae_n: fm,
                force_std_n: fs,
            },
            samples: evaluated,
        });
    }
    Ok(out)
}

/// One row of an applied recording.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AppliedRow {
    pub line: usize,
    pub t_s: Option<f64>,
    pub pad: Side,
    pub weight_kg: f64,
    /// Force and raw CoP (`cop` None below the contact threshold).
    pub raw: PadReading,
    /// Corrected CoP.
    pub cop: Option<Vector2<f64>>,
}

/// Read every row of a recording with a calibration: force, raw and
/// corrected CoP. Offsets as for [`score`] (the recording's own unloaded
/// rows when it has them, unless `keep_offsets`). `median` ≥ 1 is a
/// running median over that many consecutive rows of the same pad, on the
/// counts (1 = none, the default).
pub fn apply(
    cal: &Calibration,
    samples: &[Sample],
    keep_offsets: bool,
    median: usize,
) -> Result<Vec<AppliedRow>, CalibrateError> {
    let mut offsets = [None, None];
    for side in Side::BOTH {
        let rows: Vec<&Sample> = samples.iter().filter(|s| s.pad == side).collect();
        offsets[side.index()] = reading_offsets(side, &rows, keep_offsets)?;
    }
    let mut filters = [
        super::filter::PadMedian::new(median),
        super::filter::PadMedian::new(median),
    ];
    Ok(samples
        .iter()
        .map(|s| {
            let k = s.pad.index();
            let pc = cal.pad(s.pad);
            let mut counts = shifted(pc, &offsets[k], s);
            if median > 1 {
                counts = filters[k].push(&counts);
            }
            let raw = pc.raw_reading(&counts);
            let cop = raw
                .cop
                .map(|p| pc.cop_correction.apply(&p, &pc.cell_positions));
            AppliedRow {
                line: s.line,
                t_s: s.t_s,
                pad: s.pad,
                weight_kg: s.weight_kg,
                raw,
                cop,
            }
        })
        .collect())
}

/// The paper's Table 1 plus the held-out column, as text.
pub fn table(fit: &CalibrationFit) -> String {
    let mut s = String::new();
    s.push_str(
        "pad    CoP measured (mm)  CoP corrected (mm)  CoP LOHO (mm)      normal force (N)\n",
    );
    for side in Side::BOTH {
        let r = &fit.pad(side).report;
        let loho = match (r.cop_loho_mae_mm, r.cop_loho_std_mm) {
            (Some(m), Some(sd)) => format!("{m:.2} ± {sd:.2}"),
            _ => "n/a".to_string(),
        };
        s.push_str(&format!(
            "{:<6} {:>17}  {:>18}  {:>17}  {:>16}\n",
            side.name(),
            format!(
                "{:.2} ± {:.2}",
                r.cop_measured_mae_mm, r.cop_measured_std_mm
            ),
            format!(
                "{:.2} ± {:.2}",
                r.cop_corrected_mae_mm, r.cop_corrected_std_mm
            ),
            loho,
            format!("{:.3} ± {:.3}", r.force_mae_n, r.force_std_n),
        ));
    }
    s
}
