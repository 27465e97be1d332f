//! The look-ahead planner: the all-seeing teacher that tries its candidates on the character.
//!
//! The sampled planner ([`ScriptedConfig::avoid_seeing_all`]) predicts a candidate by one
//! search and the clip it lands on, played for a second: the character it imagines never asks
//! again, never blends, and cannot stop half-way. This one plays each candidate on a copy of
//! the matcher for a control step, exactly as the task will, with the boxes near it moving as
//! the task moves them (bouncing off the area's edge and off the character), and then carries
//! it on for `lookahead_steps` more steps two ways: holding the candidate's velocity, and
//! asking to stand. A candidate is as good as its better carrying-on: one that can still stop
//! short of a box is not a collision, one whose every way on meets a box is. Where both ways
//! end is scored by the time to the goal among the moving boxes, as the sampled planner scores.
//!
//! Since boxes yield to the character, a character that can stop in time is never hit; what
//! remains are the states from which no carrying-on stops in time, which the look-ahead sees
//! coming a second earlier than a play-out of one clip does.

use super::config::ScriptedConfig;
use super::query::trajectory_towards;
use super::{HIT_COST, UNREACHABLE_COST};
use crate::motion::features::{POSE_DIM, TRAJECTORY_DIM};
use crate::motion::matching::Matcher;
use crate::profile::{self, Section};
use crate::tasks::obstacles::boxes::{BoxRules, MovingBox};
use crate::tasks::obstacles::ground;
use glam::{Vec2, Vec3};

/// The boxes near the character and how the task moves them: what the look-ahead plays its
/// candidates among. Everything in world coordinates.
pub struct BoxWorld<'a> {
    /// The boxes close enough to matter within the look-ahead.
    pub boxes: &'a [MovingBox],
    /// How the task moves them, and the character's radius it judges contacts at.
    pub rules: BoxRules,
    /// Room (m) the plan would rather keep beyond the radius: a plan that comes closer pays
    /// for it ([`CLEARANCE_COST`]), as a touch costs more than any way round.
    pub margin: f32,
    pub goal: Vec2,
    pub success_radius: f32,
}

/// The look-ahead's scratch space, reused from call to call so that teaching allocates nothing.
#[derive(Default)]
pub struct LookAheadScratch {
    /// The boxes after a candidate's first step.
    first: Vec<MovingBox>,
    /// The boxes along one carrying-on.
    branch: Vec<MovingBox>,
}

/// What a plan pays (m) for passing a box with no room of the margin left (less with some).
pub const CLEARANCE_COST: f32 = 2.0;

/// What a candidate pays (m) when holding it on would meet a box and it is saved only by
/// turning away or stopping after its first step: of the candidates that are clear held on,
/// the planner takes one, so that its answers hold from step to step.
const SWERVE_COST: f32 = 2.0;

/// Headings the descending carrying-on looks down the way left in.
const DESCENT_HEADINGS: usize = 16;

/// How a plan carries on after its first step.
#[derive(Clone, Copy)]
enum CarryOn {
    /// Asking for the first step's velocity again.
    Hold(Vec3),
    Stand,
    /// Down the way left, re-aimed every step ([`ScriptedConfig::descent`]).
    Descend,
}

/// How one played-out plan ended.
struct Outcome {
    /// Seconds from now of the first frame on which the character touched a box.
    hit_s: Option<f32>,
    /// Seconds from now at which the goal was reached (judged at a step's end, as the task).
    arrived_s: Option<f32>,
    end: Vec2,
    end_s: f32,
    /// The least room (m) between the character's circle and a box along the plan.
    closest_m: f32,
}

impl ScriptedConfig {
    /// The velocity (world) the look-ahead planner asks for: of the candidates (standing,
    /// walking and, wanted faster, the wanted speed of `desired`, in `directions` headings
    /// around the character's facing) the one whose better carrying-on reaches the goal
    /// soonest without touching a box. `to_go(p, t)` is the way left (metres at `run_speed`)
    /// from world point `p` reached `t` s from now (`None`: not known); `bias(v)` is added to
    /// candidate `v`'s cost.
    pub fn plan_ahead(
        &self,
        desired: Vec3,
        character: &Matcher,
        world: &BoxWorld,
        to_go: impl Fn(Vec2, f32) -> Option<f32>,
        bias: impl Fn(Vec3) -> f32,
        scratch: &mut LookAheadScratch,
    ) -> Vec3 {
        let speed = desired.length();
        if speed < 1e-4 {
            return desired;
        }
        let walk = speed.min(self.walk_speed);
        let faster = if speed > walk + 1e-3 {
            self.directions
        } else {
            0
        };
        let facing = character.root_rotation;
        let mut best = (f32::INFINITY, Vec3::ZERO);
        for (s, headings) in [(0.0, 1), (walk, self.directions), (speed, faster)] {
            for k in 0..headings {
                let angle = k as f32 * std::f32::consts::TAU / headings as f32;
                let v = facing * (Vec3::new(angle.sin(), 0.0, angle.cos()) * s);
                let cost = self.candidate_cost(v, character, world, &to_go, scratch) + bias(v);
                if cost < best.0 {
                    best = (cost, v);
                }
            }
        }
        best.1
    }

