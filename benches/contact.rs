//! Contact mechanics speed: the exact minimum normal force per query as the
//! executor calls it (warm-started from the previous answer along a slowly
//! varying load), cold, one sliding-power evaluation, the closed-form rules
//! and the two-pad requirement. The uniform disk's minimum is in closed form;
//! `uniform_by_quadrature` is the same query by the general Newton on
//! quadratures, for the ratio in the same run.
//!
//! Run: `cargo bench --bench contact`.

use std::cell::Cell;

use divan::black_box;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector2, Vector3};
use padgrip::contact::grasp::{self, GraspInput, GraspSettings, PadContact};
use padgrip::contact::minimum::{MinSettings, min_normal_force_by_quadrature};
use padgrip::contact::wrench::{QuadSettings, evaluate};
use padgrip::contact::{MinForce, PressureField, Wrench, min_normal_force, rules};

fn main() {
    divan::main();
}

const R: f64 = 0.025;
const MU: f64 = 0.8;

/// A control-rate load history: a box of 0.2 kg being pitched, so the
/// moment about the pad centre sweeps from opposed to same side while the
/// force stays ~1 N (steps ≈ 0.3 % of the load per query).
fn loads(n: usize) -> Vec<Wrench> {
    (0..n)
        .map(|k| {
            let a = k as f64 / n as f64 * std::f64::consts::TAU;
            Wrench::new(0.05 * a.sin(), 0.981, 0.981 * 0.6 * R * a.cos())
        })
        .collect()
}

fn fields() -> [(&'static str, PressureField); 4] {
    [
        ("uniform", PressureField::uniform(R).unwrap()),
        ("uniform_by_quadrature", PressureField::uniform(R).unwrap()),
        (
            "linear_0.15R",
            PressureField::linear(R, Vector2::new(0.15 * R, 0.02 * R)).unwrap(),
        ),
        (
            "clipped_0.5R",
            PressureField::clipped(R, Vector2::new(0.0, -0.5 * R)).unwrap(),
        ),
    ]
}

const FIELDS: [&str; 4] = [
    "uniform",
    "uniform_by_quadrature",
    "linear_0.15R",
    "clipped_0.5R",
];

/// The minimum for the named field (`uniform_by_quadrature`: the uniform
/// disk by the general method).
fn minimum(
    name: &str,
    field: &PressureField,
    w: &Wrench,
    warm: Option<padgrip::contact::Twist>,
) -> MinForce {
    if name == "uniform_by_quadrature" {
        min_normal_force_by_quadrature(field, w, MU, warm, &MinSettings::default()).unwrap()
    } else {
        min_normal_force(field, w, MU, warm).unwrap()
    }
}

#[divan::bench(args = FIELDS, sample_count = 1000)]
fn exact_warm(bencher: divan::Bencher, name: &str) {
    let field = fields().into_iter().find(|f| f.0 == name).unwrap().1;
    let ws = loads(2000);
    // Previous answers, as the executor would hold them.
    let prev: Vec<MinForce> = ws.iter().map(|w| minimum(name, &field, w, None)).collect();
    let k = Cell::new(1usize);
    bencher.bench_local(|| {
        let i = k.get();
        k.set(if i + 1 < ws.len() { i + 1 } else { 1 });
        minimum(name, &field, black_box(&ws[i]), Some(prev[i - 1].twist))
    });
}

#[divan::bench(args = FIELDS)]
fn exact_cold(bencher: divan::Bencher, name: &str) {
    let field = fields().into_iter().find(|f| f.0 == name).unwrap().1;
    let ws = loads(257);
    let k = Cell::new(0usize);
    bencher.bench_local(|| {
        let i = k.get();
        k.set((i + 1) % ws.len());
        minimum(name, &field, black_box(&ws[i]), None)
    });
}

#[divan::bench]
fn sliding_power_eval(bencher: divan::Bencher) {
    let field = PressureField::linear(R, Vector2::new(0.15 * R, 0.0)).unwrap();
    let q = QuadSettings::default();
    let xi = Vector3::new(0.01, 0.98, -8.0);
    bencher.bench_local(|| evaluate(&field, black_box(&xi), &q));
}

#[divan::bench]
fn rule_uniform_line() -> f64 {
    rules::uniform_line(black_box(0.98), black_box(0.004), MU, R)
}

#[divan::bench]
fn rule_cop_line() -> Option<f64> {
    rules::cop_line(black_box(0.98), black_box(0.004), MU, R, black_box(0.005))
}

#[divan::bench]
fn rule_ellipsoid() -> f64 {
    rules::ellipsoid(black_box(0.98), black_box(0.004), MU, R)
}

#[divan::bench]
fn rule_edge() -> f64 {
    rules::edge(black_box(0.98), black_box(0.0), MU, R, black_box(0.1))
}

#[divan::bench]
fn grasp_requirement_warm(bencher: divan::Bencher) {
    let pad = |y: f64, x: Vector3<f64>| {
        // Pad normal into the box: −y for the left pad (y > 0), +y right.
        let z = Vector3::new(0.0, -y.signum(), 0.0);
        let yv = Vector3::z();
        let rot = nalgebra::Rotation3::from_basis_unchecked(&[x, yv, z]);
        Isometry3::from_parts(
            Translation3::new(0.15, y, 0.0),
            UnitQuaternion::from_rotation_matrix(&rot),
        )
    };
    let input = GraspInput {
        mass: 0.2,
        com: Vector3::new(0.16, 0.0, 0.01),
        gravity: grasp::GRAVITY,
        pads: [
            PadContact {
                pose: pad(0.05, Vector3::x()),
                cop: Vector2::new(0.004, 0.001),
            },
            PadContact {
                pose: pad(-0.05, -Vector3::x()),
                cop: Vector2::new(-0.002, 0.003),
            },
        ],
    };
    let s = GraspSettings::default();
    let first = grasp::requirement(&input, &s).unwrap();
    let warm = [
        Some(first.pads[0].exact.twist),
        Some(first.pads[1].exact.twist),
    ];
    bencher.bench_local(|| grasp::requirement_warm(black_box(&input), &s, warm).unwrap());
}
