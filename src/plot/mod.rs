//! Charts as PNG or SVG from one scene description: the paper-style
//! figures of a run (normal force against time, CoP distance against time,
//! …), the limit-curve slice of `contact` and the CoP maps of `sensing`.
//! The domain modules build a [`Chart`] (data, colours, labels); this module
//! is the only one that turns it into pixels or SVG text.
//!
//! A [`Chart`] draws, on a white background: light horizontal [`Band`]s
//! (e.g. the region under a CoP distance threshold), a 1 px light grid at
//! the tick positions, optional grey zero lines ([`Chart::zero_lines`]),
//! dashed [`HLine`] reference lines with a short label at their right end,
//! [`Ellipse`] outlines, the data [`Series`] as 2 px anti-aliased lines
//! (solid or dashed, clipped to the plot area; a non-finite point breaks the
//! line, and a finite point with no finite neighbour is drawn as a dot), the
//! [`Scatter`] marker sets (circles, squares, triangles, crosses; filled or
//! outlined), the plot frame with outward ticks and tick numbers, the title
//! (centred on top), the y-axis label (horizontal, above the y axis, so no
//! rotated text is needed), the x-axis label (centred under the tick
//! numbers), and a legend box with a line or marker sample and the label of
//! every series and marker set whose label is not empty. The legend goes
//! into the corner of the plot area that covers the fewest data points.
//! [`stack_png`] puts several charts above each other in one image, with
//! their plot areas aligned; [`stack_svg`] does the same as SVG.
//!
//! Axis ranges are either given or taken from the data (series and marker
//! points with both coordinates finite, ellipse extents; for y also the
//! finite band edges and reference lines), widened by 5 % on each side and
//! rounded outwards to a fine 1-2-5 step; [`Chart::equal_aspect`] then widens
//! one of them so a data unit is as long on both axes. Ticks are 1, 2 or
//! 5 × 10^k ([`nice_ticks`]); tick numbers get the fixed number of decimals
//! that the step needs (scientific notation for magnitudes ≥ 10⁶ or steps
//! < 10⁻⁶).
//!
//! Text uses the bitmap font of [`font`] (hand-drawn for this crate, 5 × 8
//! font pixels, ASCII 32..=126 and μ τ · →, others drawn as a hollow box),
//! scaled × 2 and written as solid pixels, so text is crisp and its pixels
//! are exactly the glyph bits. Output is tiny-skia's PNG encoding; the same
//! input always gives the same bytes (PNG and SVG alike).
//!
//! Coordinates: pixel x grows to the right, pixel y downwards; data y grows
//! upwards.

pub mod font;
mod shapes;
mod svg;

pub use svg::stack_svg;

use tiny_skia::{
    Color, FillRule, LineCap, LineJoin, Mask, Paint, PathBuilder, Pixmap, PremultipliedColorU8,
    Rect, Stroke, StrokeDash, Transform,
};

/// One data line.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Series {
    /// Legend text; an empty label keeps the series out of the legend.
    pub label: String,
    /// `[x, y]` in data units, drawn in order; a point with a non-finite
    /// coordinate breaks the line.
    pub points: Vec<[f64; 2]>,
    /// sRGB line colour.
    pub color: [u8; 3],
    /// Dashed (8 px on, 5 px off) instead of solid.
    pub dashed: bool,
}

/// A shaded horizontal band between `y0` and `y1` (either order; ±∞ reaches
/// the plot edge, NaN skips the band), drawn light (22 % of `color` over
/// white) under the grid and the data.
#[derive(Debug, Clone, PartialEq)]
pub struct Band {
    pub y0: f64,
    pub y1: f64,
    pub color: [u8; 3],
}

/// A dashed horizontal reference line at `y` (skipped when outside the y
/// range or not finite) with `label` written at its right end.
#[derive(Debug, Clone, PartialEq)]
pub struct HLine {
    pub y: f64,
    pub label: String,
    pub color: [u8; 3],
}

/// The shape of a scatter marker.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MarkerShape {
    #[default]
    Circle,
    Square,
    /// Pointing up.
    Triangle,
    /// An × (never filled).
    Cross,
}

/// How a scatter point is drawn: `size` is the half-width in pixels
/// (a circle's radius); an unfilled marker is its outline,
/// [`MARKER_LINE`] px wide.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Marker {
    pub shape: MarkerShape,
    pub size: f32,
    pub filled: bool,
}

impl Default for Marker {
    fn default() -> Self {
        Marker {
            shape: MarkerShape::Circle,
            size: 4.0,
            filled: true,
        }
    }
}

/// A set of markers, one per finite point (non-finite points are skipped),
/// drawn over the lines. In the legend (when `label` is not empty) with its
/// marker as the sample; a labelled set without points is a legend entry
/// only (e.g. a key for the marker shapes).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Scatter {
    pub label: String,
    /// `[x, y]` in data units.
    pub points: Vec<[f64; 2]>,
    pub color: [u8; 3],
    pub marker: Marker,
}

/// An axis-aligned ellipse outline in data units (a circle when the radii
/// are equal and the chart has [`Chart::equal_aspect`]), 1 px wide, solid or
/// dashed, clipped to the plot area; its extent counts for the axis ranges.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Ellipse {
    pub center: [f64; 2],
    /// Semi-axes along x and y, data units, both > 0 (else not drawn).
    pub radii: [f64; 2],
    pub color: [u8; 3],
    pub dashed: bool,
}

