//! Playback: root motion, jumps, inertialization.

mod common;

use common::{bandai_dir, glider};
use glam::{Quat, Vec3};
use mmrl::motion::block_search::BlockSearch;
use mmrl::motion::database::{Database, Source, SourceClip};
use mmrl::motion::features::POSE_DIM;
use mmrl::motion::matching::{FrameEvent, Matcher};
use mmrl::motion::pose::PoseTracker;
use mmrl::motion::settings::{FootHold, MotionConfig};
use mmrl::tasks::goal::GoalEnv;
use mmrl::tasks::TaskConfig;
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
    let search = Arc::new(BlockSearch::new(&db));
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
    let search = Arc::new(BlockSearch::new(&db));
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

/// Plays `frames` with the root moved as the matcher moves it, jumping wherever consecutive
/// frames are not neighbours; returns the shown left foot after every frame and whether it was
/// within `contact_height_m` of the ground, and the largest body lowering.
fn play_left_foot(
    db: &Arc<Database>,
    config: &MotionConfig,
    frames: &[usize],
) -> (Vec<(Vec3, bool)>, f32) {
    let mut pose = PoseTracker::new(db.clone(), config);
    let (mut position, mut rotation) = (Vec3::ZERO, Quat::IDENTITY);
    let dt = 1.0 / db.fps;
    let left = db.skeleton.roles.left_foot;
    let mut out = Vec::new();
    let mut lowest = 0f32;
    for (i, &frame) in frames.iter().enumerate() {
        let jumped_from = (i > 0 && frame != frames[i - 1] + 1).then(|| frames[i - 1]);
        if i > 0 {
            let (delta, turn) = db.root_delta(frames[i - 1]);
            position += rotation * delta;
            rotation = (rotation * turn).normalize();
        }
        let event = mmrl::motion::matching::FrameEvent {
            frame,
            jumped_from,
            root_position: position,
            root_rotation: rotation,
        };
        if i == 0 {
            pose.reset(&event);
        } else {
            pose.update(&event, dt);
        }
        let foot = pose.world_positions[left];
        let down = foot.y - db.foot_ground[0] < config.contact_height_m;
        out.push((foot, down));
        lowest = lowest.max(pose.body_lowering_m());
    }
    (out, lowest)
}

