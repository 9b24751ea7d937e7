//! Denoising and rate reduction: a running median (the paper's median
//! filters) and a decimator (the paper delivers 85 Hz).

/// Running median over the last `window` values (fewer at start-up).
/// Fixed memory: the window is allocated once.
#[derive(Debug, Clone)]
pub struct MedianFilter {
    ring: Vec<f64>,
    sorted: Vec<f64>,
    next: usize,
    filled: usize,
}

impl MedianFilter {
    /// `window` ≥ 1 (1 = pass-through). Odd windows give a true median;
    /// even ones the mean of the two middle values.
    pub fn new(window: usize) -> Self {
        let w = window.max(1);
        Self {
            ring: vec![0.0; w],
            sorted: Vec::with_capacity(w),
            next: 0,
            filled: 0,
        }
    }

    pub fn window(&self) -> usize {
        self.ring.len()
    }

    /// Push a value, get the median of the window. Non-finite inputs are
    /// replaced by the previous median (a dropped sample, not a spike).
    pub fn push(&mut self, x: f64) -> f64 {
        let x = if x.is_finite() {
            x
        } else if self.filled > 0 {
            self.median()
        } else {
            0.0
        };
        let w = self.ring.len();
        if self.filled == w {
            let old = self.ring[self.next];
            let pos = self.sorted.partition_point(|v| *v < old);
            self.sorted.remove(pos);
        } else {
            self.filled += 1;
        }
        self.ring[self.next] = x;
        self.next = (self.next + 1) % w;
        let pos = self.sorted.partition_point(|v| *v < x);
        self.sorted.insert(pos, x);
        self.median()
    }

    fn median(&self) -> f64 {
        let n = self.sorted.len();
        if n % 2 == 1 {
            self.sorted[n / 2]
        } else {
            0.5 * (self.sorted[n / 2 - 1] + self.sorted[n / 2])
        }
    }
}

/// Median-filters the three cell counts of one pad.
#[derive(Debug, Clone)]
pub struct PadMedian {
    cells: [MedianFilter; 3],
}

impl PadMedian {
    pub fn new(window: usize) -> Self {
        Self {
            cells: std::array::from_fn(|_| MedianFilter::new(window)),
        }
    }

    pub fn push(&mut self, counts: &[f64; 3]) -> [f64; 3] {
        std::array::from_fn(|i| self.cells[i].push(counts[i]))
    }
}

/// Passes every `factor`-th item (the 1st, (1+factor)-th, ...).
#[derive(Debug, Clone)]
pub struct Decimator {
    factor: usize,
    count: usize,
}

impl Decimator {
    /// `factor` ≥ 1 (1 = pass-through).
    pub fn new(factor: usize) -> Self {
        Self {
            factor: factor.max(1),
            count: 0,
        }
    }

    pub fn push<T>(&mut self, item: T) -> Option<T> {
        let out = (self.count == 0).then_some(item);
        self.count = (self.count + 1) % self.factor;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_removes_a_spike_and_tracks_a_step() {
        let mut m = MedianFilter::new(3);
        let out: Vec<f64> = [1.0, 1.0, 100.0, 1.0, 5.0, 5.0, 5.0]
            .iter()
            .map(|&x| m.push(x))
            .collect();
        // Windows: [1] [1,1] [1,1,100] [1,100,1] [100,1,5] [1,5,5] [5,5,5].
        assert_eq!(out, vec![1.0, 1.0, 1.0, 1.0, 5.0, 5.0, 5.0]);
    }

    #[test]
    fn median_matches_sorting_on_random_data() {
        let mut m = MedianFilter::new(5);
        let xs: Vec<f64> = (0..50).map(|k| ((k * 37 % 23) as f64) - 11.0).collect();
        for (k, &x) in xs.iter().enumerate() {
            let got = m.push(x);
            let lo = k.saturating_sub(4);
            let mut w = xs[lo..=k].to_vec();
            w.sort_by(f64::total_cmp);
            let n = w.len();
            let want = if n % 2 == 1 {
                w[n / 2]
            } else {
                0.5 * (w[n / 2 - 1] + w[n / 2])
            };
            assert_eq!(got, want);
        }
    }

    #[test]
    fn decimator_keeps_every_nth() {
        let mut d = Decimator::new(3);
        let kept: Vec<i32> = (0..10).filter_map(|k| d.push(k)).collect();
        assert_eq!(kept, vec![0, 3, 6, 9]);
    }
}
