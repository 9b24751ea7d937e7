//! Synthetic calibration session (paper §3.2): both pads, unloaded rows,
//! then every weight on every hole, all through [`PadSensorModel`].

use nalgebra::Vector2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::Side;
use super::model::{GRAVITY, ModelError, PadLoad, PadSensorModel, SensorParams};
use super::recording::Sample;
use crate::pad::PadGeometry;

/// What to record.
#[derive(Debug, Clone, PartialEq)]
pub struct SessionSpec {
    /// Calibration masses, kg (default the paper's 0.2, 0.5, 1.0).
    pub weights_kg: Vec<f64>,
    /// Samples per (weight, hole) placement (default 40 ≈ 0.5 s at 80 SPS).
    pub samples_per_placement: usize,
    /// Unloaded samples per pad before the placements (default 200).
    pub unloaded_samples: usize,
    /// Sensor model parameters (both pads draw their own errors).
    pub params: SensorParams,
}

impl Default for SessionSpec {
    fn default() -> Self {
        Self {
            weights_kg: vec![0.2, 0.5, 1.0],
            samples_per_placement: 40,
            unloaded_samples: 200,
            params: SensorParams::default(),
        }
    }
}

/// A generated session: the samples and the two sensors that produced them.
#[derive(Debug, Clone)]
pub struct Session {
    pub samples: Vec<Sample>,
    pub sensors: [PadSensorModel; 2],
}

/// The two pads' sensors for a seed: pad k's errors are the first draws of
/// ChaCha8 stream k + 1 (left 1, right 2). `padgrip synth wire` uses the
/// same sensors, so a calibration from the session fits its byte stream.
pub fn sensors(
    geometry: &PadGeometry,
    params: &SensorParams,
    seed: u64,
) -> Result<[PadSensorModel; 2], ModelError> {
    let make = |k: u64| {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(k + 1);
        PadSensorModel::sample(geometry, params, &mut rng).map(|m| (m, rng))
    };
    Ok([make(0)?.0, make(1)?.0])
}

/// Generate a session. Deterministic for a seed (ChaCha8). The first draws
/// of each pad's stream build its sensor; the rest are sample noise.
pub fn generate(
    geometry: &PadGeometry,
    spec: &SessionSpec,
    seed: u64,
) -> Result<Session, ModelError> {
    let mut samples = Vec::new();
    let mut sensors = Vec::with_capacity(2);
    let holes = geometry.hole_positions();
    for (k, side) in Side::BOTH.into_iter().enumerate() {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(k as u64 + 1);
        let sensor = PadSensorModel::sample(geometry, &spec.params, &mut rng)?;
        let mut push = |weight_kg: f64, hole: Vector2<f64>, counts: [i32; 3]| {
            let line = samples.len() + 2;
            samples.push(Sample {
                line,
                pad: side,
                weight_kg,
                hole: [hole.x, hole.y],
                counts: counts.map(f64::from),
            });
        };
        let none = PadLoad {
            normal_force: 0.0,
            cop: Vector2::zeros(),
        };
        for _ in 0..spec.unloaded_samples {
            push(0.0, Vector2::zeros(), sensor.raw_counts(&none, &mut rng));
        }
        for &w in &spec.weights_kg {
            for h in &holes {
                let load = PadLoad {
                    normal_force: w * GRAVITY,
                    cop: *h,
                };
                for _ in 0..spec.samples_per_placement {
                    push(w, *h, sensor.raw_counts(&load, &mut rng));
                }
            }
        }
        sensors.push(sensor);
    }
    let right = sensors.pop().expect("two sensors");
    let left = sensors.pop().expect("two sensors");
    Ok(Session {
        samples,
        sensors: [left, right],
    })
}
