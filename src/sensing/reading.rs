//! Pad reading: normal force and centre of pressure from raw counts and a
//! calibration (paper eqs. 1–3 and §3.3), and the calibration file.

use std::path::Path;

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use super::Side;
use super::correction::CopCorrection;
use super::loadcell::CellFit;
use crate::pad::{LoadCellLayout, PadGeometry};

/// Format tag of calibration files.
pub const CALIBRATION_FORMAT: &str = "padgrip.calibration/1";

/// Default contact threshold, N: below it the CoP is absent.
pub const DEFAULT_CONTACT_THRESHOLD: f64 = 0.2;

/// What the executor sees of one pad.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PadReading {
    /// Normal force F = Σ f_i, N (compression positive).
    pub force: f64,
    /// Centre of pressure in the pad frame, m; `None` below the contact
    /// threshold (never NaN or infinite).
    pub cop: Option<Vector2<f64>>,
}

/// Normal force and (uncorrected) CoP from per-cell forces (eqs. 1–3).
/// `cop` is `None` when F is below `threshold` or not finite.
pub fn force_and_cop(forces: &[f64; 3], cells: &[Vector2<f64>; 3], threshold: f64) -> PadReading {
    let f: f64 = forces.iter().sum();
    let cop = if f.is_finite() && f >= threshold && f > 0.0 {
        let m = cells[0] * forces[0] + cells[1] * forces[1] + cells[2] * forces[2];
        let p = m / f;
        (p.x.is_finite() && p.y.is_finite()).then_some(p)
    } else {
        None
    };
    PadReading {
        force: if f.is_finite() { f } else { 0.0 },
        cop,
    }
}

/// Serde for `[Vector2<f64>; 3]` as `[[x, y]; 3]` (nalgebra's serde
/// feature is not enabled in this crate).
mod xy3 {
    use nalgebra::Vector2;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(v: &[Vector2<f64>; 3], s: S) -> Result<S::Ok, S::Error> {
        v.map(|p| [p.x, p.y]).serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<[Vector2<f64>; 3], D::Error> {
        let a = <[[f64; 2]; 3]>::deserialize(d)?;
        Ok(a.map(|p| Vector2::new(p[0], p[1])))
    }
}

/// One pad's calibration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PadCalibration {
    /// Load-cell positions assumed by the CoP formula, m, pad frame
    /// (serialised as `[[x, y], ...]`).
    #[serde(with = "xy3")]
    pub cell_positions: [Vector2<f64>; 3],
    /// Per-cell conversion, cells in geometry order.
    pub cells: [CellFit; 3],
    /// CoP correction.
    pub cop_correction: CopCorrection,
    /// Contact threshold, N: below it the reading has no CoP.
    pub contact_threshold: f64,
}

impl PadCalibration {
    /// Nominal calibration (unit-less identity): c = 1/`counts_per_newton`,
    /// zero offsets, no correction. For uncalibrated display only.
    pub fn nominal(
        cell_positions: [Vector2<f64>; 3],
        counts_per_newton: f64,
        terms: usize,
    ) -> Self {
        Self {
            cell_positions,
            cells: [CellFit::from_scale(0.0, 1.0 / counts_per_newton); 3],
            cop_correction: CopCorrection::zero(3, terms),
            contact_threshold: DEFAULT_CONTACT_THRESHOLD,
        }
    }

    /// Per-cell forces, N.
    pub fn cell_forces(&self, counts: &[f64; 3]) -> [f64; 3] {
        std::array::from_fn(|i| self.cells[i].force(counts[i]))
    }

    /// Force and uncorrected CoP.
    pub fn raw_reading(&self, counts: &[f64; 3]) -> PadReading {
        force_and_cop(
            &self.cell_forces(counts),
            &self.cell_positions,
            self.contact_threshold,
        )
    }

    /// Force and corrected CoP: what the executor uses.
    pub fn reading(&self, counts: &[f64; 3]) -> PadReading {
        let mut r = self.raw_reading(counts);
        r.cop = r
            .cop
            .map(|p| self.cop_correction.apply(&p, &self.cell_positions));
        r
    }

    /// Same for integer counts.
    pub fn reading_i32(&self, counts: &[i32; 3]) -> PadReading {
        self.reading(&counts.map(f64::from))
    }
}

