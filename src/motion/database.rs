//! The motion database: every frame of every clip as plain arrays (poses, the ground-projected
//! root, features), built from BVH clips.
//!
//! ```no_run
//! use mmrl::motion::{database::Database, settings::MotionConfig};
//! let db = Database::load(&MotionConfig::default()).unwrap();
//! println!("{} frames, {} searchable", db.frame_count(), db.searchable.len());
//! ```

use crate::motion::bvh::Bvh;
use crate::motion::contacts::foot_contacts;
use crate::motion::envelope::Envelope;
use crate::motion::features::{Feature, Normalization, FEATURE_DIM};
use crate::motion::settings::{FootHold, Forward, MotionConfig};
use crate::motion::skeleton::{fit_mirror_reflections, Skeleton};
use glam::{Mat3, Quat, Vec3};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

pub use crate::motion::source::{Source, SourceClip};

/// A clip's frames are `start..end` in the database arrays.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Clip {
    pub name: String,
    pub start: usize,
    pub end: usize,
    pub mirrored: bool,
}

/// All frames, data-oriented: index `frame` (and `frame * joints + j` for per-joint arrays).
#[derive(Debug, Clone)]
pub struct Database {
    pub source: Source,
    pub skeleton: Skeleton,
    pub fps: f32,
    pub clips: Vec<Clip>,
    /// Clip index of every frame.
    pub clip_of: Vec<u32>,
    /// Local joint translations (m). The hips (and any other top-level joint) are relative to
    /// the frame's root; joints above the hips are identities.
    pub local_translations: Vec<Vec3>,
    /// Local joint rotations, relative as the translations are.
    pub local_rotations: Vec<Quat>,
    /// Ground-projected, smoothed character root ("simulation bone"), y = 0.
    pub root_positions: Vec<Vec3>,
    /// Facing of the root: a rotation about Y taking +Z to the facing direction.
    pub root_rotations: Vec<Quat>,
    /// Ground level of the left and right foot joints (m), for foot sliding.
    pub foot_ground: [f32; 2],
    /// Foot sliding of the clips played straight (cm/s).
    pub raw_foot_sliding_cm_per_s: f32,
    /// Whether the left and right foot are planted (low and slow) at each frame.
    pub contacts: Vec<[bool; 2]>,
    /// Whether the left and right foot are low (within `contact_height_m` of their ground
    /// level) at each frame.
    pub low_feet: Vec<[bool; 2]>,
    /// How far each foot moved horizontally from the previous frame of its clip to this one
    /// while low (within `contact_height_m` of its ground level in both frames), in this
    /// frame's root frame; zero otherwise and at clip starts. A held foot moves only this
    /// much (see [`crate::motion::pose`]).
    pub planted_steps: Vec<[Vec3; 2]>,
    /// Height (m) of the left and right foot joints at each frame.
    pub foot_heights: Vec<[f32; 2]>,
    /// Fraction of the frames with a foot low (within `contact_height_m` of its ground level)
    /// in which that foot moves faster than a planted one.
    pub low_feet_moving_fraction: f32,
    pub raw_features: Vec<Feature>,
    /// Normalized features, what search compares.
    pub features: Vec<Feature>,
    pub normalization: Normalization,
    /// Frames whose whole future lies inside their clip.
    pub searchable: Vec<u32>,
    /// Future times of the trajectory features, in frames.
    pub future_frames: [usize; 3],
    /// The fastest the root moves between two frames of a clip (m/s).
    pub max_root_speed: f32,
    /// Metres per unit of the source files (`motion.units`, or what `"auto"` chose; 1 for
    /// the synthetic database and bundles, which are in metres).
    pub metres_per_unit: f32,
    /// The fastest joints and highest feet of the clips, measured on first use
    /// ([`Database::envelope`]).
    pub envelope: OnceLock<Envelope>,
    /// How far a jump typically moves the pose here, measured on first use
    /// ([`Database::typical_pose_jump`]).
    pub typical_pose_jump: OnceLock<f32>,
}

