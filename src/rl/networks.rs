//! The actor-critic networks.
//!
//! - [`GaussianPolicy`]: MLP trunk -> action mean, plus a state-independent learned log-std;
//!   or K means and K mixture weights (`policy.mixture_components`), sharing the log-std.
//! - [`ValueNet`]: an MLP of the same shape -> scalar value. No weights are shared with the
//!   policy. It also reads the observation's critic-only numbers
//!   ([`ObservationSpec::critic`]), which the policy's trunk never sees.
//! - [`ConvEncoder`]: for observations that carry a grid (`[channels, h, w]` first, then the
//!   state vector). Policy and value each own one, so the value loss never moves the policy's
//!   features (as the separate MLPs of CleanRL's continuous PPO).
//!
//! All weights are orthogonally initialized (hidden gain sqrt 2, policy output 0.01, value
//! output 1) with zero biases, from the run's seed. Parameter names in `model.bpk` are the
//! field paths below, e.g. `policy.trunk.layers.0.weight`, `value.encoder.conv1.bias`.
//! A [`Linear`] weight is stored `[inputs, outputs]`.

use crate::validate::ConfigError;
use burn::module::Param;
use burn::nn::Linear;
use burn::prelude::*;
use burn::tensor::activation::{log_softmax, relu};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::activation;
use super::env::ObservationSpec;
use super::init::orthogonal;
use crate::config::learning::{Activation, EncoderConfig, PolicyConfig};

/// What a checkpoint's weights must match: written to `meta.json`, rebuilt by
/// [`load_policy`](super::checkpoint::load_policy).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Architecture {
    pub observation: ObservationSpec,
    pub action_size: usize,
    pub policy: PolicyConfig,
}

impl Architecture {
    /// The first setting in which this architecture (a checkpoint's) and `configured` differ,
    /// named by the config key that sets it, e.g.
    /// `policy.hidden_sizes: checkpoint [32,32], config [64,64]`; `None` when they agree.
    pub fn difference(&self, configured: &Architecture) -> Option<String> {
        let (ours, theirs) = (json(self), json(configured));
        first_difference(&ours, &theirs, "").map(|(path, a, b)| {
            let key = match path.as_str() {
                "observation.state" => "task (the observation's state size)".to_string(),
                "observation.grid" => {
                    "task.sensor_channels / task.sensor_velocity / task.sensor_cells (the sensor grid)"
                        .to_string()
                }
                "observation.critic" => "task.critic_inputs (the critic's inputs)".to_string(),
                "action_size" => "task.kind (the action size)".to_string(),
                _ => path,
            };
            format!("{key}: checkpoint {a}, config {b}")
        })
    }
}

fn json(arch: &Architecture) -> serde_json::Value {
    serde_json::to_value(arch).expect("an architecture serializes to JSON")
}

/// The dotted path of the first leaf (or array) where `a` and `b` differ, and both values.
fn first_difference(
    a: &serde_json::Value,
    b: &serde_json::Value,
    path: &str,
) -> Option<(String, String, String)> {
    use serde_json::Value::Object;
    match (a, b) {
        (Object(x), Object(y)) => x.iter().find_map(|(k, va)| {
            let vb = y.get(k).unwrap_or(&serde_json::Value::Null);
            let sub = if path.is_empty() {
                k.clone()
            } else {
                format!("{path}.{k}")
            };
            first_difference(va, vb, &sub)
        }),
        _ if a == b => None,
        _ => Some((path.to_string(), shown(a), shown(b))),
    }
}

/// A JSON value as a config shows it: arrays as `[32, 32]`.
fn shown(v: &serde_json::Value) -> String {
    match v {
        serde_json::Value::Array(items) => {
            let items: Vec<String> = items.iter().map(shown).collect();
            format!("[{}]", items.join(", "))
        }
        other => other.to_string(),
    }
}

/// A linear layer with an orthogonal `[inputs, outputs]` weight times `gain` and a zero bias.
fn linear(
    inputs: usize,
    outputs: usize,
    gain: f64,
    rng: &mut ChaCha8Rng,
    device: &Device,
) -> Linear {
    let weight = orthogonal(inputs, outputs, gain, rng);
    Linear {
        weight: Param::from_data(TensorData::new(weight, [inputs, outputs]), device),
        bias: Some(Param::from_data(
            TensorData::new(vec![0.0f32; outputs], [outputs]),
            device,
        )),
    }
}

