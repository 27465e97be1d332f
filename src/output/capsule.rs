//! The body of [`super::body`] as triangles in the rest pose, each vertex bound to the one
//! joint it moves with: what the glTF file skins. (The pages build the same capsules with
//! three.js from the same description.)

use super::body::{rest_positions, Body, Bone, RestSkeleton};
use glam::{Mat3, Vec3};

/// Triangles, with per-vertex normal, colour and the joint that carries the vertex.
#[derive(Debug, Default)]
pub struct Mesh {
    pub positions: Vec<Vec3>,
    pub normals: Vec<Vec3>,
    pub colors: Vec<Vec3>,
    pub joints: Vec<usize>,
    pub indices: Vec<u32>,
}

/// Colours by side, as the pages draw them: the centre light grey, left blue, right orange
/// (linear RGB).
const SIDE_COLOURS: [Vec3; 3] = [
    Vec3::new(0.69, 0.73, 0.79),
    Vec3::new(0.11, 0.39, 1.0),
    Vec3::new(1.0, 0.38, 0.07),
];
/// Segments around a capsule, and rings in each of its end caps.
const AROUND: usize = 16;
const CAP_RINGS: usize = 5;

/// The body's capsules and head in `sk`'s rest pose.
pub fn body_mesh(sk: &RestSkeleton, body: &Body) -> Mesh {
    let rest = rest_positions(sk);
    let across = body
        .legs
        .map(|[a, b]| (rest[a] - rest[b]).normalize_or_zero())
        .filter(|a| a.length_squared() > 0.5)
        .unwrap_or(Vec3::X);
    let mut mesh = Mesh::default();
    for bone in &body.bones {
        let from = rest[bone.parent];
        let to = rest[bone.child];
        if from.distance(to) > 1e-6 {
            add_capsule(&mut mesh, bone, from, to, across);
        }
    }
    if let Some(head) = body.head {
        let up = sk.parents[head]
            .map(|p| (rest[head] - rest[p]).normalize_or_zero())
            .filter(|u| u.length_squared() > 0.5)
            .unwrap_or(Vec3::Y);
        let r = body.head_radius;
        let center = rest[head] + up * 0.8 * r;
        add_ellipsoid_capsule(
            &mut mesh,
            center,
            Mat3::IDENTITY,
            [r, r, r],
            0.0,
            head,
            SIDE_COLOURS[0],
        );
    }
    mesh
}

/// A capsule around the bone `from`-`to`, bound to the bone's parent joint: `bone.width`
/// across (along `across` squared to the bone), `bone.radius` front to back.
fn add_capsule(mesh: &mut Mesh, bone: &Bone, from: Vec3, to: Vec3, across: Vec3) {
    let length = from.distance(to);
    let along = (to - from) / length;
    let mut x = across - along * across.dot(along);
    if x.length_squared() < 1e-6 {
        x = along.any_orthonormal_vector();
    }
    let x = x.normalize();
    let frame = Mat3::from_cols(x, along, x.cross(along));
    let radii = [bone.width, bone.radius, bone.radius];
    let colour = SIDE_COLOURS[bone.side.min(2) as usize];
    add_ellipsoid_capsule(mesh, from, frame, radii, length, bone.parent, colour);
}

/// A capsule from `base` along `frame`'s y axis for `length`, its cross-section an ellipse of
/// radii `radii[0]` (x) and `radii[2]` (z), its caps `radii[1]` high; `length` 0 is an
/// ellipsoid.
fn add_ellipsoid_capsule(
    mesh: &mut Mesh,
    base: Vec3,
    frame: Mat3,
    radii: [f32; 3],
    length: f32,
    joint: usize,
    colour: Vec3,
) {
    let first = mesh.positions.len() as u32;
    let scale = Vec3::from(radii);
    // Rings from the top pole to the bottom one: the top cap sits `length` up.
    let rings = 2 * CAP_RINGS + 2;
    for ring in 0..rings {
        let (theta, lift) = if ring <= CAP_RINGS {
            (
                ring as f32 / CAP_RINGS as f32 * std::f32::consts::FRAC_PI_2,
                length,
            )
        } else {
            let k = (ring - CAP_RINGS - 1) as f32 / CAP_RINGS as f32;
            (std::f32::consts::FRAC_PI_2 * (1.0 + k), 0.0)
        };
        for step in 0..=AROUND {
            let phi = step as f32 / AROUND as f32 * std::f32::consts::TAU;
            let unit = Vec3::new(
                theta.sin() * phi.cos(),
                theta.cos(),
                theta.sin() * phi.sin(),
            );
            let local = unit * scale + Vec3::Y * lift;
            mesh.positions.push(base + frame * local);
            mesh.normals.push((frame * (unit / scale)).normalize());
            mesh.colors.push(colour);
            mesh.joints.push(joint);
        }
    }
    let row = (AROUND + 1) as u32;
    for ring in 0..(rings as u32 - 1) {
        for step in 0..AROUND as u32 {
            let a = first + ring * row + step;
            let b = a + row;
            // Counter-clockwise seen from outside.
            mesh.indices
                .extend_from_slice(&[a, a + 1, b, a + 1, b + 1, b]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::body::body_of;

    #[test]
    fn capsules_wrap_their_bones_and_face_outwards() {
        let names: Vec<String> = ["Hips", "Spine", "Head", "LeftLeg", "RightLeg"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let parents = [None, Some(0), Some(1), Some(0), Some(0)];
        let offsets = [
            Vec3::new(0.0, 0.9, 0.0),
            Vec3::new(0.0, 0.5, 0.0),
            Vec3::new(0.0, 0.2, 0.0),
            Vec3::new(0.1, -0.85, 0.0),
            Vec3::new(-0.1, -0.85, 0.0),
        ];
        let sk = RestSkeleton {
            names: &names,
            parents: &parents,
            offsets: &offsets,
            hips: 0,
        };
        let body = body_of(&sk);
        let mesh = body_mesh(&sk, &body);
        assert_eq!(mesh.positions.len(), mesh.normals.len());
        assert_eq!(mesh.positions.len(), mesh.joints.len());
        assert!(mesh
            .indices
            .iter()
            .all(|&i| (i as usize) < mesh.positions.len()));
        // Every triangle's winding agrees with its vertices' normals (outward).
        let rest = rest_positions(&sk);
        for t in mesh.indices.chunks_exact(3) {
            let [a, b, c] = [0, 1, 2].map(|k| mesh.positions[t[k] as usize]);
            let n = (b - a).cross(c - a);
            let normal = mesh.normals[t[0] as usize]
                + mesh.normals[t[1] as usize]
                + mesh.normals[t[2] as usize];
            if n.length() > 1e-9 {
                assert!(n.dot(normal) > 0.0, "a triangle faces inwards");
            }
        }
        // The vertices of the spine's capsule lie around the bone hips -> spine.
        for (p, &j) in mesh.positions.iter().zip(&mesh.joints) {
            if j == 0 {
                assert!(p.y > rest[3].y - 0.2 && p.y < rest[1].y + 0.2, "{p}");
            }
        }
    }
}
