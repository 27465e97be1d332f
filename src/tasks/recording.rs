//! One rollout of a task, recorded for people and other tools: the full pose shown at every
//! frame (inertialized, feet locked), the goals and when each was active, the boxes, and what
//! happened (searches, jumps, successes, collisions). Off the training path.
//!
//! The character is never reset: after a success (or a timeout) it walks on to the next goal.
//! A collision ends the recording there, as it ends the task's episode; a reset would teleport
//! the character, and a viewer would show a jump that the task never made.
//!
//! ```no_run
//! # use mmrl::tasks::{recording::*, task_env::TaskEnv};
//! # fn demo(env: &mut TaskEnv, scripted: mmrl::tasks::scripted::ScriptedConfig) {
//! let options = RecordOptions { seconds: 20.0, seed: 1, goals: GoalPlan::Random };
//! let recording = record(env, &options, scripted_controller(scripted));
//! println!("{} frames, {} goals", recording.frames.len(), recording.goals.len());
//! # }
//! ```

use crate::motion::envelope::EnvelopeMeter;
use crate::motion::matching::FrameEvent;
use crate::motion::pose::PoseTracker;
use crate::rl::env::Env;
use crate::tasks::baseline::episode_seed;
use crate::tasks::obstacles::path_field::reachable;
use crate::tasks::obstacles::{ground, PATH_CELL_M};
use crate::tasks::scripted::{ScriptedConfig, Sight};
use crate::tasks::task_env::TaskEnv;
use crate::tasks::TaskKind;
use glam::{Quat, Vec2, Vec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::sync::mpsc;

/// Random goals drawn before settling for one that may be walled off.
const GOAL_TRIES: usize = 200;

/// A recorded rollout. Positions are world metres, Y up; ground points `(x, z)` are
/// [`Vec2`]s with `z` in `.y`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Recording {
    pub task: TaskKind,
    pub fps: f32,
    /// Frames per control step: a search starts every step.
    pub step_frames: usize,
    /// The skeleton: joint names, parents (`None` for a root), rest offsets from the parent
    /// (m) and end sites, parents first.
    pub joints: Vec<String>,
    pub parents: Vec<Option<usize>>,
    pub offsets: Vec<Vec3>,
    pub end_sites: Vec<Option<Vec3>>,
    /// Index of the hips joint.
    pub hips: usize,
    pub success_radius_m: f32,
    pub frames: Vec<RecordedFrame>,
    pub goals: Vec<RecordedGoal>,
    /// The obstacle task's boxes.
    pub obstacles: Option<RecordedObstacles>,
    /// The path task's paths, one per goal (each path ends at its goal).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub paths: Vec<RecordedPath>,
    /// In frame order.
    pub events: Vec<Event>,
    pub end: End,
}

/// The character at one frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RecordedFrame {
    /// The root ("simulation bone") on the ground, and its yaw: the rotation about +Y (rad)
    /// that takes +Z to the facing.
    pub root_position: Vec3,
    pub root_yaw: f32,
    /// The database frame playing.
    pub database_frame: usize,
    /// World position and rotation (x, y, z, w) of every joint, as shown.
    pub positions: Vec<Vec3>,
    pub rotations: Vec<Quat>,
}

/// A goal and the frames `start_frame..end_frame` during which the character went for it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RecordedGoal {
    pub position: Vec3,
    pub start_frame: usize,
    pub end_frame: usize,
    pub reached: bool,
}

/// A path the character followed: ground points `(x, z)` a few centimetres apart, and its
/// target speed (m/s).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RecordedPath {
    pub points: Vec<Vec2>,
    pub speed: f32,
}

/// The obstacle task's boxes: fixed shapes, centres sampled once per step.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RecordedObstacles {
    /// Half the length (along the axis) and half the width of each box (m).
    pub half_extents: Vec<Vec2>,
    /// Unit ground direction of each box's length.
    pub axes: Vec<Vec2>,
    /// Box centres at frame 0 and at the last frame of every step (boxes move in straight
    /// lines between, except where they bounce at the area's edge).
    pub samples: Vec<ObstacleSample>,
    /// The square the boxes live in.
    pub area_center: Vec2,
    pub area_size: f32,
    /// The character's collision circle around the root.
    pub character_radius_m: f32,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ObstacleSample {
    pub frame: usize,
    pub centers: Vec<Vec2>,
}

