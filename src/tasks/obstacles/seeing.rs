//! The obstacle task seen as the privileged planner sees it: the boxes themselves (every one,
//! or those in the sensor's square), the way to the goal around them and the time to it among
//! them as they move, for the teacher's velocity and its judgement of a policy's queries.

use super::{ground, ObstacleEnv, PATH_REFRESH_STEPS, ROUTE_AIM_M};
use crate::profile::{self, Section};
use crate::tasks::obstacles::boxes::MovingBox;
use crate::tasks::scripted::{gather_near, BoxWorld, ScriptedConfig, Sight};
use glam::{Vec2, Vec3};

impl ObstacleEnv {
    /// The scripted planner's velocity (world) towards the wanted `desired` as if it saw the
    /// boxes themselves (`sight`: every box, or those in the sensor's range; see [`Sight`]):
    /// a privileged teacher (`scripted.teacher_sight`) and a yardstick (`mmrl bench oracle`),
    /// not a controller. Where a candidate ends is scored by the time to the goal around the
    /// boxes as they move (a [`SpaceTimeField`] over the next [`SPACE_TIME_HORIZON_S`] s near
    /// the character), beyond it by the way around them as they stand. Seeing every box, both
    /// are solved again every [`PATH_REFRESH_STEPS`] steps (as the progress reward's blocked
    /// cells are) and for a new goal; seeing what is in range, every step. `policy_query`: the
    /// taught policy's mean query, followed as `scripted.follow_policy` says.
    pub fn velocity_seeing(
        &mut self,
        scripted: &ScriptedConfig,
        desired: Vec3,
        sight: Sight,
        policy_query: Option<&[f32]>,
    ) -> Vec3 {
        self.plan_seeing(scripted, desired, sight, policy_query, None)
    }

    /// What the look-ahead planner (`scripted.lookahead_steps` > 0, seeing as `sight` says)
    /// would pay for each of `queries` (12 normalized trajectory numbers each: a mixture
    /// policy's component means) as its next step, into `costs` (metres, one per query; see
    /// [`ScriptedConfig::query_costs`]). False, and nothing written, without a look-ahead.
    pub fn query_costs_seeing(
        &mut self,
        scripted: &ScriptedConfig,
        sight: Sight,
        queries: &[f32],
        costs: &mut [f32],
    ) -> bool {
        if scripted.lookahead_steps == 0 || sight == Sight::Sensor {
            return false;
        }
        let desired = scripted.desired_velocity(self.inner.matcher.root_position, self.inner.goal);
        self.plan_seeing(scripted, desired, sight, None, Some((queries, costs)));
        true
    }

    /// [`Self::velocity_seeing`], or with `score` the costs of its queries instead (the
    /// returned velocity is then zero).
    fn plan_seeing(
        &mut self,
        scripted: &ScriptedConfig,
        desired: Vec3,
        sight: Sight,
        policy_query: Option<&[f32]>,
        score: Option<(&[f32], &mut [f32])>,
    ) -> Vec3 {
        let radius = self.config().character_radius_m + scripted.seeing_margin_m;
        let goal = ground(self.inner.goal);
        let steps = self.inner.steps;
        let speed = scripted.run_speed;
        let m = &self.inner.matcher;
        // Seeing every box, the boxes themselves; in range, a copy of those in the square.
        let seen: &[MovingBox] = match sight {
            Sight::Range => {
                let at = ground(m.root_position);
                let forward = ground(m.root_rotation * Vec3::Z).normalize_or(Vec2::Y);
                let half = self.grid.size / 2.0;
                self.seen_boxes.clear();
                self.seen_boxes.extend(
                    self.boxes
                        .iter()
                        .filter(|b| b.overlaps_square(at, forward.perp(), forward, half)),
                );
                &self.seen_boxes
            }
            // (Through the sensor the planner is `ScriptedConfig::avoid`, not this one.)
            Sight::All | Sight::Sensor => &self.boxes,
        };
        let stale = sight == Sight::Range
            || self.seen_paths_for.is_none_or(|(at, for_goal)| {
                steps < at || steps >= at + PATH_REFRESH_STEPS || for_goal != goal
            });
        if stale {
            let c = &self.inner.config;
            // Where a game plays it, the window follows the character as the route's does.
            if self.route_window_follows {
                self.seen_paths.follow(ground(m.root_position));
            } else {
                self.seen_paths.recenter(self.origin);
            }
            let window = (self.seen_paths.window_center(), c.area_size / 2.0);
            profile::time(Section::TeacherPaths, || {
                self.seen_paths
                    .compute(seen, c.character_radius_m, goal, None)
            });
            self.seen_paths_for = Some((steps, goal));
            let paths = &self.seen_paths;
            profile::time(Section::SpaceTime, || {
                self.seen_times.compute(
                    ground(self.inner.matcher.root_position),
                    speed,
                    seen,
                    window,
                    radius,
                    goal,
                    c.success_radius_m,
                    |p| paths.distance(p) / speed,
                )
            });
        }
        let planned_at = self.seen_paths_for.map_or(steps, |(at, _)| at);
        let since = (steps - planned_at) as f32 * self.inner.step_seconds();
        let ends_at = since + scripted.horizon_s;
        let (paths, times) = (&self.seen_paths, &self.seen_times);
        if scripted.lookahead_steps > 0 {
            let c = &self.inner.config;
            let horizon_s = (scripted.lookahead_steps + 1) as f32 * self.inner.step_seconds();
            let rules = self.box_rules();
            let near = &mut self.near_boxes;
            gather_near(seen, m, desired.length(), horizon_s, radius, near);
            let world = BoxWorld {
                boxes: near,
                rules,
                margin: scripted.seeing_margin_m,
                goal,
                success_radius: c.success_radius_m,
            };
            let to_go = |p: Vec2, t: f32| match times.time_to_goal(p, since + t) {
                Some(t) => t.is_finite().then_some(t * speed),
                None => Some(paths.distance(p)).filter(|d| d.is_finite()),
            };
            // The side the route takes: the way the policy is told (navigate), where it has one.
            let at = ground(m.root_position);
            let route_way = (!self.route.is_empty())
                .then(|| (self.route.point_at(ROUTE_AIM_M) - at).normalize_or_zero())
                .filter(|d| *d != Vec2::ZERO);
            let bias = |v: Vec3| {
                // Standing is as far off the route's way as stepping at right angles to it.
                let off_route = match route_way {
                    Some(way) => 0.5 * (1.0 - ground(v).normalize_or_zero().dot(way)),
                    None => 0.0,
                };
                scripted.follow_cost(m, v, policy_query) + scripted.follow_route * off_route
            };
            if let Some((queries, costs)) = score {
                scripted.query_costs(queries, m, &world, to_go, &mut self.lookahead, costs);
                return Vec3::ZERO;
            }
            return scripted.plan_ahead(desired, m, &world, to_go, bias, &mut self.lookahead);
        }
        let to_go = |p: Vec2| match times.time_to_goal(p, ends_at) {
            Some(t) => t.is_finite().then_some(t * speed),
            None => Some(paths.distance(p)).filter(|d| d.is_finite()),
        };
        let near = &mut self.near_boxes;
        scripted.avoid_seeing_all(desired, m, radius, seen, to_go, goal, near, policy_query)
    }
}