/// Summary numbers (`mmrl db`).
#[derive(Debug, Clone, serde::Serialize)]
pub struct DatabaseStats {
    pub source: String,
    pub clips: usize,
    pub frames: usize,
    pub searchable_frames: usize,
    pub fps: f32,
    pub duration_s: f32,
    pub feature_dim: usize,
    pub joints: usize,
    pub mirrored: bool,
    pub speed_p50_m_per_s: f32,
    pub speed_max_m_per_s: f32,
    pub raw_foot_sliding_cm_per_s: f32,
    /// See [`Database::low_feet_moving_fraction`]; `motion.foot_hold = "auto"` holds every
    /// foot that is down below 5%.
    pub low_feet_moving_fraction: f32,
    /// Metres per file unit: what `motion.units` gave or `"auto"` chose.
    pub metres_per_unit: f32,
    /// The median hip height over all frames (m): about 0.9 for an adult at true size.
    pub hip_height_p50_m: f32,
}

/// Every `.bvh` file below `dir`, sorted by path.
pub fn bvh_files(dir: &Path) -> Result<Vec<PathBuf>, String> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) -> std::io::Result<()> {
        for entry in std::fs::read_dir(dir)? {
            let path = entry?.path();
            if path.is_dir() {
                walk(&path, out)?;
            } else if path
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("bvh"))
            {
                out.push(path);
            }
        }
        Ok(())
    }
    let mut files = Vec::new();
    walk(dir, &mut files)
        .map_err(|e| format!("motion.bvh_dir: cannot read {}: {e}", dir.display()))?;
    files.sort();
    if files.is_empty() {
        return Err(format!(
            "motion.bvh_dir: no .bvh files in {}",
            dir.display()
        ));
    }
    Ok(files)
}

/// Loads every BVH file below `dir`.
pub fn load_bvh_dir(dir: &Path) -> Result<Vec<SourceClip>, String> {
    bvh_files(dir)?
        .into_iter()
        .map(|path| {
            let bvh = Bvh::load(&path).map_err(|e| e.to_string())?;
            let name = path
                .strip_prefix(dir)
                .unwrap_or(&path)
                .with_extension("")
                .to_string_lossy()
                .into_owned();
            Ok(SourceClip { name, bvh })
        })
        .collect()
}

/// World positions and rotations of all joints from local ones.
pub fn forward_kinematics(
    parents: &[Option<usize>],
    translations: &[Vec3],
    rotations: &[Quat],
    world_positions: &mut [Vec3],
    world_rotations: &mut [Quat],
) {
    for j in 0..parents.len() {
        match parents[j] {
            None => {
                world_rotations[j] = rotations[j];
                world_positions[j] = translations[j];
            }
            Some(p) => {
                world_rotations[j] = world_rotations[p] * rotations[j];
                world_positions[j] = world_positions[p] + world_rotations[p] * translations[j];
            }
        }
    }
}

/// Gaussian smoothing of a sequence of vectors, the window clamped at the ends.
fn smooth(values: &[Vec3], sigma_frames: f32) -> Vec<Vec3> {
    if sigma_frames < 0.5 {
        return values.to_vec();
    }
    let radius = (3.0 * sigma_frames).ceil() as isize;
    let weights: Vec<f32> = (-radius..=radius)
        .map(|k| (-(k * k) as f32 / (2.0 * sigma_frames * sigma_frames)).exp())
        .collect();
    let n = values.len() as isize;
    (0..n)
        .map(|i| {
            let mut sum = Vec3::ZERO;
            let mut total = 0.0;
            for (w, k) in weights.iter().zip(-radius..=radius) {
                let j = (i + k).clamp(0, n - 1);
                sum += values[j as usize] * *w;
                total += w;
            }
            sum / total
        })
        .collect()
}

/// Rotation about Y that takes +Z to the horizontal direction `d`.
pub fn yaw_rotation(d: Vec3) -> Quat {
    Quat::from_rotation_y(d.x.atan2(d.z))
}

