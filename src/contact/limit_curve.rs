//! The f_x = 0 slice of the limit surface ("limit curve"), the paper's
//! control lines and how far they leave it: the analysis behind
//! `padgrip limit-curve` ([`analyse`] → [`Report`]) and its figure
//! ([`Report::chart`], drawn by [`crate::plot`]).
//!
//! The slice is drawn in the `(f_y, τ)` plane: force along the pad's y axis
//! (the paper's gripping coordinate, against gravity) and moment about the
//! pad centre, both for the pad at normal force `f_n`.

use nalgebra::Vector2;
use serde::Serialize;

use super::minimum::{MinSettings, min_normal_force_with};
use super::pressure::{FieldKind, PressureField};
use super::rules::{self, Method};
use super::{Error, Twist, Wrench, non_negative};
use crate::plot::{Chart, Marker, Scatter, Series};

/// A point of the `(f_y, τ)` plane: N and N·m.
pub type Point = [f64; 2];

/// Boundary of the f_x = 0 slice at normal force `f_n`, `n` points evenly
/// spaced in the direction angle of `(f_y, τ/R)`, closed (last = first).
pub fn limit_curve(
    field: &PressureField,
    mu: f64,
    f_n: f64,
    n: usize,
    settings: &MinSettings,
) -> Result<Vec<Point>, Error> {
    super::in_range("mu", mu, super::MU_RANGE)?;
    non_negative("normal_force", f_n)?;
    let r = field.radius();
    let n = n.max(8);
    let mut out = Vec::with_capacity(n + 1);
    let mut warm: Option<Twist> = None;
    for i in 0..n {
        let a = std::f64::consts::TAU * i as f64 / n as f64;
        let w = Wrench::new(0.0, a.cos(), r * a.sin());
        let m = min_normal_force_with(field, &w, mu, warm, settings)?;
        warm = Some(m.twist);
        let s = f_n / m.f_n;
        out.push([w.fy * s, w.tau * s]);
    }
    out.push(out[0]);
    Ok(out)
}

/// Closed-form points and lines of the paper for CoP distance `p`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PaperLines {
    /// `A₀ = (μ f_n, 0)`, `B₀ = (0, ⅔ μ f_n R)`.
    pub a0: Point,
    pub b0: Point,
    /// `A_n`, `D_I`, `B_n` (upper half: moment on the CoP's side).
    pub a_n: Point,
    pub d_i: Point,
    pub b_n: Point,
}

impl PaperLines {
    /// The paper's points at normal force `f_n`.
    pub fn new(mu: f64, f_n: f64, radius: f64, p: f64) -> Self {
        let t = |x: (f64, f64)| [x.0, x.1];
        Self {
            a0: [mu * f_n, 0.0],
            b0: [0.0, rules::uniform_torsion_limit(mu, f_n, radius)],
            a_n: t(rules::point_a_n(mu, f_n, p)),
            d_i: t(rules::point_d_i(mu, f_n, radius, p)),
            b_n: t(rules::point_b_n(mu, f_n, radius, p)),
        }
    }
}

/// Howe–Cutkosky ellipse at normal force `f_n`, closed polyline.
pub fn ellipse(mu: f64, f_n: f64, radius: f64, n: usize) -> Vec<Point> {
    let fm = mu * f_n;
    let tm = rules::uniform_torsion_limit(mu, f_n, radius);
    (0..=n)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / n as f64;
            [fm * a.cos(), tm * a.sin()]
        })
        .collect()
}

/// How far a wrench of the `(f_y, τ)` plane (f_x = 0) is outside the limit
/// surface at `f_n`: `f_n*(point)/f_n` (> 1 outside).
pub fn outside_ratio(
    field: &PressureField,
    mu: f64,
    f_n: f64,
    pt: Point,
    settings: &MinSettings,
) -> Result<f64, Error> {
    let m = min_normal_force_with(field, &Wrench::new(0.0, pt[0], pt[1]), mu, None, settings)?;
    Ok(m.f_n / f_n)
}

