//! The plotting module: tick placement, what lands where in the PNG, errors,
//! determinism.

use padgrip::plot::{
    Band, Chart, Ellipse, HLine, Marker, MarkerShape, PlotError, Scatter, Series, font, nice_ticks,
    stack_png, stack_svg,
};
use tiny_skia::Pixmap;

const RED: [u8; 3] = [200, 30, 30];

fn assert_ticks(got: &[f64], want: &[f64]) {
    assert_eq!(got.len(), want.len(), "ticks {got:?}, want {want:?}");
    for (g, w) in got.iter().zip(want) {
        assert!(
            (g - w).abs() <= 1e-12 * w.abs().max(1.0),
            "ticks {got:?}, want {want:?}"
        );
    }
}

/// Equal spacing, 1-2-5 step, covering [lo, hi].
fn check_covering(t: &[f64], lo: f64, hi: f64) -> f64 {
    assert!(t.len() >= 2, "{t:?}");
    let step = t[1] - t[0];
    for w in t.windows(2) {
        assert!((w[1] - w[0] - step).abs() <= 1e-9 * step, "uneven {t:?}");
    }
    let e = step.log10().floor();
    let m = step / 10f64.powf(e);
    assert!(
        [1.0, 2.0, 5.0, 10.0].iter().any(|c| (m - c).abs() < 1e-9),
        "step {step} not 1/2/5 x 10^k"
    );
    assert!(
        t[0] <= lo + 1e-12 && *t.last().unwrap() >= hi - 1e-12,
        "{t:?} does not cover [{lo}, {hi}]"
    );
    // Covering, not more: the outer ticks are within one step of the ends.
    assert!(
        t[0] > lo - step && *t.last().unwrap() < hi + step,
        "{t:?} too wide"
    );
    step
}

#[test]
fn nice_ticks_known_ranges() {
    // Exact decimal values (|error| <= 1e-12 relative): 3 x 0.2 must be 0.6.
    assert_ticks(&nice_ticks(0.0, 1.0, 5), &[0.0, 0.2, 0.4, 0.6, 0.8, 1.0]);
    assert_eq!(nice_ticks(0.0, 1.0, 5)[3], 0.6);
    assert_ticks(&nice_ticks(0.0, 10.0, 5), &[0.0, 2.0, 4.0, 6.0, 8.0, 10.0]);
    assert_ticks(
        &nice_ticks(0.0, 100.0, 10),
        &(0..=10).map(|k| 10.0 * k as f64).collect::<Vec<_>>(),
    );
    assert_ticks(&nice_ticks(-1.0, 1.0, 4), &[-1.0, -0.5, 0.0, 0.5, 1.0]);
    // Step 0.02 gives exactly 4 covering ticks (0.01 would give 5).
    assert_ticks(&nice_ticks(0.013, 0.047, 4), &[0.0, 0.02, 0.04, 0.06]);
    assert_ticks(
        &nice_ticks(0.013, 0.047, 5),
        &[0.01, 0.02, 0.03, 0.04, 0.05],
    );
    // Swapped bounds give the same ticks.
    assert_eq!(nice_ticks(1.0, 0.0, 5), nice_ticks(0.0, 1.0, 5));

    // (-3.7, 12.2, 6): step 2 gives -4..14 (10 ticks), step 5 gives -5..15
    // (5 ticks, closest to 6).
    let t = nice_ticks(-3.7, 12.2, 6);
    let step = check_covering(&t, -3.7, 12.2);
    assert!(step == 2.0 || step == 5.0, "step {step}");
    assert_ticks(&t, &[-5.0, 0.0, 5.0, 10.0, 15.0]);

    for (lo, hi, n) in [
        (0.0, 7.3, 5),
        (1e-4, 3.3e-4, 6),
        (-250.0, 1e3, 8),
        (17.0, 17.5, 5),
        (2.5e6, 9.1e6, 5),
    ] {
        let t = nice_ticks(lo, hi, n);
        check_covering(&t, lo, hi);
        // "About target": within a factor 2.5 of it.
        assert!(
            t.len() * 5 >= n * 2 && t.len() * 2 <= n * 5 + 2,
            "({lo}, {hi}, {n}) gave {} ticks",
            t.len()
        );
    }

    // Degenerate and bad input.
    assert_eq!(nice_ticks(3.0, 3.0, 5), vec![3.0]);
    assert_eq!(nice_ticks(0.0, 0.0, 5), vec![0.0]);
    assert!(nice_ticks(f64::NAN, 1.0, 5).is_empty());
    assert!(nice_ticks(0.0, f64::INFINITY, 5).is_empty());
    assert_ticks(&nice_ticks(0.0, 1.0, 0), &nice_ticks(0.0, 1.0, 1));
}

