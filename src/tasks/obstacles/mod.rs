//! The obstacle task: the goal task among moving boxes, seen through a sensor grid.
//!
//! Observation: the `sensor_channels x cells x cells` occupancy grid (now, then the boxes
//! `sensor_second_channel_s` ahead; with `task.sensor_velocity` two velocity channels after
//! them; with `task.memory_size_m` the memory of what was seen last), then the goal task's state (17 numbers, 29 with `task.observe_previous_query`), then
//! with `task.route_points` the route to the goal (x, z of each point in the character's
//! frame), then with `task.contact_rays` the time to contact along rays ([`contact`]), then
//! with `task.critic_inputs` the [`CRITIC_INPUTS`] that only the value network
//! reads. A
//! collision of the character's circle (`character_radius_m` around the root) with a box ends
//! the episode with a large penalty (see [`GoalEnv::judge`]). With `task.boxes_yield` (the
//! default) the boxes bounce off that circle as off the area's edge, so a collision is always
//! the character walking into a box.

pub mod boxes;
pub mod contact;
mod layout;
pub mod path_field;
pub mod reachability;
mod seeing;
pub mod seen_map;
pub mod space_time;

use crate::motion::block_search::BlockSearch;
use crate::motion::database::Database;
use crate::motion::features::{POSE_DIM, TRAJECTORY_DIM};
use crate::motion::settings::MotionConfig;
use crate::profile::{self, Section};
use crate::rl::env::{Env, ObservationSpec, Step};
use crate::tasks::baseline::STANDING_SPEED_M_PER_S;
use crate::tasks::goal::GoalEnv;
use crate::tasks::obstacles::boxes::{left_of, BoxMotion, BoxRules, MovingBox, SensorGrid};
use crate::tasks::obstacles::contact::ContactRays;
use crate::tasks::obstacles::path_field::PathField;
use crate::tasks::obstacles::seen_map::SeenMap;
use crate::tasks::obstacles::space_time::SpaceTimeField;
use crate::tasks::route::{observe_ahead, Polyline};
use crate::tasks::scripted::LookAheadScratch;
use crate::tasks::TaskConfig;
use glam::{Vec2, Vec3};
pub use layout::{LayoutError, MAX_BOX_DRAWS, MAX_LAYOUT_DRAWS};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;

/// Cell size (m) of the connectivity check's and the path distances' grid.
pub const PATH_CELL_M: f32 = 0.5;
/// The path distances see the boxes as they were up to this many steps ago (boxes move at most
/// 0.5 m, one cell, in 5 steps of 0.2 s): marking the blocked cells is the costly part.
const PATH_REFRESH_STEPS: u32 = 5;
/// How far along the route (m) the look-ahead teacher reads the route's way
/// (`scripted.follow_route`).
const ROUTE_AIM_M: f32 = 1.0;
/// The window (half its side, m), cells (m) and look-ahead (s) of the time to the goal that
/// the planner seeing every box scores its candidates by: far enough for a second's move and
/// the seconds after it, fine enough for gaps between boxes (200 episodes, synthetic: 0.835
/// success; the same planner by the way around the boxes as they stand: 0.81).
const SPACE_TIME_HALF_WINDOW_M: f32 = 7.5;
const SPACE_TIME_CELL_M: f32 = 0.3;
const SPACE_TIME_HORIZON_S: f32 = 5.0;

/// Numbers the value network alone reads with `task.critic_inputs`, after the state: the
/// length of the way to the goal around the boxes as they stand (the progress reward's
/// potential; the policy sees only the straight line), what it adds to the straight line
/// (both over `goal_range_m`), and the way's direction from the character (x left, z forward
/// in its frame). The return jumps when a gap outside the sensor opens or closes; with these
/// the critic sees why.
pub const CRITIC_INPUTS: usize = 4;

/// Cell size (m) of the memory of what the sensor has seen (`task.memory_size_m`): under the
/// default sensor's 0.375 m cells, whatever the sensor's size.
const MEMORY_CELL_M: f32 = 0.25;

