//! The motion a bundle carries: a built [`Database`] as a safetensors file, so the runtime
//! plays exactly the frames, features and foot contacts the policy was trained on.
//!
//! Tensors (little-endian; `F` frames, `J` joints, `S` searchable frames):
//!
//! | name | type | shape | what |
//! |---|---|---|---|
//! | `skeleton.parents` | i32 | `[J]` | parent joint, -1 for the root |
//! | `skeleton.offsets` | f32 | `[J, 3]` | rest offsets from the parent (m) |
//! | `skeleton.end_sites` | f32 | `[J, 3]` | end-site offsets (0 where `skeleton.has_end_site` is 0) |
//! | `skeleton.has_end_site` | u8 | `[J]` | |
//! | `skeleton.mirror` | i32 | `[J]` | each joint's mirror joint |
//! | `skeleton.reflections` | f32 | `[J, 3, 3]` | the mirror's axis reflection, column-major |
//! | `frames.clip` | i32 | `[F]` | clip of each frame (see the `clips` metadata) |
//! | `frames.local_translations` | f32 | `[F, J, 3]` | joint translations in the parent's frame (m) |
//! | `frames.local_rotations` | f32 | `[F, J, 4]` | joint rotations in the parent's frame (x, y, z, w) |
//! | `frames.root_positions` | f32 | `[F, 3]` | the root on the ground (m) |
//! | `frames.root_rotations` | f32 | `[F, 4]` | the root's facing about +Y (x, y, z, w) |
//! | `frames.contacts`, `frames.low_feet` | u8 | `[F, 2]` | left, right foot |
//! | `frames.planted_steps` | f32 | `[F, 2, 3]` | where each foot is planted (m) |
//! | `frames.foot_heights` | f32 | `[F, 2]` | |
//! | `features.raw`, `features.normalized` | f32 | `[F, 27]` | the matching features |
//! | `features.mean`, `features.scale` | f32 | `[27]` | `normalized = (raw - mean) / scale` |
//! | `search.searchable` | i32 | `[S]` | frames a search may jump to |
//!
//! Metadata (strings): `joints` and `clips` (JSON), `roles` (JSON), `fps`, `foot_ground`,
//! `future_frames`, `raw_foot_sliding_cm_per_s`, `low_feet_moving_fraction`,
//! `max_root_speed`.

use crate::motion::database::{Clip, Database, Source};
use crate::motion::features::{Feature, Normalization, FEATURE_DIM};
use crate::motion::skeleton::Skeleton;
use glam::{Mat3, Quat, Vec3};
use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use std::collections::HashMap;
use std::path::Path;

/// The motion file's name in a bundle.
pub const MOTION_FILE: &str = "motion.safetensors";

struct Tensors(Vec<(String, Dtype, Vec<usize>, Vec<u8>)>);

impl Tensors {
    fn f32s(&mut self, name: &str, shape: &[usize], values: impl IntoIterator<Item = f32>) {
        let bytes = values.into_iter().flat_map(f32::to_le_bytes).collect();
        self.0
            .push((name.into(), Dtype::F32, shape.to_vec(), bytes));
    }
    fn i32s(&mut self, name: &str, values: impl IntoIterator<Item = i32>) {
        let bytes: Vec<u8> = values.into_iter().flat_map(i32::to_le_bytes).collect();
        let n = bytes.len() / 4;
        self.0.push((name.into(), Dtype::I32, vec![n], bytes));
    }
    fn flags(&mut self, name: &str, shape: &[usize], values: impl IntoIterator<Item = bool>) {
        let bytes = values.into_iter().map(u8::from).collect();
        self.0.push((name.into(), Dtype::U8, shape.to_vec(), bytes));
    }
}

fn vec3s(v: &[Vec3]) -> impl Iterator<Item = f32> + '_ {
    v.iter().flat_map(|p| p.to_array())
}

fn quats(v: &[Quat]) -> impl Iterator<Item = f32> + '_ {
    v.iter().flat_map(|q| q.to_array())
}

fn features(v: &[Feature]) -> impl Iterator<Item = f32> + '_ {
    v.iter().flatten().copied()
}

