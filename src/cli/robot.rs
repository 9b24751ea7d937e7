//! `padgrip robot CONFIG [--q NAME=RAD,...] [--json]`: chains, DOF, limits,
//! both pad poses and the closest collision pair at a configuration.

use std::path::PathBuf;

use nalgebra::{Isometry3, Vector3};
use serde_json::json;

use super::CliError;
use crate::robot::{PairDistance, Robot, Side};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Robot configuration YAML (e.g. robots/nao.yaml).
    pub config: PathBuf,
    /// Joint angles, rad, as NAME=RAD pairs separated by commas; joints not
    /// named keep the configuration's home posture.
    #[arg(long, value_name = "NAME=RAD,...")]
    pub q: Option<String>,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Parse `NAME=RAD,...` onto `q` (starting from the home posture).
pub fn parse_assignments(robot: &Robot, spec: &str, q: &mut [f64]) -> Result<(), CliError> {
    for item in spec.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let (name, value) = item
            .split_once('=')
            .ok_or_else(|| CliError::input(format!("--q: `{item}` is not NAME=RAD")))?;
        let i = robot.q_index(name.trim()).ok_or_else(|| {
            CliError::input(format!(
                "--q: unknown joint `{}` (joints: {})",
                name.trim(),
                robot.joint_names().join(", ")
            ))
        })?;
        let v: f64 = value
            .trim()
            .parse()
            .map_err(|_| CliError::input(format!("--q: `{value}` for {name} is not a number")))?;
        if !v.is_finite() {
            return Err(CliError::input(format!("--q: {name} must be finite")));
        }
        q[i] = v;
    }
    Ok(())
}

pub fn run(args: Args) -> Result<(), CliError> {
    let robot = Robot::load(&args.config).map_err(CliError::input)?;
    for note in &robot.notes {
        eprintln!("note: {note}");
    }
    let mut q = robot.home.clone();
    if let Some(spec) = &args.q {
        parse_assignments(&robot, spec, &mut q)?;
    }
    let mut ws = robot.workspace();
    robot.fk(&q, &mut ws).map_err(CliError::input)?;
    let closest = robot.closest_pair(&ws);
    let within = robot.within_limits(&q, 0.0);

    let pads: Vec<_> = Side::BOTH
        .iter()
        .map(|&s| {
            let p = robot.pad_pose(&ws, s);
            let n = p.rotation * nalgebra::Vector3::z();
            (s, p, n)
        })
        .collect();
    let posture = Posture {
        robot: &robot,
        q: &q,
        pads: &pads,
        closest,
    };
    if args.json {
        let out = posture.json(within);
        println!("{}", serde_json::to_string_pretty(&out).expect("json"));
        return Ok(());
    }
    posture.print(&args);
    Ok(())
}

/// What `robot` reports at one configuration.
struct Posture<'a> {
    robot: &'a Robot,
    q: &'a [f64],
    /// Each pad's side, pose and normal (base frame).
    pads: &'a [(Side, Isometry3<f64>, Vector3<f64>)],
    closest: Option<PairDistance>,
}

impl Posture<'_> {
    /// The `--json` report.
    fn json(&self, within: bool) -> serde_json::Value {
        let (robot, q, pads) = (self.robot, self.q, self.pads);
        let names = robot.joint_names();
        let joints: Vec<_> = (0..robot.dof())
            .map(|i| {
                json!({"name": names[i], "q": q[i], "lower": robot.lower[i], "upper": robot.upper[i], "velocity": robot.velocity[i]})
            })
            .collect();
        let pad_json: Vec<_> = pads
            .iter()
            .map(|(s, p, n)| {
                let t = p.translation.vector;
                let r = p.rotation;
                json!({"side": s.name(), "link": robot.link_name(robot.arm(*s).pad_link),
                    "position": [t.x, t.y, t.z],
                    "quaternion": {"x": r.i, "y": r.j, "z": r.k, "w": r.w},
                    "normal": [n.x, n.y, n.z]})
            })
            .collect();
        let chains: Vec<_> = robot
            .arms
            .iter()
            .map(|a| json!({"side": a.side.name(), "joints": a.joints, "pad_link": robot.link_name(a.pad_link)}))
            .collect();
        json!({
            "robot": robot.tree.name,
            "dof": robot.dof(),
            "chains": chains,
            "joints": joints,
            "within_limits": within,
            "pads": pad_json,
            "pad_distance": (pads[0].1.translation.vector - pads[1].1.translation.vector).norm(),
            "closest_pair": self.closest.as_ref().map(|d| json!({
                "a": robot.link_name(d.link_a), "b": robot.link_name(d.link_b), "distance": d.distance,
                "point_a": [d.point_a.x, d.point_a.y, d.point_a.z],
                "point_b": [d.point_b.x, d.point_b.y, d.point_b.z]})),
            "checked_pairs": robot.collision.pairs().len(),
        })
    }

    /// The text report.
    fn print(&self, args: &Args) {
        let (robot, q) = (self.robot, self.q);
        let names = robot.joint_names();
        println!(
            "robot {} ({}): {} DOF, base {}",
            robot.tree.name,
            args.config.display(),
            robot.dof(),
            robot.config.base_link
        );
        for a in &robot.arms {
            println!(
                "  {:<5} chain: {} -> pad {}",
                a.side.name(),
                a.joints.join(" -> "),
                robot.link_name(a.pad_link)
            );
        }
        println!(
            "  {:<16} {:>9} {:>9} {:>9} {:>10}",
            "joint", "q [rad]", "lower", "upper", "vmax[rad/s]"
        );
        for i in 0..robot.dof() {
            let flag = if q[i] < robot.lower[i] || q[i] > robot.upper[i] {
                "  OUT OF LIMITS"
            } else {
                ""
            };
            println!(
                "  {:<16} {:>9.4} {:>9.4} {:>9.4} {:>10.3}{flag}",
                names[i], q[i], robot.lower[i], robot.upper[i], robot.velocity[i]
            );
        }
        self.print_pads();
    }

    /// The text report's pad poses, their distance and the closest pair.
    fn print_pads(&self) {
        let (robot, pads) = (self.robot, self.pads);
        for (s, p, n) in pads {
            let t = p.translation.vector;
            let (r, pi, y) = p.rotation.euler_angles();
            println!(
                "  {:<5} pad: position [{:+.4}, {:+.4}, {:+.4}] m  normal [{:+.3}, {:+.3}, {:+.3}]  rpy_deg [{:+.1}, {:+.1}, {:+.1}]",
                s.name(),
                t.x,
                t.y,
                t.z,
                n.x,
                n.y,
                n.z,
                r.to_degrees(),
                pi.to_degrees(),
                y.to_degrees()
            );
        }
        println!(
            "  pad distance {:.4} m",
            (pads[0].1.translation.vector - pads[1].1.translation.vector).norm()
        );
        match &self.closest {
            Some(d) => println!(
                "  closest pair ({} checked): {} - {}  {:+.4} m{}",
                robot.collision.pairs().len(),
                robot.link_name(d.link_a),
                robot.link_name(d.link_b),
                d.distance,
                if d.distance < 0.0 { "  COLLIDING" } else { "" }
            ),
            None => println!("  no collision pairs checked"),
        }
    }
}