/// The goals' half-range (m) at the start of `task.goal_curriculum`.
pub const CURRICULUM_FIRST_GOAL_RANGE_M: f32 = 2.0;

/// Ground-plane point of a world position.
#[inline]
pub fn ground(p: Vec3) -> Vec2 {
    Vec2::new(p.x, p.z)
}

/// How the collisions so far happened, to tell a character that walks into boxes from one
/// that boxes run over.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CollisionStats {
    pub count: u64,
    /// Those in which the character closed the gap faster than the box did: its speed towards
    /// the point of contact was at least the box's.
    pub walked_into: u64,
    /// Sum over collisions of the character's ground speed at contact (m/s).
    pub speed_sum: f64,
}

impl CollisionStats {
    /// Records the first frame of contact between a character at `p` moving at `velocity` and
    /// `hit`.
    fn record(&mut self, p: Vec2, velocity: Vec2, hit: &MovingBox) {
        let towards_box = (hit.closest_point(p) - p).normalize_or_zero();
        self.count += 1;
        if velocity.dot(towards_box) >= -hit.velocity.dot(towards_box) {
            self.walked_into += 1;
        }
        self.speed_sum += velocity.length() as f64;
    }
}

pub struct ObstacleEnv {
    pub inner: GoalEnv,
    pub boxes: Vec<MovingBox>,
    /// The start of the episode: the centre of the boxes' area.
    pub origin: Vec2,
    pub box_motion: BoxMotion,
    /// The way to the goal is solved in a window of `task.area_size` that moves with the
    /// character (a game's level) instead of the boxes' area around `origin` (training).
    pub route_window_follows: bool,
    pub grid: SensorGrid,
    current: Vec<f32>,
    /// The second channel: the boxes `sensor_second_channel_s` from now.
    second: Vec<f32>,
    /// The velocity channels (`task.sensor_velocity`): x, then z, in the character's frame.
    velocity: Vec<f32>,
    /// With `task.memory_size_m`: what the sensor has seen this episode, and the channel the
    /// policy sees of it.
    seen: SeenMap,
    memory: Vec<f32>,
    /// Seconds since the episode began (goals set mid-episode restart the step count, not this).
    clock_s: f32,
    /// Layouts drawn, and how many of them were drawn again because the goal was walled off.
    pub layouts: u64,
    pub layouts_resampled: u64,
    /// Episodes whose layout has fewer boxes than asked, because no layout of them all had
    /// a way through in [`MAX_LAYOUT_DRAWS`] draws.
    pub layouts_thinned: u64,
    /// Collisions so far, and how they happened: see [`CollisionStats`].
    pub collisions: CollisionStats,
    /// Boxes in the next layouts: `obstacle_count`, or fewer early in a training curriculum.
    pub box_count: usize,
    /// The next goals' half-range (m): `goal_range_m`, or less early in `goal_curriculum`.
    pub goal_range: f32,
    /// The next boxes' top speed (m/s): `obstacle_max_speed`, or less early in
    /// `speed_curriculum`.
    pub max_speed: f32,
    /// The share of the next layouts' boxes that stand still: `still_box_share` in
    /// training, 0 in evaluation.
    pub still_share: f32,
    /// Path distances to the goal around the boxes, for the progress reward.
    pub paths: PathField,
    /// With `task.route_points`: the way to the goal around the boxes as they stood at the
    /// last step, from where the character was then (what the policy sees of it).
    pub route: Polyline,
    /// The whole way to the goal around every box, for the planner that sees them all
    /// (`scripted.teacher_sight = "all"`), and the step and goal it was solved for.
    seen_paths: PathField,
    seen_paths_for: Option<(u32, Vec2)>,
    /// The time to the goal around the boxes as they move, near the character, solved with
    /// `seen_paths`.
    seen_times: SpaceTimeField,
    /// Scratch space of that planner: the boxes it sees, and those near enough to matter.
    seen_boxes: Vec<MovingBox>,
    near_boxes: Vec<MovingBox>,
    lookahead: LookAheadScratch,
}

