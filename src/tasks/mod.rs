//! Tasks built on motion matching, exposed to learning through [`crate::rl::env::Env`].

pub mod baseline;
pub mod goal;
pub mod goal_chain;
pub mod live;
pub mod obstacles;
pub mod path;
pub mod play;
pub mod recording;
pub mod route;
pub mod scripted;
pub mod task_env;

/// The largest ground coordinate (m, either axis) a character is played at, or a goal, path
/// point or box is given at: past it an `f32` position is coarser than 8 mm.
pub const MAX_COORDINATE_M: f32 = 100_000.0;

/// A ground point within [`MAX_COORDINATE_M`], or the error `what` reports.
pub fn check_coordinates(what: &str, x: f32, z: f32) -> Result<(), String> {
    let limit = MAX_COORDINATE_M;
    if x.is_finite() && z.is_finite() && x.abs() <= limit && z.abs() <= limit {
        return Ok(());
    }
    Err(format!(
        "{what}: ({x}, {z}) is not a ground point within {limit} m of the origin (finite, \
         |x| and |z| at most that)"
    ))
}

use crate::validate::{check_ranges, require, ConfigError, Range};
use serde::{Deserialize, Serialize};

/// Which task an experiment runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TaskKind {
    Goal,
    /// The goal task among moving boxes, seen through a sensor grid.
    Obstacles,
    /// Follow a path at its target speed (see [`path`]).
    Path,
    /// The tiny built-in point-mass environment (no motion), for tests and sanity checks.
    PointMass,
}