/// Something that happened at a frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Event {
    /// A search: its result shows from this frame (every step searches; playback that reaches
    /// a clip's end searches again, and always jumps).
    Search { frame: usize },
    /// Playback jumped to database frame `to` (of clip `clip`) from `from`.
    Jump {
        frame: usize,
        from: usize,
        to: usize,
        clip: String,
    },
    /// Goal `goal` reached.
    Success { frame: usize, goal: usize },
    /// The task's step limit passed before goal `goal` was reached; the next goal is set.
    Timeout { frame: usize, goal: usize },
    /// The character touched a box; the recording ends here.
    Collision { frame: usize },
    /// The pose shown leaves the database's envelope here (see
    /// [`crate::motion::envelope`]): `joint` moves `speed_ratio` times its limit, or a foot is
    /// `foot_above_m` above its highest.
    BeyondEnvelope {
        frame: usize,
        joint: String,
        speed_ratio: f32,
        foot_above_m: f32,
    },
}

/// Why the recording ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum End {
    /// The requested duration was recorded.
    Time,
    Collision,
}

/// Where the goals come from.
#[derive(Debug, Clone, PartialEq)]
pub enum GoalPlan {
    /// The task's first goal for the seed, then random goals (clear of boxes, reachable).
    Random,
    /// These ground points `(x, z)` in order; after the last is reached the character stays.
    Listed(Vec<Vec2>),
}

#[derive(Debug, Clone, PartialEq)]
pub struct RecordOptions {
    pub seconds: f32,
    /// Draws the start, the boxes and the random goals.
    pub seed: u64,
    pub goals: GoalPlan,
}

/// Parses goals written `"x,z;x,z;..."` (metres).
pub fn parse_goals(text: &str) -> Result<Vec<Vec2>, String> {
    let goals = text
        .split(';')
        .map(str::trim)
        .filter(|part| !part.is_empty())
        .enumerate()
        .map(|(i, part)| {
            let numbers: Vec<Option<f32>> = part
                .split(',')
                .map(|v| v.trim().parse::<f32>().ok().filter(|v| v.is_finite()))
                .collect();
            match numbers[..] {
                [Some(x), Some(z)] => Ok(Vec2::new(x, z)),
                _ => Err(format!(
                    "goal {} {part:?}: expected two numbers \"x,z\" (metres)",
                    i + 1
                )),
            }
        })
        .collect::<Result<Vec<_>, _>>()?;
    if goals.is_empty() {
        return Err(format!(
            "{text:?}: no goals; write them \"x,z;x,z;...\" (metres)"
        ));
    }
    Ok(goals)
}

/// The scripted (gamepad-like) controller as an action source for [`record`].
pub fn scripted_controller(config: ScriptedConfig) -> impl FnMut(&mut TaskEnv, &[f32], &mut [f32]) {
    move |env, _obs, action| env.scripted_query(&config, Sight::Sensor, action)
}

impl RecordedFrame {
    fn new(event: &FrameEvent, pose: &PoseTracker) -> Self {
        let facing = event.root_rotation * Vec3::Z;
        Self {
            root_position: event.root_position,
            root_yaw: facing.x.atan2(facing.z),
            database_frame: event.frame,
            positions: pose.world_positions.clone(),
            rotations: pose.world_rotations.clone(),
        }
    }
}