/// A line chart. `Chart::default()` is empty; fill in what is needed.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Chart {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    pub bands: Vec<Band>,
    pub hlines: Vec<HLine>,
    /// `(lo, hi)` with `lo < hi`, both finite; `None` = from the data.
    pub x_range: Option<(f64, f64)>,
    /// `(lo, hi)` with `lo < hi`, both finite; `None` = from the data.
    pub y_range: Option<(f64, f64)>,
    /// Marker sets, drawn over the series.
    pub scatter: Vec<Scatter>,
    /// Ellipse outlines, drawn under the series.
    pub ellipses: Vec<Ellipse>,
    /// One data unit is as long on x as on y: the axis with the smaller
    /// pixels-per-unit keeps its range, the other one is widened about its
    /// centre to fill the plot area.
    pub equal_aspect: bool,
    /// Solid grey lines at x = 0 and y = 0 where they fall inside the ranges.
    pub zero_lines: bool,
}

/// Why a chart could not be drawn.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlotError {
    #[error(
        "image size {width} x {height} px is too small for chart {title:?}: need at least {min_width} x {min_height} px"
    )]
    TooSmall {
        title: String,
        width: u32,
        height: u32,
        min_width: u32,
        min_height: u32,
    },
    #[error("image size {width} x {height} px is too large (at most {MAX_SIDE} px a side)")]
    TooLarge { width: u32, height: u32 },
    #[error("chart {title:?} has no data point with finite x and y")]
    NoData { title: String },
    #[error("chart {title:?}: {axis} range [{lo}, {hi}] is empty or not finite")]
    EmptyRange {
        title: String,
        axis: &'static str,
        lo: f64,
        hi: f64,
    },
    #[error("stack_png needs at least one chart")]
    NoCharts,
    #[error("PNG encoding failed: {0}")]
    Encode(String),
}

/// Largest accepted image side in pixels.
pub const MAX_SIDE: u32 = 16_384;

/// The data area of a chart drawn by [`Chart::png`] at a given size.
#[derive(Debug, Clone, PartialEq)]
pub struct PlotArea {
    /// Left pixel column of the plot area (the frame's left column).
    pub left: u32,
    /// Top pixel row of the plot area (the frame's top row).
    pub top: u32,
    /// Width and height in pixels, frame included.
    pub width: u32,
    pub height: u32,
    /// Data values at the left/right and bottom/top edges (`left` and
    /// `left + width` map to `x_range.0` and `x_range.1`; `top + height` and
    /// `top` to `y_range.0` and `y_range.1`).
    pub x_range: (f64, f64),
    pub y_range: (f64, f64),
    /// Rows `0..title_band` hold the title and nothing else.
    pub title_band: u32,
}

// Text scale (image pixels per font pixel) and derived metrics.
const S: u32 = 2;
const TEXT_H: u32 = font::HEIGHT * S;
const PAD: u32 = 8;
const TITLE_TOP: u32 = PAD;
const TITLE_BAND: u32 = TITLE_TOP + TEXT_H + 3;
const YLABEL_TOP: u32 = TITLE_BAND + 3;
const MARGIN_TOP: u32 = YLABEL_TOP + TEXT_H + 8;
const TICK_LEN: u32 = 5;
const MARGIN_BOTTOM: u32 = TICK_LEN + 4 + TEXT_H + 6 + TEXT_H + PAD;
const MARGIN_RIGHT: u32 = 16;
const MIN_PLOT: u32 = 40;

const TEXT: [u8; 3] = [26, 26, 26];
const FRAME: [u8; 3] = [64, 64, 64];
const GRID: [u8; 3] = [228, 228, 228];
const LEGEND_BORDER: [u8; 3] = [150, 150, 150];
const BAND_ALPHA: f32 = 0.22;
const DATA_WIDTH: f32 = 2.0;
const DASH: [f32; 2] = [8.0, 5.0];
const ZERO_LINE: [u8; 3] = [136, 136, 136];
/// Outline width of unfilled markers and ellipses' line width, px.
pub const MARKER_LINE: f32 = 1.5;

/// "Nice" tick positions (1, 2, 5 × 10^k steps) covering `[lo, hi]` with
/// about `target` ticks: the first tick is ≤ `lo`, the last ≥ `hi`, and the
/// step is the 1-2-5 value (at most `hi - lo`) whose tick count is closest
/// to `target` (ties: the smaller step). Values are `k × step` computed as exactly as `f64`
/// allows (`3 × 0.2` gives `0.6`, not `0.6000000000000001`).
///
/// `lo > hi` is swapped; `lo == hi` gives `[lo]`; a non-finite bound gives
/// no ticks; `target` 0 counts as 1.
pub fn nice_ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    if !lo.is_finite() || !hi.is_finite() {
        return Vec::new();
    }
    let (lo, hi) = if lo <= hi { (lo, hi) } else { (hi, lo) };
    if lo == hi {
        return vec![lo];
    }
    match best_step(lo, hi, target.max(1), true) {
        Some(step) => step.ticks(lo, hi, true),
        None => vec![lo, hi],
    }
}

/// A tick step `m × 10^e`, `m` ∈ {1, 2, 5}.
#[derive(Debug, Clone, Copy)]
struct Step {
    m: i64,
    e: i32,
}

impl Step {
    fn value(self) -> f64 {
        self.at(1)
    }

    /// `k × m × 10^e`, with one rounding for |e| ≤ 22.
    fn at(self, k: i64) -> f64 {
        let n = (k as f64) * (self.m as f64);
        if self.e >= 0 {
            n * 10f64.powi(self.e)
        } else {
            n / 10f64.powi(-self.e)
        }
    }

    /// Index range of the ticks: covering `[lo, hi]` or inside it.
    fn range(self, lo: f64, hi: f64, covering: bool) -> Option<(i64, i64)> {
        let s = self.value();
        let (a, b) = (lo / s, hi / s);
        const EPS: f64 = 1e-9;
        let (ka, kb) = if covering {
            ((a + EPS).floor(), (b - EPS).ceil())
        } else {
            ((a - EPS).ceil(), (b + EPS).floor())
        };
        if !ka.is_finite() || !kb.is_finite() || ka.abs() > 1e15 || kb.abs() > 1e15 || kb < ka {
            return None;
        }
        Some((ka as i64, kb as i64))
    }

