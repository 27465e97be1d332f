//! BVH layer: malformed and valid samples, round trips, Euler conventions, generated motion,
//! the Bandai Namco corpus, and robustness against damaged input.

use glam::{EulerRot, Quat, Vec3};
use mmrl::motion::bvh::{quat_to_euler_degrees, Bvh, BvhJoint, Channel};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use std::time::Instant;

const BANDAI: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../shared/mocap/bandai-namco-2"
);

fn data(relative: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/bvh")
        .join(relative)
}

fn load(relative: &str) -> Bvh {
    let path = data(relative);
    Bvh::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// Largest distance between the world positions of `a` and `b`, over all joints and frames.
fn max_world_distance(a: &Bvh, b: &Bvh) -> f32 {
    assert_eq!(a.joints.len(), b.joints.len());
    assert_eq!(a.frame_count(), b.frame_count());
    let mut max = 0.0f32;
    for frame in 0..a.frame_count() {
        for (p, q) in a
            .world_positions(frame)
            .iter()
            .zip(b.world_positions(frame))
        {
            max = max.max(p.distance(q));
        }
    }
    max
}

/// Parse -> write -> parse: the same file, exactly, and the same world positions.
fn assert_round_trip(bvh: &Bvh, name: &str) {
    let back = Bvh::parse(&bvh.to_bvh_string(), Path::new(name))
        .unwrap_or_else(|e| panic!("written {name} does not parse: {e}"));
    let distance = max_world_distance(bvh, &back);
    assert!(
        distance < 1e-3,
        "{name}: world positions moved by {distance}"
    );
    assert_eq!(&back, bvh, "{name}: round trip changed the file");
}

// --- Malformed files -------------------------------------------------------------------------

/// File in `malformed/`, the line its error must name, and a word of the message.
const MALFORMED: &[(&str, usize, &str)] = &[
    ("empty_file.bvh", 1, "empty file"),
    ("truncated_in_hierarchy.bvh", 8, "end of file"),
    ("truncated_after_frames_line.bvh", 13, "end of file"),
    ("missing_motion.bvh", 11, "MOTION"),
    ("frames_more_than_lines.bvh", 15, "ends after 1 of 2 frames"),
    ("frames_fewer_than_lines.bvh", 16, "more motion lines"),
    ("too_few_values.bvh", 16, "found 3"),
    ("too_many_values.bvh", 15, "found 5"),
    ("non_numeric_value.bvh", 16, "not a number"),
    ("nan_value.bvh", 16, "not finite"),
    ("inf_value.bvh", 15, "not finite"),
    ("overflow_value.bvh", 16, "not finite"),
    ("unclosed_brace.bvh", 11, "unbalanced"),
    ("extra_close_brace.bvh", 12, "unbalanced"),
    ("joint_outside_block.bvh", 12, "outside"),
    ("unknown_channel.bvh", 9, "unknown channel"),
    ("channel_count_mismatch.bvh", 9, "lists 1"),
    ("zero_frame_time.bvh", 14, "positive"),
    ("negative_frame_time.bvh", 14, "positive"),
    ("duplicate_joint_name.bvh", 6, "duplicate"),
    ("empty_hierarchy.bvh", 2, "empty hierarchy"),
    ("offset_too_few_numbers.bvh", 8, "OFFSET"),
    ("non_numeric_frame_count.bvh", 13, "whole number"),
];

#[test]
fn malformed_files_fail_on_the_right_line() {
    for &(name, line, word) in MALFORMED {
        let path = data(&format!("malformed/{name}"));
        let e = match Bvh::load(&path) {
            Ok(_) => panic!("{name} parsed"),
            Err(e) => e,
        };
        assert_eq!(e.file, path);
        assert_eq!(e.line, line, "{name}: {e}");
        assert!(e.message.contains(word), "{name}: '{word}' not in: {e}");
        let prefix = format!("{}:{line}: ", path.display());
        assert!(e.to_string().starts_with(&prefix), "{e}");
    }
}

#[test]
fn every_malformed_file_is_in_the_table() {
    let mut on_disk: Vec<String> = std::fs::read_dir(data("malformed"))
        .unwrap()
        .map(|entry| entry.unwrap().file_name().into_string().unwrap())
        .collect();
    let mut listed: Vec<String> = MALFORMED.iter().map(|m| m.0.to_string()).collect();
    on_disk.sort();
    listed.sort();
    assert_eq!(on_disk, listed);
}

#[test]
fn unreadable_files_are_errors_on_line_0() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("missing.bvh");
    let e = Bvh::load(&missing).unwrap_err();
    assert_eq!((e.line, e.file), (0, missing));

    let binary = dir.path().join("binary.bvh");
    std::fs::write(&binary, b"HIERARCHY\n\xff\xfe\n").unwrap();
    let e = Bvh::load(&binary).unwrap_err();
    assert_eq!(e.line, 0);
    assert!(e.message.contains("cannot read"), "{e}");
}