impl ObstacleEnv {
    pub fn new(
        db: Arc<Database>,
        search: Arc<BlockSearch>,
        motion: &MotionConfig,
        config: &TaskConfig,
    ) -> Self {
        let cells = config.sensor_cells;
        Self {
            inner: GoalEnv::new(db, search, motion, config),
            boxes: Vec::with_capacity(config.obstacle_count),
            origin: Vec2::ZERO,
            route_window_follows: false,
            box_motion: BoxMotion::AsTrained,
            grid: SensorGrid {
                cells,
                size: config.sensor_size_m,
                coverage: config.sensor_coverage,
            },
            current: vec![0.0; cells * cells],
            second: vec![0.0; cells * cells],
            velocity: vec![0.0; 2 * cells * cells],
            // The boxes' area and a sensor's width around it, where the character can see.
            seen: SeenMap::new(
                Vec2::ZERO,
                if config.memory_size_m > 0.0 {
                    config.area_size / 2.0 + config.sensor_size_m
                } else {
                    0.0
                },
                MEMORY_CELL_M,
                config.memory_fade_s,
            ),
            memory: vec![0.0; cells * cells],
            clock_s: 0.0,
            layouts: 0,
            layouts_resampled: 0,
            layouts_thinned: 0,
            collisions: CollisionStats::default(),
            box_count: config.obstacle_count,
            goal_range: config.goal_range_m,
            max_speed: config.obstacle_max_speed,
            still_share: 0.0,
            paths: PathField::new(Vec2::ZERO, config.area_size / 2.0, PATH_CELL_M),
            route: Polyline::with_capacity(64),
            seen_paths: PathField::new(Vec2::ZERO, config.area_size / 2.0, PATH_CELL_M),
            seen_paths_for: None,
            seen_times: SpaceTimeField::new(
                SPACE_TIME_HALF_WINDOW_M,
                SPACE_TIME_CELL_M,
                SPACE_TIME_HORIZON_S,
            ),
            seen_boxes: Vec::with_capacity(config.obstacle_count),
            near_boxes: Vec::with_capacity(config.obstacle_count),
            lookahead: LookAheadScratch::default(),
        }
    }

    fn config(&self) -> &TaskConfig {
        &self.inner.config
    }

    fn sense(&mut self) {
        let m = &self.inner.matcher;
        let forward = ground(m.root_rotation * Vec3::Z).normalize_or(Vec2::Y);
        let at = ground(m.root_position);
        self.grid
            .rasterize(&self.boxes, 0.0, at, forward, &mut self.current);
        if self.config().sensor_channels == 2 {
            let ahead = self.config().sensor_second_channel_s;
            self.grid
                .rasterize(&self.boxes, ahead, at, forward, &mut self.second);
        }
        if self.config().sensor_velocity {
            self.grid
                .rasterize_velocity(&self.boxes, at, forward, &mut self.velocity);
        }
        let size = self.config().memory_size_m;
        if size > 0.0 {
            let now = self.clock_s;
            self.seen
                .record(&self.grid, &self.current, at, forward, now);
            let cells = self.grid.cells;
            self.seen
                .observe(cells, size, at, forward, now, &mut self.memory);
        }
    }

    /// Channels of the sensor grid: `sensor_channels`, two more with `sensor_velocity`, one
    /// more with `memory_size_m`.
    pub fn grid_channels(&self) -> usize {
        let c = self.config();
        c.sensor_channels
            + if c.sensor_velocity { 2 } else { 0 }
            + if c.memory_size_m > 0.0 { 1 } else { 0 }
    }

    /// The grid's velocity channels (box velocities, signed); the others hold occupancy or
    /// memory, in 0..1.
    pub fn velocity_channels(&self) -> std::ops::Range<usize> {
        let c = self.config();
        c.sensor_channels..c.sensor_channels + if c.sensor_velocity { 2 } else { 0 }
    }

    /// The current occupancy grid (row-major, rows forward).
    pub fn sensor(&self) -> &[f32] {
        &self.current
    }

