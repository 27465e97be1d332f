//! BVH motion files: parse, write, and evaluate joint transforms.
//!
//! ```no_run
//! use mmrl::motion::bvh::Bvh;
//! let bvh = Bvh::load("walk.bvh".as_ref()).unwrap();
//! let world = bvh.world_positions(0);
//! println!("{} joints, hips at {:?}", bvh.joints.len(), world[0]);
//! bvh.save("walk-copy.bvh".as_ref()).unwrap();
//! ```
//!
//! Conventions: rotation channels are in degrees and apply left to right, so
//! `CHANNELS 3 Zrotation Xrotation Yrotation` means `R = Rz * Rx * Ry` (intrinsic rotations,
//! glam's `EulerRot::ZXY`). Position channels replace the matching component of the offset.
//! Keywords and channel names are matched case-insensitively.

mod parse;
mod types;

pub use types::{Bvh, BvhError, BvhJoint, Channel};

use glam::{DQuat, EulerRot, Quat, Vec3};
use std::fmt::Write as _;
use std::path::Path;

impl Bvh {
    /// Number of channels per frame.
    pub fn channel_count(&self) -> usize {
        self.joints.iter().map(|j| j.channels.len()).sum()
    }

    /// Number of frames.
    pub fn frame_count(&self) -> usize {
        self.motion
            .len()
            .checked_div(self.channel_count())
            .unwrap_or(0)
    }

    /// Local translation and rotation of every joint at `frame`. A joint's translation is its
    /// offset, with each component that has a position channel replaced by that channel.
    ///
    /// # Panics
    /// If `frame >= frame_count()` or a slice is shorter than `joints`.
    pub fn local_pose(&self, frame: usize, translations: &mut [Vec3], rotations: &mut [Quat]) {
        let values = &self.motion[frame * self.channel_count()..];
        let mut k = 0;
        for (j, joint) in self.joints.iter().enumerate() {
            let mut t = joint.offset;
            let mut q = Quat::IDENTITY;
            for &c in &joint.channels {
                let v = values[k];
                k += 1;
                match c {
                    Channel::Xposition => t.x = v,
                    Channel::Yposition => t.y = v,
                    Channel::Zposition => t.z = v,
                    // Channels apply left to right: R = R1 * R2 * R3.
                    Channel::Xrotation => q *= Quat::from_rotation_x(v.to_radians()),
                    Channel::Yrotation => q *= Quat::from_rotation_y(v.to_radians()),
                    Channel::Zrotation => q *= Quat::from_rotation_z(v.to_radians()),
                }
            }
            translations[j] = t;
            rotations[j] = q;
        }
    }

    /// World position of every joint at `frame` (file units).
    ///
    /// # Panics
    /// If `frame >= frame_count()`.
    pub fn world_positions(&self, frame: usize) -> Vec<Vec3> {
        let n = self.joints.len();
        let mut t = vec![Vec3::ZERO; n];
        let mut r = vec![Quat::IDENTITY; n];
        self.local_pose(frame, &mut t, &mut r);
        let mut world_r = vec![Quat::IDENTITY; n];
        let mut world_t = vec![Vec3::ZERO; n];
        for j in 0..n {
            match self.joints[j].parent {
                None => {
                    world_r[j] = r[j];
                    world_t[j] = t[j];
                }
                Some(p) => {
                    world_r[j] = world_r[p] * r[j];
                    world_t[j] = world_t[p] + world_r[p] * t[j];
                }
            }
        }
        world_t
    }
}

