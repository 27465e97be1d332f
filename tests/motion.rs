//! The motion layer end to end: features, mirroring, search, playback, the scripted baseline.

mod common;

use common::{bandai_dir, glider};
use glam::{Quat, Vec3};
use mmrl::motion::block_search::BlockSearch;
use mmrl::motion::database::{forward_kinematics, Database, Source, SourceClip};
use mmrl::motion::features::{FEATURE_DIM, POSE_DIM};
use mmrl::motion::search::{agree, squared_distance, BruteForce, KdSearch};
use mmrl::motion::settings::{FootHold, MotionConfig, Units};
use mmrl::tasks::baseline::{run_baseline, MOST_SLIDING_EPISODES};
use mmrl::tasks::scripted::{ScriptedConfig, Sight};
use mmrl::tasks::TaskConfig;
use std::sync::Arc;

fn clip(name: &str, bvh: mmrl::motion::bvh::Bvh) -> SourceClip {
    SourceClip {
        name: name.into(),
        bvh,
    }
}

fn exact_config() -> MotionConfig {
    MotionConfig {
        root_smoothing_s: 0.0,
        mirror: false,
        ..MotionConfig::default()
    }
}

fn close(a: f32, b: f32, tol: f32) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn features_of_a_straight_glide_are_as_computed_by_hand() {
    let db = Database::build(
        vec![clip("glide", glider(1.5, 0.0, 90, 1.0))],
        Source::Synthetic,
        &exact_config(),
    )
    .unwrap();
    assert_eq!(db.future_frames, [10, 20, 30]);
    // Frames 0..59 have 30 frames of future inside the 90-frame clip.
    assert_eq!(db.searchable.len(), 60);
    let f = db.raw_features[10];
    // Left foot under the left hip, 5 cm up; right foot mirrored (left is +X).
    let expected_pose = [
        0.1, 0.05, 0.0, -0.1, 0.05, 0.0, 0.0, 0.0, 1.5, 0.0, 0.0, 1.5, 0.0, 0.0, 1.5,
    ];
    for d in 0..POSE_DIM {
        assert!(
            close(f[d], expected_pose[d], 1e-3),
            "dim {d}: {} vs {}",
            f[d],
            expected_pose[d]
        );
    }
    // Root 0.5, 1.0, 1.5 m ahead, facing straight on.
    let expected_trajectory = [0.0, 0.5, 0.0, 1.0, 0.0, 1.5, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0];
    for d in 0..12 {
        assert!(
            close(f[POSE_DIM + d], expected_trajectory[d], 1e-3),
            "dim {}: {}",
            POSE_DIM + d,
            f[POSE_DIM + d]
        );
    }
}

#[test]
fn turning_left_turns_the_future_facing_towards_plus_x() {
    // 90 degrees/s in place: after 1/3 s the facing has turned 30 degrees.
    let db = Database::build(
        vec![clip("turn", glider(0.0, 90.0, 90, 1.0))],
        Source::Synthetic,
        &exact_config(),
    )
    .unwrap();
    let f = db.raw_features[5];
    for (k, deg) in [30f32, 60.0, 90.0].into_iter().enumerate() {
        let (s, c) = deg.to_radians().sin_cos();
        assert!(
            close(f[21 + 2 * k], s, 1e-3) && close(f[22 + 2 * k], c, 1e-3),
            "{k}: {:?}",
            &f[21..]
        );
    }
}

#[test]
fn centimetre_files_are_detected_and_give_the_same_features() {
    let m = Database::build(
        vec![clip("m", glider(1.2, 20.0, 60, 1.0))],
        Source::Synthetic,
        &exact_config(),
    )
    .unwrap();
    let cm = Database::build(
        vec![clip("cm", glider(1.2, 20.0, 60, 100.0))],
        Source::Synthetic,
        &exact_config(),
    )
    .unwrap();
    let forced = MotionConfig {
        units: Units::Cm,
        ..exact_config()
    };
    let cm_forced = Database::build(
        vec![clip("cm", glider(1.2, 20.0, 60, 100.0))],
        Source::Synthetic,
        &forced,
    )
    .unwrap();
    for f in 0..60 {
        for d in 0..FEATURE_DIM {
            assert!(close(m.raw_features[f][d], cm.raw_features[f][d], 1e-4));
            assert!(close(
                m.raw_features[f][d],
                cm_forced.raw_features[f][d],
                1e-4
            ));
        }
    }
}

