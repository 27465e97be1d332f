//! The built-in synthetic database: determinism, speed, coverage and motion quality.
//! Figures print with `cargo test --release --test synth -- --nocapture`.

use glam::{Quat, Vec3};
use mmrl::motion::bvh::{quat_to_euler_degrees, Bvh, BvhJoint, Channel};
use mmrl::motion::database::SourceClip;
use mmrl::motion::sliding::{ground_level, SlidingMeter};
use mmrl::motion::synth::generate;
use std::sync::OnceLock;
use std::time::Instant;

fn clips() -> &'static [SourceClip] {
    static CLIPS: OnceLock<Vec<SourceClip>> = OnceLock::new();
    CLIPS.get_or_init(generate)
}

fn joint(bvh: &Bvh, name: &str) -> usize {
    bvh.joints
        .iter()
        .position(|j| j.name == name)
        .unwrap_or_else(|| panic!("no joint {name}"))
}

/// World positions of every frame of a clip.
fn world(clip: &SourceClip) -> Vec<Vec<Vec3>> {
    (0..clip.bvh.frame_count())
        .map(|f| clip.bvh.world_positions(f))
        .collect()
}

fn all_world() -> &'static [Vec<Vec<Vec3>>] {
    static WORLD: OnceLock<Vec<Vec<Vec<Vec3>>>> = OnceLock::new();
    WORLD.get_or_init(|| clips().iter().map(world).collect())
}

fn seconds(clip: &SourceClip) -> f32 {
    clip.bvh.frame_count() as f32 * clip.bvh.frame_time
}

const FEET: [&str; 2] = ["LeftFoot", "RightFoot"];

/// Ground level of each foot joint over all frames of all clips.
fn ground() -> [f32; 2] {
    FEET.map(|name| {
        let mut heights: Vec<f32> = clips()
            .iter()
            .zip(all_world())
            .flat_map(|(c, w)| {
                let j = joint(&c.bvh, name);
                w.iter().map(move |p| p[j].y)
            })
            .collect();
        ground_level(&mut heights)
    })
}

/// Hips speed per frame: horizontal displacement over +-3 frames (0.2 s).
fn hips_speed(clip: &SourceClip, world: &[Vec<Vec3>]) -> Vec<f32> {
    let dt = clip.bvh.frame_time;
    let n = world.len();
    (0..n)
        .map(|f| {
            let (a, b) = (f.saturating_sub(3), (f + 3).min(n - 1));
            let d = world[b][0] - world[a][0];
            d.with_y(0.0).length() / ((b - a) as f32 * dt)
        })
        .collect()
}

/// Facing of the hips (radians about +Y) per frame, unwrapped.
fn hips_heading(bvh: &Bvh) -> Vec<f32> {
    let n = bvh.joints.len();
    let (mut t, mut r) = (vec![Vec3::ZERO; n], vec![Quat::IDENTITY; n]);
    let mut out: Vec<f32> = Vec::new();
    for f in 0..bvh.frame_count() {
        bvh.local_pose(f, &mut t, &mut r);
        let z = r[0] * Vec3::Z;
        let mut h = z.x.atan2(z.z);
        if let Some(&prev) = out.last() {
            h += std::f32::consts::TAU * ((prev - h) / std::f32::consts::TAU).round();
        }
        out.push(h);
    }
    out
}

#[test]
fn deterministic() {
    assert!(generate() == generate());
}

#[test]
fn generation_is_fast() {
    let start = Instant::now();
    let clips = generate();
    let ms = start.elapsed().as_secs_f64() * 1e3;
    let frames: usize = clips.iter().map(|c| c.bvh.frame_count()).sum();
    println!(
        "generation: {ms:.1} ms for {} clips, {frames} frames",
        clips.len()
    );
    assert!(ms < 500.0, "{ms} ms");
}

#[test]
fn at_least_ten_minutes_of_30_fps_clips() {
    let mut total = 0.0;
    for c in clips() {
        let s = seconds(c);
        println!("{:<20} {:6.1} s", c.name, s);
        assert!((c.bvh.frame_time - 1.0 / 30.0).abs() < 1e-6);
        assert!((3.0..=60.01).contains(&s), "{}: {s} s", c.name);
        total += s;
    }
    println!("total: {total:.1} s ({:.1} min)", total / 60.0);
    assert!(total >= 600.0, "{total} s");
}