    fn count(self, lo: f64, hi: f64, covering: bool) -> Option<usize> {
        self.range(lo, hi, covering)
            .map(|(a, b)| (b - a + 1) as usize)
    }

    fn ticks(self, lo: f64, hi: f64, covering: bool) -> Vec<f64> {
        match self.range(lo, hi, covering) {
            Some((a, b)) => (a..=b).map(|k| self.at(k)).collect(),
            None => Vec::new(),
        }
    }

    /// Decimals needed to write multiples of this step exactly.
    fn decimals(self) -> usize {
        if self.e >= 0 { 0 } else { (-self.e) as usize }
    }

    /// The 1-2-5 step nearest (in log scale) to `raw > 0`.
    fn nearest(raw: f64) -> Step {
        let e = raw.log10().floor() as i32;
        let norm = raw / 10f64.powi(e);
        // Geometric midpoints between 1, 2, 5, 10.
        if norm < 2f64.sqrt() {
            Step { m: 1, e }
        } else if norm < 10f64.sqrt() {
            Step { m: 2, e }
        } else if norm < 50f64.sqrt() {
            Step { m: 5, e }
        } else {
            Step { m: 1, e: e + 1 }
        }
    }
}

/// The 1-2-5 step whose tick count over `[lo, hi]` (`lo < hi`) is closest to
/// `target`; ties go to the smaller step. Steps wider than the span are not
/// considered.
fn best_step(lo: f64, hi: f64, target: usize, covering: bool) -> Option<Step> {
    let span = hi - lo;
    if !span.is_finite() || span <= 0.0 {
        return None;
    }
    let raw = span / target as f64;
    let e0 = raw.log10().floor() as i32;
    let mut best: Option<(usize, Step)> = None;
    for e in (e0 - 1)..=(e0 + 1) {
        for m in [1, 2, 5] {
            let step = Step { m, e };
            if step.value() > span {
                continue;
            }
            let Some(n) = step.count(lo, hi, covering) else {
                continue;
            };
            if !covering && n < 2 {
                continue;
            }
            let d = n.abs_diff(target);
            // Candidates come in increasing step order, so `<` keeps the
            // smaller step on ties.
            if best.is_none_or(|(bd, _)| d < bd) {
                best = Some((d, step));
            }
        }
    }
    best.map(|(_, s)| s)
}

/// Tick labels for `ticks` spaced by `step`.
fn tick_labels(ticks: &[f64], step: Step) -> Vec<String> {
    let max = ticks.iter().fold(0.0f64, |m, t| m.max(t.abs()));
    let scientific = max >= 1e6 || step.e < -6;
    ticks
        .iter()
        .map(|&t| {
            let t = if t == 0.0 { 0.0 } else { t };
            if scientific && t == 0.0 {
                "0".to_string()
            } else if scientific {
                let top = if max > 0.0 {
                    max.log10().floor() as i32
                } else {
                    0
                };
                let p = (top - step.e).max(0) as usize;
                format!("{t:.p$e}")
            } else {
                format!("{t:.*}", step.decimals())
            }
        })
        .collect()
}

/// Range from data extremes: 5 % margin each side (a degenerate range gets
/// ±10 % of its value, or ±1 at zero), rounded outwards to a 1-2-5 step of
/// about a twentieth of the span.
fn auto_range(min: f64, max: f64) -> Option<(f64, f64)> {
    let (lo, hi) = if max > min {
        let m = 0.05 * (max - min);
        (min - m, max + m)
    } else {
        let h = if min != 0.0 { 0.1 * min.abs() } else { 1.0 };
        (min - h, max + h)
    };
    let span = hi - lo;
    if !span.is_finite() || span <= 0.0 {
        return None;
    }
    let step = Step::nearest(span / 20.0);
    let (a, b) = step.range(lo, hi, true)?;
    let (lo, hi) = (step.at(a), step.at(b));
    (hi > lo && lo.is_finite() && hi.is_finite()).then_some((lo, hi))
}

/// One legend row: its text, colour and sample.
struct LegendEntry<'a> {
    label: &'a str,
    color: [u8; 3],
    sample: Sample,
}

/// A legend row's sample: a line piece or a marker.
#[derive(Clone, Copy)]
enum Sample {
    Line { dashed: bool },
    Mark(Marker),
}

/// An axis range `(lo, hi)` in data units.
type Range = (f64, f64);

/// `(x, y)` widened so that a data unit has the same length in pixels on
/// both axes of a `pw × ph` plot area: the axis with more units per pixel
/// keeps its range, the other grows about its centre.
fn equal_aspect(x: Range, y: Range, pw: u32, ph: u32) -> (Range, Range) {
    let u = ((x.1 - x.0) / pw as f64).max((y.1 - y.0) / ph as f64);
    let grow = |r: Range, px: u32| {
        let (c, h) = ((r.0 + r.1) / 2.0, u * px as f64 / 2.0);
        if h > (r.1 - r.0) / 2.0 {
            (c - h, c + h)
        } else {
            r
        }
    };
    (grow(x, pw), grow(y, ph))
}

/// An ellipse with finite centre and positive finite radii.
fn ellipse_ok(e: &Ellipse) -> bool {
    e.center.iter().all(|v| v.is_finite()) && e.radii.iter().all(|r| r.is_finite() && *r > 0.0)
}