/// CMU's skeleton is in its own unit (~0.0564 m): neither metres nor centimetres, so auto
/// scales the hips to a standing adult's height, and a number gives the unit itself.
#[test]
fn cmu_unit_files_are_read_at_their_true_size() {
    let Some(dir) = common::cmu_dir() else {
        return;
    };
    let at = |units: Units| {
        let config = MotionConfig {
            bvh_dir: Some(dir.clone()),
            units,
            ..MotionConfig::default()
        };
        Database::load(&config).unwrap().stats()
    };
    let auto = at(Units::Auto);
    let given = at(Units::Metres(0.0564));
    let as_cm = at(Units::Cm);
    println!(
        "auto: {:.4} m per unit, hips {:.3} m, fastest {:.2} m/s; given 0.0564: hips {:.3} m; \
         as centimetres: hips {:.3} m",
        auto.metres_per_unit,
        auto.hip_height_p50_m,
        auto.speed_max_m_per_s,
        given.hip_height_p50_m,
        as_cm.hip_height_p50_m
    );
    assert!(
        (auto.metres_per_unit / 0.0564 - 1.0).abs() < 0.03,
        "{auto:?}"
    );
    assert!((0.85..1.0).contains(&auto.hip_height_p50_m), "{auto:?}");
    assert!((0.85..1.0).contains(&given.hip_height_p50_m), "{given:?}");
    // A walk, not the 0.31 m/s the centimetre reading gave.
    assert!((1.2..2.5).contains(&auto.speed_max_m_per_s), "{auto:?}");
    assert!(as_cm.hip_height_p50_m < 0.2, "{as_cm:?}");
}

#[test]
fn a_missing_role_lists_the_joints_found() {
    let mut bvh = glider(1.0, 0.0, 40, 1.0);
    bvh.joints[4].name = "Ankle".into();
    let err =
        Database::build(vec![clip("x", bvh)], Source::Synthetic, &exact_config()).unwrap_err();
    assert!(
        err.contains("left_foot") && err.contains("Ankle") && err.contains("RightFoot"),
        "{err}"
    );
    // Naming it in the config fixes it.
    let mut bvh = glider(1.0, 0.0, 40, 1.0);
    bvh.joints[4].name = "Ankle".into();
    let mut config = exact_config();
    config.joints.left_foot = Some("Ankle".into());
    assert!(Database::build(vec![clip("x", bvh)], Source::Synthetic, &config).is_ok());
}

/// World positions of every joint of `frame`, the pose placed at its root.
fn world(db: &Database, frame: usize) -> Vec<Vec3> {
    let n = db.joint_count();
    let (t, r) = db.pose(frame);
    let mut p = vec![Vec3::ZERO; n];
    let mut q = vec![Quat::IDENTITY; n];
    forward_kinematics(&db.skeleton.parents, t, r, &mut p, &mut q);
    p.iter()
        .map(|v| db.root_positions[frame] + db.root_rotations[frame] * *v)
        .collect()
}

/// Mirrored clips are the originals reflected in the YZ plane, left and right swapped.
fn assert_mirror_is_exact(db: &Database, step: usize) {
    let originals: Vec<_> = db.clips.iter().filter(|c| !c.mirrored).collect();
    let mirrored: Vec<_> = db.clips.iter().filter(|c| c.mirrored).collect();
    assert_eq!(originals.len(), mirrored.len());
    let mut worst = 0f32;
    for (o, m) in originals.iter().zip(&mirrored) {
        for k in (0..o.end - o.start).step_by(step) {
            let a = world(db, o.start + k);
            let b = world(db, m.start + k);
            for j in 0..db.joint_count() {
                let reflected = a[j] * Vec3::new(-1.0, 1.0, 1.0);
                worst = worst.max((b[db.skeleton.mirror[j]] - reflected).length());
            }
        }
    }
    assert!(worst < 1e-3, "mirrored joints off by {worst} m");
    // ... and so are their features: `Normalization::mirror_part` of the original's.
    let mut worst = 0f32;
    for (o, m) in originals.iter().zip(&mirrored) {
        for k in (0..o.end - o.start).step_by(step) {
            let mut f = db.features[o.start + k];
            let (pose, trajectory) = f.split_at_mut(POSE_DIM);
            db.normalization.mirror_part(0, pose);
            db.normalization.mirror_part(POSE_DIM, trajectory);
            let g = db.features[m.start + k];
            worst = (0..FEATURE_DIM).fold(worst, |w, d| w.max((f[d] - g[d]).abs()));
        }
    }
    assert!(
        worst < 1e-3,
        "mirrored features off by {worst} (normalized)"
    );
}

