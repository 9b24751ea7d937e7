//! The shared load-cell model against closed forms.

use nalgebra::Vector2;
use padgrip::pad::PadGeometry;
use padgrip::sensing::model::{PadLoad, PadSensorModel, SensorParams};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn perfect() -> PadSensorModel {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    PadSensorModel::sample(&PadGeometry::default(), &SensorParams::perfect(), &mut rng).unwrap()
}

#[test]
fn centre_load_splits_equally_and_cell_load_goes_to_the_cell() {
    // Rigid statics, equilateral cells, Σ s_i = 0: barycentric weights are
    // w_i = 1/3 + (2/3) p·s_i / r². At p = 0 each cell carries F/3; at
    // p = s_0 cell 0 carries all of F.
    let m = perfect();
    let f = m.cell_forces(&PadLoad {
        normal_force: 3.0,
        cop: Vector2::zeros(),
    });
    for x in f {
        assert!((x - 1.0).abs() < 1e-12);
    }
    let s0 = m.nominal_positions[0];
    let f = m.cell_forces(&PadLoad {
        normal_force: 2.0,
        cop: s0,
    });
    assert!((f[0] - 2.0).abs() < 1e-12 && f[1].abs() < 1e-12 && f[2].abs() < 1e-12);
    // General point: w_i formula.
    let p = Vector2::new(0.004, -0.007);
    let f = m.cell_forces(&PadLoad {
        normal_force: 1.0,
        cop: p,
    });
    let r2 = 0.017f64 * 0.017;
    for (i, s) in m.nominal_positions.iter().enumerate() {
        let w = 1.0 / 3.0 + 2.0 / 3.0 * p.dot(s) / r2;
        assert!((f[i] - w).abs() < 1e-12, "cell {i}: {} vs {w}", f[i]);
    }
}

#[test]
fn perfect_counts_are_gain_times_force() {
    // Perfect sensor: S_i = 0 + 110 000 · f_i exactly (no offset, noise or
    // non-linearity); rounding to integer counts only.
    let m = perfect();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let load = PadLoad {
        normal_force: 4.9,
        cop: Vector2::new(0.002, 0.003),
    };
    let f = m.cell_forces(&load);
    let c = m.raw_counts(&load, &mut rng);
    for i in 0..3 {
        assert_eq!(c[i], (110_000.0 * f[i]).round() as i32);
    }
}

#[test]
fn bias_conserves_force_and_pulls_toward_the_nearest_cell() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let params = SensorParams {
        position_error_std: 0.0,
        ..SensorParams::default()
    };
    let m = PadSensorModel::sample(&PadGeometry::default(), &params, &mut rng).unwrap();
    let s = m.nominal_positions;
    // A load 30° off cell 0 on the 16 mm ring: nearest cell is 0.
    let a = 60f64.to_radians();
    let p = Vector2::new(0.016 * a.cos(), 0.016 * a.sin());
    let f = m.cell_forces(&PadLoad {
        normal_force: 5.0,
        cop: p,
    });
    let sum: f64 = f.iter().sum();
    assert!((sum - 5.0).abs() < 1e-12, "Σ f = {sum}");
    let apparent = (s[0] * f[0] + s[1] * f[1] + s[2] * f[2]) / sum;
    assert!(
        (apparent - s[0]).norm() < (p - s[0]).norm() - 0.003,
        "apparent {apparent:?}"
    );
    // No bias at the centre (symmetric cells, no mounting error).
    let f = m.cell_forces(&PadLoad {
        normal_force: 5.0,
        cop: Vector2::zeros(),
    });
    for x in f {
        assert!((x - 5.0 / 3.0).abs() < 1e-12);
    }
}

#[test]
fn cell_force_entry_point_matches_the_load_entry_point() {
    // Rigid forces on the nominal cells for (F, p) are F·w_i(p); feeding them
    // must give the same counts as feeding (F, p), same RNG stream.
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let m = PadSensorModel::sample(&PadGeometry::default(), &SensorParams::default(), &mut rng)
        .unwrap();
    let p = Vector2::new(-0.005, 0.009);
    let fz = 7.0;
    let r2 = 0.017f64 * 0.017;
    let rigid: [f64; 3] =
        std::array::from_fn(|i| fz * (1.0 / 3.0 + 2.0 / 3.0 * p.dot(&m.nominal_positions[i]) / r2));
    let a = m.raw_counts(
        &PadLoad {
            normal_force: fz,
            cop: p,
        },
        &mut ChaCha8Rng::seed_from_u64(9),
    );
    let b = m.raw_counts_from_cell_forces(&rigid, &mut ChaCha8Rng::seed_from_u64(9));
    assert_eq!(a, b);
}

#[test]
fn same_seed_same_sensor_and_noise() {
    let g = PadGeometry::default();
    let p = SensorParams::default();
    let load = PadLoad {
        normal_force: 2.0,
        cop: Vector2::new(0.001, 0.0),
    };
    let run = |seed| {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let m = PadSensorModel::sample(&g, &p, &mut rng).unwrap();
        (0..5)
            .map(|_| m.raw_counts(&load, &mut rng))
            .collect::<Vec<_>>()
    };
    assert_eq!(run(4), run(4));
    assert_ne!(run(4), run(5));
}

#[test]
fn counts_saturate_at_24_bits() {
    let m = perfect();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    // 1000 N per cell → 1.1e8 counts, far above 2^23 − 1.
    let c = m.raw_counts(
        &PadLoad {
            normal_force: 3000.0,
            cop: Vector2::zeros(),
        },
        &mut rng,
    );
    assert_eq!(c, [8_388_607; 3]);
}

#[test]
fn bad_parameters_name_the_field() {
    let p = SensorParams {
        bias_strength: 1.5,
        ..SensorParams::default()
    };
    let e = p.validate().unwrap_err().to_string();
    assert!(e.contains("bias_strength"), "{e}");
}
