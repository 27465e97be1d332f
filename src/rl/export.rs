//! A loaded policy as the plain arrays of [`crate::policy::net`], in ONNX's layouts.

use super::checkpoint::LoadedPolicy;
use super::networks::ConvEncoder;
use super::normalizer::CLIP;
use crate::policy::net::{Conv, Dense, Encoder, PolicyNet, Scaling};
use burn::nn::Linear;

fn values(linear: &Linear) -> (Vec<f32>, Vec<f32>) {
    let weight = linear
        .weight
        .val()
        .into_data()
        .try_into_vec::<f32>()
        .expect("f32 weights");
    let bias = match &linear.bias {
        Some(b) => b.val().into_data().try_into_vec::<f32>().expect("f32 bias"),
        None => vec![0.0; linear.weight.dims()[1]],
    };
    (weight, bias)
}

fn dense(linear: &Linear) -> Dense {
    let [inputs, outputs] = linear.weight.dims();
    let (weight, bias) = values(linear);
    Dense {
        inputs,
        outputs,
        weight,
        bias,
    }
}

/// A convolution stored as an im2col matmul (`[k*k*c, f]`, rows (ky, kx, channel)) in ONNX's
/// `[f, c, k, k]`.
fn conv(linear: &Linear, channels: usize, [kernel, stride]: [usize; 2]) -> Conv {
    let [_, filters] = linear.weight.dims();
    let (w, bias) = values(linear);
    let mut weight = vec![0.0; w.len()];
    for f in 0..filters {
        for c in 0..channels {
            for ky in 0..kernel {
                for kx in 0..kernel {
                    weight[((f * channels + c) * kernel + ky) * kernel + kx] =
                        w[((ky * kernel + kx) * channels + c) * filters + f];
                }
            }
        }
    }
    Conv::new(channels, filters, kernel, stride, weight, bias)
}

fn encoder(enc: &ConvEncoder) -> Encoder {
    let [c, h, w] = enc.grid;
    let conv1 = conv(&enc.conv1, c, enc.conv1_ks);
    let conv2 = conv(&enc.conv2, conv1.out_channels, enc.conv2_ks);
    let side = |n: usize, [k, s]: [usize; 2]| (n - k) / s + 1;
    let (oh, ow) = (
        side(side(h, enc.conv1_ks), enc.conv2_ks),
        side(side(w, enc.conv1_ks), enc.conv2_ks),
    );
    // The trainer flattens conv2's output (y, x, channel); ONNX flattens (channel, y, x).
    let mut dense = dense(&enc.dense);
    let (f2, width) = (conv2.out_channels, dense.outputs);
    let trained = std::mem::take(&mut dense.weight);
    dense.weight = vec![0.0; trained.len()];
    for ch in 0..f2 {
        for y in 0..oh {
            for x in 0..ow {
                let (to, from) = ((ch * oh + y) * ow + x, (y * ow + x) * f2 + ch);
                dense.weight[to * width..(to + 1) * width]
                    .copy_from_slice(&trained[from * width..(from + 1) * width]);
            }
        }
    }
    Encoder {
        grid: enc.grid,
        conv1,
        conv2,
        dense,
    }
}

impl LoadedPolicy {
    /// The deterministic policy as plain arrays, its normalization included: what `mmrl
    /// export` writes into a bundle.
    pub fn to_net(&self) -> PolicyNet {
        let p = &self.policy;
        let state = p.state;
        let (mean, inv_std) = self.obs_norm.mean_and_inv_std();
        let scaling = if self.obs_norm.enabled {
            Scaling {
                mean: mean[..state].to_vec(),
                inv_std: inv_std[..state].to_vec(),
                clip: Some(CLIP),
            }
        } else {
            Scaling {
                mean: vec![0.0; state],
                inv_std: vec![1.0; state],
                clip: None,
            }
        };
        PolicyNet::new(
            scaling,
            p.encoder.as_ref().map(encoder),
            p.trunk.layers.iter().map(dense).collect(),
            p.trunk.tanh,
            dense(&p.mean),
            p.mode_logits.as_ref().map(dense),
        )
    }
}

#[cfg(test)]
mod tests {
    use crate::rl::checkpoint::load_policy;
    use rand::{Rng, SeedableRng};

    #[test]
    fn the_plain_policy_acts_as_the_trained_one() {
        for name in ["goal", "obstacles"] {
            let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("checkpoints/pretrained")
                .join(name);
            let mut trained = load_policy(&dir).unwrap();
            let mut plain = trained.to_net();
            let spec = trained.meta.architecture.observation;
            let grid = spec.grid.map_or(0, |g| g.iter().product());
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
            let (mut a, mut b) = (vec![0f32; 12], vec![0f32; 12]);
            let mut worst = 0f32;
            for _ in 0..200 {
                let obs: Vec<f32> = (0..spec.size())
                    .map(|i| {
                        if i < grid {
                            (rng.random::<f32>() < 0.2) as u8 as f32
                        } else {
                            rng.random_range(-2.0..2.0)
                        }
                    })
                    .collect();
                trained.act(&obs, &mut a);
                plain.act(&obs, &mut b);
                for (x, y) in a.iter().zip(&b) {
                    worst = worst.max((x - y).abs());
                }
            }
            assert!(worst < 1e-4, "{name}: {worst}");
            println!("{name}: largest difference {worst:e}");
        }
    }
}