fn decode(png: &[u8]) -> Pixmap {
    Pixmap::decode_png(png).expect("valid PNG")
}

fn rgb(pm: &Pixmap, x: u32, y: u32) -> [u8; 3] {
    let p = pm.pixel(x, y).unwrap().demultiply();
    [p.red(), p.green(), p.blue()]
}

/// Within 60 (sum of |channel differences|) of `c`.
fn is_color(p: [u8; 3], c: [u8; 3]) -> bool {
    p.iter()
        .zip(c)
        .map(|(a, b)| (*a as i32 - b as i32).abs())
        .sum::<i32>()
        <= 60
}

/// Visibly tinted red (any anti-aliased trace of the red series).
fn reddish(p: [u8; 3]) -> bool {
    p[0] as i32 - p[1] as i32 > 30
}

fn flat_chart() -> Chart {
    Chart {
        title: "Flat".into(),
        x_label: "t (s)".into(),
        y_label: "F (N)".into(),
        series: vec![Series {
            label: String::new(),
            points: (0..=20).map(|i| [i as f64 * 0.5, 1.0]).collect(),
            color: RED,
            dashed: false,
        }],
        x_range: Some((0.0, 10.0)),
        y_range: Some((0.0, 2.0)),
        ..Chart::default()
    }
}

#[test]
fn horizontal_series_lands_on_the_middle_row() {
    let c = flat_chart();
    let (w, h) = (640, 400);
    let a = c.plot_area(w, h).unwrap();
    assert_eq!((a.x_range, a.y_range), ((0.0, 10.0), (0.0, 2.0)));
    let pm = decode(&c.png(w, h).unwrap());
    assert_eq!((pm.width(), pm.height()), (w, h));

    // The reported plot area is where the frame is: its left column and
    // bottom row are dark along their whole length.
    for y in a.top..a.top + a.height {
        assert!(
            rgb(&pm, a.left, y).iter().all(|c| *c < 100),
            "frame at ({}, {y})",
            a.left
        );
    }
    for x in a.left..a.left + a.width {
        assert!(
            rgb(&pm, x, a.top + a.height - 1).iter().all(|c| *c < 100),
            "frame at ({x}, bottom)"
        );
    }

    // y = 1 on [0, 2] is the vertical middle of the plot area.
    let mid = a.top as f64 + a.height as f64 / 2.0;
    let full_rows: Vec<u32> = (0..h)
        .filter(|&y| {
            (a.left..a.left + a.width)
                .filter(|&x| is_color(rgb(&pm, x, y), RED))
                .count()
                > a.width as usize / 2
        })
        .collect();
    assert!(!full_rows.is_empty(), "no row carries the series colour");
    for y in &full_rows {
        assert!(
            (*y as f64 + 0.5 - mid).abs() <= 2.0,
            "series row {y}, middle {mid}"
        );
    }
    // And no trace of it elsewhere (±3 px allows the anti-aliased edge).
    for y in 0..h {
        for x in 0..w {
            if reddish(rgb(&pm, x, y)) {
                assert!(
                    (y as f64 + 0.5 - mid).abs() <= 3.0,
                    "red pixel at ({x}, {y}), middle {mid}"
                );
            }
        }
    }
}

#[test]
fn labelled_series_gets_a_legend_sample() {
    let (w, h) = (640, 400);
    let mut c = flat_chart();
    let a = c.plot_area(w, h).unwrap();
    let mid = a.top as f64 + a.height as f64 / 2.0;
    // Longest horizontal run of series-coloured pixels away from the data row.
    let legend_run = |c: &Chart| {
        let pm = decode(&c.png(w, h).unwrap());
        let mut best = 0;
        for y in (0..h).filter(|&y| (y as f64 + 0.5 - mid).abs() > 4.0) {
            let mut run = 0;
            for x in 0..w {
                run = if is_color(rgb(&pm, x, y), RED) {
                    run + 1
                } else {
                    0
                };
                best = best.max(run);
            }
        }
        best
    };
    assert_eq!(legend_run(&c), 0);
    c.series[0].label = "y = 1".into();
    // The sample is a 28 px line (allow ±2 px for its anti-aliased ends).
    let run = legend_run(&c);
    assert!((26..=30).contains(&run), "legend sample run {run} px");
}