/// Everything about where things go, for one chart at one size.
struct Layout {
    w: u32,
    h: u32,
    left: u32,
    top: u32,
    right: u32,  // exclusive
    bottom: u32, // exclusive
    x: (f64, f64),
    y: (f64, f64),
    x_ticks: Vec<f64>,
    x_labels: Vec<String>,
    y_ticks: Vec<f64>,
    y_labels: Vec<String>,
}

impl Layout {
    fn sx(&self, x: f64) -> f64 {
        self.left as f64 + (x - self.x.0) / (self.x.1 - self.x.0) * (self.right - self.left) as f64
    }

    fn sy(&self, y: f64) -> f64 {
        self.bottom as f64
            - (y - self.y.0) / (self.y.1 - self.y.0) * (self.bottom - self.top) as f64
    }

    /// Pixel column/row (inside the plot area) for a tick at pixel `p`.
    fn snap(p: f64, lo: u32, hi_excl: u32) -> u32 {
        (p.floor().max(lo as f64) as u32).min(hi_excl - 1)
    }
}

fn text_px(s: &str) -> u32 {
    font::text_width(s) * S
}

impl Chart {
    /// The chart as a `width × height` PNG.
    pub fn png(&self, width: u32, height: u32) -> Result<Vec<u8>, PlotError> {
        let layout = self.layout(width, height, 0)?;
        encode(&self.render(&layout)?)
    }

    /// Where [`Chart::png`] puts the data area at this size, and the
    /// resolved axis ranges.
    pub fn plot_area(&self, width: u32, height: u32) -> Result<PlotArea, PlotError> {
        let l = self.layout(width, height, 0)?;
        Ok(PlotArea {
            left: l.left,
            top: l.top,
            width: l.right - l.left,
            height: l.bottom - l.top,
            x_range: l.x,
            y_range: l.y,
            title_band: TITLE_BAND,
        })
    }

    fn empty_range(&self, axis: &'static str, (lo, hi): (f64, f64)) -> PlotError {
        PlotError::EmptyRange {
            title: self.title.clone(),
            axis,
            lo,
            hi,
        }
    }

    /// Resolved `(x, y)` ranges.
    fn ranges(&self) -> Result<(Range, Range), PlotError> {
        let finite = || {
            self.series
                .iter()
                .flat_map(|s| s.points.iter())
                .chain(self.scatter.iter().flat_map(|s| s.points.iter()))
                .filter(|p| p[0].is_finite() && p[1].is_finite())
        };
        if finite().next().is_none() {
            return Err(PlotError::NoData {
                title: self.title.clone(),
            });
        }
        let ext = |v: &mut (f64, f64), z: f64| {
            v.0 = v.0.min(z);
            v.1 = v.1.max(z);
        };
        let mut xe = (f64::INFINITY, f64::NEG_INFINITY);
        let mut ye = xe;
        for p in finite() {
            ext(&mut xe, p[0]);
            ext(&mut ye, p[1]);
        }
        for z in self
            .bands
            .iter()
            .flat_map(|b| [b.y0, b.y1])
            .chain(self.hlines.iter().map(|h| h.y))
            .filter(|z| z.is_finite())
        {
            ext(&mut ye, z);
        }
        for e in self.ellipses.iter().filter(|e| ellipse_ok(e)) {
            ext(&mut xe, e.center[0] - e.radii[0]);
            ext(&mut xe, e.center[0] + e.radii[0]);
            ext(&mut ye, e.center[1] - e.radii[1]);
            ext(&mut ye, e.center[1] + e.radii[1]);
        }
        let resolve = |axis, given: Option<(f64, f64)>, ext: (f64, f64)| match given {
            Some(r) if r.0.is_finite() && r.1.is_finite() && r.0 < r.1 => Ok(r),
            Some(r) => Err(self.empty_range(axis, r)),
            None => auto_range(ext.0, ext.1).ok_or_else(|| self.empty_range(axis, ext)),
        };
        Ok((
            resolve("x", self.x_range, xe)?,
            resolve("y", self.y_range, ye)?,
        ))
    }

    /// Y ticks and labels for a plot area `ph` pixels high.
    fn y_axis(y: (f64, f64), ph: u32) -> (Vec<f64>, Vec<String>) {
        let target = (ph / 45).clamp(2, 10) as usize;
        match best_step(y.0, y.1, target, false) {
            Some(step) => {
                let t = step.ticks(y.0, y.1, false);
                let l = tick_labels(&t, step);
                (t, l)
            }
            None => (Vec::new(), Vec::new()),
        }
    }

    /// X ticks and labels for a plot area `pw` pixels wide: as many as fit
    /// with 16 px between labels, at most 10.
    fn x_axis(x: (f64, f64), pw: u32) -> (Vec<f64>, Vec<String>) {
        let mut target = (pw / 90).clamp(2, 10) as usize;
        loop {
            if let Some(step) = best_step(x.0, x.1, target, false) {
                let t = step.ticks(x.0, x.1, false);
                let l = tick_labels(&t, step);
                let widest = l.iter().map(|s| text_px(s)).max().unwrap_or(0);
                let spacing = pw as f64 * step.value() / (x.1 - x.0);
                if spacing >= (widest + 16) as f64 || target <= 2 {
                    return (t, l);
                }
            } else if target <= 2 {
                return (Vec::new(), Vec::new());
            }
            target -= 1;
        }
    }

    /// Left margin this chart needs at this size (the width matters only
    /// with [`Chart::equal_aspect`], which may widen the y range).
    fn needed_left(&self, width: u32, height: u32) -> Result<u32, PlotError> {
        let (x, y) = self.ranges()?;
        let ph = height
            .saturating_sub(MARGIN_TOP + MARGIN_BOTTOM)
            .max(MIN_PLOT);
        let for_range = |y: Range| {
            let (_, labels) = Self::y_axis(y, ph);
            let widest = labels.iter().map(|s| text_px(s)).max().unwrap_or(0);
            (PAD + widest + 4 + TICK_LEN).max(40)
        };
        let left = for_range(y);
        if !self.equal_aspect {
            return Ok(left);
        }
        let pw = width.saturating_sub(left + MARGIN_RIGHT).max(MIN_PLOT);
        let (_, y) = equal_aspect(x, y, pw, ph);
        Ok(left.max(for_range(y)))
    }

