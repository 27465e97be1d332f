//! A body for any skeleton: a capsule per bone, and a head. Both pages and the glTF file
//! draw this one description, so the character looks the same in each.
//!
//! No skeleton says how thick its limbs are, so the radius comes from where a bone sits: the
//! trunk (the chain from the hips to the head) is thick and wider across than deep, so the
//! facing reads; a limb bone's radius follows its length and tapers with each bone away from
//! the trunk; everything is scaled by the skeleton's height, so centimetre-sized fingers and
//! a 1.8 m figure both get sensible shapes.

use glam::Vec3;
use serde::Serialize;

/// The rest pose the body is shaped from: the skeleton a recording or the database holds.
pub struct RestSkeleton<'a> {
    pub names: &'a [String],
    pub parents: &'a [Option<usize>],
    /// Rest offsets from the parent (m).
    pub offsets: &'a [Vec3],
    pub hips: usize,
}

/// One capsule, from joint `parent` to joint `child`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Bone {
    pub parent: usize,
    pub child: usize,
    /// Front to back (m).
    pub radius: f32,
    /// Side to side (m): wider than `radius` on the trunk.
    pub width: f32,
    /// 0 on the centre line, 1 left, 2 right (from the joint's name), for the colour.
    pub side: u8,
}

/// The character's shape.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Body {
    pub bones: Vec<Bone>,
    /// The head: a sphere of `head_radius` over joint `head`.
    pub head: Option<usize>,
    pub head_radius: f32,
    /// The roots of the two legs, whose line is the pelvis' side-to-side axis.
    pub legs: Option<[usize; 2]>,
}

/// A standing adult's height (m), the scale the proportions below are written for.
const REFERENCE_HEIGHT: f32 = 1.75;

/// The body of `sk`.
pub fn body_of(sk: &RestSkeleton) -> Body {
    let rest = rest_positions(sk);
    let n = sk.names.len();
    let mut above_hips = vec![false; n];
    let mut up = sk.parents[sk.hips];
    while let Some(p) = up {
        above_hips[p] = true;
        up = sk.parents[p];
    }
    let head = head_joint(sk, &rest);
    let trunk = trunk_of(sk, head);
    let lowest = rest.iter().map(|p| p.y).fold(f32::INFINITY, f32::min);
    let top = head.map_or(rest[sk.hips].y, |h| rest[h].y);
    let scale = ((top - lowest) / (REFERENCE_HEIGHT * 0.9)).clamp(0.2, 5.0);
    let mut bones = Vec::new();
    for child in 0..n {
        let Some(parent) = sk.parents[child] else {
            continue;
        };
        if above_hips[parent] || above_hips[child] {
            continue;
        }
        let length = sk.offsets[child].length();
        let (radius, width) = if trunk[child] {
            trunk_radius(child == head.unwrap_or(usize::MAX), scale)
        } else {
            let r = limb_radius(length, limb_depth(sk, &trunk, child), scale);
            (r, r)
        };
        bones.push(Bone {
            parent,
            child,
            radius,
            width,
            side: side_of(&sk.names[child]),
        });
    }
    Body {
        bones,
        head,
        head_radius: 0.1 * scale,
        legs: legs_of(sk, &rest),
    }
}

/// World positions of the joints in the rest pose (every rotation the identity).
pub fn rest_positions(sk: &RestSkeleton) -> Vec<Vec3> {
    let mut at: Vec<Vec3> = Vec::with_capacity(sk.offsets.len());
    for (j, offset) in sk.offsets.iter().enumerate() {
        let base = sk.parents[j].map_or(Vec3::ZERO, |p| at[p]);
        at.push(base + *offset);
    }
    at
}

/// The head: a joint named so (not an end), else the highest joint of the rest pose.
fn head_joint(sk: &RestSkeleton, rest: &[Vec3]) -> Option<usize> {
    let named = sk.names.iter().position(|n| {
        let n = n.to_ascii_lowercase();
        n.contains("head") && !n.contains("end") && !n.contains("top")
    });
    named.or_else(|| {
        (0..rest.len())
            .filter(|&j| j != sk.hips)
            .max_by(|&a, &b| rest[a].y.total_cmp(&rest[b].y))
    })
}

/// Whether each joint ends a trunk bone: it lies on the chain from the hips up to the head.
fn trunk_of(sk: &RestSkeleton, head: Option<usize>) -> Vec<bool> {
    let mut trunk = vec![false; sk.names.len()];
    let mut j = head;
    while let Some(at) = j {
        if at == sk.hips {
            break;
        }
        trunk[at] = true;
        j = sk.parents[at];
    }
    // A head that does not descend from the hips leaves no trunk.
    if j != Some(sk.hips) {
        trunk.fill(false);
    }
    trunk
}

