//! The obstacle task's own tests: collisions, mirroring, the memory channel.

use super::*;

/// The obstacle task's defaults.
fn obstacle_task() -> TaskConfig {
    TaskConfig {
        kind: crate::tasks::TaskKind::Obstacles,
        ..TaskConfig::default()
    }
}

/// An obstacle env of `task` on the built-in database.
fn obstacle_env(task: TaskConfig) -> ObstacleEnv {
    let motion = MotionConfig::default();
    let db = Arc::new(Database::load(&motion).unwrap());
    let search = Arc::new(BlockSearch::new(&db));
    ObstacleEnv::new(db, search, &motion, &task)
}

#[test]
fn collisions_tell_walking_into_a_box_from_being_run_over() {
    // A wall along x whose near side is 0.3 m ahead (+z) of a character at the origin.
    let wall = |velocity: Vec2| MovingBox {
        center: Vec2::new(0.0, 0.5),
        axis: Vec2::X,
        half_extents: Vec2::new(2.0, 0.2),
        velocity,
    };
    let mut stats = CollisionStats::default();
    // Walking at 1.4 m/s into a still wall.
    stats.record(Vec2::ZERO, Vec2::new(0.0, 1.4), &wall(Vec2::ZERO));
    // Standing while the wall comes at 0.4 m/s.
    stats.record(Vec2::ZERO, Vec2::ZERO, &wall(Vec2::new(0.0, -0.4)));
    // Walking away at 0.3 m/s from a wall that comes faster, at 0.45 m/s.
    stats.record(
        Vec2::ZERO,
        Vec2::new(0.0, -0.3),
        &wall(Vec2::new(0.0, -0.45)),
    );
    // Walking along the wall (no speed towards it) while it drifts sideways.
    stats.record(Vec2::ZERO, Vec2::new(1.0, 0.0), &wall(Vec2::new(0.3, 0.0)));
    assert_eq!(stats.count, 4);
    assert_eq!(stats.walked_into, 2, "the first and the last (0 >= 0)");
    assert!((stats.speed_sum - (1.4 + 0.0 + 0.3 + 1.0)).abs() < 1e-6);
}

#[test]
fn the_mirror_of_an_observation_is_the_observation_of_the_mirrored_world() {
    mirrors_as_the_mirrored_world(false, 0);
    mirrors_as_the_mirrored_world(true, 0);
    mirrors_as_the_mirrored_world(false, 8);
}

/// With `sensor_velocity` or without, and `contact_rays`.
fn mirrors_as_the_mirrored_world(sensor_velocity: bool, contact_rays: usize) {
    let mut env = obstacle_env(TaskConfig {
        sensor_velocity,
        contact_rays,
        ..obstacle_task()
    });
    env.reset_episode(&mut ChaCha8Rng::seed_from_u64(3));
    let (at, facing) = (
        env.inner.matcher.root_position,
        env.inner.matcher.root_rotation,
    );
    // A point (or direction) given in the character's frame, in the world, and mirrored.
    let world = |x: f32, z: f32| ground(at + facing * Vec3::new(x, 0.0, z));
    let turn = |x: f32, z: f32| ground(facing * Vec3::new(x, 0.0, z));
    let layout = |side: f32| {
        vec![
            // Ahead and to the right (or left), drifting across.
            MovingBox {
                center: world(side * 1.13, 1.71),
                axis: turn(side * 0.6, 0.8),
                half_extents: Vec2::new(1.07, 0.23),
                velocity: turn(side * -0.31, -0.12),
            },
            // Behind, on the other side.
            MovingBox {
                center: world(side * -2.2, -0.9),
                axis: turn(0.0, 1.0),
                half_extents: Vec2::new(0.81, 0.17),
                velocity: turn(0.0, 0.27),
            },
        ]
    };
    let size = env.observation_spec().size();
    let observe = |env: &mut ObstacleEnv, side: f32| {
        env.boxes = layout(side);
        env.inner.goal = at + facing * Vec3::new(side * 3.3, 0.0, 4.1);
        env.sense();
        let mut obs = vec![0.0; size];
        env.observe(&mut obs);
        obs
    };
    let seen = observe(&mut env, 1.0);
    let seen_mirrored = observe(&mut env, -1.0);
    let grid = env.grid_channels() * 16 * 16;
    assert_eq!(grid, if sensor_velocity { 4 } else { 2 } * 256);
    // The boxes show on both channels, left of centre in one view and right in the other.
    let right_half = |obs: &[f32]| (0..grid).filter(|&i| i % 16 >= 8 && obs[i] > 0.0).count();
    assert!(right_half(&seen) > 0 && right_half(&seen_mirrored) > 0);
    assert_ne!(seen[..grid], seen_mirrored[..grid]);

    let mut mirrored = seen.clone();
    let mut action: Vec<f32> = (0..TRAJECTORY_DIM).map(|i| i as f32 * 0.1 - 0.5).collect();
    let original_action = action.clone();
    assert!(env.mirror(&mut mirrored, &mut action));
    let grids_agree = mirrored[..grid]
        .iter()
        .zip(&seen_mirrored[..grid])
        .all(|(a, b)| (a - b).abs() < 1e-5);
    assert!(grids_agree, "grids");
    let goal = grid + crate::motion::features::POSE_DIM;
    assert!((mirrored[goal] + seen[goal]).abs() < 1e-6);
    assert!((mirrored[goal] - seen_mirrored[goal]).abs() < 1e-4);
    assert!((mirrored[goal + 1] - seen_mirrored[goal + 1]).abs() < 1e-4);
    // The rays (the state's end): some meet a box, and mirror as the world does.
    let contact = size - 2 * contact_rays..size;
    assert!(contact.is_empty() || seen[contact.clone()].iter().any(|&t| t < 1.0));
    let rays_agree = mirrored[contact.clone()]
        .iter()
        .zip(&seen_mirrored[contact])
        .all(|(a, b)| (a - b).abs() < 1e-5);
    assert!(rays_agree, "contact rays");
    // A mirror twice is the identity.
    assert!(env.mirror(&mut mirrored, &mut action));
    let close = |a: &[f32], b: &[f32]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-4);
    assert!(close(&mirrored, &seen) && close(&action, &original_action));
}

