//! The calibration figures, as charts for [`crate::plot`] (this module
//! draws nothing itself):
//!
//! * [`cop_maps`], Fig. 6b-like, one chart per pad: the ground-truth holes
//!   (grey), measured CoPs (red) and corrected CoPs (blue), averaged per
//!   (hole, weight), marker shape by weight (circle, square, triangle as in
//!   the paper), the load cells (black rings) and the pad's edge (dashed);
//!   axes in mm, pad frame, equal scales. With a held-out recording also its
//!   true positions (grey crosses) and corrected CoPs (green).
//! * [`error_charts`]: per pad, each placement's mean CoP error against the
//!   load's distance from the pad centre.

use std::collections::BTreeMap;

use nalgebra::Vector2;

use super::Side;
use super::calibrate::{CalibrationFit, Evaluated, PadScore};
use crate::plot::{Chart, Ellipse, Marker, MarkerShape, Scatter, Series};

/// Chart size of one pad's CoP map, px (the two pads are stacked).
pub const COP_MAP_SIZE: (u32, u32) = (960, 600);
/// Chart size of one pad's error chart, px (the two pads are stacked).
pub const ERROR_CHART_SIZE: (u32, u32) = (1000, 420);

const TRUTH: [u8; 3] = [153, 153, 153];
const MEASURED: [u8; 3] = [214, 39, 40];
const CORRECTED: [u8; 3] = [31, 119, 180];
const HELDOUT_TRUTH: [u8; 3] = [119, 119, 119];
const HELDOUT_CORRECTED: [u8; 3] = [44, 160, 44];
const PAD_EDGE: [u8; 3] = [136, 136, 136];
const CELL: [u8; 3] = [0, 0, 0];
const KEY: [u8; 3] = [80, 80, 80];

const SHAPES: [MarkerShape; 3] = [
    MarkerShape::Circle,
    MarkerShape::Square,
    MarkerShape::Triangle,
];

fn mm(p: &Vector2<f64>) -> [f64; 2] {
    [p.x * 1e3, p.y * 1e3]
}

fn mark(shape: MarkerShape, size: f32, filled: bool) -> Marker {
    Marker {
        shape,
        size,
        filled,
    }
}

/// Mean measured and corrected CoP per (hole, weight).
/// (weight kg, truth, mean measured, mean corrected).
type Group = (f64, Vector2<f64>, Vector2<f64>, Vector2<f64>);

fn grouped(samples: &[Evaluated]) -> Vec<Group> {
    #[allow(clippy::type_complexity)]
    let mut m: BTreeMap<
        (i64, i64, i64),
        (f64, Vector2<f64>, Vector2<f64>, Vector2<f64>, usize),
    > = BTreeMap::new();
    for s in samples {
        let key = (
            (s.weight_kg * 1e6).round() as i64,
            (s.truth.x * 1e6).round() as i64,
            (s.truth.y * 1e6).round() as i64,
        );
        let e =
            m.entry(key)
                .or_insert((s.weight_kg, s.truth, Vector2::zeros(), Vector2::zeros(), 0));
        e.2 += s.measured;
        e.3 += s.corrected;
        e.4 += 1;
    }
    m.into_values()
        .map(|(w, t, a, b, n)| (w, t, a / n as f64, b / n as f64))
        .collect()
}

/// The Fig. 6b-like CoP map of each pad (left, right); `radius` is the pad
/// radius, m; `heldout` adds a held-out recording's loads.
pub fn cop_maps(
    fit: &CalibrationFit,
    radius: f64,
    heldout: Option<&[Option<PadScore>; 2]>,
) -> Vec<Chart> {
    Side::BOTH
        .into_iter()
        .map(|side| {
            let h = heldout.and_then(|h| h[side.index()].as_ref());
            cop_map(fit, side, radius, h)
        })
        .collect()
}

fn cop_map(fit: &CalibrationFit, side: Side, radius: f64, heldout: Option<&PadScore>) -> Chart {
    let pf = fit.pad(side);
    let r = &pf.report;
    let mut title = format!(
        "{} pad: CoP MAE {:.2} → {:.2} mm",
        side.name(),
        r.cop_measured_mae_mm,
        r.cop_corrected_mae_mm
    );
    if let Some(h) = heldout {
        title += &format!(
            "; held out: {} loads, corrected {:.2} mm",
            h.report.loaded_samples, h.report.cop_corrected_mae_mm
        );
    }
    let half = radius * 1e3 * 1.1; // mm shown either side
    let mut chart = Chart {
        title,
        x_label: "x (mm)".into(),
        y_label: "y (mm)".into(),
        x_range: Some((-half, half)),
        y_range: Some((-half, half)),
        equal_aspect: true,
        zero_lines: true,
        ellipses: vec![Ellipse {
            center: [0.0, 0.0],
            radii: [radius * 1e3; 2],
            color: PAD_EDGE,
            dashed: true,
        }],
        ..Chart::default()
    };
    chart.scatter.push(Scatter {
        label: "load cell".into(),
        points: pf.calibration.cell_positions.iter().map(mm).collect(),
        color: CELL,
        marker: mark(MarkerShape::Circle, 7.0, false),
    });
    chart.scatter.extend(placements(&grouped(&pf.samples)));
    if let Some(h) = heldout {
        chart.scatter.extend(heldout_marks(h));
    }
    chart
}

