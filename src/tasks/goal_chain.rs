//! Goals set one after another in a live simulation, as a user clicking the ground in
//! `mmrl serve` sets them: how a controller behaves there (`mmrl bench live`), where an
//! episode's success rate hides a character that stands for 40 s short of its goal.
//!
//! ```no_run
//! # use mmrl::tasks::{goal_chain::*, live::LiveSim};
//! # fn demo(mut sim: LiveSim) {
//! let report = play_goal_chain(&mut sim, 100, 1, 60.0);
//! println!("{} of {} reached", report.reached, report.accepted);
//! # }
//! ```

use crate::tasks::baseline::{episode_seed, Standing};
use crate::tasks::live::LiveSim;
use glam::Vec2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Each goal lies this far (m) from where the character stands when it is set.
pub const CLICK_DISTANCE_M: std::ops::RangeInclusive<f32> = 3.0..=15.0;
/// Goals stay this far (m) inside the area's edge.
const EDGE_MARGIN_M: f32 = 1.0;
/// Points drawn for a goal at one time: many fall on a box or behind walls.
const CLICK_TRIES: usize = 200;
/// When none of them is accepted (the character stands in a pocket the boxes close), the
/// user waits this long (s) and clicks again, as the boxes move, up to [`CLICK_WAIT_MAX_S`].
const CLICK_WAIT_S: f32 = 1.0;
const CLICK_WAIT_MAX_S: f32 = 60.0;

/// What [`play_goal_chain`] measured.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct GoalChainReport {
    pub goals: usize,
    /// Goals the simulation took: a point [`CLICK_DISTANCE_M`] from the character that it
    /// accepts (not on a box, with a way to it), found within [`CLICK_WAIT_MAX_S`].
    pub accepted: usize,
    /// Time spent waiting for the boxes to open a way before a goal could be set (s), all
    /// goals together; not part of any goal's time.
    pub waited_s: f32,
    /// Accepted goals reached within the time limit, and their share.
    pub reached: usize,
    pub reached_share: f32,
    /// Time from a goal's setting to reaching it (s), over the reached ones.
    pub median_time_s: f32,
    pub mean_time_s: f32,
    pub max_time_s: f32,
    /// Collisions over the whole chain.
    pub collisions: u64,
    /// The share of steps with a goal set in which the character stood (slower than
    /// [`crate::tasks::baseline::STANDING_SPEED_M_PER_S`]), and the longest such stand (s).
    pub standing_share: f32,
    pub longest_stand_s: f32,
    /// Each goal's time (s), `None` where none was accepted or it was not reached in time.
    #[serde(skip)]
    pub times: Vec<Option<f32>>,
}

/// A goal as a user clicks one: a point [`CLICK_DISTANCE_M`] from the character inside the
/// area that the simulation accepts, drawn from `rng`; `None` after [`CLICK_TRIES`] draws.
fn click(sim: &mut LiveSim, rng: &mut impl Rng) -> Option<Vec2> {
    let (center, half) = sim.area();
    let inside = half - EDGE_MARGIN_M;
    let from = Vec2::from(sim.state().root);
    (0..CLICK_TRIES).find_map(|_| {
        let angle = rng.random_range(0.0..std::f32::consts::TAU);
        let goal = from + Vec2::from_angle(angle) * rng.random_range(CLICK_DISTANCE_M);
        let offset = (goal - center).abs();
        let usable = offset.x <= inside && offset.y <= inside;
        (usable && sim.set_goal(goal.x, goal.y).is_ok()).then_some(goal)
    })
}

/// Sets `goals` goals in turn, each drawn from where the character stands (goal `k` from
/// [`episode_seed`]`(seed, k)`, so two controllers standing at the same place get the same
/// goal), and steps until it is reached or `limit_s` seconds pass; then the next.
pub fn play_goal_chain(
    sim: &mut LiveSim,
    goals: usize,
    seed: u64,
    limit_s: f32,
) -> GoalChainReport {
    let step_s = sim.env().goal_env().step_seconds();
    let mut frames = Vec::new();
    let collisions_before = sim.state().collisions;
    let mut standing = Standing::default();
    let mut times = Vec::with_capacity(goals);
    let mut waited = 0.0;
    let wait_steps = (CLICK_WAIT_S / step_s).round() as usize;
    for k in 0..goals {
        let mut rng = ChaCha8Rng::seed_from_u64(episode_seed(seed, k));
        let mut clicked = click(sim, &mut rng);
        let mut wait = 0.0;
        while clicked.is_none() && wait < CLICK_WAIT_MAX_S {
            for _ in 0..wait_steps {
                frames.clear();
                sim.step(&mut frames);
            }
            wait += CLICK_WAIT_S;
            clicked = click(sim, &mut rng);
        }
        waited += wait;
        if clicked.is_none() {
            times.push(None);
            continue;
        }
        let reached_before = sim.state().goals_reached;
        let mut elapsed = 0.0;
        standing.end_episode();
        let time = loop {
            frames.clear();
            sim.step(&mut frames);
            elapsed += step_s;
            let state = sim.state();
            if state.goals_reached > reached_before {
                break Some(elapsed);
            }
            standing.step(state.speed_m_per_s);
            if elapsed >= limit_s {
                break None;
            }
        };
        times.push(Some(time));
    }
    let collisions = sim.state().collisions - collisions_before;
    GoalChainReport {
        waited_s: waited,
        ..summarize(&times, collisions, &standing, step_s)
    }
}

/// The report of `times`: per goal, `None` if none was accepted, else its time if reached.
fn summarize(
    times: &[Option<Option<f32>>],
    collisions: u64,
    standing: &Standing,
    step_s: f32,
) -> GoalChainReport {
    let accepted = times.iter().flatten().count();
    let mut reached: Vec<f32> = times.iter().flatten().flatten().copied().collect();
    reached.sort_by(f32::total_cmp);
    let n = reached.len();
    GoalChainReport {
        goals: times.len(),
        accepted,
        waited_s: 0.0,
        reached: n,
        reached_share: n as f32 / accepted.max(1) as f32,
        median_time_s: if n == 0 { f32::NAN } else { reached[n / 2] },
        mean_time_s: reached.iter().sum::<f32>() / n.max(1) as f32,
        max_time_s: reached.last().copied().unwrap_or(f32::NAN),
        collisions,
        standing_share: standing.share(),
        longest_stand_s: standing.longest_s(step_s),
        times: times.iter().map(|t| t.flatten()).collect(),
    }
}
