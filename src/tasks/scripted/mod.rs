//! The scripted controller: what a game's gamepad controller would ask motion matching for.
//!
//! It wants a velocity towards the goal (run when far, walk when near, slowing to a stop at the
//! goal) and to face where it goes, predicts the next second of root motion with critically
//! damped springs from the character's current velocity and facing, and turns the prediction
//! into the 12 trajectory numbers of the query.

use crate::motion::features::TRAJECTORY_DIM;
use crate::motion::matching::Matcher;
use crate::motion::spring::predict_position;
use crate::profile::{self, Section};
mod config;
mod grid_view;
pub mod lookahead;
pub mod query;

pub use config::{PathQuery, Planner, PlayOut, ScriptedConfig, Sight, RANGES};
pub use lookahead::{BoxWorld, LookAheadScratch};
pub use query::trajectory_towards;

use crate::tasks::obstacles::boxes::{MovingBox, SensorGrid};
use glam::{Quat, Vec2, Vec3};
use grid_view::GridView;

impl ScriptedConfig {
    /// Steers the wanted velocity `desired` (world, towards the goal) around the boxes the
    /// sensor grid shows, re-planning every step as a game's local navigation would (see
    /// [`Planner`]). `character` plays the queries (its velocity and facing are the start of
    /// every play-out), `radius` is its size; the goal is seen through `goal_local` (character
    /// frame, x left, z forward). Cells occupied in `cells` (now) or in `ahead` (where the boxes
    /// are going; may be all zero) are avoided alike.
    #[allow(clippy::too_many_arguments)]
    pub fn avoid(
        &self,
        desired: Vec3,
        character: &Matcher,
        radius: f32,
        grid: &SensorGrid,
        cells: &[f32],
        ahead: &[f32],
        goal_local: Vec2,
    ) -> Vec3 {
        let speed = desired.length();
        if speed < 1e-4 {
            return desired;
        }
        let view = GridView { grid, cells, ahead };
        let rotation = character.root_rotation;
        let local = match self.planner {
            Planner::Path => self.follow_path(&view, speed, goal_local),
            Planner::Sampled => self.sample(&view, character, speed, radius, goal_local),
        };
        rotation * Vec3::new(local.x, 0.0, local.y)
    }

    /// [`Planner::Path`]: a shortest path (8-connected, cells next to an occupied cell avoided)
    /// from the character's cell to the goal's cell, or (goal outside the grid) to the border
    /// cell that is cheapest counting the straight-line rest of the way to the goal; the
    /// character heads for the path's cell ~1 m ahead, and walks when something is close
    /// ahead. Returns the velocity in the character frame.
    fn follow_path(&self, view: &GridView, speed: f32, goal_local: Vec2) -> Vec2 {
        let n = view.grid.cells;
        let blocked = view.blocked();
        let start = (n / 2) * n + n / 2;
        // From the character's cell (it may itself be "blocked": leave it anyway).
        let (dist, parent) = view.shortest_paths(&blocked, [(start, 0.0)]);
        let goal_cell = view.cell_of(goal_local);
        let exit = |i: usize| match goal_cell {
            Some(g) => i == g,
            None => view.on_border(i),
        };
        let any_exit = (0..n * n).any(|i| exit(i) && dist[i].is_finite());
        let best = (0..n * n)
            .filter(|&i| dist[i].is_finite() && (exit(i) || !any_exit))
            .min_by(|&a, &b| {
                (dist[a] + view.center(a).distance(goal_local))
                    .total_cmp(&(dist[b] + view.center(b).distance(goal_local)))
            })
            .unwrap_or(start);
        // Walk back to the path's cell about 1 m from the character.
        let mut aim = best;
        while parent[aim] != usize::MAX && dist[aim] > 1.0 {
            aim = parent[aim];
        }
        let dir = if aim == start {
            goal_local
        } else {
            view.center(aim)
        };
        let dir = dir.normalize_or(Vec2::Y);
        let close_ahead = (0..n * n).any(|i| {
            let c = view.center(i);
            view.occupied(i) && c.length() < 1.5 && c.dot(dir) > 0.5 * c.length()
        });
        let speed = if close_ahead || aim != best {
            speed.min(self.walk_speed)
        } else {
            speed
        };
        dir * speed
    }

