//! A trained policy as plain arrays: the deterministic action written out as loops, and the
//! same network as an ONNX graph. The runtime plays with the first; engines that run ONNX
//! themselves load the second. Both read the same numbers, so both give the same actions.
//!
//! Layouts are ONNX's: a dense weight is `[inputs, outputs]` (`x W + b`), a convolution's
//! `[out_channels, in_channels, k, k]`, and the encoder's dense layer reads its input in the
//! order ONNX flattens `[channels, y, x]`.

use crate::policy::fast_tanh::fast_tanh;
use crate::policy::mixture::likeliest;
use crate::policy::onnx::{
    decode_model, encode_model, int_attribute, ints_attribute, GraphBuilder, FLOAT,
};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// `x W + b` with `W` `[inputs, outputs]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Dense {
    pub inputs: usize,
    pub outputs: usize,
    pub weight: Vec<f32>,
    pub bias: Vec<f32>,
}

/// A "valid" (unpadded) 2-D convolution, `weight` `[out, in, k, k]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Conv {
    pub in_channels: usize,
    pub out_channels: usize,
    pub kernel: usize,
    pub stride: usize,
    pub weight: Vec<f32>,
    pub bias: Vec<f32>,
    /// `weight` as `[in * k * k, out]`: one patch times it gives every filter at once, an
    /// inner loop over the filters that vectorizes.
    by_patch: Vec<f32>,
    patch: Vec<f32>,
    sums: Vec<f32>,
}

/// The sensor grid's encoder: conv -> ReLU -> conv -> ReLU -> flatten -> dense -> ReLU.
#[derive(Debug, Clone, PartialEq)]
pub struct Encoder {
    /// `[channels, height, width]` of the grid at the start of the observation.
    pub grid: [usize; 3],
    pub conv1: Conv,
    pub conv2: Conv,
    pub dense: Dense,
}

/// What a policy file holds, beside its weights (the manifest's `policy`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyLayout {
    /// `[channels, height, width]` of the sensor grid that starts the observation, if any.
    pub grid: Option<[usize; 3]>,
    /// Numbers of the state after the grid.
    pub state: usize,
    pub action: usize,
    /// Mixture components (1: a single Gaussian).
    pub components: usize,
    pub hidden: Vec<usize>,
    /// `"tanh"` or `"relu"`.
    pub activation: String,
    /// `[filters, kernel, stride]` of each convolution, and the dense width.
    pub conv1: Option<[usize; 3]>,
    pub conv2: Option<[usize; 3]>,
    pub encoder_dense: Option<usize>,
}

/// The state's normalization: `clamp((x - mean) * inv_std, -clip, clip)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Scaling {
    pub mean: Vec<f32>,
    pub inv_std: Vec<f32>,
    /// `None`: no clip (normalization was off in training: mean 0, inv_std 1).
    pub clip: Option<f32>,
}

/// The deterministic policy: normalization, the optional encoder, the trunk, the heads.
#[derive(Debug, Clone, PartialEq)]
pub struct PolicyNet {
    pub scaling: Scaling,
    pub encoder: Option<Encoder>,
    pub trunk: Vec<Dense>,
    pub tanh: bool,
    /// `[width, K * action]`, component-major.
    pub mean: Dense,
    /// `[width, K]`: the mixture's logits (absent for a single Gaussian).
    pub mode_logits: Option<Dense>,
    scratch: Scratch,
}

#[derive(Debug, Clone, PartialEq, Default)]
struct Scratch {
    a: Vec<f32>,
    b: Vec<f32>,
    heads: Vec<f32>,
    logits: Vec<f32>,
}

impl Dense {
    /// `out = x W + b`.
    fn forward(&self, x: &[f32], out: &mut Vec<f32>) {
        out.clear();
        out.extend_from_slice(&self.bias);
        for (i, &xi) in x.iter().enumerate() {
            let row = &self.weight[i * self.outputs..(i + 1) * self.outputs];
            for (o, w) in out.iter_mut().zip(row) {
                *o += xi * w;
            }
        }
    }
}

