//! Choosing one component of a mixture policy: its means are component-major
//! (`K * action`), its log weights one per component.
//!
//! ```
//! use mmrl::policy::mixture::{draw_component, likeliest, nearest_component};
//! let log_weights = [0.25f32.ln(), 0.75f32.ln()];
//! assert_eq!(likeliest(&log_weights), 1);
//! assert_eq!(draw_component(&log_weights, 0.2), 0); // u below the first weight
//! let means = [0.0, 0.0, /* component 1: */ 1.0, 1.0];
//! assert_eq!(nearest_component(&means, &[0.9, 0.8]), 1);
//! ```

use rand::Rng;
use rand_distr::StandardNormal;

/// `ln(2 pi)`, in every Gaussian's log-density.
pub const LOG_2PI: f32 = 1.837_877_1;

/// Index of the largest log weight (the first of equals): the component the deterministic
/// policy plays.
pub fn likeliest(log_weights: &[f32]) -> usize {
    (0..log_weights.len()).fold(0, |best, i| {
        if log_weights[i] > log_weights[best] {
            i
        } else {
            best
        }
    })
}

/// The component whose cumulative weight first exceeds `u` (uniform in [0, 1)): a draw by
/// weight.
pub fn draw_component(log_weights: &[f32], u: f32) -> usize {
    let mut cumulative = 0.0;
    for (c, lw) in log_weights.iter().enumerate() {
        cumulative += lw.exp();
        if u < cumulative {
            return c;
        }
    }
    log_weights.len() - 1 // rounding: the weights sum to just under 1
}

/// The component whose mean is nearest `target` (squared distance; the first of equals), as
/// the teacher term assigns an answer to a component.
pub fn nearest_component(means: &[f32], target: &[f32]) -> usize {
    let distance = |c: usize| -> f32 {
        let mean = &means[c * target.len()..(c + 1) * target.len()];
        mean.iter()
            .zip(target)
            .map(|(m, t)| (m - t) * (m - t))
            .sum()
    };
    (0..means.len() / target.len())
        .map(|c| (c, distance(c)))
        .min_by(|a, b| a.1.total_cmp(&b.1)) // the first of equals
        .map_or(0, |(c, _)| c)
}

/// `log sum_k w_k exp(-|(a - mean_k) / std|^2 / 2)`: a mixture's log-density of `action`
/// without the `- sum(log std) - d/2 ln(2 pi)` its components share. `means` is
/// `[K * act]`, `log_weights` `[K]`. A running log-sum-exp, so no buffer.
pub fn mixture_log_prob(
    action: &[f32],
    means: &[f32],
    log_weights: &[f32],
    inv_std: &[f32],
) -> f32 {
    let ad = action.len();
    let (mut max, mut sum) = (f32::NEG_INFINITY, 0f32);
    for (c, lw) in log_weights.iter().enumerate() {
        let sq: f32 = (0..ad)
            .map(|j| ((action[j] - means[c * ad + j]) * inv_std[j]).powi(2))
            .sum();
        let term = lw - 0.5 * sq;
        if term > max {
            sum = sum * (max - term).exp() + 1.0;
            max = term;
        } else {
            sum += (term - max).exp();
        }
    }
    max + sum.ln()
}

/// A policy's action distribution in one state, on the host: one Gaussian (`log_weights`
/// empty) or a mixture of `K` sharing one std, means component-major (`K * action`). The
/// loss computes the same density in tensors, with gradients (`rl::loss`).
pub struct Mixture<'a> {
    pub means: &'a [f32],
    pub log_weights: &'a [f32],
    pub std: &'a [f32],
    pub inv_std: &'a [f32],
    /// `sum(log std)`.
    pub log_std_sum: f32,
}

