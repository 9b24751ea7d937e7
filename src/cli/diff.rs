//! `padgrip diff A B [--tol-rad R --tol-m M --tol-n F --tol-deg D --tol-s S]`: compare two plans;
//! exit 1 when B deviates from A beyond the tolerances.

use std::path::PathBuf;

use super::CliError;
use crate::plan::diff::{Tolerances, diff};
use crate::plan::file::Plan;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Reference plan (e.g. the committed plans/NAME.plan.json).
    pub a: PathBuf,
    /// Plan to compare with it.
    pub b: PathBuf,
    /// Joint-angle tolerance, rad.
    #[arg(long, default_value_t = 1e-6)]
    pub tol_rad: f64,
    /// Pad-position tolerance, m.
    #[arg(long, default_value_t = 1e-6)]
    pub tol_m: f64,
    /// Force-reference tolerance, N.
    #[arg(long, default_value_t = 1e-6)]
    pub tol_n: f64,
    /// Pad-orientation tolerance, degrees.
    #[arg(long, default_value_t = 1e-4)]
    pub tol_deg: f64,
    /// Node-time tolerance, s.
    #[arg(long, default_value_t = 1e-6)]
    pub tol_s: f64,
}

pub fn run(args: Args) -> Result<(), CliError> {
    for (name, v) in [
        ("--tol-rad", args.tol_rad),
        ("--tol-m", args.tol_m),
        ("--tol-n", args.tol_n),
        ("--tol-deg", args.tol_deg),
        ("--tol-s", args.tol_s),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(CliError::input(format!("{name} must be >= 0, got {v}")));
        }
    }
    let a = Plan::load(&args.a).map_err(CliError::input)?;
    let b = Plan::load(&args.b).map_err(CliError::input)?;
    let d = diff(&a, &b);
    let tol = Tolerances {
        rad: args.tol_rad,
        m: args.tol_m,
        n: args.tol_n,
        pad_rad: args.tol_deg.to_radians(),
        s: args.tol_s,
    };
    println!("padgrip diff {} {}", args.a.display(), args.b.display());
    for c in &d.changes {
        println!("  changed: {c}");
    }
    println!("  max joint deviation [rad]:");
    for (name, v) in &d.joint_max {
        let flag = if *v > tol.rad { "  > tol" } else { "" };
        println!("    {name:<16} {v:.3e}{flag}");
    }
    println!(
        "  pad position  {:.4} mm (node {})   pad orientation {:.4} deg (node {})",
        d.pad_position.0 * 1e3,
        d.pad_position.1,
        d.pad_rotation.0.to_degrees(),
        d.pad_rotation.1
    );
    println!(
        "  force reference {:.4e} N (segment {})   node times {:.3e} s   cost {:.2e} relative",
        d.force.0, d.force.1, d.time, d.cost_rel
    );
    if d.within(&tol) {
        println!(
            "  same within tolerance (rad {}, m {}, N {}, deg {}, s {})",
            tol.rad, tol.m, tol.n, args.tol_deg, tol.s
        );
        Ok(())
    } else {
        Err(CliError::job(format!(
            "{} differs from {} beyond tolerance",
            args.b.display(),
            args.a.display()
        )))
    }
}