/// The pad geometry a calibration was fitted for: the contact face and
/// the load cells (what the force and CoP formulas depend on).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationGeometry {
    /// Contact-face radius, m.
    pub radius: f64,
    pub load_cells: LoadCellLayout,
}

impl CalibrationGeometry {
    pub fn of(g: &PadGeometry) -> Self {
        Self {
            radius: g.radius,
            load_cells: g.load_cells.clone(),
        }
    }

    fn describe(&self) -> String {
        format!(
            "{} load cells on a {:.3} mm circle, first at {}°, pad radius {:.3} mm",
            self.load_cells.count,
            self.load_cells.circle_radius * 1e3,
            self.load_cells.first_angle_deg,
            self.radius * 1e3
        )
    }
}

/// Calibration of both pads, as written by `padgrip calibrate`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Calibration {
    /// Always [`CALIBRATION_FORMAT`].
    pub format: String,
    /// SHA-256 of the recording it was fitted from (hex).
    pub recording_sha256: String,
    /// The pad geometry it was fitted for (absent in files written before
    /// it was recorded: then only `cell_positions` say it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub geometry: Option<CalibrationGeometry>,
    pub left: PadCalibration,
    pub right: PadCalibration,
    /// Accuracy figures of the fit (Table 1 and held-out), informational.
    pub report: serde_json::Value,
}

/// Why a calibration file could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum CalibrationFileError {
    #[error("calibration {path}: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("calibration {path}: {source}")]
    Parse {
        path: String,
        source: serde_json::Error,
    },
    #[error("calibration {path}: field format is {found:?}, expected {CALIBRATION_FORMAT:?}")]
    Format { path: String, found: String },
    #[error("calibration {path}: field {field}: {reason}")]
    Value {
        path: String,
        field: String,
        reason: String,
    },
}

/// Allowed range of a CoP correction coefficient of power `j`:
/// |a_ij| ≤ [`CORRECTION_BOUND`] · L^(1−j) with L = [`CORRECTION_LENGTH_M`]
/// (so 10 m, 1e3, 1e5 m⁻¹, … for j = 0, 1, 2, …). Fits on the synthetic
/// sessions stay 10–100 times inside it (docs/calibration.md); values
/// outside are corrupt files, not pads.
pub const CORRECTION_LENGTH_M: f64 = 0.01;
pub const CORRECTION_BOUND: f64 = 1e3;
/// Allowed contact threshold, N.
pub const CONTACT_THRESHOLD_RANGE: (f64, f64) = (1e-3, 100.0);
/// Allowed |c|, N/count.
pub const SCALE_RANGE: (f64, f64) = (1e-12, 1.0);
/// Largest |cell position| coordinate, m.
pub const MAX_CELL_POSITION_M: f64 = 1.0;

/// Why a calibration does not fit a robot's pads.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "calibration was fitted for {fitted}; the robot's pad has {robot}: recalibrate for this pad \
     (padgrip calibrate --robot CONFIG, docs/calibration.md)"
)]
pub struct GeometryMismatch {
    pub fitted: String,
    pub robot: String,
}

/// Tolerance of the geometry comparison: 1 µm on positions and radii,
/// 0.001° on the first cell's angle.
const GEOMETRY_TOL_M: f64 = 1e-6;
const GEOMETRY_TOL_DEG: f64 = 1e-3;

/// Check that a calibration was fitted for the robot's pad geometry: the
/// recorded geometry (when the file has it) and both pads' cell positions
/// must match the robot configuration's `pad` section. `padgrip sense
/// --robot` and `padgrip execute` refuse a calibration that fails this.
pub fn check_geometry(cal: &Calibration, robot: &PadGeometry) -> Result<(), GeometryMismatch> {
    let want = CalibrationGeometry::of(robot);
    let mismatch = |fitted: String| GeometryMismatch {
        fitted,
        robot: want.describe(),
    };
    if let Some(g) = &cal.geometry {
        let same = g.load_cells.count == want.load_cells.count
            && (g.load_cells.circle_radius - want.load_cells.circle_radius).abs() <= GEOMETRY_TOL_M
            && (g.load_cells.first_angle_deg - want.load_cells.first_angle_deg).abs()
                <= GEOMETRY_TOL_DEG
            && (g.radius - want.radius).abs() <= GEOMETRY_TOL_M;
        if !same {
            return Err(mismatch(g.describe()));
        }
    }
    let cells = robot.cell_positions();
    for side in Side::BOTH {
        let pc = cal.pad(side);
        let off = cells.len() != 3
            || pc
                .cell_positions
                .iter()
                .zip(&cells)
                .any(|(a, b)| (a - b).norm() > GEOMETRY_TOL_M);
        if off {
            let p = &pc.cell_positions;
            return Err(mismatch(format!(
                "{} pad cells at ({}) mm",
                side.name(),
                p.iter()
                    .map(|s| format!("{:.3}, {:.3}", s.x * 1e3, s.y * 1e3))
                    .collect::<Vec<_>>()
                    .join("; ")
            )));
        }
    }
    Ok(())
}