/// Mirrors one frame's local pose across the world YZ plane (see
/// [`crate::motion::skeleton::mirror_reflections`]).
fn mirror_pose(
    skeleton: &Skeleton,
    t: &[Vec3],
    r: &[Quat],
    out_t: &mut [Vec3],
    out_r: &mut [Quat],
) {
    let m = Mat3::from_diagonal(Vec3::new(-1.0, 1.0, 1.0));
    for j in 0..skeleton.len() {
        let s = skeleton.reflections[j];
        let left = match skeleton.parents[j] {
            None => m,
            Some(p) => skeleton.reflections[p],
        };
        let twin = skeleton.mirror[j];
        out_t[twin] = left * t[j];
        out_r[twin] = Quat::from_mat3(&(left * Mat3::from_quat(r[j]) * s)).normalize();
    }
}

impl Database {
    /// Loads the configured data (a BVH folder, else the synthetic database) and builds it.
    pub fn load(config: &MotionConfig) -> Result<Database, String> {
        config.validate().map_err(|e| e.to_string())?;
        match &config.bvh_dir {
            Some(dir) => {
                let clips = load_bvh_dir(dir)?;
                Self::build(clips, Source::Bvh(dir.clone()), config)
            }
            None => Self::build(crate::motion::synth::generate(), Source::Synthetic, config),
        }
    }

    /// Builds the database from clips that share one skeleton and frame rate.
    pub fn build(
        clips: Vec<SourceClip>,
        source: Source,
        config: &MotionConfig,
    ) -> Result<Database, String> {
        let fps = 1.0 / common_frame_time(&clips)?;
        let (mut skeleton, scale) = metric_skeleton(&clips[0].bvh, config)?;
        let mut poses = local_poses(&clips, &mut skeleton, scale, config.mirror)?;
        let tracks = joint_tracks(&poses, &skeleton, config.forward);
        let sigma = config.root_smoothing_s * fps;
        let (root_positions, root_rotations) = smoothed_root(&poses.clips, &tracks, sigma);
        make_hips_relative_to_root(&mut poses, &skeleton, &root_positions, &root_rotations);
        let features = trajectory_features(
            &poses.clips,
            &tracks,
            &root_positions,
            &root_rotations,
            fps,
            config,
        )?;
        let feet = foot_contacts(
            &poses.clips,
            &tracks.feet,
            &features.clip_of,
            &root_rotations,
            fps,
            config,
        );
        let normalization = Normalization::fit(&features.raw, &config.weights);
        let normalized = features
            .raw
            .iter()
            .map(|f| normalization.normalize(f))
            .collect();
        let max_root_speed = poses
            .clips
            .iter()
            .flat_map(|c| c.start..c.end - 1)
            .map(|i| (root_positions[i + 1] - root_positions[i]).length() * fps)
            .fold(0.0, f32::max);
        Ok(Database {
            max_root_speed,
            metres_per_unit: scale,
            source,
            contacts: feet.contacts,
            low_feet: feet.low,
            planted_steps: feet.planted_steps,
            foot_heights: tracks.feet.iter().map(|f| [f[0].y, f[1].y]).collect(),
            low_feet_moving_fraction: feet.low_moving_fraction,
            skeleton,
            fps,
            clips: poses.clips,
            clip_of: features.clip_of,
            local_translations: poses.translations,
            local_rotations: poses.rotations,
            root_positions,
            root_rotations,
            foot_ground: feet.ground,
            raw_foot_sliding_cm_per_s: feet.raw_sliding_cm_per_s,
            raw_features: features.raw,
            features: normalized,
            normalization,
            searchable: features.searchable,
            future_frames: features.future_frames,
            envelope: OnceLock::new(),
            typical_pose_jump: OnceLock::new(),
        })
    }

    pub fn frame_count(&self) -> usize {
        self.clip_of.len()
    }

    pub fn joint_count(&self) -> usize {
        self.skeleton.len()
    }

    /// The clip holding `frame`.
    pub fn clip(&self, frame: usize) -> &Clip {
        &self.clips[self.clip_of[frame] as usize]
    }