#[test]
fn nan_breaks_the_line() {
    let mut c = flat_chart();
    // A sloped line on [0, 10] with the point at x = 5 missing.
    c.series[0].points = (0..=10)
        .map(|i| {
            let x = i as f64;
            [x, if i == 5 { f64::NAN } else { 0.2 + 0.16 * x }]
        })
        .collect();
    let (w, h) = (640, 400);
    let a = c.plot_area(w, h).unwrap();
    let pm = decode(&c.png(w, h).unwrap());
    let sx = |x: f64| a.left as f64 + x / 10.0 * a.width as f64;
    let red_in_column = |x: u32| (0..h).any(|y| reddish(rgb(&pm, x, y)));
    // Gap between the finite neighbours x = 4 and x = 6 (3 px allowance for
    // the line's half width and anti-aliasing at the cut ends).
    let (g0, g1) = (
        (sx(4.0) + 3.0).ceil() as u32,
        (sx(6.0) - 3.0).floor() as u32,
    );
    assert!(g1 > g0 + 50, "gap too narrow to test: {g0}..{g1}");
    for x in g0..=g1 {
        assert!(!red_in_column(x), "series pixel in the gap at column {x}");
    }
    // The line is there on both sides.
    for x in [sx(1.5), sx(3.5), sx(6.5), sx(8.5)] {
        assert!(red_in_column(x as u32), "no series pixel at column {x}");
    }
}

#[test]
fn title_pixels_are_the_glyph_bits() {
    let mut c = flat_chart();
    let (w, h) = (640, 400);
    let band = c.plot_area(w, h).unwrap().title_band;
    let dark_in_band = |c: &Chart| {
        let pm = decode(&c.png(w, h).unwrap());
        (0..band)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .filter(|&(x, y)| rgb(&pm, x, y).iter().all(|v| *v < 100))
            .count()
    };
    c.title = "Normal force vs time".into();
    // Each set glyph bit is a 2 x 2 block of text pixels; nothing else is
    // drawn in the title band.
    let bits: u32 = c
        .title
        .chars()
        .map(|ch| font::glyph(ch).iter().map(|r| r.count_ones()).sum::<u32>())
        .sum();
    assert_eq!(dark_in_band(&c), 4 * bits as usize);
    c.title.clear();
    assert_eq!(dark_in_band(&c), 0);
}

#[test]
fn no_finite_data_is_an_error() {
    let mut c = flat_chart();
    c.series.clear();
    assert!(matches!(c.png(640, 400), Err(PlotError::NoData { .. })));
    c.series.push(Series {
        label: "all NaN".into(),
        points: vec![[0.0, f64::NAN], [f64::INFINITY, 1.0], [f64::NAN, f64::NAN]],
        color: RED,
        dashed: false,
    });
    let e = c.png(640, 400).unwrap_err();
    assert!(matches!(e, PlotError::NoData { .. }), "{e}");
    assert!(e.to_string().contains("Flat"), "error names the chart: {e}");

    let mut c = flat_chart();
    c.y_range = Some((2.0, 2.0));
    assert!(matches!(
        c.png(640, 400),
        Err(PlotError::EmptyRange { axis: "y", .. })
    ));
    c.y_range = Some((0.0, f64::NAN));
    assert!(matches!(
        c.png(640, 400),
        Err(PlotError::EmptyRange { axis: "y", .. })
    ));
    assert!(matches!(
        flat_chart().png(40, 30),
        Err(PlotError::TooSmall { .. })
    ));
    assert!(matches!(
        flat_chart().png(0, 400),
        Err(PlotError::TooSmall { .. })
    ));
    assert!(matches!(
        flat_chart().png(100_000, 400),
        Err(PlotError::TooLarge { .. })
    ));
    assert!(matches!(stack_png(&[], 640, 300), Err(PlotError::NoCharts)));
}