#[test]
fn a_foot_down_through_a_jump_stays_put_until_it_lifts() {
    let config = MotionConfig::default();
    let db = Arc::new(Database::load(&config).unwrap());
    assert_eq!(db.foot_hold(config.foot_hold), FootHold::Down);
    // The start of a left stance, and a frame of another clip whose left stance has at least
    // 10 frames left with the foot 10-20 cm elsewhere relative to the root: blending from one
    // to the other would drag the planted foot that far.
    let stance = |f: usize, n: usize| {
        (f..f + n).all(|g| db.contacts[g][0] && db.clip_of[g] == db.clip_of[f])
    };
    let local = |f: usize| db.raw_features[f][0..3].to_vec();
    let a = (0..db.frame_count() - 40)
        .find(|&f| stance(f, 12) && db.clip(f).start + 30 < f)
        .expect("a left stance");
    let b = (0..db.frame_count() - 40)
        .find(|&f| {
            db.clip_of[f] != db.clip_of[a] && stance(f, 10) && {
                let (p, q) = (local(a + 2), local(f));
                let d = ((p[0] - q[0]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
                (0.1..0.2).contains(&d)
            }
        })
        .expect("a far left stance in another clip");
    let frames: Vec<usize> = (a..a + 3).chain(b..b + 30).collect();
    let (held, lowest) = play_left_foot(&db, &config, &frames);
    let unheld = MotionConfig {
        foot_lock: false,
        ..config.clone()
    };
    let (blended, _) = play_left_foot(&db, &unheld, &frames);
    // While the foot stays down after the jump it does not move; unheld, the blend drags it.
    let down_after_jump = held[2..].iter().take_while(|(_, down)| *down).count();
    assert!(down_after_jump >= 8, "down for {down_after_jump} frames");
    let drift = |track: &[(Vec3, bool)]| {
        let (p, q) = (track[2].0, track[2 + down_after_jump - 1].0);
        ((p.x - q.x).powi(2) + (p.z - q.z).powi(2)).sqrt()
    };
    println!(
        "down {down_after_jump} frames; held drift {} m, blended {} m, lowered {lowest} m",
        drift(&held),
        drift(&blended)
    );
    assert!(drift(&held) < 1e-3, "held foot moved {} m", drift(&held));
    assert!(
        drift(&blended) > 0.03,
        "the blend moved the foot {} m",
        drift(&blended)
    );
    // The legs reached it with the body lowered at most the 10 cm allowed.
    assert!(lowest <= 0.1 + 1e-6, "lowered {lowest} m");
}

/// World joint positions of every frame the goal env shows, with the frame's event.
type Shown = Arc<std::sync::Mutex<Vec<(FrameEvent, Vec<Vec3>)>>>;

#[test]
fn an_episode_shows_its_first_match_afresh_and_blends_later_jumps() {
    // The synthetic database: stepping feet, so a blended pose differs from a popped one.
    let config = MotionConfig::default();
    let db = Arc::new(Database::load(&config).unwrap());
    let search = Arc::new(BlockSearch::new(&db));
    let mut env = GoalEnv::new(db.clone(), search, &config, &TaskConfig::default());
    env.track_poses();
    let shown: Shown = Default::default();
    let sink = shown.clone();
    env.output.as_mut().unwrap().on_frame = Some(Box::new(move |event, pose| {
        sink.lock()
            .unwrap()
            .push((*event, pose.world_positions.clone()));
    }));
    // Start mid-walk and ask for a run: the first search jumps there.
    let clip = |name: &str| db.clips.iter().find(|c| c.name == name).unwrap();
    let (walk, run) = (clip("walk_arcs"), clip("run_arcs_fast"));
    env.matcher
        .reset(walk.start + 30, Vec3::ZERO, Quat::IDENTITY);
    env.begin_episode();
    let run_query = db.features[run.start + 30][POSE_DIM..].to_vec();
    env.play(&run_query);
    let walk_query = db.features[walk.start + 60][POSE_DIM..].to_vec();
    env.play(&walk_query);

    let shown = shown.lock().unwrap();
    let fresh = |event: &FrameEvent| {
        let mut pose = PoseTracker::new(db.clone(), &config);
        pose.reset(event);
        pose.world_positions
    };
    let (first, first_positions) = &shown[0];
    assert!(first.jumped_from.is_some(), "the first search jumps");
    // Nothing had been shown: the pose is the destination's own, not a blend from the start.
    assert_eq!(*first_positions, fresh(first));
    // The next step's jump back to the walk is blended from what was shown.
    let step = env.matcher.step_frames;
    let (second, second_positions) = &shown[step];
    assert!(second.jumped_from.is_some(), "the second search jumps back");
    let popped = fresh(second);
    let gap = second_positions
        .iter()
        .zip(&popped)
        .map(|(a, b)| a.distance(*b))
        .fold(0f32, f32::max);
    assert!(gap > 0.01, "a later jump is blended ({gap} m from the pop)");
}

#[test]
fn the_previous_query_is_observed_after_the_goal_and_mirrors_as_a_query() {
    use mmrl::motion::features::TRAJECTORY_DIM;
    use mmrl::rl::env::Env;
    let config = MotionConfig::default();
    let db = Arc::new(Database::load(&config).unwrap());
    let search = Arc::new(BlockSearch::new(&db));
    let task = TaskConfig {
        observe_previous_query: true,
        ..TaskConfig::default()
    };
    let mut env = GoalEnv::new(db.clone(), search, &config, &task);
    let goal = POSE_DIM + 2;
    assert_eq!(env.observation_spec().state, goal + TRAJECTORY_DIM);

    let mut obs = vec![f32::NAN; goal + TRAJECTORY_DIM];
    env.reset(5, &mut obs);
    assert!(obs[goal..].iter().all(|&x| x == 0.0), "nothing played yet");
    let clip = db.clips.iter().find(|c| c.name == "walk_arcs").unwrap();
    let query = db.features[clip.start + 40][POSE_DIM..].to_vec();
    env.step(&query, &mut obs);
    assert_eq!(obs[goal..], query[..]);

    // The observed query mirrors exactly as the action does.
    let (mut mirrored_obs, mut mirrored_query) = (obs.clone(), query.clone());
    assert!(env.mirror(&mut mirrored_obs, &mut mirrored_query));
    assert_eq!(mirrored_obs[goal..], mirrored_query[..]);
    assert!(mirrored_obs[goal..]
        .iter()
        .zip(&query)
        .any(|(a, b)| (a - b).abs() > 0.1));

    // A new episode forgets it.
    env.reset(6, &mut obs);
    assert!(obs[goal..].iter().all(|&x| x == 0.0));
}

/// Shown frames beyond the database's envelope over constructed jumps between frames of
/// different clips (each played 10 frames, then 20 after the jump).
struct FarJumps {
    /// Frames beyond the envelope (a joint too fast or a foot too high)...
    beyond: u64,
    /// ...those with a foot above the highest the clips lift it...
    feet_too_high: u64,
    /// ...of this many.
    frames: u64,
}

fn frames_beyond_after_far_jumps(config: &MotionConfig) -> FarJumps {
    let db = Arc::new(Database::load(config).unwrap());
    let mut pose = PoseTracker::new(db.clone(), config);
    let mut meter = mmrl::motion::envelope::EnvelopeMeter::new(&db);
    let mut feet_too_high = 0;
    let dt = 1.0 / db.fps;
    let event = |frame: usize, jumped_from: Option<usize>| FrameEvent {
        frame,
        jumped_from,
        root_position: Vec3::ZERO,
        root_rotation: Quat::IDENTITY,
    };
    let mut show = |meter: &mut mmrl::motion::envelope::EnvelopeMeter,
                    pose: &PoseTracker,
                    frame: usize,
                    jumped: bool| {
        meter.last = None;
        meter.add(&pose.world_positions, frame, jumped, dt);
        feet_too_high += meter.last.as_ref().is_some_and(|b| b.foot_above_m > 0.0) as u64;
    };
    let frames = db.searchable.len();
    for k in 0..200 {
        let from = db.searchable[(k * 7919) % frames] as usize;
        let to = db.searchable[(k * 104_729 + frames / 2) % frames] as usize;
        if db.clip_of[from] == db.clip_of[to] {
            continue;
        }
        meter.cut();
        pose.reset(&event(from, None));
        show(&mut meter, &pose, from, false);
        for f in from + 1..from + 10 {
            pose.update(&event(f, None), dt);
            show(&mut meter, &pose, f, false);
        }
        pose.update(&event(to, Some(from + 9)), dt);
        show(&mut meter, &pose, to, true);
        for f in to + 1..to + 20 {
            pose.update(&event(f, None), dt);
            show(&mut meter, &pose, f, false);
        }
    }
    FarJumps {
        beyond: meter.beyond,
        feet_too_high,
        frames: meter.frames,
    }
}

/// Far jumps on the synthetic database stay inside the clips' envelope: a joint-by-joint
/// blend can lift a foot above the highest any clip lifts it (8 of 5,790 frames here with the
/// default blend, 17 carrying the velocity), and the pose brings it down under that with the
/// leg's IK, whichever blend and with the stricter `motion.foot_ceiling` too; no joint moves
/// faster than the clips move it.
#[test]
fn far_jumps_keep_the_feet_under_the_highest_the_clips_lift_them() {
    use mmrl::motion::settings::BlendVelocity;
    let shrinking = MotionConfig::default();
    let carried = MotionConfig {
        blend_velocity: BlendVelocity::Carry,
        ..shrinking.clone()
    };
    let ceiling = MotionConfig {
        foot_ceiling: true,
        ..shrinking.clone()
    };
    for (name, config) in [
        ("default", &shrinking),
        ("velocity carried", &carried),
        ("foot ceiling", &ceiling),
    ] {
        let run = frames_beyond_after_far_jumps(config);
        println!(
            "{name}: {} of {} frames beyond the envelope, {} with a foot too high",
            run.beyond, run.frames, run.feet_too_high
        );
        assert!(run.frames > 5000);
        assert_eq!(run.feet_too_high, 0, "{name}");
        // Measured: 0 each (carried, a knee 1.1x its fastest before the legs' IK kept to
        // the clips' speeds).
        assert_eq!(run.beyond, 0, "{name}: {} frames beyond", run.beyond);
    }
}

/// Far jumps among the clips of `dir`: no foot shown above the highest the clips lift it, and
/// at most `share` of the frames beyond the envelope.
fn far_jumps_stay_within(dir: std::path::PathBuf, share: f64) {
    let config = MotionConfig {
        bvh_dir: Some(dir),
        ..MotionConfig::default()
    };
    let FarJumps {
        beyond,
        feet_too_high,
        frames,
    } = frames_beyond_after_far_jumps(&config);
    println!(
        "{beyond} of {frames} frames beyond the envelope, {feet_too_high} with a foot too high"
    );
    assert_eq!(feet_too_high, 0);
    assert!(
        beyond as f64 <= share * frames as f64,
        "{beyond} of {frames} frames beyond the clips' envelope"
    );
}

/// A blend between a clip and a mirrored one stays within the clips: the mirrored local
/// rotations are expressed as the originals are (Bandai's right arm runs along -X, its left
/// along +X), so no joint swings half round between them. Far jumps among all frames of the
/// Bandai database, half of them to or from a mirrored clip.
#[test]
fn far_jumps_on_real_mocap_stay_within_the_clips() {
    let Some(dir) = bandai_dir() else { return };
    // Measured: 0 of 6,000 (135 with the mirror's frames half a turn from the originals').
    far_jumps_stay_within(dir, 0.002);
}

/// CMU's three slow clips (stand, walk, stop) make a tight envelope: far jumps among them
/// blend joints faster than the clips ever move them unless the blend waits while a clip
/// moves fast (`PoseTracker`'s blend within the envelope) and the legs' IK keeps to the
/// clips' speeds. What is left is wrists and fingers at 1.12-1.16x, 3-8 frames after a jump:
/// a blend that waits still turns them with the arm.
#[test]
fn far_jumps_on_slow_clips_blend_within_their_speeds() {
    let Some(dir) = common::cmu_dir() else { return };
    // Measured: 24 of 5,100 (29 before the legs' IK kept to the clips' speeds, 154 before
    // the blend waited).
    far_jumps_stay_within(dir, 0.01);
}

/// On CMU's clips at 120 fps the scripted goal controller's motion stays inside them: their
/// knees are slow, and a knee that the IK straightened to reach a held foot would swing round
/// faster than any clip moves it when the foot lets go (1.34x before the legs' IK kept to the
/// clips' speeds, 0.79 frames per minute; measured now 0).
#[test]
fn a_goal_walk_on_slow_clips_at_120_fps_stays_inside_them() {
    let Some(dir) = common::cmu_dir() else { return };
    let root = env!("CARGO_MANIFEST_DIR");
    let (code, out, err) = common::mmrl(&[
        "baseline",
        "--config",
        &format!("{root}/configs/goal.toml"),
        "--episodes",
        "200",
        "--seed",
        "7",
        "--json",
        "--set",
        &format!("motion.bvh_dir={}", dir.display()),
    ]);
    assert_eq!(code, 0, "{err}");
    let report: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(report["success_rate"].as_f64(), Some(1.0));
    assert_eq!(
        report["frames_beyond_envelope_per_min"].as_f64(),
        Some(0.0),
        "{}",
        report["worst_envelope_frames"]
    );
}

/// A held foot the legs cannot reach, even with the body lowered, rises (as a heel does when
/// the body passes over the foot) before it is dragged: constructed jumps to a left stance
/// 25-40 cm from where the foot is held, relative to the root.
#[test]
fn a_held_foot_out_of_reach_rises_before_it_slides() {
    let config = MotionConfig::default();
    let db = Arc::new(Database::load(&config).unwrap());
    let stance = |f: usize, n: usize| {
        (f..f + n).all(|g| db.contacts[g][0] && db.clip_of[g] == db.clip_of[f])
    };
    let local = |f: usize| db.raw_features[f][0..3].to_vec();
    let starts: Vec<usize> = (0..db.frame_count() - 40)
        .filter(|&f| stance(f, 12) && db.clip(f).start + 30 < f)
        .step_by(40)
        .take(20)
        .collect();
    let (mut dragged_low, mut dragged_raised, mut pairs) = (0f32, 0f32, 0);
    for &a in &starts {
        let Some(b) = (0..db.frame_count() - 40).find(|&f| {
            db.clip_of[f] != db.clip_of[a] && stance(f, 10) && {
                let (p, q) = (local(a + 2), local(f));
                let d = ((p[0] - q[0]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
                (0.25..0.4).contains(&d)
            }
        }) else {
            continue;
        };
        pairs += 1;
        let frames: Vec<usize> = (a..a + 3).chain(b..b + 30).collect();
        let (held, _) = play_left_foot(&db, &config, &frames);
        for w in held[2..].windows(2) {
            let ((p, down), (q, _)) = (w[0], w[1]);
            let moved = ((p.x - q.x).powi(2) + (p.z - q.z).powi(2)).sqrt();
            if down && moved > 1e-3 {
                if p.y - db.foot_ground[0] < 0.015 {
                    dragged_low += moved;
                } else {
                    dragged_raised += moved;
                }
            }
        }
    }
    println!("{pairs} jumps: held feet dragged {dragged_low} m low, {dragged_raised} m raised");
    assert!(pairs >= 10);
    // Measured: 0 m low and 0.22 m raised (without the rise 0.18 m low and 0.58 m raised).
    assert!(
        dragged_low < 1e-3,
        "dragged {dragged_low} m along the ground"
    );
    assert!(dragged_raised < 0.4, "dragged {dragged_raised} m");
}