/// Rolls out `env` for `options.seconds` (`round(seconds * fps)` frames, fewer after a
/// collision), asking `act(env, observation, action)` for every step's action.
///
/// The env is reset from the seed (as `mmrl baseline --seed` starts its first episode) and
/// tracks full poses from then on. A step that the duration cuts short is recorded up to the
/// last frame but not judged.
pub fn record(
    env: &mut TaskEnv,
    options: &RecordOptions,
    mut act: impl FnMut(&mut TaskEnv, &[f32], &mut [f32]),
) -> Recording {
    let mut obs = vec![0f32; env.observation_spec().size()];
    let mut action = vec![0f32; env.action_size()];
    let (sender, frames) = mpsc::channel();
    {
        let g = env.goal_env_mut();
        g.track_poses();
        g.output.as_mut().expect("poses are tracked").on_frame =
            Some(Box::new(move |event, pose| {
                // The receiver outlives every step; a send can only fail after recording.
                let _ = sender.send((RecordedFrame::new(event, pose), event.jumped_from));
            }));
    }
    env.reset(episode_seed(options.seed, 0), &mut obs);

    let mut rec = Recording::start(env);
    let total = ((options.seconds * rec.fps).round() as usize).max(1);
    let mut listed = match &options.goals {
        GoalPlan::Random => None,
        GoalPlan::Listed(goals) => Some(goals.iter()),
    };
    let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
    let mut envelope = EnvelopeMeter::new(&env.goal_env().matcher.db);
    // The path task without listed goals follows its paths, one after another.
    let follows_paths = listed.is_none() && env.path_task().is_some();
    let mut active = if follows_paths {
        Some(rec.note_path(env))
    } else {
        let first = match listed.as_mut() {
            None => Some(env.goal_env().goal),
            Some(goals) => goals.next().map(|g| Vec3::new(g.x, 0.0, g.y)),
        };
        first.map(|goal| rec.begin_goal(env, goal, &mut obs))
    };

    while rec.frames.len() < total {
        // The path task with every path behind it: the character stands at the last end.
        if !env.idle_query(&ScriptedConfig::default(), &mut action) {
            act(env, &obs, &mut action);
        }
        rec.events.push(Event::Search {
            frame: rec.frames.len(),
        });
        let step = env.step(&action, &mut obs);
        let mut complete = true;
        for (frame, jumped_from) in frames.try_iter() {
            if rec.frames.len() == total {
                complete = false;
                break;
            }
            if let Some(from) = jumped_from {
                let db = &env.goal_env().matcher.db;
                rec.events.push(Event::Jump {
                    frame: rec.frames.len(),
                    from,
                    to: frame.database_frame,
                    clip: db.clip(frame.database_frame).name.clone(),
                });
            }
            rec.note_envelope(&mut envelope, &frame, jumped_from.is_some());
            rec.frames.push(frame);
        }
        rec.sample_obstacles(env);
        let (true, Some(info)) = (complete, step.episode) else {
            continue;
        };
        let frame = rec.frames.len() - 1;
        if info.collision {
            rec.events.push(Event::Collision { frame });
            rec.end = End::Collision;
            break;
        }
        // With every listed goal behind it, the character stands at the last one: the task
        // goes on reporting success there, which is no news.
        let Some(goal) = active else {
            continue;
        };
        rec.goals[goal].end_frame = frame + 1;
        rec.goals[goal].reached = info.success;
        rec.events.push(if info.success {
            Event::Success { frame, goal }
        } else {
            Event::Timeout { frame, goal }
        });
        if follows_paths {
            let path = env.path_task_mut().expect("the path task");
            active = if path.next_path(&mut rng, &mut obs) {
                Some(rec.note_path(env))
            } else {
                path.stop();
                None
            };
            continue;
        }
        let next = match listed.as_mut() {
            None => Some(random_goal(env, &mut rng)),
            Some(goals) => goals.next().map(|g| Vec3::new(g.x, 0.0, g.y)),
        };
        active = next.map(|goal| rec.begin_goal(env, goal, &mut obs));
    }
    if let Some(goal) = active {
        rec.goals[goal].end_frame = rec.frames.len();
    }
    if let Some(out) = env.goal_env_mut().output.as_mut() {
        out.on_frame = None;
    }
    rec
}

impl Recording {
    /// The header of a recording of `env` just after its reset. Its frames begin with the
    /// first one played: the start frame only seeds the first search and is never shown (see
    /// [`crate::tasks::goal::GoalEnv::begin_episode`]).
    /// Measures `frame` (the next one) against the envelope, noting it if it leaves it.
    fn note_envelope(&mut self, meter: &mut EnvelopeMeter, frame: &RecordedFrame, jumped: bool) {
        let before = meter.beyond;
        let dt = 1.0 / self.fps;
        meter.add(&frame.positions, frame.database_frame, jumped, dt);
        if meter.beyond > before {
            let last = meter.last.as_ref().expect("a frame beyond is kept");
            self.events.push(Event::BeyondEnvelope {
                frame: self.frames.len(),
                joint: last.joint.clone(),
                speed_ratio: last.speed_ratio,
                foot_above_m: last.foot_above_m,
            });
        }
    }

    fn start(env: &TaskEnv) -> Self {
        let g = env.goal_env();
        let db = &g.matcher.db;
        let sk = &db.skeleton;
        let mut rec = Self {
            task: env.kind(),
            fps: db.fps,
            step_frames: g.matcher.step_frames,
            joints: sk.names.clone(),
            parents: sk.parents.clone(),
            offsets: sk.offsets.clone(),
            end_sites: sk.end_sites.clone(),
            hips: sk.roles.hips,
            success_radius_m: g.config.success_radius_m,
            frames: Vec::new(),
            goals: Vec::new(),
            obstacles: env.obstacles().map(|e| RecordedObstacles {
                half_extents: e.boxes.iter().map(|b| b.half_extents).collect(),
                axes: e.boxes.iter().map(|b| b.axis).collect(),
                samples: Vec::new(),
                area_center: e.origin,
                area_size: e.inner.config.area_size,
                character_radius_m: e.inner.config.character_radius_m,
            }),
            paths: Vec::new(),
            events: Vec::new(),
            end: End::Time,
        };
        // The boxes at the reset, labelled frame 0: that frame is shown one frame (1/30 s)
        // later, when boxes move at most a couple of centimetres.
        rec.sample_obstacles(env);
        rec
    }