fn paper_like() -> (Chart, Chart) {
    let t: Vec<f64> = (0..=400).map(|i| i as f64 * 0.01).collect();
    let force = Chart {
        title: "Normal force".into(),
        x_label: "time (s)".into(),
        y_label: "normal force (N)".into(),
        series: vec![
            Series {
                label: "left pad".into(),
                points: t
                    .iter()
                    .map(|&t| [t, 4.0 * (1.0 - (-2.0 * t).exp())])
                    .collect(),
                color: [31, 119, 180],
                dashed: false,
            },
            Series {
                label: "reference".into(),
                points: vec![[0.0, 3.5], [4.0, 3.5]],
                color: [80, 80, 80],
                dashed: true,
            },
        ],
        ..Chart::default()
    };
    let cop = Chart {
        title: "CoP distance".into(),
        x_label: "time (s)".into(),
        y_label: "CoP distance (m)".into(),
        series: vec![Series {
            label: "left pad".into(),
            points: t
                .iter()
                .map(|&t| [t, 0.012 * (-t).exp() + 0.002 * (7.0 * t).sin().abs()])
                .collect(),
            color: [214, 39, 40],
            dashed: false,
        }],
        bands: vec![Band {
            y0: 0.0,
            y1: 0.01,
            color: [44, 160, 44],
        }],
        hlines: vec![HLine {
            y: 0.01,
            label: "10 mm".into(),
            color: [44, 120, 44],
        }],
        ..Chart::default()
    };
    (force, cop)
}

#[test]
fn auto_range_contains_the_data_with_margin() {
    let (force, cop) = paper_like();
    let a = force.plot_area(800, 360).unwrap();
    // Data x in [0, 4], y in [0, 4(1 - e^-8)]: 5 % margin each side, then
    // rounded outwards to a 1-2-5 step of about 1/20 of the span.
    let y_max = 4.0 * (1.0 - (-8.0f64).exp());
    assert!(
        a.x_range.0 <= -0.2 + 1e-12 && a.x_range.0 > -0.2 - 4.4 / 10.0,
        "{:?}",
        a.x_range
    );
    assert!(
        a.x_range.1 >= 4.2 - 1e-12 && a.x_range.1 < 4.2 + 4.4 / 10.0,
        "{:?}",
        a.x_range
    );
    assert!(
        a.y_range.0 <= -0.05 * y_max + 1e-12 && a.y_range.1 >= 1.05 * y_max - 1e-12,
        "{:?}",
        a.y_range
    );
    assert!(
        a.y_range.1 - a.y_range.0 < 1.1 * y_max * 1.2,
        "{:?}",
        a.y_range
    );
    // The band (0 .. 0.01) and hline are inside the CoP chart's y range.
    let b = cop.plot_area(800, 360).unwrap();
    assert!(b.y_range.0 < 0.0 && b.y_range.1 > 0.012, "{:?}", b.y_range);
}

#[test]
fn same_input_same_bytes_and_stack_height() {
    let (force, cop) = paper_like();
    let a = force.png(800, 360).unwrap();
    assert_eq!(a, force.png(800, 360).unwrap());
    assert_ne!(a, cop.png(800, 360).unwrap());
    let charts = [force.clone(), cop.clone(), force.clone()];
    let s = stack_png(&charts, 800, 300).unwrap();
    assert_eq!(s, stack_png(&charts, 800, 300).unwrap());
    let pm = decode(&s);
    assert_eq!((pm.width(), pm.height()), (800, 3 * 300));
    // The first and third panels are the same chart at the same layout.
    let row = 800 * 4;
    let data = pm.data();
    assert_eq!(data[..300 * row], data[600 * row..900 * row]);
    if std::env::var_os("PADGRIP_PLOT_SAMPLE").is_some() {
        std::fs::write(
            "plot_sample.png",
            stack_png(&[force, cop], 800, 360).unwrap(),
        )
        .unwrap();
    }
}

mod never_panics {
    use super::*;
    use crate::support::cases::{self, Gen};

    /// Mostly ordinary values, with NaNs, infinities, huge values and
    /// arbitrary bit patterns mixed in.
    fn coord(g: &mut Gen) -> f64 {
        match g.usize_in(0, 7) {
            0..=3 => g.f64_in(-10.0, 10.0),
            4 => g.any_f64(),
            5 => f64::NAN,
            _ => [f64::INFINITY, f64::NEG_INFINITY, 1e300, -1e300, 0.0][g.usize_in(0, 5)],
        }
    }

