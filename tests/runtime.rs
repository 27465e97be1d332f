//! The runtime that plays an exported bundle (`mmrl export`, `mmrl::runtime`): it walks the
//! root path `mmrl play` walks, to goals and along a path, and plays the obstacle task as
//! `mmrl eval` does.

mod common;

use common::{episode_start, exported, mmrl, path_episode_start, play_roots, played_roots};
use glam::Vec2;
use mmrl::runtime::{Character, SharedBundle};
use mmrl::tasks::path::shapes::parse_paths;

/// Steps `character` at 30 Hz beside `played` (mmrl play's root at every frame), calling
/// `between` after each frame, and returns the largest distance between the two roots,
/// failing past 1 mm.
fn walk_as_played(
    character: &mut Character,
    played: &[glam::Vec3],
    mut between: impl FnMut(&mut Character),
) -> f32 {
    let mut worst = 0f32;
    for (i, want) in played.iter().enumerate() {
        character.step(1.0 / 30.0).unwrap();
        let got = character.pose().root_position;
        worst = worst.max((got - *want).length());
        assert!(
            worst < 1e-3,
            "frame {i}: the runtime is at {got}, play at {want}"
        );
        between(character);
    }
    worst
}

#[test]
fn the_runtime_walks_the_root_path_mmrl_play_walks() {
    let goals = [
        Vec2::new(3.0, 4.0),
        Vec2::new(-5.0, 2.0),
        Vec2::new(6.0, -6.0),
        Vec2::new(0.0, 0.0),
    ];
    let played = played_roots(&goals, 3);
    assert_eq!(played.len(), 900);

    let bundle = exported("goal");
    let (frame, root, heading) = episode_start(&bundle, 3);
    let mut character = Character::load(&bundle).unwrap();
    character
        .reset(root.x, root.z, heading, Some(frame))
        .unwrap();
    let mut next = goals.iter();
    let g = next.next().unwrap();
    character.set_goal(g.x, g.y).unwrap();
    let worst = walk_as_played(&mut character, &played, |c| {
        if c.state().goal.is_none() {
            if let Some(g) = next.next() {
                c.set_goal(g.x, g.y).unwrap();
            }
        }
    });
    assert_eq!(character.state().goals_reached, 4, "every goal reached");
    println!("30 s, 4 goals: largest distance from play's root {worst:e} m");
}

#[test]
fn the_runtime_plays_the_obstacle_task_as_mmrl_eval_does() {
    let bundle = exported("obstacles");
    let checkpoint = format!(
        "{}/checkpoints/pretrained/obstacles",
        env!("CARGO_MANIFEST_DIR")
    );
    let json = |args: &[&str]| -> serde_json::Value {
        let (code, out, err) = mmrl(args);
        assert_eq!(code, 0, "{err}");
        serde_json::from_str(&out).unwrap()
    };
    let common = ["--episodes", "30", "--seed", "7", "--json"];
    let runtime = json(
        &[
            &["bench", "runtime", "--bundle", bundle.to_str().unwrap()][..],
            &common,
        ]
        .concat(),
    );
    let eval = json(&[&["eval", "--checkpoint", &checkpoint][..], &common].concat());
    for key in ["success_rate", "collision_rate", "timeout_rate"] {
        let (a, b) = (runtime[key].as_f64().unwrap(), eval[key].as_f64().unwrap());
        println!("{key}: runtime {a:.3}, eval {b:.3}");
        assert!((a - b).abs() <= 0.02, "{key}: runtime {a}, eval {b}");
    }
    assert!(runtime["step_us_mean"].as_f64().unwrap() > 0.0);
}