// --- Valid samples ---------------------------------------------------------------------------

struct Sample {
    file: &'static str,
    joints: usize,
    frames: usize,
    frame_time: f32,
    /// A joint, a frame, and its world position worked out by hand.
    joint: &'static str,
    frame: usize,
    position: [f32; 3],
}

// Hand computations, with Rx90 (x, y, z) = (x, -z, y), Ry90 = (z, y, -x), Rz90 = (-y, x, z):
const SAMPLES: &[Sample] = &[
    // Hips at (1,2,3) turned Rz90; Spine Rx90. Head = (1,2,3) + Rz90 (0,10,0)
    // + Rz90 Rx90 (0,5,0) = (1,2,3) + (-10,0,0) + Rz90 (0,0,5) = (-9,2,8).
    Sample {
        file: "three_channel_joints.bvh",
        joints: 4,
        frames: 2,
        frame_time: 0.0333333,
        joint: "Head",
        frame: 1,
        position: [-9.0, 2.0, 8.0],
    },
    // Hips' position channels (5,80,20) replace its offset; Hips Rx90. Spine = (5,80,20)
    // + Rx90 (0,10,0) = (5,80,30).
    Sample {
        file: "crlf_tabs.bvh",
        joints: 3,
        frames: 2,
        frame_time: 0.0333333,
        joint: "Spine",
        frame: 1,
        position: [5.0, 80.0, 30.0],
    },
    // Hips Z,X,Y = 90,90,90: R = Rz90 Rx90 Ry90; Chest Rz90. Chest = (1,2,3) + R (0,0,10)
    // = (1,2,3) + Rz90 Rx90 (10,0,0) = (1,12,3). Head = Chest + R Rz90 (0,4,0)
    // = Chest + R (-4,0,0) = Chest + Rz90 Rx90 (0,0,4) = Chest + Rz90 (0,-4,0) = (5,12,3).
    Sample {
        file: "zxy_order.bvh",
        joints: 3,
        frames: 2,
        frame_time: 0.0333333,
        joint: "Head",
        frame: 1,
        position: [5.0, 12.0, 3.0],
    },
    // Hips X,Y,Z = 90,90,90: R = Rx90 Ry90 Rz90. Chest = (1,2,3) + R (0,10,0)
    // = (1,2,3) + Rx90 Ry90 (-10,0,0) = (1,2,3) + Rx90 (0,0,10) = (1,-8,3).
    Sample {
        file: "xyz_order.bvh",
        joints: 2,
        frames: 2,
        frame_time: 0.0333333,
        joint: "Chest",
        frame: 1,
        position: [1.0, -8.0, 3.0],
    },
    // Frame 2: Hips at (0,100,2) turned Ry90. LeftLeg = Hips + Ry90 (10,-50,0) = (0,50,-8).
    Sample {
        file: "end_sites_120hz.bvh",
        joints: 4,
        frames: 3,
        frame_time: 0.008333,
        joint: "LeftLeg",
        frame: 2,
        position: [0.0, 50.0, -8.0],
    },
    // Frame 1: Hinge at (0,2,0) turned Ry90; Gimbal = Hinge + Ry90 (2,0,0) = (0,2,-2), turned
    // Rz90; Slider's position channels (1,0,0) replace its offset (5,0,0):
    // Slider = Gimbal + Ry90 Rz90 (1,0,0) = Gimbal + Ry90 (0,1,0) = (0,3,-2).
    Sample {
        file: "mixed_channel_counts.bvh",
        joints: 5,
        frames: 2,
        frame_time: 0.05,
        joint: "Slider",
        frame: 1,
        position: [0.0, 3.0, -2.0],
    },
];