/// The database as a safetensors file.
pub fn write_database(db: &Database) -> Result<Vec<u8>, String> {
    let (f, j) = (db.frame_count(), db.joint_count());
    let sk = &db.skeleton;
    let mut t = Tensors(Vec::new());
    let parents = sk.parents.iter().map(|p| p.map_or(-1, |p| p as i32));
    t.i32s("skeleton.parents", parents);
    t.f32s("skeleton.offsets", &[j, 3], vec3s(&sk.offsets));
    let ends: Vec<Vec3> = sk
        .end_sites
        .iter()
        .map(|e| e.unwrap_or(Vec3::ZERO))
        .collect();
    t.f32s("skeleton.end_sites", &[j, 3], vec3s(&ends));
    t.flags(
        "skeleton.has_end_site",
        &[j],
        sk.end_sites.iter().map(Option::is_some),
    );
    t.i32s("skeleton.mirror", sk.mirror.iter().map(|&m| m as i32));
    let reflections = sk.reflections.iter().flat_map(|m| m.to_cols_array());
    t.f32s("skeleton.reflections", &[j, 3, 3], reflections);
    t.i32s("frames.clip", db.clip_of.iter().map(|&c| c as i32));
    t.f32s(
        "frames.local_translations",
        &[f, j, 3],
        vec3s(&db.local_translations),
    );
    t.f32s(
        "frames.local_rotations",
        &[f, j, 4],
        quats(&db.local_rotations),
    );
    t.f32s("frames.root_positions", &[f, 3], vec3s(&db.root_positions));
    t.f32s("frames.root_rotations", &[f, 4], quats(&db.root_rotations));
    t.flags(
        "frames.contacts",
        &[f, 2],
        db.contacts.iter().flatten().copied(),
    );
    t.flags(
        "frames.low_feet",
        &[f, 2],
        db.low_feet.iter().flatten().copied(),
    );
    let planted = db
        .planted_steps
        .iter()
        .flat_map(|s| vec3s(s).collect::<Vec<_>>());
    t.f32s("frames.planted_steps", &[f, 2, 3], planted);
    t.f32s(
        "frames.foot_heights",
        &[f, 2],
        db.foot_heights.iter().flatten().copied(),
    );
    t.f32s(
        "features.raw",
        &[f, FEATURE_DIM],
        features(&db.raw_features),
    );
    t.f32s(
        "features.normalized",
        &[f, FEATURE_DIM],
        features(&db.features),
    );
    t.f32s("features.mean", &[FEATURE_DIM], db.normalization.mean);
    t.f32s("features.scale", &[FEATURE_DIM], db.normalization.scale);
    t.i32s("search.searchable", db.searchable.iter().map(|&s| s as i32));

    let json = |v: serde_json::Value| v.to_string();
    let clips: Vec<_> = db
        .clips
        .iter()
        .map(|c| serde_json::json!([c.name, c.start, c.end, c.mirrored]))
        .collect();
    let metadata = HashMap::from([
        ("joints".to_string(), json(serde_json::json!(sk.names))),
        ("clips".to_string(), json(serde_json::json!(clips))),
        ("roles".to_string(), json(serde_json::json!(sk.roles))),
        ("fps".to_string(), db.fps.to_string()),
        (
            "foot_ground".to_string(),
            json(serde_json::json!(db.foot_ground)),
        ),
        (
            "future_frames".to_string(),
            json(serde_json::json!(db.future_frames)),
        ),
        (
            "raw_foot_sliding_cm_per_s".to_string(),
            db.raw_foot_sliding_cm_per_s.to_string(),
        ),
        (
            "low_feet_moving_fraction".to_string(),
            db.low_feet_moving_fraction.to_string(),
        ),
        ("max_root_speed".to_string(), db.max_root_speed.to_string()),
    ]);
    let views: Vec<(String, TensorView<'_>)> =
        t.0.iter()
            .map(|(name, dtype, shape, bytes)| {
                TensorView::new(*dtype, shape.clone(), bytes).map(|v| (name.clone(), v))
            })
            .collect::<Result<_, _>>()
            .map_err(|e| e.to_string())?;
    safetensors::serialize(views, Some(metadata)).map_err(|e| e.to_string())
}

/// Reads a motion file: the tensors and metadata [`write_database`] writes, every shape
/// checked, every index in range.
pub fn read_database(bytes: &[u8], path: &Path) -> Result<Database, String> {
    let file =
        SafeTensors::deserialize(bytes).map_err(|e| format!("not a safetensors file: {e}"))?;
    let (_, header) = SafeTensors::read_metadata(bytes).map_err(|e| e.to_string())?;
    let meta = header.metadata().clone().unwrap_or_default();
    let text = |key: &str| {
        meta.get(key)
            .ok_or_else(|| format!("the metadata {key} is missing"))
    };
    fn parse<T: serde::de::DeserializeOwned>(key: &str, s: &str) -> Result<T, String> {
        serde_json::from_str(s).map_err(|e| format!("the metadata {key}: {e}"))
    }
    let number = |key: &str| -> Result<f32, String> { parse(key, text(key)?) };
    let names: Vec<String> = parse("joints", text("joints")?)?;
    let clips: Vec<(String, usize, usize, bool)> = parse("clips", text("clips")?)?;
    let j = names.len();
    let reader = Reader { file: &file };
    let clip_of = reader.indices("frames.clip", clips.len())?;
    let f = clip_of.len();
    let vec3 = |name: &str, n: usize| reader.vec3s(name, n);
    let parents = reader.i32s("skeleton.parents", &[j])?;
    let parents = parents
        .iter()
        .enumerate()
        .map(|(i, &p)| match p {
            -1 => Ok(None),
            p if p >= 0 && (p as usize) < i => Ok(Some(p as usize)),
            p => Err(format!("skeleton.parents: joint {i} has parent {p}")),
        })
        .collect::<Result<Vec<_>, _>>()?;
    let has_end = reader.flags("skeleton.has_end_site", &[j])?;
    let end_sites = vec3("skeleton.end_sites", j)?
        .into_iter()
        .zip(has_end)
        .map(|(e, has)| has.then_some(e))
        .collect();
    let reflections = reader
        .f32s("skeleton.reflections", &[j, 3, 3])?
        .chunks_exact(9)
        .map(Mat3::from_cols_slice)
        .collect();
    let skeleton = Skeleton {
        names,
        parents,
        offsets: vec3("skeleton.offsets", j)?,
        end_sites,
        roles: parse("roles", text("roles")?)?,
        mirror: reader.indices("skeleton.mirror", j)?,
        reflections,
    };
    if clips
        .iter()
        .any(|&(_, start, end, _)| start > end || end > f)
    {
        return Err("the metadata clips: a clip's frames lie outside the file's".into());
    }
    let pairs = |name: &str| -> Result<Vec<[bool; 2]>, String> {
        Ok(reader
            .flags(name, &[f, 2])?
            .chunks_exact(2)
            .map(|c| [c[0], c[1]])
            .collect())
    };
    let feats = |name: &str| -> Result<Vec<Feature>, String> {
        let v = reader.f32s(name, &[f, FEATURE_DIM])?;
        Ok(v.chunks_exact(FEATURE_DIM)
            .map(|c| c.try_into().expect("27"))
            .collect())
    };
    let fixed = |name: &str| -> Result<Feature, String> {
        Ok(reader.f32s(name, &[FEATURE_DIM])?.try_into().expect("27"))
    };
    let planted = vec3("frames.planted_steps", 2 * f)?;
    Ok(Database {
        metres_per_unit: 1.0,
        envelope: Default::default(),
        typical_pose_jump: Default::default(),
        source: Source::Bundle(path.to_path_buf()),
        fps: number("fps")?,
        clips: clips
            .into_iter()
            .map(|(name, start, end, mirrored)| Clip {
                name,
                start,
                end,
                mirrored,
            })
            .collect(),
        clip_of: clip_of.iter().map(|&c| c as u32).collect(),
        local_translations: vec3("frames.local_translations", f * j)?,
        local_rotations: reader.quats("frames.local_rotations", f * j)?,
        root_positions: vec3("frames.root_positions", f)?,
        root_rotations: reader.quats("frames.root_rotations", f)?,
        foot_ground: parse("foot_ground", text("foot_ground")?)?,
        raw_foot_sliding_cm_per_s: number("raw_foot_sliding_cm_per_s")?,
        contacts: pairs("frames.contacts")?,
        low_feet: pairs("frames.low_feet")?,
        planted_steps: planted.chunks_exact(2).map(|c| [c[0], c[1]]).collect(),
        foot_heights: reader
            .f32s("frames.foot_heights", &[f, 2])?
            .chunks_exact(2)
            .map(|c| [c[0], c[1]])
            .collect(),
        low_feet_moving_fraction: number("low_feet_moving_fraction")?,
        raw_features: feats("features.raw")?,
        features: feats("features.normalized")?,
        normalization: Normalization {
            mean: fixed("features.mean")?,
            scale: fixed("features.scale")?,
        },
        searchable: reader
            .indices("search.searchable", f)?
            .into_iter()
            .map(|s| s as u32)
            .collect(),
        future_frames: parse("future_frames", text("future_frames")?)?,
        max_root_speed: number("max_root_speed")?,
        skeleton,
    })
}

struct Reader<'a> {
    file: &'a SafeTensors<'a>,
}

