//! The 27-d motion-matching feature and its normalization.
//!
//! Layout, all in the character's ground frame at the frame (x right-ish, y up, z forward):
//!
//! | range  | block                | dims |
//! |--------|----------------------|------|
//! | 0..6   | left, right foot position | 3+3 |
//! | 6..12  | left, right foot velocity | 3+3 |
//! | 12..15 | hip velocity         | 3    |
//! | 15..21 | root position (x, z) at the 3 future times | 6 |
//! | 21..27 | root facing (x, z) at the 3 future times | 6 |
//!
//! The first 15 numbers describe the current pose; the last 12 are the trajectory, which the
//! policy (or the scripted controller) supplies at run time.

use crate::motion::settings::FeatureWeights;

pub const FEATURE_DIM: usize = 27;
/// Numbers of the current-pose part (feet and hips).
pub const POSE_DIM: usize = 15;
/// Numbers of the trajectory part (future positions and directions).
pub const TRAJECTORY_DIM: usize = 12;

pub type Feature = [f32; FEATURE_DIM];

/// Squared distance between the pose parts (the first [`POSE_DIM`] numbers) of two features:
/// how far a jump from one frame to the other moves the pose.
pub fn pose_distance(a: &Feature, b: &Feature) -> f32 {
    a[..POSE_DIM]
        .iter()
        .zip(&b[..POSE_DIM])
        .map(|(x, y)| (x - y) * (x - y))
        .sum()
}

/// Feature blocks as `(start, end)` ranges, in the order of [`FeatureWeights`].
pub const BLOCKS: [(usize, usize); 5] = [(0, 6), (6, 12), (12, 15), (15, 21), (21, 27)];

fn block_weights(w: &FeatureWeights) -> [f32; 5] {
    [
        w.foot_position,
        w.foot_velocity,
        w.hip_velocity,
        w.trajectory_position,
        w.trajectory_direction,
    ]
}

/// Per-dimension affine normalization: `normalized = (raw - mean) / scale`.
///
/// As in Holden's motion matching, each block shares one scale: the mean of its dimensions'
/// standard deviations divided by the block's weight, so blocks are balanced by weight
/// whatever their units.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Normalization {
    pub mean: Feature,
    pub scale: Feature,
}

impl Normalization {
    /// Fits the normalization to `raw` features.
    pub fn fit(raw: &[Feature], weights: &FeatureWeights) -> Normalization {
        let n = raw.len().max(1) as f64;
        let mut mean = [0f64; FEATURE_DIM];
        for f in raw {
            for d in 0..FEATURE_DIM {
                mean[d] += f[d] as f64;
            }
        }
        mean.iter_mut().for_each(|m| *m /= n);
        let mut var = [0f64; FEATURE_DIM];
        for f in raw {
            for d in 0..FEATURE_DIM {
                let e = f[d] as f64 - mean[d];
                var[d] += e * e;
            }
        }
        let w = block_weights(weights);
        let mut scale = [1f32; FEATURE_DIM];
        for (b, &(start, end)) in BLOCKS.iter().enumerate() {
            let std_mean =
                (start..end).map(|d| (var[d] / n).sqrt()).sum::<f64>() / (end - start) as f64;
            // A zero weight removes the block from matching: an infinite scale maps it to 0.
            let s = if w[b] > 0.0 {
                (std_mean.max(1e-6) / w[b] as f64) as f32
            } else {
                f32::INFINITY
            };
            scale[start..end].fill(s);
        }
        Normalization {
            mean: mean.map(|m| m as f32),
            scale,
        }
    }

    pub fn normalize(&self, raw: &Feature) -> Feature {
        std::array::from_fn(|d| (raw[d] - self.mean[d]) / self.scale[d])
    }

    /// Normalizes the dimensions `offset..offset + raw.len()` in place.
    pub fn normalize_part(&self, offset: usize, values: &mut [f32]) {
        for (k, v) in values.iter_mut().enumerate() {
            *v = (*v - self.mean[offset + k]) / self.scale[offset + k];
        }
    }

    /// Back to raw units; dimensions with infinite scale (weight 0) come back as the mean.
    pub fn denormalize_part(&self, offset: usize, values: &mut [f32]) {
        for (k, v) in values.iter_mut().enumerate() {
            let s = self.scale[offset + k];
            *v = if s.is_finite() {
                *v * s + self.mean[offset + k]
            } else {
                self.mean[offset + k]
            };
        }
    }
}

/// Mirrors a raw feature left to right (across the character's YZ plane, x -> -x): the feet
/// trade places and every lateral component changes sign. The feature of a mirrored clip's
/// frame is the mirror of its original's.
pub fn mirror_raw(f: &mut Feature) {
    for (left, right) in [(0, 3), (6, 9)] {
        for k in 0..3 {
            f.swap(left + k, right + k);
        }
    }
    for x in [0, 3, 6, 9, 12] {
        f[x] = -f[x];
    }
    for x in (15..FEATURE_DIM).step_by(2) {
        f[x] = -f[x];
    }
}

impl Normalization {
    /// Mirrors (as [`mirror_raw`]) the normalized pose part (`offset` 0, [`POSE_DIM`] numbers)
    /// or trajectory part (`offset` [`POSE_DIM`], [`TRAJECTORY_DIM`] numbers) in place.
    ///
    /// ```
    /// use mmrl::motion::features::{Normalization, POSE_DIM};
    /// use mmrl::motion::settings::FeatureWeights;
    /// let frames = [[1.0f32; 27], [3.0; 27]];
    /// let n = Normalization::fit(&frames, &FeatureWeights::default());
    /// let mut query = n.normalize(&frames[0])[POSE_DIM..].to_vec();
    /// let before = query.clone();
    /// n.mirror_part(POSE_DIM, &mut query);
    /// n.mirror_part(POSE_DIM, &mut query);
    /// assert!(query.iter().zip(&before).all(|(a, b)| (a - b).abs() < 1e-5));
    /// ```
    pub fn mirror_part(&self, offset: usize, values: &mut [f32]) {
        assert!(
            (offset, values.len()) == (0, POSE_DIM)
                || (offset, values.len()) == (POSE_DIM, TRAJECTORY_DIM),
            "mirror_part takes the pose part or the trajectory part"
        );
        let mut f = self.mean;
        f[offset..offset + values.len()].copy_from_slice(values);
        self.denormalize_part(0, &mut f);
        mirror_raw(&mut f);
        self.normalize_part(0, &mut f);
        values.copy_from_slice(&f[offset..offset + values.len()]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_share_a_scale_and_weights_divide_it() {
        let raw: Vec<Feature> = (0..100)
            .map(|i| {
                let mut f = [0f32; FEATURE_DIM];
                for (d, v) in f.iter_mut().enumerate() {
                    *v = (i as f32) * (d as f32 + 1.0);
                }
                f
            })
            .collect();
        let weights = FeatureWeights::default();
        let n = Normalization::fit(&raw, &weights);
        // Dims 0..6 have std proportional to 1..6: their scale is the mean std / 0.75.
        let std1 = {
            let m = 49.5f64;
            ((0..100).map(|i| (i as f64 - m).powi(2)).sum::<f64>() / 100.0).sqrt()
        };
        let expected = (std1 * 3.5 / 0.75) as f32;
        assert!((n.scale[0] - expected).abs() < 1e-3 * expected);
        assert_eq!(n.scale[0], n.scale[5]);
        let z = n.normalize(&raw[10]);
        let mut back = z;
        n.denormalize_part(0, &mut back);
        for d in 0..FEATURE_DIM {
            assert!((back[d] - raw[10][d]).abs() < 1e-3);
        }
    }
}