#[test]
fn valid_samples_parse_with_hand_computed_positions() {
    for s in SAMPLES {
        let bvh = load(&format!("valid/{}", s.file));
        assert_eq!(bvh.joints.len(), s.joints, "{}", s.file);
        assert_eq!(bvh.frame_count(), s.frames, "{}", s.file);
        assert_eq!(
            bvh.motion.len(),
            s.frames * bvh.channel_count(),
            "{}",
            s.file
        );
        assert_eq!(bvh.frame_time, s.frame_time, "{}", s.file);
        for (i, joint) in bvh.joints.iter().enumerate() {
            assert!(
                joint.parent.is_none_or(|p| p < i),
                "{}: not parents-first",
                s.file
            );
        }
        let j = bvh.joints.iter().position(|j| j.name == s.joint).unwrap();
        let got = bvh.world_positions(s.frame)[j];
        let want = Vec3::from_array(s.position);
        assert!(
            got.distance(want) < 1e-4,
            "{}: {} at {got}, want {want}",
            s.file,
            s.joint
        );
    }
}

#[test]
fn valid_samples_keep_channels_and_end_sites() {
    use Channel::*;
    let bvh = load("valid/xyz_order.bvh");
    let order = [
        Xposition, Yposition, Zposition, Xrotation, Yrotation, Zrotation,
    ];
    assert_eq!(bvh.joints[0].channels, order);
    assert_eq!(bvh.joints[1].channels, order[3..]);
    assert_eq!(bvh.joints[1].end_site, Some(Vec3::new(0.0, 3.0, 0.0)));
    assert_eq!(bvh.joints[0].end_site, None);

    let bvh = load("valid/end_sites_120hz.bvh");
    let names: Vec<_> = bvh.joints.iter().map(|j| j.name.as_str()).collect();
    assert_eq!(names, ["Hips", "LeftLeg", "RightLeg", "Spine"]);
    let parents: Vec<_> = bvh.joints.iter().map(|j| j.parent).collect();
    assert_eq!(parents, [None, Some(0), Some(0), Some(0)]);
    assert_eq!(bvh.joints[3].end_site, Some(Vec3::new(0.0, 30.0, 0.0)));

    let bvh = load("valid/mixed_channel_counts.bvh");
    let counts: Vec<_> = bvh.joints.iter().map(|j| j.channels.len()).collect();
    assert_eq!(counts, [6, 0, 1, 2, 3]);
}

#[test]
fn crlf_sample_really_has_crlf_and_tabs() {
    // Guards against a checkout converting the sample's line endings.
    let text = std::fs::read_to_string(data("valid/crlf_tabs.bvh")).unwrap();
    assert!(text.contains("\r\n") && text.contains('\t'));
    assert_eq!(text.matches('\n').count(), text.matches("\r\n").count());
}

#[test]
fn valid_samples_round_trip() {
    for s in SAMPLES {
        assert_round_trip(&load(&format!("valid/{}", s.file)), s.file);
    }
}

#[test]
fn written_text_is_standard_bvh() {
    let text = load("valid/end_sites_120hz.bvh").to_bvh_string();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[..3], ["HIERARCHY", "ROOT Hips", "{"]);
    assert_eq!(lines[3], "\tOFFSET 0 0 0");
    assert!(lines.contains(&"\t\tEnd Site"));
    assert!(lines.contains(&"\t\t\tOFFSET 0 -40 0"));
    let motion = lines.iter().position(|&l| l == "MOTION").unwrap();
    assert_eq!(lines[motion + 1], "Frames: 3");
    assert_eq!(lines[motion + 2], "Frame Time: 0.008333");
    assert_eq!(lines[motion + 4], "0 100 1 45 0 0 10 0 0 -10 0 0 0 5 0");
    assert_eq!(lines.len(), motion + 6);
}

