//! The same charts as SVG text: the layout of the PNG renderer (margins,
//! ranges, ticks, labels) drawn as vector elements, so `--plot F.svg` and
//! `--plot F.png` show the same figure. Deterministic: the same input gives
//! the same bytes.

use std::fmt::Write as _;

use super::{
    BAND_ALPHA, Chart, DASH, DATA_WIDTH, Ellipse, FRAME, GRID, Layout, MARKER_LINE, MAX_SIDE,
    Marker, MarkerShape, PAD, PlotError, Sample, Scatter, TEXT, TEXT_H, TICK_LEN, TITLE_TOP,
    YLABEL_TOP, ZERO_LINE,
};

fn rgb(c: [u8; 3]) -> String {
    format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2])
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Text with its top-left corner at `(x, y)` (the PNG renderer's anchor).
fn text(out: &mut String, x: f64, y: f64, anchor: &str, s: &str) {
    let _ = writeln!(
        out,
        r#"<text x="{x:.1}" y="{:.1}" text-anchor="{anchor}" font-family="monospace" font-size="14" fill="{}">{}</text>"#,
        y + TEXT_H as f64 - 3.0,
        rgb(TEXT),
        esc(s)
    );
}

fn svg_zero_lines(l: &Layout, out: &mut String) {
    let (col, row) = super::shapes::zero_positions(l);
    let c = rgb(ZERO_LINE);
    if let Some(x) = col {
        let _ = writeln!(
            out,
            r#"<line x1="{x:.2}" y1="{}" x2="{x:.2}" y2="{}" stroke="{c}"/>"#,
            l.top, l.bottom
        );
    }
    if let Some(y) = row {
        let _ = writeln!(
            out,
            r#"<line x1="{}" y1="{y:.2}" x2="{}" y2="{y:.2}" stroke="{c}"/>"#,
            l.left, l.right
        );
    }
}

fn svg_ellipses(l: &Layout, ellipses: &[Ellipse], clip: &str, out: &mut String) {
    for e in ellipses.iter().filter(|e| super::ellipse_ok(e)) {
        let rx = l.sx(e.center[0] + e.radii[0]) - l.sx(e.center[0]);
        let ry = l.sy(e.center[1]) - l.sy(e.center[1] + e.radii[1]);
        let dash = if e.dashed {
            format!(r#" stroke-dasharray="{},{}""#, DASH[0], DASH[1])
        } else {
            String::new()
        };
        let _ = writeln!(
            out,
            r#"<ellipse cx="{:.2}" cy="{:.2}" rx="{rx:.2}" ry="{ry:.2}" fill="none" stroke="{}" stroke-width="{MARKER_LINE}"{dash} clip-path="url(#{clip})"/>"#,
            l.sx(e.center[0]),
            l.sy(e.center[1]),
            rgb(e.color)
        );
    }
}

fn svg_scatter(l: &Layout, sets: &[Scatter], clip: &str, out: &mut String) {
    let attr = format!(r#" clip-path="url(#{clip})""#);
    for s in sets {
        for p in s
            .points
            .iter()
            .filter(|p| p[0].is_finite() && p[1].is_finite())
        {
            marker(out, (l.sx(p[0]), l.sy(p[1])), s.marker, s.color, &attr);
        }
    }
}

/// One marker centred at `(x, y)`; `extra` is appended to its attributes.
fn marker(out: &mut String, (x, y): (f64, f64), m: Marker, color: [u8; 3], extra: &str) {
    let c = rgb(color);
    let r = m.size as f64;
    let paint = if m.filled && m.shape != MarkerShape::Cross {
        format!(r#"fill="{c}""#)
    } else {
        format!(r#"fill="none" stroke="{c}" stroke-width="{MARKER_LINE}""#)
    };
    let _ = match m.shape {
        MarkerShape::Circle => writeln!(
            out,
            r#"<circle cx="{x:.2}" cy="{y:.2}" r="{r}" {paint}{extra}/>"#
        ),
        MarkerShape::Square => writeln!(
            out,
            r#"<rect x="{:.2}" y="{:.2}" width="{}" height="{}" {paint}{extra}/>"#,
            x - r,
            y - r,
            2.0 * r,
            2.0 * r
        ),
        MarkerShape::Triangle => {
            let [a, b, d] = super::shapes::triangle(x, y, r);
            writeln!(
                out,
                r#"<polygon points="{:.2},{:.2} {:.2},{:.2} {:.2},{:.2}" {paint}{extra}/>"#,
                a.0, a.1, b.0, b.1, d.0, d.1
            )
        }
        MarkerShape::Cross => writeln!(
            out,
            r#"<path d="M{:.2},{:.2} L{:.2},{:.2} M{:.2},{:.2} L{:.2},{:.2}" {paint}{extra}/>"#,
            x - r,
            y - r,
            x + r,
            y + r,
            x - r,
            y + r,
            x + r,
            y - r
        ),
    };
}

impl Chart {
    fn svg_body(&self, l: &Layout, dy: u32, out: &mut String) {
        let _ = writeln!(out, r#"<g transform="translate(0,{dy})">"#);
        let (pl, pt, pr, pb) = (l.left as f64, l.top as f64, l.right as f64, l.bottom as f64);
        let clip = format!("clip{dy}");
        let _ = writeln!(
            out,
            r#"<clipPath id="{clip}"><rect x="{pl}" y="{pt}" width="{}" height="{}"/></clipPath>"#,
            pr - pl,
            pb - pt
        );
        for b in &self.bands {
            if b.y0.is_nan() || b.y1.is_nan() {
                continue;
            }
            let ya = l.sy(b.y0).clamp(pt, pb);
            let yb = l.sy(b.y1).clamp(pt, pb);
            let _ = writeln!(
                out,
                r#"<rect x="{pl}" y="{:.2}" width="{}" height="{:.2}" fill="{}" fill-opacity="{BAND_ALPHA}"/>"#,
                ya.min(yb),
                pr - pl,
                (ya - yb).abs(),
                rgb(b.color)
            );
        }
        for &t in &l.x_ticks {
            let x = l.sx(t);
            let _ = writeln!(
                out,
                r#"<line x1="{x:.2}" y1="{pt}" x2="{x:.2}" y2="{pb}" stroke="{}"/>"#,
                rgb(GRID)
            );
        }
        for &t in &l.y_ticks {
            let y = l.sy(t);
            let _ = writeln!(
                out,
                r#"<line x1="{pl}" y1="{y:.2}" x2="{pr}" y2="{y:.2}" stroke="{}"/>"#,
                rgb(GRID)
            );
        }
        if self.zero_lines {
            svg_zero_lines(l, out);
        }
        let dash = format!("{},{}", DASH[0], DASH[1]);
        for hl in &self.hlines {
            if !hl.y.is_finite() || hl.y < l.y.0 || hl.y > l.y.1 {
                continue;
            }
            let y = l.sy(hl.y);
            let _ = writeln!(
                out,
                r#"<line x1="{pl}" y1="{y:.2}" x2="{pr}" y2="{y:.2}" stroke="{}" stroke-width="1.5" stroke-dasharray="{dash}"/>"#,
                rgb(hl.color)
            );
            if let Some((tx, ty, _, _)) = super::hline_label_box(l, hl) {
                text(out, tx as f64, ty as f64, "start", &hl.label);
            }
        }
        svg_ellipses(l, &self.ellipses, &clip, out);
        self.svg_series(l, &clip, out);
        svg_scatter(l, &self.scatter, &clip, out);
        self.svg_frame_and_text(l, out);
        self.svg_legend(l, out);
        let _ = writeln!(out, "</g>");
    }

    fn svg_series(&self, l: &Layout, clip: &str, out: &mut String) {
        let dash = format!("{},{}", DASH[0], DASH[1]);
        for s in &self.series {
            let style = format!(
                r#"fill="none" stroke="{}" stroke-width="{DATA_WIDTH}"{} clip-path="url(#{clip})""#,
                rgb(s.color),
                if s.dashed {
                    format!(r#" stroke-dasharray="{dash}""#)
                } else {
                    String::new()
                }
            );
            // A non-finite point breaks the line; a lone point is a dot.
            for run in s
                .points
                .split(|p| !(p[0].is_finite() && p[1].is_finite()))
                .filter(|r| !r.is_empty())
            {
                if run.len() == 1 {
                    let _ = writeln!(
                        out,
                        r#"<circle cx="{:.2}" cy="{:.2}" r="{}" fill="{}"/>"#,
                        l.sx(run[0][0]),
                        l.sy(run[0][1]),
                        DATA_WIDTH,
                        rgb(s.color)
                    );
                    continue;
                }
                let mut pts = String::new();
                for p in run {
                    let _ = write!(pts, "{:.2},{:.2} ", l.sx(p[0]), l.sy(p[1]));
                }
                let _ = writeln!(out, r#"<polyline points="{}" {style}/>"#, pts.trim_end());
            }
        }
    }

    fn svg_frame_and_text(&self, l: &Layout, out: &mut String) {
        let (pl, pt, pr, pb) = (l.left as f64, l.top as f64, l.right as f64, l.bottom as f64);
        let _ = writeln!(
            out,
            r#"<rect x="{pl}" y="{pt}" width="{}" height="{}" fill="none" stroke="{}"/>"#,
            pr - pl,
            pb - pt,
            rgb(FRAME)
        );
        for (&t, lab) in l.x_ticks.iter().zip(&l.x_labels) {
            let x = l.sx(t);
            let _ = writeln!(
                out,
                r#"<line x1="{x:.2}" y1="{pb}" x2="{x:.2}" y2="{}" stroke="{}"/>"#,
                pb + TICK_LEN as f64,
                rgb(FRAME)
            );
            text(out, x, pb + TICK_LEN as f64 + 4.0, "middle", lab);
        }
        for (&t, lab) in l.y_ticks.iter().zip(&l.y_labels) {
            let y = l.sy(t);
            let _ = writeln!(
                out,
                r#"<line x1="{}" y1="{y:.2}" x2="{pl}" y2="{y:.2}" stroke="{}"/>"#,
                pl - TICK_LEN as f64,
                rgb(FRAME)
            );
            text(
                out,
                pl - TICK_LEN as f64 - 4.0,
                y - TEXT_H as f64 / 2.0,
                "end",
                lab,
            );
        }
        text(
            out,
            l.w as f64 / 2.0,
            TITLE_TOP as f64,
            "middle",
            &self.title,
        );
        text(out, PAD as f64, YLABEL_TOP as f64, "start", &self.y_label);
        text(
            out,
            (pl + pr) / 2.0,
            pb + (TICK_LEN + 4 + TEXT_H + 6) as f64,
            "middle",
            &self.x_label,
        );
    }

    fn svg_legend(&self, l: &Layout, out: &mut String) {
        let entries = self.legend_entries();
        if entries.is_empty() {
            return;
        }
        let row = (TEXT_H + 4) as f64;
        let widest = entries
            .iter()
            .map(|e| super::text_px(e.label))
            .max()
            .unwrap_or(0) as f64;
        let (bw, bh) = (46.0 + widest, 6.0 + row * entries.len() as f64);
        // The PNG renderer's corner (the box sizes agree).
        let (cx, cy) = self.legend_corner(l, bw as u32, bh as u32);
        let (bx, by) = (cx.max(0) as f64, cy.max(0) as f64);
        let _ = writeln!(
            out,
            r##"<rect x="{bx}" y="{by}" width="{bw}" height="{bh}" fill="#ffffff" stroke="#969696"/>"##
        );
        for (i, e) in entries.iter().enumerate() {
            let ty = by + 4.0 + row * i as f64;
            let ly = ty + 7.0;
            match e.sample {
                Sample::Line { dashed } => {
                    let _ = writeln!(
                        out,
                        r#"<line x1="{}" y1="{ly}" x2="{}" y2="{ly}" stroke="{}" stroke-width="{DATA_WIDTH}"{}/>"#,
                        bx + 6.0,
                        bx + 34.0,
                        rgb(e.color),
                        if dashed {
                            format!(r#" stroke-dasharray="{},{}""#, DASH[0], DASH[1])
                        } else {
                            String::new()
                        }
                    );
                }
                Sample::Mark(m) => marker(out, (bx + 20.0, ly), m, e.color, ""),
            }
            text(out, bx + 40.0, ty, "start", e.label);
        }
    }

    /// The chart as SVG text, `width × height`.
    pub fn svg(&self, width: u32, height: u32) -> Result<String, PlotError> {
        stack_svg(std::slice::from_ref(self), width, height)
    }
}

/// [`super::stack_png`] as SVG: the charts stacked with aligned plot areas.
pub fn stack_svg(charts: &[Chart], width: u32, height_each: u32) -> Result<String, PlotError> {
    if charts.is_empty() {
        return Err(PlotError::NoCharts);
    }
    let total = charts.len() as u64 * height_each as u64;
    if total > MAX_SIDE as u64 || width > MAX_SIDE {
        return Err(PlotError::TooLarge {
            width,
            height: total.min(u32::MAX as u64) as u32,
        });
    }
    let mut left = 0;
    for c in charts {
        left = left.max(c.needed_left(width, height_each)?);
    }
    let mut out = format!(
        r##"<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{total}" viewBox="0 0 {width} {total}">
<rect width="100%" height="100%" fill="#ffffff"/>
"##
    );
    for (i, c) in charts.iter().enumerate() {
        let l = c.layout(width, height_each, left)?;
        c.svg_body(&l, i as u32 * height_each, &mut out);
    }
    out.push_str("</svg>\n");
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::super::Series;
    use super::*;

    #[test]
    fn svg_has_the_series_and_breaks_at_nan() {
        let c = Chart {
            title: "t <1>".into(),
            series: vec![Series {
                label: "a".into(),
                points: vec![
                    [0.0, 0.0],
                    [1.0, 1.0],
                    [f64::NAN, 0.0],
                    [2.0, 0.5],
                    [3.0, 0.2],
                ],
                color: [1, 2, 3],
                dashed: false,
            }],
            ..Chart::default()
        };
        let s = c.svg(400, 300).unwrap();
        assert!(s.starts_with("<svg") && s.ends_with("</svg>\n"));
        assert_eq!(s.matches("<polyline").count(), 2, "{s}");
        assert!(s.contains("t &lt;1&gt;"));
        assert_eq!(s, c.svg(400, 300).unwrap(), "deterministic");
    }
}
