//! `mmrl bench runtime --level`: a game's level, not the training square. A 200 x 200 m level
//! far from the origin holds still boxes (5,000 by default, handed to each character once)
//! and moving ones (200, handed over every control step, as a game would); characters of one
//! shared bundle (100) walk to goals 20-60 m away, each goal given 60 s.

use glam::Vec2;
use mmrl::runtime::{Character, SharedBundle};
use mmrl::tasks::obstacles::boxes::MovingBox;
use mmrl::tasks::obstacles::path_field::PathField;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;
use std::time::Instant;

/// The level's centre and half its side (m): a corner of a large world, not its origin.
const LEVEL_CENTER: Vec2 = Vec2::new(1500.0, -700.0);
const LEVEL_HALF_M: f32 = 100.0;
/// Goals are this far (m) from where the character stands, and given this long (s).
const GOAL_DISTANCE_M: std::ops::RangeInclusive<f32> = 20.0..=60.0;
const GOAL_LIMIT_S: f32 = 60.0;
/// Starts and goals are at least this far (m) from every still box at the start, and a way
/// to them round the still boxes exists for a circle of the character's radius.
const CLEARANCE_M: f32 = 1.0;
const CHARACTER_RADIUS_M: f32 = 0.3;
/// How the game steps its characters (s): one control step a call.
const STEP_S: f32 = 0.2;

#[derive(serde::Serialize)]
pub struct LevelBench {
    characters: usize,
    still_boxes: usize,
    moving_boxes: usize,
    goals: usize,
    /// Goals reached within 60 s each, and the median time of those reached (s).
    reached_rate: f32,
    median_time_s: f32,
    collisions: u64,
    /// Of the time spent on goals, the share the character stood (moved under 0.2 m/s in a
    /// control step); of the goals not reached, the median distance left (m) and the share of
    /// their 60 s the character stood.
    standing_share: f32,
    unreached_left_m_median: f32,
    unreached_standing_share: f32,
    /// One character's control step: `set_boxes` with the moving boxes, then `step(0.2)`
    /// (us), over every step of every character.
    step_us_mean: f64,
    step_us_p99: f64,
    /// `set_static_boxes` with the whole level, once per character (ms).
    static_ms_each: f64,
}

/// A random box of the level: `length` long, `width` wide, moving below `speed` m/s.
fn random_box(
    rng: &mut ChaCha8Rng,
    length: std::ops::RangeInclusive<f32>,
    width: std::ops::RangeInclusive<f32>,
    speed: f32,
) -> MovingBox {
    let h = LEVEL_HALF_M;
    MovingBox {
        center: LEVEL_CENTER + Vec2::new(rng.random_range(-h..h), rng.random_range(-h..h)),
        axis: Vec2::from_angle(rng.random_range(0.0..std::f32::consts::PI)),
        half_extents: Vec2::new(
            rng.random_range(length) / 2.0,
            rng.random_range(width) / 2.0,
        ),
        velocity: Vec2::from_angle(rng.random_range(0.0..std::f32::consts::TAU))
            * rng.random_range(0.0..=speed),
    }
}

/// The still boxes' way field over the whole level, and a goal `GOAL_DISTANCE_M` from `from`
/// with a way to it, clear of every still box (`None` after many draws).
fn draw_goal(
    rng: &mut ChaCha8Rng,
    field: &mut PathField,
    still: &[MovingBox],
    from: Vec2,
) -> Option<Vec2> {
    let inside = LEVEL_HALF_M - CLEARANCE_M;
    (0..200).find_map(|_| {
        let angle = rng.random_range(0.0..std::f32::consts::TAU);
        let goal = from + Vec2::from_angle(angle) * rng.random_range(GOAL_DISTANCE_M);
        let offset = (goal - LEVEL_CENTER).abs();
        if offset.x > inside || offset.y > inside {
            return None;
        }
        if still.iter().any(|b| b.distance(goal) < CLEARANCE_M) {
            return None;
        }
        field.solve(goal, Some(from));
        field.distance(from).is_finite().then_some(goal)
    })
}

/// A place clear of every still box by `CLEARANCE_M`.
fn draw_start(rng: &mut ChaCha8Rng, still: &[MovingBox]) -> Vec2 {
    let h = LEVEL_HALF_M - CLEARANCE_M;
    loop {
        let p = LEVEL_CENTER + Vec2::new(rng.random_range(-h..h), rng.random_range(-h..h));
        if still.iter().all(|b| b.distance(p) >= CLEARANCE_M) {
            return p;
        }
    }
}

struct Walker {
    character: Character,
    goal: Vec2,
    goals_left: usize,
    since_goal_s: f32,
    stood_s: f32,
}

/// Below this speed over a control step (m/s) a character stands, as `mmrl eval` counts it.
const STANDING_SPEED_M_PER_S: f32 = 0.2;

/// The median of `values` (NaN for none).
fn median(values: &mut [f32]) -> f32 {
    values.sort_by(f32::total_cmp);
    values.get(values.len() / 2).copied().unwrap_or(f32::NAN)
}

/// What `mmrl bench runtime --level` plays.
pub struct LevelOptions {
    pub characters: usize,
    /// Goals each character is given in turn.
    pub goals: usize,
    pub still_boxes: usize,
    pub moving_boxes: usize,
    pub seed: u64,
}