#[test]
fn save_replaces_the_file_and_leaves_no_temporary() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.bvh");
    std::fs::write(&path, "old").unwrap();
    let bvh = load("valid/zxy_order.bvh");
    bvh.save(&path).unwrap();
    assert_eq!(std::fs::read_to_string(&path).unwrap(), bvh.to_bvh_string());
    assert_eq!(Bvh::load(&path).unwrap(), bvh);
    let entries: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_eq!(entries.len(), 1, "temporary file left behind");

    let e = bvh
        .save(&dir.path().join("no/such/dir/out.bvh"))
        .unwrap_err();
    assert_eq!(e.line, 0);
    assert!(e.message.contains("cannot write"), "{e}");
}

#[test]
fn deep_hierarchy_does_not_overflow_the_stack() {
    let depth = 20_000;
    let mut text = String::from("HIERARCHY\n");
    for j in 0..depth {
        let keyword = if j == 0 { "ROOT" } else { "JOINT" };
        text += &format!("{keyword} j{j}\n{{\nOFFSET 0 1 0\nCHANNELS 1 Zrotation\n");
    }
    text += &"}\n".repeat(depth);
    text += &format!(
        "MOTION\nFrames: 1\nFrame Time: 0.1\n{}\n",
        "0 ".repeat(depth)
    );
    let bvh = Bvh::parse(&text, Path::new("deep.bvh")).unwrap();
    assert_eq!(bvh.joints.len(), depth);
    // Every offset, the root's too, is one unit up.
    assert_eq!(bvh.world_positions(0)[depth - 1].y, depth as f32);
    assert_round_trip(&bvh, "deep.bvh");
}

// --- Rotation conventions --------------------------------------------------------------------

const ORDERS: [[Channel; 3]; 6] = {
    use Channel::*;
    [
        [Xrotation, Yrotation, Zrotation],
        [Xrotation, Zrotation, Yrotation],
        [Yrotation, Xrotation, Zrotation],
        [Yrotation, Zrotation, Xrotation],
        [Zrotation, Xrotation, Yrotation],
        [Zrotation, Yrotation, Xrotation],
    ]
};

fn axis(c: Channel) -> Vec3 {
    match c {
        Channel::Xrotation => Vec3::X,
        Channel::Yrotation => Vec3::Y,
        Channel::Zrotation => Vec3::Z,
        _ => unreachable!("not a rotation channel"),
    }
}

/// A one-joint file with the rotation channels `order` holding `degrees`.
fn single_joint(order: [Channel; 3], degrees: [f32; 3]) -> Bvh {
    Bvh {
        joints: vec![BvhJoint {
            name: "J".into(),
            parent: None,
            offset: Vec3::ZERO,
            channels: order.to_vec(),
            end_site: None,
        }],
        frame_time: 1.0,
        motion: degrees.to_vec(),
    }
}

fn local_rotation(bvh: &Bvh) -> Quat {
    let mut t = [Vec3::ZERO];
    let mut r = [Quat::IDENTITY];
    bvh.local_pose(0, &mut t, &mut r);
    r[0]
}

fn random_unit_quat(rng: &mut impl Rng) -> Quat {
    loop {
        let v = glam::Vec4::from_array(std::array::from_fn(|_| rng.random_range(-1.0..1.0)));
        let len = v.length();
        if (0.1..=1.0).contains(&len) {
            return Quat::from_vec4(v / len);
        }
    }
}

/// Largest distance between `a * v` and `b * v` over the unit axes: 1e-5 here means 1e-3 cm
/// at a 100 cm bone.
fn rotation_error(a: Quat, b: Quat) -> f32 {
    [Vec3::X, Vec3::Y, Vec3::Z]
        .iter()
        .map(|&v| (a * v).distance(b * v))
        .fold(0.0, f32::max)
}