    /// [`Planner::Sampled`]: the candidate velocity (character frame) whose predicted root
    /// path stays clear longest and ends nearest the goal; `speed` is the wanted speed.
    fn sample(
        &self,
        view: &GridView,
        character: &Matcher,
        speed: f32,
        radius: f32,
        goal_local: Vec2,
    ) -> Vec2 {
        let n = view.grid.cells;
        let mut blocked = view.blocked();
        // Distance to the goal around the occupied cells: from the goal's cell, or from every
        // free border cell plus its straight-line rest of the way.
        let sources: Vec<(usize, f32)> = match view.cell_of(goal_local) {
            Some(g) => {
                blocked[g] = false;
                vec![(g, 0.0)]
            }
            None => (0..n * n)
                .filter(|&i| view.on_border(i) && !blocked[i])
                .map(|i| (i, view.center(i).distance(goal_local)))
                .collect(),
        };
        let (to_goal, _) = view.shortest_paths(&blocked, sources);
        // Outside the grid: the straight line. A cell next to a box has no distance of its
        // own: take its best neighbour's. No way round at all: the straight line, penalized.
        let to_go = |p: Vec2| {
            let Some(i) = view.cell_of(p) else {
                return p.distance(goal_local);
            };
            let cell = view.grid.size / n as f32;
            let d = if to_goal[i].is_finite() {
                to_goal[i]
            } else {
                view.neighbours(i)
                    .map(|j| to_goal[j] + cell)
                    .fold(f32::INFINITY, f32::min)
            };
            if d.is_finite() {
                d
            } else {
                UNREACHABLE_COST + p.distance(goal_local)
            }
        };
        let touches = |p: Vec2, later: bool| {
            let d = radius * std::f32::consts::FRAC_1_SQRT_2;
            [
                p,
                p + Vec2::X * radius,
                p - Vec2::X * radius,
                p + Vec2::Y * radius,
                p - Vec2::Y * radius,
                p + Vec2::new(d, d),
                p + Vec2::new(-d, d),
                p + Vec2::new(d, -d),
                p + Vec2::new(-d, -d),
            ]
            .iter()
            .any(|&q| {
                view.cell_of(q)
                    .is_some_and(|i| view.cells[i] > 0.0 || (later && view.ahead_occupied(i)))
            })
        };
        // From half a second on the boxes are nearer where the look-ahead channel shows them
        // (1 s ahead by default).
        let play_out = self.play_out_in(character, character.root_rotation);
        self.pick(
            speed,
            play_out,
            to_go,
            |_| 0.0,
            |p, t| {
                if touches(p, t >= 0.5) {
                    Probe::Hit
                } else if view.cell_of(p).is_none() {
                    Probe::Unknown
                } else {
                    Probe::Clear
                }
            },
        )
    }

    /// The candidate velocity whose predicted root path stays clear longest, then ends with
    /// the least `to_go`: standing, walking in every heading, and (wanted faster) the wanted
    /// `speed` too. `play_out(v, path)` writes where candidate `v` takes the character every
    /// [`PLAY_OUT_DT`] s (offsets from it, in the candidates' frame); `probe(p, t)` says
    /// whether the character at offset `p` touches a box `t` s from now; `bias(v)` is added
    /// to candidate `v`'s cost.
    fn pick(
        &self,
        speed: f32,
        mut play_out: impl FnMut(Vec2, &mut [Vec2]),
        to_go: impl Fn(Vec2) -> f32,
        bias: impl Fn(Vec2) -> f32,
        probe: impl Fn(Vec2, f32) -> Probe,
    ) -> Vec2 {
        let steps = self.play_out_steps();
        let mut path = [Vec2::ZERO; MAX_PLAY_OUT_STEPS];
        let walk = speed.min(self.walk_speed);
        let faster = if speed > walk + 1e-3 {
            self.directions
        } else {
            0
        };
        let mut best = (f32::INFINITY, Vec2::ZERO);
        for (s, headings) in [(0.0, 1), (walk, self.directions), (speed, faster)] {
            for k in 0..headings {
                let v = Vec2::from_angle(k as f32 * std::f32::consts::TAU / headings as f32) * s;
                play_out(v, &mut path[..steps]);
                let mut end = Vec2::ZERO;
                let mut hit = None;
                for (step, &p) in path[..steps].iter().enumerate() {
                    let t = (step + 1) as f32 * PLAY_OUT_DT;
                    match probe(p, t) {
                        Probe::Hit => {
                            hit = Some(t);
                            break;
                        }
                        Probe::Clear => end = p,
                        Probe::Unknown => {
                            end = p;
                            break;
                        }
                    }
                }
                // A hit costs more than any way round, less the later it comes.
                let cost = to_go(end) + hit.map_or(0.0, |t| HIT_COST - 100.0 * t) + bias(v);
                if cost < best.0 {
                    best = (cost, v);
                }
            }
        }
        best.1
    }