/// Conv encoder: conv(k1, s1) -> ReLU -> conv(k2, s2) -> ReLU -> flatten -> dense -> ReLU.
///
/// The convolutions are "valid" (no padding) and are computed as im2col + matmul: one
/// `select` gathers, for every conv2 output position and every conv2 tap, the conv1 input
/// patch under it, so conv1 is a single `[B * taps, c*k1*k1] x [c*k1*k1, f1]` matmul whose
/// result is already conv2's im2col matrix (conv1 outputs shared by overlapping conv2 windows
/// are computed once per window: more flops, but no gather of a tracked tensor and no
/// scatter in the backward pass; measured 1.4x faster than gathering conv1's output).
///
/// Weight layouts: `conv1.weight` is `[k1*k1*c, f1]` with rows ordered (ky, kx, channel);
/// `conv2.weight` is `[k2*k2*f1, f2]`, rows (ky, kx, channel); `dense.weight` is
/// `[o2h*o2w*f2, dense]`, rows (y, x, channel).
#[derive(Module, Debug)]
pub struct ConvEncoder {
    pub conv1: Linear,
    pub conv2: Linear,
    pub dense: Linear,
    /// `[channels, height, width]` of the grid part of the observation.
    pub(crate) grid: [usize; 3],
    /// `[kernel, stride]` of each convolution.
    pub(crate) conv1_ks: [usize; 2],
    pub(crate) conv2_ks: [usize; 2],
}

/// Output side of a valid convolution, or `None` if the kernel does not fit.
fn conv_out(input: usize, kernel: usize, stride: usize) -> Option<usize> {
    (input >= kernel).then(|| (input - kernel) / stride + 1)
}

impl ConvEncoder {
    fn new(
        grid: [usize; 3],
        cfg: &EncoderConfig,
        rng: &mut ChaCha8Rng,
        device: &Device,
    ) -> Result<Self, ConfigError> {
        let [c, h, w] = grid;
        let small = || {
            ConfigError {
            key: "policy.encoder".into(),
            rule: format!(
                "is too small for the grid [{c}, {h}, {w}]: conv1 kernel {} stride {} then conv2 kernel {} stride {}",
                cfg.conv1_kernel, cfg.conv1_stride, cfg.conv2_kernel, cfg.conv2_stride
            ),
        }
        };
        let o1h = conv_out(h, cfg.conv1_kernel, cfg.conv1_stride).ok_or_else(small)?;
        let o1w = conv_out(w, cfg.conv1_kernel, cfg.conv1_stride).ok_or_else(small)?;
        let o2h = conv_out(o1h, cfg.conv2_kernel, cfg.conv2_stride).ok_or_else(small)?;
        let o2w = conv_out(o1w, cfg.conv2_kernel, cfg.conv2_stride).ok_or_else(small)?;
        let gain = 2f64.sqrt();
        let k1 = cfg.conv1_kernel * cfg.conv1_kernel * c;
        let k2 = cfg.conv2_kernel * cfg.conv2_kernel * cfg.conv1_filters;
        Ok(Self {
            conv1: linear(k1, cfg.conv1_filters, gain, rng, device),
            conv2: linear(k2, cfg.conv2_filters, gain, rng, device),
            dense: linear(o2h * o2w * cfg.conv2_filters, cfg.dense, gain, rng, device),
            grid,
            conv1_ks: [cfg.conv1_kernel, cfg.conv1_stride],
            conv2_ks: [cfg.conv2_kernel, cfg.conv2_stride],
        })
    }

    fn grid_len(&self) -> usize {
        self.grid.iter().product()
    }

    /// For each conv2 output position (y2, x2), each conv2 tap (ky2, kx2) and each conv1 tap
    /// (ky1, kx1, channel): the index of the grid cell it reads, in the row-major
    /// `[channels, h, w]` grid.
    fn patch_indices(&self) -> (Vec<i64>, usize, usize) {
        let [c, h, w] = self.grid;
        let [k1, s1] = self.conv1_ks;
        let [k2, s2] = self.conv2_ks;
        let o1 = [(h - k1) / s1 + 1, (w - k1) / s1 + 1];
        let o2 = [(o1[0] - k2) / s2 + 1, (o1[1] - k2) / s2 + 1];
        let mut idx = Vec::with_capacity(o2[0] * o2[1] * k2 * k2 * k1 * k1 * c);
        for y2 in 0..o2[0] {
            for x2 in 0..o2[1] {
                for ky2 in 0..k2 {
                    for kx2 in 0..k2 {
                        // The conv1 output position under this conv2 tap.
                        let (y1, x1) = (y2 * s2 + ky2, x2 * s2 + kx2);
                        for ky1 in 0..k1 {
                            for kx1 in 0..k1 {
                                for ch in 0..c {
                                    let (y, x) = (y1 * s1 + ky1, x1 * s1 + kx1);
                                    idx.push(((ch * h + y) * w + x) as i64);
                                }
                            }
                        }
                    }
                }
            }
        }
        (idx, o2[0] * o2[1], k2 * k2)
    }

