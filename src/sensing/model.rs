//! The synthetic load-cell model of one pad, shared by `padgrip synth
//! calibration` and the simulator: true load (normal force + centre of
//! pressure) → force carried by each load cell → raw HX711 counts.
//!
//! Physics, in order (every parameter is a field of [`SensorParams`], with
//! its default and where the default comes from documented there and in
//! `docs/calibration.md`):
//! 1. **Statics.** The contact plate rests on three load cells at their
//!    *actual* positions `s_i + e_i` (nominal positions from
//!    [`PadGeometry`] plus a mounting error `e_i`). A rigid plate on three
//!    point supports carries a load `F` at `p` with the unique forces
//!    `F β_i(p)` solving `Σ f_i = F`, `Σ f_i s_i = F p` (barycentric
//!    coordinates `β` of `p`).
//! 2. **Load-path bias** (linear elasticity). Each cell carries
//!    `f_i = F G_i(p)` with an influence function `G_i`, `Σ_i G_i = 1`
//!    (vertical equilibrium: the cells are the only vertical supports).
//!    On three *point* supports `G = β` whatever the plate's stiffness
//!    (statically determinate), so a bias needs cells clamped to the plate
//!    (moment-carrying joints the 1-D cells do not measure). Default,
//!    [`BiasKernel::Clamped`]: a clamp forces the plate's influence field to
//!    be flat at the cell, which removes the barycentric field's slope over a
//!    reach around each cell; superposing the three cells' terms gives
//!    `G_i = (1 − Σ_j ψ_j) β_i + ψ_i`, `ψ_j = λ exp(−|p − s_j|²/ℓ²)`, so
//!    the apparent CoP moves by exactly `Δ(p) = Σ_j ψ_j (s_j − p)`: a sum of
//!    independent pulls toward each cell, each a function of the distance
//!    to that cell only. λ = 1 is a fully clamped cell (and the largest
//!    strength for which the apparent CoP is still an invertible function of
//!    the true one). The alternative [`BiasKernel::Softmax`],
//!    `G_i = (1 − λ) β_i + λ softmax_i(−|p − s_i|²/ℓ²)`, couples the cells
//!    through the softmax normalisation. Applied only for compressive loads
//!    (`F > 0`); `docs/calibration.md` gives the argument for the default.
//! 3. **Transduction.** Cell `i` reads
//!    `S_i = O_i + g_i (f_i + q_i f_i²) + n`, `n ~ N(0, σ²)`, rounded and
//!    saturated to the HX711's signed 24-bit range.
//!
//! All randomness comes from the caller's RNG (use ChaCha with a seed).

use nalgebra::{Matrix3, Vector2, Vector3};
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::pad::PadGeometry;

/// Standard gravity, m/s² (converts calibration masses to newtons).
pub const GRAVITY: f64 = 9.80665;
/// Smallest HX711 output code (signed 24-bit).
pub const HX711_MIN: i32 = -(1 << 23);
/// Largest HX711 output code (signed 24-bit).
pub const HX711_MAX: i32 = (1 << 23) - 1;

/// Why a model could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// The statics of the model (and the CoP of eq. 3 with its three terms)
    /// need exactly three load cells.
    #[error("pad.load_cells.count must be 3 for the load-cell model, got {0}")]
    CellCount(usize),
    /// A parameter is out of its physical range.
    #[error("sensor parameter {field}: {reason}")]
    Param { field: &'static str, reason: String },
}