    /// Local pose of `frame` (top-level joints relative to the root).
    pub fn pose(&self, frame: usize) -> (&[Vec3], &[Quat]) {
        let n = self.joint_count();
        (
            &self.local_translations[frame * n..(frame + 1) * n],
            &self.local_rotations[frame * n..(frame + 1) * n],
        )
    }

    /// Root displacement from `frame` to `frame + 1`, in `frame`'s root frame, and the yaw change.
    /// The last frame of a clip repeats the delta before it, so the root never stalls.
    pub fn root_delta(&self, frame: usize) -> (Vec3, Quat) {
        let from = frame.min(self.clip(frame).end - 2);
        let inv = self.root_rotations[from].inverse();
        (
            inv * (self.root_positions[from + 1] - self.root_positions[from]),
            inv * self.root_rotations[from + 1],
        )
    }

    /// Where the root of `frame`'s clip is `ahead` frames later, in `frame`'s root frame:
    /// where the character goes if it plays on from `frame` (held at the clip's last frame).
    pub fn root_offset(&self, frame: usize, ahead: usize) -> Vec3 {
        let later = (frame + ahead).min(self.clip(frame).end - 1);
        self.root_rotations[frame].inverse()
            * (self.root_positions[later] - self.root_positions[frame])
    }

    /// How fast each joint moves and how high each foot rises anywhere in the clips.
    pub fn envelope(&self) -> &Envelope {
        self.envelope.get_or_init(|| Envelope::of(self))
    }

    /// How far a jump typically moves the pose in this database (squared distance of
    /// normalized pose features; see [`crate::motion::jump_unit`]).
    pub fn typical_pose_jump(&self) -> f32 {
        *self
            .typical_pose_jump
            .get_or_init(|| crate::motion::jump_unit::typical_pose_jump(self))
    }

    pub fn stats(&self) -> DatabaseStats {
        let mut speeds = Vec::with_capacity(self.frame_count());
        for clip in &self.clips {
            for i in clip.start..clip.end - 1 {
                speeds.push(
                    (self.root_positions[i + 1] - self.root_positions[i]).length() * self.fps,
                );
            }
        }
        speeds.sort_by(f32::total_cmp);
        let joints = self.joint_count();
        let hips = self.skeleton.roles.hips;
        let mut hip_heights: Vec<f32> = (0..self.frame_count())
            .map(|f| self.local_translations[f * joints + hips].y)
            .collect();
        hip_heights.sort_by(f32::total_cmp);
        DatabaseStats {
            source: match self.source {
                Source::Synthetic => "synthetic".into(),
                Source::Bvh(_) => "bvh".into(),
                Source::Bundle(_) => "bundle".into(),
            },
            clips: self.clips.len(),
            frames: self.frame_count(),
            searchable_frames: self.searchable.len(),
            fps: self.fps,
            duration_s: self.frame_count() as f32 / self.fps,
            feature_dim: FEATURE_DIM,
            joints: self.joint_count(),
            mirrored: self.clips.iter().any(|c| c.mirrored),
            speed_p50_m_per_s: speeds.get(speeds.len() / 2).copied().unwrap_or(0.0),
            speed_max_m_per_s: self.max_root_speed,
            raw_foot_sliding_cm_per_s: self.raw_foot_sliding_cm_per_s,
            low_feet_moving_fraction: self.low_feet_moving_fraction,
            metres_per_unit: self.metres_per_unit,
            hip_height_p50_m: hip_heights
                .get(hip_heights.len() / 2)
                .copied()
                .unwrap_or(0.0),
        }
    }

    /// `hold` with `auto` resolved for this database's feet.
    pub fn foot_hold(&self, hold: FootHold) -> FootHold {
        match hold {
            FootHold::Auto if self.low_feet_moving_fraction < 0.05 => FootHold::Down,
            FootHold::Auto => FootHold::Planted,
            other => other,
        }
    }
}
// ---- Database::build, stage by stage ----