/// A marker kind of the CoP map: legend text, colour, filled, position.
type Kind = (&'static str, [u8; 3], bool, fn(&Group) -> Vector2<f64>);

/// Truth, measured and corrected markers per weight (shape by weight), then
/// a legend key for the shapes.
fn placements(groups: &[Group]) -> Vec<Scatter> {
    let key = |w: f64| (w * 1e6).round() as i64;
    let mut weights: Vec<i64> = groups.iter().map(|g| key(g.0)).collect();
    weights.sort_unstable();
    weights.dedup();
    let kinds: [Kind; 3] = [
        ("ground truth (hole)", TRUTH, true, |g| g.1),
        ("measured", MEASURED, false, |g| g.2),
        ("corrected", CORRECTED, false, |g| g.3),
    ];
    let mut out = Vec::new();
    for (label, color, filled, at) in kinds {
        for (j, &w) in weights.iter().enumerate() {
            out.push(Scatter {
                label: if j == 0 { label.into() } else { String::new() },
                points: groups
                    .iter()
                    .filter(|g| key(g.0) == w)
                    .map(|g| mm(&at(g)))
                    .collect(),
                color,
                marker: mark(SHAPES[j % 3], 3.2, filled),
            });
        }
    }
    for (j, &w) in weights.iter().enumerate() {
        out.push(Scatter {
            label: format!("{} kg", w as f64 / 1e6),
            points: Vec::new(),
            color: KEY,
            marker: mark(SHAPES[j % 3], 3.2, false),
        });
    }
    out
}

/// A held-out recording's true positions (crosses) and corrected CoPs,
/// averaged per placement.
fn heldout_marks(h: &PadScore) -> [Scatter; 2] {
    let g = grouped(&h.samples);
    [
        Scatter {
            label: "held out: true position".into(),
            points: g.iter().map(|g| mm(&g.1)).collect(),
            color: HELDOUT_TRUTH,
            marker: mark(MarkerShape::Cross, 3.0, false),
        },
        Scatter {
            label: "held out: corrected".into(),
            points: g.iter().map(|g| mm(&g.3)).collect(),
            color: HELDOUT_CORRECTED,
            marker: mark(MarkerShape::Circle, 2.2, true),
        },
    ]
}

/// Mean of `f` over the samples of each (weight, hole) placement, with the
/// placement's distance from the pad centre, mm: (distance, mean).
fn per_placement(samples: &[Evaluated], f: impl Fn(&Evaluated) -> f64) -> Vec<[f64; 2]> {
    let mut m: std::collections::BTreeMap<(i64, i64, i64), (f64, f64, usize)> =
        std::collections::BTreeMap::new();
    for s in samples {
        let key = (
            (s.weight_kg * 1e6).round() as i64,
            (s.truth.x * 1e7).round() as i64,
            (s.truth.y * 1e7).round() as i64,
        );
        let e = m.entry(key).or_insert((s.truth.norm() * 1e3, 0.0, 0));
        e.1 += f(s);
        e.2 += 1;
    }
    m.into_values().map(|(d, v, n)| [d, v / n as f64]).collect()
}

/// Points drawn as dots (a NaN between every two).
fn dots(points: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    let mut out = Vec::with_capacity(2 * points.len());
    for p in points {
        out.push(p);
        out.push([f64::NAN, f64::NAN]);
    }
    out
}

/// Per pad, the CoP error of each placement (mean over its samples)
/// against the load's distance from the pad centre: raw (red) and
/// corrected (blue) on the session, corrected on the held-out recording
/// (green), with the mean errors as dashed lines.
pub fn error_charts(fit: &CalibrationFit, heldout: Option<&[Option<PadScore>; 2]>) -> Vec<Chart> {
    let err = |s: &Evaluated, p: &Vector2<f64>| (p - s.truth).norm() * 1e3;
    let mut charts = Vec::new();
    for side in Side::BOTH {
        let pf = fit.pad(side);
        let r = &pf.report;
        let loho = r
            .cop_loho_mae_mm
            .map_or(String::new(), |v| format!(", LOHO {v:.2}"));
        let mut series = vec![
            Series {
                label: format!("raw, session (mean {:.2})", r.cop_measured_mae_mm),
                points: dots(per_placement(&pf.samples, |s| err(s, &s.measured))),
                color: [214, 39, 40],
                dashed: false,
            },
            Series {
                label: format!(
                    "corrected, session (mean {:.2}{loho})",
                    r.cop_corrected_mae_mm
                ),
                points: dots(per_placement(&pf.samples, |s| err(s, &s.corrected))),
                color: [31, 119, 180],
                dashed: false,
            },
        ];
        if let Some(Some(h)) = heldout.map(|h| &h[side.index()]) {
            series.push(Series {
                label: format!("raw, held out (mean {:.2})", h.report.cop_measured_mae_mm),
                points: dots(per_placement(&h.samples, |s| err(s, &s.measured))),
                color: [255, 160, 60],
                dashed: false,
            });
            series.push(Series {
                label: format!(
                    "corrected, held out (mean {:.2})",
                    h.report.cop_corrected_mae_mm
                ),
                points: dots(per_placement(&h.samples, |s| err(s, &s.corrected))),
                color: [44, 160, 44],
                dashed: false,
            });
        }
        let top = series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p[1]))
            .filter(|v| v.is_finite())
            .fold(1.0, f64::max);
        charts.push(Chart {
            title: format!("{} pad: CoP error per placement (mm)", side.name()),
            x_label: "distance of the load from the pad centre (mm)".into(),
            y_label: "CoP error (mm)".into(),
            series,
            y_range: Some((0.0, 1.15 * top)),
            ..Chart::default()
        });
    }
    charts
}
