//! `[play]`: how a trained mixture policy's proposals become the query a game plays.
//!
//! A mixture policy proposes one query per component each control step. Played alone, the
//! likeliest is taken. A game knows every box, so it can also play the proposal the
//! look-ahead planner of `[scripted]` (the obstacle policy's teacher) would pay least for:
//! each proposal is played for one control step on a copy of the character, then carried on
//! against the boxes' predicted motion, and priced in metres of way to the goal, a hit far
//! above any way round. The policy still writes every number of the query; the look-ahead
//! only picks among its proposals (1.3 ms a decision for 8 of them, against 0.04 ms for the
//! policy).
//!
//! ```
//! use mmrl::tasks::play::{PlayChoice, PlayConfig, ProposalChooser};
//! use mmrl::tasks::scripted::ScriptedConfig;
//! let play = PlayConfig { choice: PlayChoice::Likeliest, ..PlayConfig::default() };
//! let chooser = ProposalChooser::new(&play, &ScriptedConfig::default(), 2);
//! assert!(!chooser.looks_ahead());
//! ```

use super::scripted::{ScriptedConfig, Sight};
use super::task_env::TaskEnv;
use super::{TaskConfig, TaskKind};
use crate::policy::mixture::likeliest;
use crate::validate::{check_ranges, ConfigError, Range};
use serde::{Deserialize, Serialize};

/// `play.choice`: which of a mixture policy's proposals is played.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum PlayChoice {
    /// The policy's own: the proposal of the largest weight.
    Likeliest,
    /// The proposal the `[scripted]` look-ahead planner, seeing every box the game has, would
    /// pay least for as the next step (the obstacle task with `scripted.lookahead_steps` > 0).
    Lookahead,
}

/// `[play]`: how `mmrl eval`, `mmrl serve`, `mmrl bench live` and the runtime play a policy.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlayConfig {
    pub choice: PlayChoice,
    /// `lookahead`: metres of room from the boxes the look-ahead prices (a soft cost, as the
    /// teacher's `scripted.seeing_margin_m`, which teaches with more room than a choice
    /// among finished proposals needs).
    pub lookahead_margin_m: f32,
    /// `lookahead`: metres a proposal pays whose next step, played on the database, stands,
    /// beyond the look-ahead's walk of the goal (as `scripted.standing_cost_m`, which the
    /// teacher keeps at 0): where waiting and walking on reach the goal about as soon, the
    /// character walks on.
    pub standing_cost_m: f32,
}

impl Default for PlayConfig {
    fn default() -> Self {
        Self {
            choice: PlayChoice::Likeliest,
            lookahead_margin_m: 0.0,
            standing_cost_m: 0.0,
        }
    }
}

/// `[play]`'s ranges (see [`Range`]).
pub const RANGES: &[Range] = &[
    Range::closed("lookahead_margin_m", 0.0, 2.0),
    Range::closed("standing_cost_m", 0.0, 10.0),
];

/// Whether a look-ahead can judge proposals in this task: the obstacle task with a
/// look-ahead planner (`scripted.lookahead_steps` > 0).
pub fn can_look_ahead(task: &TaskConfig, scripted: &ScriptedConfig) -> bool {
    task.kind == TaskKind::Obstacles && scripted.lookahead_steps > 0
}

impl PlayConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_ranges("play", self, RANGES)
    }

    /// The planner that judges the proposals: the config's teacher, seeing every box, with
    /// this section's margin and cost of standing.
    pub fn judge(&self, scripted: &ScriptedConfig) -> ScriptedConfig {
        ScriptedConfig {
            teacher_sight: Sight::All,
            seeing_margin_m: self.lookahead_margin_m,
            standing_cost_m: self.standing_cost_m,
            ..*scripted
        }
    }
}

/// Picks which of a policy's proposals to play, as `[play]` says. Keeps its scratch, so a
/// decision allocates nothing.
#[derive(Debug, Clone)]
pub struct ProposalChooser {
    judge: Option<ScriptedConfig>,
    costs: Vec<f32>,
}

impl ProposalChooser {
    /// For a policy of `components` proposals in an experiment of `play` and `scripted`.
    pub fn new(play: &PlayConfig, scripted: &ScriptedConfig, components: usize) -> Self {
        let judge = (play.choice == PlayChoice::Lookahead).then(|| play.judge(scripted));
        Self {
            judge,
            costs: vec![0.0; components],
        }
    }

    /// Whether it chooses by the look-ahead (else the policy's weights).
    pub fn looks_ahead(&self) -> bool {
        self.judge.is_some()
    }

    /// The proposal to play of `means` (`[K, action]`) given their log weights (or logits)
    /// `log_weights` (`[K]`), in the state of `env`: the look-ahead's cheapest, or the
    /// likeliest where it cannot judge (no boxes, one proposal).
    pub fn choose(&mut self, env: &mut TaskEnv, means: &[f32], log_weights: &[f32]) -> usize {
        let k = log_weights.len();
        if let Some(judge) = self.judge.filter(|_| k > 1) {
            self.costs.resize(k, 0.0);
            if env.teacher_query_costs(&judge, means, &mut self.costs) {
                return cheapest(&self.costs, log_weights);
            }
        }
        likeliest(log_weights)
    }

    /// [`Self::choose`], with the chosen mean written into `action`.
    pub fn play(
        &mut self,
        env: &mut TaskEnv,
        means: &[f32],
        log_weights: &[f32],
        action: &mut [f32],
    ) {
        let a = action.len();
        let c = self.choose(env, means, log_weights);
        action.copy_from_slice(&means[c * a..(c + 1) * a]);
    }
}

/// The index of the least of `costs`; of equals (a look-ahead that cannot tell them apart),
/// the likeliest by `log_weights`.
pub fn cheapest(costs: &[f32], log_weights: &[f32]) -> usize {
    (0..costs.len())
        .min_by(|&a, &b| {
            let by_cost = costs[a].total_cmp(&costs[b]);
            by_cost.then(log_weights[b].total_cmp(&log_weights[a]))
        })
        .unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cheapest_wins_and_the_policy_breaks_ties() {
        assert_eq!(cheapest(&[3.0, 1.0, 2.0], &[0.0, -5.0, 1.0]), 1);
        assert_eq!(cheapest(&[2.0, 1.0, 1.0], &[0.0, -2.0, -1.0]), 2);
    }
}
