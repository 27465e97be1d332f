//! Running statistics for observation normalization and reward scaling (as gymnasium's
//! `NormalizeObservation` / `NormalizeReward` wrappers used by CleanRL), saved with the model.

/// Mean and variance of a stream of vectors, merged batch by batch (Chan et al.'s parallel
/// update), in f64. Starts like gymnasium's `RunningMeanStd`: mean 0, variance 1, count 1e-4.
#[derive(Debug, Clone, PartialEq)]
pub struct RunningMeanStd {
    pub mean: Vec<f64>,
    pub var: Vec<f64>,
    pub count: f64,
}

/// Welford accumulator of one batch: count, mean and sum of squared deviations.
#[derive(Debug, Clone, PartialEq)]
pub struct Moments {
    pub count: f64,
    pub mean: Vec<f64>,
    pub m2: Vec<f64>,
}

impl Moments {
    pub fn new(dim: usize) -> Self {
        Self {
            count: 0.0,
            mean: vec![0.0; dim],
            m2: vec![0.0; dim],
        }
    }

    pub fn clear(&mut self) {
        self.count = 0.0;
        self.mean.iter_mut().for_each(|v| *v = 0.0);
        self.m2.iter_mut().for_each(|v| *v = 0.0);
    }

    /// Adds one sample (Welford).
    pub fn push(&mut self, x: &[f32]) {
        self.count += 1.0;
        for ((m, m2), &x) in self.mean.iter_mut().zip(&mut self.m2).zip(x) {
            let d = x as f64 - *m;
            *m += d / self.count;
            *m2 += d * (x as f64 - *m);
        }
    }

    /// Merges another batch into this one (parallel Welford).
    pub fn merge(&mut self, other: &Moments) {
        if other.count == 0.0 {
            return;
        }
        let n = self.count + other.count;
        for i in 0..self.mean.len() {
            let d = other.mean[i] - self.mean[i];
            self.mean[i] += d * other.count / n;
            self.m2[i] += other.m2[i] + d * d * self.count * other.count / n;
        }
        self.count = n;
    }
}

impl RunningMeanStd {
    pub fn new(dim: usize) -> Self {
        Self {
            mean: vec![0.0; dim],
            var: vec![1.0; dim],
            count: 1e-4,
        }
    }

    /// Folds a batch in: `var` is the population variance of everything seen.
    pub fn update(&mut self, batch: &Moments) {
        if batch.count == 0.0 {
            return;
        }
        let n = self.count + batch.count;
        for i in 0..self.mean.len() {
            let batch_var = batch.m2[i] / batch.count;
            let d = batch.mean[i] - self.mean[i];
            let m2 = self.var[i] * self.count
                + batch_var * batch.count
                + d * d * self.count * batch.count / n;
            self.mean[i] += d * batch.count / n;
            self.var[i] = m2 / n;
        }
        self.count = n;
    }
}

const EPS: f64 = 1e-8;
/// Normalized observations and scaled rewards are clipped to this magnitude.
pub const CLIP: f32 = 10.0;

/// Normalizes the state part of observations; a grid (stored first) passes through unchanged,
/// since occupancy cells are already in [0, 1] and many are constant.
#[derive(Debug, Clone, PartialEq)]
pub struct ObsNormalizer {
    pub enabled: bool,
    /// Floats before the state vector (the grid).
    pub offset: usize,
    pub stats: RunningMeanStd,
    /// `mean` and `1/sqrt(var + eps)` as f32, refreshed after every update.
    mean32: Vec<f32>,
    inv_std32: Vec<f32>,
}

impl ObsNormalizer {
    pub fn new(enabled: bool, offset: usize, state: usize) -> Self {
        Self::from_stats(enabled, offset, RunningMeanStd::new(state))
    }

    pub fn from_stats(enabled: bool, offset: usize, stats: RunningMeanStd) -> Self {
        let mut n = Self {
            enabled,
            offset,
            stats,
            mean32: vec![],
            inv_std32: vec![],
        };
        n.refresh();
        n
    }

    /// The `mean` and `1 / sqrt(var + eps)` that [`Self::normalize`] applies, as f32.
    pub fn mean_and_inv_std(&self) -> (&[f32], &[f32]) {
        (&self.mean32, &self.inv_std32)
    }

    fn refresh(&mut self) {
        self.mean32 = self.stats.mean.iter().map(|&m| m as f32).collect();
        self.inv_std32 = self
            .stats
            .var
            .iter()
            .map(|&v| (1.0 / (v + EPS).sqrt()) as f32)
            .collect();
    }

    pub fn update(&mut self, batch: &Moments) {
        if self.enabled {
            self.stats.update(batch);
            self.refresh();
        }
    }

    /// Writes the normalized `raw` observation into `out` (same length).
    pub fn normalize(&self, raw: &[f32], out: &mut [f32]) {
        let (grid, state) = raw.split_at(self.offset);
        let (out_grid, out_state) = out.split_at_mut(self.offset);
        out_grid.copy_from_slice(grid);
        if !self.enabled {
            out_state.copy_from_slice(state);
            return;
        }
        for i in 0..state.len() {
            out_state[i] = ((state[i] - self.mean32[i]) * self.inv_std32[i]).clamp(-CLIP, CLIP);
        }
    }

    /// The state part of a raw observation, for [`Moments::push`].
    pub fn state<'a>(&self, raw: &'a [f32]) -> &'a [f32] {
        &raw[self.offset..]
    }
}

/// Scales rewards by the running standard deviation of the per-env discounted return.
#[derive(Debug, Clone, PartialEq)]
pub struct RewardScaler {
    pub enabled: bool,
    pub stats: RunningMeanStd,
}

impl RewardScaler {
    pub fn new(enabled: bool) -> Self {
        Self {
            enabled,
            stats: RunningMeanStd::new(1),
        }
    }

    pub fn update(&mut self, returns: &Moments) {
        if self.enabled {
            self.stats.update(returns);
        }
    }

    /// The factor rewards are multiplied by (then clipped to ±10).
    pub fn scale(&self) -> f32 {
        if self.enabled {
            (1.0 / (self.stats.var[0] + EPS).sqrt()) as f32
        } else {
            1.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn merged_batches_match_the_whole() {
        let data: Vec<[f32; 2]> = (0..100)
            .map(|i| [i as f32 * 0.3, (i * i % 17) as f32])
            .collect();
        let mut a = Moments::new(2);
        let mut b = Moments::new(2);
        let mut all = Moments::new(2);
        for (i, x) in data.iter().enumerate() {
            if i < 37 {
                a.push(x)
            } else {
                b.push(x)
            }
            all.push(x);
        }
        a.merge(&b);
        for i in 0..2 {
            assert!((a.mean[i] - all.mean[i]).abs() < 1e-9);
            assert!((a.m2[i] - all.m2[i]).abs() < 1e-6);
        }
        let mut rms = RunningMeanStd::new(2);
        rms.update(&a);
        let mean0: f64 = data.iter().map(|x| x[0] as f64).sum::<f64>() / 100.0;
        let var0: f64 = data
            .iter()
            .map(|x| (x[0] as f64 - mean0).powi(2))
            .sum::<f64>()
            / 100.0;
        assert!((rms.mean[0] - mean0).abs() / mean0 < 1e-5);
        assert!((rms.var[0] - var0).abs() / var0 < 1e-5);
    }
}