/// Front-to-back and side-to-side radii of a trunk bone: the neck (ending at the head) is
/// thin, the rest is the torso.
fn trunk_radius(is_neck: bool, scale: f32) -> (f32, f32) {
    if is_neck {
        (0.05 * scale, 0.05 * scale)
    } else {
        (0.1 * scale, 0.15 * scale)
    }
}

/// How many bones away from the trunk joint `child` is (1 for a thigh or a collarbone).
fn limb_depth(sk: &RestSkeleton, trunk: &[bool], child: usize) -> i32 {
    let mut depth = 1;
    let mut j = sk.parents[child];
    while let Some(at) = j {
        if trunk[at] || at == sk.hips {
            break;
        }
        depth += 1;
        j = sk.parents[at];
    }
    depth
}

/// A limb bone's radius: a fifth of its length, at most 7.5 cm on the reference figure,
/// tapering by a fifth per bone away from the trunk; never so thin it vanishes.
fn limb_radius(length: f32, depth: i32, scale: f32) -> f32 {
    let r = (0.2 * length).min(0.075 * scale) * 0.8f32.powi(depth - 1);
    r.max((0.02 * scale).min(0.35 * length)).max(0.004 * scale)
}

/// 1 for a left joint, 2 for a right one, 0 otherwise, from the usual spellings.
fn side_of(name: &str) -> u8 {
    let n = name.to_ascii_lowercase();
    let left = n.contains("left") || n.ends_with("_l") || n.starts_with("l_") || n.ends_with(".l");
    let right =
        n.contains("right") || n.ends_with("_r") || n.starts_with("r_") || n.ends_with(".r");
    match (left, right) {
        (true, false) => 1,
        (false, true) => 2,
        _ => 0,
    }
}

/// The two joints nearest the hips whose subtrees reach lowest (the feet): the legs' roots.
fn legs_of(sk: &RestSkeleton, rest: &[Vec3]) -> Option<[usize; 2]> {
    let n = sk.names.len();
    let mut lowest = rest.iter().map(|p| p.y).collect::<Vec<f32>>();
    for j in (0..n).rev() {
        if let Some(p) = sk.parents[j] {
            lowest[p] = lowest[p].min(lowest[j]);
        }
    }
    // The hips' children, or their children where the hips have one (a pelvis bone).
    let mut roots: Vec<usize> = (0..n).filter(|&j| sk.parents[j] == Some(sk.hips)).collect();
    if roots.len() == 1 {
        let only = roots[0];
        roots = (0..n).filter(|&j| sk.parents[j] == Some(only)).collect();
    }
    roots.sort_by(|&a, &b| lowest[a].total_cmp(&lowest[b]));
    match roots[..] {
        [a, b, ..] if lowest[b] < rest[sk.hips].y => Some([a, b]),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(list: &[&str]) -> Vec<String> {
        list.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn a_small_skeleton_gets_a_trunk_legs_and_a_head() {
        // Root above the hips (as Bandai's), spine, neck, head, two legs of two bones.
        let names = names(&[
            "Root",
            "Hips",
            "Spine",
            "Head",
            "LeftUpLeg",
            "LeftLeg",
            "RightUpLeg",
            "RightLeg",
        ]);
        let parents = [
            None,
            Some(0),
            Some(1),
            Some(2),
            Some(1),
            Some(4),
            Some(1),
            Some(6),
        ];
        let offsets = [
            Vec3::ZERO,
            Vec3::new(0.0, 0.95, 0.0),
            Vec3::new(0.0, 0.5, 0.0),
            Vec3::new(0.0, 0.25, 0.0),
            Vec3::new(0.1, -0.05, 0.0),
            Vec3::new(0.0, -0.45, 0.0),
            Vec3::new(-0.1, -0.05, 0.0),
            Vec3::new(0.0, -0.45, 0.0),
        ];
        let body = body_of(&RestSkeleton {
            names: &names,
            parents: &parents,
            offsets: &offsets,
            hips: 1,
        });
        assert_eq!(body.head, Some(3));
        assert_eq!(
            body.legs.map(|mut l| {
                l.sort();
                l
            }),
            Some([4, 6])
        );
        // No bone to the root above the hips.
        assert!(body.bones.iter().all(|b| b.parent != 0));
        let spine = body.bones.iter().find(|b| b.child == 2).unwrap();
        assert!(spine.width > spine.radius, "the torso is wider than deep");
        let thigh = body.bones.iter().find(|b| b.child == 5).unwrap();
        assert!(
            thigh.radius < spine.radius && thigh.radius > 0.03,
            "{thigh:?}"
        );
        assert_eq!(thigh.side, 1);
        assert_eq!(body.bones.iter().find(|b| b.child == 7).unwrap().side, 2);
    }
}
