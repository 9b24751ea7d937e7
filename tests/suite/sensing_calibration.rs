//! Calibration fit on synthetic sessions built with the shared model.

use nalgebra::Vector2;
use padgrip::pad::PadGeometry;
use padgrip::sensing::Side;
use padgrip::sensing::calibrate::{CalibrateError, FitSettings, fit};
use padgrip::sensing::model::{GRAVITY, PadLoad, PadSensorModel, SensorParams};
use padgrip::sensing::recording::Sample;
use padgrip::sensing::session::{SessionSpec, generate};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// A perfect sensor's session with unrounded counts.
fn perfect_session(counts_per_newton: f64) -> (Vec<Sample>, PadSensorModel) {
    let g = PadGeometry::default();
    let params = SensorParams {
        counts_per_newton,
        ..SensorParams::perfect()
    };
    let m = PadSensorModel::sample(&g, &params, &mut ChaCha8Rng::seed_from_u64(0)).unwrap();
    let mut out = Vec::new();
    for pad in Side::BOTH {
        for _ in 0..5 {
            out.push(Sample {
                line: out.len() + 2,
                pad,
                weight_kg: 0.0,
                hole: [0.0, 0.0],
                counts: m.ideal_counts(&[0.0; 3]),
                t_s: None,
            });
        }
        for w in [0.2, 0.5, 1.0] {
            for h in g.hole_positions() {
                let load = PadLoad {
                    normal_force: w * GRAVITY,
                    cop: h,
                };
                out.push(Sample {
                    line: out.len() + 2,
                    pad,
                    weight_kg: w,
                    hole: [h.x, h.y],
                    counts: m.ideal_counts(&m.cell_forces(&load)),
                    t_s: None,
                });
            }
        }
    }
    (out, m)
}

#[test]
fn perfect_sensor_is_left_unchanged() {
    // S_i = g·f_i with g = 123 456 counts/N, zero offset: the fit must give
    // c = 1/g, d = 0, a zero CoP correction, and errors of 0 (to 1e-9).
    let (samples, _) = perfect_session(123_456.0);
    let f = fit(&samples, &PadGeometry::default(), &FitSettings::default()).unwrap();
    for side in Side::BOTH {
        let p = f.pad(side);
        for c in &p.calibration.cells {
            assert!((c.c * 123_456.0 - 1.0).abs() < 1e-9, "c = {}", c.c);
            assert!(c.d.abs() < 1e-9);
        }
        let cc = &p.calibration.cop_correction;
        for v in cc.a.iter().chain(&cc.b).flatten() {
            // Coefficients of d^j have units m^(1-j); scaled by 17 mm^j they
            // are displacements in m and must vanish.
            assert!(v.abs() < 1e-9, "coefficient {v}");
        }
        for s in &p.samples {
            assert!((s.corrected - s.measured).norm() < 1e-9);
            assert!((s.measured - s.truth).norm() < 1e-9);
        }
        assert!(p.report.force_mae_n < 1e-9);
        assert!(p.report.cop_corrected_mae_mm < 1e-6);
    }
}

#[test]
fn least_squares_scale_equals_the_two_point_formula_on_one_weight() {
    // With one weight at the centre only (each cell carries G/3) the
    // balance Σ c_i ΔS_i = G is underdetermined; with a weight on each cell
    // position it is the paper's per-cell formula b = (S_G − S_0)/G.
    let g = PadGeometry::default();
    let params = SensorParams {
        counts_per_newton: 90_000.0,
        ..SensorParams::perfect()
    };
    let m = PadSensorModel::sample(&g, &params, &mut ChaCha8Rng::seed_from_u64(0)).unwrap();
    let mut samples = Vec::new();
    let mut push = |w: f64, h: Vector2<f64>| {
        let c = m.ideal_counts(&m.cell_forces(&PadLoad {
            normal_force: w * GRAVITY,
            cop: h,
        }));
        samples.push(Sample {
            line: samples.len() + 2,
            pad: Side::Left,
            weight_kg: w,
            hole: [h.x, h.y],
            counts: c,
            t_s: None,
        });
    };
    push(0.0, Vector2::zeros());
    for s in g.cell_positions() {
        for _ in 0..3 {
            push(0.5, s);
        }
    }
    let fit = padgrip::sensing::calibrate::fit_pad(
        Side::Left,
        &samples,
        &padgrip::sensing::model::three_cells(&g).unwrap(),
        &FitSettings {
            terms: 1,
            ..FitSettings::default()
        },
    )
    .unwrap();
    let g_n = 0.5 * GRAVITY;
    for (i, c) in fit.calibration.cells.iter().enumerate() {
        let two = padgrip::sensing::CellFit::two_point(0.0, 90_000.0 * g_n, g_n).unwrap();
        assert!((c.c - two.c).abs() < 1e-15, "cell {i}");
    }
}

