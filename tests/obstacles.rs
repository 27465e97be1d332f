//! The obstacle task's episodes: layouts that leave the goal reachable, the training
//! curriculum over the number of boxes, a collision penalty that never makes ending early pay,
//! and the planner that sees the boxes (the policy's teacher).

use glam::{Quat, Vec2, Vec3};
use mmrl::motion::block_search::BlockSearch;
use mmrl::motion::database::Database;
use mmrl::motion::settings::MotionConfig;
use mmrl::rl::env::{Done, Env, Step};
use mmrl::tasks::obstacles::boxes::MovingBox;
use mmrl::tasks::obstacles::path_field::reachable;
use mmrl::tasks::obstacles::{ground, ObstacleEnv};
use mmrl::tasks::{TaskConfig, TaskKind};
use std::sync::Arc;

fn obstacle_env(task: TaskConfig) -> ObstacleEnv {
    let motion = MotionConfig::default();
    let db = Arc::new(Database::load(&motion).expect("the synthetic database builds"));
    let search = Arc::new(BlockSearch::new(&db));
    ObstacleEnv::new(db, search, &motion, &task)
}

fn default_obstacles() -> TaskConfig {
    TaskConfig {
        kind: TaskKind::Obstacles,
        ..TaskConfig::default()
    }
}

#[test]
fn layouts_leave_start_and_goal_free_and_connected() {
    let task = default_obstacles();
    let mut env = obstacle_env(task.clone());
    let mut obs = vec![0.0; env.observation_spec().size()];
    let half = task.area_size / 2.0;
    let clear = task.clearance_m + task.character_radius_m;
    for seed in 0..30 {
        env.reset(seed, &mut obs);
        let goal = ground(env.inner.goal);
        assert_eq!(env.boxes.len(), task.obstacle_count);
        for b in &env.boxes {
            assert!(
                b.distance(env.origin) >= clear,
                "seed {seed}: a box on the start"
            );
            assert!(b.distance(goal) >= clear, "seed {seed}: a box on the goal");
            let rel = b.center - env.origin;
            assert!(rel.x.abs() <= half && rel.y.abs() <= half);
        }
        // An independent check at a finer grid than the sampler's 0.5 m cells.
        assert!(
            reachable(
                &env.boxes,
                env.origin,
                half,
                0.25,
                task.character_radius_m,
                env.origin,
                goal
            ),
            "seed {seed}: the goal is walled off"
        );
    }
    // At the default density many layouts wall the goal off and are drawn again.
    assert!(env.layouts_resampled > 0);
    assert_eq!(env.layouts - env.layouts_resampled, 30);
}

#[test]
fn the_curriculum_grows_the_box_count_during_training_only() {
    let task = TaskConfig {
        obstacle_curriculum: 0.5,
        ..default_obstacles()
    };
    let mut env = obstacle_env(task);
    let mut obs = vec![0.0; env.observation_spec().size()];
    // Never told about training (evaluation): the full count.
    env.reset(1, &mut obs);
    assert_eq!(env.boxes.len(), 200);
    for (progress, boxes) in [(0.0, 0), (0.25, 100), (0.5, 200), (0.9, 200)] {
        env.set_training_progress(progress);
        env.reset(2, &mut obs);
        assert_eq!(env.boxes.len(), boxes, "progress {progress}");
    }
}

#[test]
fn the_goal_and_speed_curricula_grow_the_goals_range_and_the_boxes_speed() {
    let task = TaskConfig {
        goal_curriculum: 0.5,
        speed_curriculum: 0.25,
        ..default_obstacles()
    };
    let mut env = obstacle_env(task.clone());
    let mut obs = vec![0.0; env.observation_spec().size()];
    let farthest_and_fastest = |env: &mut ObstacleEnv, obs: &mut [f32]| {
        let (mut range, mut speed) = (0.0f32, 0.0f32);
        for seed in 0..20 {
            env.reset(seed, obs);
            let goal = ground(env.inner.goal) - env.origin;
            range = range.max(goal.x.abs()).max(goal.y.abs());
            speed = env
                .boxes
                .iter()
                .map(|b| b.velocity.length())
                .fold(speed, f32::max);
        }
        (range, speed)
    };
    // Never told about training (evaluation): the configured range and speed.
    let (range, speed) = farthest_and_fastest(&mut env, &mut obs);
    assert!(range > 8.0 && speed > 0.45, "{range} m, {speed} m/s");
    // The start: goals within 2 m, still boxes.
    env.set_training_progress(0.0);
    let (range, speed) = farthest_and_fastest(&mut env, &mut obs);
    assert!(range <= 2.0 && speed == 0.0, "{range} m, {speed} m/s");
    // A quarter through: the speed is full, the range half-way from 2 to 10 m.
    env.set_training_progress(0.25);
    assert_eq!(
        (env.goal_range, env.max_speed),
        (6.0, task.obstacle_max_speed)
    );
    let (range, speed) = farthest_and_fastest(&mut env, &mut obs);
    assert!(range <= 6.0 && range > 4.0, "{range} m");
    assert!(speed <= 0.5 && speed > 0.45, "{speed} m/s");
    env.set_training_progress(0.6);
    assert_eq!(env.goal_range, task.goal_range_m);
}