    /// What candidate `v` costs: its first step played as the task will play it, then the
    /// better of holding `v` and standing for `lookahead_steps` more.
    fn candidate_cost(
        &self,
        v: Vec3,
        character: &Matcher,
        world: &BoxWorld,
        to_go: &impl Fn(Vec2, f32) -> Option<f32>,
        scratch: &mut LookAheadScratch,
    ) -> f32 {
        let ask = |m: &Matcher, query: &mut [f32]| trajectory_towards(m, v, self, query);
        self.plan_cost(ask, v, character, world, to_go, scratch)
    }

    /// What each of the queries `queries` (12 normalized trajectory numbers each, in the
    /// character's frame, as a policy writes them) costs the character, judged as the
    /// candidates are: its first step played as written, then the better carrying-on of
    /// holding the velocity it ends on, standing and descending. Written into `costs` (metres,
    /// one per query): what the teacher would pay for taking each of a policy's proposals.
    pub fn query_costs(
        &self,
        queries: &[f32],
        character: &Matcher,
        world: &BoxWorld,
        to_go: impl Fn(Vec2, f32) -> Option<f32>,
        scratch: &mut LookAheadScratch,
        costs: &mut [f32],
    ) {
        for (query, cost) in queries.chunks_exact(TRAJECTORY_DIM).zip(costs.iter_mut()) {
            let hold = query_velocity(character, query);
            let ask = |_: &Matcher, out: &mut [f32]| out.copy_from_slice(query);
            *cost = self.plan_cost(ask, hold, character, world, &to_go, scratch);
        }
    }

    /// What a plan costs whose first step asks `first` (writing its query) and whose holding
    /// on asks for velocity `hold`: the first step played as the task will play it, then the
    /// better of holding, standing and descending for `lookahead_steps` more; and, if the
    /// first step stands, its [`Self::stall_cost`].
    fn plan_cost(
        &self,
        first_query: impl Fn(&Matcher, &mut [f32]),
        hold: Vec3,
        character: &Matcher,
        world: &BoxWorld,
        to_go: &impl Fn(Vec2, f32) -> Option<f32>,
        scratch: &mut LookAheadScratch,
    ) -> f32 {
        let mut first = character.clone();
        scratch.first.clear();
        scratch.first.extend_from_slice(world.boxes);
        let mut outcome = Outcome {
            hit_s: None,
            arrived_s: None,
            end: ground(character.root_position),
            end_s: 0.0,
            closest_m: f32::INFINITY,
        };
        self.play_steps(
            &mut first,
            &mut scratch.first,
            world,
            |m, _, query| first_query(m, query),
            1,
            &mut outcome,
        );
        let stall = self.stall_cost(character, outcome.end, world);
        if outcome.hit_s.is_some() || outcome.arrived_s.is_some() || self.lookahead_steps == 0 {
            return self.outcome_cost(&outcome, world, to_go) + stall;
        }
        let mut best = f32::INFINITY;
        for carry_on in [CarryOn::Hold(hold), CarryOn::Stand, CarryOn::Descend] {
            if matches!(carry_on, CarryOn::Stand) && best < HIT_COST / 2.0 {
                break; // holding on is clear: the candidate is what holding it costs
            }
            let mut m = first.clone();
            scratch.branch.clear();
            scratch.branch.extend_from_slice(&scratch.first);
            let mut branch = Outcome { ..outcome };
            let steps = self.lookahead_steps;
            let velocity = |m: &Matcher, t: f32| match carry_on {
                CarryOn::Hold(v) => v,
                CarryOn::Stand => Vec3::ZERO,
                CarryOn::Descend => self.descent(m, world, to_go, t),
            };
            self.play_steps(
                &mut m,
                &mut scratch.branch,
                world,
                |m, t, query| trajectory_towards(m, velocity(m, t), self, query),
                steps,
                &mut branch,
            );
            let swerve = match carry_on {
                CarryOn::Hold(_) => 0.0,
                _ => SWERVE_COST,
            };
            best = best.min(self.outcome_cost(&branch, world, to_go) + swerve);
        }
        best + stall
    }

    /// What a plan pays ([`ScriptedConfig::standing_cost_m`]) whose first step, from where
    /// `character` stands, ends at `end`: all of it for standing, nothing for walking on.
    /// Nothing either within the look-ahead's walk of the goal, where the plans see the
    /// arrival itself and a game's character waits for its next goal.
    fn stall_cost(&self, character: &Matcher, end: Vec2, world: &BoxWorld) -> f32 {
        let at = ground(character.root_position);
        let step_s = character.step_seconds();
        let near = self.walk_speed * (self.lookahead_steps + 1) as f32 * step_s;
        if self.standing_cost_m == 0.0 || at.distance(world.goal) < near {
            return 0.0;
        }
        let speed = end.distance(at) / step_s;
        self.standing_cost_m * (1.0 - speed / self.walk_speed).max(0.0)
    }