/// Parameters of the sensor model; the defaults describe the paper's pad
/// (BF-02088 class miniature load cells, SparkFun HX711 at gain 128, 80 SPS).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorParams {
    /// Nominal sensitivity, counts/N (default 110 000: 1.0 mV/V rated output
    /// at 2 kg = 19.6 N, 4.3 V excitation, HX711 gain 128 → 2.0 nV/count).
    pub counts_per_newton: f64,
    /// Relative standard deviation of each cell's sensitivity around the
    /// nominal (default 0.05: rated-output tolerance of cheap cells).
    pub gain_error_std: f64,
    /// Standard deviation of each cell's unloaded reading, counts
    /// (default 20 000: bridge imbalance + HX711 offset + plate dead weight).
    pub offset_std_counts: f64,
    /// Non-linearity as a fraction of the rated force: maximum deviation of
    /// the quadratic response from its chord over 0..rated (default 0.0005,
    /// a typical 0.05 % FS datasheet figure). Sign drawn per cell.
    pub nonlinearity_fs: f64,
    /// Rated force of one cell, N (default 19.6 = 2 kg).
    pub rated_force: f64,
    /// HX711 output noise, counts rms per sample (default 45: 90 nV rms at
    /// 80 SPS, datasheet, at 2.0 nV/count).
    pub noise_std_counts: f64,
    /// Standard deviation of each cell's mounting position error per axis, m
    /// (default 0.0003: 3-D printed support tolerance).
    pub position_error_std: f64,
    /// Shape of the load-path bias (default [`BiasKernel::Clamped`]).
    #[serde(default)]
    pub bias_kernel: BiasKernel,
    /// Load-path bias strength λ in [0, 1] (default 1.0). Clamped kernel:
    /// the fraction of the barycentric slope a cell's clamp removes at the
    /// cell; 1 = fully clamped, the physical limit (above it the apparent
    /// CoP map folds over near the cell and could not be corrected).
    /// Softmax kernel: the fraction of the load routed through the softmax
    /// (0.9 in [`SensorParams::softmax_bias`]).
    pub bias_strength: f64,
    /// Reach ℓ of the bias kernel `exp(−d²/ℓ²)`, m (default 0.0185). With
    /// λ = 1 fixed by the clamps this is the one parameter sized to a paper
    /// figure: it makes the uncorrected CoP MAE over the 19 holes ×
    /// {0.2, 0.5, 1.0} kg about the paper's 5 mm (docs/calibration.md).
    pub bias_length: f64,
}

/// Shape of the load-path bias (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BiasKernel {
    /// Superposition of per-cell clamp terms:
    /// `G_i = (1 − Σ_j ψ_j) β_i + ψ_i`, `ψ_j = λ exp(−d_j²/ℓ²)`; the CoP
    /// moves by `Σ_j ψ_j (s_j − p)`.
    #[default]
    Clamped,
    /// `G_i = (1 − λ) β_i + λ softmax_i(−d_i²/ℓ²)` (the earlier model).
    Softmax,
}

impl BiasKernel {
    /// Name used on the command line ("clamped", "softmax").
    pub fn name(self) -> &'static str {
        match self {
            BiasKernel::Clamped => "clamped",
            BiasKernel::Softmax => "softmax",
        }
    }

    pub fn from_name(s: &str) -> Option<Self> {
        match s {
            "clamped" => Some(BiasKernel::Clamped),
            "softmax" => Some(BiasKernel::Softmax),
            _ => None,
        }
    }
}

impl Default for SensorParams {
    fn default() -> Self {
        Self {
            counts_per_newton: 110_000.0,
            gain_error_std: 0.05,
            offset_std_counts: 20_000.0,
            nonlinearity_fs: 0.0005,
            rated_force: 19.6,
            noise_std_counts: 45.0,
            position_error_std: 0.0003,
            bias_kernel: BiasKernel::Clamped,
            bias_strength: 1.0,
            bias_length: 0.0185,
        }
    }
}

impl SensorParams {
    /// A perfect sensor: nominal gains, no offset spread, linear, noiseless,
    /// no mounting error, no bias.
    pub fn perfect() -> Self {
        Self {
            gain_error_std: 0.0,
            offset_std_counts: 0.0,
            nonlinearity_fs: 0.0,
            noise_std_counts: 0.0,
            position_error_std: 0.0,
            bias_strength: 0.0,
            ..Self::default()
        }
    }

