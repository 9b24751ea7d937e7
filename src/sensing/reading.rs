//! Pad reading: normal force and centre of pressure from raw counts and a
//! calibration (paper eqs. 1–3 and §3.3), and the calibration file.

use std::path::Path;

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use super::Side;
use super::correction::CopCorrection;
use super::loadcell::CellFit;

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

/// Calibration of both pads, as written by `padgrip calibrate`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Calibration {
    /// Always [`CALIBRATION_FORMAT`].
    pub format: String,
    /// SHA-256 of the recording it was fitted from (hex).
    pub recording_sha256: String,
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
    #[error("calibration {path}: field {field} is not finite or out of range")]
    Value { path: String, field: String },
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
        let text = std::fs::read_to_string(path).map_err(|source| CalibrationFileError::Read {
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
        for side in Side::BOTH {
            let pc = cal.pad(side);
            let bad = |field: String| CalibrationFileError::Value {
                path: path.to_string(),
                field,
            };
            for (i, c) in pc.cells.iter().enumerate() {
                if !(c.c.is_finite() && c.c != 0.0 && c.d.is_finite()) {
                    return Err(bad(format!("{}.cells[{i}]", side.name())));
                }
            }
            let t = pc.cop_correction.terms;
            let ok_rows = |m: &Vec<Vec<f64>>| {
                m.len() == 3
                    && m.iter()
                        .all(|r| r.len() == t && r.iter().all(|v| v.is_finite()))
            };
            if t == 0 || !ok_rows(&pc.cop_correction.a) || !ok_rows(&pc.cop_correction.b) {
                return Err(bad(format!("{}.cop_correction", side.name())));
            }
            if !(pc.contact_threshold.is_finite() && pc.contact_threshold > 0.0) {
                return Err(bad(format!("{}.contact_threshold", side.name())));
            }
            if pc
                .cell_positions
                .iter()
                .any(|s| !(s.x.is_finite() && s.y.is_finite()))
            {
                return Err(bad(format!("{}.cell_positions", side.name())));
            }
        }
        Ok(cal)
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