/// A step that ends `distance` from the goal, then a collision at that distance (the same
/// distance as before it: no progress term). Returns the collision's step, checked to end the
/// episode as a collision.
fn collide_at(env: &mut ObstacleEnv, distance: f32) -> Step {
    env.inner.judge(distance, distance, false);
    let hit = env.inner.judge(distance, distance, true);
    assert_eq!(hit.done, Done::Terminated);
    assert!(hit.episode.is_some_and(|e| e.collision && !e.success));
    hit
}

#[test]
fn a_collision_costs_more_than_standing_still_until_the_time_limit() {
    let task = default_obstacles();
    let mut env = obstacle_env(task.clone());
    let mut obs = vec![0.0; env.observation_spec().size()];
    env.reset(3, &mut obs);
    for (steps, distance) in [(1, 12.0), (100, 5.0), (999, 0.6)] {
        env.inner.steps = steps;
        let hit = collide_at(&mut env, distance);
        let remaining = (task.max_steps - steps) as f32;
        let standing_still = -task.reward_distance_scale * distance * (1.0 + remaining);
        assert!(
            hit.reward < standing_still,
            "steps {steps}, {distance} m: collision {} vs waiting {standing_still}",
            hit.reward
        );
    }
}

#[test]
fn a_collision_penalty_of_the_discount_horizon_outweighs_standing_still_forever() {
    let task = TaskConfig {
        collision_penalty_steps: Some(100),
        ..default_obstacles()
    };
    let mut env = obstacle_env(task.clone());
    let mut obs = vec![0.0; env.observation_spec().size()];
    env.reset(3, &mut obs);
    let gamma = 0.99_f32;
    for distance in [12.0, 5.0, 0.6] {
        let hit = collide_at(&mut env, distance);
        // This step's distance term and then that distance for ever, discounted.
        let forever = -task.reward_distance_scale * distance / (1.0 - gamma);
        let expected = -task.reward_distance_scale * (101.0 * distance + task.goal_range_m);
        assert!(
            (hit.reward - expected).abs() < 1e-3,
            "{} vs {expected}",
            hit.reward
        );
        assert!(
            hit.reward < forever,
            "{distance} m: {} vs {forever}",
            hit.reward
        );
    }
}

#[test]
fn path_distances_with_early_exit_equal_the_full_field_on_real_layouts() {
    use mmrl::tasks::obstacles::path_field::PathField;
    let task = default_obstacles();
    let mut env = obstacle_env(task.clone());
    let mut obs = vec![0.0; env.observation_spec().size()];
    let half = task.area_size / 2.0;
    let radius = task.character_radius_m;
    let mut full = PathField::new(Vec2::ZERO, half, 0.5);
    let mut early = PathField::new(Vec2::ZERO, half, 0.5);
    let mut finite = 0;
    for seed in 0..10 {
        env.reset(seed, &mut obs);
        let goal = ground(env.inner.goal);
        full.recenter(env.origin);
        early.recenter(env.origin);
        full.compute(&env.boxes, radius, goal, None);
        for k in 0..40 {
            // Points on a spiral around the start, out to 12 m.
            let a = k as f32 * 2.4;
            let p = env.origin + Vec2::from_angle(a) * (0.3 * k as f32);
            early.compute(&env.boxes, radius, goal, Some(p));
            let (d_full, d_early) = (full.distance(p), early.distance(p));
            assert_eq!(d_full, d_early, "seed {seed}, point {p}");
            if d_full.is_finite() {
                finite += 1;
                // A path is never shorter than the straight line (give a cell for the grid).
                assert!(d_full >= p.distance(goal) - 0.5, "seed {seed}, point {p}");
            }
        }
    }
    assert!(finite > 200, "{finite} of 400 points had a path");
}

#[test]
fn the_planner_that_sees_every_box_heads_for_the_end_of_a_wall_beyond_the_sensor() {
    use mmrl::tasks::scripted::{PlayOut, ScriptedConfig};
    for play_out in [PlayOut::Springs, PlayOut::Database] {
        let scripted = ScriptedConfig {
            play_out,
            ..ScriptedConfig::default()
        };
        plans_round_the_end_of_a_wall_beyond_the_sensor(&scripted);
    }
    // The look-ahead teacher, which plays its candidates on the character itself.
    let scripted = ScriptedConfig {
        play_out: PlayOut::Database,
        lookahead_steps: 4,
        ..ScriptedConfig::default()
    };
    plans_round_the_end_of_a_wall_beyond_the_sensor(&scripted);
}

/// The planner seeing every box on `episodes` episodes of the default obstacle task.
fn oracle(scripted: &mmrl::tasks::scripted::ScriptedConfig, episodes: usize) -> (f32, f32) {
    use mmrl::tasks::baseline::run_baseline;
    use mmrl::tasks::scripted::Sight;
    let motion = MotionConfig::default();
    let db = Arc::new(Database::load(&motion).expect("the synthetic database builds"));
    let search = Arc::new(BlockSearch::new(&db));
    let task = TaskConfig {
        max_steps: 300,
        ..default_obstacles()
    };
    let summary = run_baseline(
        db,
        search,
        &motion,
        &task,
        scripted,
        Sight::All,
        episodes,
        7,
    );
    (summary.success_rate, summary.collision_rate)
}