#[test]
fn skeleton_names_channels_and_sizes() {
    let names = [
        "Hips",
        "Spine",
        "Spine1",
        "Spine2",
        "Neck",
        "Head",
        "LeftShoulder",
        "LeftArm",
        "LeftForeArm",
        "LeftHand",
        "RightShoulder",
        "RightArm",
        "RightForeArm",
        "RightHand",
        "LeftUpLeg",
        "LeftLeg",
        "LeftFoot",
        "LeftToe",
        "RightUpLeg",
        "RightLeg",
        "RightFoot",
        "RightToe",
    ];
    for c in clips() {
        let b = &c.bvh;
        for n in names {
            joint(b, n);
        }
        assert_eq!(b.joints[0].name, "Hips");
        assert_eq!(b.joints[0].channels.len(), 6);
        assert!(b.joints[1..].iter().all(|j| j.channels.len() == 3));
        for n in ["Head", "LeftHand", "RightHand", "LeftToe", "RightToe"] {
            assert!(b.joints[joint(b, n)].end_site.is_some(), "{n} end site");
        }
        assert!(b.motion.iter().all(|v| v.is_finite()), "{}: NaN", c.name);
    }
    // Rest pose: Y up, facing +Z, left = +X, hips about a metre up.
    let b = &clips()[0].bvh;
    let mut rest = Bvh {
        motion: vec![0.0; b.channel_count()],
        ..b.clone()
    };
    rest.motion[..3].copy_from_slice(&b.joints[0].offset.to_array());
    let p = rest.world_positions(0);
    assert!((0.9..=1.0).contains(&p[0].y), "hips {}", p[0].y);
    assert!(p[joint(b, "Head")].y > 1.4);
    assert!(p[joint(b, "LeftUpLeg")].x > 0.0 && p[joint(b, "RightUpLeg")].x < 0.0);
    assert!(p[joint(b, "LeftToe")].z > p[joint(b, "LeftFoot")].z);
}

#[test]
fn clips_start_at_the_origin_facing_z() {
    for (c, w) in clips().iter().zip(all_world()) {
        let h = w[0][0].with_y(0.0).length();
        assert!(h < 0.1, "{}: hips start {h} m from the origin", c.name);
        let facing = hips_heading(&c.bvh)[0];
        assert!(facing.abs() < 0.2, "{}: starts facing {facing} rad", c.name);
    }
}

/// The encoding's Euler convention, checked against `Bvh::local_pose`.
#[test]
fn euler_channels_decode_to_the_same_rotation() {
    use Channel::*;
    for order in [
        [Zrotation, Yrotation, Xrotation],
        [Yrotation, Xrotation, Zrotation],
    ] {
        let bvh = |angles: [f32; 3]| Bvh {
            joints: vec![BvhJoint {
                name: "J".into(),
                parent: None,
                offset: Vec3::ZERO,
                channels: order.to_vec(),
                end_site: None,
            }],
            frame_time: 1.0,
            motion: angles.to_vec(),
        };
        for k in 0..200 {
            let s = k as f32;
            let q = Quat::from_euler(
                glam::EulerRot::XYZ,
                s.sin() * 3.0,
                (1.7 * s).cos() * 1.5,
                s * 0.3,
            )
            .normalize();
            let (mut t, mut r) = ([Vec3::ZERO], [Quat::IDENTITY]);
            bvh(quat_to_euler_degrees(q, order)).local_pose(0, &mut t, &mut r);
            let v = Vec3::new(0.3, -0.7, 0.5);
            assert!((r[0] * v - q * v).length() < 1e-5, "{order:?} {q}");
        }
    }
}

#[test]
fn speeds_cover_standing_to_running() {
    let (mut lo, mut hi) = (f32::MAX, 0.0f32);
    let mut bins = [0usize; 9];
    for (c, w) in clips().iter().zip(all_world()) {
        for s in hips_speed(c, w) {
            lo = lo.min(s);
            hi = hi.max(s);
            bins[((s / 0.5) as usize).min(8)] += 1;
        }
    }
    println!("hips speed: {lo:.3} to {hi:.2} m/s; frames per 0.5 m/s bin: {bins:?}");
    assert!(lo < 0.05 && (3.5..5.0).contains(&hi));
    assert!(bins[..8].iter().all(|&b| b > 300), "{bins:?}");
}

#[test]
fn turns_both_ways_at_walk_and_run() {
    // Turn rate over 0.5 s windows, by gait.
    let mut rates: [(f32, f32); 2] = [(0.0, 0.0); 2];
    for (c, w) in clips().iter().zip(all_world()) {
        let h = hips_heading(&c.bvh);
        let speed = hips_speed(c, w);
        for f in 0..h.len().saturating_sub(15) {
            let rate = (h[f + 15] - h[f]) / 0.5;
            let gait = if speed[f] > 2.5 {
                1
            } else if speed[f] > 0.5 {
                0
            } else {
                continue;
            };
            rates[gait] = (rates[gait].0.min(rate), rates[gait].1.max(rate));
        }
    }
    println!(
        "turn rate range (rad/s): walk {:.2}..{:.2}, run {:.2}..{:.2}",
        rates[0].0, rates[0].1, rates[1].0, rates[1].1
    );
    assert!(rates[0].0 < -1.5 && rates[0].1 > 1.5, "walk {:?}", rates[0]);
    assert!(rates[1].0 < -0.6 && rates[1].1 > 0.6, "run {:?}", rates[1]);
}