    /// The second channel (boxes `sensor_second_channel_s` from now); all zero with one channel.
    pub fn sensor_second(&self) -> &[f32] {
        &self.second
    }

    /// Length of the state: the goal task's, then the route's points, then the rays' times
    /// to contact.
    pub fn state_size(&self) -> usize {
        self.inner.state_size() + 2 * self.config().route_points + self.contact_rays().len()
    }

    /// The rays of `task.contact_rays`.
    pub fn contact_rays(&self) -> ContactRays {
        ContactRays::of(self.config())
    }

    /// Traces [`Self::route`] from the character down the path distances, as last solved
    /// (for the goal, with a way known from where it stands); where no way is known it keeps
    /// the last route, as the progress reward keeps its last distance.
    fn trace_route(&mut self) {
        let c = self.config();
        if c.route_points == 0 {
            return;
        }
        // Enough of the way for the last point, and the corner after it.
        let length = (c.route_points + 1) as f32 * c.route_spacing_m;
        let at = ground(self.inner.matcher.root_position);
        if self.route.is_empty() || self.paths.distance(at).is_finite() {
            self.paths.trace_route(at, length, &mut self.route);
        }
    }

    /// Marks the boxes as they stand in the route's field, first moving its window to the
    /// character where it follows it.
    fn mark_route_field(&mut self) {
        if self.route_window_follows {
            self.paths.follow(ground(self.inner.matcher.root_position));
        }
        let radius = self.config().character_radius_m;
        self.paths.mark_blocked(&self.boxes, radius);
    }

    /// Points the character at a new `goal` mid-episode (a walk through several goals): the
    /// path distances solved and the route traced for it, the progress measured from here,
    /// and the whole observation written again into `obs`.
    pub fn aim_at(&mut self, goal: Vec3, obs: &mut [f32]) {
        self.inner.set_goal(goal);
        let at = ground(self.inner.matcher.root_position);
        self.mark_route_field();
        self.paths.solve(ground(goal), self.solve_until(at));
        let d = self.paths.distance(at);
        self.inner.restart_progress(if d.is_finite() {
            d
        } else {
            self.inner.distance_to_goal()
        });
        self.route.clear();
        self.trace_route();
        self.observe(obs);
    }

    /// Replaces the boxes (a game's obstacles, in the world frame) and writes the observation
    /// of them: the sensor, and the route if the policy sees one. They move on from here at
    /// their velocities, as the task's own boxes do.
    pub fn set_boxes(&mut self, boxes: &[MovingBox], obs: &mut [f32]) {
        self.boxes.clear();
        self.boxes.extend_from_slice(boxes);
        self.sense();
        if self.config().route_points > 0 {
            let at = ground(self.inner.matcher.root_position);
            self.mark_route_field();
            self.paths
                .solve(ground(self.inner.goal), self.solve_until(at));
            self.route.clear();
            self.trace_route();
        }
        self.observe(obs);
    }

    /// [`Self::set_boxes`] for a game that hands its moving boxes over every frame: the
    /// sensor sees them at once, the route takes them in when it is next planned (within
    /// [`PATH_REFRESH_STEPS`] steps, as in training).
    pub fn move_boxes(&mut self, boxes: &[MovingBox], obs: &mut [f32]) {
        self.boxes.clear();
        self.boxes.extend_from_slice(boxes);
        self.sense();
        self.observe(obs);
    }

    /// How far a solve of the route's field must go: to the character in training (the
    /// progress reward needs no more), the whole window where it follows the character, so
    /// that one solve serves every step until the boxes are marked again.
    fn solve_until(&self, at: Vec2) -> Option<Vec2> {
        (!self.route_window_follows).then_some(at)
    }