impl Mixture<'_> {
    /// Draws an action into `action`: a component by weight (a mixture only), then `mean +
    /// std * eps`. Returns the component and the action's log-density.
    pub fn sample(&self, rng: &mut impl Rng, action: &mut [f32]) -> (usize, f32) {
        let ad = action.len();
        let one = self.log_weights.is_empty();
        let c = if one {
            0
        } else {
            draw_component(self.log_weights, rng.random())
        };
        let mean = &self.means[c * ad..(c + 1) * ad];
        let mut sq = 0f32;
        for j in 0..ad {
            let eps: f32 = rng.sample(StandardNormal);
            action[j] = mean[j] + self.std[j] * eps;
            sq += eps * eps;
        }
        // log pi(a) = -|eps|^2/2 - sum(log std) - d/2 ln(2 pi) for one Gaussian.
        let density = if one {
            -0.5 * sq
        } else {
            mixture_log_prob(action, self.means, self.log_weights, self.inv_std)
        };
        (c, density - self.log_std_sum - 0.5 * ad as f32 * LOG_2PI)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mixture_density_and_draws() {
        // Two components in 1-D, weights 0.25 / 0.75, std 0.5, at a = 1:
        // z = (1 - 0) / 0.5 = 2 and (1 - 1) / 0.5 = 0.
        let (w, inv_std) = ([0.25f32.ln(), 0.75f32.ln()], [2.0]);
        let got = mixture_log_prob(&[1.0], &[0.0, 1.0], &w, &inv_std);
        let want = (0.25 * (-2.0f32).exp() + 0.75).ln();
        assert!((got - want).abs() < 1e-6, "{got} vs {want}");
        // Either order of the components gives the same density.
        let swapped = mixture_log_prob(&[1.0], &[1.0, 0.0], &[w[1], w[0]], &inv_std);
        assert!((swapped - want).abs() < 1e-6);
        // One component: the Gaussian's -z^2/2.
        assert!((mixture_log_prob(&[1.0], &[0.0], &[0.0], &inv_std) + 2.0).abs() < 1e-6);
    }

    #[test]
    fn choices_on_hand_made_mixtures() {
        let w = [0.25f32.ln(), 0.75f32.ln()];
        assert_eq!(draw_component(&w, 0.2), 0);
        assert_eq!(draw_component(&w, 0.3), 1);
        assert_eq!(draw_component(&w, 0.999_999_9), 1);
        assert_eq!(likeliest(&w), 1);
        assert_eq!(likeliest(&[0.0, 0.0]), 0, "the first of equals");
        // Three 2-D means; the target (2, 0.5) is nearest the third (distance 0.25).
        let means = [0.0, 0.0, 1.0, 2.0, 2.0, 0.0];
        assert_eq!(nearest_component(&means, &[2.0, 0.5]), 2);
        assert_eq!(
            nearest_component(&means[..2], &[5.0, 5.0]),
            0,
            "one component"
        );
    }

    #[test]
    fn a_sample_reports_its_own_density() {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let (std, inv_std) = ([0.5f32, 2.0], [2.0f32, 0.5]);
        let log_std_sum = std.iter().map(|s| s.ln()).sum();
        let means = [1.0f32, -1.0, /* component 1: */ 4.0, 4.0];
        let gaussian = |a: &[f32], mean: &[f32]| {
            let sq: f32 = (0..2)
                .map(|j| ((a[j] - mean[j]) * inv_std[j]).powi(2))
                .sum();
            -0.5 * sq - log_std_sum - LOG_2PI
        };
        let mut action = [0f32; 2];
        // One Gaussian: the density of the action drawn.
        let one = Mixture {
            means: &means[..2],
            log_weights: &[],
            std: &std,
            inv_std: &inv_std,
            log_std_sum,
        };
        let (c, log_prob) = one.sample(&mut rng, &mut action);
        assert_eq!(c, 0);
        assert!((log_prob - gaussian(&action, &means[..2])).abs() < 1e-5);
        // A mixture that puts (almost) all its weight on component 1 draws it, and the
        // density is that component's.
        let two = Mixture {
            means: &means,
            log_weights: &[-30.0, 0.0],
            ..one
        };
        let (c, log_prob) = two.sample(&mut rng, &mut action);
        assert_eq!(c, 1);
        assert!((log_prob - gaussian(&action, &means[2..])).abs() < 1e-4);
    }
}
