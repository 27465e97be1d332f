//! A learned choice among a mixture policy's components (an experiment, `mmrl bench chooser`).
//!
//! A teacher that can judge actions ([`Env::teacher_costs`](super::env::Env::teacher_costs))
//! says what it would pay for each of a policy's component means as the next step. The
//! policy's own weights see only the state and must learn which of their (moving) means is
//! cheap; the scorer here sees the state *and* one proposal, and scores it, so that choosing
//! is comparing the scores of the K proposals:
//!
//! 1. **Data** ([`ChoiceData`]): states the policy visited, each with its K means, the
//!    teacher's cost of each, and which one the policy's weights put first.
//! 2. **Fit** ([`fit_chooser`]): a network of the policy's own shape (encoder and trunk, one
//!    output) scores `[state, proposal]`, to one of two [`ChooserTarget`]s:
//!    - `Cheapest`: a softmax of the K scores is fitted to the teacher's shares (a softmax of
//!      minus cost over `temperature`) by cross-entropy; the best scored is chosen.
//!    - `Hits`: each score is the log-odds that the teacher judges the proposal a hit, fitted
//!      by cross-entropy with the rare hits weighted up to balance the misses; the policy's
//!      likeliest proposal among those judged safe is chosen (a veto: the policy's weights
//!      keep the choice of the way, the scorer only learns what runs into boxes).
//! 3. **Measure**, after every epoch, on held-out states: the share of states whose chosen
//!    proposal the teacher judges a hit, and the cost over the cheapest proposal's (capped),
//!    against the same for the policy's weights.

use burn::optim::GradientsParams;
use burn::prelude::*;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::fmt;

use super::backend;
use super::networks::ActorCritic;
use super::normalizer::{Moments, ObsNormalizer, RunningMeanStd};
use super::rollout::{host, weights_from_costs};
use crate::config::learning::PolicyConfig;
use crate::policy::mixture::likeliest;
use crate::policy::observation::ObservationSpec;

/// A cost at least this high is a hit (the look-ahead's hit cost is far above any way round).
pub const HIT_COST_M: f32 = 500.0;

/// Costs above the cheapest one are capped at this (metres) when averaged: a hit would
/// otherwise outweigh every other difference.
const REGRET_CAP_M: f32 = 20.0;

/// States a policy visited, with the teacher's judgement of its proposals.
#[derive(Debug, Clone)]
pub struct ChoiceData {
    /// The policy's observation layout (its critic's inputs are not kept).
    pub spec: ObservationSpec,
    /// Components per state, and numbers per proposal.
    pub components: usize,
    pub action_size: usize,
    /// Per state: the observation's grid and state, raw (`spec.grid_len() + spec.state`).
    pub obs: Vec<f32>,
    /// Per state: the K proposals, `[K, action_size]`.
    pub proposals: Vec<f32>,
    /// Per state: the teacher's cost of each proposal, `[K]`.
    pub costs: Vec<f32>,
    /// Per state: the log weights the policy gives its proposals, `[K]`.
    pub log_weights: Vec<f32>,
    /// Per state: the proposal the policy's weights put first.
    pub likeliest: Vec<usize>,
    pub held_out: Vec<bool>,
}

impl ChoiceData {
    pub fn new(spec: ObservationSpec, components: usize, action_size: usize) -> Self {
        Self {
            spec,
            components,
            action_size,
            obs: Vec::new(),
            proposals: Vec::new(),
            costs: Vec::new(),
            log_weights: Vec::new(),
            likeliest: Vec::new(),
            held_out: Vec::new(),
        }
    }

    pub fn len(&self) -> usize {
        self.likeliest.len()
    }

    pub fn is_empty(&self) -> bool {
        self.likeliest.is_empty()
    }

    /// The numbers of an observation the scorer reads: its grid and state.
    pub fn seen(&self) -> usize {
        self.spec.grid_len() + self.spec.state
    }

