//! Golden pairs: observations and the actions mmrl computes for them, for an engine's
//! runtime to test itself against (`golden.safetensors`: `observations` f32 `[n, obs]`,
//! `actions` f32 `[n, action]`, `near_tie` u8 `[n]`, 1 where the mixture's two largest
//! weights are within 1e-3 and another runtime may play the other component).

use safetensors::tensor::{Dtype, SafeTensors, TensorView};

#[derive(Debug, Clone, PartialEq)]
pub struct GoldenPairs {
    pub observation_size: usize,
    pub action_size: usize,
    pub observations: Vec<f32>,
    pub actions: Vec<f32>,
    pub near_tie: Vec<bool>,
}

impl GoldenPairs {
    pub fn new(observation_size: usize, action_size: usize) -> Self {
        Self {
            observation_size,
            action_size,
            observations: vec![],
            actions: vec![],
            near_tie: vec![],
        }
    }

    pub fn len(&self) -> usize {
        self.near_tie.len()
    }

    pub fn is_empty(&self) -> bool {
        self.near_tie.is_empty()
    }

    pub fn push(&mut self, observation: &[f32], action: &[f32], near_tie: bool) {
        self.observations.extend_from_slice(observation);
        self.actions.extend_from_slice(action);
        self.near_tie.push(near_tie);
    }

    /// Pair `i`: its observation and action.
    pub fn pair(&self, i: usize) -> (&[f32], &[f32]) {
        let (o, a) = (self.observation_size, self.action_size);
        (
            &self.observations[i * o..(i + 1) * o],
            &self.actions[i * a..(i + 1) * a],
        )
    }
}

fn le_bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

pub fn write_golden(pairs: &GoldenPairs) -> Result<Vec<u8>, String> {
    let n = pairs.len();
    let (obs, act) = (le_bytes(&pairs.observations), le_bytes(&pairs.actions));
    let ties: Vec<u8> = pairs.near_tie.iter().map(|&t| u8::from(t)).collect();
    let view = |dtype, shape: Vec<usize>, data| TensorView::new(dtype, shape, data);
    let tensors = [
        (
            "observations",
            view(Dtype::F32, vec![n, pairs.observation_size], &obs),
        ),
        (
            "actions",
            view(Dtype::F32, vec![n, pairs.action_size], &act),
        ),
        ("near_tie", view(Dtype::U8, vec![n], &ties)),
    ];
    let tensors: Vec<(&str, TensorView<'_>)> = tensors
        .into_iter()
        .map(|(name, v)| v.map(|v| (name, v)))
        .collect::<Result<_, _>>()
        .map_err(|e| e.to_string())?;
    safetensors::serialize(tensors, None).map_err(|e| e.to_string())
}

pub fn read_golden(bytes: &[u8]) -> Result<GoldenPairs, String> {
    let file = SafeTensors::deserialize(bytes).map_err(|e| e.to_string())?;
    let floats = |name: &str| -> Result<(Vec<usize>, Vec<f32>), String> {
        let t = file.tensor(name).map_err(|e| format!("{name}: {e}"))?;
        if t.dtype() != Dtype::F32 || t.shape().len() != 2 {
            return Err(format!(
                "{name} is {:?} {:?}, expected F32 [n, size]",
                t.dtype(),
                t.shape()
            ));
        }
        let v = t
            .data()
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes(b.try_into().expect("4")))
            .collect();
        Ok((t.shape().to_vec(), v))
    };
    let (obs_shape, observations) = floats("observations")?;
    let (act_shape, actions) = floats("actions")?;
    let ties = file
        .tensor("near_tie")
        .map_err(|e| format!("near_tie: {e}"))?;
    if obs_shape[0] != act_shape[0] || ties.shape() != [obs_shape[0]] {
        return Err("observations, actions and near_tie differ in length".into());
    }
    Ok(GoldenPairs {
        observation_size: obs_shape[1],
        action_size: act_shape[1],
        observations,
        actions,
        near_tie: ties.data().iter().map(|&b| b != 0).collect(),
    })
}