impl Conv {
    pub fn new(
        in_channels: usize,
        out_channels: usize,
        kernel: usize,
        stride: usize,
        weight: Vec<f32>,
        bias: Vec<f32>,
    ) -> Self {
        let taps = in_channels * kernel * kernel;
        let mut by_patch = vec![0.0; weight.len()];
        for f in 0..out_channels {
            for i in 0..taps {
                by_patch[i * out_channels + f] = weight[f * taps + i];
            }
        }
        Self {
            in_channels,
            out_channels,
            kernel,
            stride,
            weight,
            bias,
            by_patch,
            patch: Vec::with_capacity(taps),
            sums: vec![0.0; out_channels],
        }
    }

    /// `[in, h, w]` -> `[out, oh, ow]`, then ReLU; returns `(oh, ow)`.
    fn forward_relu(
        &mut self,
        x: &[f32],
        h: usize,
        w: usize,
        out: &mut Vec<f32>,
    ) -> (usize, usize) {
        let (k, s, f) = (self.kernel, self.stride, self.out_channels);
        let (oh, ow) = ((h - k) / s + 1, (w - k) / s + 1);
        out.clear();
        out.resize(f * oh * ow, 0.0);
        for y in 0..oh {
            for xo in 0..ow {
                // The patch under this output, in the weight's (channel, ky, kx) order.
                self.patch.clear();
                for c in 0..self.in_channels {
                    for ky in 0..k {
                        let row = (c * h + y * s + ky) * w + xo * s;
                        self.patch.extend_from_slice(&x[row..row + k]);
                    }
                }
                let sums = &mut self.sums;
                sums.copy_from_slice(&self.bias);
                for (i, &p) in self.patch.iter().enumerate() {
                    for (acc, wv) in sums.iter_mut().zip(&self.by_patch[i * f..(i + 1) * f]) {
                        *acc += p * wv;
                    }
                }
                for (filter, v) in sums.iter().enumerate() {
                    out[(filter * oh + y) * ow + xo] = v.max(0.0);
                }
            }
        }
        (oh, ow)
    }
}

impl PolicyNet {
    pub fn new(
        scaling: Scaling,
        encoder: Option<Encoder>,
        trunk: Vec<Dense>,
        tanh: bool,
        mean: Dense,
        mode_logits: Option<Dense>,
    ) -> Self {
        Self {
            scaling,
            encoder,
            trunk,
            tanh,
            mean,
            mode_logits,
            scratch: Scratch::default(),
        }
    }

    fn grid_len(&self) -> usize {
        self.encoder.as_ref().map_or(0, |e| e.grid.iter().product())
    }

    /// Numbers of the state after the grid.
    pub fn state_len(&self) -> usize {
        self.scaling.mean.len()
    }

    /// The observation it reads: the grid, then the state.
    pub fn observation_size(&self) -> usize {
        self.grid_len() + self.state_len()
    }

    pub fn action_size(&self) -> usize {
        self.mean.outputs / self.components()
    }

    pub fn components(&self) -> usize {
        self.mode_logits.as_ref().map_or(1, |l| l.outputs)
    }

