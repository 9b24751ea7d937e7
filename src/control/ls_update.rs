//! Limit-surface force update per control node (paper §6, eq. "LS update"):
//! `Δs[k−1] = K_s (f_n[k−1] − f_req[k])`.
//!
//! `f_n[k−1]` is the mean measured normal force of the two pads at the
//! previous node; `f_req[k]` the squeeze force the box's gravity wrench at
//! node k needs. By default `f_req` is the contact module's **exact**
//! minimum for the measured CoPs ([`crate::contact::grasp::requirement`],
//! warm-started between nodes); the paper's rules are options:
//! [`Method::UniformLine`] (`f_g/μ + 3τ_g/(2μR)`, the paper's LS equation)
//! and [`Method::CopLine`] (its CoP-shifted control line).
//!
//! Sign: Δs > 0 opens. More force needed (`f_req > f_n`) gives Δs < 0, a
//! squeeze. The step is clamped to `±max_step`.

use crate::contact::Twist;
use crate::contact::grasp::{GraspInput, GraspRequirement, GraspSettings, requirement_warm};
use crate::contact::rules::Method;

use super::{Error, clamp_abs, measured, positive};

/// LS-update settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Gain K_s, m per N per control node (default 2e-4).
    pub gain: f64,
    /// Largest |Δs| per node, m (default 1e-3).
    pub max_step: f64,
    /// How f_req is computed (default [`Method::Exact`]; the paper's rule is
    /// [`Method::UniformLine`], its CoP variant [`Method::CopLine`]).
    pub method: Method,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            gain: 2e-4,
            max_step: 1e-3,
            method: Method::Exact,
        }
    }
}

impl Settings {
    /// Check the settings; the error names the field.
    pub fn validate(&self) -> Result<(), Error> {
        positive("ls_update.gain", self.gain)?;
        positive("ls_update.max_step", self.max_step)?;
        Ok(())
    }
}

/// The squeeze force required at a node.
#[derive(Debug, Clone, PartialEq)]
pub struct Required {
    /// f_req by the chosen method, N.
    pub force: f64,
    /// The full requirement (every method, per-pad wrenches).
    pub requirement: GraspRequirement,
}

/// Keeps the exact minimum's warm start between control nodes.
#[derive(Debug, Clone, Default)]
pub struct LsUpdate {
    settings: Settings,
    warm: [Option<Twist>; 2],
}

impl LsUpdate {
    /// A fresh update (cold start).
    pub fn new(settings: Settings) -> Result<Self, Error> {
        settings.validate()?;
        Ok(Self {
            settings,
            warm: [None, None],
        })
    }

    /// The settings.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// f_req for the grasp at node k (pad poses and measured CoPs in
    /// `input`), by the configured method.
    pub fn required(
        &mut self,
        input: &GraspInput,
        grasp: &GraspSettings,
    ) -> Result<Required, Error> {
        let req = requirement_warm(input, grasp, self.warm)?;
        self.warm = [Some(req.pads[0].exact.twist), Some(req.pads[1].exact.twist)];
        let force = match req.squeeze.get(self.settings.method) {
            Some(f) => f,
            None => {
                // cop-line undefined (|P| ≥ 2R/3): name the pad(s).
                let pad = (0..2)
                    .filter(|&i| req.pads[i].normal_force.cop_line.is_none())
                    .map(|i| i.to_string())
                    .collect::<Vec<_>>()
                    .join(",");
                return Err(Error::MethodUndefined {
                    method: self.settings.method.name().into(),
                    pad,
                });
            }
        };
        Ok(Required {
            force,
            requirement: req,
        })
    }

    /// `Δs = clamp(K_s (f_n − f_req))` for the mean measured force `f_n`.
    pub fn step(&self, f_n: f64, f_req: f64) -> Result<f64, Error> {
        measured("f_n", f_n)?;
        measured("f_req", f_req)?;
        Ok(clamp_abs(
            self.settings.gain * (f_n - f_req),
            self.settings.max_step,
        ))
    }
}
