//! Runs the scripted controller on the goal task: the game-style rival of the learned policy.

use crate::motion::block_search::BlockSearch;
use crate::motion::database::Database;
use crate::motion::envelope::BeyondFrame;
use crate::motion::settings::MotionConfig;
use crate::rl::env::{Done, Env, EpisodeInfo};
use crate::tasks::obstacles::ground;
use crate::tasks::path::stats::PathSummary;
use crate::tasks::scripted::{ScriptedConfig, Sight};
use crate::tasks::task_env::TaskEnv;
use crate::tasks::TaskConfig;
use std::sync::Arc;

/// What `mmrl baseline` and `mmrl eval` print.
#[derive(Debug, Clone, serde::Serialize)]
pub struct EpisodeSummary {
    pub episodes: usize,
    pub success_rate: f32,
    pub collision_rate: f32,
    pub timeout_rate: f32,
    /// Mean over successful episodes.
    pub mean_time_to_success_s: f32,
    /// Mean over episodes that ended in a collision (obstacle task).
    pub mean_time_to_collision_s: f32,
    pub mean_final_distance_m: f32,
    pub mean_return: f32,
    /// Generated motion.
    pub foot_sliding_cm_per_s: f32,
    /// The database's own clips played straight.
    pub raw_foot_sliding_cm_per_s: f32,
    /// How far the body was lowered on average so the legs reach held feet (cm).
    pub mean_body_lowering_cm: f32,
    /// The share of steps (every step has a goal set) in which the character stood: its root
    /// moved slower than [`STANDING_SPEED_M_PER_S`] over the step.
    pub standing_share: f32,
    /// The longest run of such steps in any episode (s): a character that freezes short of
    /// its goal, which the success rate of a long episode hides.
    pub longest_stand_s: f32,
    /// The episodes whose feet slid farthest (most first, at most
    /// [`MOST_SLIDING_EPISODES`]): a figure of a few hundred episodes can be carried by one
    /// or two of them. Empty when poses were not tracked.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub most_sliding_episodes: Vec<SlidingEpisode>,
    /// Obstacle task: the fraction of box layouts drawn again because the goal was walled off.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub layout_resample_rate: Option<f32>,
    /// Obstacle task: episodes played with fewer boxes than asked, because no layout of them
    /// all had a way through (shown only when there were any).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub layouts_thinned: Option<u64>,
    /// Obstacle task: the fraction of collisions in which the character moved towards the box
    /// at least as fast as the box moved towards it (it walked into the box rather than being
    /// run over).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub collisions_walked_into: Option<f32>,
    /// Obstacle task: the character's mean ground speed at the moment of a collision (m/s).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mean_collision_speed_m_per_s: Option<f32>,
    /// Path task: the deviation from the path, the overshoot after corners and the time,
    /// by smooth paths and paths with corners.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub path: Option<PathSummary>,
    /// Wall time (µs) the controller took to choose each step's action, on average: what
    /// a planner costs per control step (a policy: its forward pass).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub controller_us_per_step: Option<f32>,
    /// Shown frames per minute of motion beyond the database's envelope: a joint faster than
    /// [`SPEED_MARGIN`](crate::motion::envelope::SPEED_MARGIN) times its fastest in the clips, or a foot above its highest (None when
    /// poses were not tracked).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frames_beyond_envelope_per_min: Option<f32>,
    /// The worst of those frames, worst first.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub worst_envelope_frames: Vec<BeyondFrame>,
}

/// Below this ground speed (m/s) over a step, the character counts as standing.
pub const STANDING_SPEED_M_PER_S: f32 = 0.2;

/// Steps in which the character stood (slower than [`STANDING_SPEED_M_PER_S`]), and the
/// longest run of them within one episode (or one goal).
#[derive(Debug, Clone, Copy, Default)]
pub struct Standing {
    steps: u64,
    standing: u64,
    run: u64,
    longest_run: u64,
}

impl Standing {
    /// Counts a step at ground speed `speed` (m/s).
    pub fn step(&mut self, speed: f32) {
        self.steps += 1;
        if speed < STANDING_SPEED_M_PER_S {
            self.standing += 1;
            self.run += 1;
            self.longest_run = self.longest_run.max(self.run);
        } else {
            self.run = 0;
        }
    }

    /// Ends the current run: runs do not join across episodes.
    pub fn end_episode(&mut self) {
        self.run = 0;
    }

    /// The share of steps counted that stood.
    pub fn share(&self) -> f32 {
        self.standing as f32 / self.steps.max(1) as f32
    }

    /// The longest run (s) for steps of `step_seconds`.
    pub fn longest_s(&self, step_seconds: f32) -> f32 {
        self.longest_run as f32 * step_seconds
    }
}

/// How many of the episodes that slid farthest [`EpisodeSummary`] lists.
pub const MOST_SLIDING_EPISODES: usize = 3;