    fn observe(&self, obs: &mut [f32]) {
        let n = self.current.len();
        obs[..n].copy_from_slice(&self.current);
        let mut at = n;
        if self.config().sensor_channels == 2 {
            obs[n..2 * n].copy_from_slice(&self.second);
            at = 2 * n;
        }
        if self.config().sensor_velocity {
            obs[at..at + 2 * n].copy_from_slice(&self.velocity);
            at += 2 * n;
        }
        if self.config().memory_size_m > 0.0 {
            obs[at..at + n].copy_from_slice(&self.memory);
            at += n;
        }
        let goal_state = self.inner.state_size();
        self.inner.observe(&mut obs[at..at + goal_state]);
        let state = self.state_size();
        let m = &self.inner.matcher;
        let spacing = self.config().route_spacing_m;
        let route_end = at + goal_state + 2 * self.config().route_points;
        observe_ahead(
            &self.route,
            0.0,
            spacing,
            m.root_position,
            m.root_rotation,
            &mut obs[at + goal_state..route_end],
        );
        let forward = ground(m.root_rotation * Vec3::Z).normalize_or(Vec2::Y);
        let position = ground(m.root_position);
        self.contact_rays().observe(
            &self.boxes,
            position,
            forward,
            &mut obs[route_end..at + state],
        );
        if self.config().critic_inputs {
            self.observe_critic(&mut obs[at + state..at + state + CRITIC_INPUTS]);
        }
    }

    /// The critic's inputs ([`CRITIC_INPUTS`]). The way's direction is towards the lowest of
    /// the path distances 0.75 m around the character in 8 directions (zero if none is known).
    fn observe_critic(&self, out: &mut [f32]) {
        let range = self.config().goal_range_m;
        let m = &self.inner.matcher;
        let at = ground(m.root_position);
        let forward = ground(m.root_rotation * Vec3::Z).normalize_or(Vec2::Y);
        let left = left_of(forward);
        let path = self.inner.progress_distance();
        let straight = self.inner.distance_to_goal();
        let mut best = (f32::INFINITY, Vec2::ZERO);
        for k in 0..8 {
            let direction = Vec2::from_angle(k as f32 * std::f32::consts::FRAC_PI_4);
            let d = self.paths.distance(at + 0.75 * direction);
            if d < best.0 {
                best = (d, direction);
            }
        }
        let way = best.1;
        out.copy_from_slice(&[
            path / range,
            (path - straight).max(0.0) / range,
            way.dot(left),
            way.dot(forward),
        ]);
    }

    /// Starts an episode: the goal task's start and goal, then boxes around them.
    pub fn reset_episode(&mut self, rng: &mut impl Rng) {
        self.inner.reset_episode_within(self.goal_range, rng);
        self.origin = ground(self.inner.matcher.root_position);
        self.sample_layout(rng);
        self.seen_paths_for = None;
        self.clock_s = 0.0;
        if self.config().memory_size_m > 0.0 {
            self.seen.clear(self.origin);
        }
        self.sense();
        if self.config().path_progress {
            // The layout check just solved the field for this start.
            let d = self.paths.distance(self.origin);
            self.inner.restart_progress(d);
            self.route.clear();
            self.trace_route();
        }
    }

    /// The distance the progress reward is measured in, given the straight-line `distance`:
    /// the path around the boxes as they stand now (`task.path_progress`), else `distance`.
    /// Where no path is found (the character is against a box, or moving boxes closed the way)
    /// the last one is kept, so that step earns no progress.
    fn progress_distance(&mut self, distance: f32) -> f32 {
        if !self.config().path_progress {
            return distance;
        }
        let goal = ground(self.inner.goal);
        let at = ground(self.inner.matcher.root_position);
        let refresh = self.inner.steps.is_multiple_of(PATH_REFRESH_STEPS);
        if refresh {
            self.mark_route_field();
        }
        // Solved whole, the field serves every step until the boxes are marked again.
        if refresh || !self.route_window_follows {
            self.paths.solve(goal, self.solve_until(at));
        }
        let d = self.paths.distance(at);
        if d.is_finite() {
            d
        } else {
            self.inner.progress_distance()
        }
    }

