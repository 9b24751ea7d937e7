//! `padgrip limit-curve`: the f_x = 0 slice of a pad's limit surface, the
//! paper's control lines and how far they leave the curve.

use std::fmt::Write as _;
use std::path::PathBuf;

use nalgebra::Vector2;

use super::CliError;
use crate::contact;
use crate::contact::limit_curve::{Report, Request, analyse};
use crate::contact::rules::Method;

/// A method of `--method` (the names of [`Method::name`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MethodArg {
    /// The exact limit curve of the CoP's pressure field.
    Exact,
    /// The paper's uniform control line A0-B0.
    UniformLine,
    /// The paper's CoP control line A_n-B_n (and its mirror image).
    CopLine,
    /// The Howe-Cutkosky ellipse.
    Ellipsoid,
    /// Edge (point) contact.
    Edge,
}

impl From<MethodArg> for Method {
    fn from(m: MethodArg) -> Method {
        match m {
            MethodArg::Exact => Method::Exact,
            MethodArg::UniformLine => Method::UniformLine,
            MethodArg::CopLine => Method::CopLine,
            MethodArg::Ellipsoid => Method::Ellipsoid,
            MethodArg::Edge => Method::Edge,
        }
    }
}

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Pad radius R, m.
    #[arg(long, default_value_t = crate::pad::PadGeometry::default().radius, allow_hyphen_values = true)]
    pub radius: f64,
    /// Friction coefficient μ.
    #[arg(long, default_value_t = 0.8, allow_hyphen_values = true)]
    pub mu: f64,
    /// Normal force f_n, N.
    #[arg(long, default_value_t = 2.0, allow_hyphen_values = true)]
    pub normal_force: f64,
    /// Centre of pressure in the pad frame, m, as X,Y.
    #[arg(long, default_value = "0,0", allow_hyphen_values = true)]
    pub cop: String,
    /// Methods to draw, comma separated (default: all).
    #[arg(long, value_enum, value_delimiter = ',')]
    pub method: Vec<MethodArg>,
    /// Points on the exact curve.
    #[arg(long, default_value_t = 360, allow_hyphen_values = true)]
    pub points: usize,
    /// Tilt angle θ of the edge-contact rule, degrees.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub edge_tilt_deg: f64,
    /// Write every curve and line as CSV (series,f_y_n,tau_nm).
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Draw the slice and the lines: .svg or .png (the same labelled chart).
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

/// Parse `X,Y[,Z]` with exactly `n` finite-or-not numbers; names the flag.
pub(crate) fn parse_list(flag: &str, s: &str, n: usize) -> Result<Vec<f64>, CliError> {
    let v: Result<Vec<f64>, _> = s.split(',').map(|t| t.trim().parse::<f64>()).collect();
    match v {
        Ok(v) if v.len() == n => Ok(v),
        _ => Err(CliError::input(format!(
            "--{flag}: expected {n} comma-separated numbers, got {s:?}"
        ))),
    }
}

fn bad(e: contact::Error) -> CliError {
    CliError::input(format!("invalid input: {e}"))
}

/// Chart size of `--plot`, px.
const PLOT_SIZE: (u32, u32) = (900, 620);

/// The arguments checked and turned into the library's request.
fn request(args: &Args) -> Result<Request, CliError> {
    let c = parse_list("cop", &args.cop, 2)?;
    let cop = Vector2::new(c[0], c[1]);
    let radius = contact::positive("radius", args.radius).map_err(bad)?;
    let mu = contact::positive("mu", args.mu).map_err(bad)?;
    let normal_force = contact::non_negative("normal-force", args.normal_force).map_err(bad)?;
    contact::finite("edge-tilt-deg", args.edge_tilt_deg).map_err(bad)?;
    if args.points < 8 || args.points > 100_000 {
        return Err(CliError::input(format!(
            "--points must be in 8..=100000, got {}",
            args.points
        )));
    }
    let methods = if args.method.is_empty() {
        Method::ALL.to_vec()
    } else {
        args.method.iter().map(|&m| m.into()).collect()
    };
    Ok(Request {
        radius,
        mu,
        normal_force,
        cop,
        methods,
        points: args.points,
        edge_tilt_deg: args.edge_tilt_deg,
    })
}

pub fn run(args: Args) -> Result<(), CliError> {
    let req = request(&args)?;
    let plot_format = match &args.plot {
        Some(p) => {
            let f = crate::io::ImageFormat::from_path(p, "--plot").map_err(CliError::input)?;
            crate::io::check_output(p, "--plot").map_err(CliError::input)?;
            Some(f)
        }
        None => None,
    };
    if let Some(p) = &args.csv {
        crate::io::check_output(p, "--csv").map_err(CliError::input)?;
    }
    let report = analyse(&req).map_err(bad)?;
    let out = text(&report);
    if let Some(path) = &args.csv {
        let mut csv = String::from("series,f_y_n,tau_nm\n");
        for d in &report.drawn {
            for p in &d.points {
                let _ = writeln!(csv, "{},{:.9},{:.12}", d.key, p[0], p[1]);
            }
        }
        write(path, csv.as_bytes())?;
    }
    if let (Some(path), Some(format)) = (&args.plot, plot_format) {
        let chart = report.chart();
        let (w, h) = PLOT_SIZE;
        let bytes = match format {
            crate::io::ImageFormat::Png => chart.png(w, h),
            crate::io::ImageFormat::Svg => chart.svg(w, h).map(String::into_bytes),
        }
        .map_err(|e| CliError::job(format!("--plot {}: {e}", path.display())))?;
        write(path, &bytes)?;
    }
    print!("{out}");
    Ok(())
}