    /// The defaults with the earlier softmax bias (λ = 0.9, ℓ = 12 mm, sized
    /// to the same ≈ 5 mm raw CoP MAE).
    pub fn softmax_bias() -> Self {
        Self {
            bias_kernel: BiasKernel::Softmax,
            bias_strength: 0.9,
            bias_length: 0.012,
            ..Self::default()
        }
    }

    /// Check every field; the error names it.
    pub fn validate(&self) -> Result<(), ModelError> {
        let bad = |field: &'static str, reason: &str| {
            Err(ModelError::Param {
                field,
                reason: reason.to_string(),
            })
        };
        let nonneg = |v: f64| v.is_finite() && v >= 0.0;
        if !(self.counts_per_newton.is_finite() && self.counts_per_newton > 0.0) {
            return bad("counts_per_newton", "must be > 0");
        }
        if !(nonneg(self.gain_error_std) && self.gain_error_std < 0.5) {
            return bad("gain_error_std", "must be in [0, 0.5)");
        }
        if !nonneg(self.offset_std_counts) {
            return bad("offset_std_counts", "must be >= 0");
        }
        if !(nonneg(self.nonlinearity_fs) && self.nonlinearity_fs < 0.1) {
            return bad("nonlinearity_fs", "must be in [0, 0.1)");
        }
        if !(self.rated_force.is_finite() && self.rated_force > 0.0) {
            return bad("rated_force", "must be > 0 N");
        }
        if !nonneg(self.noise_std_counts) {
            return bad("noise_std_counts", "must be >= 0");
        }
        if !nonneg(self.position_error_std) {
            return bad("position_error_std", "must be >= 0 m");
        }
        if !(nonneg(self.bias_strength) && self.bias_strength <= 1.0) {
            return bad("bias_strength", "must be in [0, 1]");
        }
        if !(self.bias_length.is_finite() && self.bias_length > 0.0) {
            return bad("bias_length", "must be > 0 m");
        }
        Ok(())
    }
}

/// One load cell as built (its errors drawn once per pad).
#[derive(Debug, Clone, PartialEq)]
pub struct CellModel {
    /// Sensitivity, counts/N.
    pub counts_per_newton: f64,
    /// Unloaded reading, counts.
    pub offset_counts: f64,
    /// Quadratic coefficient q, 1/N: the cell transduces f + q·f².
    pub quadratic_per_newton: f64,
    /// Actual position in the pad frame, m.
    pub position: Vector2<f64>,
}

/// The true load on a pad: resultant normal force (N, compression positive)
/// and its point of application (the CoP of the contact pressure field), m,
/// pad frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PadLoad {
    pub normal_force: f64,
    pub cop: Vector2<f64>,
}

/// One pad's sensor: three cells as built plus the bias and noise.
#[derive(Debug, Clone, PartialEq)]
pub struct PadSensorModel {
    pub cells: [CellModel; 3],
    /// Nominal cell positions (from the geometry), m: what the host's
    /// CoP formula assumes.
    pub nominal_positions: [Vector2<f64>; 3],
    pub bias_kernel: BiasKernel,
    pub bias_strength: f64,
    pub bias_length: f64,
    pub noise_std_counts: f64,
    /// Inverse of the statics matrix [1 1 1; s_x; s_y] at actual positions.
    statics_inv: Matrix3<f64>,
    /// Same at nominal positions (for `raw_counts_from_cell_forces`).
    nominal_statics: Matrix3<f64>,
}

fn statics_matrix(pos: &[Vector2<f64>; 3]) -> Matrix3<f64> {
    Matrix3::new(
        1.0, 1.0, 1.0, pos[0].x, pos[1].x, pos[2].x, pos[0].y, pos[1].y, pos[2].y,
    )
}

