//! The host-side sensing chain, for `padgrip sense` and the executor:
//! wire bytes → [`Decoder`] → per-pad [`PadMedian`] on the counts →
//! [`PadCalibration::reading`] → [`Decimator`] → [`Output`].

use super::filter::{Decimator, PadMedian};
use super::wire::{Decoder, DecoderStats};
use super::{Calibration, PadReading, Side};

/// Pipeline settings.
#[derive(Debug, Clone, PartialEq)]
pub struct PipelineSettings {
    /// Median window on each cell's counts, samples (default 3; 1 = off).
    pub median_window: usize,
    /// Keep every n-th filtered sample (default 1 = every frame, ~85 Hz).
    pub decimate: usize,
}

impl Default for PipelineSettings {
    fn default() -> Self {
        Self {
            median_window: 3,
            decimate: 1,
        }
    }
}

/// One output sample of both pads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Output {
    /// Sequence number of the frame it came from.
    pub seq: u16,
    /// Index of that frame among all decoded frames (0-based).
    pub frame_index: u64,
    /// Median-filtered counts, `[pad][cell]`.
    pub counts: [[f64; 3]; 2],
    /// Readings (`None` without a calibration), left then right.
    pub readings: Option<[PadReading; 2]>,
}

/// The chain.
#[derive(Debug, Clone)]
pub struct Pipeline {
    decoder: Decoder,
    medians: [PadMedian; 2],
    decimator: Decimator,
    calibration: Option<Calibration>,
    frames: u64,
}

impl Pipeline {
    pub fn new(calibration: Option<Calibration>, settings: &PipelineSettings) -> Self {
        Self {
            decoder: Decoder::new(),
            medians: [
                PadMedian::new(settings.median_window),
                PadMedian::new(settings.median_window),
            ],
            decimator: Decimator::new(settings.decimate),
            calibration,
            frames: 0,
        }
    }

    pub fn stats(&self) -> DecoderStats {
        self.decoder.stats()
    }

    /// Feed received bytes; `on_output` gets every (decimated) sample.
    pub fn feed(&mut self, bytes: &[u8], mut on_output: impl FnMut(&Output)) {
        let Self {
            decoder,
            medians,
            decimator,
            calibration,
            frames,
        } = self;
        decoder.feed(bytes, |f| {
            let counts = [
                medians[0].push(&f.counts[0].map(f64::from)),
                medians[1].push(&f.counts[1].map(f64::from)),
            ];
            let index = *frames;
            *frames += 1;
            let readings = calibration
                .as_ref()
                .map(|c| Side::BOTH.map(|s| c.pad(s).reading(&counts[s.index()])));
            if let Some(out) = decimator.push(Output {
                seq: f.seq,
                frame_index: index,
                counts,
                readings,
            }) {
                on_output(&out);
            }
        });
    }
}