    /// The velocity (world) down the way left from where `m` stands `t` s from now: towards
    /// the best of [`DESCENT_HEADINGS`] points one control step away at the wanted speed, or
    /// standing when none is better than staying.
    fn descent(
        &self,
        m: &Matcher,
        world: &BoxWorld,
        to_go: &impl Fn(Vec2, f32) -> Option<f32>,
        t: f32,
    ) -> Vec3 {
        let at = ground(m.root_position);
        let wanted =
            self.desired_velocity(m.root_position, Vec3::new(world.goal.x, 0.0, world.goal.y));
        let speed = wanted.length();
        let step_s = m.step_seconds();
        let later = t + step_s;
        let mut best = (to_go(at, later).unwrap_or(f32::INFINITY), Vec3::ZERO);
        for k in 0..DESCENT_HEADINGS {
            let dir = Vec2::from_angle(k as f32 * std::f32::consts::TAU / DESCENT_HEADINGS as f32);
            let cost = to_go(at + dir * speed * step_s, later).unwrap_or(f32::INFINITY);
            if cost < best.0 {
                best = (cost, Vec3::new(dir.x, 0.0, dir.y) * speed);
            }
        }
        best.1
    }

    /// Plays `steps` control steps on `m` among `boxes`, each asking the query `ask(m, t, out)`
    /// writes (`t`: seconds from now), recording a hit, an arrival and where it ended in
    /// `outcome` (which holds where it starts).
    fn play_steps(
        &self,
        m: &mut Matcher,
        boxes: &mut [MovingBox],
        world: &BoxWorld,
        ask: impl Fn(&Matcher, f32, &mut [f32]),
        steps: usize,
        outcome: &mut Outcome,
    ) {
        let dt = 1.0 / m.db.fps;
        let mut query = [0f32; TRAJECTORY_DIM];
        for _ in 0..steps {
            ask(m, outcome.end_s, &mut query);
            let mut clock = outcome.end_s;
            let mut hit = None;
            let closest = &mut outcome.closest_m;
            profile::time(Section::TeacherSearch, || {
                m.step(&query, |event| {
                    clock += dt;
                    if hit.is_some() {
                        return;
                    }
                    let at = ground(event.root_position);
                    for b in boxes.iter_mut() {
                        world.rules.advance(b, dt, at);
                        let room = b.distance(at) - world.rules.radius;
                        *closest = closest.min(room);
                        if room < 0.0 {
                            hit = Some(clock);
                        }
                    }
                });
            });
            outcome.end = ground(m.root_position);
            outcome.end_s = clock;
            if hit.is_some() {
                outcome.hit_s = hit;
                return;
            }
            if outcome.end.distance(world.goal) < world.success_radius {
                outcome.arrived_s = Some(clock);
                return;
            }
        }
    }

    /// A plan's cost in metres at `run_speed`: the time it takes to the goal (its own, if it
    /// arrives; else its length plus `to_go` from its end), and a hit costing more than any
    /// way round, less the later it comes.
    fn outcome_cost(
        &self,
        outcome: &Outcome,
        world: &BoxWorld,
        to_go: &impl Fn(Vec2, f32) -> Option<f32>,
    ) -> f32 {
        let elapsed = outcome.end_s * self.run_speed;
        if let Some(t) = outcome.arrived_s {
            return t * self.run_speed;
        }
        let rest = to_go(outcome.end, outcome.end_s)
            .unwrap_or_else(|| UNREACHABLE_COST + outcome.end.distance(world.goal));
        let hit = outcome.hit_s.map_or(0.0, |t| HIT_COST - 100.0 * t);
        let crowding = if world.margin > 0.0 {
            CLEARANCE_COST * ((world.margin - outcome.closest_m) / world.margin).clamp(0.0, 1.0)
        } else {
            0.0
        };
        elapsed + rest + hit + crowding
    }
}

/// The velocity (world) a query (12 normalized trajectory numbers) ends on: between its last
/// two future points, which the springs have brought nearest the velocity it asks for.
fn query_velocity(character: &Matcher, query: &[f32]) -> Vec3 {
    let db = &character.db;
    let mut raw = [0f32; TRAJECTORY_DIM];
    raw.copy_from_slice(&query[..TRAJECTORY_DIM]);
    db.normalization.denormalize_part(POSE_DIM, &mut raw);
    let [.., before, last] = db.future_frames;
    let seconds = (last - before) as f32 / db.fps;
    let step = Vec3::new(raw[4] - raw[2], 0.0, raw[5] - raw[3]);
    character.root_rotation * step / seconds.max(1e-3)
}
