//! Geometry of one force-sensing gripping pad, shared by the robot
//! configuration, sensing, contact mechanics and the simulator.
//!
//! Pad frame: origin at the centre of the contact face, +z the pad normal
//! pointing into the object, x/y in the face. All lengths in metres.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use crate::check::{Invalid, ensure, invalid, rule};

/// Which arm / pad.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Side {
    Left,
    Right,
}

impl Side {
    /// Both, left first (the order of q, of the wire frame and of files).
    pub const BOTH: [Side; 2] = [Side::Left, Side::Right];

    /// Name used in files ("left", "right").
    pub fn name(self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
        }
    }

    /// Index in the wire frame (0 left, 1 right).
    pub fn index(self) -> usize {
        match self {
            Side::Left => 0,
            Side::Right => 1,
        }
    }

    pub fn from_name(s: &str) -> Option<Self> {
        match s {
            "left" => Some(Side::Left),
            "right" => Some(Side::Right),
            _ => None,
        }
    }
}

/// Load cells on a circle inside the pad, equally spaced.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoadCellLayout {
    /// Number of load cells (the paper's pad has 3).
    pub count: usize,
    /// Radius of the circle the cells sit on, m (default 0.017).
    pub circle_radius: f64,
    /// Angle of the first cell from the pad's +x axis, degrees (default 90).
    pub first_angle_deg: f64,
}

/// One ring of calibration holes: `count` holes equally spaced on a circle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HoleRing {
    /// Number of holes in the ring (1 with radius 0 is the centre hole).
    pub count: usize,
    /// Ring radius, m.
    pub radius: f64,
    /// Angle of the first hole from +x, degrees (default 0).
    #[serde(default)]
    pub first_angle_deg: f64,
}

/// Most load cells per pad (the NAO pads have 3).
pub const MAX_LOAD_CELLS: usize = 16;
/// Most rings in a calibration hole pattern.
pub const MAX_HOLE_RINGS: usize = 16;
/// Most holes in one ring.
pub const MAX_HOLES_PER_RING: usize = 64;

/// Geometry and mount of a gripping pad.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PadGeometry {
    /// Contact-face radius R, m (default 0.025).
    pub radius: f64,
    /// Load-cell layout (default: 3 cells at 120° on a 17 mm circle, first at +y).
    pub load_cells: LoadCellLayout,
    /// Calibration hole pattern (default: centre + 6 at 8 mm + 12 at 16 mm = 19 holes).
    pub holes: Vec<HoleRing>,
    /// Universal-joint range of the compliant mount, ± degrees (default 25).
    pub mount_limit_deg: f64,
    /// Rotational stiffness of the wave-disk spring about a tilt axis, N·m/rad
    /// (default 0.5: an estimate, axial rate ~10 N/mm acting on a 10 mm ring,
    /// K = k·ρ²/2).
    pub mount_stiffness: f64,
}

impl Default for PadGeometry {
    fn default() -> Self {
        Self {
            radius: 0.025,
            load_cells: LoadCellLayout {
                count: 3,
                circle_radius: 0.017,
                first_angle_deg: 90.0,
            },
            holes: vec![
                HoleRing {
                    count: 1,
                    radius: 0.0,
                    first_angle_deg: 0.0,
                },
                HoleRing {
                    count: 6,
                    radius: 0.008,
                    first_angle_deg: 0.0,
                },
                HoleRing {
                    count: 12,
                    radius: 0.016,
                    first_angle_deg: 0.0,
                },
            ],
            mount_limit_deg: 25.0,
            mount_stiffness: 0.5,
        }
    }
}

/// `field` holds `value` instead of `expected`, worded as one sentence
/// (`pad.radius must be in [0.001, 0.5] m, got 0.9`).
fn bad(field: &str, expected: String, value: impl std::fmt::Display) -> Invalid {
    invalid(field, expected, value).sentence()
}

fn ring(count: usize, radius: f64, first_angle_deg: f64) -> Vec<Vector2<f64>> {
    (0..count)
        .map(|i| {
            let a = first_angle_deg.to_radians() + std::f64::consts::TAU * i as f64 / count as f64;
            Vector2::new(radius * a.cos(), radius * a.sin())
        })
        .collect()
}