fn write(path: &std::path::Path, bytes: &[u8]) -> Result<(), CliError> {
    crate::io::write_atomic(path, bytes)
        .map_err(|e| CliError::job(format!("writing {}: {e}", path.display())))
}

fn nmm(t: f64) -> f64 {
    // + 0: a mirrored line's zero moment is −0, printed "-0.0000".
    t * 1e3 + 0.0
}

/// The printed report.
fn text(rep: &Report) -> String {
    let q = &rep.request;
    let (cop, l) = (q.cop, &rep.lines);
    let mut out = String::new();
    let _ = writeln!(
        out,
        "limit curve (f_x = 0 slice): R = {} m, μ = {}, f_n = {} N, CoP = ({}, {}) m, {:?} field",
        q.radius, q.mu, q.normal_force, cop.x, cop.y, rep.field_kind
    );
    let _ = writeln!(
        out,
        "moments are about the pad centre; τ > 0 with f_y > 0 is on the CoP's side when the CoP is on +x"
    );
    if cop.y != 0.0 {
        let _ = writeln!(
            out,
            "note: the paper's lines use the virtual CoP (|P|, 0) = ({:.6}, 0); the exact curve uses the CoP given",
            rep.cop_distance
        );
    }
    let _ = writeln!(out, "closed forms (paper):");
    let _ = writeln!(
        out,
        "  A_n = ({:.4} N, {:.4} N·mm)  pure translation",
        l.a_n[0],
        nmm(l.a_n[1])
    );
    let _ = writeln!(
        out,
        "  D_I = ({:.4} N, {:.4} N·mm)  rotation about the pad centre",
        l.d_i[0],
        nmm(l.d_i[1])
    );
    let _ = writeln!(
        out,
        "  B_n = (0 N, {:.4} N·mm)  line A_n D_I at f = 0",
        nmm(l.b_n[1])
    );
    let _ = writeln!(out, "exact slice:");
    let (hi, lo) = (rep.max_moment, rep.min_moment);
    let _ = writeln!(
        out,
        "  max moment {:.4} N·mm at f_y = {:.4} N (⅔ μ f_n R = {:.4} N·mm); min {:.4} N·mm at f_y = {:.4} N",
        nmm(hi[1]),
        hi[0],
        nmm(rep.torsion_limit),
        nmm(lo[1]),
        lo[0]
    );
    let _ = writeln!(
        out,
        "  pure moment C_I = ±{:.4} N·mm; B_n/C_I = {:.4}",
        nmm(rep.pure_moment),
        l.b_n[1] / rep.pure_moment
    );
    checks_text(rep, &mut out);
    if q.methods.contains(&Method::Exact) {
        let _ = writeln!(out, "exact slice (every 15°):");
        let _ = writeln!(
            out,
            "  {:>8}  {:>10}  {:>12}",
            "angle°", "f_y [N]", "τ [N·mm]"
        );
        for (ang, p) in rep.every_15_degrees() {
            let _ = writeln!(out, "  {ang:>8.1}  {:>10.5}  {:>12.5}", p[0], nmm(p[1]));
        }
    }
    out
}

/// The control lines' rows (and the note when cop-line is undefined).
fn checks_text(rep: &Report, out: &mut String) {
    if rep.cop_line_undefined {
        let _ = writeln!(out, "  cop-line: undefined for |P| >= 2R/3");
    }
    if !rep.checks.is_empty() {
        let _ = writeln!(
            out,
            "control lines vs exact curve (worst f_n*/f_n along the line; > 1 = outside, the rule under-grips there):"
        );
    }
    for c in &rep.checks {
        let _ = write!(
            out,
            "  {:<40} {:.4} at ({:.4} N, {:.4} N·mm) {}",
            c.name,
            c.worst,
            c.at[0],
            nmm(c.at[1]),
            verdict(c.worst)
        );
        if let Some(profile) = &c.profile {
            let p: Vec<String> = profile.iter().map(|r| format!("{r:.3}")).collect();
            let _ = write!(out, "; along it (moment end → force end): {}", p.join(" "));
        }
        out.push('\n');
    }
}

fn verdict(v: f64) -> &'static str {
    if v > 1.0 + 1e-9 { "OUTSIDE" } else { "inside" }
}