/// Euler angles (degrees) of `q` for the rotation channels `order` (applied left to right),
/// as written to a BVH file.
///
/// ```
/// use glam::{EulerRot, Quat};
/// use mmrl::motion::bvh::{quat_to_euler_degrees, Channel::*};
/// let q = Quat::from_euler(EulerRot::ZXY, 0.1, 0.2, 0.3);
/// let [z, x, y] = quat_to_euler_degrees(q, [Zrotation, Xrotation, Yrotation]);
/// assert!((z - 0.1f32.to_degrees()).abs() < 1e-3 && (y - 0.3f32.to_degrees()).abs() < 1e-3);
/// # assert!((x - 0.2f32.to_degrees()).abs() < 1e-3);
/// ```
///
/// # Panics
/// If `order` is not a permutation of the three rotation channels.
pub fn quat_to_euler_degrees(q: Quat, order: [Channel; 3]) -> [f32; 3] {
    use Channel::*;
    // glam's three-letter orders are intrinsic: EulerRot::ZXY is Rz * Rx * Ry, the BVH order.
    let rot = match order {
        [Xrotation, Yrotation, Zrotation] => EulerRot::XYZ,
        [Xrotation, Zrotation, Yrotation] => EulerRot::XZY,
        [Yrotation, Xrotation, Zrotation] => EulerRot::YXZ,
        [Yrotation, Zrotation, Xrotation] => EulerRot::YZX,
        [Zrotation, Xrotation, Yrotation] => EulerRot::ZXY,
        [Zrotation, Yrotation, Xrotation] => EulerRot::ZYX,
        _ => panic!("not a rotation order: {order:?}"),
    };
    // Near gimbal lock glam's first and third angles are each ill-conditioned and need not
    // agree (0.6 rad off at the lock), so the third is recovered from what the first two leave
    // over: that rest is a rotation about the third axis up to ~1e-7 whatever the first angle.
    let q = q.as_dquat();
    let (a, b, _) = q.to_euler(rot);
    let mut rest = DQuat::from_euler(rot, a, b, 0.0).inverse() * q;
    if rest.w < 0.0 {
        rest = -rest; // the same rotation, with c in [-180, 180]
    }
    let sin = match order[2] {
        Xrotation => rest.x,
        Yrotation => rest.y,
        _ => rest.z,
    };
    let c = 2.0 * sin.atan2(rest.w);
    [a, b, c].map(|angle| angle.to_degrees() as f32)
}

impl Bvh {
    /// Parses BVH text; `file` only names the source in errors.
    ///
    /// Accepts any hierarchy (one or more `ROOT`s, `JOINT`s with 0 to 6 channels in any order,
    /// `End Site`s) and any whitespace (tabs, CRLF, blank lines). Anything malformed is an
    /// error naming its 1-based line; no input makes it panic.
    ///
    /// ```
    /// use mmrl::motion::bvh::Bvh;
    /// let text = "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 3 Xposition Yposition Zposition\n}\n\
    ///             MOTION\nFrames: 1\nFrame Time: 0.0333333\n1 2 3\n";
    /// let bvh = Bvh::parse(text, "inline.bvh".as_ref()).unwrap();
    /// assert_eq!((bvh.joints.len(), bvh.frame_count()), (1, 1));
    ///
    /// let err = Bvh::parse(&text.replace("1 2 3", "1 2"), "inline.bvh".as_ref()).unwrap_err();
    /// assert_eq!(err.to_string(), "inline.bvh:10: expected 3 values, found 2");
    /// ```
    pub fn parse(text: &str, file: &Path) -> Result<Bvh, BvhError> {
        parse::parse(text, file)
    }

    /// Reads and parses a BVH file.
    pub fn load(path: &Path) -> Result<Bvh, BvhError> {
        let text = std::fs::read_to_string(path).map_err(|e| BvhError {
            file: path.to_path_buf(),
            line: 0,
            message: format!("cannot read: {e}"),
        })?;
        Self::parse(&text, path)
    }