impl PadGeometry {
    /// Load-cell positions s_i in the pad frame, m.
    pub fn cell_positions(&self) -> Vec<Vector2<f64>> {
        let l = &self.load_cells;
        ring(l.count, l.circle_radius, l.first_angle_deg)
    }

    /// Calibration-hole positions in the pad frame, m, ring by ring.
    pub fn hole_positions(&self) -> Vec<Vector2<f64>> {
        self.holes
            .iter()
            .flat_map(|h| ring(h.count, h.radius, h.first_angle_deg))
            .collect()
    }

    /// Check the geometry is physically meaningful; the error names the
    /// field (`pad.radius must be in [0.001, 0.5] m, got 0.9`).
    pub fn validate(&self) -> Result<(), Invalid> {
        // Bounds on counts (documented in docs/robot-config.md) keep every
        // per-cell and per-hole allocation small.
        let pos = |v: f64| v.is_finite() && v > 0.0;
        ensure(
            self.radius.is_finite() && (0.001..=0.5).contains(&self.radius),
            || {
                bad(
                    "pad.radius",
                    "must be in [0.001, 0.5] m".into(),
                    self.radius,
                )
            },
        )?;
        let l = &self.load_cells;
        ensure((3..=MAX_LOAD_CELLS).contains(&l.count), || {
            bad(
                "pad.load_cells.count",
                format!("must be in 3..={MAX_LOAD_CELLS} (3 locate a CoP)"),
                l.count,
            )
        })?;
        ensure(
            pos(l.circle_radius) && l.circle_radius < self.radius,
            || {
                bad(
                    "pad.load_cells.circle_radius",
                    format!("must be in (0, radius = {}) m", self.radius),
                    l.circle_radius,
                )
            },
        )?;
        ensure(l.first_angle_deg.is_finite(), || {
            rule("pad.load_cells.first_angle_deg", "must be finite").sentence()
        })?;
        self.validate_holes()?;
        ensure(
            self.mount_limit_deg > 0.0 && self.mount_limit_deg < 90.0,
            || {
                bad(
                    "pad.mount_limit_deg",
                    "must be in (0, 90)".into(),
                    self.mount_limit_deg,
                )
            },
        )?;
        ensure(pos(self.mount_stiffness), || {
            bad(
                "pad.mount_stiffness",
                "must be > 0 N·m/rad".into(),
                self.mount_stiffness,
            )
        })
    }

    /// The hole rings: how many, and each ring's count and radius.
    fn validate_holes(&self) -> Result<(), Invalid> {
        ensure(self.holes.len() <= MAX_HOLE_RINGS, || {
            invalid(
                "pad.holes",
                format!("at most {MAX_HOLE_RINGS} rings"),
                self.holes.len(),
            )
        })?;
        for (i, h) in self.holes.iter().enumerate() {
            ensure((1..=MAX_HOLES_PER_RING).contains(&h.count), || {
                bad(
                    &format!("pad.holes[{i}].count"),
                    format!("must be in 1..={MAX_HOLES_PER_RING}"),
                    h.count,
                )
            })?;
            ensure(
                h.radius.is_finite() && h.radius >= 0.0 && h.radius < self.radius,
                || {
                    bad(
                        &format!("pad.holes[{i}].radius"),
                        format!("must be in [0, radius = {}) m", self.radius),
                        h.radius,
                    )
                },
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_pattern_is_the_papers() {
        let g = PadGeometry::default();
        g.validate().unwrap();
        assert_eq!(g.hole_positions().len(), 19);
        let c = g.cell_positions();
        assert_eq!(c.len(), 3);
        // First cell on +y, then 120° apart: centroid at the pad centre.
        assert!((c[0] - Vector2::new(0.0, 0.017)).norm() < 1e-15);
        let centroid = (c[0] + c[1] + c[2]) / 3.0;
        assert!(centroid.norm() < 1e-15);
        for p in &c {
            assert!((p.norm() - 0.017).abs() < 1e-15);
        }
    }

    #[test]
    fn validate_names_the_field() {
        let mut g = PadGeometry::default();
        g.load_cells.circle_radius = 0.03;
        let e = g.validate().unwrap_err();
        assert_eq!(e.field, "pad.load_cells.circle_radius");
        assert_eq!(
            e.to_string(),
            "pad.load_cells.circle_radius must be in (0, radius = 0.025) m, got 0.03"
        );
    }
}