/// The clips' common frame time; every clip must share the first one's skeleton and rate.
fn common_frame_time(clips: &[SourceClip]) -> Result<f32, String> {
    let first = clips.first().ok_or("no clips to build a database from")?;
    let frame_time = first.bvh.frame_time;
    for clip in &clips[1..] {
        let same = clip.bvh.joints.len() == first.bvh.joints.len()
            && clip
                .bvh
                .joints
                .iter()
                .zip(&first.bvh.joints)
                .all(|(a, b)| a.name == b.name && a.parent == b.parent);
        if !same {
            return Err(format!(
                "{}: its skeleton differs from {}'s",
                clip.name, first.name
            ));
        }
        if (clip.bvh.frame_time - frame_time).abs() > 1e-4 * frame_time {
            return Err(format!(
                "{}: frame time {} differs from {}'s {}",
                clip.name, clip.bvh.frame_time, first.name, frame_time
            ));
        }
    }
    Ok(frame_time)
}

/// The skeleton in metres, and the scale from the file's units (`motion.units`, or guessed
/// from the median standing hip height of the first clip).
fn metric_skeleton(first: &Bvh, config: &MotionConfig) -> Result<(Skeleton, f32), String> {
    let in_file_units = Skeleton::from_bvh(first, 1.0, &config.joints)?;
    let hip_height = {
        let mut heights: Vec<f32> = (0..first.frame_count())
            .map(|f| first.world_positions(f)[in_file_units.roles.hips].y)
            .collect();
        heights.sort_by(f32::total_cmp);
        heights.get(heights.len() / 2).copied().unwrap_or(1.0)
    };
    let scale = config.units.metres_per_unit(hip_height);
    Ok((Skeleton::from_bvh(first, scale, &config.joints)?, scale))
}

/// Every frame's local pose, frame-major (`frame * joints + j`), and the clips' frame ranges.
struct Poses {
    clips: Vec<Clip>,
    translations: Vec<Vec3>,
    rotations: Vec<Quat>,
}

/// Local poses in metres: the original clips, then (with `mirror`) their mirror images, whose
/// reflections (`skeleton.reflections`) are fitted to the clips first.
fn local_poses(
    clips: &[SourceClip],
    skeleton: &mut Skeleton,
    scale: f32,
    mirror: bool,
) -> Result<Poses, String> {
    let joints = skeleton.parents.len();
    let mut out_clips = Vec::new();
    let mut local_t: Vec<Vec3> = Vec::new();
    let mut local_r: Vec<Quat> = Vec::new();
    let mut t = vec![Vec3::ZERO; joints];
    let mut r = vec![Quat::IDENTITY; joints];
    for clip in clips {
        let start = local_t.len() / joints;
        for f in 0..clip.bvh.frame_count() {
            clip.bvh.local_pose(f, &mut t, &mut r);
            local_t.extend(t.iter().map(|v| *v * scale));
            local_r.extend(r.iter().map(|q| q.normalize()));
        }
        let end = local_t.len() / joints;
        if end - start < 2 {
            return Err(format!("{}: a clip needs at least 2 frames", clip.name));
        }
        out_clips.push(Clip {
            name: clip.name.clone(),
            start,
            end,
            mirrored: false,
        });
    }
    if mirror {
        skeleton.reflections = fit_mirror_reflections(skeleton, &local_r);
        let originals = out_clips.clone();
        let mut mt = vec![Vec3::ZERO; joints];
        let mut mr = vec![Quat::IDENTITY; joints];
        for clip in originals {
            let start = local_t.len() / joints;
            for f in clip.start..clip.end {
                let range = f * joints..(f + 1) * joints;
                mirror_pose(
                    skeleton,
                    &local_t[range.clone()],
                    &local_r[range],
                    &mut mt,
                    &mut mr,
                );
                local_t.extend_from_slice(&mt);
                local_r.extend_from_slice(&mr);
            }
            let end = local_t.len() / joints;
            out_clips.push(Clip {
                name: format!("{} (mirrored)", clip.name),
                start,
                end,
                mirrored: true,
            });
        }
    }
    Ok(Poses {
        clips: out_clips,
        translations: local_t,
        rotations: local_r,
    })
}