    /// BVH text of this motion: tab-indented hierarchy, then one line of values per frame.
    ///
    /// Numbers are printed in the shortest form that reads back to the same `f32`, so
    /// `Bvh::parse(&bvh.to_bvh_string(), ..)` gives back `bvh` exactly when its joints are in
    /// depth-first order (as `parse` stores them). Other parents-first orders are written
    /// depth-first, with their channel values moved along; joints whose parent does not come
    /// before them are left out.
    pub fn to_bvh_string(&self) -> String {
        let n = self.joints.len();
        let mut children = vec![Vec::new(); n];
        let mut roots = Vec::new();
        // Column of each joint's first channel in a frame.
        let mut first_channel = Vec::with_capacity(n);
        let mut column = 0;
        for (j, joint) in self.joints.iter().enumerate() {
            match joint.parent {
                None => roots.push(j),
                Some(p) if p < j => children[p].push(j),
                Some(_) => {}
            }
            first_channel.push(column);
            column += joint.channels.len();
        }

        enum Step {
            Open { joint: usize, depth: usize },
            Close { joint: usize, depth: usize },
        }
        let mut out = String::with_capacity(n * 120 + self.motion.len() * 11 + 64);
        out.push_str("HIERARCHY\n");
        // Depth-first with an explicit stack: a deep hierarchy must not overflow the call stack.
        let mut steps: Vec<Step> = roots
            .iter()
            .rev()
            .map(|&joint| Step::Open { joint, depth: 0 })
            .collect();
        let mut written = Vec::with_capacity(n);
        while let Some(step) = steps.pop() {
            match step {
                Step::Open { joint, depth } => {
                    let j = &self.joints[joint];
                    let keyword = if depth == 0 { "ROOT" } else { "JOINT" };
                    push_indent(&mut out, depth);
                    let _ = writeln!(out, "{keyword} {}", j.name);
                    push_indent(&mut out, depth);
                    out.push_str("{\n");
                    push_offset(&mut out, depth + 1, j.offset);
                    push_indent(&mut out, depth + 1);
                    let _ = write!(out, "CHANNELS {}", j.channels.len());
                    for c in &j.channels {
                        out.push(' ');
                        out.push_str(c.name());
                    }
                    out.push('\n');
                    written.push(joint);
                    steps.push(Step::Close { joint, depth });
                    for &child in children[joint].iter().rev() {
                        steps.push(Step::Open {
                            joint: child,
                            depth: depth + 1,
                        });
                    }
                }
                Step::Close { joint, depth } => {
                    if let Some(end) = self.joints[joint].end_site {
                        push_indent(&mut out, depth + 1);
                        out.push_str("End Site\n");
                        push_indent(&mut out, depth + 1);
                        out.push_str("{\n");
                        push_offset(&mut out, depth + 2, end);
                        push_indent(&mut out, depth + 1);
                        out.push_str("}\n");
                    }
                    push_indent(&mut out, depth);
                    out.push_str("}\n");
                }
            }
        }

        let frames = self.frame_count();
        let _ = write!(
            out,
            "MOTION\nFrames: {frames}\nFrame Time: {}\n",
            self.frame_time
        );
        let width = self.channel_count();
        for frame in self.motion.chunks_exact(width.max(1)).take(frames) {
            let mut separator = "";
            for &joint in &written {
                let start = first_channel[joint];
                for v in &frame[start..start + self.joints[joint].channels.len()] {
                    let _ = write!(out, "{separator}{v}");
                    separator = " ";
                }
            }
            out.push('\n');
        }
        out
    }

    /// Writes [`to_bvh_string`](Self::to_bvh_string) to `path`, atomically: the text goes to a
    /// temporary file in the same folder, which then replaces `path`, so an interrupted save
    /// leaves either the old file or the new one, never a partial file.
    pub fn save(&self, path: &Path) -> Result<(), BvhError> {
        crate::atomic_file::write(path, self.to_bvh_string().as_bytes()).map_err(|e| BvhError {
            file: path.to_path_buf(),
            line: 0,
            message: format!("cannot write: {e}"),
        })
    }

    /// Motion generated from local joint rotations, on the skeleton of `template`.
    ///
    /// `root_positions` has one entry per frame; `rotations` is frame-major, `frames x joints`
    /// local rotations (unit quaternions; they are renormalised to absorb drift). Joint 0 gets
    /// the channels `Xposition Yposition Zposition Zrotation Yrotation Xrotation`, every other
    /// joint `Zrotation Yrotation Xrotation`, so non-root joints are placed by their template
    /// offsets, also when the template gave them position channels.
    ///
    /// ```
    /// use glam::{Quat, Vec3};
    /// use mmrl::motion::bvh::{Bvh, BvhJoint};
    /// let joint = |name: &str, parent, offset| BvhJoint {
    ///     name: name.into(), parent, offset, channels: vec![], end_site: None,
    /// };
    /// let skeleton = [joint("Hips", None, Vec3::ZERO), joint("Spine", Some(0), Vec3::Y)];
    /// let turn = Quat::from_rotation_z(std::f32::consts::FRAC_PI_2);
    /// let bvh = Bvh::from_local_poses(&skeleton, 1.0 / 30.0, &[Vec3::X], &[turn, Quat::IDENTITY]);
    /// assert!(bvh.world_positions(0)[1].distance(Vec3::ZERO) < 1e-6); // X + Rz(90) * Y
    /// ```
    ///
    /// # Panics
    /// If `rotations.len() != root_positions.len() * template.len()`.
    pub fn from_local_poses(
        template: &[BvhJoint],
        frame_time: f32,
        root_positions: &[Vec3],
        rotations: &[Quat],
    ) -> Bvh {
        use Channel::*;
        const ROTATION: [Channel; 3] = [Zrotation, Yrotation, Xrotation];
        let n = template.len();
        assert_eq!(
            rotations.len(),
            root_positions.len() * n,
            "rotations must be frames x joints"
        );
        let joints = template
            .iter()
            .enumerate()
            .map(|(j, t)| BvhJoint {
                channels: if j == 0 {
                    [Xposition, Yposition, Zposition]
                        .into_iter()
                        .chain(ROTATION)
                        .collect()
                } else {
                    ROTATION.to_vec()
                },
                ..t.clone()
            })
            .collect();
        let mut motion = Vec::with_capacity(root_positions.len() * (3 * n + 3));
        if n > 0 {
            for (root, pose) in root_positions.iter().zip(rotations.chunks_exact(n)) {
                motion.extend_from_slice(&root.to_array());
                for q in pose {
                    motion.extend(quat_to_euler_degrees(q.normalize(), ROTATION));
                }
            }
        }
        Bvh {
            joints,
            frame_time,
            motion,
        }
    }
}

