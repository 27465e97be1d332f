//! Skeleton: the joint hierarchy in metres, the joints that play a role in the features,
//! and the left/right pairing used for mirroring.

use crate::motion::bvh::Bvh;
use glam::{Mat3, Quat, Vec3};

/// Joints the motion-matching features need.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Roles {
    pub hips: usize,
    pub left_foot: usize,
    pub right_foot: usize,
    pub left_toe: Option<usize>,
    pub right_toe: Option<usize>,
    /// Hip (upper-leg) joints, the parents of the knees: their line gives the facing.
    pub left_up_leg: usize,
    pub right_up_leg: usize,
}

/// Joint names for roles, as the user may set them in the config (`motion.joints.*`).
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct RoleNames {
    pub hips: Option<String>,
    pub left_foot: Option<String>,
    pub right_foot: Option<String>,
    pub left_toe: Option<String>,
    pub right_toe: Option<String>,
}

/// The hierarchy, parents first, offsets in metres.
#[derive(Debug, Clone, PartialEq)]
pub struct Skeleton {
    pub names: Vec<String>,
    pub parents: Vec<Option<usize>>,
    pub offsets: Vec<Vec3>,
    pub end_sites: Vec<Option<Vec3>>,
    pub roles: Roles,
    /// `mirror[j]` is the joint that plays `j`'s part on the other side (itself on the spine).
    pub mirror: Vec<usize>,
    /// Per joint, the axis reflection that maps its local frame onto its mirror joint's
    /// (see [`Skeleton::mirror_reflections`]).
    pub reflections: Vec<Mat3>,
}

/// Common spellings of each role, compared after [`normalize_name`].
const HIPS: &[&str] = &["hips", "pelvis", "hip"];
const LEFT_FOOT: &[&str] = &[
    "leftfoot",
    "footl",
    "lfoot",
    "leftankle",
    "anklel",
    "lankle",
];
const RIGHT_FOOT: &[&str] = &[
    "rightfoot",
    "footr",
    "rfoot",
    "rightankle",
    "ankler",
    "rankle",
];
const LEFT_TOE: &[&str] = &[
    "lefttoebase",
    "lefttoe",
    "toesl",
    "toel",
    "ltoe",
    "lefttoes",
    "toebasel",
];
const RIGHT_TOE: &[&str] = &[
    "righttoebase",
    "righttoe",
    "toesr",
    "toer",
    "rtoe",
    "righttoes",
    "toebaser",
];

/// Lower case, namespace (`mixamorig:`) dropped, only letters and digits kept.
pub fn normalize_name(name: &str) -> String {
    let base = name.rsplit(':').next().unwrap_or(name);
    base.chars()
        .filter(|c| c.is_ascii_alphanumeric())
        .map(|c| c.to_ascii_lowercase())
        .collect()
}

impl Skeleton {
    /// Builds the skeleton of `bvh`, scaling offsets by `scale` (file units to metres), and
    /// finds the role joints: by the names in `names` where given, else by common spellings.
    pub fn from_bvh(bvh: &Bvh, scale: f32, names: &RoleNames) -> Result<Skeleton, String> {
        let joint_names: Vec<String> = bvh.joints.iter().map(|j| j.name.clone()).collect();
        let find = |role: &str,
                    given: &Option<String>,
                    spellings: &[&str]|
         -> Result<Option<usize>, String> {
            if let Some(name) = given {
                return joint_names
                    .iter()
                    .position(|n| n == name)
                    .map(Some)
                    .ok_or_else(|| {
                        format!(
                            "motion.joints.{role} = {name:?} is not a joint; joints are: {}",
                            joint_names.join(", ")
                        )
                    });
            }
            for spelling in spellings {
                if let Some(j) = joint_names
                    .iter()
                    .position(|n| normalize_name(n) == *spelling)
                {
                    return Ok(Some(j));
                }
            }
            Ok(None)
        };
        let required =
            |role: &str, given: &Option<String>, spellings: &[&str]| -> Result<usize, String> {
                find(role, given, spellings)?.ok_or_else(|| {
                    format!(
                        "no {role} joint found (set motion.joints.{role}); joints are: {}",
                        joint_names.join(", ")
                    )
                })
            };
        let hips = required("hips", &names.hips, HIPS)?;
        let left_foot = required("left_foot", &names.left_foot, LEFT_FOOT)?;
        let right_foot = required("right_foot", &names.right_foot, RIGHT_FOOT)?;
        let left_toe = find("left_toe", &names.left_toe, LEFT_TOE)?;
        let right_toe = find("right_toe", &names.right_toe, RIGHT_TOE)?;
        let parents: Vec<Option<usize>> = bvh.joints.iter().map(|j| j.parent).collect();
        let up_leg = |foot: usize, side: &str| -> Result<usize, String> {
            parents[foot]
                .and_then(|knee| parents[knee])
                .filter(|&hip| hip != hips || parents[foot] != Some(hips))
                .ok_or_else(|| {
                    format!(
                        "the {side} foot joint {:?} has no knee and hip above it",
                        joint_names[foot]
                    )
                })
        };
        let roles = Roles {
            hips,
            left_foot,
            right_foot,
            left_toe,
            right_toe,
            left_up_leg: up_leg(left_foot, "left")?,
            right_up_leg: up_leg(right_foot, "right")?,
        };
        let offsets: Vec<Vec3> = bvh.joints.iter().map(|j| j.offset * scale).collect();
        let end_sites: Vec<Option<Vec3>> = bvh
            .joints
            .iter()
            .map(|j| j.end_site.map(|e| e * scale))
            .collect();
        let mirror = mirror_pairs(&joint_names);
        let reflections = mirror_reflections(&parents, &offsets, &end_sites, &mirror);
        Ok(Skeleton {
            names: joint_names,
            parents,
            offsets,
            end_sites,
            roles,
            mirror,
            reflections,
        })
    }