#[test]
fn the_look_ahead_teacher_stops_short_of_the_boxes_the_sampled_planner_walks_into() {
    use mmrl::tasks::scripted::{PlayOut, ScriptedConfig};
    let sampled = ScriptedConfig {
        play_out: PlayOut::Database,
        velocity_halflife: 0.6,
        rotation_halflife: 0.6,
        ..ScriptedConfig::default()
    };
    let lookahead = ScriptedConfig {
        lookahead_steps: 4,
        seeing_margin_m: 0.0,
        ..sampled
    };
    let (sampled_success, sampled_collisions) = oracle(&sampled, 40);
    let (success, collisions) = oracle(&lookahead, 40);
    // Measured: the sampled planner walks into boxes in a few of these episodes; the
    // look-ahead, which knows the character can stop and the boxes yield, in none.
    assert!(sampled_collisions > 0.0, "{sampled_collisions}");
    assert_eq!(collisions, 0.0, "success {success}");
    assert!(success > sampled_success, "{success} vs {sampled_success}");
}

/// The character's facing, its left on the ground, and a map from its frame (x left, y
/// forward; metres) to world ground points.
fn character_frame(env: &ObstacleEnv) -> (Quat, Vec2, impl Fn(Vec2) -> Vec2) {
    let m = &env.inner.matcher;
    let (at, rotation) = (ground(m.root_position), m.root_rotation);
    let forward = ground(rotation * Vec3::Z).normalize();
    let left = ground(rotation * Vec3::X).normalize();
    (rotation, left, move |local: Vec2| {
        at + left * local.x + forward * local.y
    })
}

/// The heading the planner seeing every box asks for on open ground, past a wall beyond the
/// sensor, and towards a new goal in the same step.
fn plans_round_the_end_of_a_wall_beyond_the_sensor(
    scripted: &mmrl::tasks::scripted::ScriptedConfig,
) {
    use mmrl::tasks::obstacles::boxes::MovingBox;
    use mmrl::tasks::scripted::{PlayOut, Sight};
    let task = default_obstacles();
    let mut env = obstacle_env(task);
    let mut obs = vec![0.0; env.observation_spec().size()];
    env.reset(4, &mut obs);
    let (rotation, left, world) = character_frame(&env);
    // The heading (character frame: x left) the planner takes towards `goal_local` among
    // `boxes`, the first time it plans in this episode.
    let heading = |env: &mut ObstacleEnv, boxes: &[MovingBox], goal_local: Vec2, sight: Sight| {
        env.reset(4, &mut vec![0.0; obs.len()]);
        env.boxes = boxes.to_vec();
        let goal = world(goal_local);
        env.inner.goal = Vec3::new(goal.x, 0.0, goal.y);
        let m = &env.inner.matcher;
        let desired = scripted.desired_velocity(m.root_position, env.inner.goal);
        let v = env.velocity_seeing(scripted, desired, sight, None);
        let local = rotation.inverse() * v;
        Vec2::new(local.x, local.z).normalize()
    };
    // Open ground: straight at the goal 8 m ahead.
    let straight = heading(&mut env, &[], Vec2::new(0.0, 8.0), Sight::All);
    // Played out on the clips, the heading asked is whichever brings the clip the character
    // would play nearest the goal: from this start, up to ~35 degrees off the straight line.
    let straight_enough = match scripted.play_out {
        PlayOut::Springs => 0.95,
        PlayOut::Database => 0.8,
    };
    assert!(
        straight.y > straight_enough,
        "{:?}: {straight}",
        scripted.play_out
    );
    // A wall across the way 5 m ahead (beyond the sensor's 3 m) from 3 m right to 20 m left:
    // the way round is its right end.
    let wall = MovingBox {
        center: world(Vec2::new(8.5, 5.0)),
        axis: left,
        half_extents: Vec2::new(11.5, 0.1),
        velocity: Vec2::ZERO,
    };
    let round = heading(&mut env, &[wall], Vec2::new(0.0, 8.0), Sight::All);
    assert!(
        round.x < -0.3 && round.y > 0.0,
        "{:?}: {round}",
        scripted.play_out
    );
    // Seeing only what overlaps the sensor's square (3 m ahead), it does not know of the wall
    // yet; once the wall reaches into the square, it does.
    let unseen = heading(&mut env, &[wall], Vec2::new(0.0, 8.0), Sight::Range);
    assert_eq!(unseen, straight, "{:?}", scripted.play_out);
    let near_wall = MovingBox {
        center: world(Vec2::new(8.5, 2.5)),
        ..wall
    };
    let round_near = heading(&mut env, &[near_wall], Vec2::new(0.0, 8.0), Sight::Range);
    assert!(round_near.x < -0.3, "{:?}: {round_near}", scripted.play_out);
    // A new goal in the same step: the way is solved again for it (8 m to the left, clear).
    env.inner.goal = {
        let g = world(Vec2::new(8.0, 0.0));
        Vec3::new(g.x, 0.0, g.y)
    };
    let m = &env.inner.matcher;
    let desired = scripted.desired_velocity(m.root_position, env.inner.goal);
    let v = rotation.inverse() * env.velocity_seeing(scripted, desired, Sight::All, None);
    let to_new = Vec2::new(v.x, v.z).normalize();
    assert!(
        to_new.x > straight_enough,
        "{:?}: {to_new}",
        scripted.play_out
    );
}