    /// Adds one state: its observation (the policy's, whole), proposals, their costs and the
    /// policy's log weights of them.
    pub fn push(
        &mut self,
        obs: &[f32],
        proposals: &[f32],
        costs: &[f32],
        log_weights: &[f32],
        held_out: bool,
    ) {
        self.obs.extend_from_slice(&obs[..self.seen()]);
        self.proposals.extend_from_slice(proposals);
        self.costs.extend_from_slice(costs);
        self.log_weights.extend_from_slice(log_weights);
        self.likeliest.push(likeliest(log_weights));
        self.held_out.push(held_out);
    }
}

/// What the scorer learns, and so how it chooses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ChooserTarget {
    /// The teacher's shares among the proposals: it chooses the best scored.
    Cheapest,
    /// Whether the teacher judges each proposal a hit: it vetoes those, and the policy's
    /// weights choose among the rest.
    Hits,
}

/// How to fit.
#[derive(Debug, Clone, Serialize)]
pub struct ChooserOptions {
    pub target: ChooserTarget,
    pub epochs: usize,
    /// States per gradient step (each is K scorer rows).
    pub minibatch_size: usize,
    pub learning_rate: f64,
    /// Of the teacher's shares (metres).
    pub temperature: f32,
    pub seed: u64,
}

impl Default for ChooserOptions {
    fn default() -> Self {
        Self {
            target: ChooserTarget::Cheapest,
            epochs: 10,
            minibatch_size: 128,
            learning_rate: 1e-3,
            temperature: 0.3,
            seed: 1,
        }
    }
}

/// How well a way of choosing picks among the proposals of held-out states.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct ChoiceQuality {
    /// Share of states whose chosen proposal the teacher judges a hit.
    pub hit_share: f64,
    /// Mean cost of the chosen proposal over the cheapest one's (m, each capped).
    pub regret_m: f64,
    /// Share of states where the cheapest proposal is chosen.
    pub cheapest_share: f64,
}

/// How well a hit scorer tells hits apart on held-out proposals (a proposal is flagged when
/// its odds of a hit are above even).
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct HitQuality {
    /// Share of the hits it flags.
    pub recall: f64,
    /// Share of its flags that are hits.
    pub precision: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct ChooserEpoch {
    pub epoch: usize,
    pub train_cross_entropy: f64,
    pub held_out: ChoiceQuality,
    /// `Hits` target only.
    pub hits: Option<HitQuality>,
}

#[derive(Debug, Clone, Serialize)]
pub struct ChooserReport {
    pub options: ChooserOptions,
    pub train_states: usize,
    pub held_out_states: usize,
    /// The policy's weights on the held-out states, and a choice of the cheapest (0 regret).
    pub likeliest: ChoiceQuality,
    pub cheapest_hit_share: f64,
    /// Share of the training proposals that are hits, and the weight each of those has in
    /// the `Hits` fit (misses 1).
    pub hit_row_share: f64,
    pub hit_weight: f32,
    pub epochs: Vec<ChooserEpoch>,
    pub fit_s: f64,
}

impl fmt::Display for ChooserReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let q = |q: &ChoiceQuality| {
            format!(
                "hits {:.3}, regret {:.2} m, cheapest {:.3}",
                q.hit_share, q.regret_m, q.cheapest_share
            )
        };
        writeln!(
            f,
            "{} training and {} held-out states; held out, the policy's weights: {}; the cheapest: hits {:.3}",
            self.train_states,
            self.held_out_states,
            q(&self.likeliest),
            self.cheapest_hit_share
        )?;
        for e in &self.epochs {
            let hits = e.hits.map_or(String::new(), |h| {
                format!(
                    "; hits flagged {:.3}, flags right {:.3}",
                    h.recall, h.precision
                )
            });
            writeln!(
                f,
                "epoch {:>3}: train cross-entropy {:.4}; held out, the chooser: {}{hits}",
                e.epoch,
                e.train_cross_entropy,
                q(&e.held_out)
            )?;
        }
        write!(f, "fitted in {:.1} s", self.fit_s)
    }
}

/// A fitted scorer of `[state, proposal]`.
pub struct Chooser {
    model: ActorCritic,
    target: ChooserTarget,
    norm: ObsNormalizer,
    seen: usize,
    components: usize,
    action_size: usize,
    rows: Vec<f32>,
}