/// `[task]`: what the character must do.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct TaskConfig {
    pub kind: TaskKind,
    /// Goals are drawn uniformly from the square of this half-size (m) around the start.
    pub goal_range_m: f32,
    pub goal_min_distance_m: f32,
    pub success_radius_m: f32,
    pub max_steps: u32,
    /// Reward per step is `-reward_distance_scale * distance_to_goal_m`...
    pub reward_distance_scale: f32,
    /// ...plus `reward_progress_scale * (distance before - distance after)` (m): potential-based
    /// shaping (Ng et al. 1999), which leaves the best policy unchanged but tells the policy at
    /// once whether a step went the right way. 0 turns it off.
    pub reward_progress_scale: f32,
    /// ...minus `reward_jump_scale * pose_jump` (see [`crate::motion::matching::StepReport`]):
    /// a jump to a pose far from the one playing makes a long blend, and blends make planted
    /// feet slide or the legs stretch. The jump is measured against the database's typical
    /// jump ([`crate::motion::jump_unit`]), so one weight fits every database. 0 turns it off.
    pub reward_jump_scale: f32,
    /// ...plus `reward_success` on the step that reaches the goal. 0 (the default): none,
    /// and the distance term alone pulls the character in. With boxes that yield, standing
    /// still is safe, and a policy that only pays by the step learns to wait out boxes it
    /// could pass; a reward for arriving makes waiting cost what arriving later loses.
    pub reward_success: f32,
    /// A collision ends the episode with a penalty of `reward_distance_scale *
    /// (collision_penalty_steps * distance + goal_range_m)`: standing at that distance for
    /// this many steps. Unset: `max_steps`, a whole episode. A learner that discounts by
    /// `gamma` weighs standing still for ever as only `1 / (1 - gamma)` steps, so fewer steps
    /// make a crash weigh less against never arriving (see docs/obstacle-experiments.md,
    /// "What a collision costs against waiting").
    #[serde(skip_serializing_if = "Option::is_none")]
    pub collision_penalty_steps: Option<u32>,
    // The obstacle task's keys (ignored by the goal task).
    /// ...minus `reward_query_hit_scale * (1 - exp(-hits))`, where `hits` counts the points
    /// of the step's query trajectory that would put the character's circle on a box: a query
    /// that runs into a box is punished when it is written, not seconds later when the
    /// character gets there (the hit reward of Lee et al. 2024, "Utilizing Motion Matching
    /// with Deep Reinforcement Learning for Target Location Tasks"; see
    /// [`obstacles::ObstacleEnv::query_hits`]). 0 turns it off.
    pub reward_query_hit_scale: f32,
    /// Obstacle task: minus this on each step the character stands (moves slower than
    /// [`baseline::STANDING_SPEED_M_PER_S`]) while the way ahead is free (the first
    /// [`obstacles::FREE_WAY_M`] of the route, or of the straight line to the goal, clear of
    /// every box now and one second on): waiting is paid for only when there is nothing to
    /// wait for. 0 turns it off.
    pub reward_idle_scale: f32,
    pub obstacle_count: usize,
    /// Training only: the number of boxes grows linearly from 0 to `obstacle_count` over this
    /// fraction of training (0: always `obstacle_count`). Evaluation always uses the full count.
    pub obstacle_curriculum: f32,
    /// Training only, the curriculum of Lee et al. 2024: goals' half-range grows linearly from
    /// 2 m ([`obstacles::CURRICULUM_FIRST_GOAL_RANGE_M`]) to `goal_range_m` over this fraction
    /// of training (0: always `goal_range_m`)...
    pub goal_curriculum: f32,
    /// ...and the boxes' top speed from 0 to `obstacle_max_speed` over this fraction.
    pub speed_curriculum: f32,
    /// Boxes move at a random velocity below this (m/s).
    pub obstacle_max_speed: f32,
    /// Training only: this share of each layout's boxes stands still, as a game's level is
    /// still geometry with some moving things among it; standing never clears a still box.
    /// Evaluation always draws every box moving (0: training does too).
    pub still_box_share: f32,
    /// The character is a solid body to the boxes: a box that would move into its circle
    /// bounces off it, as at the area's edge, so every collision is the character walking
    /// into a box. `false`: boxes sweep over the character (a harder setting, in which no
    /// controller can always escape a 10 m wall).
    pub boxes_yield: bool,
    /// Box lengths are uniform in (0.5, this] m.
    pub obstacle_max_length: f32,
    /// Box widths are uniform in this range (m).
    pub obstacle_width: [f32; 2],
    /// Side of the square (m) around the start that holds the boxes; they bounce at its edge.
    pub area_size: f32,
    /// The character is a circle of this radius (m) around its root for collisions.
    pub character_radius_m: f32,
    /// Boxes start at least this far (m) from the start and the goal.
    pub clearance_m: f32,
    /// Obstacle task: measure the progress reward along the shortest path around the boxes
    /// (recomputed every step on a 0.5 m grid) instead of in a straight line, so going around
    /// a wall is not punished.
    pub path_progress: bool,
    /// Sensor grid: `sensor_cells` x `sensor_cells` over `sensor_size_m` around the character.
    pub sensor_cells: usize,
    pub sensor_size_m: f32,
    /// 1: the current grid; 2: also a second grid that shows the boxes' motion (below).
    pub sensor_channels: usize,
    /// The second channel shows the boxes where they will be this many seconds from now
    /// (negative: where they were, i.e. a previous grid), in the character's current frame.
    /// One 0.2 s step moves a box at most 0.1 m, under a third of a cell, so a previous-step
    /// grid barely shows motion; a second ahead it is up to 0.5 m.
    pub sensor_second_channel_s: f32,
    /// Two more sensor channels after those: each cell's box velocity in the character's
    /// frame (x left, z forward; m/s; 0 where there is no box), as DeepLoco's high-level
    /// controller saw its obstacles. The scripted baseline does not read them.
    pub sensor_velocity: bool,
    /// Each cell holds the fraction of it the boxes cover (4 x 4 samples; at least 1/16 where
    /// a box overlaps it), not 1 for any overlap: where in the cell a wall's edge lies.
    pub sensor_coverage: bool,
    /// Obstacle task: give the value network (not the policy) privileged inputs during
    /// training, an asymmetric critic: the way to the goal around the boxes (its length, the
    /// progress reward's potential, and its first direction; see
    /// [`obstacles::CRITIC_INPUTS`]). The policy's inputs, and so `eval` and `play`, are
    /// unchanged. Needs `path_progress`.
    pub critic_inputs: bool,
    /// Obstacle task: the policy also sees this many points of the way to the goal around
    /// the boxes as they stand (the path distances' shortest way, pulled taut), each
    /// `route_spacing_m` further along, in its frame (x left, z forward), after the state:
    /// the route a game's path planner would hand its controller. Recomputed every step.
    /// 0 (the default): the sensor alone, as in the paper. Needs `path_progress`.
    pub route_points: usize,
    pub route_spacing_m: f32,
    /// Obstacle task: the policy also sees, after the route, the time to contact along this
    /// many headings at each of `contact_speeds_m_s` (see [`obstacles::contact`]): how soon
    /// walking straight that way would touch a box moving on as it moves, over
    /// `contact_horizon_s`, as a fraction of it (1: free). 0 (the default): not seen.
    pub contact_rays: usize,
    pub contact_speeds_m_s: [f32; 2],
    pub contact_horizon_s: f32,
    /// Obstacle task: one more sensor channel, a memory of what the sensor has seen (see
    /// [`seen_map::SeenMap`]): `sensor_cells` x `sensor_cells` over this many metres around
    /// the character in its frame, each cell the most occupied place seen in it, faded over
    /// `memory_fade_s` seconds. 0 (the default): no memory, as in the paper.
    pub memory_size_m: f32,
    pub memory_fade_s: f32,
    /// Append the query of the previous step (the 12 normalized numbers the task was given;
    /// zeros at an episode's start) to the state: a memory of which way the policy committed.
    pub observe_previous_query: bool,
    /// `[task.path]`: the path task's paths and reward (ignored by the other tasks).
    pub path: path::PathConfig,
}