impl Calibration {
    /// One pad.
    pub fn pad(&self, side: Side) -> &PadCalibration {
        match side {
            Side::Left => &self.left,
            Side::Right => &self.right,
        }
    }

    /// Load and check a calibration file.
    pub fn load(path: &Path) -> Result<Self, CalibrationFileError> {
        let p = path.display().to_string();
        // A calibration is a few kB; refuse anything absurd before reading it.
        let text =
            crate::io::read_text(path, 1 << 20).map_err(|source| CalibrationFileError::Read {
                path: p.clone(),
                source,
            })?;
        Self::from_json(&text, &p)
    }

    /// Parse and check calibration JSON; `path` is only for messages.
    pub fn from_json(text: &str, path: &str) -> Result<Self, CalibrationFileError> {
        let cal: Self =
            serde_json::from_str(text).map_err(|source| CalibrationFileError::Parse {
                path: path.to_string(),
                source,
            })?;
        if cal.format != CALIBRATION_FORMAT {
            return Err(CalibrationFileError::Format {
                path: path.to_string(),
                found: cal.format,
            });
        }
        cal.validate(path)?;
        Ok(cal)
    }

    /// Check every number against its allowed range (docs/calibration.md);
    /// the error names the field, its value and the range.
    pub fn validate(&self, path: &str) -> Result<(), CalibrationFileError> {
        let v = Fields { path };
        if let Some(g) = &self.geometry {
            v.geometry(g)?;
        }
        for side in Side::BOTH {
            let pc = self.pad(side);
            let n = side.name();
            v.cells(n, pc)?;
            v.cop_correction(n, pc)?;
            let (lo, hi) = CONTACT_THRESHOLD_RANGE;
            v.range(
                format!("{n}.contact_threshold"),
                pc.contact_threshold,
                lo,
                hi,
                "N",
            )?;
            v.cell_positions(n, pc)?;
        }
        Ok(())
    }
}

/// The checks of [`Calibration::validate`] on one file (`path` for messages).
struct Fields<'a> {
    path: &'a str,
}