    /// `obs`: `[batch, grid + state]` (only the grid part is read) -> `[batch, dense]`.
    pub fn forward(&self, obs: Tensor<2>) -> Tensor<2> {
        let batch = obs.dims()[0];
        let device = obs.device();
        let (idx, positions, taps) = self.patch_indices();
        let patch = self.conv1.weight.dims()[0];
        let idx = Tensor::<1, Int>::from_data(TensorData::new(idx.clone(), [idx.len()]), &device);
        let grid = obs.narrow(1, 0, self.grid_len());
        let patches = grid
            .select(1, idx)
            .reshape([batch * positions * taps, patch]);
        let h1 = relu(self.conv1.forward(patches));
        let h1 = h1.reshape([batch * positions, taps * self.conv1.weight.dims()[1]]);
        let h2 = relu(self.conv2.forward(h1));
        let h2 = h2.reshape([batch, positions * self.conv2.weight.dims()[1]]);
        relu(self.dense.forward(h2))
    }
}

/// Hidden layers, each followed by the activation.
#[derive(Module, Debug)]
pub struct Mlp {
    pub layers: Vec<Linear>,
    /// tanh (true) or ReLU (false).
    pub(crate) tanh: bool,
}

impl Mlp {
    fn new(
        inputs: usize,
        hidden: &[usize],
        act: Activation,
        rng: &mut ChaCha8Rng,
        device: &Device,
    ) -> Self {
        let mut layers = Vec::with_capacity(hidden.len());
        let mut width = inputs;
        for &h in hidden {
            layers.push(linear(width, h, 2f64.sqrt(), rng, device));
            width = h;
        }
        Self {
            layers,
            tanh: act == Activation::Tanh,
        }
    }

    /// Width of the output (the input width if there are no hidden layers).
    fn width(&self, inputs: usize) -> usize {
        self.layers.last().map_or(inputs, |l| l.weight.dims()[1])
    }

    pub fn forward(&self, mut x: Tensor<2>) -> Tensor<2> {
        for layer in &self.layers {
            x = layer.forward(x);
            x = if self.tanh {
                activation::tanh(x)
            } else {
                relu(x)
            };
        }
        x
    }
}

/// The trunk input: encoder features (if any) concatenated with the `reads` numbers after
/// the grid.
fn trunk_input(encoder: &Option<ConvEncoder>, obs: Tensor<2>, reads: usize) -> Tensor<2> {
    let grid = encoder.as_ref().map_or(0, ConvEncoder::grid_len);
    let state = obs.clone().narrow(1, grid, reads);
    match encoder {
        None => state,
        Some(enc) => Tensor::cat(vec![enc.forward(obs), state], 1),
    }
}

/// Builds the optional encoder and the trunk for one network, which reads `reads` numbers
/// after the grid.
fn body(
    spec: ObservationSpec,
    reads: usize,
    cfg: &PolicyConfig,
    rng: &mut ChaCha8Rng,
    device: &Device,
) -> Result<(Option<ConvEncoder>, Mlp, usize), ConfigError> {
    let (encoder, inputs) = match spec.grid {
        None => (None, reads),
        Some(grid) => {
            let enc = ConvEncoder::new(grid, &cfg.encoder, rng, device)?;
            (Some(enc), cfg.encoder.dense + reads)
        }
    };
    let trunk = Mlp::new(inputs, &cfg.hidden_sizes, cfg.activation, rng, device);
    let width = trunk.width(inputs);
    Ok((encoder, trunk, width))
}