/// One episode's foot sliding, in [`EpisodeSummary::most_sliding_episodes`].
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct SlidingEpisode {
    /// Index of the episode (0-based) among those of the run's `--seed`.
    pub episode: usize,
    /// Weighted distance its feet slid (cm).
    pub sliding_cm: f32,
    /// Its share of the whole run's sliding.
    pub share: f32,
}

/// The `MOST_SLIDING_EPISODES` largest of `per_episode_cm`, most first, as shares of their sum.
fn most_sliding(per_episode_cm: &[f64]) -> Vec<SlidingEpisode> {
    let total: f64 = per_episode_cm.iter().sum();
    if total <= 0.0 {
        return Vec::new();
    }
    let mut order: Vec<usize> = (0..per_episode_cm.len()).collect();
    order.sort_by(|&a, &b| per_episode_cm[b].total_cmp(&per_episode_cm[a]));
    order
        .into_iter()
        .take(MOST_SLIDING_EPISODES)
        .map(|i| SlidingEpisode {
            episode: i,
            sliding_cm: per_episode_cm[i] as f32,
            share: (per_episode_cm[i] / total) as f32,
        })
        .collect()
}

impl EpisodeSummary {
    pub fn new(infos: &[EpisodeInfo], foot_sliding: f32, raw_foot_sliding: f32) -> Self {
        let n = infos.len().max(1) as f32;
        let successes: Vec<&EpisodeInfo> = infos.iter().filter(|i| i.success).collect();
        Self {
            episodes: infos.len(),
            success_rate: successes.len() as f32 / n,
            collision_rate: infos.iter().filter(|i| i.collision).count() as f32 / n,
            timeout_rate: infos.iter().filter(|i| i.timeout).count() as f32 / n,
            mean_time_to_success_s: mean_time(successes.iter().copied()),
            mean_time_to_collision_s: mean_time(infos.iter().filter(|i| i.collision)),
            mean_final_distance_m: infos.iter().map(|i| i.final_distance).sum::<f32>() / n,
            mean_return: infos.iter().map(|i| i.episode_return).sum::<f32>() / n,
            foot_sliding_cm_per_s: foot_sliding,
            raw_foot_sliding_cm_per_s: raw_foot_sliding,
            mean_body_lowering_cm: 0.0,
            standing_share: 0.0,
            longest_stand_s: 0.0,
            most_sliding_episodes: Vec::new(),
            layout_resample_rate: None,
            layouts_thinned: None,
            collisions_walked_into: None,
            mean_collision_speed_m_per_s: None,
            path: None,
            controller_us_per_step: None,
            frames_beyond_envelope_per_min: None,
            worst_envelope_frames: Vec::new(),
        }
    }
}

/// Mean episode time (s) of `infos`; NaN (null in JSON) when there are none.
fn mean_time<'a>(infos: impl Iterator<Item = &'a EpisodeInfo>) -> f32 {
    let (n, sum) = infos.fold((0usize, 0f32), |(n, s), i| (n + 1, s + i.time_s));
    if n == 0 {
        f32::NAN
    } else {
        sum / n as f32
    }
}

/// Seed of episode `i` of a run seeded `seed` (shared by baseline and eval so both face the
/// same goals).
pub fn episode_seed(seed: u64, i: usize) -> u64 {
    seed.wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(i as u64 + 1)
}

/// Runs `episodes` episodes of the configured task, full poses tracked, with actions from
/// `act(env, observation, action)`: the scripted controller here, a trained policy in `eval`.
#[allow(clippy::too_many_arguments)]
pub fn run_episodes(
    db: Arc<Database>,
    search: Arc<BlockSearch>,
    motion: &MotionConfig,
    task: &TaskConfig,
    episodes: usize,
    seed: u64,
    act: impl FnMut(&mut TaskEnv, &[f32], &mut [f32]),
) -> EpisodeSummary {
    run_episodes_on(TaskEnv::new(db, search, motion, task), episodes, seed, act)
}