    pub fn len(&self) -> usize {
        self.names.len()
    }

    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }
}

/// Swaps a side marker in a name: `Left`/`Right`, `_L`/`_R`, `L_`/`R_`, `.L`/`.R` and the like.
fn swap_side(name: &str) -> Option<String> {
    const PAIRS: &[(&str, &str)] = &[
        ("Left", "Right"),
        ("left", "right"),
        ("LEFT", "RIGHT"),
        ("_L", "_R"),
        ("_l", "_r"),
        (".L", ".R"),
        (".l", ".r"),
        ("L_", "R_"),
        ("l_", "r_"),
    ];
    for (a, b) in PAIRS {
        for (from, to) in [(a, b), (b, a)] {
            if let Some(at) = name.find(from) {
                // Affix markers only count at a name's end (`Foot_L`) or start (`L_Foot`).
                let affix = from.starts_with(['_', '.']) || from.ends_with('_');
                let at_edge = at == 0 || at + from.len() == name.len();
                if !affix || at_edge {
                    return Some(format!("{}{}{}", &name[..at], to, &name[at + from.len()..]));
                }
            }
        }
    }
    None
}

/// Swaps a one-letter side prefix (`LHipJoint`/`RHipJoint`, `lhand`/`rhand`, as CMU's
/// skeleton names some joints): a guess, taken only where the swapped name exists.
fn swap_side_initial(name: &str) -> Option<String> {
    let rest = name.get(1..)?;
    let swapped = match name.chars().next()? {
        'L' => 'R',
        'R' => 'L',
        'l' => 'r',
        'r' => 'l',
        _ => return None,
    };
    Some(format!("{swapped}{rest}"))
}

/// For each joint, the index of its other-side twin (itself when it has none).
pub fn mirror_pairs(names: &[String]) -> Vec<usize> {
    let find = |other: String| names.iter().position(|n| *n == other);
    (0..names.len())
        .map(|j| {
            swap_side(&names[j])
                .and_then(find)
                .or_else(|| swap_side_initial(&names[j]).and_then(find))
                .unwrap_or(j)
        })
        .collect()
}

/// The reflections a joint's frame can be mirrored with: one axis negated, or all three.
const REFLECTIONS: [Mat3; 4] = [
    Mat3::from_cols(Vec3::NEG_X, Vec3::Y, Vec3::Z),
    Mat3::from_cols(Vec3::X, Vec3::NEG_Y, Vec3::Z),
    Mat3::from_cols(Vec3::X, Vec3::Y, Vec3::NEG_Z),
    Mat3::from_cols(Vec3::NEG_X, Vec3::NEG_Y, Vec3::NEG_Z),
];

/// How far (a share of its children's offsets) a reflection may map a joint's children from
/// its twin's and still fit.
const FIT_TOLERANCE: f32 = 0.03;

/// Per joint `j`, the reflections `S` (of [`REFLECTIONS`]) with `S * offset(child) ~=
/// offset(mirror(child))` for its children and end site: all of them for a leaf, two or more
/// for a joint whose children lie along one axis.
fn fitting_reflections(
    parents: &[Option<usize>],
    offsets: &[Vec3],
    end_sites: &[Option<Vec3>],
    mirror: &[usize],
    j: usize,
) -> Vec<Mat3> {
    let n = offsets.len();
    // Pairs (own child offset, twin's child offset) that S_j must map onto each other.
    let mut pairs: Vec<(Vec3, Vec3)> = Vec::new();
    for c in (0..n).filter(|&c| parents[c] == Some(j)) {
        pairs.push((offsets[c], offsets[mirror[c]]));
    }
    if let (Some(a), Some(b)) = (end_sites[j], end_sites[mirror[j]]) {
        pairs.push((a, b));
    }
    let significant: f32 = pairs.iter().map(|(a, _)| a.length()).sum();
    let error = |s: &Mat3| -> f32 {
        pairs
            .iter()
            .map(|(a, b)| (*s * *a - *b).length_squared())
            .sum()
    };
    // Mocap skeletons are a little asymmetric (CMU's spine leans 1 mm sideways in 11 cm):
    // a reflection off by up to 3% of the offsets still fits.
    let least = REFLECTIONS.iter().map(error).fold(f32::INFINITY, f32::min);
    let tolerance = (FIT_TOLERANCE * significant).powi(2).max(1e-12);
    REFLECTIONS
        .into_iter()
        .filter(|s| error(s) <= least + tolerance)
        .collect()
}