    /// Play-out steps of [`PLAY_OUT_DT`] in `horizon_s`.
    fn play_out_steps(&self) -> usize {
        ((self.horizon_s / PLAY_OUT_DT).round() as usize).clamp(1, MAX_PLAY_OUT_STEPS)
    }

    /// `pick`'s play-out (see [`PlayOut`]) for `character`, with candidates in the frame that
    /// `frame` turns into the world (the character's facing, or identity for world axes).
    fn play_out_in<'a>(
        &'a self,
        character: &'a Matcher,
        frame: Quat,
    ) -> impl FnMut(Vec2, &mut [Vec2]) + 'a {
        let to_frame = frame.inverse();
        let start = to_frame * character.root_velocity();
        let mut trajectory = [0f32; TRAJECTORY_DIM];
        move |v, path| {
            let target = Vec3::new(v.x, 0.0, v.y);
            match self.play_out {
                PlayOut::Springs => {
                    for (step, p) in path.iter_mut().enumerate() {
                        let t = (step + 1) as f32 * PLAY_OUT_DT;
                        let (x, _, _) = predict_position(
                            Vec3::ZERO,
                            start,
                            Vec3::ZERO,
                            target,
                            self.velocity_halflife,
                            t,
                        );
                        *p = Vec2::new(x.x, x.z);
                    }
                }
                PlayOut::Database => {
                    trajectory_towards(character, frame * target, self, &mut trajectory);
                    let db = &character.db;
                    let playing = profile::time(Section::TeacherSearch, || {
                        character.best_jump(&trajectory, false)
                    })
                    .unwrap_or(character.frame);
                    // After a jump the root carries on from where it is, moving as the new
                    // clip moves it.
                    let turn = to_frame * character.root_rotation;
                    for (step, p) in path.iter_mut().enumerate() {
                        let ahead = ((step + 1) as f32 * PLAY_OUT_DT * db.fps).round() as usize;
                        let x = turn * db.root_offset(playing, ahead);
                        *p = Vec2::new(x.x, x.z);
                    }
                }
            }
        }
    }

    /// The sampled planner as it would plan if it saw every box exactly, not through the
    /// sensor: the boxes where their velocities take them, and `to_go(p)` for the way left
    /// from where a candidate ends (`None`: no way known). A yardstick for what sight costs
    /// the controllers (`mmrl bench oracle`, and a privileged teacher), not a controller a game
    /// could have. Everything in world coordinates; `near` is scratch space for the boxes
    /// close enough to matter, reused between calls so that teaching allocates nothing.
    /// `policy_query` (12 normalized numbers): the query the taught policy leans to, followed
    /// as `follow_policy` says.
    #[allow(clippy::too_many_arguments)]
    pub fn avoid_seeing_all(
        &self,
        desired: Vec3,
        character: &Matcher,
        radius: f32,
        boxes: &[MovingBox],
        to_go: impl Fn(Vec2) -> Option<f32>,
        goal: Vec2,
        near: &mut Vec<MovingBox>,
        policy_query: Option<&[f32]>,
    ) -> Vec3 {
        let speed = desired.length();
        if speed < 1e-4 {
            return desired;
        }
        let at = Vec2::new(character.root_position.x, character.root_position.z);
        gather_near(boxes, character, speed, self.horizon_s, radius, near);
        let to_go =
            |p: Vec2| to_go(at + p).unwrap_or_else(|| UNREACHABLE_COST + (at + p).distance(goal));
        let follow = |v: Vec2| self.follow_cost(character, Vec3::new(v.x, 0.0, v.y), policy_query);
        let play_out = self.play_out_in(character, Quat::IDENTITY);
        let v = self.pick(speed, play_out, to_go, follow, |p, t| {
            let hit = near.iter().any(|b| {
                let later = MovingBox {
                    center: b.center + b.velocity * t,
                    ..*b
                };
                later.touches_circle(at + p, radius)
            });
            if hit {
                Probe::Hit
            } else {
                Probe::Clear
            }
        });
        Vec3::new(v.x, 0.0, v.y)
    }

    /// What following the taught policy's query `policy_query` (normalized) adds to the cost
    /// of candidate velocity `v` (world): `follow_policy` metres per unit of distance between
    /// the candidate's query and the policy's.
    pub fn follow_cost(&self, character: &Matcher, v: Vec3, policy_query: Option<&[f32]>) -> f32 {
        match policy_query {
            Some(policy) if self.follow_policy > 0.0 => {
                let mut query = [0f32; TRAJECTORY_DIM];
                trajectory_towards(character, v, self, &mut query);
                let d2: f32 = query
                    .iter()
                    .zip(policy)
                    .map(|(a, b)| (a - b) * (a - b))
                    .sum();
                self.follow_policy * d2.sqrt()
            }
            _ => 0.0,
        }
    }

    /// The velocity wanted at world position `at` on the way to `goal` (horizontal).
    pub fn desired_velocity(&self, at: Vec3, goal: Vec3) -> Vec3 {
        let to_goal = Vec3::new(goal.x - at.x, 0.0, goal.z - at.z);
        let distance = to_goal.length();
        if distance < 1e-4 {
            return Vec3::ZERO;
        }
        let cruise = if distance > self.run_distance {
            self.run_speed
        } else {
            self.walk_speed
        };
        let speed = cruise * (distance / self.slow_distance).min(1.0);
        to_goal / distance * speed
    }
}