    /// Sets `goal` on the env (and in `obs`) from the current frame on; returns its index.
    fn begin_goal(&mut self, env: &mut TaskEnv, goal: Vec3, obs: &mut [f32]) -> usize {
        env.aim_at(goal, obs);
        let start_frame = self.frames.len();
        self.goals.push(RecordedGoal {
            position: goal,
            // The first goal is there from frame 0; later ones from the frame after a success.
            start_frame: if self.goals.is_empty() {
                0
            } else {
                start_frame
            },
            end_frame: start_frame,
            reached: false,
        });
        self.goals.len() - 1
    }

    /// Records the path `env` follows from now on, and its end as the goal; returns the
    /// goal's index.
    fn note_path(&mut self, env: &TaskEnv) -> usize {
        let path = &env.path_task().expect("the path task").path;
        self.paths.push(RecordedPath {
            points: path.way.points().to_vec(),
            speed: path.speed,
        });
        let start_frame = self.frames.len();
        self.goals.push(RecordedGoal {
            position: env.goal_env().goal,
            start_frame,
            end_frame: start_frame,
            reached: false,
        });
        self.goals.len() - 1
    }

    fn sample_obstacles(&mut self, env: &TaskEnv) {
        if let (Some(obstacles), Some(e)) = (&mut self.obstacles, env.obstacles()) {
            obstacles.samples.push(ObstacleSample {
                frame: self.frames.len().saturating_sub(1),
                centers: e.boxes.iter().map(|b| b.center).collect(),
            });
        }
    }

    /// Seconds recorded.
    pub fn duration_s(&self) -> f32 {
        self.frames.len().saturating_sub(1) as f32 / self.fps
    }
}

/// A random goal in the task's square around the start, at least the minimum distance from
/// the character; in the obstacle task also clear of the boxes and reachable among them as
/// they stand now (after [`GOAL_TRIES`] draws, the first draw).
fn random_goal(env: &TaskEnv, rng: &mut impl Rng) -> Vec3 {
    let g = env.goal_env();
    let c = &g.config;
    let here = ground(g.matcher.root_position);
    let center = env.obstacles().map_or(Vec2::ZERO, |e| e.origin);
    let r = c.goal_range_m;
    let mut first = None;
    for _ in 0..GOAL_TRIES {
        let p = center + Vec2::new(rng.random_range(-r..=r), rng.random_range(-r..=r));
        if p.distance(here) < c.goal_min_distance_m {
            continue;
        }
        first.get_or_insert(p);
        let usable = match env.obstacles() {
            None => true,
            Some(e) => {
                let clear = c.clearance_m + c.character_radius_m;
                e.boxes.iter().all(|b| b.distance(p) >= clear)
                    && reachable(
                        &e.boxes,
                        e.origin,
                        c.area_size / 2.0,
                        PATH_CELL_M,
                        c.character_radius_m,
                        here,
                        p,
                    )
            }
        };
        if usable {
            return Vec3::new(p.x, 0.0, p.y);
        }
    }
    let p = first.unwrap_or(center);
    Vec3::new(p.x, 0.0, p.y)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn goals_parse_with_spaces_and_a_trailing_separator() {
        assert_eq!(
            parse_goals(" 1,2 ; -3.5, 4e0;").unwrap(),
            vec![Vec2::new(1.0, 2.0), Vec2::new(-3.5, 4.0)]
        );
    }

    #[test]
    fn bad_goals_name_the_goal() {
        for (text, needle) in [
            ("1,2;3", "goal 2 \"3\""),
            ("1,2,3", "goal 1"),
            ("a,b", "goal 1"),
            ("1,inf", "goal 1"),
            ("", "no goals"),
            (" ; ", "no goals"),
        ] {
            let e = parse_goals(text).unwrap_err();
            assert!(e.contains(needle), "{text:?}: {e}");
            assert_eq!(e.lines().count(), 1);
        }
    }
}
