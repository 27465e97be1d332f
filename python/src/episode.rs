//! One environment as Gymnasium steps it: seeded resets, checked actions, the episode's end.

use mmrl::rl::env::{Done, Env, EpisodeInfo};
use mmrl::tasks::baseline::episode_seed;
use mmrl::tasks::task_env::TaughtEnv;

/// Where an environment is in its episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Never reset: there is no state to step from.
    Unset,
    Running,
    /// The last step ended the episode: the next call must be a reset.
    Ended,
}

/// What one step returns besides the observation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    pub reward: f32,
    pub terminated: bool,
    pub truncated: bool,
    pub episode: Option<EpisodeInfo>,
}

/// An env, the seeds of its episodes, and the last action (the teacher breaks ties towards
/// it, as in training).
pub struct Episodes {
    pub env: TaughtEnv,
    phase: Phase,
    /// Episode `k` after `reset(seed=s)` is `mmrl eval --seed s`'s episode `k`.
    seed: u64,
    next_episode: usize,
    last_action: Vec<f32>,
}

impl Episodes {
    pub fn new(env: TaughtEnv) -> Self {
        let actions = env.action_size();
        Self {
            env,
            phase: Phase::Unset,
            seed: rand::random(),
            next_episode: 0,
            last_action: vec![0.0; actions],
        }
    }

    /// Starts the next episode, writing its first observation; `seed` restarts the sequence.
    pub fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) {
        if let Some(seed) = seed {
            self.seed = seed;
            self.next_episode = 0;
        }
        self.env
            .reset(episode_seed(self.seed, self.next_episode), obs);
        self.next_episode += 1;
        self.last_action.fill(0.0);
        self.phase = Phase::Running;
    }

    /// Plays `action` (finite numbers: the caller checks), writing the next observation.
    /// The episode must be running.
    pub fn step(&mut self, action: &[f32], obs: &mut [f32]) -> Result<Outcome, String> {
        match self.phase {
            Phase::Unset => return Err("step before reset: call reset() first".into()),
            Phase::Ended => return Err("step after the episode ended: call reset() first".into()),
            Phase::Running => {}
        }
        let step = self.env.step(action, obs);
        self.last_action.copy_from_slice(action);
        if step.done != Done::No {
            self.phase = Phase::Ended;
        }
        Ok(Outcome {
            reward: step.reward,
            terminated: step.done == Done::Terminated,
            truncated: step.done == Done::Truncated,
            episode: step.episode,
        })
    }

    /// The scripted teacher's action in the current state, into `out`.
    pub fn teacher_action(&mut self, out: &mut [f32]) {
        self.env.teacher_action(&self.last_action, out);
    }
}