    #[test]
    fn any_points_give_a_png_or_an_error() {
        cases::check("any_points_give_a_png_or_an_error", 64, |g| {
            let pts = g.vec(0, 40, |g| (coord(g), coord(g)));
            let dashed = g.bool();
            let yr = g.bool().then(|| (coord(g), coord(g)));
            let c = Chart {
                title: "fuzz".into(),
                series: vec![Series {
                    label: "s".into(),
                    points: pts.iter().map(|&(x, y)| [x, y]).collect(),
                    color: RED,
                    dashed,
                }],
                hlines: vec![HLine {
                    y: 0.5,
                    label: "h".into(),
                    color: [0, 0, 200],
                }],
                bands: vec![Band {
                    y0: f64::NEG_INFINITY,
                    y1: 0.0,
                    color: [0, 200, 0],
                }],
                y_range: yr,
                ..Chart::default()
            };
            let any_finite = pts.iter().any(|p| p.0.is_finite() && p.1.is_finite());
            match c.png(320, 200) {
                Ok(png) => {
                    assert!(any_finite);
                    let pm = decode(&png);
                    assert_eq!((pm.width(), pm.height()), (320, 200));
                }
                Err(PlotError::NoData { .. }) => assert!(!any_finite),
                Err(PlotError::EmptyRange { .. }) => {}
                Err(e) => panic!("unexpected error {e}"),
            }
        });
    }
}

const BLUE: [u8; 3] = [20, 40, 220];

/// A marker at (5, 5), a circle of radius 2 about it and a square marker
/// at (7.3, 3.3) (off the grid lines) on fixed 0..10 axes.
fn marks_chart() -> Chart {
    Chart {
        title: "Marks".into(),
        x_range: Some((0.0, 10.0)),
        y_range: Some((0.0, 10.0)),
        scatter: vec![
            Scatter {
                label: "dot".into(),
                points: vec![[5.0, 5.0], [f64::NAN, 1.0]],
                color: RED,
                marker: Marker {
                    shape: MarkerShape::Circle,
                    size: 4.0,
                    filled: true,
                },
            },
            Scatter {
                label: "box".into(),
                points: vec![[7.3, 3.3]],
                color: BLUE,
                marker: Marker {
                    shape: MarkerShape::Square,
                    size: 5.0,
                    filled: false,
                },
            },
        ],
        ellipses: vec![Ellipse {
            center: [5.0, 5.0],
            radii: [2.0, 2.0],
            color: BLUE,
            dashed: false,
        }],
        ..Chart::default()
    }
}

/// Pixel position of data `(x, y)` in a chart drawn at `w × h`.
fn at(c: &Chart, w: u32, h: u32, x: f64, y: f64) -> (f64, f64) {
    let a = c.plot_area(w, h).unwrap();
    let px = a.left as f64 + (x - a.x_range.0) / (a.x_range.1 - a.x_range.0) * a.width as f64;
    let py = (a.top + a.height) as f64
        - (y - a.y_range.0) / (a.y_range.1 - a.y_range.0) * a.height as f64;
    (px, py)
}