/// Per joint `j`, a reflection `S_j` that maps its children's offsets onto its mirror joint's
/// (see [`fitting_reflections`]); of several that fit, the parent's, else the first.
///
/// Mirroring a pose across the world YZ plane then is, for local rotations,
/// `R'_{m(j)} = S_{parent(j)} R_j S_j` (and `M R_root S_root` at the root, `M` = diag(-1,1,1)),
/// which works for skeletons whose joints have arbitrary local axes (Bandai's chains run
/// along X, Mixamo's along Y). Every fitting choice gives the same world positions; they
/// differ in a half turn of a joint's frame about its bone ([`fit_mirror_reflections`] picks
/// among them by the clips).
pub fn mirror_reflections(
    parents: &[Option<usize>],
    offsets: &[Vec3],
    end_sites: &[Option<Vec3>],
    mirror: &[usize],
) -> Vec<Mat3> {
    let mut out = vec![REFLECTIONS[0]; offsets.len()];
    for j in 0..offsets.len() {
        let fitting = fitting_reflections(parents, offsets, end_sites, mirror, j);
        let inherited = parents[j].map(|p| out[p]).filter(|s| fitting.contains(s));
        out[j] = inherited.unwrap_or(fitting[0]);
    }
    out
}

/// Like [`mirror_reflections`], but of the reflections that fit a joint, the one whose
/// mirrored local rotations are nearest its twin's own in the clips (`rotations`, frame-major:
/// `frame * joints + j`), compared on up to 2,000 frames. A skeleton whose left and right
/// chains have differently turned frames (Bandai's left arm runs along +X, its right along
/// -X) otherwise gets mirrored rotations half a turn from the originals': the same world
/// pose, but a blend between a clip and a mirrored one swings the joint round.
pub fn fit_mirror_reflections(skeleton: &Skeleton, rotations: &[Quat]) -> Vec<Mat3> {
    let n = skeleton.len();
    let frames = rotations.len() / n.max(1);
    let stride = (frames / 2000).max(1);
    let mut out = vec![REFLECTIONS[0]; n];
    for j in 0..n {
        let fitting = fitting_reflections(
            &skeleton.parents,
            &skeleton.offsets,
            &skeleton.end_sites,
            &skeleton.mirror,
            j,
        );
        let left = skeleton.parents[j].map_or(REFLECTIONS[0], |p| out[p]);
        let twin = skeleton.mirror[j];
        let distance = |s: &Mat3| -> f64 {
            (0..frames)
                .step_by(stride)
                .map(|f| {
                    let r = Mat3::from_quat(rotations[f * n + j]);
                    let mirrored = Quat::from_mat3(&(left * r * *s)).normalize();
                    mirrored.angle_between(rotations[f * n + twin]) as f64
                })
                .sum()
        };
        out[j] = fitting
            .iter()
            .copied()
            .min_by(|a, b| distance(a).total_cmp(&distance(b)))
            .expect("some reflection fits");
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_normalize_across_conventions() {
        assert_eq!(normalize_name("mixamorig:LeftFoot"), "leftfoot");
        assert_eq!(normalize_name("Foot_L"), "footl");
        assert_eq!(normalize_name("Left_Foot"), "leftfoot");
    }

    #[test]
    fn side_markers_swap() {
        assert_eq!(swap_side("Foot_L").as_deref(), Some("Foot_R"));
        assert_eq!(swap_side("LeftUpLeg").as_deref(), Some("RightUpLeg"));
        assert_eq!(
            swap_side("mixamorig:RightHand").as_deref(),
            Some("mixamorig:LeftHand")
        );
        assert_eq!(swap_side("L_Hip").as_deref(), Some("R_Hip"));
        // CMU's one-letter prefixes pair only where the other name exists.
        let names: Vec<String> = [
            "Hips",
            "LHipJoint",
            "RHipJoint",
            "lhand",
            "rhand",
            "lowerback",
        ]
        .map(String::from)
        .to_vec();
        assert_eq!(mirror_pairs(&names), [0, 2, 1, 4, 3, 5]);
        assert_eq!(swap_side("Spine"), None);
        // `_L` inside a name is no side marker.
        assert_eq!(swap_side("Hips_Lower"), None);
    }
}