#[test]
fn a_wider_seeing_margin_keeps_the_planner_out_of_a_narrow_gap() {
    use mmrl::tasks::obstacles::boxes::MovingBox;
    use mmrl::tasks::scripted::{ScriptedConfig, Sight};
    let mut env = obstacle_env(default_obstacles());
    let mut obs = vec![0.0; env.observation_spec().size()];
    // Two walls 1.5 m ahead, across the way to a goal 8 m ahead, with a 1 m gap between them
    // straight ahead: room for the character (0.3 m) with 0.05 m to spare, not with 0.25.
    let mut heading = |env: &mut ObstacleEnv, margin: f32| {
        env.reset(4, &mut obs);
        let (rotation, left, world) = character_frame(env);
        let wall = |x: f32| MovingBox {
            center: world(Vec2::new(x, 1.5)),
            axis: left,
            half_extents: Vec2::new(10.0, 0.1),
            velocity: Vec2::ZERO,
        };
        env.boxes = vec![wall(10.5), wall(-10.5)];
        let goal = world(Vec2::new(0.0, 8.0));
        env.inner.goal = Vec3::new(goal.x, 0.0, goal.y);
        let scripted = ScriptedConfig {
            seeing_margin_m: margin,
            ..ScriptedConfig::default()
        };
        let desired = scripted.desired_velocity(env.inner.matcher.root_position, env.inner.goal);
        let v = rotation.inverse() * env.velocity_seeing(&scripted, desired, Sight::All, None);
        Vec2::new(v.x, v.z)
    };
    // Through the gap at full speed (the springs start from the character's own velocity, so
    // the heading asked is a little off the straight line)...
    let through = heading(&mut env, 0.05);
    assert!(
        through.normalize().y > 0.95 && through.length() > 3.0,
        "{through}"
    );
    // ...and, with the wider margin, away from the walls.
    let kept_out = heading(&mut env, 0.25);
    assert!(kept_out.normalize().y < 0.0, "{kept_out}");
}

#[test]
fn an_impossible_layout_is_refused_up_front_and_thinned_if_met_mid_run() {
    // 1,000 boxes of up to 10 m never leave a way through 40 x 40 m.
    let task = TaskConfig {
        obstacle_count: 1000,
        ..default_obstacles()
    };
    let mut env = obstacle_env(task.clone());
    let e = env.check_layouts(1).unwrap_err().to_string();
    assert!(e.starts_with("no passable layout in 1000 draws"), "{e}");
    // Met in an episode anyway, the layout has fewer boxes, and a way through.
    let mut obs = vec![0.0; env.observation_spec().size()];
    env.reset(3, &mut obs);
    assert!(env.layouts_thinned >= 1);
    assert!(env.boxes.len() < task.obstacle_count);
    let goal = ground(env.inner.goal);
    let at = ground(env.inner.matcher.root_position);
    let (half, radius) = (task.area_size / 2.0, task.character_radius_m);
    assert!(reachable(
        &env.boxes, env.origin, half, 0.5, radius, at, goal
    ));
    assert!(obs.iter().all(|x| x.is_finite()));
}

/// A 10 m wall across the way `ahead_m` in front of the character of a fresh episode with no
/// other box (after 2 s of standing), moving at it at `speed` (m/s; 0: still), the goal 8 m behind the character
/// (or ahead, beyond the wall, with `goal_ahead`). Then `steps` steps of the query that asks
/// for `walk` m/s straight ahead (0: stand). Returns the episode's end (the step it came at
/// and whether it was a collision), and the wall after the steps.
fn wall_at_the_character(
    boxes_yield: bool,
    ahead_m: f32,
    speed: f32,
    walk: f32,
    steps: usize,
) -> (
    Option<(usize, bool)>,
    mmrl::tasks::obstacles::boxes::MovingBox,
) {
    use mmrl::tasks::obstacles::boxes::MovingBox;
    use mmrl::tasks::scripted::{trajectory_towards, ScriptedConfig};
    let task = TaskConfig {
        obstacle_count: 0,
        boxes_yield,
        ..default_obstacles()
    };
    let mut env = obstacle_env(task);
    let mut obs = vec![0.0; env.observation_spec().size()];
    env.reset(5, &mut obs);
    let scripted = ScriptedConfig::default();
    let mut query = vec![0.0; env.action_size()];
    // Two seconds of standing first: the episode may start mid-stride.
    for _ in 0..10 {
        trajectory_towards(&env.inner.matcher, Vec3::ZERO, &scripted, &mut query);
        env.step(&query, &mut obs);
    }
    let (rotation, left, world) = character_frame(&env);
    let forward = world(Vec2::Y) - world(Vec2::ZERO);
    env.boxes = vec![MovingBox {
        center: world(Vec2::new(0.0, ahead_m + 0.1)),
        axis: left,
        half_extents: Vec2::new(5.0, 0.1),
        velocity: -forward * speed,
    }];
    let goal = world(Vec2::new(0.0, if walk > 0.0 { 20.0 } else { -8.0 }));
    env.inner.goal = Vec3::new(goal.x, 0.0, goal.y);
    for step in 0..steps {
        let velocity = rotation * Vec3::new(0.0, 0.0, walk);
        trajectory_towards(&env.inner.matcher, velocity, &scripted, &mut query);
        let s = env.step(&query, &mut obs);
        if s.done != Done::No {
            let collision = s.episode.is_some_and(|e| e.collision);
            return (Some((step, collision)), env.boxes[0]);
        }
    }
    (None, env.boxes[0])
}