impl Chooser {
    /// The proposal (index into the K of `proposals`, `[K, action_size]`) it chooses in the
    /// state of observation `obs` (the policy's, whole), where the policy gives the
    /// proposals `log_weights`.
    pub fn choose(&mut self, obs: &[f32], proposals: &[f32], log_weights: &[f32]) -> usize {
        let (k, seen, ad) = (self.components, self.seen, self.action_size);
        let mut rows = std::mem::take(&mut self.rows);
        rows.resize(k * (seen + ad), 0.0);
        for (c, row) in rows.chunks_exact_mut(seen + ad).enumerate() {
            self.norm.normalize(&obs[..seen], &mut row[..seen]);
            row[seen..].copy_from_slice(&proposals[c * ad..][..ad]);
        }
        let scores = self.scores(&rows, k);
        self.rows = rows;
        pick(self.target, &scores, log_weights)
    }

    fn scores(&self, rows: &[f32], n: usize) -> Vec<f32> {
        let width = self.seen + self.action_size;
        let x = Tensor::<2>::from_data(
            TensorData::new(rows.to_vec(), [n, width]),
            &backend::device(),
        );
        host(self.model.policy.heads(x).0)
    }
}

/// The proposal chosen by a scorer's `scores` of them: the best scored, or, when they are the
/// log-odds of hits, the likeliest by the policy's `log_weights` of those judged safe (of
/// none, the least likely hit).
fn pick(target: ChooserTarget, scores: &[f32], log_weights: &[f32]) -> usize {
    match target {
        ChooserTarget::Cheapest => likeliest(scores),
        ChooserTarget::Hits => {
            let safe = (0..scores.len())
                .filter(|&c| scores[c] < 0.0)
                .max_by(|&a, &b| log_weights[a].total_cmp(&log_weights[b]));
            safe.unwrap_or_else(|| {
                let odds: Vec<f32> = scores.iter().map(|s| -s).collect();
                likeliest(&odds)
            })
        }
    }
}

/// The most a rare hit weighs against a miss in the `Hits` fit.
const MAX_HIT_WEIGHT: f32 = 50.0;