    fn layout(&self, w: u32, h: u32, min_left: u32) -> Result<Layout, PlotError> {
        if w > MAX_SIDE || h > MAX_SIDE {
            return Err(PlotError::TooLarge {
                width: w,
                height: h,
            });
        }
        let (x, y) = self.ranges()?;
        let left = self.needed_left(w, h)?.max(min_left);
        let min_w = left + MARGIN_RIGHT + MIN_PLOT;
        let min_h = MARGIN_TOP + MARGIN_BOTTOM + MIN_PLOT;
        if w < min_w || h < min_h {
            return Err(PlotError::TooSmall {
                title: self.title.clone(),
                width: w,
                height: h,
                min_width: min_w,
                min_height: min_h,
            });
        }
        let (top, right, bottom) = (MARGIN_TOP, w - MARGIN_RIGHT, h - MARGIN_BOTTOM);
        let (x, y) = if self.equal_aspect {
            equal_aspect(x, y, right - left, bottom - top)
        } else {
            (x, y)
        };
        let (y_ticks, y_labels) = Self::y_axis(y, bottom - top);
        let (x_ticks, x_labels) = Self::x_axis(x, right - left);
        Ok(Layout {
            w,
            h,
            left,
            top,
            right,
            bottom,
            x,
            y,
            x_ticks,
            x_labels,
            y_ticks,
            y_labels,
        })
    }

    fn render(&self, l: &Layout) -> Result<Pixmap, PlotError> {
        let mut pm = Pixmap::new(l.w, l.h).ok_or(PlotError::TooLarge {
            width: l.w,
            height: l.h,
        })?;
        pm.fill(Color::WHITE);
        let clip = area_mask(l).ok_or(PlotError::TooLarge {
            width: l.w,
            height: l.h,
        })?;

        self.draw_back(&mut pm, l, &clip);
        shapes::draw_ellipses(&mut pm, l, &self.ellipses, &clip);
        for s in &self.series {
            draw_series(&mut pm, l, s, &clip);
        }
        shapes::draw_scatter(&mut pm, l, &self.scatter, &clip);
        self.draw_frame_and_text(&mut pm, l);
        self.draw_legend(&mut pm, l);
        Ok(pm)
    }

    /// Bands, grid, zero lines and reference lines: everything under the data.
    fn draw_back(&self, pm: &mut Pixmap, l: &Layout, clip: &Mask) {
        let (pl, pt, pr, pb) = (l.left, l.top, l.right, l.bottom);
        // Bands.
        for b in &self.bands {
            if b.y0.is_nan() || b.y1.is_nan() {
                continue;
            }
            let ya = l.sy(b.y0).clamp(pt as f64, pb as f64);
            let yb = l.sy(b.y1).clamp(pt as f64, pb as f64);
            let (ya, yb) = (ya.min(yb), ya.max(yb));
            if let Some(r) = Rect::from_ltrb(pl as f32, ya as f32, pr as f32, yb as f32) {
                let mut p = paint(b.color);
                let alpha = (BAND_ALPHA * 255.0).round() as u8;
                p.set_color_rgba8(b.color[0], b.color[1], b.color[2], alpha);
                pm.fill_rect(r, &p, Transform::identity(), None);
            }
        }

        // Grid.
        for &t in &l.x_ticks {
            let c = Layout::snap(l.sx(t), pl, pr);
            fill_px(pm, c, pt, 1, pb - pt, GRID);
        }
        for &t in &l.y_ticks {
            let r = Layout::snap(l.sy(t), pt, pb);
            fill_px(pm, pl, r, pr - pl, 1, GRID);
        }

        if self.zero_lines {
            shapes::draw_zero_lines(pm, l);
        }

        // Reference lines.
        for hl in &self.hlines {
            if !hl.y.is_finite() || hl.y < l.y.0 || hl.y > l.y.1 {
                continue;
            }
            let yy = hline_row(l, hl.y) as f32 + 0.5;
            let mut path = PathBuilder::new();
            path.move_to(pl as f32, yy);
            path.line_to(pr as f32, yy);
            if let Some(path) = path.finish() {
                let stroke = stroke(1.5, true);
                pm.stroke_path(
                    &path,
                    &paint(hl.color),
                    &stroke,
                    Transform::identity(),
                    Some(clip),
                );
            }
            if let Some((tx, ty, _, _)) = hline_label_box(l, hl) {
                draw_text(pm, &hl.label, tx, ty, hl.color);
            }
        }
    }