/// Largest `outside_ratio` along the segment `a`–`b` (`n` samples), with the
/// point where it occurs.
pub fn worst_on_segment(
    field: &PressureField,
    mu: f64,
    f_n: f64,
    a: Point,
    b: Point,
    n: usize,
    settings: &MinSettings,
) -> Result<(f64, Point), Error> {
    let mut best = (f64::NEG_INFINITY, a);
    for i in 0..=n {
        let t = i as f64 / n as f64;
        // The end itself at t = 1 (a + (b − a) can round to a −0 moment).
        let p = if i == n {
            b
        } else {
            [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
        };
        let r = outside_ratio(field, mu, f_n, p, settings)?;
        if r > best.0 {
            best = (r, p);
        }
    }
    Ok(best)
}

/// What to analyse: the pad, the contact and the methods to compare.
#[derive(Debug, Clone, PartialEq)]
pub struct Request {
    /// Pad radius R, m.
    pub radius: f64,
    /// Friction coefficient μ.
    pub mu: f64,
    /// Normal force f_n, N.
    pub normal_force: f64,
    /// Centre of pressure in the pad frame, m.
    pub cop: Vector2<f64>,
    /// The methods to draw and check, in any order.
    pub methods: Vec<Method>,
    /// Points on the exact curve (at least 8 are used).
    pub points: usize,
    /// Tilt angle θ of the edge-contact rule, degrees.
    pub edge_tilt_deg: f64,
}

/// One drawn curve, line or point set of the `(f_y, τ)` plane (N, N·m).
#[derive(Debug, Clone, PartialEq)]
pub struct Drawn {
    /// Legend text.
    pub label: String,
    /// Series name in the CSV.
    pub key: &'static str,
    pub points: Vec<Point>,
    /// sRGB colour.
    pub color: [u8; 3],
    pub dashed: bool,
    /// Markers at the points instead of a line.
    pub markers: bool,
}

/// How far one control line (or the ellipse) leaves the exact curve.
#[derive(Debug, Clone, PartialEq)]
pub struct LineCheck {
    pub name: String,
    /// Largest `f_n*/f_n` along it (> 1 = outside: the rule under-grips).
    pub worst: f64,
    /// Where the largest value is.
    pub at: Point,
    /// `f_n*/f_n` at five evenly spaced points from the moment end to the
    /// force end (lines only, not the ellipse).
    pub profile: Option<Vec<f64>>,
}

/// Everything `padgrip limit-curve` prints, writes and draws.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    pub request: Request,
    /// The pressure field the CoP gives.
    pub field_kind: FieldKind,
    /// `|P|`, the virtual CoP distance of the paper's lines, m.
    pub cop_distance: f64,
    pub lines: PaperLines,
    /// `⅔ μ f_n R`, N·m.
    pub torsion_limit: f64,
    /// The exact slice, closed (last = first); see [`limit_curve`].
    pub curve: Vec<Point>,
    /// The slice's points of largest and smallest moment.
    pub max_moment: Point,
    pub min_moment: Point,
    /// Pure moment C_I the field transmits at `f_n`, N·m.
    pub pure_moment: f64,
    /// `cop-line` was asked for but is undefined (`|P| ≥ 2R/3`).
    pub cop_line_undefined: bool,
    pub checks: Vec<LineCheck>,
    pub drawn: Vec<Drawn>,
}

/// Analyse the request: the exact slice, the paper's points, and every
/// requested control line against the slice. Inputs are checked by the
/// library's rules (CoP inside the pad, μ and f_n in range).
pub fn analyse(req: &Request) -> Result<Report, Error> {
    let (r, mu, f_n) = (req.radius, req.mu, req.normal_force);
    let field = PressureField::from_cop(r, req.cop)?;
    let settings = MinSettings::default();
    let pd = req.cop.norm();
    let lines = PaperLines::new(mu, f_n, r, pd);
    let curve = limit_curve(&field, mu, f_n, req.points, &settings)?;
    let pick = |better: fn(f64, f64) -> bool, start: f64| {
        curve
            .iter()
            .fold([0.0, start], |a, p| if better(p[1], a[1]) { *p } else { a })
    };
    let max_moment = pick(|a, b| a > b, f64::NEG_INFINITY);
    let min_moment = pick(|a, b| a < b, f64::INFINITY);
    let unit_moment = Wrench::new(0.0, 0.0, 1.0);
    let pure_moment = f_n / super::min_normal_force(&field, &unit_moment, mu, None)?.f_n;
    let mut report = Report {
        request: req.clone(),
        field_kind: field.kind(),
        cop_distance: pd,
        lines,
        torsion_limit: rules::uniform_torsion_limit(mu, f_n, r),
        curve,
        max_moment,
        min_moment,
        pure_moment,
        cop_line_undefined: false,
        checks: Vec::new(),
        drawn: Vec::new(),
    };
    let segments = report.collect_lines();
    report.check_lines(&field, &segments, &settings)?;
    Ok(report)
}

/// A control line to check: its name and ends (moment end last), or the
/// quarter ellipse.
enum Segment {
    Line(String, Point, Point),
    Ellipse,
}