#[test]
fn rotation_channels_compose_left_to_right() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for order in ORDERS {
        for _ in 0..200 {
            let degrees: [f32; 3] = std::array::from_fn(|_| rng.random_range(-180.0..180.0));
            let [q1, q2, q3] = std::array::from_fn(|i| {
                Quat::from_axis_angle(axis(order[i]), degrees[i].to_radians())
            });
            let got = local_rotation(&single_joint(order, degrees));
            let err = rotation_error(got, q1 * q2 * q3);
            assert!(err < 1e-5, "{order:?} {degrees:?}: off by {err}");
        }
    }
    // The classic case: "Zrotation Xrotation Yrotation" is Rz * Rx * Ry, glam's intrinsic ZXY.
    let (z, x, y) = (30f32, 40f32, 50f32);
    let got = local_rotation(&single_joint(ORDERS[4], [z, x, y]));
    let glam = Quat::from_euler(
        EulerRot::ZXY,
        z.to_radians(),
        x.to_radians(),
        y.to_radians(),
    );
    assert!(rotation_error(got, glam) < 1e-6);
}

#[test]
fn euler_conversion_inverts_channels_for_all_orders() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let mut worst = 0.0f32;
    for order in ORDERS {
        let mut cases: Vec<Quat> = (0..2000).map(|_| random_unit_quat(&mut rng)).collect();
        // Gimbal lock: the middle angle at +-90 degrees.
        use Channel::{Xrotation as X, Yrotation as Y};
        let rot = match order {
            [X, Y, _] => EulerRot::XYZ,
            [X, _, _] => EulerRot::XZY,
            [Y, X, _] => EulerRot::YXZ,
            [Y, _, _] => EulerRot::YZX,
            [_, X, _] => EulerRot::ZXY,
            _ => EulerRot::ZYX,
        };
        for middle in [-90f32, 90.0, 89.99, -89.99] {
            let (a, c) = (rng.random_range(-3.0..3.0), rng.random_range(-3.0..3.0));
            cases.push(Quat::from_euler(rot, a, middle.to_radians(), c));
        }
        for q in cases {
            let degrees = quat_to_euler_degrees(q, order);
            let err = rotation_error(local_rotation(&single_joint(order, degrees)), q);
            worst = worst.max(err);
            assert!(err < 2e-6, "{order:?} {q}: off by {err}");
        }
    }
    println!("worst Euler round-trip error on unit vectors: {worst:e}");
}

// --- Generated motion ------------------------------------------------------------------------

/// World positions by forward kinematics from the given local rotations: the root at
/// `root`, every other joint at its template offset.
fn forward_kinematics(template: &[BvhJoint], root: Vec3, rotations: &[Quat]) -> Vec<Vec3> {
    let mut world_r = vec![Quat::IDENTITY; template.len()];
    let mut world_t = vec![Vec3::ZERO; template.len()];
    for (j, joint) in template.iter().enumerate() {
        let q = rotations[j].normalize();
        match joint.parent {
            None => (world_r[j], world_t[j]) = (q, root),
            Some(p) => {
                world_r[j] = world_r[p] * q;
                world_t[j] = world_t[p] + world_r[p] * joint.offset;
            }
        }
    }
    world_t
}