#[test]
fn the_interpolated_pose_blends_the_last_two_frames_shown() {
    let mut character = Character::load(&exported("goal")).unwrap();
    character.reset(0.0, 0.0, 0.0, None).unwrap();
    character.set_goal(2.0, 8.0).unwrap();
    // At 120 Hz a frame is due every 4th step; `j` steps after one, the interpolated pose is
    // `j / 4` of the way from the frame before it to it.
    let mut shown = Vec::new();
    for k in 0..360usize {
        character.step(1.0 / 120.0).unwrap();
        shown.push(character.pose().clone());
        let smooth = character.interpolated_pose().clone();
        if k < 8 {
            continue;
        }
        let j = (k + 1) % 4;
        let (from, to) = (&shown[k - j - 1], &shown[k]);
        let t = j as f32 / 4.0;
        let want = from.root_position.lerp(to.root_position, t);
        assert!(
            (smooth.root_position - want).length() < 1e-5,
            "step {k}: {} is not {want}",
            smooth.root_position
        );
        for (i, q) in smooth.local_rotations.iter().enumerate() {
            let want = from.local_rotations[i].slerp(to.local_rotations[i], t);
            assert!(q.abs_diff_eq(want, 1e-5) || q.abs_diff_eq(-want, 1e-5));
            assert!((q.length() - 1.0).abs() < 1e-4);
        }
    }
    let moved = shown[359].root_position - shown[120].root_position;
    assert!(moved.length() > 2.0, "the character walked ({moved})");
}

#[test]
fn characters_of_one_shared_bundle_walk_on_threads_of_their_own_as_they_would_alone() {
    fn sendable<T: Send>() {}
    fn shareable<T: Send + Sync>() {}
    sendable::<Character>();
    shareable::<SharedBundle>();
    let bundle = SharedBundle::load(&exported("goal")).unwrap();
    let walk = |c: &mut Character, goal: Vec2| {
        c.set_goal(goal.x, goal.y).unwrap();
        (0..600)
            .map(|_| {
                c.step(1.0 / 60.0).unwrap();
                c.pose().root_position
            })
            .collect::<Vec<_>>()
    };
    let goals = [
        Vec2::new(4.0, 5.0),
        Vec2::new(-6.0, 1.0),
        Vec2::new(2.0, -7.0),
    ];
    let alone: Vec<_> = goals
        .iter()
        .map(|&g| walk(&mut Character::load(&exported("goal")).unwrap(), g))
        .collect();
    let threads: Vec<_> = goals
        .iter()
        .map(|&g| {
            let mut c = Character::from_shared(&bundle).unwrap();
            std::thread::spawn(move || (walk(&mut c, g), c.state().goals_reached))
        })
        .collect();
    for (thread, alone) in threads.into_iter().zip(alone) {
        let (shared, reached) = thread.join().unwrap();
        assert_eq!(reached, 1);
        assert_eq!(
            shared, alone,
            "a shared character walks as one loaded alone"
        );
    }
}

#[test]
fn the_runtime_follows_a_path_as_mmrl_play_does() {
    let json = r#"[{"points": [[0, 0], [0, 4], [3, 7], [7, 7], [7, 3]], "speed": 1.3}]"#;
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("paths.json");
    std::fs::write(&file, json).unwrap();
    let played = play_roots(
        "path",
        &["--paths", file.to_str().unwrap(), "--seconds", "20"],
        5,
    );
    assert_eq!(played.len(), 600);

    let bundle = exported("path");
    let given = parse_paths(json, "inline", 20.0).unwrap();
    let (frame, root, heading) = path_episode_start(&bundle, 5, given);
    let mut character = Character::load(&bundle).unwrap();
    character
        .reset(root.x, root.z, heading, Some(frame))
        .unwrap();
    let points = [[0.0, 0.0], [0.0, 4.0], [3.0, 7.0], [7.0, 7.0], [7.0, 3.0]];
    character.set_path(&points, 1.3).unwrap();
    let worst = walk_as_played(&mut character, &played, |_| {});
    let state = character.state();
    assert_eq!(state.goals_reached, 1, "the path's end reached");
    assert!(state.goal.is_none());
    println!("20 s along a path: largest distance from play's root {worst:e} m");
}