    /// Frame, ticks, tick numbers, title and axis labels.
    fn draw_frame_and_text(&self, pm: &mut Pixmap, l: &Layout) {
        let (pl, pt, pr, pb) = (l.left, l.top, l.right, l.bottom);
        // Frame, ticks and tick numbers.
        fill_px(pm, pl, pt, pr - pl, 1, FRAME);
        fill_px(pm, pl, pb - 1, pr - pl, 1, FRAME);
        fill_px(pm, pl, pt, 1, pb - pt, FRAME);
        fill_px(pm, pr - 1, pt, 1, pb - pt, FRAME);
        for (&t, lab) in l.x_ticks.iter().zip(&l.x_labels) {
            let c = Layout::snap(l.sx(t), pl, pr);
            fill_px(pm, c, pb, 1, TICK_LEN, FRAME);
            let tw = text_px(lab) as i64;
            let tx = (c as i64 - tw / 2).clamp(2, (l.w as i64 - tw - 2).max(2));
            draw_text(pm, lab, tx, (pb + TICK_LEN + 4) as i64, TEXT);
        }
        for (&t, lab) in l.y_ticks.iter().zip(&l.y_labels) {
            let r = Layout::snap(l.sy(t), pt, pb);
            fill_px(pm, pl - TICK_LEN, r, TICK_LEN, 1, FRAME);
            let tw = text_px(lab) as i64;
            let tx = pl as i64 - TICK_LEN as i64 - 4 - tw;
            // Centre the capital height (7 font rows) on the tick.
            let ty = r as i64 - (7 * S / 2) as i64;
            draw_text(pm, lab, tx, ty, TEXT);
        }

        // Texts.
        let tw = text_px(&self.title) as i64;
        let tx = ((l.w as i64 - tw) / 2).max(4);
        draw_text(pm, &self.title, tx, TITLE_TOP as i64, TEXT);
        draw_text(pm, &self.y_label, PAD as i64, YLABEL_TOP as i64, TEXT);
        let tw = text_px(&self.x_label) as i64;
        let cx = (pl as i64 + pr as i64) / 2;
        let tx = (cx - tw / 2).clamp(4, (l.w as i64 - tw - 4).max(4));
        let ty = (pb + TICK_LEN + 4 + TEXT_H + 6) as i64;
        draw_text(pm, &self.x_label, tx, ty, TEXT);
    }

    /// The legend's rows: labelled series, then labelled marker sets.
    fn legend_entries(&self) -> Vec<LegendEntry<'_>> {
        let lines = self.series.iter().map(|s| LegendEntry {
            label: &s.label,
            color: s.color,
            sample: Sample::Line { dashed: s.dashed },
        });
        let marks = self.scatter.iter().map(|s| LegendEntry {
            label: &s.label,
            color: s.color,
            sample: Sample::Mark(s.marker),
        });
        lines.chain(marks).filter(|e| !e.label.is_empty()).collect()
    }

    /// Top-left corner of a `bw × bh` legend box: the corner of the plot
    /// area (top right, top left, bottom right, bottom left; first wins a
    /// tie) whose box covers the fewest data points, segment midpoints and
    /// reference-line labels.
    fn legend_corner(&self, l: &Layout, bw: u32, bh: u32) -> (i64, i64) {
        let inset = 8i64;
        let (pl, pt, pr, pb) = (l.left as i64, l.top as i64, l.right as i64, l.bottom as i64);
        let corners = [
            (pr - inset - bw as i64, pt + inset),
            (pl + inset, pt + inset),
            (pr - inset - bw as i64, pb - inset - bh as i64),
            (pl + inset, pb - inset - bh as i64),
        ];
        // Data points (and segment midpoints) under each candidate box; a
        // reference line's label counts as much as a thousand points.
        let labels: Vec<(i64, i64, i64, i64)> = self
            .hlines
            .iter()
            .filter_map(|hl| hline_label_box(l, hl))
            .collect();
        let covered = |(bx, by): (i64, i64)| -> usize {
            let (x0, y0) = (bx as f64, by as f64);
            let (x1, y1) = (x0 + bw as f64, y0 + bh as f64);
            let inside = |p: (f64, f64)| p.0 >= x0 && p.0 <= x1 && p.1 >= y0 && p.1 <= y1;
            let mut n = 0;
            for &(lx, ly, lw, lh) in &labels {
                let apart = lx > bx + bw as i64 + 2
                    || lx + lw + 2 < bx
                    || ly > by + bh as i64 + 2
                    || ly + lh + 2 < by;
                if !apart {
                    n += 1000;
                }
            }
            for p in self.scatter.iter().flat_map(|s| &s.points) {
                if p[0].is_finite() && p[1].is_finite() {
                    n += inside((l.sx(p[0]), l.sy(p[1]))) as usize;
                }
            }
            for s in &self.series {
                let mut prev: Option<(f64, f64)> = None;
                for p in &s.points {
                    if !(p[0].is_finite() && p[1].is_finite()) {
                        prev = None;
                        continue;
                    }
                    let q = (l.sx(p[0]), l.sy(p[1]));
                    n += inside(q) as usize;
                    if let Some(a) = prev {
                        n += inside(((a.0 + q.0) / 2.0, (a.1 + q.1) / 2.0)) as usize;
                    }
                    prev = Some(q);
                }
            }
            n
        };
        let mut best = corners[0];
        let mut best_n = usize::MAX;
        for c in corners {
            let n = covered(c);
            if n < best_n {
                best = c;
                best_n = n;
            }
        }
        best
    }

    fn draw_legend(&self, pm: &mut Pixmap, l: &Layout) {
        let entries = self.legend_entries();
        if entries.is_empty() {
            return;
        }
        const SAMPLE: u32 = 28;
        const ROW: u32 = TEXT_H + 4;
        let widest = entries.iter().map(|e| text_px(e.label)).max().unwrap_or(0);
        let bw = 6 + SAMPLE + 6 + widest + 6;
        let bh = 4 + ROW * entries.len() as u32 + 2;
        let (bx, by) = self.legend_corner(l, bw, bh);
        let (bx, by) = (bx.max(0) as u32, by.max(0) as u32);
        fill_px(pm, bx, by, bw, bh, [255, 255, 255]);
        fill_px(pm, bx, by, bw, 1, LEGEND_BORDER);
        fill_px(pm, bx, by + bh - 1, bw, 1, LEGEND_BORDER);
        fill_px(pm, bx, by, 1, bh, LEGEND_BORDER);
        fill_px(pm, bx + bw - 1, by, 1, bh, LEGEND_BORDER);
        for (i, e) in entries.iter().enumerate() {
            let ty = by + 4 + ROW * i as u32;
            let ly = ty as f32 + (7 * S) as f32 / 2.0;
            match e.sample {
                Sample::Line { dashed } => {
                    let mut path = PathBuilder::new();
                    path.move_to((bx + 6) as f32, ly);
                    path.line_to((bx + 6 + SAMPLE) as f32, ly);
                    if let Some(path) = path.finish() {
                        let st = stroke(DATA_WIDTH, dashed);
                        pm.stroke_path(&path, &paint(e.color), &st, Transform::identity(), None);
                    }
                }
                Sample::Mark(m) => {
                    let x = (bx + 6 + SAMPLE / 2) as f32;
                    shapes::draw_marker(pm, (x, ly), m, e.color, None);
                }
            }
            draw_text(pm, e.label, (bx + 6 + SAMPLE + 6) as i64, ty as i64, TEXT);
        }
    }
}