fn check_generated(template: &[BvhJoint], name: &str, rng: &mut impl Rng) {
    let frames = 50;
    let n = template.len();
    let roots: Vec<Vec3> = (0..frames)
        .map(|_| Vec3::from_array(std::array::from_fn(|_| rng.random_range(-300.0..300.0))))
        .collect();
    let rotations: Vec<Quat> = (0..frames * n).map(|_| random_unit_quat(rng)).collect();
    let bvh = Bvh::from_local_poses(template, 1.0 / 30.0, &roots, &rotations);

    use Channel::*;
    assert_eq!(
        bvh.joints[0].channels,
        [Xposition, Yposition, Zposition, Zrotation, Yrotation, Xrotation]
    );
    for (out, t) in bvh.joints.iter().zip(template).skip(1) {
        assert_eq!(out.channels, [Zrotation, Yrotation, Xrotation]);
        assert_eq!(
            (out.offset, out.parent, &out.name),
            (t.offset, t.parent, &t.name)
        );
        assert_eq!(out.end_site, t.end_site);
    }
    assert_eq!(bvh.frame_count(), frames);
    assert_eq!(bvh.frame_time, 1.0 / 30.0);

    let written = Bvh::parse(&bvh.to_bvh_string(), Path::new(name)).unwrap();
    for f in 0..frames {
        let want = forward_kinematics(template, roots[f], &rotations[f * n..(f + 1) * n]);
        for (k, b) in [&bvh, &written].into_iter().enumerate() {
            for (j, (got, want)) in b.world_positions(f).iter().zip(&want).enumerate() {
                let d = got.distance(*want);
                assert!(
                    d < 1e-3,
                    "{name} ({k}) frame {f} joint {j}: {got} vs {want} ({d})"
                );
            }
        }
    }
}

#[test]
fn generated_motion_matches_forward_kinematics() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for s in SAMPLES {
        check_generated(&load(&format!("valid/{}", s.file)).joints, s.file, &mut rng);
    }
    if let Some(files) = bandai_files() {
        check_generated(&Bvh::load(&files[0]).unwrap().joints, "bandai", &mut rng);
    }
}

#[test]
fn generated_motion_keeps_template_offset_of_joints_with_position_channels() {
    // In crlf_tabs.bvh the non-root Hips has position channels and offset (1, 90, -400).
    let template = load("valid/crlf_tabs.bvh").joints;
    let root = Vec3::new(10.0, 0.0, 0.0);
    let bvh = Bvh::from_local_poses(&template, 0.1, &[root], &[Quat::IDENTITY; 3]);
    assert_eq!(bvh.joints[1].offset, Vec3::new(1.0, 90.0, -400.0));
    assert_eq!(bvh.world_positions(0)[1], Vec3::new(11.0, 90.0, -400.0));
}

#[test]
fn generated_motion_with_no_frames_or_joints() {
    let template = load("valid/xyz_order.bvh").joints;
    let bvh = Bvh::from_local_poses(&template, 0.1, &[], &[]);
    assert_eq!((bvh.frame_count(), bvh.motion.len()), (0, 0));
    assert_round_trip(&bvh, "no-frames.bvh");
    let empty = Bvh::from_local_poses(&[], 0.1, &[Vec3::ZERO], &[]);
    assert!(empty.joints.is_empty() && empty.motion.is_empty());
}

#[test]
#[should_panic(expected = "frames x joints")]
fn generated_motion_rejects_mismatched_lengths() {
    let template = load("valid/xyz_order.bvh").joints;
    Bvh::from_local_poses(&template, 0.1, &[Vec3::ZERO], &[Quat::IDENTITY]);
}

// --- Real data -------------------------------------------------------------------------------

/// The Bandai Namco .bvh files, sorted, or `None` (with a note) where the dataset is absent.
fn bandai_files() -> Option<Vec<PathBuf>> {
    let dir = Path::new(BANDAI);
    if !dir.is_dir() {
        println!("skipping: {} not found", dir.display());
        return None;
    }
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "bvh"))
        .collect();
    files.sort();
    Some(files)
}

