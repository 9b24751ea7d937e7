//! Sensing benchmarks: wire decoding throughput, the full calibration fit
//! (load cells + CoP correction + 19 leave-one-hole-out refits, both pads),
//! and one calibrated reading. Run: `cargo bench --bench sensing`.

use divan::counter::ItemsCount;
use divan::{Bencher, black_box};
use padgrip::pad::PadGeometry;
use padgrip::sensing::Side;
use padgrip::sensing::calibrate::{FitSettings, fit};
use padgrip::sensing::session::{SessionSpec, generate};
use padgrip::sensing::wire::{Decoder, Frame, encode};

fn main() {
    divan::main();
}

const FRAMES: usize = 100_000;

#[divan::bench]
fn decode_frames(b: Bencher) {
    let bytes: Vec<u8> = (0..FRAMES)
        .flat_map(|k| {
            encode(&Frame {
                seq: k as u16,
                fresh: 0x3F,
                counts: [[k as i32, -(k as i32), 77], [1, 2, 3]],
            })
        })
        .collect();
    b.counter(ItemsCount::new(FRAMES)).bench(|| {
        let mut d = Decoder::new();
        let mut n = 0u64;
        // Feed in 4 KiB chunks like the serial reader does.
        for chunk in black_box(&bytes).chunks(4096) {
            d.feed(chunk, |f| {
                n += u64::from(f.counts[0][0] as u8);
            });
        }
        black_box(n)
    });
}

#[divan::bench(sample_count = 20)]
fn calibration_fit(b: Bencher) {
    let g = PadGeometry::default();
    let s = generate(&g, &SessionSpec::default(), 1).unwrap();
    let settings = FitSettings::default();
    b.bench(|| fit(black_box(&s.samples), &g, &settings).unwrap());
}

#[divan::bench]
fn calibrated_reading(b: Bencher) {
    let g = PadGeometry::default();
    let s = generate(&g, &SessionSpec::default(), 1).unwrap();
    let f = fit(&s.samples, &g, &FitSettings::default()).unwrap();
    let cal = f.pad(Side::Left).calibration.clone();
    let counts = s.samples[500].counts;
    b.bench(|| cal.reading(black_box(&counts)));
}