fn drawn(label: &str, key: &'static str, points: Vec<Point>, color: [u8; 3]) -> Drawn {
    Drawn {
        label: label.into(),
        key,
        points,
        color,
        dashed: false,
        markers: false,
    }
}

const BLUE: [u8; 3] = [31, 119, 180];
const GREY: [u8; 3] = [127, 127, 127];
const RED: [u8; 3] = [214, 39, 40];
const GREEN: [u8; 3] = [44, 160, 44];
const PURPLE: [u8; 3] = [148, 103, 189];

impl Report {
    fn has(&self, m: Method) -> bool {
        self.request.methods.contains(&m)
    }

    /// Fill [`Report::drawn`] in the methods' order and list the segments
    /// to check.
    fn collect_lines(&mut self) -> Vec<Segment> {
        let (mu, f_n, r) = (
            self.request.mu,
            self.request.normal_force,
            self.request.radius,
        );
        let l = self.lines.clone();
        let mut checks = Vec::new();
        if self.has(Method::Exact) {
            let d = drawn("exact limit curve", "exact", self.curve.clone(), BLUE);
            self.drawn.push(d);
        }
        if self.has(Method::UniformLine) {
            let (a, b) = (l.a0, l.b0);
            checks.push(Segment::Line("uniform line A0-B0".into(), a, b));
            let mirrored = "uniform line A0-B0, mirrored (τ < 0)".into();
            checks.push(Segment::Line(mirrored, a, [b[0], -b[1]]));
            let pts = vec![b, a, [0.0, -b[1]]];
            let d = drawn("uniform line A0-B0", "uniform-line", pts, GREY);
            self.drawn.push(Drawn { dashed: true, ..d });
        }
        if self.has(Method::CopLine) {
            if rules::cop_line(1.0, 0.0, mu, r, self.cop_distance).is_some() {
                self.cop_line(&mut checks);
            } else {
                self.cop_line_undefined = true;
            }
        }
        if self.has(Method::Ellipsoid) {
            let e = ellipse(mu, f_n, r, 180);
            let d = drawn("Howe-Cutkosky ellipse", "ellipsoid", e, GREEN);
            self.drawn.push(Drawn { dashed: true, ..d });
            checks.push(Segment::Ellipse);
        }
        if self.has(Method::Edge) {
            let tilt = self.request.edge_tilt_deg.to_radians();
            let fe = mu * f_n * tilt.cos().max(0.0);
            let d = drawn("edge contact", "edge", vec![[-fe, 0.0], [fe, 0.0]], PURPLE);
            self.drawn.push(d);
        }
        checks
    }

    /// The paper's CoP line, its mirror image and its points.
    fn cop_line(&mut self, checks: &mut Vec<Segment>) {
        let (a, b) = (self.lines.a_n, self.lines.b_n);
        checks.push(Segment::Line(
            "paper CoP line A_n-B_n (τ same side)".into(),
            a,
            b,
        ));
        // The rule uses |τ|: for an opposed moment it draws the mirror
        // image about the force axis.
        let (ma, mb) = ([a[0], -a[1]], [b[0], -b[1]]);
        checks.push(Segment::Line(
            "paper CoP line, mirrored (τ opposed)".into(),
            ma,
            mb,
        ));
        self.drawn
            .push(drawn("paper A_n-B_n", "cop-line", vec![b, a], RED));
        let d = drawn(
            "paper, |τ| mirrored",
            "cop-line-mirrored",
            vec![mb, ma],
            RED,
        );
        self.drawn.push(Drawn { dashed: true, ..d });
        let pts = vec![a, self.lines.d_i, b];
        let d = drawn("A_n, D_I, B_n", "paper-points", pts, RED);
        self.drawn.push(Drawn { markers: true, ..d });
    }

    fn check_lines(
        &mut self,
        field: &PressureField,
        segments: &[Segment],
        settings: &MinSettings,
    ) -> Result<(), Error> {
        let (mu, f_n) = (self.request.mu, self.request.normal_force);
        for s in segments {
            let check = match s {
                Segment::Ellipse => self.check_ellipse(field, settings)?,
                Segment::Line(name, a, b) => {
                    let (worst, at) = worst_on_segment(field, mu, f_n, *a, *b, 200, settings)?;
                    let profile = (0..=4)
                        .map(|k| {
                            let t = k as f64 / 4.0;
                            let q = [b[0] + t * (a[0] - b[0]), b[1] + t * (a[1] - b[1])];
                            outside_ratio(field, mu, f_n, q, settings)
                        })
                        .collect::<Result<_, _>>()?;
                    LineCheck {
                        name: name.clone(),
                        worst,
                        at,
                        profile: Some(profile),
                    }
                }
            };
            self.checks.push(check);
        }
        Ok(())
    }