#[test]
fn bandai_corpus_parses() {
    let Some(files) = bandai_files() else { return };
    let texts: Vec<String> = files
        .iter()
        .map(|f| std::fs::read_to_string(f).unwrap())
        .collect();
    let bytes: usize = texts.iter().map(String::len).sum();

    let start = Instant::now();
    let parsed: Vec<Bvh> = files
        .iter()
        .zip(&texts)
        .map(|(f, text)| Bvh::parse(text, f).unwrap_or_else(|e| panic!("{e}")))
        .collect();
    let seconds = start.elapsed().as_secs_f64();

    let frames: usize = parsed.iter().map(Bvh::frame_count).sum();
    println!(
        "parsed {} Bandai files ({:.1} MB, {frames} frames) in {:.1} ms ({:.0} MB/s)",
        parsed.len(),
        bytes as f64 / 1e6,
        seconds * 1e3,
        bytes as f64 / 1e6 / seconds
    );
    assert_eq!(parsed.len(), 318);
    assert_eq!(frames, 42_591);
    for (f, bvh) in files.iter().zip(&parsed) {
        // The README's 21 joints are those under the static `joint_Root`.
        assert_eq!(bvh.joints.len(), 22, "{}", f.display());
        assert_eq!(bvh.joints[0].name, "joint_Root");
        assert_eq!(bvh.channel_count(), 132, "{}", f.display());
        assert!(
            (bvh.frame_time - 1.0 / 30.0).abs() < 1e-6,
            "{}",
            f.display()
        );
    }
    let feet = ["Foot_L", "Foot_R", "Toes_L", "Toes_R"];
    assert!(feet
        .iter()
        .all(|name| parsed[0].joints.iter().any(|j| j.name == *name)));
}

#[test]
fn bandai_files_round_trip() {
    let Some(files) = bandai_files() else { return };
    let run = files
        .iter()
        .position(|f| f.to_string_lossy().contains("run"));
    for i in [0, files.len() / 2, files.len() - 1].into_iter().chain(run) {
        let bvh = Bvh::load(&files[i]).unwrap();
        assert_round_trip(&bvh, &files[i].display().to_string());
    }
}

// --- Robustness ------------------------------------------------------------------------------

/// Parses `text`, which must not panic; whatever parses must be consistent and round trip.
fn parse_without_panic(text: &str) {
    let path = Path::new("damaged.bvh");
    let Ok(result) = std::panic::catch_unwind(|| Bvh::parse(text, path)) else {
        panic!("parse panicked on {text:?}");
    };
    if let Ok(bvh) = result {
        for (i, joint) in bvh.joints.iter().enumerate() {
            assert!(joint.parent.is_none_or(|p| p < i), "{text:?}");
        }
        assert_eq!(bvh.motion.len(), bvh.frame_count() * bvh.channel_count());
        for frame in 0..bvh.frame_count() {
            assert!(bvh.world_positions(frame).iter().all(|p| p.is_finite()));
        }
        let back = Bvh::parse(&bvh.to_bvh_string(), path)
            .unwrap_or_else(|e| panic!("{e} after writing what parsed from {text:?}"));
        assert_eq!(back, bvh);
    }
}

#[test]
fn damaged_input_never_panics() {
    const REPLACEMENTS: &[u8] = b" \t\r\n{}0-.e+xJ#";
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut cases = 0;
    for file in [
        "valid/end_sites_120hz.bvh",
        "valid/crlf_tabs.bvh",
        "valid/mixed_channel_counts.bvh",
    ] {
        let text = std::fs::read_to_string(data(file)).unwrap();
        // Every truncation point (the samples are ASCII, so every byte is a char boundary).
        for cut in 0..=text.len() {
            parse_without_panic(&text[..cut]);
            cases += 1;
        }
        // Every byte replaced by each of a few structurally meaningful bytes, or deleted.
        let bytes = text.as_bytes();
        for pos in 0..bytes.len() {
            for &b in REPLACEMENTS {
                let mut damaged = bytes.to_vec();
                damaged[pos] = b;
                parse_without_panic(std::str::from_utf8(&damaged).unwrap());
            }
            let mut deleted = bytes.to_vec();
            deleted.remove(pos);
            parse_without_panic(std::str::from_utf8(&deleted).unwrap());
            cases += REPLACEMENTS.len() + 1;
        }
        // Random bursts of damage, including non-ASCII characters.
        for _ in 0..2000 {
            let mut damaged: Vec<char> = text.chars().collect();
            for _ in 0..rng.random_range(1..4) {
                let pos = rng.random_range(0..damaged.len());
                damaged[pos] = ['é', '\u{0}', '∞', '9', 'N', ' '][rng.random_range(0..6)];
            }
            parse_without_panic(&damaged.into_iter().collect::<String>());
            cases += 1;
        }
    }
    println!("{cases} damaged inputs, no panic");
}
