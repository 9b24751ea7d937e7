//! The paper-style figure of a run (Figs. 12–15): normal forces with the
//! force reference, CoP distances with the 10 mm threshold, and (simulator)
//! the box's motion relative to the pads (sliding at the contacts, twist
//! and rocking on the rims together; the metrics take them apart), stacked
//! against time.

use super::Outcome;
use super::metrics::Sample;
use crate::plot::{Band, Chart, HLine, PlotError, Series, stack_png, stack_svg};

const LEFT: [u8; 3] = [31, 119, 180];
const RIGHT: [u8; 3] = [214, 39, 40];
const REF: [u8; 3] = [40, 40, 40];
const TRUE_L: [u8; 3] = [120, 170, 220];
const TRUE_R: [u8; 3] = [240, 140, 140];

fn series(label: &str, color: [u8; 3], dashed: bool, points: Vec<[f64; 2]>) -> Series {
    Series {
        label: label.into(),
        points,
        color,
        dashed,
    }
}

/// The figure as PNG bytes; `title` heads the first panel.
pub fn png(outcome: &Outcome, title: &str, dead_zone: f64) -> Result<Vec<u8>, PlotError> {
    stack_png(&charts(outcome, title, dead_zone), 900, 300)
}

/// The same figure as SVG text.
pub fn svg(outcome: &Outcome, title: &str, dead_zone: f64) -> Result<String, PlotError> {
    stack_svg(&charts(outcome, title, dead_zone), 900, 300)
}

/// The samples' `f` against time (NaN where `f` is None).
fn pts(s: &[Sample], f: impl Fn(&Sample) -> Option<f64>) -> Vec<[f64; 2]> {
    s.iter().map(|r| [r.t, f(r).unwrap_or(f64::NAN)]).collect()
}

/// The figure's panels: force, CoP distance and (ground truth) the box's
/// motion in the pads.
fn charts(outcome: &Outcome, title: &str, dead_zone: f64) -> Vec<Chart> {
    let s = &outcome.samples;
    let t_end = s.last().map(|r| r.t).unwrap_or(1.0).max(1e-3);
    let x = Some((0.0, t_end));
    let mut charts = vec![
        force_chart(s, title, outcome.metrics.grasp_time, x),
        cop_chart(s, dead_zone, x),
    ];
    if s.iter().any(|r| r.slip_translation.is_some()) {
        charts.push(slip_chart(s, x));
    }
    charts
}

/// Both pads' normal forces and the reference.
fn force_chart(
    s: &[Sample],
    title: &str,
    grasp: Option<f64>,
    x_range: Option<(f64, f64)>,
) -> Chart {
    let mut force = Chart {
        title: format!(
            "{title}: normal force{}",
            grasp
                .map(|g| format!(" (grasped at {g:.2} s)"))
                .unwrap_or_default()
        ),
        x_label: "time (s)".into(),
        y_label: "force (N)".into(),
        series: vec![
            series("left", LEFT, false, pts(s, |r| Some(r.force[0]))),
            series("right", RIGHT, false, pts(s, |r| Some(r.force[1]))),
            series("reference", REF, true, pts(s, |r| Some(r.force_reference))),
        ],
        x_range,
        ..Chart::default()
    };
    force.series.retain(|c| !c.points.is_empty());
    force
}

/// Both pads' CoP distances (measured, and true where known) with the
/// dead zone.
fn cop_chart(s: &[Sample], dead_zone: f64, x_range: Option<(f64, f64)>) -> Chart {
    let mut cop_series = vec![
        series(
            "left",
            LEFT,
            false,
            pts(s, |r| r.cop_distance[0].map(|d| d * 1e3)),
        ),
        series(
            "right",
            RIGHT,
            false,
            pts(s, |r| r.cop_distance[1].map(|d| d * 1e3)),
        ),
    ];
    let has_truth = s.iter().any(|r| r.true_cop_distance.is_some());
    if has_truth {
        cop_series.push(series(
            "left (true)",
            TRUE_L,
            true,
            pts(s, |r| {
                r.true_cop_distance.and_then(|d| d[0]).map(|d| d * 1e3)
            }),
        ));
        cop_series.push(series(
            "right (true)",
            TRUE_R,
            true,
            pts(s, |r| {
                r.true_cop_distance.and_then(|d| d[1]).map(|d| d * 1e3)
            }),
        ));
    }
    Chart {
        title: "CoP distance from the pad centre".into(),
        x_label: "time (s)".into(),
        y_label: "CoP distance (mm)".into(),
        series: cop_series,
        bands: vec![Band {
            y0: 0.0,
            y1: dead_zone * 1e3,
            color: [200, 235, 200],
        }],
        hlines: vec![HLine {
            y: dead_zone * 1e3,
            label: format!("{:.0} mm", dead_zone * 1e3),
            color: [0, 120, 0],
        }],
        x_range,
        ..Chart::default()
    }
}

/// The box's motion relative to the pads (ground truth).
fn slip_chart(s: &[Sample], x_range: Option<(f64, f64)>) -> Chart {
    Chart {
        title: "box motion in the pads (ground truth: sliding, twist and rocking together)".into(),
        x_label: "time (s)".into(),
        y_label: "slip (mm, deg)".into(),
        series: vec![
            series(
                "translation (mm)",
                [148, 103, 189],
                false,
                pts(s, |r| r.slip_translation.map(|v| v * 1e3)),
            ),
            series(
                "rotation (deg)",
                [255, 127, 14],
                false,
                pts(s, |r| r.slip_rotation_deg),
            ),
        ],
        hlines: vec![HLine {
            y: 2.0,
            label: "2 mm / 2 deg".into(),
            color: [120, 120, 120],
        }],
        x_range,
        ..Chart::default()
    }
}