#[test]
fn a_box_moving_at_a_standing_character_bounces_off_it_and_never_collides() {
    // 1 m away at 0.5 m/s: it reaches the standing character within 2 s; 6 s are played.
    let (end, wall) = wall_at_the_character(true, 1.0, 0.5, 0.0, 30);
    assert_eq!(end, None, "the episode went on");
    assert!(wall.velocity.length() > 0.49, "{wall:?}");
    let (_, at_rest) = wall_at_the_character(true, 1.0, 0.5, 0.0, 0);
    assert!(
        (wall.velocity + at_rest.velocity).length() < 1e-4,
        "bounced, moving away: {wall:?}"
    );
    // Without the rule the same wall runs the character over.
    let (end, _) = wall_at_the_character(false, 1.0, 0.5, 0.0, 30);
    assert!(
        end.is_some_and(|(step, collision)| collision && step < 15),
        "{end:?}"
    );
}

#[test]
fn a_character_walking_into_a_still_box_collides() {
    // 2 m ahead, walking at it at 1.4 m/s: a collision within 3 s, the wall unmoved.
    for boxes_yield in [true, false] {
        let (end, wall) = wall_at_the_character(boxes_yield, 2.0, 0.0, 1.4, 30);
        assert!(
            end.is_some_and(|(step, collision)| collision && step < 15),
            "{end:?}"
        );
        assert_eq!(wall.velocity, Vec2::ZERO);
    }
}

#[test]
fn a_query_that_runs_into_a_box_is_counted_and_punished_when_it_is_written() {
    use mmrl::tasks::obstacles::boxes::MovingBox;
    use mmrl::tasks::scripted::{trajectory_towards, ScriptedConfig};
    let task = TaskConfig {
        obstacle_count: 0,
        reward_query_hit_scale: 0.5,
        ..default_obstacles()
    };
    let mut env = obstacle_env(task.clone());
    let mut obs = vec![0.0; env.observation_spec().size()];
    let scripted = ScriptedConfig::default();
    let settle = |env: &mut ObstacleEnv, obs: &mut [f32]| {
        env.reset(5, obs);
        let mut q = vec![0.0; 12];
        for _ in 0..10 {
            trajectory_towards(&env.inner.matcher, Vec3::ZERO, &scripted, &mut q);
            env.step(&q, obs);
        }
    };
    // Standing (the episode may start mid-stride, and the queries start from its velocity).
    settle(&mut env, &mut obs);
    let (rotation, left, world) = character_frame(&env);
    // A still wall across the way 0.6 m ahead, and a goal 8 m to the left.
    env.boxes = vec![MovingBox {
        center: world(Vec2::new(0.0, 0.7)),
        axis: left,
        half_extents: Vec2::new(5.0, 0.1),
        velocity: Vec2::ZERO,
    }];
    let goal = world(Vec2::new(8.0, 0.0));
    env.inner.goal = Vec3::new(goal.x, 0.0, goal.y);
    let query = |env: &ObstacleEnv, x: f32, z: f32| {
        let mut q = vec![0.0; 12];
        trajectory_towards(
            &env.inner.matcher,
            rotation * Vec3::new(x, 0.0, z),
            &scripted,
            &mut q,
        );
        q
    };
    let (ahead, aside, stand) = (
        query(&env, 0.0, 1.4),
        query(&env, 1.4, 0.0),
        query(&env, 0.0, 0.0),
    );
    let hits = env.query_hits(&ahead);
    assert!((3..=9).contains(&hits), "running into the wall: {hits}");
    assert_eq!(env.query_hits(&aside), 0, "along it");
    assert_eq!(env.query_hits(&stand), 0, "standing");
    // A wall moving away at 1.5 m/s is clear of the query by the time it gets there.
    let mut fleeing = env.boxes[0];
    fleeing.velocity = (world(Vec2::Y) - world(Vec2::ZERO)) * 1.5;
    let still = std::mem::replace(&mut env.boxes[0], fleeing);
    assert!(env.query_hits(&ahead) < hits);
    env.boxes[0] = still;
    // The step that plays the query into the wall pays 0.5 (1 - e^-hits) more than the
    // same step without the term.
    let reward_of = |scale: f32, q: &[f32]| {
        let mut e = obstacle_env(TaskConfig {
            reward_query_hit_scale: scale,
            ..task.clone()
        });
        settle(&mut e, &mut vec![0.0; obs.len()]);
        e.boxes = env.boxes.clone();
        e.inner.goal = env.inner.goal;
        e.step(q, &mut vec![0.0; obs.len()]).reward
    };
    let penalty = reward_of(0.0, &ahead) - reward_of(0.5, &ahead);
    let expected = 0.5 * (1.0 - (-(hits as f32)).exp());
    assert!((penalty - expected).abs() < 1e-5, "{penalty} vs {expected}");
    assert_eq!(reward_of(0.0, &aside), reward_of(0.5, &aside));
}