impl Fields<'_> {
    fn bad(&self, field: String, reason: String) -> CalibrationFileError {
        CalibrationFileError::Value {
            path: self.path.to_string(),
            field,
            reason,
        }
    }

    /// `v` finite and in `[lo, hi]` (`unit` ends the message).
    fn range(
        &self,
        field: String,
        v: f64,
        lo: f64,
        hi: f64,
        unit: &str,
    ) -> Result<(), CalibrationFileError> {
        if v.is_finite() && (lo..=hi).contains(&v) {
            Ok(())
        } else {
            Err(self.bad(
                field,
                format!("{v} is outside the allowed range [{lo}, {hi}] {unit}"),
            ))
        }
    }

    /// The recorded pad geometry: a valid pad with three cells.
    fn geometry(&self, g: &CalibrationGeometry) -> Result<(), CalibrationFileError> {
        let pg = PadGeometry {
            radius: g.radius,
            load_cells: g.load_cells.clone(),
            ..PadGeometry::default()
        };
        pg.validate()
            .map_err(|e| self.bad("geometry".to_string(), e.to_string().replace("pad.", "")))?;
        if g.load_cells.count != 3 {
            return Err(self.bad(
                "geometry.load_cells.count".to_string(),
                format!("{} cells, calibration supports 3", g.load_cells.count),
            ));
        }
        Ok(())
    }

    /// Each cell's scale, zero and linearity residual (pad `n`).
    fn cells(&self, n: &str, pc: &PadCalibration) -> Result<(), CalibrationFileError> {
        for (i, c) in pc.cells.iter().enumerate() {
            let f = |x: &str| format!("{n}.cells[{i}].{x}");
            if !(c.c.is_finite() && (SCALE_RANGE.0..=SCALE_RANGE.1).contains(&c.c.abs())) {
                return Err(self.bad(
                    f("c"),
                    format!(
                        "{} is outside the allowed range {} <= |c| <= {} N/count",
                        c.c, SCALE_RANGE.0, SCALE_RANGE.1
                    ),
                ));
            }
            let dmax = 8_388_608.0 * c.c.abs();
            self.range(
                f("d"),
                c.d,
                -dmax,
                dmax,
                "N (zero-force count in the HX711 range)",
            )?;
            self.range(f("s0"), c.s0, -8_388_608.0, 8_388_607.0, "counts")?;
            self.range(
                f("linearity_residual_n"),
                c.linearity_residual_n,
                0.0,
                1e3,
                "N",
            )?;
        }
        Ok(())
    }

    /// The CoP correction's term count, matrix shapes and coefficients.
    fn cop_correction(&self, n: &str, pc: &PadCalibration) -> Result<(), CalibrationFileError> {
        let t = pc.cop_correction.terms;
        if !(1..=6).contains(&t) {
            return Err(self.bad(
                format!("{n}.cop_correction.terms"),
                format!("{t} is outside the allowed range [1, 6]"),
            ));
        }
        for (name, m) in [("a", &pc.cop_correction.a), ("b", &pc.cop_correction.b)] {
            if m.len() != 3 || m.iter().any(|r| r.len() != t) {
                return Err(self.bad(
                    format!("{n}.cop_correction.{name}"),
                    format!("must be 3 rows (cells) of {t} coefficients (terms)"),
                ));
            }
            for (i, row) in m.iter().enumerate() {
                for (j, v) in row.iter().enumerate() {
                    let lim = CORRECTION_BOUND * CORRECTION_LENGTH_M.powi(1 - j as i32);
                    let unit = match 1 - j as i32 {
                        1 => "m".to_string(),
                        0 => "(unitless)".to_string(),
                        e => format!("m^{e}"),
                    };
                    self.range(
                        format!("{n}.cop_correction.{name}[{i}][{j}]"),
                        *v,
                        -lim,
                        lim,
                        &unit,
                    )?;
                }
            }
        }
        Ok(())
    }

    /// The cell positions: bounded, and not on one line.
    fn cell_positions(&self, n: &str, pc: &PadCalibration) -> Result<(), CalibrationFileError> {
        for (i, p) in pc.cell_positions.iter().enumerate() {
            for (k, v) in [p.x, p.y].into_iter().enumerate() {
                self.range(
                    format!("{n}.cell_positions[{i}][{k}]"),
                    v,
                    -MAX_CELL_POSITION_M,
                    MAX_CELL_POSITION_M,
                    "m",
                )?;
            }
        }
        let [a, b, c] = pc.cell_positions;
        let area = 0.5 * ((b - a).perp(&(c - a))).abs();
        if area < 1e-8 {
            return Err(self.bad(
                format!("{n}.cell_positions"),
                "the three cells are (nearly) on one line: no CoP can be located".to_string(),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cop_is_the_force_weighted_mean_and_absent_below_threshold() {
        let cells = [
            Vector2::new(0.0, 0.017),
            Vector2::new(-0.01472, -0.0085),
            Vector2::new(0.01472, -0.0085),
        ];
        // 2 N on cell 0, 1 N on cell 2: CoP = (2 s0 + s2)/3.
        let r = force_and_cop(&[2.0, 0.0, 1.0], &cells, 0.2);
        assert!((r.force - 3.0).abs() < 1e-15);
        let want = (cells[0] * 2.0 + cells[2]) / 3.0;
        assert!((r.cop.unwrap() - want).norm() < 1e-15);
        let r = force_and_cop(&[0.05, 0.05, -0.02], &cells, 0.2);
        assert!(r.cop.is_none());
        let r = force_and_cop(&[f64::NAN, 1.0, 1.0], &cells, 0.2);
        assert!(r.cop.is_none() && r.force.is_finite());
    }
}
