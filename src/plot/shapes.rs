//! The PNG drawing of the chart's marks other than lines: zero lines,
//! ellipses and scatter markers. The geometry helpers are shared with the
//! SVG backend so both draw the same shapes.

use tiny_skia::{FillRule, Mask, PathBuilder, Pixmap, Rect, Transform};

use super::{
    Ellipse, Layout, MARKER_LINE, Marker, MarkerShape, Scatter, ZERO_LINE, ellipse_ok, fill_px,
    paint, stroke,
};

/// The corners of a triangle marker centred at `(x, y)` with half-width `r`
/// (pointing up; pixel y grows downwards).
pub(super) fn triangle(x: f64, y: f64, r: f64) -> [(f64, f64); 3] {
    [
        (x, y - 1.2 * r),
        (x - 1.1 * r, y + 0.8 * r),
        (x + 1.1 * r, y + 0.8 * r),
    ]
}

/// Pixel column of data x = 0 and row of data y = 0, each when inside the
/// ranges.
pub(super) fn zero_positions(l: &Layout) -> (Option<f64>, Option<f64>) {
    let inside = |r: (f64, f64)| r.0 < 0.0 && r.1 > 0.0;
    (
        inside(l.x).then(|| l.sx(0.0)),
        inside(l.y).then(|| l.sy(0.0)),
    )
}

pub(super) fn draw_zero_lines(pm: &mut Pixmap, l: &Layout) {
    let (col, row) = zero_positions(l);
    if let Some(x) = col {
        let c = Layout::snap(x, l.left, l.right);
        fill_px(pm, c, l.top, 1, l.bottom - l.top, ZERO_LINE);
    }
    if let Some(y) = row {
        let r = Layout::snap(y, l.top, l.bottom);
        fill_px(pm, l.left, r, l.right - l.left, 1, ZERO_LINE);
    }
}

pub(super) fn draw_ellipses(pm: &mut Pixmap, l: &Layout, ellipses: &[Ellipse], clip: &Mask) {
    for e in ellipses.iter().filter(|e| ellipse_ok(e)) {
        let (x0, x1) = (
            l.sx(e.center[0] - e.radii[0]),
            l.sx(e.center[0] + e.radii[0]),
        );
        let (y0, y1) = (
            l.sy(e.center[1] + e.radii[1]),
            l.sy(e.center[1] - e.radii[1]),
        );
        let Some(rect) = Rect::from_ltrb(x0 as f32, y0 as f32, x1 as f32, y1 as f32) else {
            continue;
        };
        if let Some(path) = PathBuilder::from_oval(rect) {
            let st = stroke(MARKER_LINE, e.dashed);
            pm.stroke_path(
                &path,
                &paint(e.color),
                &st,
                Transform::identity(),
                Some(clip),
            );
        }
    }
}

pub(super) fn draw_scatter(pm: &mut Pixmap, l: &Layout, sets: &[Scatter], clip: &Mask) {
    for s in sets {
        for p in s
            .points
            .iter()
            .filter(|p| p[0].is_finite() && p[1].is_finite())
        {
            let (x, y) = (l.sx(p[0]), l.sy(p[1]));
            // Far outside: nothing to draw (and keeps f32 finite).
            if x.abs() > 1e7 || y.abs() > 1e7 {
                continue;
            }
            draw_marker(pm, (x as f32, y as f32), s.marker, s.color, Some(clip));
        }
    }
}

/// One marker centred at pixel `(x, y)`.
pub(super) fn draw_marker(
    pm: &mut Pixmap,
    (x, y): (f32, f32),
    m: Marker,
    color: [u8; 3],
    clip: Option<&Mask>,
) {
    let r = m.size;
    let path = match m.shape {
        MarkerShape::Circle => PathBuilder::from_circle(x, y, r),
        MarkerShape::Square => {
            Rect::from_xywh(x - r, y - r, 2.0 * r, 2.0 * r).map(PathBuilder::from_rect)
        }
        MarkerShape::Triangle => {
            let [a, b, c] = triangle(x as f64, y as f64, r as f64);
            let mut pb = PathBuilder::new();
            pb.move_to(a.0 as f32, a.1 as f32);
            pb.line_to(b.0 as f32, b.1 as f32);
            pb.line_to(c.0 as f32, c.1 as f32);
            pb.close();
            pb.finish()
        }
        MarkerShape::Cross => {
            let mut pb = PathBuilder::new();
            pb.move_to(x - r, y - r);
            pb.line_to(x + r, y + r);
            pb.move_to(x - r, y + r);
            pb.line_to(x + r, y - r);
            pb.finish()
        }
    };
    let Some(path) = path else { return };
    let pt = paint(color);
    if m.filled && m.shape != MarkerShape::Cross {
        pm.fill_path(&path, &pt, FillRule::Winding, Transform::identity(), clip);
    } else {
        let st = stroke(MARKER_LINE, false);
        pm.stroke_path(&path, &pt, &st, Transform::identity(), clip);
    }
}