/// World tracks of the joints the features need, frame by frame.
struct Tracks {
    hips: Vec<Vec3>,
    /// Left and right foot.
    feet: Vec<[Vec3; 2]>,
    /// Ground-projected facing before smoothing.
    raw_forward: Vec<Vec3>,
}

fn joint_tracks(poses: &Poses, skeleton: &Skeleton, forward: Forward) -> Tracks {
    let joints = skeleton.parents.len();
    let frames = poses.translations.len() / joints;
    let roles = skeleton.roles;
    let mut world_p = vec![Vec3::ZERO; joints];
    let mut world_r = vec![Quat::IDENTITY; joints];
    let mut tracks = Tracks {
        hips: Vec::with_capacity(frames),
        feet: Vec::with_capacity(frames),
        raw_forward: Vec::with_capacity(frames),
    };
    let axis = match forward {
        Forward::HipLine => None,
        Forward::PosX => Some(Vec3::X),
        Forward::NegX => Some(Vec3::NEG_X),
        Forward::PosY => Some(Vec3::Y),
        Forward::NegY => Some(Vec3::NEG_Y),
        Forward::PosZ => Some(Vec3::Z),
        Forward::NegZ => Some(Vec3::NEG_Z),
    };
    for f in 0..frames {
        let range = f * joints..(f + 1) * joints;
        forward_kinematics(
            &skeleton.parents,
            &poses.translations[range.clone()],
            &poses.rotations[range],
            &mut world_p,
            &mut world_r,
        );
        tracks.hips.push(world_p[roles.hips]);
        tracks
            .feet
            .push([world_p[roles.left_foot], world_p[roles.right_foot]]);
        let forward = match axis {
            // Left hip minus right hip points left; left x up points forward.
            None => (world_p[roles.left_up_leg] - world_p[roles.right_up_leg]).cross(Vec3::Y),
            Some(a) => world_r[roles.hips] * a,
        };
        tracks
            .raw_forward
            .push(Vec3::new(forward.x, 0.0, forward.z).normalize_or(Vec3::Z));
    }
    tracks
}

/// The ground-projected root, smoothed over `sigma` frames within each clip: positions and
/// facing rotations.
fn smoothed_root(clips: &[Clip], tracks: &Tracks, sigma: f32) -> (Vec<Vec3>, Vec<Quat>) {
    let frames = tracks.hips.len();
    let mut root_positions = Vec::with_capacity(frames);
    let mut root_rotations = Vec::with_capacity(frames);
    for clip in clips {
        let ground: Vec<Vec3> = tracks.hips[clip.start..clip.end]
            .iter()
            .map(|h| Vec3::new(h.x, 0.0, h.z))
            .collect();
        root_positions.extend(smooth(&ground, sigma));
        let dirs = smooth(&tracks.raw_forward[clip.start..clip.end], sigma);
        root_rotations.extend(dirs.iter().map(|d| yaw_rotation(d.normalize_or(Vec3::Z))));
    }
    (root_positions, root_rotations)
}

/// The hips become relative to the root, so a pose can be placed anywhere; joints above them
/// (a static `joint_Root` and the like) become identities, so that blending the hips never
/// swings the body around a far-away parent.
fn make_hips_relative_to_root(
    poses: &mut Poses,
    skeleton: &Skeleton,
    root_positions: &[Vec3],
    root_rotations: &[Quat],
) {
    let joints = skeleton.parents.len();
    let roles = skeleton.roles;
    let (local_t, local_r) = (&mut poses.translations, &mut poses.rotations);
    let mut world_p = vec![Vec3::ZERO; joints];
    let mut world_r = vec![Quat::IDENTITY; joints];
    let mut above_hips = vec![false; joints];
    let mut a = skeleton.parents[roles.hips];
    while let Some(j) = a {
        above_hips[j] = true;
        a = skeleton.parents[j];
    }
    for f in 0..root_positions.len() {
        let inv = root_rotations[f].inverse();
        let base = f * joints;
        forward_kinematics(
            &skeleton.parents,
            &local_t[base..base + joints],
            &local_r[base..base + joints],
            &mut world_p,
            &mut world_r,
        );
        for j in 0..joints {
            if j == roles.hips {
                local_t[base + j] = inv * (world_p[j] - root_positions[f]);
                local_r[base + j] = inv * world_r[j];
            } else if above_hips[j] {
                local_t[base + j] = Vec3::ZERO;
                local_r[base + j] = Quat::IDENTITY;
            } else if skeleton.parents[j].is_none() {
                local_t[base + j] = inv * (local_t[base + j] - root_positions[f]);
                local_r[base + j] = inv * local_r[base + j];
            }
        }
    }
}