    /// The deterministic action for the raw observation `obs` (grid, then state; anything
    /// after is not read): the mean, or of a mixture the most probable component's mean.
    pub fn act(&mut self, obs: &[f32], action: &mut [f32]) {
        let grid = self.grid_len();
        let mut s = std::mem::take(&mut self.scratch);
        s.a.clear();
        if let Some(enc) = &mut self.encoder {
            let [_, h, w] = enc.grid;
            let (h1, w1) = enc.conv1.forward_relu(&obs[..grid], h, w, &mut s.b);
            enc.conv2.forward_relu(&s.b, h1, w1, &mut s.heads);
            enc.dense.forward(&s.heads, &mut s.b);
            s.a.extend(s.b.iter().map(|v| v.max(0.0)));
        }
        let state = &obs[grid..grid + self.state_len()];
        let Scaling {
            mean,
            inv_std,
            clip,
        } = &self.scaling;
        let clip = clip.unwrap_or(f32::MAX);
        for ((x, m), k) in state.iter().zip(mean).zip(inv_std) {
            s.a.push(((x - m) * k).clamp(-clip, clip));
        }
        for layer in &self.trunk {
            layer.forward(&s.a, &mut s.b);
            for v in &mut s.b {
                *v = if self.tanh { fast_tanh(*v) } else { v.max(0.0) };
            }
            std::mem::swap(&mut s.a, &mut s.b);
        }
        self.mean.forward(&s.a, &mut s.heads);
        let best = match &self.mode_logits {
            Some(l) => {
                l.forward(&s.a, &mut s.logits);
                likeliest(&s.logits)
            }
            None => 0,
        };
        let a = action.len();
        action.copy_from_slice(&s.heads[best * a..(best + 1) * a]);
        self.scratch = s;
    }

    /// The mixture's logits for the last [`Self::act`] (empty for a single Gaussian).
    pub fn last_logits(&self) -> &[f32] {
        &self.scratch.logits
    }

    /// Every component's mean for the last [`Self::act`] (component-major, `components() *
    /// action_size()`), for a caller that chooses among them itself.
    pub fn last_means(&self) -> &[f32] {
        &self.scratch.heads
    }

    /// What the policy file holds beside its weights.
    pub fn layout(&self) -> PolicyLayout {
        let conv = |c: &Conv| [c.out_channels, c.kernel, c.stride];
        PolicyLayout {
            grid: self.encoder.as_ref().map(|e| e.grid),
            state: self.state_len(),
            action: self.action_size(),
            components: self.components(),
            hidden: self.trunk.iter().map(|l| l.outputs).collect(),
            activation: if self.tanh { "tanh" } else { "relu" }.into(),
            conv1: self.encoder.as_ref().map(|e| conv(&e.conv1)),
            conv2: self.encoder.as_ref().map(|e| conv(&e.conv2)),
            encoder_dense: self.encoder.as_ref().map(|e| e.dense.outputs),
        }
    }
}

/// Names of the initializers the graph and the runtime share.
fn dense_names(prefix: &str) -> (String, String) {
    (format!("{prefix}.weight"), format!("{prefix}.bias"))
}

impl PolicyNet {
    /// The policy as an ONNX model (opset 15): input `obs` `[N, grid + state]` (raw, as the
    /// task writes it), output `action` `[N, action]`; `metadata` goes into its properties.
    pub fn to_onnx(&self, metadata: &[(&str, &str)]) -> Vec<u8> {
        let mut g = GraphBuilder::new("mmrl_policy");
        let (grid, state) = (self.grid_len() as i64, self.state_len() as i64);
        g.input("obs", &[None, Some(grid + state)]);
        let axis1 = g.ints("axis_1", &[1]);
        let (from, to) = (
            g.ints("state_start", &[grid]),
            g.ints("state_end", &[grid + state]),
        );
        let raw_state = g.node("Slice", &["obs", &from, &to, &axis1], &[]);
        let mean = g.constant("norm.mean", &[state], self.scaling.mean.clone());
        let inv_std = g.constant("norm.inv_std", &[state], self.scaling.inv_std.clone());
        let centred = g.node("Sub", &[&raw_state, &mean], &[]);
        let mut x = g.node("Mul", &[&centred, &inv_std], &[]);
        if let Some(clip) = self.scaling.clip {
            let lo = g.constant("norm.min", &[], vec![-clip]);
            let hi = g.constant("norm.max", &[], vec![clip]);
            x = g.node("Clip", &[&x, &lo, &hi], &[]);
        }
        if let Some(enc) = &self.encoder {
            let features = encoder_graph(&mut g, enc, &axis1);
            x = g.node("Concat", &[&features, &x], &[int_attribute("axis", 1)]);
        }
        for (i, layer) in self.trunk.iter().enumerate() {
            x = dense_graph_from(&mut g, &x, layer, &format!("trunk.{i}"));
            x = g.node(if self.tanh { "Tanh" } else { "Relu" }, &[&x], &[]);
        }
        let means = dense_graph_from(&mut g, &x, &self.mean, "mean");
        let a = self.action_size() as i64;
        let action = match &self.mode_logits {
            None => means,
            Some(logits) => {
                let k = self.components() as i64;
                let logits = dense_graph_from(&mut g, &x, logits, "mode_logits");
                let best = g.node(
                    "ArgMax",
                    &[&logits],
                    &[int_attribute("axis", 1), int_attribute("keepdims", 1)],
                );
                let axis2 = g.ints("axis_2", &[2]);
                let best = g.node("Unsqueeze", &[&best, &axis2], &[]);
                let row = g.ints("row_shape", &[1, 1, a]);
                let best = g.node("Expand", &[&best, &row], &[]);
                let by_component = g.ints("means_shape", &[-1, k, a]);
                let means = g.node("Reshape", &[&means, &by_component], &[]);
                let chosen = g.node(
                    "GatherElements",
                    &[&means, &best],
                    &[int_attribute("axis", 1)],
                );
                let flat = g.ints("action_shape", &[-1, a]);
                g.node("Reshape", &[&chosen, &flat], &[])
            }
        };
        g.output(&action, "action", &[None, Some(a)]);
        encode_model(g.finish(), metadata)
    }