#[test]
fn a_games_boxes_move_in_straight_lines_unless_told_to_move_as_in_training() {
    use mmrl::runtime::BoxMotion;
    use mmrl::tasks::obstacles::boxes::MovingBox;
    // A wall sweeping at a character with no goal, too long and fast to step out of: in
    // training it would bounce off the character; a game's box goes on, and touches it.
    let drifting = MovingBox {
        center: Vec2::new(0.0, 3.0),
        axis: Vec2::X,
        half_extents: Vec2::new(5.0, 0.3),
        velocity: Vec2::new(0.0, -2.0),
    };
    let contacts = |motion: Option<BoxMotion>| {
        let mut character = Character::load(&exported("obstacles")).unwrap();
        if let Some(m) = motion {
            character.set_box_motion(m);
        }
        character.set_boxes(&[drifting]).unwrap();
        for _ in 0..10 * 60 {
            character.step(1.0 / 60.0).unwrap();
        }
        character.state().collisions
    };
    let (straight, trained) = (contacts(None), contacts(Some(BoxMotion::AsTrained)));
    println!(
        "a wall sweeping at the character: {straight} contacts straight, {trained} as trained"
    );
    assert!(
        straight >= 1,
        "a game's box passed through the character untouched"
    );
    assert_eq!(trained, 0, "the trained boxes yield to the character");
}

/// The root path (relative to the start) of 20 s walking to `goals` (relative to the start)
/// among `boxes` (relative too), from a reset at `start`.
fn relative_walk(bundle: &str, start: Vec2, goals: &[Vec2], boxes: &[Vec2]) -> Vec<Vec2> {
    use mmrl::tasks::obstacles::boxes::MovingBox;
    let mut character = Character::load(&exported(bundle)).unwrap();
    character.reset(start.x, start.y, 0.3, None).unwrap();
    if !boxes.is_empty() {
        let boxes: Vec<MovingBox> = boxes
            .iter()
            .map(|&c| MovingBox {
                center: start + c,
                axis: Vec2::X,
                half_extents: Vec2::new(1.5, 0.2),
                velocity: Vec2::new(0.1, 0.0),
            })
            .collect();
        character.set_boxes(&boxes).unwrap();
    }
    let mut next = goals.iter();
    let mut path = Vec::new();
    for _ in 0..20 * 30 {
        if character.state().goal.is_none() {
            if let Some(g) = next.next() {
                character.set_goal(start.x + g.x, start.y + g.y).unwrap();
            }
        }
        character.step(1.0 / 30.0).unwrap();
        path.push(Vec2::from(character.state().root) - start);
    }
    path
}

#[test]
fn a_character_reset_anywhere_walks_as_at_the_origin() {
    let goals = [Vec2::new(3.0, 5.0), Vec2::new(-4.0, 9.0)];
    let boxes = [Vec2::new(2.0, 2.5), Vec2::new(-3.0, 6.0)];
    for bundle in ["goal", "obstacles", "navigate", "level"] {
        let boxes: &[Vec2] = if bundle == "goal" { &[] } else { &boxes };
        let home = relative_walk(bundle, Vec2::ZERO, &goals, boxes);
        let reached = home.last().unwrap().distance(goals[1]);
        assert!(
            reached < 1.0,
            "{bundle}: at the origin it ends {reached} m from its goal"
        );
        for (start, tolerance) in [
            (Vec2::new(1000.0, -1000.0), 1e-3),
            (Vec2::new(-1000.0, 1000.0), 1e-3),
            (Vec2::new(18.0, 0.0), 1e-3),
            (Vec2::new(10_000.0, -10_000.0), 4e-3),
        ] {
            let away = relative_walk(bundle, start, &goals, boxes);
            let worst = home
                .iter()
                .zip(&away)
                .map(|(a, b)| a.distance(*b))
                .fold(0.0, f32::max);
            println!("{bundle} reset at {start}: {worst:e} m from the walk at the origin");
            assert!(worst <= tolerance, "{bundle} at {start}: {worst} m off");
        }
    }
}

