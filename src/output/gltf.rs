//! The recording as binary glTF 2.0 (`.glb`), the format engines and Blender import: the
//! skeleton as nodes, the motion as one animation (the root's translation, every joint's
//! rotation, at the database's frame rate) and the capsule body of [`super::body`] skinned
//! to it, each capsule rigidly to the bone it shapes.
//!
//! A GLB is a JSON document and one binary buffer, so it is written here by hand: every
//! array goes into the buffer as its own view and accessor, 4-byte aligned.

use super::body::RestSkeleton;
use super::capsule::{body_mesh, Mesh};
use crate::tasks::recording::Recording;
use glam::{Mat4, Quat, Vec3};
use serde_json::{json, Value};

const FLOAT: u32 = 5126;
const UNSIGNED_BYTE: u32 = 5121;
const UNSIGNED_SHORT: u32 = 5123;
const UNSIGNED_INT: u32 = 5125;
const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;

/// The recording as GLB bytes.
pub fn to_glb(rec: &Recording) -> Result<Vec<u8>, String> {
    let roots: Vec<usize> = (0..rec.parents.len())
        .filter(|&j| rec.parents[j].is_none())
        .collect();
    if roots.len() != 1 {
        return Err(format!(
            "cannot write glTF for a skeleton with {} roots (one is needed)",
            roots.len()
        ));
    }
    if rec.frames.is_empty() {
        return Err("cannot write glTF of a recording with no frames".into());
    }
    let sk = RestSkeleton {
        names: &rec.joints,
        parents: &rec.parents,
        offsets: &rec.offsets,
        hips: rec.hips,
    };
    let body = super::body::body_of(&sk);
    let mut doc = Document::default();
    let skin_nodes = joint_nodes(rec);
    let mesh = body_mesh(&sk, &body);
    let mesh = add_mesh(&mut doc, &mesh, rec.joints.len());
    let inverse_binds = add_inverse_binds(&mut doc, &sk);
    let animation = add_animation(&mut doc, rec, roots[0]);
    let n = rec.joints.len();
    let mut nodes = skin_nodes;
    nodes.push(json!({ "name": "body", "mesh": 0, "skin": 0 }));
    let gltf = json!({
        "asset": { "version": "2.0", "generator": concat!("mmrl ", env!("CARGO_PKG_VERSION")) },
        "scene": 0,
        "scenes": [{ "name": "mmrl", "nodes": [roots[0], n] }],
        "nodes": nodes,
        "meshes": [mesh],
        "materials": [{
            "name": "body",
            "pbrMetallicRoughness": { "baseColorFactor": [1.0, 1.0, 1.0, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.6 }
        }],
        "skins": [{
            "name": "skeleton",
            "inverseBindMatrices": inverse_binds,
            "joints": (0..n).collect::<Vec<_>>(),
            "skeleton": roots[0],
        }],
        "animations": [animation],
        "accessors": doc.accessors,
        "bufferViews": doc.views,
        "buffers": [{ "byteLength": doc.bin.len() }],
    });
    Ok(pack_glb(&gltf, &doc.bin))
}

/// The arrays and objects written so far.
#[derive(Default)]
struct Document {
    bin: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
}

impl Document {
    /// Appends `bytes` as a buffer view (for `target`, if any) and an accessor over it; its
    /// index.
    fn accessor(&mut self, bytes: &[u8], target: Option<u32>, mut accessor: Value) -> usize {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let mut view =
            json!({ "buffer": 0, "byteOffset": self.bin.len(), "byteLength": bytes.len() });
        if let Some(t) = target {
            view["target"] = json!(t);
        }
        self.bin.extend_from_slice(bytes);
        accessor["bufferView"] = json!(self.views.len());
        self.views.push(view);
        self.accessors.push(accessor);
        self.accessors.len() - 1
    }

    /// Floats in groups of `kind` ("SCALAR", "VEC3", ...), with their bounds when `bounds`.
    fn floats(
        &mut self,
        values: &[f32],
        kind: &str,
        width: usize,
        target: Option<u32>,
        bounds: bool,
    ) -> usize {
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let mut a = json!({ "componentType": FLOAT, "count": values.len() / width, "type": kind });
        if bounds {
            let (lo, hi) = bounds_of(values, width);
            a["min"] = json!(lo);
            a["max"] = json!(hi);
        }
        self.accessor(&bytes, target, a)
    }
}

/// Per component, the smallest and largest of `values` taken `width` at a time.
fn bounds_of(values: &[f32], width: usize) -> (Vec<f32>, Vec<f32>) {
    let mut lo = vec![f32::INFINITY; width];
    let mut hi = vec![f32::NEG_INFINITY; width];
    for chunk in values.chunks_exact(width) {
        for (k, v) in chunk.iter().enumerate() {
            lo[k] = lo[k].min(*v);
            hi[k] = hi[k].max(*v);
        }
    }
    (lo, hi)
}

/// A node per joint at its rest offset, posed as the first frame.
fn joint_nodes(rec: &Recording) -> Vec<Value> {
    let first = local_rotations(rec, 0);
    (0..rec.joints.len())
        .map(|j| {
            let children: Vec<usize> = (0..rec.joints.len())
                .filter(|&c| rec.parents[c] == Some(j))
                .collect();
            let mut node = json!({
                "name": rec.joints[j],
                "translation": rec.offsets[j].to_array(),
                "rotation": first[j].to_array(),
            });
            if !children.is_empty() {
                node["children"] = json!(children);
            }
            node
        })
        .collect()
}

/// The joints above the hips: the database holds them as identities at the ground root.
fn above_hips(rec: &Recording) -> Vec<bool> {
    let mut above = vec![false; rec.joints.len()];
    let mut j = rec.parents[rec.hips];
    while let Some(p) = j {
        above[p] = true;
        j = rec.parents[p];
    }
    above
}

/// Every joint's rotation relative to its parent at frame `f` (as the BVH writer has them).
fn local_rotations(rec: &Recording, f: usize) -> Vec<Quat> {
    let above = above_hips(rec);
    let world = &rec.frames[f].rotations;
    (0..rec.joints.len())
        .map(|j| {
            if above[j] {
                return Quat::IDENTITY;
            }
            let parent = match rec.parents[j] {
                Some(p) if !above[p] => world[p],
                _ => Quat::IDENTITY,
            };
            (parent.inverse() * world[j]).normalize()
        })
        .collect()
}

/// The body's triangles, skinned, as a mesh of one primitive.
fn add_mesh(doc: &mut Document, mesh: &Mesh, joints: usize) -> Value {
    let flat = |v: &[Vec3]| v.iter().flat_map(|p| p.to_array()).collect::<Vec<f32>>();
    let position = doc.floats(&flat(&mesh.positions), "VEC3", 3, Some(ARRAY_BUFFER), true);
    let normal = doc.floats(&flat(&mesh.normals), "VEC3", 3, Some(ARRAY_BUFFER), false);
    let color = doc.floats(&flat(&mesh.colors), "VEC3", 3, Some(ARRAY_BUFFER), false);
    let count = mesh.joints.len();
    // Each vertex follows one joint, with weight 1; the unused influences are joint 0 at 0.
    let (joint_bytes, joint_type) = if joints <= 256 {
        let b: Vec<u8> = mesh
            .joints
            .iter()
            .flat_map(|&j| [j as u8, 0, 0, 0])
            .collect();
        (b, UNSIGNED_BYTE)
    } else {
        let b: Vec<u8> = mesh
            .joints
            .iter()
            .flat_map(|&j| [j as u16, 0, 0, 0])
            .flat_map(u16::to_le_bytes)
            .collect();
        (b, UNSIGNED_SHORT)
    };
    let joint = doc.accessor(
        &joint_bytes,
        Some(ARRAY_BUFFER),
        json!({ "componentType": joint_type, "count": count, "type": "VEC4" }),
    );
    let weights: Vec<f32> = (0..count).flat_map(|_| [1.0, 0.0, 0.0, 0.0]).collect();
    let weight = doc.floats(&weights, "VEC4", 4, Some(ARRAY_BUFFER), false);
    let index_bytes: Vec<u8> = mesh.indices.iter().flat_map(|i| i.to_le_bytes()).collect();
    let indices = doc.accessor(
        &index_bytes,
        Some(ELEMENT_ARRAY_BUFFER),
        json!({ "componentType": UNSIGNED_INT, "count": mesh.indices.len(), "type": "SCALAR" }),
    );
    json!({
        "name": "body",
        "primitives": [{
            "attributes": { "POSITION": position, "NORMAL": normal, "COLOR_0": color, "JOINTS_0": joint, "WEIGHTS_0": weight },
            "indices": indices,
            "material": 0,
        }],
    })
}

/// The inverse bind matrices: the mesh is built in the rest pose, where every joint sits at
/// its rest position, unrotated.
fn add_inverse_binds(doc: &mut Document, sk: &RestSkeleton) -> usize {
    let rest = super::body::rest_positions(sk);
    let matrices: Vec<f32> = rest
        .iter()
        .flat_map(|p| Mat4::from_translation(-*p).to_cols_array())
        .collect();
    doc.floats(&matrices, "MAT4", 16, None, false)
}

/// The animation: the root's and the hips' translations (the hips move relative to joints
/// above them, if any) and every joint's rotation, one key a frame, linearly interpolated.
fn add_animation(doc: &mut Document, rec: &Recording, root: usize) -> Value {
    let frames = rec.frames.len();
    let times: Vec<f32> = (0..frames).map(|f| f as f32 / rec.fps).collect();
    let input = doc.floats(&times, "SCALAR", 1, None, true);
    let mut samplers = Vec::new();
    let mut channels = Vec::new();
    let mut add = |doc: &mut Document, node: usize, path: &str, values: Vec<f32>, width: usize| {
        let kind = if width == 3 { "VEC3" } else { "VEC4" };
        let output = doc.floats(&values, kind, width, None, false);
        channels
            .push(json!({ "sampler": samplers.len(), "target": { "node": node, "path": path } }));
        samplers.push(json!({ "input": input, "output": output, "interpolation": "LINEAR" }));
    };
    let translated = translated_joints(rec, root);
    for &(j, ref translations) in &translated {
        let values = translations.iter().flat_map(|t| t.to_array()).collect();
        add(doc, j, "translation", values, 3);
    }
    let locals: Vec<Vec<Quat>> = (0..frames).map(|f| local_rotations(rec, f)).collect();
    for j in 0..rec.joints.len() {
        let values = locals.iter().flat_map(|l| l[j].to_array()).collect();
        add(doc, j, "rotation", values, 4);
    }
    json!({ "name": "play", "samplers": samplers, "channels": channels })
}

/// The joints whose translation is animated, with it per frame: the root at its world
/// position, and the hips, when they are not the root, at theirs relative to their parent.
fn translated_joints(rec: &Recording, root: usize) -> Vec<(usize, Vec<Vec3>)> {
    let mut out = vec![(root, rec.frames.iter().map(|f| f.positions[root]).collect())];
    if let Some(parent) = rec.parents[rec.hips] {
        // Joints above the hips are unrotated, so the hips' offset is a plain difference.
        let hips = rec
            .frames
            .iter()
            .map(|f| f.positions[rec.hips] - f.positions[parent])
            .collect();
        out.push((rec.hips, hips));
    }
    out
}

/// The GLB container: a 12-byte header, the JSON chunk (padded with spaces) and the binary
/// chunk (padded with zeros).
fn pack_glb(gltf: &Value, bin: &[u8]) -> Vec<u8> {
    let mut json = gltf.to_string().into_bytes();
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    let mut bin = bin.to_vec();
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let total = 12 + 8 + json.len() + 8 + bin.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin);
    out
}