/// Fits a scorer of `data`'s proposals with the network shape of `policy`.
pub fn fit_chooser(
    data: &ChoiceData,
    policy: &PolicyConfig,
    opts: &ChooserOptions,
) -> Result<(Chooser, ChooserReport), String> {
    let start = std::time::Instant::now();
    let (k, ad, seen) = (data.components, data.action_size, data.seen());
    let (train, held_out): (Vec<usize>, Vec<usize>) =
        (0..data.len()).partition(|&i| !data.held_out[i]);
    if train.is_empty() || held_out.is_empty() {
        return Err(format!(
            "{} states gave {} training and {} held-out states: collect more",
            data.len(),
            train.len(),
            held_out.len()
        ));
    }
    // The state part normalized by all collected states' statistics; proposals are the
    // policy's normalized query numbers already.
    let grid = data.spec.grid_len();
    let mut moments = Moments::new(data.spec.state);
    for row in data.obs.chunks(seen) {
        moments.push(&row[grid..]);
    }
    let mut stats = RunningMeanStd::new(data.spec.state);
    stats.update(&moments);
    let norm = ObsNormalizer::from_stats(true, grid, stats);
    let mut obs = vec![0f32; data.obs.len()];
    for (raw, out) in data.obs.chunks(seen).zip(obs.chunks_mut(seen)) {
        norm.normalize(raw, out);
    }
    let scorer_spec = ObservationSpec {
        state: data.spec.state + ad,
        grid: data.spec.grid,
        critic: 0,
    };
    let scorer = PolicyConfig {
        mixture_components: 1,
        ..policy.clone()
    };
    let mut model = scorer
        .init(scorer_spec, 1, opts.seed, &backend::train_device())
        .map_err(|e| e.to_string())?;
    let mut optim = burn::optim::AdamConfig::new().with_epsilon(1e-5).init();
    let width = seen + ad;
    let is_hit = |cost: f32| (cost >= HIT_COST_M) as u8 as f32;
    let train_hits: f32 = train
        .iter()
        .flat_map(|&s| &data.costs[s * k..(s + 1) * k])
        .map(|&c| is_hit(c))
        .sum();
    let hit_row_share = train_hits as f64 / (train.len() * k) as f64;
    let hit_weight =
        ((train.len() * k) as f32 / train_hits.max(1.0) - 1.0).clamp(1.0, MAX_HIT_WEIGHT);
    // The scorer rows of states `states` and what they learn: the teacher's shares of each
    // state's proposals, or whether each is a hit.
    let batch = |states: &[usize]| {
        let mut rows = Vec::with_capacity(states.len() * k * width);
        let mut targets = Vec::with_capacity(states.len() * k);
        for &s in states {
            for c in 0..k {
                rows.extend_from_slice(&obs[s * seen..(s + 1) * seen]);
                rows.extend_from_slice(&data.proposals[(s * k + c) * ad..][..ad]);
            }
            let costs = &data.costs[s * k..(s + 1) * k];
            match opts.target {
                ChooserTarget::Cheapest => {
                    let mut share = costs.to_vec();
                    weights_from_costs(&mut share, opts.temperature);
                    targets.extend_from_slice(&share);
                }
                ChooserTarget::Hits => targets.extend(costs.iter().map(|&c| is_hit(c))),
            }
        }
        (rows, targets)
    };
    // How good the picks `pick(j, s)` are on held-out state `s`, the `j`-th held out.
    let quality = |pick: &dyn Fn(usize, usize) -> usize| {
        let mut q = ChoiceQuality::default();
        for (j, &s) in held_out.iter().enumerate() {
            let costs = &data.costs[s * k..(s + 1) * k];
            let least = costs.iter().copied().fold(f32::INFINITY, f32::min);
            let c = pick(j, s);
            q.hit_share += (costs[c] >= HIT_COST_M) as u8 as f64;
            q.regret_m += (costs[c] - least).min(REGRET_CAP_M) as f64;
            q.cheapest_share += (costs[c] == least) as u8 as f64;
        }
        let n = held_out.len() as f64;
        ChoiceQuality {
            hit_share: q.hit_share / n,
            regret_m: q.regret_m / n,
            cheapest_share: q.cheapest_share / n,
        }
    };
    let by_weights = quality(&|_, s| data.likeliest[s]);
    let cheapest_hit_share = held_out
        .iter()
        .filter(|&&s| {
            data.costs[s * k..(s + 1) * k]
                .iter()
                .all(|&c| c >= HIT_COST_M)
        })
        .count() as f64
        / held_out.len() as f64;
    let held_out_scores = |model: &ActorCritic| {
        let valid = model.valid();
        let mut scores = Vec::with_capacity(held_out.len() * k);
        for chunk in held_out.chunks(256) {
            let (rows, _) = batch(chunk);
            let x = Tensor::<2>::from_data(
                TensorData::new(rows, [chunk.len() * k, width]),
                &backend::device(),
            );
            scores.extend(host(valid.policy.heads(x).0));
        }
        scores
    };
    let device = backend::train_device();
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed ^ 0xC405E);
    let mut order = train.clone();
    let mut epochs = Vec::with_capacity(opts.epochs);
    for epoch in 1..=opts.epochs {
        order.shuffle(&mut rng);
        let (mut sum, mut steps) = (0.0, 0);
        for states in order.chunks(opts.minibatch_size) {
            let n = states.len();
            let (rows, targets) = batch(states);
            let x = Tensor::<2>::from_data(TensorData::new(rows, [n * k, width]), &device);
            let targets = Tensor::<2>::from_data(TensorData::new(targets, [n, k]), &device);
            let scores = model.policy.heads(x).0.reshape([n, k]);
            let loss = match opts.target {
                ChooserTarget::Cheapest => {
                    let log_p = burn::tensor::activation::log_softmax(scores, 1);
                    -(log_p * targets).sum() / n as f32
                }
                ChooserTarget::Hits => {
                    use burn::tensor::activation::log_sigmoid;
                    let hit = log_sigmoid(scores.clone()) * targets.clone() * hit_weight;
                    let miss = log_sigmoid(-scores) * (-targets + 1.0);
                    -(hit + miss).sum() / n as f32
                }
            };
            sum += host(loss.clone().detach().reshape([1, 1]))[0] as f64;
            steps += 1;
            let grads = GradientsParams::from_grads(loss.backward(), &model);
            model = optim.step(opts.learning_rate, model, grads);
        }
        let scores = held_out_scores(&model);
        let hits = (opts.target == ChooserTarget::Hits).then(|| {
            let rows = held_out
                .iter()
                .flat_map(|&s| &data.costs[s * k..(s + 1) * k]);
            let (mut flagged_hits, mut hits, mut flags) = (0usize, 0usize, 0usize);
            for (&cost, &score) in rows.zip(&scores) {
                let (hit, flag) = (cost >= HIT_COST_M, score >= 0.0);
                flagged_hits += (hit && flag) as usize;
                hits += hit as usize;
                flags += flag as usize;
            }
            HitQuality {
                recall: flagged_hits as f64 / hits.max(1) as f64,
                precision: flagged_hits as f64 / flags.max(1) as f64,
            }
        });
        let weights = |s: usize| &data.log_weights[s * k..(s + 1) * k];
        epochs.push(ChooserEpoch {
            epoch,
            train_cross_entropy: sum / steps.max(1) as f64,
            held_out: quality(&|j, s| pick(opts.target, &scores[j * k..(j + 1) * k], weights(s))),
            hits,
        });
    }
    let chooser = Chooser {
        model: model.valid(),
        target: opts.target,
        norm,
        seen,
        components: k,
        action_size: ad,
        rows: Vec::new(),
    };
    let report = ChooserReport {
        options: opts.clone(),
        train_states: train.len(),
        held_out_states: held_out.len(),
        likeliest: by_weights,
        cheapest_hit_share,
        hit_row_share,
        hit_weight,
        epochs,
        fit_s: start.elapsed().as_secs_f64(),
    };
    Ok((chooser, report))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_chooser_learns_to_pick_the_proposal_the_teacher_finds_cheapest() {
        // The teacher pays the distance between a proposal's number and the state's first
        // number: the weights' pick (always the first) is a quarter right by chance.
        let spec = ObservationSpec {
            state: 2,
            grid: None,
            critic: 0,
        };
        let (k, mut data) = (4, ChoiceData::new(spec, 4, 1));
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for i in 0..4000 {
            use rand::Rng;
            let obs = [
                rng.random_range(-1.0f32..1.0),
                rng.random_range(-1.0f32..1.0),
            ];
            let proposals: Vec<f32> = (0..k).map(|_| rng.random_range(-1.0f32..1.0)).collect();
            let costs: Vec<f32> = proposals
                .iter()
                .map(|p| 10.0 * (p - obs[0]).abs())
                .collect();
            data.push(
                &obs,
                &proposals,
                &costs,
                &[0.0, -1.0, -1.0, -1.0],
                i % 5 == 0,
            );
        }
        let policy = PolicyConfig {
            hidden_sizes: vec![32, 32],
            ..PolicyConfig::default()
        };
        let opts = ChooserOptions {
            epochs: 15,
            minibatch_size: 64,
            learning_rate: 3e-3,
            temperature: 1.0,
            seed: 1,
            target: ChooserTarget::Cheapest,
        };
        let (mut chooser, report) = fit_chooser(&data, &policy, &opts).unwrap();
        let last = report.epochs.last().unwrap().held_out;
        assert!(report.likeliest.cheapest_share < 0.35, "{report}");
        assert!(last.cheapest_share > 0.8, "{report}");
        // Played: of proposals 0.9, -0.5 and 0.1 in a state whose number is -0.4.
        assert_eq!(
            chooser.choose(&[-0.4, 0.0], &[0.9, -0.5, 0.1, 0.8], &[0.0; 4]),
            1
        );
    }
}