impl Reader<'_> {
    fn raw(&self, name: &str, dtype: Dtype, shape: &[usize]) -> Result<&[u8], String> {
        let t = self
            .file
            .tensor(name)
            .map_err(|_| format!("the tensor {name} is missing"))?;
        if t.dtype() != dtype || t.shape() != shape {
            return Err(format!(
                "the tensor {name} is {:?} {:?}, expected {dtype:?} {shape:?}",
                t.dtype(),
                t.shape()
            ));
        }
        Ok(t.data())
    }

    fn f32s(&self, name: &str, shape: &[usize]) -> Result<Vec<f32>, String> {
        let data = self.raw(name, Dtype::F32, shape)?;
        let v: Vec<f32> = data
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes(b.try_into().expect("4 bytes")))
            .collect();
        match v.iter().all(|x| x.is_finite()) {
            true => Ok(v),
            false => Err(format!(
                "the tensor {name} holds a number that is not finite"
            )),
        }
    }

    fn i32s(&self, name: &str, shape: &[usize]) -> Result<Vec<i32>, String> {
        let data = self.raw(name, Dtype::I32, shape)?;
        Ok(data
            .chunks_exact(4)
            .map(|b| i32::from_le_bytes(b.try_into().expect("4 bytes")))
            .collect())
    }

    /// A 1-D index tensor (any length) whose entries are below `bound`.
    fn indices(&self, name: &str, bound: usize) -> Result<Vec<usize>, String> {
        let len = self
            .file
            .tensor(name)
            .map_err(|_| format!("the tensor {name} is missing"))?
            .shape()
            .iter()
            .product();
        let v = self.i32s(name, &[len])?;
        v.iter()
            .map(|&i| match usize::try_from(i) {
                Ok(i) if i < bound => Ok(i),
                _ => Err(format!(
                    "the tensor {name} holds the index {i}, not below {bound}"
                )),
            })
            .collect()
    }

    fn flags(&self, name: &str, shape: &[usize]) -> Result<Vec<bool>, String> {
        Ok(self
            .raw(name, Dtype::U8, shape)?
            .iter()
            .map(|&b| b != 0)
            .collect())
    }

    /// `n` vectors of `width` floats, whatever the tensor's shape.
    fn vectors(&self, name: &str, n: usize, width: usize) -> Result<Vec<f32>, String> {
        let shape = self
            .file
            .tensor(name)
            .map(|t| t.shape().to_vec())
            .unwrap_or_default();
        let v = self.f32s(name, &shape)?;
        if v.len() != width * n {
            return Err(format!(
                "the tensor {name} holds {} numbers, expected {}",
                v.len(),
                width * n
            ));
        }
        Ok(v)
    }

    fn vec3s(&self, name: &str, n: usize) -> Result<Vec<Vec3>, String> {
        let v = self.vectors(name, n, 3)?;
        Ok(v.chunks_exact(3).map(Vec3::from_slice).collect())
    }

    fn quats(&self, name: &str, n: usize) -> Result<Vec<Quat>, String> {
        let v = self.vectors(name, n, 4)?;
        Ok(v.chunks_exact(4).map(Quat::from_slice).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::settings::MotionConfig;

    #[test]
    fn a_database_reads_back_as_it_was_written() {
        let db = Database::load(&MotionConfig::default()).unwrap();
        let bytes = write_database(&db).unwrap();
        let back = read_database(&bytes, Path::new("motion.safetensors")).unwrap();
        let again = write_database(&back).unwrap();
        let (a, b) = (
            SafeTensors::deserialize(&bytes).unwrap(),
            SafeTensors::deserialize(&again).unwrap(),
        );
        let mut names = a.names();
        names.sort();
        assert_eq!(names.len(), 20);
        for name in names {
            assert_eq!(a.tensor(name).unwrap(), b.tensor(name).unwrap(), "{name}");
        }
        let meta = |bytes: &[u8]| {
            SafeTensors::read_metadata(bytes)
                .unwrap()
                .1
                .metadata()
                .clone()
        };
        assert_eq!(meta(&bytes), meta(&again));
        assert_eq!(back.skeleton, db.skeleton);
        assert_eq!(back.clips, db.clips);
        assert_eq!(back.root_positions, db.root_positions);
    }

    #[test]
    fn a_damaged_motion_file_is_an_error_not_a_panic() {
        let db = Database::load(&MotionConfig::default()).unwrap();
        let bytes = write_database(&db).unwrap();
        let path = Path::new("m");
        assert!(read_database(&bytes[..bytes.len() / 2], path).is_err());
        assert!(read_database(b"not a file", path).is_err());
        // An index out of range: the first searchable frame beyond the database.
        let file = SafeTensors::deserialize(&bytes).unwrap();
        let data = file.tensor("search.searchable").unwrap().data();
        let start = data.as_ptr() as usize - bytes.as_ptr() as usize;
        let mut bad = bytes.clone();
        bad[start..start + 4].copy_from_slice(&i32::MAX.to_le_bytes());
        let err = read_database(&bad, path).unwrap_err();
        assert!(err.contains("search.searchable"), "{err}");
    }
}