/// Several charts stacked vertically in one PNG (shared width), e.g. force
/// on top and CoP distance below. Every chart gets the same left margin, so
/// the plot areas line up; the image is `width × (n × height_each)`.
pub fn stack_png(charts: &[Chart], width: u32, height_each: u32) -> Result<Vec<u8>, PlotError> {
    if charts.is_empty() {
        return Err(PlotError::NoCharts);
    }
    let total = (charts.len() as u64) * height_each as u64;
    if total > MAX_SIDE as u64 || width > MAX_SIDE {
        return Err(PlotError::TooLarge {
            width,
            height: total.min(u32::MAX as u64) as u32,
        });
    }
    let total = total as u32;
    let mut left = 0;
    for c in charts {
        left = left.max(c.needed_left(width, height_each)?);
    }
    let mut out = Pixmap::new(width, total).ok_or(PlotError::TooLarge {
        width,
        height: total,
    })?;
    let row_bytes = width as usize * 4;
    for (i, c) in charts.iter().enumerate() {
        let pm = c.render(&c.layout(width, height_each, left)?)?;
        let off = i * height_each as usize * row_bytes;
        out.data_mut()[off..off + pm.data().len()].copy_from_slice(pm.data());
    }
    encode(&out)
}

fn encode(pm: &Pixmap) -> Result<Vec<u8>, PlotError> {
    pm.encode_png()
        .map_err(|e| PlotError::Encode(e.to_string()))
}

fn paint(c: [u8; 3]) -> Paint<'static> {
    let mut p = Paint::default();
    p.set_color_rgba8(c[0], c[1], c[2], 255);
    p.anti_alias = true;
    p
}

fn stroke(width: f32, dashed: bool) -> Stroke {
    Stroke {
        width,
        line_cap: LineCap::Butt,
        line_join: LineJoin::Round,
        dash: if dashed {
            StrokeDash::new(DASH.to_vec(), 0.0)
        } else {
            None
        },
        ..Stroke::default()
    }
}

/// Pixel row of a reference line at data `y`.
fn hline_row(l: &Layout, y: f64) -> u32 {
    Layout::snap(l.sy(y), l.top, l.bottom)
}

/// `(x, y, w, h)` of a drawn reference-line label: right-aligned at the
/// line's right end, above the line (below it when there is no room above).
/// `None` when the line or its label is not drawn.
fn hline_label_box(l: &Layout, hl: &HLine) -> Option<(i64, i64, i64, i64)> {
    if hl.label.is_empty() || !hl.y.is_finite() || hl.y < l.y.0 || hl.y > l.y.1 {
        return None;
    }
    let yy = hline_row(l, hl.y) as i64;
    let tw = text_px(&hl.label) as i64;
    let tx = (l.right as i64 - 6 - tw).max(l.left as i64 + 4);
    let above = yy - 4 - TEXT_H as i64;
    let ty = if above >= l.top as i64 + 2 {
        above
    } else {
        yy + 4
    };
    Some((tx, ty, tw, TEXT_H as i64))
}

/// Mask that is opaque exactly on the plot area.
fn area_mask(l: &Layout) -> Option<Mask> {
    let mut m = Mask::new(l.w, l.h)?;
    let w = l.w as usize;
    let data = m.data_mut();
    for r in l.top..l.bottom {
        let row = r as usize * w;
        data[row + l.left as usize..row + l.right as usize].fill(255);
    }
    Some(m)
}

/// Set an axis-aligned block of pixels to an opaque colour (clipped to the
/// image).
fn fill_px(pm: &mut Pixmap, x: u32, y: u32, w: u32, h: u32, c: [u8; 3]) {
    let (iw, ih) = (pm.width(), pm.height());
    let px = PremultipliedColorU8::from_rgba(c[0], c[1], c[2], 255).expect("opaque colour");
    let pixels = pm.pixels_mut();
    for r in y..(y.saturating_add(h)).min(ih) {
        let row = (r * iw) as usize;
        let a = row + x.min(iw) as usize;
        let b = row + x.saturating_add(w).min(iw) as usize;
        pixels[a..b].fill(px);
    }
}

/// Write `text` with its top-left corner at `(x, y)`, × [`S`], in `c`.
fn draw_text(pm: &mut Pixmap, text: &str, x: i64, y: i64, c: [u8; 3]) {
    let (iw, ih) = (pm.width() as i64, pm.height() as i64);
    let px = PremultipliedColorU8::from_rgba(c[0], c[1], c[2], 255).expect("opaque colour");
    let pixels = pm.pixels_mut();
    for (i, ch) in text.chars().enumerate() {
        let gx = x + (i as i64) * (font::ADVANCE * S) as i64;
        for (row, bits) in font::glyph(ch).iter().enumerate() {
            for col in 0..font::WIDTH {
                if bits & (1 << (font::WIDTH - 1 - col)) == 0 {
                    continue;
                }
                for dy in 0..S as i64 {
                    for dx in 0..S as i64 {
                        let (px_x, px_y) =
                            (gx + (col * S) as i64 + dx, y + (row as i64) * S as i64 + dy);
                        if (0..iw).contains(&px_x) && (0..ih).contains(&px_y) {
                            pixels[(px_y * iw + px_x) as usize] = px;
                        }
                    }
                }
            }
        }
    }
}