    /// Reads the weights of a model [`Self::to_onnx`] wrote, checking them against `layout`.
    pub fn from_onnx(bytes: &[u8], layout: &PolicyLayout) -> Result<Self, String> {
        let model = decode_model(bytes)?;
        let graph = model.graph.ok_or("the model has no graph")?;
        let mut tensors: HashMap<String, (Vec<i64>, Vec<f32>)> = graph
            .initializer
            .into_iter()
            .filter(|t| t.data_type == FLOAT)
            .map(|t| (t.name, (t.dims, t.float_data)))
            .collect();
        let mut take = |name: &str, dims: &[usize]| -> Result<Vec<f32>, String> {
            let (have, data) = tensors
                .remove(name)
                .ok_or_else(|| format!("the weights {name} are missing"))?;
            let want: Vec<i64> = dims.iter().map(|&d| d as i64).collect();
            if have != want || data.len() != dims.iter().product::<usize>() {
                return Err(format!(
                    "the weights {name} are {have:?}, the layout says {want:?}"
                ));
            }
            Ok(data)
        };
        read_policy(&mut take, layout)
    }
}

/// Hands out the weights named `name`, checked to have the dimensions `dims`.
type TakeWeights<'a> = dyn FnMut(&str, &[usize]) -> Result<Vec<f32>, String> + 'a;