    /// The quarter ellipse sampled in angle, both signs of the moment.
    fn check_ellipse(
        &self,
        field: &PressureField,
        settings: &MinSettings,
    ) -> Result<LineCheck, Error> {
        let (mu, f_n) = (self.request.mu, self.request.normal_force);
        let mut worst = (f64::NEG_INFINITY, [mu * f_n, 0.0]);
        for i in 0..=64 {
            let t = std::f64::consts::FRAC_PI_2 * i as f64 / 64.0;
            let p = [mu * f_n * t.cos(), self.torsion_limit * t.sin()];
            for q in [p, [p[0], -p[1]]] {
                let v = outside_ratio(field, mu, f_n, q, settings)?;
                if v > worst.0 {
                    worst = (v, q);
                }
            }
        }
        Ok(LineCheck {
            name: "Howe-Cutkosky ellipse (both signs)".into(),
            worst: worst.0,
            at: worst.1,
            profile: None,
        })
    }

    /// The exact slice every 15° of direction angle: `(angle°, point)`.
    pub fn every_15_degrees(&self) -> Vec<(f64, Point)> {
        let n = self.request.points.max(8);
        self.curve
            .iter()
            .enumerate()
            .step_by((n / 24).max(1))
            .map(|(i, p)| (360.0 * i as f64 / n as f64, *p))
            .take_while(|(a, _)| *a < 360.0)
            .collect()
    }

    /// The figure: every drawn series in the `(f_y [N], τ [N·mm])` plane.
    pub fn chart(&self) -> Chart {
        let q = &self.request;
        let title = format!(
            "Limit curve f_x = 0: R = {} mm, μ = {}, f_n = {} N, |CoP| = {:.2} R",
            q.radius * 1e3,
            q.mu,
            q.normal_force,
            self.cop_distance / q.radius
        );
        let nmm = |p: &Vec<Point>| p.iter().map(|p| [p[0], p[1] * 1e3]).collect();
        let mut chart = Chart {
            title,
            x_label: "friction force f_y [N]".into(),
            y_label: "moment about pad centre τ [N·mm]".into(),
            zero_lines: true,
            ..Chart::default()
        };
        for d in &self.drawn {
            if d.markers {
                chart.scatter.push(Scatter {
                    label: d.label.clone(),
                    points: nmm(&d.points),
                    color: d.color,
                    marker: Marker::default(),
                });
            } else {
                chart.series.push(Series {
                    label: d.label.clone(),
                    points: nmm(&d.points),
                    color: d.color,
                    dashed: d.dashed,
                });
            }
        }
        chart
    }
}

/// Convenience: the virtual CoP `(|P|, 0)` the paper's lines are drawn for.
pub fn virtual_cop(cop: &Vector2<f64>) -> Vector2<f64> {
    Vector2::new(cop.norm(), 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn request(cop: Vector2<f64>, methods: Vec<Method>) -> Request {
        Request {
            radius: 0.025,
            mu: 0.8,
            normal_force: 2.0,
            cop,
            methods,
            points: 72,
            edge_tilt_deg: 0.0,
        }
    }

    #[test]
    fn report_checks_the_requested_lines_and_charts_them() {
        let rep = analyse(&request(Vector2::new(0.00625, 0.0), Method::ALL.to_vec())).unwrap();
        let names: Vec<&str> = rep.checks.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names.len(), 5, "{names:?}");
        assert_eq!(names[4], "Howe-Cutkosky ellipse (both signs)");
        assert!(rep.checks[4].profile.is_none());
        // The paper's line ends at A_n, on the curve.
        let cop_line = &rep.checks[2];
        let end = cop_line.profile.as_ref().unwrap()[4];
        assert!(
            (end - 1.0).abs() < 1e-3 && cop_line.worst > 1.4,
            "{cop_line:?}"
        );
        assert_eq!(rep.every_15_degrees().len(), 24);
        // Markers for the paper's points, a line for every other series,
        // moments in N·mm.
        let chart = rep.chart();
        assert_eq!(chart.scatter.len(), 1);
        assert_eq!(chart.series.len(), rep.drawn.len() - 1);
        assert!((chart.scatter[0].points[2][1] - 1e3 * rep.lines.b_n[1]).abs() < 1e-9);
    }

    #[test]
    fn cop_line_is_undefined_far_out() {
        let rep = analyse(&request(Vector2::new(0.018, 0.0), vec![Method::CopLine])).unwrap();
        assert!(rep.cop_line_undefined && rep.checks.is_empty() && rep.drawn.is_empty());
    }
}