/// Collects into `near` the `boxes` that could touch the character (of `radius`, asked for
/// `speed`) within `horizon_s`: nothing farther can.
pub fn gather_near(
    boxes: &[MovingBox],
    character: &Matcher,
    speed: f32,
    horizon_s: f32,
    radius: f32,
    near: &mut Vec<MovingBox>,
) {
    let at = Vec2::new(character.root_position.x, character.root_position.z);
    let box_speed = boxes
        .iter()
        .map(|b| b.velocity.length())
        .fold(0.0, f32::max);
    let fastest = speed
        .max(character.root_velocity().length())
        .max(character.db.max_root_speed);
    let reach = horizon_s * (fastest + box_speed) + radius;
    near.clear();
    near.extend(boxes.iter().filter(|b| b.distance(at) < reach));
}

/// What a candidate's predicted position meets.
enum Probe {
    Clear,
    Hit,
    /// Beyond what the planner sees: the candidate's play-out ends there, unhit.
    Unknown,
}

/// Time step (s) of the sampled planner's play-outs.
const PLAY_OUT_DT: f32 = 0.1;
/// Steps of the longest play-out (`scripted.horizon_s` up to [`config::MAX_PLAY_OUT_S`]).
const MAX_PLAY_OUT_STEPS: usize = 30;