#[test]
fn the_memory_channel_keeps_a_wall_that_has_left_the_sensor() {
    let mut env = obstacle_env(TaskConfig {
        memory_size_m: 18.0,
        ..obstacle_task()
    });
    env.reset_episode(&mut ChaCha8Rng::seed_from_u64(3));
    assert_eq!(env.grid_channels(), 3);
    let (at, facing) = (
        env.inner.matcher.root_position,
        env.inner.matcher.root_rotation,
    );
    let world = |x: f32, z: f32| ground(at + facing * Vec3::new(x, 0.0, z));
    // A wall 2 m to the left, along the way ahead.
    env.boxes = vec![MovingBox {
        center: world(2.0, 0.0),
        axis: ground(facing * Vec3::Z),
        half_extents: Vec2::new(1.0, 0.2),
        velocity: Vec2::ZERO,
    }];
    env.sense();
    let n = 16 * 16;
    assert!(env.sensor().iter().any(|&v| v > 0.0));
    assert!(env.memory.iter().any(|&v| v > 0.0));
    // 6 m on, the wall is behind the sensor's square, but not out of mind.
    env.inner.matcher.root_position = at + facing * Vec3::new(0.0, 0.0, 6.0);
    env.clock_s += 4.0;
    env.sense();
    assert!(env.sensor().iter().all(|&v| v == 0.0));
    let cell = 18.0 / 16.0;
    let remembered: Vec<(usize, usize)> = (0..n)
        .filter(|&i| env.memory[i] > 0.0)
        .map(|i| (i / 16, i % 16))
        .collect();
    assert!(!remembered.is_empty());
    for &(row, col) in &remembered {
        // Rows from the back, columns from the right: the wall is 5-7 m back, 2 m left.
        let (z, x) = (
            (row as f32 + 0.5) * cell - 9.0,
            (col as f32 + 0.5) * cell - 9.0,
        );
        assert!(
            (-7.8..=-4.2).contains(&z) && (1.0..=3.0).contains(&x),
            "{row}, {col}"
        );
    }
    let mut obs = vec![0.0; env.observation_spec().size()];
    env.observe(&mut obs);
    assert_eq!(obs[2 * n..3 * n], env.memory[..]);
}

#[test]
fn a_share_of_still_boxes_stands_still_in_training_only() {
    let mut env = obstacle_env(TaskConfig {
        still_box_share: 0.5,
        ..obstacle_task()
    });
    // Of the boxes of a layout, how many stand still, and how many there are.
    let still_in_a_layout = |env: &mut ObstacleEnv| {
        env.reset_episode(&mut ChaCha8Rng::seed_from_u64(5));
        let still = env.boxes.iter().filter(|b| b.velocity == Vec2::ZERO);
        (still.count(), env.boxes.len())
    };
    // Evaluation: every box moves, as without the key.
    assert_eq!(still_in_a_layout(&mut env), (0, 200));
    // Training: about half of them stand.
    env.set_training_progress(1.0);
    let (still, count) = still_in_a_layout(&mut env);
    assert_eq!(count, 200);
    assert!((70..=130).contains(&still), "{still} of 200 still");
}