#[test]
fn svg_draws_markers_and_ellipses_where_the_data_is() {
    let c = marks_chart();
    let s = c.svg(500, 400).unwrap();
    let (x, y) = at(&c, 500, 400, 5.0, 5.0);
    let dot = format!(r##"<circle cx="{x:.2}" cy="{y:.2}" r="4" fill="#c81e1e""##);
    assert!(s.contains(&dot), "{dot} in {s}");
    let (ex, _) = at(&c, 500, 400, 7.0, 5.0);
    let (_, ey) = at(&c, 500, 400, 5.0, 7.0);
    let ellipse = format!(
        r##"<ellipse cx="{x:.2}" cy="{y:.2}" rx="{:.2}" ry="{:.2}" fill="none" stroke="#1428dc""##,
        ex - x,
        y - ey
    );
    assert!(s.contains(&ellipse), "{ellipse} in {s}");
    let (bx, by) = at(&c, 500, 400, 7.3, 3.3);
    let square = format!(
        r##"<rect x="{:.2}" y="{:.2}" width="10" height="10" fill="none" stroke="#1428dc""##,
        bx - 5.0,
        by - 5.0
    );
    assert!(s.contains(&square), "{square} in {s}");
    // The NaN point is skipped; both sets are in the legend, with a marker
    // sample each (one more circle and one more square).
    assert_eq!(s.matches("<circle").count(), 2, "{s}");
    assert!(s.contains(">dot</text>") && s.contains(">box</text>"));
    assert_eq!(s, c.svg(500, 400).unwrap(), "deterministic");
}

#[test]
fn png_has_marker_and_ellipse_pixels() {
    let c = marks_chart();
    let pm = decode(&c.png(500, 400).unwrap());
    let (x, y) = at(&c, 500, 400, 5.0, 5.0);
    assert!(is_color(rgb(&pm, x as u32, y as u32), RED), "marker centre");
    // On the circle (2 data units to the right), and white half-way.
    let (ex, _) = at(&c, 500, 400, 7.0, 5.0);
    let blue = |p: [u8; 3]| p[0] < 200 && p[2] as i32 > p[0] as i32 + 30;
    let ring = (ex as u32 - 1..=ex as u32 + 1).map(|cx| rgb(&pm, cx, y as u32));
    assert!(ring.into_iter().any(blue), "ellipse pixel");
    let (mx, _) = at(&c, 500, 400, 5.5, 5.0);
    assert_eq!(
        rgb(&pm, mx as u32, y as u32),
        [255, 255, 255],
        "inside the ring"
    );
    // The unfilled square: outline blue, centre white.
    let (bx, by) = at(&c, 500, 400, 7.3, 3.3);
    assert_eq!(
        rgb(&pm, bx as u32, by as u32),
        [255, 255, 255],
        "hollow square"
    );
    let edge = (bx as u32 + 4..=bx as u32 + 6).map(|cx| rgb(&pm, cx, by as u32));
    assert!(edge.into_iter().any(blue), "square outline");
}

#[test]
fn equal_aspect_widens_one_axis_only() {
    let c = Chart {
        equal_aspect: true,
        ..marks_chart()
    };
    let a = c.plot_area(700, 400).unwrap();
    let ux = (a.x_range.1 - a.x_range.0) / a.width as f64;
    let uy = (a.y_range.1 - a.y_range.0) / a.height as f64;
    assert!((ux - uy).abs() < 1e-12 * uy, "{ux} {uy}");
    assert_eq!(a.y_range, (0.0, 10.0), "the tighter axis keeps its range");
    assert!(
        (a.x_range.0 + a.x_range.1 - 10.0).abs() < 1e-9,
        "widened about the centre"
    );
    // The circle stays round in the SVG.
    let s = c.svg(700, 400).unwrap();
    let e = s.lines().find(|l| l.starts_with("<ellipse")).unwrap();
    let num = |k: &str| -> f64 {
        let i = e.find(&format!(" {k}=\"")).unwrap() + k.len() + 3;
        e[i..].split('"').next().unwrap().parse().unwrap()
    };
    assert!((num("rx") - num("ry")).abs() < 0.02, "{e}");
}

#[test]
fn zero_lines_and_extra_glyphs() {
    let c = Chart {
        title: "τ = 1 N·mm, μ → 0".into(),
        x_range: Some((-1.0, 1.0)),
        y_range: Some((-1.0, 3.0)),
        zero_lines: true,
        ..marks_chart()
    };
    let s = stack_svg(std::slice::from_ref(&c), 400, 300).unwrap();
    assert!(s.contains("τ = 1 N·mm, μ → 0"));
    let (zx, zy) = at(&c, 400, 300, 0.0, 0.0);
    assert!(s.contains(&format!(r#"x1="{zx:.2}""#)) && s.contains(&format!(r#"y1="{zy:.2}""#)));
    let pm = decode(&c.png(400, 300).unwrap());
    // The zero lines are grey, away from the markers.
    let a = c.plot_area(400, 300).unwrap();
    assert_eq!(rgb(&pm, zx as u32, a.top + 3), [136, 136, 136]);
    assert_eq!(rgb(&pm, a.left + 3, zy as u32), [136, 136, 136]);
    // Every title glyph is a real one, not the missing-glyph box.
    for ch in c.title.chars() {
        assert_ne!(font::glyph(ch), &font::MISSING, "{ch}");
    }
}