/// Added to a candidate's cost when it runs into a box: more than any way round.
const HIT_COST: f32 = 1000.0;
/// Added to the straight-line distance when no way round is known.
const UNREACHABLE_COST: f32 = 100.0;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::block_search::BlockSearch;
    use crate::motion::database::Database;
    use crate::motion::settings::MotionConfig;
    use crate::tasks::obstacles::path_field::PathField;
    use std::sync::{Arc, OnceLock};

    const GRID: SensorGrid = SensorGrid {
        cells: 16,
        size: 6.0,
        coverage: false,
    };

    const PLAY_OUTS: [PlayOut; 2] = [PlayOut::Springs, PlayOut::Database];

    /// A character on the default synthetic database at the origin, facing +z, playing the
    /// frame whose root moves most nearly at `velocity` (m/s, its frame).
    fn character(velocity: Vec3) -> Matcher {
        static DB: OnceLock<(Arc<Database>, Arc<BlockSearch>)> = OnceLock::new();
        let (db, search) = DB.get_or_init(|| {
            let db = Arc::new(Database::load(&MotionConfig::default()).unwrap());
            let search = Arc::new(BlockSearch::new(&db));
            (db, search)
        });
        let frame = *db
            .searchable
            .iter()
            .min_by(|&&a, &&b| {
                let off = |f: u32| (db.root_delta(f as usize).0 * db.fps - velocity).length();
                off(a).total_cmp(&off(b))
            })
            .unwrap() as usize;
        let mut m = Matcher::new(db.clone(), search.clone(), &MotionConfig::default());
        m.reset(frame, Vec3::ZERO, Quat::IDENTITY);
        m
    }

    /// The planners' heading (character frame: x left, z forward) for a character walking
    /// forward at 1.3 m/s with the goal 5 m straight ahead, among `cells` (nothing ahead).
    fn heading(planner: Planner, play_out: PlayOut, cells: &[f32]) -> Vec3 {
        let config = ScriptedConfig {
            planner,
            play_out,
            ..ScriptedConfig::default()
        };
        let goal = Vec2::new(0.0, 5.0);
        let desired = Vec3::new(0.0, 0.0, config.run_speed);
        config.avoid(
            desired,
            &character(Vec3::Z * 1.3),
            0.3,
            &GRID,
            cells,
            &[0.0; 256],
            goal,
        )
    }

    /// The planners, with each play-out of the sampled one.
    fn planners() -> [(Planner, PlayOut); 3] {
        [
            (Planner::Path, PlayOut::Springs),
            (Planner::Sampled, PlayOut::Springs),
            (Planner::Sampled, PlayOut::Database),
        ]
    }

    /// A wall across row `row` (cell centres at z = (row + 0.5) * 0.375 - 3), over columns
    /// `cols` (x likewise).
    fn wall(row: usize, cols: std::ops::Range<usize>) -> Vec<f32> {
        let mut cells = vec![0.0; 256];
        for c in cols {
            cells[row * 16 + c] = 1.0;
        }
        cells
    }

    #[test]
    fn on_open_ground_every_planner_heads_for_the_goal() {
        for (planner, play_out) in planners() {
            let v = heading(planner, play_out, &[0.0; 256]);
            let angle = v.x.atan2(v.z).to_degrees();
            assert!(
                angle.abs() < 12.0,
                "{planner:?} {play_out:?}: {angle} degrees off the goal"
            );
            assert!(
                v.length() > 1.3,
                "{planner:?} {play_out:?} should hurry on open ground: {v}"
            );
        }
    }

    #[test]
    fn a_wall_ahead_sends_every_planner_round_its_open_end() {
        // Row 10 is ~0.94 m ahead; columns 0..12 cover x in [-3, 1.5): the way round is left.
        let cells = wall(10, 0..12);
        for (planner, play_out) in planners() {
            let v = heading(planner, play_out, &cells);
            assert!(
                v.x > 0.3 * v.length(),
                "{planner:?} {play_out:?} should turn left: {v}"
            );
        }
    }

    #[test]
    fn seeing_every_box_the_sampled_planner_goes_round_the_short_end_of_a_wall() {
        // A still wall 1 m ahead over x in [-3.5, 0.5]: the short way round is towards +x.
        let wall = MovingBox {
            center: Vec2::new(-1.5, 1.0),
            axis: Vec2::X,
            half_extents: Vec2::new(2.0, 0.1),
            velocity: Vec2::ZERO,
        };
        let goal = Vec2::new(0.0, 5.0);
        let mut paths = PathField::new(Vec2::ZERO, 10.0, 0.5);
        paths.compute(&[wall], 0.3, goal, None);
        for play_out in PLAY_OUTS {
            let config = ScriptedConfig {
                play_out,
                ..ScriptedConfig::default()
            };
            let v = config.avoid_seeing_all(
                Vec3::Z * config.run_speed,
                &character(Vec3::Z * 1.3),
                0.3,
                &[wall],
                |p| Some(paths.distance(p)).filter(|d| d.is_finite()),
                goal,
                &mut Vec::new(),
                None,
            );
            assert!(
                v.x > 0.3 * v.length(),
                "{play_out:?}: should turn towards +x: {v}"
            );
        }
    }

    #[test]
    fn teaching_the_planner_takes_the_dodge_the_policy_leans_to_but_not_a_long_detour() {
        let plan = |wall: MovingBox, follow_policy: f32, lean: f32, play_out: PlayOut| {
            let goal = Vec2::new(0.0, 5.0);
            let mut paths = PathField::new(Vec2::ZERO, 10.0, 0.5);
            paths.compute(&[wall], 0.3, goal, None);
            let config = ScriptedConfig {
                play_out,
                follow_policy,
                ..ScriptedConfig::default()
            };
            let character = character(Vec3::Z * 1.3);
            // The policy's query: walk 45 degrees to the side `lean` says (+1: +x).
            let mut policy = [0f32; TRAJECTORY_DIM];
            let leaning = Vec3::new(lean, 0.0, 1.0).normalize() * config.walk_speed;
            trajectory_towards(&character, leaning, &config, &mut policy);
            config.avoid_seeing_all(
                Vec3::Z * config.run_speed,
                &character,
                0.3,
                &[wall],
                |p| Some(paths.distance(p)).filter(|d| d.is_finite()),
                goal,
                &mut Vec::new(),
                Some(&policy),
            )
        };
        // A wall 1 m ahead over x in [-1.5, 1.5]: either way round is as good.
        let centred = MovingBox {
            center: Vec2::new(0.0, 1.0),
            axis: Vec2::X,
            half_extents: Vec2::new(1.5, 0.1),
            velocity: Vec2::ZERO,
        };
        // Over x in [-3.5, 0.5]: the way round towards -x is ~6 m longer.
        let off_centre = MovingBox {
            center: Vec2::new(-1.5, 1.0),
            ..centred
        };
        for play_out in PLAY_OUTS {
            for lean in [1.0, -1.0] {
                let v = plan(centred, 0.1, lean, play_out);
                assert!(
                    v.x * lean > 0.3 * v.length(),
                    "{play_out:?}: should go round the side the policy leans to ({lean}): {v}"
                );
            }
            let v = plan(off_centre, 0.03, -1.0, play_out);
            assert!(
                v.x > 0.3 * v.length(),
                "{play_out:?}: should go the short way, not the policy's: {v}"
            );
        }
    }

    #[test]
    fn the_sampled_planner_does_not_walk_into_a_wall_it_cannot_pass() {
        // A wall across the whole grid 0.6 m ahead: whatever it does, not onwards.
        for play_out in PLAY_OUTS {
            let v = heading(Planner::Sampled, play_out, &wall(9, 0..16));
            assert!(v.z < 0.2, "{play_out:?}: walks on into the wall: {v}");
        }
    }

    #[test]
    fn the_sampled_planner_steps_out_of_the_way_of_a_box_that_is_coming() {
        // Nothing now, but the look-ahead channel has a wall over the character: standing or
        // walking on straight leaves it in the wall's way; it must leave the row.
        let mut ahead = wall(8, 0..16);
        ahead[7 * 16..8 * 16].fill(1.0);
        for play_out in PLAY_OUTS {
            let config = ScriptedConfig {
                play_out,
                ..ScriptedConfig::default()
            };
            let v = config.avoid(
                Vec3::Z * config.walk_speed,
                &character(Vec3::ZERO),
                0.3,
                &GRID,
                &[0.0; 256],
                &ahead,
                Vec2::new(0.0, 2.5),
            );
            assert!(v.length() > 0.5, "{play_out:?}: stands in the way: {v}");
            assert!(
                v.z.abs() > 0.7 * v.length(),
                "{play_out:?}: does not leave the wall's row: {v}"
            );
        }
    }

    #[test]
    fn the_database_play_out_follows_the_clip_the_query_would_play() {
        // Asked to carry on walking, the character plays on a walking clip: the play-out is
        // that clip's root path, about 1.3 m forward in a second.
        let config = ScriptedConfig {
            play_out: PlayOut::Database,
            ..ScriptedConfig::default()
        };
        let m = character(Vec3::Z * 1.3);
        let mut path = [Vec2::ZERO; 10];
        let mut play_out = config.play_out_in(&m, m.root_rotation);
        play_out(Vec2::Y * 1.3, &mut path);
        let end = path[9];
        assert!(end.y > 1.0 && end.y < 1.6 && end.x.abs() < 0.3, "{end}");
        assert!(
            path.windows(2).all(|w| w[1].y >= w[0].y),
            "goes forward all along: {path:?}"
        );
    }
}