#[test]
fn a_goal_far_beyond_training_is_reached_along_the_way() {
    for bundle in ["goal", "obstacles", "navigate", "level"] {
        let mut character = Character::load(&exported(bundle)).unwrap();
        character.reset(18.0, 0.0, 0.0, None).unwrap();
        character.set_goal(18.0 + 60.0, 80.0).unwrap();
        let mut seconds = 0;
        while character.state().goals_reached == 0 && seconds < 150 {
            for _ in 0..30 {
                character.step(1.0 / 30.0).unwrap();
            }
            seconds += 1;
        }
        let root = Vec2::from(character.state().root);
        println!("{bundle}: a goal 100 m away reached in {seconds} s, root at {root}");
        assert_eq!(
            character.state().goals_reached,
            1,
            "{bundle} stands at {root}"
        );
    }
}

#[test]
fn the_level_is_handed_over_once_and_walked_round() {
    use mmrl::tasks::obstacles::boxes::MovingBox;
    let still = |center: Vec2, half_length: f32| MovingBox {
        center,
        axis: Vec2::X,
        half_extents: Vec2::new(half_length, 0.3),
        velocity: Vec2::ZERO,
    };
    // A level 300 m from the origin: a 12 m wall across the way to a goal 12 m ahead, and
    // crates all over the level far from it.
    let at = Vec2::new(300.0, -200.0);
    let mut level = vec![still(at + Vec2::new(0.0, 6.0), 6.0)];
    for k in 0..4000 {
        let (x, z) = ((k % 63) as f32 * 3.1 - 98.0, (k / 63) as f32 * 3.1 - 98.0);
        let p = at + Vec2::new(x, z);
        if p.distance(at) > 30.0 {
            level.push(still(p, 0.5));
        }
    }
    let mut character = Character::load(&exported("navigate")).unwrap();
    character.set_static_boxes(&level).unwrap();
    character.reset(at.x, at.y, 0.0, None).unwrap();
    character.set_goal(at.x, at.y + 12.0).unwrap();
    for _ in 0..40 * 30 {
        character.step(1.0 / 30.0).unwrap();
    }
    let state = character.state();
    println!(
        "round a still wall: {} goal(s), {} collision(s)",
        state.goals_reached, state.collisions
    );
    assert_eq!((state.goals_reached, state.collisions), (1, 0));

    let moving = MovingBox {
        velocity: Vec2::new(0.5, 0.0),
        ..still(at, 1.0)
    };
    let why = character.set_static_boxes(&[moving]).unwrap_err();
    assert!(
        why.contains("box 0 moves") && why.contains("set_boxes"),
        "{why}"
    );
}

#[test]
fn coordinates_past_the_limit_are_refused_with_their_name() {
    let mut character = Character::load(&exported("goal")).unwrap();
    let why = character.reset(2e5, 0.0, 0.0, None).unwrap_err();
    assert!(why.starts_with("reset:") && why.contains("100000"), "{why}");
    let why = character.set_goal(0.0, f32::NAN).unwrap_err();
    assert!(
        why.starts_with("set_goal:") && why.contains("100000"),
        "{why}"
    );
    let mut navigate = Character::load(&exported("navigate")).unwrap();
    let far = mmrl::tasks::obstacles::boxes::MovingBox {
        center: Vec2::new(0.0, -3e5),
        axis: Vec2::X,
        half_extents: Vec2::ONE,
        velocity: Vec2::ZERO,
    };
    let why = navigate.set_boxes(&[far]).unwrap_err();
    assert!(why.starts_with("set_boxes: box 0"), "{why}");
    // Nothing changed: it still walks to a goal.
    navigate.set_goal(0.0, 4.0).unwrap();
    for _ in 0..15 * 30 {
        navigate.step(1.0 / 30.0).unwrap();
    }
    assert_eq!(navigate.state().goals_reached, 1);
}