/// [`run_episodes`] on an env made ready by the caller (a path task given its paths).
pub fn run_episodes_on(
    mut env: TaskEnv,
    episodes: usize,
    seed: u64,
    mut act: impl FnMut(&mut TaskEnv, &[f32], &mut [f32]),
) -> EpisodeSummary {
    let raw = env.goal_env().matcher.db.raw_foot_sliding_cm_per_s;
    env.goal_env_mut().track_poses();
    if let Some(path) = env.path_task_mut() {
        path.record_stats();
    }
    let mut obs = vec![0f32; env.observation_spec().size()];
    let mut action = vec![0f32; env.action_size()];
    let mut infos = Vec::with_capacity(episodes);
    let mut sliding_cm = Vec::with_capacity(episodes);
    let slid_so_far = |env: &TaskEnv| {
        let output = env.goal_env().output.as_ref();
        output.map_or(0.0, |o| o.sliding.total_cm())
    };
    let root = |env: &TaskEnv| ground(env.goal_env().matcher.root_position);
    let step_seconds = env.goal_env().step_seconds();
    let mut standing = Standing::default();
    let (mut acting, mut steps) = (std::time::Duration::ZERO, 0u64);
    for i in 0..episodes {
        env.reset(episode_seed(seed, i), &mut obs);
        let slid_before = slid_so_far(&env);
        standing.end_episode();
        loop {
            let started = std::time::Instant::now();
            act(&mut env, &obs, &mut action);
            acting += started.elapsed();
            steps += 1;
            let before = root(&env);
            let step = env.step(&action, &mut obs);
            standing.step(root(&env).distance(before) / step_seconds);
            if step.done != Done::No {
                infos.push(step.episode.expect("a finished episode reports itself"));
                break;
            }
        }
        sliding_cm.push(slid_so_far(&env) - slid_before);
    }
    let output = env.goal_env().output.as_ref();
    let sliding = output.map_or(0.0, |o| o.sliding.cm_per_s());
    let mut summary = EpisodeSummary::new(&infos, sliding, raw);
    summary.mean_body_lowering_cm = output.map_or(0.0, |o| o.mean_body_lowering_cm());
    summary.most_sliding_episodes = most_sliding(&sliding_cm);
    summary.standing_share = standing.share();
    summary.longest_stand_s = standing.longest_s(step_seconds);
    if let Some(out) = output {
        let fps = env.goal_env().matcher.db.fps;
        summary.frames_beyond_envelope_per_min = Some(out.envelope.per_minute(fps));
        summary.worst_envelope_frames = out.envelope.worst.clone();
    }
    summary.controller_us_per_step =
        (steps > 0).then(|| (acting.as_secs_f64() * 1e6 / steps as f64) as f32);
    summary.path = env
        .path_task()
        .and_then(|p| p.stats.as_ref())
        .map(|stats| stats.summary());
    if let Some(e) = env.obstacles() {
        summary.layout_resample_rate = Some(e.layouts_resampled as f32 / e.layouts.max(1) as f32);
        summary.layouts_thinned = (e.layouts_thinned > 0).then_some(e.layouts_thinned);
        let c = &e.collisions;
        let per_collision = |x: f64| (c.count > 0).then(|| (x / c.count as f64) as f32);
        summary.collisions_walked_into = per_collision(c.walked_into as f64);
        summary.mean_collision_speed_m_per_s = per_collision(c.speed_sum);
    }
    summary
}

/// The scripted controller on the configured task, planning (obstacle task) on what `sight`
/// says: the sensor for the baseline, every box for `mmrl bench oracle`.
#[allow(clippy::too_many_arguments)]
pub fn run_baseline(
    db: Arc<Database>,
    search: Arc<BlockSearch>,
    motion: &MotionConfig,
    task: &TaskConfig,
    scripted: &ScriptedConfig,
    sight: Sight,
    episodes: usize,
    seed: u64,
) -> EpisodeSummary {
    let env = TaskEnv::new(db, search, motion, task);
    run_baseline_on(env, scripted, sight, episodes, seed)
}

/// [`run_baseline`] on an env made ready by the caller.
pub fn run_baseline_on(
    env: TaskEnv,
    scripted: &ScriptedConfig,
    sight: Sight,
    episodes: usize,
    seed: u64,
) -> EpisodeSummary {
    run_episodes_on(env, episodes, seed, |env, _, action| {
        env.scripted_query(scripted, sight, action)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_most_sliding_episodes_come_most_first_with_their_share() {
        let most = most_sliding(&[1.0, 0.0, 6.0, 2.0, 1.0]);
        let listed: Vec<(usize, f32, f32)> = most
            .iter()
            .map(|e| (e.episode, e.sliding_cm, e.share))
            .collect();
        assert_eq!(listed, [(2, 6.0, 0.6), (3, 2.0, 0.2), (0, 1.0, 0.1)]);
        assert!(most_sliding(&[0.0, 0.0]).is_empty());
        assert!(most_sliding(&[]).is_empty());
    }

    #[test]
    fn standing_counts_slow_steps_and_the_longest_run_within_an_episode() {
        let mut standing = Standing::default();
        // Below 0.2 m/s: standing; 0.5 m/s: walking.
        for speed in [0.05, 0.05, 0.5, 0.05, 0.05, 0.05] {
            standing.step(speed);
        }
        standing.end_episode();
        for speed in [0.05, 0.05] {
            standing.step(speed);
        }
        assert_eq!((standing.steps, standing.standing), (8, 7));
        assert_eq!(standing.longest_run, 3, "runs do not join across episodes");
    }
}