/// Plays the level of `options` with characters of `bundle`.
pub fn level(bundle: &Path, options: &LevelOptions) -> Result<LevelBench, String> {
    let LevelOptions {
        characters, goals, ..
    } = *options;
    let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
    // Props a level is full of (fences, benches, low walls): the training boxes' widths,
    // shorter.
    let still: Vec<MovingBox> = (0..options.still_boxes)
        .map(|_| random_box(&mut rng, 0.5..=3.0, 0.2..=0.6, 0.0))
        .collect();
    let mut moving: Vec<MovingBox> = (0..options.moving_boxes)
        .map(|_| random_box(&mut rng, 0.5..=10.0, 0.2..=0.6, 0.5))
        .collect();
    let mut field = PathField::new(LEVEL_CENTER, LEVEL_HALF_M, 0.5);
    field.mark_blocked(&still, CHARACTER_RADIUS_M);

    let shared = SharedBundle::load(bundle)?;
    let mut walkers = Vec::with_capacity(characters);
    let mut static_s = 0.0;
    for _ in 0..characters {
        let mut character = Character::from_shared(&shared)?;
        let t = Instant::now();
        character.set_static_boxes(&still)?;
        static_s += t.elapsed().as_secs_f64();
        let (start, goal) = loop {
            let start = draw_start(&mut rng, &still);
            if let Some(goal) = draw_goal(&mut rng, &mut field, &still, start) {
                break (start, goal);
            }
        };
        let heading = rng.random_range(-std::f32::consts::PI..std::f32::consts::PI);
        character.reset(start.x, start.y, heading, None)?;
        character.set_goal(goal.x, goal.y)?;
        walkers.push(Walker {
            character,
            goal,
            goals_left: goals,
            since_goal_s: 0.0,
            stood_s: 0.0,
        });
    }

    let (mut given, mut times, mut step_us) = (characters * goals, Vec::new(), Vec::new());
    let (mut goal_s, mut stood_s) = (0.0f64, 0.0f64);
    let (mut unreached_left, mut unreached_stood_s) = (Vec::new(), 0.0f64);
    while walkers.iter().any(|w| w.goals_left > 0) {
        for b in &mut moving {
            b.advance(STEP_S, LEVEL_CENTER, LEVEL_HALF_M);
        }
        for w in walkers.iter_mut().filter(|w| w.goals_left > 0) {
            let before = w.character.state();
            let t = Instant::now();
            w.character.set_boxes(&moving)?;
            w.character.step(STEP_S)?;
            step_us.push(t.elapsed().as_secs_f64() * 1e6);
            w.since_goal_s += STEP_S;
            let state = w.character.state();
            let moved = Vec2::from(state.root).distance(Vec2::from(before.root));
            if moved < STANDING_SPEED_M_PER_S * STEP_S {
                w.stood_s += STEP_S;
            }
            let reached = state.goals_reached > before.goals_reached;
            if !reached && w.since_goal_s < GOAL_LIMIT_S {
                continue;
            }
            if reached {
                times.push(w.since_goal_s);
            } else {
                unreached_left.push(Vec2::from(state.root).distance(w.goal));
                unreached_stood_s += w.stood_s as f64;
            }
            goal_s += w.since_goal_s as f64;
            stood_s += w.stood_s as f64;
            w.goals_left -= 1;
            w.since_goal_s = 0.0;
            w.stood_s = 0.0;
            if w.goals_left == 0 {
                w.character.clear_goal();
                continue;
            }
            match draw_goal(&mut rng, &mut field, &still, Vec2::from(state.root)) {
                Some(g) => {
                    w.character.set_goal(g.x, g.y)?;
                    w.goal = g;
                }
                None => {
                    // Walled in where it stands: no goal to give it.
                    given -= w.goals_left;
                    w.goals_left = 0;
                }
            }
        }
    }
    let collisions = walkers.iter().map(|w| w.character.state().collisions).sum();
    let mean = step_us.iter().sum::<f64>() / step_us.len().max(1) as f64;
    step_us.sort_by(f64::total_cmp);
    let unreached = unreached_left.len();
    Ok(LevelBench {
        characters,
        still_boxes: options.still_boxes,
        moving_boxes: options.moving_boxes,
        goals: given,
        reached_rate: times.len() as f32 / given.max(1) as f32,
        median_time_s: median(&mut times),
        collisions,
        standing_share: (stood_s / goal_s.max(1e-9)) as f32,
        unreached_left_m_median: median(&mut unreached_left),
        unreached_standing_share: (unreached_stood_s
            / (unreached as f64 * GOAL_LIMIT_S as f64).max(1e-9))
            as f32,
        step_us_mean: mean,
        step_us_p99: step_us
            .get(step_us.len() * 99 / 100)
            .copied()
            .unwrap_or(0.0),
        static_ms_each: static_s * 1e3 / characters.max(1) as f64,
    })
}

impl LevelBench {
    pub fn print(&self) {
        let unreached = if self.reached_rate < 1.0 {
            format!(
                "the goals not reached: {:.1} m left, standing {:.1}%",
                self.unreached_left_m_median,
                100.0 * self.unreached_standing_share
            )
        } else {
            "every goal reached".to_string()
        };
        println!(
            "a level of {} still and {} moving boxes, {} characters: {:.3} of {} goals \
             reached within {GOAL_LIMIT_S} s (median {:.1} s), {} collisions, standing {:.1}% \
             of the time ({unreached}); one control step {:.1} us (p99 {:.1} us); the level \
             handed over in {:.2} ms each",
            self.still_boxes,
            self.moving_boxes,
            self.characters,
            self.reached_rate,
            self.goals,
            self.median_time_s,
            self.collisions,
            100.0 * self.standing_share,
            self.step_us_mean,
            self.step_us_p99,
            self.static_ms_each
        );
    }
}
