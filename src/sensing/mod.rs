//! Pad sensing and calibration: raw HX711 counts → normal force and centre
//! of pressure (paper §2.4, §3), the calibration fit and its accuracy
//! report, filters, the serial wire format, and the synthetic load-cell
//! model the simulator shares.
//!
//! For the executor: [`wire::Decoder`] → [`filter::PadMedian`] →
//! [`PadCalibration::reading`] → [`PadReading`] → [`filter::Decimator`];
//! [`mcap_log::PadLog`] writes readings to a Foxglove-viewable MCAP.
//! For the simulator: [`model::PadSensorModel`].

pub mod calibrate;
pub mod correction;
pub mod filter;
pub mod loadcell;
pub mod mcap_log;
pub mod model;
pub mod pipeline;
pub mod plot;
pub mod reading;
pub mod recording;
pub mod session;
pub mod wire;

pub use calibrate::{CalibrateError, CalibrationFit, FitSettings, PadReport};
pub use correction::CopCorrection;
pub use filter::{Decimator, MedianFilter, PadMedian};
pub use loadcell::CellFit;
pub use model::{BiasKernel, PadLoad, PadSensorModel, SensorParams};
pub use reading::{Calibration, CalibrationFileError, PadCalibration, PadReading};
pub use wire::{Decoder, DecoderStats, Frame};

/// Which pad (shared with the robot model: `crate::pad::Side`).
pub use crate::pad::Side;

/// One raw sample of one pad's three load cells.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PadSample {
    /// Sample time on the target clock, µs since `begin` (integer, so that
    /// recorded and replayed streams compare exactly).
    pub t_us: u64,
    /// Raw counts of cells 0, 1, 2.
    pub counts: [i32; 3],
}