/// Standard normal deviate by Box–Muller (no extra dependency).
pub fn standard_normal(rng: &mut impl Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>(); // (0, 1]
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// The three nominal cell positions of a geometry (must have 3 cells).
pub fn three_cells(geometry: &PadGeometry) -> Result<[Vector2<f64>; 3], ModelError> {
    let c = geometry.cell_positions();
    if c.len() != 3 {
        return Err(ModelError::CellCount(c.len()));
    }
    Ok([c[0], c[1], c[2]])
}

impl PadSensorModel {
    /// Build one pad's sensor, drawing its manufacturing errors from `rng`.
    pub fn sample(
        geometry: &PadGeometry,
        params: &SensorParams,
        rng: &mut impl Rng,
    ) -> Result<Self, ModelError> {
        params.validate()?;
        let nominal = three_cells(geometry)?;
        // Quadratic q with max deviation from the chord over [0, F_r] equal
        // to nl·F_r: deviation of q f² from chord q F_r f peaks at f = F_r/2
        // with value q F_r²/4, so |q| = 4 nl / F_r.
        let q_mag = 4.0 * params.nonlinearity_fs / params.rated_force;
        let cells = nominal.map(|s| {
            let gain =
                params.counts_per_newton * (1.0 + params.gain_error_std * standard_normal(rng));
            let offset = params.offset_std_counts * standard_normal(rng);
            let sign = if rng.random::<bool>() { 1.0 } else { -1.0 };
            let e = Vector2::new(standard_normal(rng), standard_normal(rng))
                * params.position_error_std;
            CellModel {
                counts_per_newton: gain,
                offset_counts: offset,
                quadratic_per_newton: sign * q_mag,
                position: s + e,
            }
        });
        Self::from_cells(cells, nominal, params)
    }

    /// A sensor with exactly the given cells.
    pub fn from_cells(
        cells: [CellModel; 3],
        nominal_positions: [Vector2<f64>; 3],
        params: &SensorParams,
    ) -> Result<Self, ModelError> {
        params.validate()?;
        let actual = [cells[0].position, cells[1].position, cells[2].position];
        let statics_inv = statics_matrix(&actual)
            .try_inverse()
            .ok_or(ModelError::Param {
                field: "position",
                reason: "load cells are collinear".into(),
            })?;
        Ok(Self {
            cells,
            nominal_positions,
            bias_kernel: params.bias_kernel,
            bias_strength: params.bias_strength,
            bias_length: params.bias_length,
            noise_std_counts: params.noise_std_counts,
            statics_inv,
            nominal_statics: statics_matrix(&nominal_positions),
        })
    }

    /// Rigid-plate (barycentric) shares `β_i(p)` on the actual cell
    /// positions: `Σ β_i = 1`, `Σ β_i s_i = p`.
    pub fn barycentric(&self, p: &Vector2<f64>) -> [f64; 3] {
        let b = self.statics_inv * Vector3::new(1.0, p.x, p.y);
        [b[0], b[1], b[2]]
    }

    /// Influence function `G_i(p)`: the share of a unit compressive point
    /// load at `p` that cell `i` carries (step 1 and 2). `Σ_i G_i = 1`.
    pub fn influence(&self, p: &Vector2<f64>) -> [f64; 3] {
        let beta = self.barycentric(p);
        let lam = self.bias_strength;
        if lam == 0.0 {
            return beta;
        }
        let l2 = self.bias_length * self.bias_length;
        let d2 = self
            .cells
            .each_ref()
            .map(|c| (c.position - p).norm_squared());
        match self.bias_kernel {
            BiasKernel::Clamped => {
                let psi = d2.map(|d| lam * (-d / l2).exp());
                let rigid = 1.0 - psi.iter().sum::<f64>();
                std::array::from_fn(|i| rigid * beta[i] + psi[i])
            }
            BiasKernel::Softmax => {
                let dmin = d2.iter().copied().fold(f64::INFINITY, f64::min);
                let w = d2.map(|d| (-(d - dmin) / l2).exp());
                let sw: f64 = w.iter().sum();
                std::array::from_fn(|i| (1.0 - lam) * beta[i] + lam * w[i] / sw)
            }
        }
    }

    /// Forces the three cells carry under `load`, N (step 1 and 2):
    /// `F G_i(p)` for `F > 0`, rigid statics otherwise.
    pub fn cell_forces(&self, load: &PadLoad) -> [f64; 3] {
        let f = load.normal_force;
        if f.is_nan() || f <= 0.0 || self.bias_strength == 0.0 {
            return self.barycentric(&load.cop).map(|b| f * b);
        }
        self.influence(&load.cop).map(|g| f * g)
    }

    /// Forces the cells carry under a distributed load given as point loads
    /// `(position m, normal force N)` (e.g. the quadrature points of a
    /// contact pressure field): by linear elasticity the superposition
    /// `Σ_q cell_forces(F_q at p_q)`. For a bias that is not affine in `p`
    /// this differs from loading the resultant at the CoP.
    pub fn cell_forces_distributed(&self, loads: &[(Vector2<f64>, f64)]) -> [f64; 3] {
        let mut out = [0.0; 3];
        for (p, f) in loads {
            let c = self.cell_forces(&PadLoad {
                normal_force: *f,
                cop: *p,
            });
            for i in 0..3 {
                out[i] += c[i];
            }
        }
        out
    }

    /// Raw counts for the forces the cells carry (transduction, noise,
    /// rounding, saturation), e.g. from [`Self::cell_forces_distributed`].
    pub fn raw_counts_from_carried(&self, carried: &[f64; 3], rng: &mut impl Rng) -> [i32; 3] {
        self.quantize(self.ideal_counts(carried), rng)
    }

    /// Noise-free, unrounded counts for the forces the cells carry (step 3
    /// without noise).
    pub fn ideal_counts(&self, carried: &[f64; 3]) -> [f64; 3] {
        std::array::from_fn(|i| {
            let c = &self.cells[i];
            let f = carried[i];
            c.offset_counts + c.counts_per_newton * (f + c.quadratic_per_newton * f * f)
        })
    }

    /// Raw HX711 counts under the true `load` (statics, bias, transduction,
    /// noise, rounding, 24-bit saturation).
    pub fn raw_counts(&self, load: &PadLoad, rng: &mut impl Rng) -> [i32; 3] {
        self.quantize(self.ideal_counts(&self.cell_forces(load)), rng)
    }

    /// Add HX711 noise to ideal counts, round and saturate.
    fn quantize(&self, ideal: [f64; 3], rng: &mut impl Rng) -> [i32; 3] {
        ideal.map(|s| {
            let n = if self.noise_std_counts > 0.0 {
                self.noise_std_counts * standard_normal(rng)
            } else {
                0.0
            };
            (s + n)
                .round()
                .clamp(f64::from(HX711_MIN), f64::from(HX711_MAX)) as i32
        })
    }

    /// For the simulator: `rigid_forces` are the forces a rigid plate on the
    /// *nominal* cell positions would put on each cell (what integrating a
    /// pressure field against the statics gives). They are turned back into
    /// the resultant load (F = Σ f_i, CoP = Σ f_i s_i / F) and passed to
    /// [`Self::raw_counts`]. For F ≤ 0 the CoP is irrelevant (no bias).
    pub fn raw_counts_from_cell_forces(
        &self,
        rigid_forces: &[f64; 3],
        rng: &mut impl Rng,
    ) -> [i32; 3] {
        let v = self.nominal_statics * Vector3::from(*rigid_forces);
        let f = v[0];
        if f > 1e-12 {
            let cop = Vector2::new(v[1] / f, v[2] / f);
            self.raw_counts(
                &PadLoad {
                    normal_force: f,
                    cop,
                },
                rng,
            )
        } else {
            self.quantize(self.ideal_counts(rigid_forces), rng)
        }
    }
}