/// Diagonal Gaussian policy: `a ~ N(mean(obs), exp(log_std)^2)`; with
/// `policy.mixture_components` K > 1, a mixture of K such Gaussians:
/// `a ~ sum_k w_k(obs) N(mean_k(obs), exp(log_std)^2)`, one std shared by all components.
#[derive(Module, Debug)]
pub struct GaussianPolicy {
    pub encoder: Option<ConvEncoder>,
    pub trunk: Mlp,
    /// `[width, K * action]`: the components' means, component-major.
    pub mean: Linear,
    /// `[width, K]`: the mixture weights' logits (absent for a single Gaussian).
    pub mode_logits: Option<Linear>,
    pub log_std: Param<Tensor<1>>,
    /// Numbers of the state it reads after the grid (the critic's inputs after them are not).
    pub(crate) state: usize,
}

impl GaussianPolicy {
    /// `[batch, obs]` (normalized) -> the components' means `[batch, K * action]` and, for a
    /// mixture, the log mixture weights `[batch, K]`.
    pub fn heads(&self, obs: Tensor<2>) -> (Tensor<2>, Option<Tensor<2>>) {
        let h = self
            .trunk
            .forward(trunk_input(&self.encoder, obs, self.state));
        let log_weights = self
            .mode_logits
            .as_ref()
            .map(|l| log_softmax(l.forward(h.clone()), 1));
        (self.mean.forward(h), log_weights)
    }

    /// `[batch, obs]` (normalized) -> the deterministic action `[batch, action]`: the mean,
    /// or of a mixture the most probable component's mean.
    pub fn forward(&self, obs: Tensor<2>) -> Tensor<2> {
        let (means, log_weights) = self.heads(obs);
        let Some(log_weights) = log_weights else {
            return means;
        };
        let ([batch, k], a) = (log_weights.dims(), self.action_size());
        let best = log_weights
            .argmax(1)
            .reshape([batch, 1, 1])
            .expand([batch, 1, a]);
        means
            .reshape([batch, k, a])
            .gather(1, best)
            .reshape([batch, a])
    }

    pub fn action_size(&self) -> usize {
        self.log_std.dims()[0]
    }

    /// K: 1 for a single Gaussian.
    pub fn components(&self) -> usize {
        self.mean.weight.dims()[1] / self.action_size()
    }

    /// The learned log standard deviations, one per action dimension.
    pub fn log_std_values(&self) -> Vec<f32> {
        self.log_std
            .val()
            .into_data()
            .try_into_vec::<f32>()
            .expect("f32")
    }
}

/// State-value function `V(obs)`.
#[derive(Module, Debug)]
pub struct ValueNet {
    pub encoder: Option<ConvEncoder>,
    pub trunk: Mlp,
    pub out: Linear,
    /// Numbers it reads after the grid: the state and the critic's inputs.
    reads: usize,
}

impl ValueNet {
    /// `[batch, obs]` (normalized) -> `[batch]`.
    pub fn forward(&self, obs: Tensor<2>) -> Tensor<1> {
        let v = self.out.forward(
            self.trunk
                .forward(trunk_input(&self.encoder, obs, self.reads)),
        );
        v.squeeze_dim(1)
    }
}

/// The policy and the value function, trained together by one optimizer.
#[derive(Module, Debug)]
pub struct ActorCritic {
    pub policy: GaussianPolicy,
    pub value: ValueNet,
}

impl PolicyConfig {
    /// Builds the actor-critic for an observation layout and action size, initialized from
    /// `seed`. Fails (with the config key) if the grid is too small for the encoder.
    pub fn init(
        &self,
        spec: ObservationSpec,
        action_size: usize,
        seed: u64,
        device: &Device,
    ) -> Result<ActorCritic, ConfigError> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (encoder, trunk, width) = body(spec, spec.state, self, &mut rng, device)?;
        let k = self.mixture_components;
        let mean = linear(width, k * action_size, 0.01, &mut rng, device);
        // Equal weights at the start (a zero weight); the components' means start apart by
        // their orthogonal rows.
        let mode_logits = (k > 1).then(|| linear(width, k, 0.0, &mut rng, device));
        let log_std = vec![self.init_log_std; action_size];
        let policy = GaussianPolicy {
            encoder,
            trunk,
            mean,
            mode_logits,
            log_std: Param::from_data(TensorData::new(log_std, [action_size]), device),
            state: spec.state,
        };
        let reads = spec.normalized();
        let (encoder, trunk, width) = body(spec, reads, self, &mut rng, device)?;
        let value = ValueNet {
            encoder,
            trunk,
            out: linear(width, 1, 1.0, &mut rng, device),
            reads,
        };
        Ok(ActorCritic { policy, value })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rl::backend;