/// The network `layout` describes, its weights from `take(name, dims)`.
fn read_policy(take: &mut TakeWeights<'_>, layout: &PolicyLayout) -> Result<PolicyNet, String> {
    let state = layout.state;
    let scaling = Scaling {
        mean: take("norm.mean", &[state])?,
        inv_std: take("norm.inv_std", &[state])?,
        clip: take("norm.max", &[]).ok().map(|v| v[0]),
    };
    let encoder = match (
        layout.grid,
        layout.conv1,
        layout.conv2,
        layout.encoder_dense,
    ) {
        (None, ..) => None,
        (Some(grid), Some(c1), Some(c2), Some(width)) => {
            let [c, h, w] = grid;
            let mut conv = |name: &str, inputs: usize, [filters, k, s]: [usize; 3]| {
                let weight = take(&format!("encoder.{name}.weight"), &[filters, inputs, k, k])?;
                let bias = take(&format!("encoder.{name}.bias"), &[filters])?;
                Ok::<_, String>(Conv::new(inputs, filters, k, s, weight, bias))
            };
            let conv1 = conv("conv1", c, c1)?;
            let conv2 = conv("conv2", c1[0], c2)?;
            let side = |n: usize, [_, k, s]: [usize; 3]| n.checked_sub(k).map(|d| d / s + 1);
            let (oh, ow) = side(h, c1)
                .and_then(|h| side(h, c2))
                .zip(side(w, c1).and_then(|w| side(w, c2)))
                .ok_or("the layout's convolutions do not fit its grid")?;
            let inputs = c2[0] * oh * ow;
            let (wn, bn) = dense_names("encoder.dense");
            let dense = Dense {
                inputs,
                outputs: width,
                weight: take(&wn, &[inputs, width])?,
                bias: take(&bn, &[width])?,
            };
            Some(Encoder {
                grid,
                conv1,
                conv2,
                dense,
            })
        }
        _ => return Err("the layout has a grid but no encoder".into()),
    };
    let mut width = encoder.as_ref().map_or(0, |e| e.dense.outputs) + state;
    let mut read_dense = |prefix: &str, inputs: usize, outputs: usize| -> Result<Dense, String> {
        let (w, b) = dense_names(prefix);
        Ok(Dense {
            inputs,
            outputs,
            weight: take(&w, &[inputs, outputs])?,
            bias: take(&b, &[outputs])?,
        })
    };
    let mut trunk = Vec::with_capacity(layout.hidden.len());
    for (i, &h) in layout.hidden.iter().enumerate() {
        trunk.push(read_dense(&format!("trunk.{i}"), width, h)?);
        width = h;
    }
    let k = layout.components;
    let mean = read_dense("mean", width, k * layout.action)?;
    let mode_logits = if k > 1 {
        Some(read_dense("mode_logits", width, k)?)
    } else {
        None
    };
    let tanh = match layout.activation.as_str() {
        "tanh" => true,
        "relu" => false,
        other => return Err(format!("unknown activation {other:?}")),
    };
    Ok(PolicyNet::new(
        scaling,
        encoder,
        trunk,
        tanh,
        mean,
        mode_logits,
    ))
}

/// `x W + b` of the layer named `prefix`, on the graph's current value `x`.
fn dense_graph_from(g: &mut GraphBuilder, x: &str, layer: &Dense, prefix: &str) -> String {
    let (w, b) = dense_names(prefix);
    let (i, o) = (layer.inputs as i64, layer.outputs as i64);
    let w = g.constant(&w, &[i, o], layer.weight.clone());
    let b = g.constant(&b, &[o], layer.bias.clone());
    let xw = g.node("MatMul", &[x, &w], &[]);
    g.node("Add", &[&xw, &b], &[])
}

/// The encoder on the grid that starts `obs`; returns its features' value.
fn encoder_graph(g: &mut GraphBuilder, enc: &Encoder, axis1: &str) -> String {
    let [c, h, w] = enc.grid.map(|d| d as i64);
    let (from, to) = (g.ints("grid_start", &[0]), g.ints("grid_end", &[c * h * w]));
    let flat = g.node("Slice", &["obs", &from, &to, axis1], &[]);
    let shape = g.ints("grid_shape", &[-1, c, h, w]);
    let mut x = g.node("Reshape", &[&flat, &shape], &[]);
    for (name, conv) in [("conv1", &enc.conv1), ("conv2", &enc.conv2)] {
        let (f, i, k, s) = (
            conv.out_channels as i64,
            conv.in_channels as i64,
            conv.kernel as i64,
            conv.stride as i64,
        );
        let weight = g.constant(
            &format!("encoder.{name}.weight"),
            &[f, i, k, k],
            conv.weight.clone(),
        );
        let bias = g.constant(&format!("encoder.{name}.bias"), &[f], conv.bias.clone());
        let attributes = [
            ints_attribute("kernel_shape", &[k, k]),
            ints_attribute("strides", &[s, s]),
        ];
        let y = g.node("Conv", &[&x, &weight, &bias], &attributes);
        x = g.node("Relu", &[&y], &[]);
    }
    let flat = g.node("Flatten", &[&x], &[int_attribute("axis", 1)]);
    let dense = dense_graph_from(g, &flat, &enc.dense, "encoder.dense");
    g.node("Relu", &[&dense], &[])
}
