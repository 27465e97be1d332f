//! Playback: root motion, jumps, inertialization.

mod common;

use common::glider;
use glam::{Quat, Vec3};
use mmrl::motion::database::{Database, Source, SourceClip};
use mmrl::motion::features::POSE_DIM;
use mmrl::motion::matching::Matcher;
use mmrl::motion::pose::PoseTracker;
use mmrl::motion::search::KdSearch;
use mmrl::motion::settings::MotionConfig;
use std::sync::Arc;

fn database(config: &MotionConfig) -> Arc<Database> {
    let clips = vec![
        SourceClip {
            name: "walk".into(),
            bvh: glider(1.0, 0.0, 120, 1.0),
        },
        SourceClip {
            name: "run-left".into(),
            bvh: glider(3.0, 60.0, 120, 1.0),
        },
    ];
    Arc::new(Database::build(clips, Source::Synthetic, config).unwrap())
}

#[test]
fn asking_for_the_current_trajectory_plays_straight_and_integrates_the_root() {
    let config = MotionConfig {
        mirror: false,
        ..MotionConfig::default()
    };
    let db = database(&config);
    let search = Arc::new(KdSearch::new(&db));
    let mut m = Matcher::new(db.clone(), search, &config);
    m.reset(20, Vec3::new(2.0, 0.0, 3.0), Quat::from_rotation_y(1.0));
    let mut frames = Vec::new();
    for _ in 0..10 {
        let own = db.features[m.frame];
        let report = m.step(&own[POSE_DIM..], |e| frames.push(e.frame));
        assert_eq!(report.jumps, 0);
    }
    assert_eq!(frames, (21..81).collect::<Vec<_>>());
    // 60 frames of the 1 m/s walk (away from the clip ends, where smoothing bends the root): 2 m along the facing, wherever the character started.
    let travelled = m.root_position - Vec3::new(2.0, 0.0, 3.0);
    let expected = Quat::from_rotation_y(1.0) * Vec3::new(0.0, 0.0, 2.0);
    assert!(
        (travelled - expected).length() < 1e-3,
        "{travelled} vs {expected}"
    );
}

#[test]
fn a_different_trajectory_jumps_and_inertialization_removes_the_pop() {
    let config = MotionConfig {
        mirror: false,
        foot_lock: false,
        ..MotionConfig::default()
    };
    let db = database(&config);
    let search = Arc::new(KdSearch::new(&db));
    let mut m = Matcher::new(db.clone(), search, &config);
    let mut pose = PoseTracker::new(db.clone(), &config);
    m.reset(10, Vec3::ZERO, Quat::IDENTITY);
    pose.reset(&mmrl::motion::matching::FrameEvent {
        frame: 10,
        jumped_from: None,
        root_position: m.root_position,
        root_rotation: m.root_rotation,
    });
    // Ask for the run-left clip's trajectory.
    let run = db.clips[1].start + 20;
    let wanted = db.features[run];
    let dt = 1.0 / db.fps;
    let hips = db.skeleton.roles.hips;
    let mut last = pose.world_positions[hips];
    let mut largest_step = 0f32;
    let mut jumped = false;
    m.step(&wanted[POSE_DIM..], |e| {
        jumped |= e.jumped_from.is_some();
        pose.update(e, dt);
        largest_step = largest_step.max((pose.world_positions[hips] - last).length());
        last = pose.world_positions[hips];
    });
    assert!(jumped, "the run clip should win the search");
    assert_eq!(db.clip_of[m.frame], 1);
    // The hips move smoothly (a 3 m/s run covers 0.1 m per frame).
    assert!(
        largest_step < 0.15,
        "hips moved {largest_step} m in one frame"
    );
}