    #[test]
    fn only_the_value_network_reads_the_critic_inputs() {
        let device = backend::device();
        let spec = ObservationSpec {
            state: 3,
            grid: Some([2, 16, 16]),
            critic: 4,
        };
        let cfg = PolicyConfig {
            mixture_components: 3,
            ..PolicyConfig::default()
        };
        let net = cfg.init(spec, 2, 7, &device).unwrap();
        let obs: Vec<f32> = (0..spec.size())
            .map(|i| (i % 7) as f32 / 3.0 - 1.0)
            .collect();
        let mut changed = obs.clone();
        changed[spec.size() - 4..].copy_from_slice(&[5.0, -3.0, 0.7, 2.0]);
        let run = |obs: &[f32]| {
            let x =
                Tensor::<2>::from_data(TensorData::new(obs.to_vec(), [1, spec.size()]), &device);
            let values = |t: Tensor<2>| t.into_data().try_into_vec::<f32>().unwrap();
            let (means, weights) = net.policy.heads(x.clone());
            let value = net
                .value
                .forward(x)
                .into_data()
                .try_into_vec::<f32>()
                .unwrap();
            (values(means), values(weights.unwrap()), value[0])
        };
        let (means, weights, value) = run(&obs);
        let (means_changed, weights_changed, value_changed) = run(&changed);
        assert_eq!((means, weights), (means_changed, weights_changed));
        assert!(
            (value - value_changed).abs() > 1e-4,
            "{value} {value_changed}"
        );
        // The value's first layer reads the encoder, the state and the critic's inputs.
        assert_eq!(net.value.trunk.layers[0].weight.dims()[0], 32 + 3 + 4);
        assert_eq!(net.policy.trunk.layers[0].weight.dims()[0], 32 + 3);
    }

    #[test]
    fn conv_encoder_matches_a_direct_convolution() {
        let device = backend::device();
        let spec = ObservationSpec {
            state: 3,
            grid: Some([2, 16, 16]),
            critic: 0,
        };
        let cfg = PolicyConfig::default();
        let net = cfg.init(spec, 2, 7, &device).unwrap();
        let enc = net.policy.encoder.as_ref().unwrap();
        let obs: Vec<f32> = (0..spec.size())
            .map(|i| ((i * 37 % 101) as f32 / 50.0) - 1.0)
            .collect();
        let got = enc
            .forward(Tensor::from_data(
                TensorData::new(obs.clone(), [1, spec.size()]),
                &device,
            ))
            .into_data()
            .try_into_vec::<f32>()
            .unwrap();

        // Direct (naive) evaluation of the same network.
        let w = |l: &Linear| l.weight.val().into_data().try_into_vec::<f32>().unwrap();
        let (w1, w2, w3) = (w(&enc.conv1), w(&enc.conv2), w(&enc.dense));
        let grid = |c: usize, y: usize, x: usize| obs[(c * 16 + y) * 16 + x];
        let mut h1 = vec![0f32; 7 * 7 * 16]; // [y, x, f]
        for y in 0..7 {
            for x in 0..7 {
                for f in 0..16 {
                    let mut s = 0.0;
                    for ky in 0..4 {
                        for kx in 0..4 {
                            for c in 0..2 {
                                s += grid(c, y * 2 + ky, x * 2 + kx)
                                    * w1[((ky * 4 + kx) * 2 + c) * 16 + f];
                            }
                        }
                    }
                    h1[(y * 7 + x) * 16 + f] = s.max(0.0);
                }
            }
        }
        let mut h2 = vec![0f32; 3 * 3 * 16];
        for y in 0..3 {
            for x in 0..3 {
                for f in 0..16 {
                    let mut s = 0.0;
                    for ky in 0..3 {
                        for kx in 0..3 {
                            for c in 0..16 {
                                s += h1[((y * 2 + ky) * 7 + x * 2 + kx) * 16 + c]
                                    * w2[((ky * 3 + kx) * 16 + c) * 16 + f];
                            }
                        }
                    }
                    h2[(y * 3 + x) * 16 + f] = s.max(0.0);
                }
            }
        }
        for j in 0..32 {
            let s: f32 = (0..144).map(|i| h2[i] * w3[i * 32 + j]).sum();
            assert!(
                (got[j] - s.max(0.0)).abs() < 1e-4,
                "feature {j}: {} vs {}",
                got[j],
                s.max(0.0)
            );
        }
    }
}