#[test]
fn the_critic_inputs_follow_the_state_and_mirror_with_it() {
    use mmrl::tasks::obstacles::CRITIC_INPUTS;
    let task = TaskConfig {
        critic_inputs: true,
        ..default_obstacles()
    };
    let mut env = obstacle_env(task.clone());
    let plain = obstacle_env(default_obstacles()).observation_spec();
    let spec = env.observation_spec();
    assert_eq!(
        (spec.critic, spec.size()),
        (CRITIC_INPUTS, plain.size() + CRITIC_INPUTS)
    );
    let mut obs = vec![0.0; spec.size()];
    for seed in 0..10 {
        env.reset(seed, &mut obs);
        let critic = &obs[spec.size() - CRITIC_INPUTS..];
        let straight = env.inner.distance_to_goal() / task.goal_range_m;
        // The way is at least the straight line, and what it adds is the difference.
        assert!(
            critic[0] >= straight - 0.02,
            "seed {seed}: {critic:?} vs {straight}"
        );
        assert!((critic[1] - (critic[0] - straight).max(0.0)).abs() < 1e-5);
        let way = Vec2::new(critic[2], critic[3]);
        assert!((way.length() - 1.0).abs() < 1e-4, "seed {seed}: {way}");
        // The state before them is the plain task's.
        let mut plain_env = obstacle_env(default_obstacles());
        let mut plain_obs = vec![0.0; plain.size()];
        plain_env.reset(seed, &mut plain_obs);
        assert_eq!(obs[..plain.size()], plain_obs[..]);
        // Mirrored: the way's x changes sign, its length and z do not.
        let mut mirrored = obs.clone();
        let mut action = vec![0.0; env.action_size()];
        assert!(env.mirror(&mut mirrored, &mut action));
        let m = &mirrored[spec.size() - CRITIC_INPUTS..];
        assert_eq!(
            [m[0], m[1], -m[2], m[3]],
            [critic[0], critic[1], critic[2], critic[3]]
        );
    }
    // Without the path distances they have nothing to show.
    refused_without_path_progress(task, "task.critic_inputs");
}

#[test]
fn the_route_leads_round_a_wall_follows_the_character_and_mirrors() {
    let task = TaskConfig {
        route_points: 4,
        route_spacing_m: 1.0,
        ..default_obstacles()
    };
    let mut env = obstacle_env(task.clone());
    let plain = obstacle_env(default_obstacles()).observation_spec();
    let spec = env.observation_spec();
    assert_eq!(
        (spec.state, spec.size()),
        (plain.state + 8, plain.size() + 8)
    );
    let mut obs = vec![0.0; spec.size()];
    env.reset(4, &mut obs);
    // A 6 m wall 2 m ahead of the character, square across its way to a goal 4 m ahead.
    let m = &env.inner.matcher;
    let (at, facing) = (m.root_position, m.root_rotation);
    let forward = ground(facing * Vec3::Z).normalize();
    env.boxes = vec![MovingBox {
        center: ground(at) + 2.0 * forward,
        axis: forward.perp(),
        half_extents: Vec2::new(3.0, 0.2),
        velocity: Vec2::ZERO,
    }];
    env.aim_at(at + facing * Vec3::new(0.0, 0.0, 4.0), &mut obs);
    let route_at = spec.grid_len() + plain.state;
    let route: Vec<Vec2> = obs[route_at..route_at + 8]
        .chunks(2)
        .map(|p| Vec2::new(p[0], p[1]))
        .collect();
    // 1 m apart along the way (closer where it turns), none on the wall's line before its
    // end (x = 3 m aside, plus the character's radius).
    for (k, p) in route.iter().enumerate() {
        let from = if k == 0 { Vec2::ZERO } else { route[k - 1] };
        assert!(p.distance(from) <= 1.0 + 1e-4, "{route:?}");
        assert!((p.y - 2.0).abs() > 0.5 || p.x.abs() > 3.3, "{route:?}");
    }
    assert!(
        route[3].x.abs() > 1.5,
        "the way bends to an end of the wall: {route:?}"
    );
    // Mirrored: each point's x changes sign.
    let mut mirrored = obs.clone();
    let mut action = vec![0.0; env.action_size()];
    assert!(env.mirror(&mut mirrored, &mut action));
    for k in 0..8 {
        let sign = if k % 2 == 0 { -1.0 } else { 1.0 };
        assert_eq!(mirrored[route_at + k], sign * obs[route_at + k]);
    }
    // A step later the route starts where the character stands then.
    env.step(&action, &mut obs);
    let here = ground(env.inner.matcher.root_position);
    assert!(env.route.points()[0].distance(here) < 1e-5);
    // Without the path distances there is no route.
    refused_without_path_progress(task, "task.route_points");
}

#[test]
fn reaching_the_goal_earns_the_success_reward_once() {
    let judged = |reward_success: f32| {
        let mut env = obstacle_env(TaskConfig {
            reward_success,
            ..default_obstacles()
        });
        let mut obs = vec![0.0; env.observation_spec().size()];
        env.reset(3, &mut obs);
        let far = env.inner.judge(2.0, 2.0, false);
        let arrived = env.inner.judge(0.2, 0.2, false);
        assert!(arrived.episode.is_some_and(|e| e.success));
        (far.reward, arrived.reward)
    };
    let (plain_far, plain_arrived) = judged(0.0);
    let (far, arrived) = judged(10.0);
    assert_eq!(far, plain_far, "no reward before the goal");
    assert!(
        (arrived - plain_arrived - 10.0).abs() < 1e-5,
        "{arrived} vs {plain_arrived}"
    );
}