/// For each (speed, turn rate) a steering controller may ask for, some frame's next second
/// moves at about that speed and turn rate.
#[test]
fn future_trajectories_cover_speed_and_turn_rate() {
    let mut missing = Vec::new();
    let mut samples = Vec::new();
    for (c, w) in clips().iter().zip(all_world()) {
        let h = hips_heading(&c.bvh);
        for f in 0..w.len().saturating_sub(30) {
            let speed = (w[f + 30][0] - w[f][0]).with_y(0.0).length();
            samples.push((speed, h[f + 30] - h[f]));
        }
    }
    let mut cells = 0;
    for v10 in (0..=40).step_by(5) {
        let v = v10 as f32 / 10.0;
        // A controller's tightest turn at that speed: 1.2 rad/s standing, 3 m/s² sideways.
        let limit = (1.2 + v).min(2.5).min(2.8 / v.max(0.1));
        let n = (limit / 0.3).floor() as i32;
        for k in -n..=n {
            let turn = k as f32 * 0.3;
            cells += 1;
            if !samples
                .iter()
                .any(|&(s, t)| (s - v).abs() < 0.2 && (t - turn).abs() < 0.15)
            {
                missing.push((v, turn));
            }
        }
    }
    println!("speed x turn cells: {cells}, uncovered: {missing:?}");
    assert!(missing.is_empty());
}

#[test]
fn feet_barely_slide_and_stay_above_the_ground() {
    let ground = ground();
    println!("ground level: {ground:?}");
    let (mut weighted, mut secs) = (0.0f64, 0.0f64);
    let mut worst = (String::new(), 0.0f32);
    for (c, w) in clips().iter().zip(all_world()) {
        let feet = FEET.map(|n| joint(&c.bvh, n));
        let mut meter = SlidingMeter::new(ground);
        for p in w {
            meter.add([p[feet[0]], p[feet[1]]], c.bvh.frame_time);
            for (s, &j) in feet.iter().enumerate() {
                assert!(
                    p[j].y >= ground[s] - 0.01,
                    "{}: foot {} below ground",
                    c.name,
                    p[j].y
                );
            }
        }
        let cm = meter.cm_per_s();
        println!("{:<20} sliding {cm:.3} cm/s", c.name);
        weighted += cm as f64 * seconds(c) as f64;
        secs += seconds(c) as f64;
        if cm > worst.1 {
            worst = (c.name.clone(), cm);
        }
    }
    println!(
        "sliding: {:.3} cm/s overall, worst {} {:.3} cm/s",
        weighted / secs,
        worst.0,
        worst.1
    );
    assert!(worst.1 <= 2.0, "{worst:?}");
}

#[test]
fn leg_bones_keep_their_lengths() {
    for (c, w) in clips().iter().zip(all_world()) {
        let b = &c.bvh;
        for side in ["Left", "Right"] {
            let [hip, knee, ankle] =
                ["UpLeg", "Leg", "Foot"].map(|n| joint(b, &format!("{side}{n}")));
            let (thigh, shin) = (
                b.joints[knee].offset.length(),
                b.joints[ankle].offset.length(),
            );
            for p in w {
                assert!(
                    ((p[knee] - p[hip]).length() - thigh).abs() < 1e-3,
                    "{}",
                    c.name
                );
                assert!(
                    ((p[ankle] - p[knee]).length() - shin).abs() < 1e-3,
                    "{}",
                    c.name
                );
            }
        }
    }
}

fn segment_distance(p: Vec3, a: Vec3, b: Vec3) -> f32 {
    let ab = b - a;
    let t = ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
    (a + ab * t - p).length()
}

/// A foot (ankle, toe, midfoot) never comes within 4 cm of the other leg's shin or foot.
#[test]
fn legs_do_not_pass_through_each_other() {
    let mut least = f32::MAX;
    for (c, w) in clips().iter().zip(all_world()) {
        let b = &c.bvh;
        let leg = |side: &str| ["Leg", "Foot", "Toe"].map(|n| joint(b, &format!("{side}{n}")));
        let (l, r) = (leg("Left"), leg("Right"));
        for p in w {
            for (me, other) in [(l, r), (r, l)] {
                for q in [p[me[1]], p[me[2]], 0.5 * (p[me[1]] + p[me[2]])] {
                    let d = segment_distance(q, p[other[0]], p[other[1]]).min(segment_distance(
                        q,
                        p[other[1]],
                        p[other[2]],
                    ));
                    least = least.min(d);
                    assert!(d > 0.04, "{}: feet {d} m apart", c.name);
                }
            }
        }
    }
    println!("closest foot to the other leg: {:.1} cm", 100.0 * least);
}