fn push_indent(out: &mut String, depth: usize) {
    out.extend(std::iter::repeat_n('\t', depth));
}

fn push_offset(out: &mut String, depth: usize, v: Vec3) {
    push_indent(out, depth);
    let _ = writeln!(out, "OFFSET {} {} {}", v.x, v.y, v.z);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Bvh, BvhError> {
        Bvh::parse(text, Path::new("t.bvh"))
    }

    const TWO_JOINTS: &str = "HIERARCHY\nROOT A\n{\nOFFSET 0 0 0\nCHANNELS 6 Xposition \
        Yposition Zposition Zrotation Xrotation Yrotation\nJOINT B\n{\nOFFSET 0 1 0\nCHANNELS 3 \
        Zrotation Xrotation Yrotation\n}\n}\nMOTION\nFrames: 1\nFrame Time: 0.5\n\
        1 2 3 90 0 0 0 0 0\n";

    #[test]
    fn channel_names_round_trip_and_ignore_case() {
        for c in Channel::ALL {
            assert_eq!(Channel::from_name(c.name()), Some(c));
            assert_eq!(Channel::from_name(&c.name().to_uppercase()), Some(c));
        }
        assert_eq!(Channel::from_name("Wrotation"), None);
    }

    #[test]
    fn partial_position_channels_keep_the_other_offset_components() {
        let text = "HIERARCHY\nROOT A\n{\nOFFSET 1 2 3\nCHANNELS 1 Yposition\n}\nMOTION\n\
                    Frames: 1\nFrame Time: 1\n7\n";
        let bvh = parse(text).unwrap();
        assert_eq!(bvh.world_positions(0), [Vec3::new(1.0, 7.0, 3.0)]);
    }

    #[test]
    fn parses_brace_on_the_joint_line_and_names_with_spaces() {
        let text = TWO_JOINTS.replace("JOINT B\n{", "JOINT Left Arm {");
        let bvh = parse(&text).unwrap();
        assert_eq!(bvh.joints[1].name, "Left Arm");
        assert_eq!(bvh.joints[1].parent, Some(0));
        assert_eq!(parse(&bvh.to_bvh_string()).unwrap(), bvh);
    }

    #[test]
    fn empty_text_is_an_error_on_line_1() {
        for text in ["", "\n", "  \r\n"] {
            let e = parse(text).unwrap_err();
            assert_eq!((e.line, e.message.as_str()), (1, "empty file"), "{text:?}");
        }
    }

    #[test]
    fn lying_frame_count_does_not_reserve_huge_memory() {
        let text = TWO_JOINTS.replace("Frames: 1", "Frames: 18446744073709551615");
        let e = parse(&text).unwrap_err();
        assert!(e.message.contains("ends after 1 of"), "{e}");
    }

    #[test]
    fn writer_reorders_breadth_first_joints_depth_first() {
        // Parents-first but not depth-first: A, B(A), C(A), D(B).
        let joint = |name: &str, parent, x| BvhJoint {
            name: name.into(),
            parent,
            offset: Vec3::new(x, 1.0, 0.0),
            channels: vec![Channel::Zrotation],
            end_site: None,
        };
        let bvh = Bvh {
            joints: vec![
                joint("A", None, 0.0),
                joint("B", Some(0), 1.0),
                joint("C", Some(0), 2.0),
                joint("D", Some(1), 3.0),
            ],
            frame_time: 0.1,
            motion: vec![10.0, 20.0, 30.0, 40.0],
        };
        let back = parse(&bvh.to_bvh_string()).unwrap();
        let names: Vec<_> = back.joints.iter().map(|j| j.name.as_str()).collect();
        assert_eq!(names, ["A", "B", "D", "C"]);
        assert_eq!(back.motion, [10.0, 20.0, 40.0, 30.0]);
        let (before, after) = (bvh.world_positions(0), back.world_positions(0));
        for (i, j) in [(0, 0), (1, 1), (3, 2), (2, 3)] {
            assert!(before[i].distance(after[j]) < 1e-5);
        }
    }
}