    /// How many points of the query `trajectory` (normalized, 12 numbers) would put the
    /// character's circle on a box: each of its three future positions, and the points a third
    /// and two thirds of the way to it from the one before (from the character for the first),
    /// each against the boxes where their velocity takes them by that point's time (bounces
    /// not foreseen). 0 to 9.
    pub fn query_hits(&self, trajectory: &[f32]) -> u32 {
        let m = &self.inner.matcher;
        let db = &m.db;
        let mut query = [0f32; TRAJECTORY_DIM];
        query.copy_from_slice(&trajectory[..TRAJECTORY_DIM]);
        db.normalization.denormalize_part(POSE_DIM, &mut query);
        let at = ground(m.root_position);
        let radius = self.config().character_radius_m;
        let (mut from, mut from_s) = (at, 0.0);
        let mut hits = 0;
        for (k, &frames) in db.future_frames.iter().enumerate() {
            let to = ground(
                m.root_position + m.root_rotation * Vec3::new(query[2 * k], 0.0, query[2 * k + 1]),
            );
            let to_s = frames as f32 / db.fps;
            for part in 1..=3 {
                let f = part as f32 / 3.0;
                let (p, t) = (from.lerp(to, f), from_s + (to_s - from_s) * f);
                let hit = self.boxes.iter().any(|b| {
                    let center = b.center + b.velocity * t;
                    // Cheap rejection before the exact distance.
                    center.distance_squared(p) < (b.bounding_radius() + radius).powi(2)
                        && MovingBox { center, ..*b }.touches_circle(p, radius)
                });
                hits += hit as u32;
            }
            (from, from_s) = (to, to_s);
        }
        hits
    }

    /// Whether the character's circle touches a box now.
    pub fn collides(&self) -> bool {
        let p = ground(self.inner.matcher.root_position);
        let r = self.config().character_radius_m;
        self.boxes.iter().any(|b| b.touches_circle(p, r))
    }
}

impl Env for ObstacleEnv {
    fn observation_spec(&self) -> ObservationSpec {
        let c = self.config();
        ObservationSpec {
            state: self.state_size(),
            grid: Some([self.grid_channels(), c.sensor_cells, c.sensor_cells]),
            critic: if c.critic_inputs { CRITIC_INPUTS } else { 0 },
        }
    }

    fn action_size(&self) -> usize {
        TRAJECTORY_DIM
    }