/// Clip segment `a → b` to the rectangle `[x0, x1] × [y0, y1]`
/// (Liang–Barsky).
fn clip_segment(
    a: (f64, f64),
    b: (f64, f64),
    (x0, y0, x1, y1): (f64, f64, f64, f64),
) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, a.0 - x0),
        (dx, x1 - a.0),
        (-dy, a.1 - y0),
        (dy, y1 - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    if t0 > t1 {
        return None;
    }
    let at = |t: f64| {
        if t == 0.0 {
            a
        } else if t == 1.0 {
            b
        } else {
            (a.0 + t * dx, a.1 + t * dy)
        }
    };
    Some((at(t0), at(t1)))
}

fn draw_series(pm: &mut Pixmap, l: &Layout, s: &Series, clip: &Mask) {
    // Clip geometry to a slightly larger box than the plot area (line width
    // and caps), the mask does the exact edge.
    let m = 4.0;
    let bx = (
        l.left as f64 - m,
        l.top as f64 - m,
        l.right as f64 + m,
        l.bottom as f64 + m,
    );
    let ok = |p: &[f64; 2]| p[0].is_finite() && p[1].is_finite();
    let map = |p: &[f64; 2]| {
        let (x, y) = (l.sx(p[0]), l.sy(p[1]));
        // Keep far-away points finite for the clipping arithmetic.
        (x.clamp(-1e12, 1e12), y.clamp(-1e12, 1e12))
    };
    let mut pb = PathBuilder::new();
    let mut last: Option<(f64, f64)> = None;
    let mut dots = Vec::new();
    let n = s.points.len();
    for i in 0..n {
        let p = &s.points[i];
        if !ok(p) {
            continue;
        }
        let q = map(p);
        let prev_ok = i > 0 && ok(&s.points[i - 1]);
        let next_ok = i + 1 < n && ok(&s.points[i + 1]);
        if !prev_ok && !next_ok {
            dots.push(q);
            continue;
        }
        if prev_ok {
            let a = map(&s.points[i - 1]);
            if let Some((u, v)) = clip_segment(a, q, bx) {
                if last != Some(u) {
                    pb.move_to(u.0 as f32, u.1 as f32);
                }
                pb.line_to(v.0 as f32, v.1 as f32);
                last = Some(v);
            } else {
                last = None;
            }
        } else {
            last = None;
        }
    }
    let pt = paint(s.color);
    if let Some(path) = pb.finish() {
        pm.stroke_path(
            &path,
            &pt,
            &stroke(DATA_WIDTH, s.dashed),
            Transform::identity(),
            Some(clip),
        );
    }
    for (x, y) in dots {
        if let Some(c) = PathBuilder::from_circle(x as f32, y as f32, DATA_WIDTH) {
            pm.fill_path(
                &c,
                &pt,
                FillRule::Winding,
                Transform::identity(),
                Some(clip),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn labels(lo: f64, hi: f64, target: usize) -> Vec<String> {
        let step = best_step(lo, hi, target, false).expect("a step");
        tick_labels(&step.ticks(lo, hi, false), step)
    }

    #[test]
    fn tick_labels_use_the_step_decimals() {
        assert_eq!(labels(0.0, 0.3, 4), ["0.0", "0.1", "0.2", "0.3"]);
        assert_eq!(labels(0.0, 0.15, 4), ["0.00", "0.05", "0.10", "0.15"]);
        assert_eq!(labels(-0.2, 0.2, 3), ["-0.2", "0.0", "0.2"]);
        assert_eq!(labels(0.0, 40.0, 5), ["0", "10", "20", "30", "40"]);
        assert_eq!(labels(0.0, 3e6, 4), ["0", "1e6", "2e6", "3e6"]);
        assert_eq!(labels(0.0, 2e-7, 3), ["0", "1e-7", "2e-7"]);
        assert_eq!(labels(1e-7, 2e-7, 3), ["1.0e-7", "1.5e-7", "2.0e-7"]);
    }

    #[test]
    fn auto_range_rounds_outwards() {
        // [0, 10] + 5 % = [-0.5, 10.5], span 11, step ~0.55 -> 0.5.
        assert_eq!(auto_range(0.0, 10.0), Some((-0.5, 10.5)));
        // Constant 1: ±10 %, step 0.01.
        let (lo, hi) = auto_range(1.0, 1.0).unwrap();
        assert!(
            (lo - 0.9).abs() < 1e-15 && (hi - 1.1).abs() < 1e-15,
            "{lo} {hi}"
        );
        assert_eq!(auto_range(0.0, 0.0), Some((-1.0, 1.0)));
        assert_eq!(auto_range(-f64::MAX, f64::MAX), None);
    }

    #[test]
    fn clipping_keeps_inside_parts() {
        let r = (0.0, 0.0, 10.0, 10.0);
        assert_eq!(
            clip_segment((-5.0, 5.0), (15.0, 5.0), r),
            Some(((0.0, 5.0), (10.0, 5.0)))
        );
        assert_eq!(
            clip_segment((2.0, 2.0), (3.0, 3.0), r),
            Some(((2.0, 2.0), (3.0, 3.0)))
        );
        assert_eq!(clip_segment((-5.0, -1.0), (15.0, -1.0), r), None);
    }
}