#[test]
fn synthetic_session_accuracy() {
    // Figures on the default model (seed 1) against what the model implies
    // (the issue's targets are `synthetic_session_meets_issue_targets`):
    // the raw CoP error is the bias the model was sized for (~5 mm), the
    // correction must reduce it, and the force is exact up to noise and
    // non-linearity because the bias conserves Σ f.
    let s = generate(&PadGeometry::default(), &SessionSpec::default(), 1).unwrap();
    let f = fit(&s.samples, &PadGeometry::default(), &FitSettings::default()).unwrap();
    for side in Side::BOTH {
        let r = &f.pad(side).report;
        assert!(
            (4.0..6.0).contains(&r.cop_measured_mae_mm),
            "{side:?} raw {}",
            r.cop_measured_mae_mm
        );
        assert!(
            r.cop_corrected_mae_mm < 0.5 * r.cop_measured_mae_mm,
            "{side:?} corrected {}",
            r.cop_corrected_mae_mm
        );
        assert!(r.cop_loho_mae_mm.unwrap() > r.cop_corrected_mae_mm);
        assert!(r.force_mae_n <= 0.02, "{side:?} force {}", r.force_mae_n);
        assert_eq!(r.holes, 19);
        assert_eq!(r.loaded_samples, 19 * 3 * 40);
        for x in r.linearity_residual_n {
            assert!(x > 0.0 && x < 0.01);
        }
    }
}

#[test]
fn synthetic_session_meets_issue_targets() {
    // Issue 5 targets on the default (clamped-kernel) model, seeds 1..=3:
    // corrected CoP MAE ≤ 1.0 mm in-sample and ≤ 1.3 mm leave-one-hole-out,
    // force MAE ≤ 0.02 N. Measured (docs/calibration.md): in-sample
    // 0.26–0.50 mm, held out 0.46–0.95 mm, force 0.001 N.
    for seed in 1..=3 {
        let s = generate(&PadGeometry::default(), &SessionSpec::default(), seed).unwrap();
        let f = fit(&s.samples, &PadGeometry::default(), &FitSettings::default()).unwrap();
        meets_targets(&f);
    }
}

fn meets_targets(f: &padgrip::sensing::CalibrationFit) {
    for side in Side::BOTH {
        let r = &f.pad(side).report;
        assert!(
            r.cop_corrected_mae_mm <= 1.0,
            "{side:?} in-sample {}",
            r.cop_corrected_mae_mm
        );
        assert!(
            r.cop_loho_mae_mm.unwrap() <= 1.3,
            "{side:?} held-out {:?}",
            r.cop_loho_mae_mm
        );
        assert!(r.force_mae_n <= 0.02);
    }
}

#[test]
fn softmax_bias_is_sized_alike_but_outside_the_correction_span() {
    // The earlier softmax kernel (still selectable) has the same ≈ 5 mm raw
    // error; the paper's per-cell correction leaves ≈ 2 mm of it (seed 1:
    // 2.04 / 2.01 mm in-sample, docs/calibration.md).
    let spec = SessionSpec {
        params: SensorParams::softmax_bias(),
        ..SessionSpec::default()
    };
    let s = generate(&PadGeometry::default(), &spec, 1).unwrap();
    let f = fit(&s.samples, &PadGeometry::default(), &FitSettings::default()).unwrap();
    for side in Side::BOTH {
        let r = &f.pad(side).report;
        assert!(
            (4.0..6.0).contains(&r.cop_measured_mae_mm),
            "{side:?} raw {}",
            r.cop_measured_mae_mm
        );
        assert!(
            r.cop_corrected_mae_mm > 1.5,
            "{side:?} corrected {}",
            r.cop_corrected_mae_mm
        );
        assert!(r.force_mae_n <= 0.02);
    }
}