impl Default for TaskConfig {
    fn default() -> Self {
        Self {
            kind: TaskKind::Goal,
            goal_range_m: 10.0,
            goal_min_distance_m: 1.0,
            success_radius_m: 0.5,
            max_steps: 1000,
            reward_distance_scale: 0.1,
            reward_progress_scale: 1.0,
            reward_jump_scale: 0.0,
            reward_success: 0.0,
            collision_penalty_steps: None,
            reward_query_hit_scale: 0.0,
            reward_idle_scale: 0.0,
            obstacle_count: 200,
            obstacle_curriculum: 0.0,
            goal_curriculum: 0.0,
            speed_curriculum: 0.0,
            obstacle_max_speed: 0.5,
            still_box_share: 0.0,
            boxes_yield: true,
            obstacle_max_length: 10.0,
            obstacle_width: [0.2, 0.6],
            area_size: 40.0,
            character_radius_m: 0.3,
            clearance_m: 1.0,
            path_progress: true,
            sensor_cells: 16,
            sensor_size_m: 6.0,
            sensor_channels: 2,
            sensor_second_channel_s: 1.0,
            sensor_velocity: false,
            sensor_coverage: false,
            critic_inputs: false,
            route_points: 0,
            route_spacing_m: 1.0,
            contact_rays: 0,
            contact_speeds_m_s: [1.3, 3.0],
            contact_horizon_s: 2.0,
            memory_size_m: 0.0,
            memory_fade_s: 10.0,
            observe_previous_query: false,
            path: path::PathConfig::default(),
        }
    }
}

/// `[task]`'s ranges (see [`Range`]).
pub const RANGES: &[Range] = &[
    Range::above("goal_range_m", 0.0, 500.0),
    Range::closed("goal_min_distance_m", 0.0, 500.0),
    Range::above("success_radius_m", 0.0, 10.0),
    Range::closed("max_steps", 1.0, 100_000.0),
    Range::above("reward_distance_scale", 0.0, 100.0),
    Range::closed("reward_progress_scale", 0.0, 100.0),
    Range::closed("reward_jump_scale", 0.0, 100.0),
    Range::closed("reward_success", 0.0, 1000.0),
    Range::closed("collision_penalty_steps", 1.0, 100_000.0),
    Range::closed("reward_query_hit_scale", 0.0, 100.0),
    Range::closed("reward_idle_scale", 0.0, 100.0),
    Range::closed("obstacle_count", 0.0, 1000.0),
    Range::closed("obstacle_curriculum", 0.0, 1.0),
    Range::closed("goal_curriculum", 0.0, 1.0),
    Range::closed("speed_curriculum", 0.0, 1.0),
    Range::closed("obstacle_max_speed", 0.0, 5.0),
    Range::closed("still_box_share", 0.0, 1.0),
    Range::above("obstacle_max_length", 0.0, 50.0),
    Range::above("obstacle_width", 0.0, 5.0),
    Range::above("area_size", 0.0, 200.0),
    Range::above("character_radius_m", 0.0, 2.0),
    Range::closed("clearance_m", 0.0, 20.0),
    Range::closed("sensor_cells", 1.0, 64.0),
    Range::above("sensor_size_m", 0.0, 50.0),
    Range::closed("sensor_channels", 1.0, 2.0),
    Range::closed("sensor_second_channel_s", -5.0, 5.0),
    Range::closed("route_points", 0.0, 32.0),
    Range::above("route_spacing_m", 0.0, 10.0),
    Range::closed("contact_rays", 0.0, obstacles::contact::MAX_RAYS as f64),
    Range::closed("contact_speeds_m_s", 0.0, 10.0),
    Range::above("contact_horizon_s", 0.0, 10.0),
    Range::closed("memory_size_m", 0.0, 100.0),
    Range::above("memory_fade_s", 0.0, 1000.0),
];

impl TaskConfig {
    /// Every key in its range ([`RANGES`]), and the keys that bound each other consistent.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_ranges("task", self, RANGES)?;
        check_ranges("task", self, path::RANGES)?;
        self.path.validate()?;
        let d = self.goal_min_distance_m;
        require(
            d >= 0.0 && d < self.goal_range_m,
            "task.goal_min_distance_m",
            || format!("must be in [0, task.goal_range_m), got {d}"),
        )?;
        let [w0, w1] = self.obstacle_width;
        require(w0 <= w1, "task.obstacle_width", || {
            format!("must be [min, max] with min <= max, got [{w0}, {w1}]")
        })?;
        require(
            !self.critic_inputs || self.path_progress,
            "task.critic_inputs",
            || "needs task.path_progress = true (its inputs are the path distances)".into(),
        )?;
        require(
            self.route_points == 0 || self.path_progress,
            "task.route_points",
            || "needs task.path_progress = true (the route is the path distances' way)".into(),
        )?;
        let inside = self.kind != TaskKind::Obstacles || 2.0 * self.goal_range_m <= self.area_size;
        require(inside, "task.goal_range_m", || {
            format!(
                "({}) must keep goals inside task.area_size ({})",
                self.goal_range_m, self.area_size
            )
        })?;
        Ok(())
    }
}