/// `task` with `task.path_progress` off is refused, naming `key` and what it needs.
fn refused_without_path_progress(task: TaskConfig, key: &str) {
    let bad = TaskConfig {
        path_progress: false,
        ..task
    };
    let e = bad.validate().unwrap_err().to_string();
    assert!(
        e.starts_with(&format!("{key} needs task.path_progress")),
        "{e}"
    );
}

#[test]
fn standing_costs_only_when_the_way_ahead_is_free() {
    use mmrl::tasks::obstacles::boxes::MovingBox;
    use mmrl::tasks::scripted::{trajectory_towards, ScriptedConfig};
    let scripted = ScriptedConfig::default();
    // The reward of a standing (or, after a second of it, walking) step, after two seconds
    // of standing, with a goal 8 m ahead and `wall` (in the character's frame: centre and
    // velocity).
    let reward = |scale: f32, walk: f32, wall: Option<(Vec2, Vec2)>| {
        let mut env = obstacle_env(TaskConfig {
            obstacle_count: 0,
            reward_idle_scale: scale,
            ..default_obstacles()
        });
        let mut obs = vec![0.0; env.observation_spec().size()];
        let mut q = vec![0.0; env.action_size()];
        env.reset(5, &mut obs);
        for _ in 0..10 {
            trajectory_towards(&env.inner.matcher, Vec3::ZERO, &scripted, &mut q);
            env.step(&q, &mut obs);
        }
        let (rotation, left, world) = character_frame(&env);
        let goal = world(Vec2::new(0.0, 8.0));
        env.inner.goal = Vec3::new(goal.x, 0.0, goal.y);
        env.boxes = wall
            .map(|(center, velocity)| MovingBox {
                center: world(center),
                axis: left,
                half_extents: Vec2::new(5.0, 0.1),
                velocity: world(velocity) - world(Vec2::ZERO),
            })
            .into_iter()
            .collect();
        let velocity = rotation * Vec3::new(0.0, 0.0, walk);
        let steps = if walk > 0.0 { 5 } else { 0 };
        for _ in 0..steps {
            trajectory_towards(&env.inner.matcher, velocity, &scripted, &mut q);
            env.step(&q, &mut obs);
        }
        trajectory_towards(&env.inner.matcher, velocity, &scripted, &mut q);
        env.step(&q, &mut obs).reward
    };
    let idle =
        |walk: f32, wall: Option<(Vec2, Vec2)>| reward(0.0, walk, wall) - reward(1.0, walk, wall);
    assert!(
        (idle(0.0, None) - 1.0).abs() < 1e-5,
        "standing, nothing ahead"
    );
    assert_eq!(idle(1.4, None), 0.0, "walking");
    let across = Some((Vec2::new(0.0, 0.8), Vec2::ZERO));
    assert_eq!(idle(0.0, across), 0.0, "a wall across the way");
    // A wall 1.9 m ahead coming at 0.5 m/s is in the way within the second.
    let coming = Some((Vec2::new(0.0, 1.9), Vec2::new(0.0, -0.5)));
    assert_eq!(idle(0.0, coming), 0.0, "a wall coming into the way");
    let leaving = Some((Vec2::new(0.0, 1.9), Vec2::new(0.0, 0.5)));
    assert!((idle(0.0, leaving) - 1.0).abs() < 1e-5, "a wall moving off");
}

