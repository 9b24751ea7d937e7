//! Pressure fields over a disk pad, normalised to unit normal force
//! (`∫ p₁ dA = 1`, units 1/m²); multiply by f_n for pressure in Pa.
//!
//! * uniform: `p₁ = 1/(πR²)`;
//! * linear (tilted pad on a wave spring, the paper's eq. `p = a x + p₀`
//!   generalised to any CoP direction): `p₁ = (1 + 4 P·x/R²)/(πR²)`, whose
//!   CoP is `P`; non-negative only while `|P| ≤ R/4`;
//! * clipped linear (`R/4 < |P| < R`): a rigid tilted pad pressing an elastic
//!   layer, pressure ∝ penetration where it is positive:
//!   `p₁ = max(0, n·x − s)/M₀` with `n = P/|P|`; the contact region is the
//!   circular segment `n·x ≥ s` and `s` is solved so that the CoP is `P`;
//! * sampled: point forces `F_i` at points `r_i` (normalised by their sum).

use std::f64::consts::PI;

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use super::{Error, cop_inside, finite, non_negative};

/// Which kind of field this is (for reports).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FieldKind {
    Uniform,
    Linear,
    ClippedLinear,
    Sampled,
}

/// Contact region of a linear-pressure field: the segment `n·x ≥ s` of the
/// disk of radius `radius` (`s = −R` is the whole disk).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Segment {
    pub radius: f64,
    /// Unit direction of the pressure gradient (the CoP direction).
    pub n: Vector2<f64>,
    /// Offset of the chord; `≤ −R` means the whole disk.
    pub s: f64,
}