#[test]
fn mirrored_clips_reflect_every_joint() {
    let clips = vec![
        clip("a", glider(1.0, 30.0, 60, 1.0)),
        clip("b", glider(2.0, -45.0, 60, 1.0)),
    ];
    let config = MotionConfig {
        mirror: true,
        ..MotionConfig::default()
    };
    let db = Database::build(clips, Source::Synthetic, &config).unwrap();
    assert_mirror_is_exact(&db, 1);
}

#[test]
fn bandai_database_mirrors_and_searches_exactly() {
    let Some(dir) = bandai_dir() else { return };
    let config = MotionConfig {
        bvh_dir: Some(dir),
        ..MotionConfig::default()
    };
    let db = Database::load(&config).unwrap();
    let stats = db.stats();
    assert_eq!(stats.frames, 2 * 42_591);
    assert_eq!(stats.clips, 2 * 318);
    assert_eq!(stats.feature_dim, 27);
    assert!(close(stats.fps, 30.0, 1e-3));
    assert!(stats.speed_max_m_per_s > 3.5 && stats.speed_p50_m_per_s > 1.0);
    // Bandai's joints have arbitrary local axes: the mirror must still be exact.
    assert_mirror_is_exact(&db, 37);

    assert_searches_are_exact(&db, 300);
}

#[test]
fn synthetic_database_searches_exactly() {
    let db = Database::load(&MotionConfig::default()).unwrap();
    assert_searches_are_exact(&db, 600);
}

/// On database frames' features (exact hits, and the same with noise), the block search
/// names brute force's frame at brute force's cost, plain and bounded by the cost of another
/// frame (as the matcher bounds it by the frame playing), and the k-d tree agrees up to ties.
fn assert_searches_are_exact(db: &Database, queries: usize) {
    let blocks = BlockSearch::new(db);
    let kd = KdSearch::new(db);
    let brute = BruteForce::new(db);
    let mut state = 7u64;
    let mut next = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 33) as f32 / (1u64 << 31) as f32
    };
    let n = db.frame_count();
    let pick = |r: f32| db.features[(r * n as f32) as usize % n];
    for i in 0..queries {
        let (f, playing) = (pick(next()), pick(next()));
        let noise = [0.0, 0.2, 1.0][i % 3];
        let mut wobble = [0f32; 27];
        for w in wobble.iter_mut() {
            *w = noise * (next() - 0.5);
        }
        let q: [f32; 27] = std::array::from_fn(|d| f[d] + wobble[d]);
        let b = brute.nearest(&q);
        assert_eq!(blocks.nearest(&q), b, "query {i}");
        let a = kd.nearest(&q);
        assert!(agree(&a, &b), "query {i}: kd {a:?} brute {b:?}");
        // Bounded by another frame's cost: the best frame only if it is strictly cheaper.
        let bound = squared_distance(&q, &playing);
        let within = (b.cost < bound).then_some(b);
        assert_eq!(blocks.nearest_within(&q, bound), within, "query {i}");
        // The bound is exclusive: the best cost itself finds nothing.
        assert_eq!(blocks.nearest_within(&q, b.cost), None, "query {i}");
        // Bounded by a cost just above the best, the tree finds the same frame.
        let c = kd
            .nearest_within(&q, b.cost * 1.01 + 1e-6)
            .expect("within the bound");
        assert!(agree(&c, &b));
        assert!(kd.nearest_within(&q, b.cost * 0.99 - 1e-6).is_none());
    }
}

/// The scripted baseline on `motion`'s database reaches its goals, the generated motion slides
/// no more than 1.5x the database's own clips, and the body is lowered at most 3 cm on
/// average to reach held feet.
fn baseline_keeps_feet_planted(motion: MotionConfig, hold: FootHold, episodes: usize, seed: u64) {
    let db = Arc::new(Database::load(&motion).unwrap());
    assert_eq!(db.foot_hold(motion.foot_hold), hold);
    let search = Arc::new(BlockSearch::new(&db));
    let summary = run_baseline(
        db,
        search,
        &motion,
        &TaskConfig::default(),
        &ScriptedConfig::default(),
        Sight::Sensor,
        episodes,
        seed,
    );
    println!("{summary:?}");
    assert!(summary.success_rate >= 0.95, "{summary:?}");
    assert!(
        summary.foot_sliding_cm_per_s <= 1.5 * summary.raw_foot_sliding_cm_per_s,
        "{summary:?}"
    );
    assert!(summary.mean_body_lowering_cm <= 3.0, "{summary:?}");
    // The episodes that slid farthest come most first, each with its share of the total.
    let most = &summary.most_sliding_episodes;
    assert_eq!(most.len(), MOST_SLIDING_EPISODES, "{summary:?}");
    assert!(most.windows(2).all(|w| w[0].sliding_cm >= w[1].sliding_cm));
    assert!(most.iter().all(|e| e.episode < episodes && e.share > 0.0));
    assert!(most.iter().map(|e| e.share).sum::<f32>() <= 1.0);
}