    fn reset(&mut self, seed: u64, obs: &mut [f32]) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        self.reset_episode(&mut rng);
        self.observe(obs);
    }

    /// The goal task's mirror, each sensor grid's columns (x in the character frame)
    /// reversed, the x-velocity channel, the route points' x and the critic's way direction's
    /// x negated, the contact rays turned the other way.
    fn mirror(&self, obs: &mut [f32], action: &mut [f32]) -> bool {
        let cells = self.config().sensor_cells;
        let grid = self.grid_channels() * cells * cells;
        let (grids, rest) = obs.split_at_mut(grid);
        let (state, critic) = rest.split_at_mut(self.state_size());
        let (goal_state, rest) = state.split_at_mut(self.inner.state_size());
        if !self.inner.mirror(goal_state, action) {
            return false;
        }
        let (route, contact) = rest.split_at_mut(2 * self.config().route_points);
        route.iter_mut().step_by(2).for_each(|x| *x = -*x);
        self.contact_rays().mirror(contact);
        grids.chunks_mut(cells).for_each(|row| row.reverse());
        if self.config().sensor_velocity {
            let x = self.config().sensor_channels * cells * cells;
            grids[x..x + cells * cells]
                .iter_mut()
                .for_each(|v| *v = -*v);
        }
        if let Some(x) = critic.get_mut(2) {
            *x = -*x;
        }
        true
    }

    fn set_training_progress(&mut self, fraction: f32) {
        let c = self.config();
        let ramp = |over: f32| {
            if over > 0.0 {
                (fraction / over).min(1.0)
            } else {
                1.0
            }
        };
        let first_range =
            CURRICULUM_FIRST_GOAL_RANGE_M.clamp(c.goal_min_distance_m, c.goal_range_m);
        let box_count = (c.obstacle_count as f32 * ramp(c.obstacle_curriculum)).round();
        let goal_range = first_range + (c.goal_range_m - first_range) * ramp(c.goal_curriculum);
        let max_speed = c.obstacle_max_speed * ramp(c.speed_curriculum);
        let still_share = c.still_box_share;
        self.box_count = box_count as usize;
        self.goal_range = goal_range;
        self.max_speed = max_speed;
        self.still_share = still_share;
    }

    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> Step {
        let hit_scale = self.config().reward_query_hit_scale;
        if hit_scale > 0.0 {
            let hits = self.query_hits(action);
            self.inner.task_reward -= hit_scale * (1.0 - (-(hits as f32)).exp());
        }
        let dt = 1.0 / self.inner.matcher.db.fps;
        let rules = self.box_rules();
        let radius = rules.radius;
        let boxes = &mut self.boxes;
        let stats = &mut self.collisions;
        let mut collision = false;
        let mut last = ground(self.inner.matcher.root_position);
        let start = last;

        // Boxes move and collisions are checked every frame, not only every step.
        self.inner.play_with(action, |event| {
            let p = ground(event.root_position);
            profile::time(Section::Boxes, || {
                for b in boxes.iter_mut() {
                    rules.advance(b, dt, p);
                    if !collision && b.touches_circle(p, radius) {
                        collision = true;
                        stats.record(p, (p - last) / dt, b);
                    }
                }
            });
            last = p;
        });
        self.clock_s += self.inner.step_seconds();
        profile::time(Section::Sensor, || self.sense());
        let distance = self.inner.distance_to_goal();
        let progress_distance = profile::time(Section::PathField, || {
            let d = self.progress_distance(distance);
            self.trace_route();
            d
        });
        let idle_scale = self.config().reward_idle_scale;
        if idle_scale > 0.0 {
            let speed = (ground(self.inner.matcher.root_position) - start).length()
                / self.inner.step_seconds();
            if speed < STANDING_SPEED_M_PER_S && self.way_ahead_is_free() {
                self.inner.task_reward -= idle_scale;
            }
        }
        let step = self.inner.judge(distance, progress_distance, collision);
        self.observe(obs);
        step
    }
}

/// How much of the way ahead must be clear for standing to be idle (m)...
pub const FREE_WAY_M: f32 = 1.0;
/// ...now and this many seconds on, with the boxes moving straight.
const FREE_WAY_AHEAD_S: f32 = 1.0;
/// ...by this much more than the character's radius (m).
const FREE_WAY_MARGIN_M: f32 = 0.1;

impl ObstacleEnv {
    /// How this task moves its boxes (see [`BoxRules`]).
    fn box_rules(&self) -> BoxRules {
        let c = self.config();
        BoxRules {
            motion: self.box_motion,
            origin: self.origin,
            half_area: c.area_size / 2.0,
            yields: c.boxes_yield,
            radius: c.character_radius_m,
        }
    }

    /// Whether the first [`FREE_WAY_M`] of the route (or, without one, of the straight line
    /// to the goal) is clear of every box, now and [`FREE_WAY_AHEAD_S`] on.
    fn way_ahead_is_free(&self) -> bool {
        let at = ground(self.inner.matcher.root_position);
        let goal = ground(self.inner.goal);
        let along = |s: f32| {
            if self.route.is_empty() {
                at + (goal - at).clamp_length_max(s)
            } else {
                self.route.point_at(s)
            }
        };
        let way: [Vec2; 5] = std::array::from_fn(|k| along(FREE_WAY_M * k as f32 / 4.0));
        let clear = self.config().character_radius_m + FREE_WAY_MARGIN_M;
        let reach = FREE_WAY_M + clear + self.config().obstacle_max_speed * FREE_WAY_AHEAD_S;
        self.boxes.iter().all(|b| {
            if (b.center - at).length() > reach + b.bounding_radius() {
                return true;
            }
            let mut later = *b;
            later.drift(FREE_WAY_AHEAD_S);
            way.iter()
                .all(|&p| !b.touches_circle(p, clear) && !later.touches_circle(p, clear))
        })
    }
}

#[cfg(test)]
mod tests;