impl Segment {
    pub fn is_disk(&self) -> bool {
        self.s <= -self.radius
    }
    /// Half-angle φ of the segment's arc (cos φ = s/R), π for the whole disk.
    pub fn half_angle(&self) -> f64 {
        if self.is_disk() {
            PI
        } else {
            (self.s / self.radius).clamp(-1.0, 1.0).acos()
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Repr {
    /// `p₁(x) = p0 + g·x` on `region`.
    Linear {
        region: Segment,
        p0: f64,
        g: Vector2<f64>,
    },
    /// Point weights (sum 1) at points.
    Points {
        points: Vec<Vector2<f64>>,
        weights: Vec<f64>,
    },
}

/// A normalised pressure field over a disk pad (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct PressureField {
    radius: f64,
    kind: FieldKind,
    cop: Vector2<f64>,
    pub(crate) repr: Repr,
}

/// Whether `cop` passes [`cop_inside`] (finite and strictly inside the
/// pad): the check without building the field names, which only an error
/// needs (the planner checks a few hundred CoPs per plan).
pub(crate) fn cop_ok(cop: &Vector2<f64>, radius: f64) -> bool {
    cop.x.is_finite() && cop.y.is_finite() && cop.norm() < radius
}

/// [`cop_inside`], naming the field only when the check fails.
fn check_cop(field: &str, cop: &Vector2<f64>, radius: f64) -> Result<(), Error> {
    if cop_ok(cop, radius) {
        Ok(())
    } else {
        cop_inside(field, cop, radius)
    }
}

/// Moments of the circular segment `x ≥ s` (x along n) of a disk of radius R:
/// returns `(I0, I1, I2) = ∫ x^k dA`, k = 0, 1, 2.
///
/// With `s = R cos φ`: `I0 = R²(φ − sin φ cos φ)`, `I1 = ⅔ (R² − s²)^{3/2}`,
/// `I2 = R⁴/4 · (φ − sin 4φ / 4)`.
pub(crate) fn segment_moments(radius: f64, phi: f64) -> (f64, f64, f64) {
    let r2 = radius * radius;
    let (sp, cp) = phi.sin_cos();
    let i0 = r2 * (phi - sp * cp);
    let i1 = 2.0 / 3.0 * (r2 * sp * sp).powf(1.5);
    let i2 = r2 * r2 / 4.0 * (phi - (4.0 * phi).sin() / 4.0);
    (i0, i1, i2)
}

/// CoP distance of the clipped field `max(0, x − s)` with `s = R cos φ`, and
/// its normaliser `M₀ = ∫ (x − s) dA`.
fn clipped_cop(radius: f64, phi: f64) -> (f64, f64) {
    let s = radius * phi.cos();
    let (i0, i1, i2) = segment_moments(radius, phi);
    let m0 = i1 - s * i0;
    let m1 = i2 - s * i1;
    (m1 / m0, m0)
}

impl PressureField {
    /// Uniform pressure over the disk (CoP at the centre).
    pub fn uniform(radius: f64) -> Result<Self, Error> {
        super::in_range("radius", radius, super::RADIUS_RANGE_M)?;
        Ok(Self {
            radius,
            kind: FieldKind::Uniform,
            cop: Vector2::zeros(),
            repr: Repr::Linear {
                region: Segment {
                    radius,
                    n: Vector2::x(),
                    s: -radius,
                },
                p0: 1.0 / (PI * radius * radius),
                g: Vector2::zeros(),
            },
        })
    }

    /// Linear pressure with CoP `cop` (the paper's tilted pad); needs
    /// `|cop| ≤ R/4` so that the pressure stays non-negative.
    pub fn linear(radius: f64, cop: Vector2<f64>) -> Result<Self, Error> {
        super::in_range("radius", radius, super::RADIUS_RANGE_M)?;
        check_cop("cop", &cop, radius)?;
        if cop.norm() > radius / 4.0 * (1.0 + 1e-12) {
            return Err(Error::OutOfRange {
                field: "cop".into(),
                range: format!("|cop| <= R/4 = {} m for a linear field", radius / 4.0),
                value: cop.norm(),
            });
        }
        let area = PI * radius * radius;
        let n = if cop.norm() > 0.0 {
            cop / cop.norm()
        } else {
            Vector2::x()
        };
        Ok(Self {
            radius,
            kind: FieldKind::Linear,
            cop,
            repr: Repr::Linear {
                region: Segment {
                    radius,
                    n,
                    s: -radius,
                },
                p0: 1.0 / area,
                // a = 4|P|/(πR⁴) per unit normal force (the paper's a / f_n).
                g: cop * (4.0 / (area * radius * radius)),
            },
        })
    }

    /// Clipped linear pressure (partial contact) with CoP `cop`,
    /// `R/4 ≤ |cop| < R`.
    pub fn clipped(radius: f64, cop: Vector2<f64>) -> Result<Self, Error> {
        super::in_range("radius", radius, super::RADIUS_RANGE_M)?;
        check_cop("cop", &cop, radius)?;
        let d = cop.norm();
        if d < radius / 4.0 * (1.0 - 1e-12) {
            return Err(Error::OutOfRange {
                field: "cop".into(),
                range: format!("R/4 = {} m <= |cop| < R for a clipped field", radius / 4.0),
                value: d,
            });
        }
        let n = cop / d;
        // CoP distance decreases from R (φ → 0) to R/4 (φ = π): bisect on φ.
        let (mut lo, mut hi) = (0.0_f64, PI);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if clipped_cop(radius, mid).0 > d {
                lo = mid;
            } else {
                hi = mid;
            }
            if hi - lo < 1e-15 {
                break;
            }
        }
        let phi = 0.5 * (lo + hi);
        let (_, m0) = clipped_cop(radius, phi);
        let s = radius * phi.cos();
        if phi >= PI {
            return Self::linear(radius, cop);
        }
        Ok(Self {
            radius,
            kind: FieldKind::ClippedLinear,
            cop,
            repr: Repr::Linear {
                region: Segment { radius, n, s },
                p0: -s / m0,
                g: n / m0,
            },
        })
    }

    /// Elastic-layer model for a measured CoP: linear while `|cop| ≤ R/4`,
    /// clipped linear beyond.
    pub fn from_cop(radius: f64, cop: Vector2<f64>) -> Result<Self, Error> {
        super::in_range("radius", radius, super::RADIUS_RANGE_M)?;
        check_cop("cop", &cop, radius)?;
        if cop.norm() <= radius / 4.0 {
            Self::linear(radius, cop)
        } else {
            Self::clipped(radius, cop)
        }
    }

    /// General sampled field: normal forces `forces[i] ≥ 0` (N, or any unit:
    /// they are normalised) at `points[i]` inside the pad.
    pub fn sampled(
        radius: f64,
        points: Vec<Vector2<f64>>,
        forces: Vec<f64>,
    ) -> Result<Self, Error> {
        super::in_range("radius", radius, super::RADIUS_RANGE_M)?;
        if points.is_empty() || points.len() != forces.len() {
            return Err(Error::BadField {
                field: "sampled field".into(),
                reason: format!(
                    "need as many forces as points (>= 1), got {} points and {} forces",
                    points.len(),
                    forces.len()
                ),
            });
        }
        let mut total = 0.0;
        for (i, (p, f)) in points.iter().zip(&forces).enumerate() {
            finite(&format!("points[{i}].x"), p.x)?;
            finite(&format!("points[{i}].y"), p.y)?;
            if p.norm() > radius * (1.0 + 1e-12) {
                return Err(Error::CopOutsidePad {
                    field: format!("points[{i}]"),
                    x: p.x,
                    y: p.y,
                    norm: p.norm(),
                    radius,
                });
            }
            total += non_negative(&format!("forces[{i}]"), *f)?;
        }
        if total <= 0.0 {
            return Err(Error::BadField {
                field: "forces".into(),
                reason: "total normal force is zero".into(),
            });
        }
        let weights: Vec<f64> = forces.iter().map(|f| f / total).collect();
        let cop = points
            .iter()
            .zip(&weights)
            .fold(Vector2::zeros(), |a, (p, w)| a + p * *w);
        Ok(Self {
            radius,
            kind: FieldKind::Sampled,
            cop,
            repr: Repr::Points { points, weights },
        })
    }

    /// Pad radius R, m.
    pub fn radius(&self) -> f64 {
        self.radius
    }
    /// Kind of field.
    pub fn kind(&self) -> FieldKind {
        self.kind
    }
    /// Centre of pressure, pad frame, m (exact for the analytic fields).
    pub fn cop(&self) -> Vector2<f64> {
        self.cop
    }

    /// `∫ p₁ |r| dA` (m) when the field is the uniform disk (a linear field
    /// with a centred CoP), `None` otherwise: `2R/3`. For this centrally
    /// symmetric field the sliding power is bounded below by `|v|` and by
    /// `|ω| ∫ p₁ |r| dA`, which bounds the exact minimum normal force of a
    /// pure force by `|f|/μ` and of a pure moment by `|τ|/(μ ∫ p₁ |r| dA)`
    /// (see [`super::grasp::Prepared::squeeze_exact_bound`]).
    pub fn symmetric_radial_moment(&self) -> Option<f64> {
        self.is_uniform_disk().then(|| 2.0 * self.radius / 3.0)
    }

    /// Whether the field is the uniform pressure on the whole disk (built
    /// by [`PressureField::uniform`], or linear with a centred CoP), whose
    /// limit surface [`super::uniform`] has in closed form.
    pub fn is_uniform_disk(&self) -> bool {
        matches!(&self.repr, Repr::Linear { region, g, .. } if region.is_disk() && *g == Vector2::zeros())
    }
    /// Normalised pressure `p₁(x)` at `x` (1/m²; 0 outside the contact).
    /// For a sampled field this is undefined (point forces) and returns 0.
    pub fn pressure(&self, x: &Vector2<f64>) -> f64 {
        match &self.repr {
            Repr::Linear { region, p0, g } => {
                if x.norm() > self.radius || region.n.dot(x) < region.s {
                    0.0
                } else {
                    (p0 + g.dot(x)).max(0.0)
                }
            }
            Repr::Points { .. } => 0.0,
        }
    }
    /// Fraction of the pad face in contact (1 for full contact).
    pub fn contact_fraction(&self) -> f64 {
        match &self.repr {
            Repr::Linear { region, .. } => {
                if region.is_disk() {
                    1.0
                } else {
                    let (i0, _, _) = segment_moments(self.radius, region.half_angle());
                    i0 / (PI * self.radius * self.radius)
                }
            }
            Repr::Points { .. } => f64::NAN,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clipped_cop_limits() {
        // φ = π is the whole disk: CoP of max(0, x + R) = R/4.
        let r = 0.025;
        let (d, m0) = clipped_cop(r, PI);
        assert!((d - r / 4.0).abs() < 1e-15);
        assert!((m0 - PI * r.powi(3)).abs() < 1e-18);
        // Small φ: CoP tends to R.
        assert!(clipped_cop(r, 1e-3).0 > 0.999 * r);
    }

    #[test]
    fn clipped_field_hits_requested_cop() {
        let r = 0.025;
        for frac in [0.26, 0.4, 0.7, 0.95] {
            let cop = Vector2::new(0.6, -0.8) * (frac * r);
            let f = PressureField::clipped(r, cop).unwrap();
            let Repr::Linear { region, .. } = f.repr else {
                panic!()
            };
            let (d, _) = clipped_cop(r, region.half_angle());
            assert!((d - frac * r).abs() < 1e-13 * r, "frac {frac}");
        }
    }
}