#[test]
fn bandai_scripted_baseline_reaches_goals_without_extra_foot_sliding() {
    let Some(dir) = bandai_dir() else { return };
    let motion = MotionConfig {
        bvh_dir: Some(dir),
        ..MotionConfig::default()
    };
    // Mocap feet move on the ground (heel strikes, toe-offs), so only planted ones are held.
    baseline_keeps_feet_planted(motion, FootHold::Planted, 40, 11);
}

/// Issue 3's acceptance on the built-in database (200 goals, seed 7): its feet are perfectly
/// planted (raw sliding 0.02 cm/s), and blending must not make them slide.
#[test]
fn synthetic_scripted_baseline_reaches_goals_without_extra_foot_sliding() {
    let motion = MotionConfig::default();
    assert!(Database::load(&motion).unwrap().raw_foot_sliding_cm_per_s <= 2.0);
    baseline_keeps_feet_planted(motion, FootHold::Down, 200, 7);
}

#[test]
fn the_jump_penalty_costs_how_far_the_pose_jumped() {
    use mmrl::rl::env::Env;
    use mmrl::tasks::goal::GoalEnv;
    let motion = MotionConfig::default();
    let db = Arc::new(Database::load(&motion).unwrap());
    let search = Arc::new(BlockSearch::new(&db));
    let env = |scale: f32| {
        let task = TaskConfig {
            reward_jump_scale: scale,
            ..TaskConfig::default()
        };
        GoalEnv::new(db.clone(), search.clone(), &motion, &task)
    };
    let (mut plain, mut penalized) = (env(0.0), env(2.0));
    let mut obs = vec![0f32; 17];
    plain.reset(3, &mut obs);
    penalized.reset(3, &mut obs);
    // Ask for hard turns, alternately left and right: no clip follows that, so playback jumps.
    let mut jumped = 0;
    for k in 0..20 {
        let turn = if k % 2 == 0 { 6.0 } else { -6.0 };
        let trajectory = [
            turn, 3.0, turn, 5.0, turn, 7.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0,
        ];
        let (a, b) = (
            plain.step(&trajectory, &mut obs),
            penalized.step(&trajectory, &mut obs),
        );
        let jump = penalized.last_pose_jump();
        assert_eq!(jump, plain.last_pose_jump());
        assert!((a.reward - b.reward - 2.0 * jump).abs() < 1e-4 * (1.0 + jump));
        jumped += usize::from(jump > 0.0);
        if a.done != mmrl::rl::env::Done::No {
            break;
        }
    }
    assert!(jumped > 0, "no step jumped");
}

#[test]
fn jumps_are_measured_in_the_embedded_databases_typical_jump() {
    use mmrl::motion::jump_unit::{pose_jump_unit, EMBEDDED_TYPICAL_POSE_JUMP};
    // The configs' penalty weights were tuned on the embedded database: there a jump is itself.
    let db = Database::load(&MotionConfig::default()).unwrap();
    let typical = db.typical_pose_jump();
    assert!(
        close(typical, EMBEDDED_TYPICAL_POSE_JUMP, 1e-5 * typical),
        "the embedded database's typical jump is {typical:?}: update EMBEDDED_TYPICAL_POSE_JUMP"
    );
    assert_eq!(pose_jump_unit(typical), 1.0);
    // Bandai's poses lie farther apart: each of its jumps counts for less.
    let Some(dir) = bandai_dir() else { return };
    let bandai = Database::load(&MotionConfig {
        bvh_dir: Some(dir),
        ..MotionConfig::default()
    })
    .unwrap();
    let unit = pose_jump_unit(bandai.typical_pose_jump());
    assert!(unit > 0.1 && unit < 0.4, "Bandai's jump unit {unit}");
}