#[test]
fn the_teacher_judges_a_policys_proposals_by_where_they_lead() {
    use mmrl::tasks::scripted::{trajectory_towards, PlayOut, ScriptedConfig, Sight};
    let scripted = ScriptedConfig {
        play_out: PlayOut::Database,
        lookahead_steps: 4,
        seeing_margin_m: 0.0,
        ..ScriptedConfig::default()
    };
    let mut env = obstacle_env(default_obstacles());
    let mut obs = vec![0.0; env.observation_spec().size()];
    // Proposals of walking towards a goal 8 m ahead, away from it, and standing: their costs
    // with nothing in the way, and with a wall across the way ahead.
    let mut costs_among =
        |scripted: &ScriptedConfig, boxes: Vec<MovingBox>, stood_s: f32, goal_m: f32| {
            env.reset(4, &mut obs);
            env.boxes.clear();
            let mut stand = [0f32; 12];
            for _ in 0..(stood_s / env.inner.step_seconds()).round() as usize {
                trajectory_towards(&env.inner.matcher, Vec3::ZERO, scripted, &mut stand);
                env.step(&stand, &mut obs);
            }
            let (rotation, _, world) = character_frame(&env);
            let goal = world(Vec2::new(0.0, goal_m));
            env.inner.goal = Vec3::new(goal.x, 0.0, goal.y);
            // (Boxes given in the character's frame: x left, y forward.)
            let to_world = |b: &MovingBox| MovingBox {
                center: world(b.center),
                axis: world(b.center + b.axis) - world(b.center),
                ..*b
            };
            env.boxes = boxes.iter().map(to_world).collect();
            let ahead = rotation * Vec3::new(0.0, 0.0, 1.3);
            let mut queries = vec![0.0; 36];
            for (q, v) in queries
                .chunks_exact_mut(12)
                .zip([ahead, -ahead, Vec3::ZERO])
            {
                trajectory_towards(&env.inner.matcher, v, scripted, q);
            }
            let mut costs = [0f32; 3];
            assert!(!env.query_costs_seeing(scripted, Sight::Sensor, &queries, &mut costs));
            assert!(env.query_costs_seeing(scripted, Sight::All, &queries, &mut costs));
            costs
        };
    let open = costs_among(&scripted, Vec::new(), 0.0, 8.0);
    let [towards, away, stand] = open;
    assert!(towards + 0.5 < stand && towards + 0.5 < away, "{open:?}");
    // A wall 1.2 m ahead across the way, 3 m wide (the box's axis along the character's left).
    let wall = MovingBox {
        center: Vec2::new(0.0, 1.2),
        axis: Vec2::X,
        half_extents: Vec2::new(1.5, 0.2),
        velocity: Vec2::ZERO,
    };
    let walled = costs_among(&scripted, vec![wall], 0.0, 8.0);
    assert!(
        walled[0] > towards + 1.0,
        "open {open:?}, walled {walled:?}"
    );
    // A cost of standing: for a character that has stood for 2 s, the proposal whose first
    // step stands pays all of it (a start from a stand is slow too, so no proposal pays
    // more); for one walking (as the episode starts), walking on pays nothing; at the goal
    // (a game's character waiting for the next), standing pays nothing.
    let stalling = ScriptedConfig {
        standing_cost_m: 1.0,
        ..scripted
    };
    let mut extra = |stood_s, goal_m| {
        let (plain, priced) = (
            costs_among(&scripted, Vec::new(), stood_s, goal_m),
            costs_among(&stalling, Vec::new(), stood_s, goal_m),
        );
        let extra: Vec<f32> = priced.iter().zip(plain).map(|(p, o)| p - o).collect();
        extra
    };
    let stood = extra(2.0, 8.0);
    assert!((0.9..=1.0).contains(&stood[2]), "standing pays {stood:?}");
    assert!(stood.iter().all(|e| (0.0..=1.0).contains(e)), "{stood:?}");
    let walking = extra(0.0, 8.0);
    assert_eq!(walking[0], 0.0, "walking on pays {walking:?}");
    let arrived = extra(2.0, 0.0);
    assert_eq!(arrived, [0.0; 3], "at the goal {arrived:?}");
}

#[test]
fn the_game_plays_the_proposal_the_look_ahead_prices_lowest_whatever_the_weights() {
    use mmrl::tasks::play::{PlayChoice, PlayConfig, ProposalChooser};
    use mmrl::tasks::scripted::{trajectory_towards, PlayOut, ScriptedConfig};
    use mmrl::tasks::task_env::TaskEnv;
    let scripted = ScriptedConfig {
        play_out: PlayOut::Database,
        lookahead_steps: 4,
        ..ScriptedConfig::default()
    };
    let motion = MotionConfig::default();
    let db = Arc::new(Database::load(&motion).expect("the synthetic database builds"));
    let search = Arc::new(BlockSearch::new(&db));
    // Open ground, the goal 8 m ahead.
    let open_ground = || {
        let mut env = TaskEnv::new(db.clone(), search.clone(), &motion, &default_obstacles());
        let mut obs = vec![0.0; env.observation_spec().size()];
        env.reset(4, &mut obs);
        let o = env.obstacles_mut().expect("the obstacle task");
        let (_, _, world) = character_frame(o);
        let goal = world(Vec2::new(0.0, 8.0));
        o.inner.goal = Vec3::new(goal.x, 0.0, goal.y);
        o.boxes.clear();
        env
    };
    let mut env = open_ground();
    // Proposals of walking towards the goal and away; the policy's weights lean away.
    let m = &env.goal_env().matcher;
    let ahead = m.root_rotation * Vec3::new(0.0, 0.0, 1.3);
    let mut proposals = vec![0.0; 24];
    for (q, v) in proposals.chunks_exact_mut(12).zip([ahead, -ahead]) {
        trajectory_towards(m, v, &scripted, q);
    }
    let log_weights = [-3.0, 0.0];
    let choosing = |choice| PlayConfig {
        choice,
        ..PlayConfig::default()
    };
    let mut by_weights = ProposalChooser::new(&choosing(PlayChoice::Likeliest), &scripted, 2);
    assert!(!by_weights.looks_ahead());
    assert_eq!(by_weights.choose(&mut env, &proposals, &log_weights), 1);
    let mut looking = ProposalChooser::new(&choosing(PlayChoice::Lookahead), &scripted, 2);
    assert!(looking.looks_ahead());
    assert_eq!(looking.choose(&mut env, &proposals, &log_weights), 0);
    let mut action = [0.0; 12];
    looking.play(&mut env, &proposals, &log_weights, &mut action);
    assert_eq!(action[..], proposals[..12]);
    // Judging leaves the task as it was: the step after it is the step without it.
    let mut unjudged = open_ground();
    let mut obs = vec![0.0; env.observation_spec().size()];
    let mut obs_unjudged = obs.clone();
    let step = env.step(&action, &mut obs);
    let step_unjudged = unjudged.step(&action, &mut obs_unjudged);
    assert_eq!(obs, obs_unjudged);
    assert_eq!(step.reward, step_unjudged.reward);
}