/// The velocity of `values` (one per frame) at frame `i` of `clip`: a central difference,
/// one-sided at the clip's ends.
pub(super) fn velocity(values: &[Vec3], i: usize, clip: &Clip, dt: f32) -> Vec3 {
    let a = if i > clip.start { i - 1 } else { i };
    let b = if i + 1 < clip.end { i + 1 } else { i };
    (values[b] - values[a]) / ((b - a).max(1) as f32 * dt)
}

/// Every frame's raw 27-d feature, its clip, and the frames whose future lies inside it.
struct RawFeatures {
    raw: Vec<Feature>,
    clip_of: Vec<u32>,
    searchable: Vec<u32>,
    future_frames: [usize; 3],
}

/// Feet positions and velocities, hip velocity, and the root's position and facing at the
/// three future times, all in the root's frame.
fn trajectory_features(
    clips: &[Clip],
    tracks: &Tracks,
    root_positions: &[Vec3],
    root_rotations: &[Quat],
    fps: f32,
    config: &MotionConfig,
) -> Result<RawFeatures, String> {
    let future_frames = config
        .future_seconds
        .map(|s| ((s * fps).round() as usize).max(1));
    let dt = 1.0 / fps;
    let frames = tracks.hips.len();
    let left_feet: Vec<Vec3> = tracks.feet.iter().map(|f| f[0]).collect();
    let right_feet: Vec<Vec3> = tracks.feet.iter().map(|f| f[1]).collect();
    let mut out = RawFeatures {
        raw: Vec::with_capacity(frames),
        clip_of: Vec::with_capacity(frames),
        searchable: Vec::new(),
        future_frames,
    };
    let margin = (config.searchable_margin_s * fps).round() as usize;
    for (c, clip) in clips.iter().enumerate() {
        for i in clip.start..clip.end {
            let p = root_positions[i];
            let inv = root_rotations[i].inverse();
            let mut f = [0f32; FEATURE_DIM];
            let put =
                |f: &mut Feature, at: usize, v: Vec3| f[at..at + 3].copy_from_slice(&v.to_array());
            put(&mut f, 0, inv * (left_feet[i] - p));
            put(&mut f, 3, inv * (right_feet[i] - p));
            put(&mut f, 6, inv * velocity(&left_feet, i, clip, dt));
            put(&mut f, 9, inv * velocity(&right_feet, i, clip, dt));
            put(&mut f, 12, inv * velocity(&tracks.hips, i, clip, dt));
            for (k, &ahead) in future_frames.iter().enumerate() {
                let j = (i + ahead).min(clip.end - 1);
                let d = inv * (root_positions[j] - p);
                f[15 + 2 * k] = d.x;
                f[16 + 2 * k] = d.z;
                let dir = inv * (root_rotations[j] * Vec3::Z);
                f[21 + 2 * k] = dir.x;
                f[22 + 2 * k] = dir.z;
            }
            out.raw.push(f);
            out.clip_of.push(c as u32);
            if i + future_frames[2] + margin < clip.end {
                out.searchable.push(i as u32);
            }
        }
    }
    if out.searchable.is_empty() {
        return Err(format!(
            "no searchable frames: every clip is shorter than motion.future_seconds ({} s) plus the margin",
            config.future_seconds[2]
        ));
    }
    Ok(out)
}