#[test]
fn bad_sessions_name_the_pad() {
    let (samples, _) = perfect_session(100_000.0);
    let geom = PadGeometry::default();
    let set = FitSettings::default();
    // Only unloaded rows for the right pad.
    let s: Vec<Sample> = samples
        .iter()
        .copied()
        .filter(|s| s.pad == Side::Left || s.weight_kg == 0.0)
        .collect();
    assert_eq!(
        fit(&s, &geom, &set).unwrap_err(),
        CalibrateError::NoLoad { pad: "right" }
    );
    // Too few loaded samples on the left.
    let s: Vec<Sample> = samples
        .iter()
        .copied()
        .enumerate()
        .filter(|(k, s)| s.pad == Side::Right || s.weight_kg == 0.0 || *k < 10)
        .map(|(_, s)| s)
        .collect();
    assert!(matches!(
        fit(&s, &geom, &set).unwrap_err(),
        CalibrateError::TooFewSamples {
            pad: "left",
            samples: 5,
            params: 9,
            ..
        }
    ));
    // A cell whose counts never change.
    let s: Vec<Sample> = samples
        .iter()
        .map(|s| Sample {
            counts: [s.counts[0], 0.0, s.counts[2]],
            ..*s
        })
        .collect();
    assert_eq!(
        fit(&s, &geom, &set).unwrap_err(),
        CalibrateError::Degenerate {
            pad: "left",
            column: "count_1"
        }
    );
}

#[test]
fn cop_maps_draw_every_placement_as_markers() {
    use padgrip::plot::{MarkerShape, stack_png, stack_svg};
    use padgrip::sensing::plot::{COP_MAP_SIZE, cop_maps};
    let g = PadGeometry::default();
    let s = generate(&g, &SessionSpec::default(), 1).unwrap();
    let f = fit(&s.samples, &g, &FitSettings::default()).unwrap();
    let charts = cop_maps(&f, g.radius, None);
    assert_eq!(charts.len(), 2);
    let c = &charts[0];
    assert!(c.title.starts_with("left pad: CoP MAE ") && c.equal_aspect);
    // 19 holes × 3 weights, one marker set per (kind, weight); the shapes
    // follow the weights; the key has one entry per weight.
    let holes = g.hole_positions().len();
    let truth: Vec<_> = c
        .scatter
        .iter()
        .filter(|m| m.color == [153, 153, 153])
        .collect();
    assert_eq!(truth.len(), 3);
    assert_eq!(
        truth.iter().map(|m| m.points.len()).sum::<usize>(),
        3 * holes
    );
    let shapes: Vec<_> = truth.iter().map(|m| m.marker.shape).collect();
    assert_eq!(
        shapes,
        [
            MarkerShape::Circle,
            MarkerShape::Square,
            MarkerShape::Triangle
        ]
    );
    let key: Vec<_> = c
        .scatter
        .iter()
        .filter(|m| m.label.ends_with(" kg"))
        .map(|m| m.label.as_str())
        .collect();
    assert_eq!(key, ["0.2 kg", "0.5 kg", "1 kg"]);
    // A hole off the axes has a marker on it in the PNG (neither the white
    // background nor the grid's grey).
    let hole = g
        .hole_positions()
        .into_iter()
        .find(|p| p.x.abs() > 3e-3 && p.y.abs() > 3e-3)
        .unwrap();
    let (w, h) = COP_MAP_SIZE;
    let a = c.plot_area(w, h).unwrap();
    let px =
        a.left as f64 + (hole.x * 1e3 - a.x_range.0) / (a.x_range.1 - a.x_range.0) * a.width as f64;
    let py = (a.top + a.height) as f64
        - (hole.y * 1e3 - a.y_range.0) / (a.y_range.1 - a.y_range.0) * a.height as f64;
    let png = stack_png(&charts, w, h).unwrap();
    let pm = tiny_skia::Pixmap::decode_png(&png).unwrap();
    assert_eq!((pm.width(), pm.height()), (w, 2 * h));
    let p = pm.pixel(px as u32, py as u32).unwrap().demultiply();
    let p = [p.red(), p.green(), p.blue()];
    assert!(
        p != [255, 255, 255] && p != [228, 228, 228],
        "marker on the hole: {p:?}"
    );
    let svg = stack_svg(&charts, w, h).unwrap();
    assert!(svg.contains("left pad: CoP MAE") && svg.contains("right pad: CoP MAE"));
}
