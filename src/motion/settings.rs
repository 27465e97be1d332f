//! The `[motion]` section of an experiment: where the data comes from and how it is matched.

use crate::motion::skeleton::RoleNames;
use crate::validate::{check_ranges, require, ConfigError, Range};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Length unit of BVH files: `"auto"`, `"m"`, `"cm"`, `"mm"`, or a number, the metres one
/// file unit stands for (CMU's skeleton: `units = 0.0564`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(try_from = "UnitsToml", into = "UnitsToml")]
pub enum Units {
    /// From the first clip's median hip height: the named unit (m, cm, mm) that puts it at a
    /// human 0.5-1.5 m, else the scale that puts it at [`TYPICAL_HIP_HEIGHT_M`].
    Auto,
    M,
    Cm,
    Mm,
    /// Metres per file unit.
    Metres(f32),
}

/// A standing adult's hip height (m): where `units = "auto"` puts a hip of no known unit.
pub const TYPICAL_HIP_HEIGHT_M: f32 = 0.9;

impl Units {
    /// Metres per file unit, for a first clip whose median hip height is `hip_height` units.
    pub fn metres_per_unit(self, hip_height: f32) -> f32 {
        match self {
            Units::M => 1.0,
            Units::Cm => 0.01,
            Units::Mm => 0.001,
            Units::Metres(m) => m,
            Units::Auto => auto_metres_per_unit(hip_height),
        }
    }
}

/// The named unit in which the hips stand at a human height (0.5-1.5 m), else the scale
/// that stands them at [`TYPICAL_HIP_HEIGHT_M`]: CMU's skeleton (hips ~15.6 units of
/// ~0.0564 m) is neither metres nor centimetres.
fn auto_metres_per_unit(hip_height: f32) -> f32 {
    let human = 0.5..=1.5;
    match [1.0, 0.01, 0.001]
        .into_iter()
        .find(|s| human.contains(&(hip_height * s)))
    {
        Some(scale) => scale,
        None if hip_height.is_finite() && hip_height > 0.0 => TYPICAL_HIP_HEIGHT_M / hip_height,
        None => 1.0,
    }
}

/// `motion.units` as TOML writes it: a name or a number.
#[derive(Deserialize, Serialize)]
#[serde(untagged)]
enum UnitsToml {
    Name(String),
    Metres(f64),
}

impl TryFrom<UnitsToml> for Units {
    type Error = String;
    fn try_from(value: UnitsToml) -> Result<Self, String> {
        match value {
            UnitsToml::Name(name) => match name.as_str() {
                "auto" => Ok(Units::Auto),
                "m" => Ok(Units::M),
                "cm" => Ok(Units::Cm),
                "mm" => Ok(Units::Mm),
                _ => Err(format!(
                    "unknown unit \"{name}\": expected \"auto\", \"m\", \"cm\", \"mm\" or \
                     the metres per file unit (e.g. 0.0564)"
                )),
            },
            UnitsToml::Metres(m) if m.is_finite() && m > 0.0 && m <= 1000.0 => {
                Ok(Units::Metres(m as f32))
            }
            UnitsToml::Metres(m) => Err(format!(
                "{m} metres per file unit: must be above 0 and at most 1000"
            )),
        }
    }
}

impl From<Units> for UnitsToml {
    fn from(units: Units) -> Self {
        match units {
            Units::Auto => UnitsToml::Name("auto".into()),
            Units::M => UnitsToml::Name("m".into()),
            Units::Cm => UnitsToml::Name("cm".into()),
            Units::Mm => UnitsToml::Name("mm".into()),
            Units::Metres(m) => UnitsToml::Metres(m as f64),
        }
    }
}

/// How the character's facing direction is found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
pub enum Forward {
    /// Perpendicular to the line between the hip (upper-leg) joints.
    #[serde(rename = "hips")]
    HipLine,
    /// An axis of the hips joint's local frame.
    #[serde(rename = "+x")]
    PosX,
    #[serde(rename = "-x")]
    NegX,
    #[serde(rename = "+y")]
    PosY,
    #[serde(rename = "-y")]
    NegY,
    #[serde(rename = "+z")]
    PosZ,
    #[serde(rename = "-z")]
    NegZ,
}

/// What the blend after a jump does with the difference of the two poses' velocities.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum BlendVelocity {
    /// Carried in the offset (inertialization as Bollo and Holden write it): the shown motion
    /// keeps the velocity it had, but an offset moving away from zero first grows, so a foot
    /// that was rising goes on rising past anything the clips do.
    Carry,
    /// Only the part that shrinks the offset, at most at the rate that brings it to zero
    /// without crossing: the offset never grows, so the shown pose stays between the two.
    Shrink,
}

/// Which shown feet are held in place (see [`crate::motion::pose`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum FootHold {
    /// `down` when under 5% of the database's low foot frames move faster than
    /// `contact_speed_m_per_s` (clean contacts, as in the synthetic database), else `planted`.
    Auto,
    /// Every foot shown within `contact_height_m` of the ground is held; the body may be
    /// lowered up to 10 cm so the legs reach.
    Down,
    /// As `down`, except while the database's own foot moves on the ground (low but faster
    /// than `contact_speed_m_per_s`, common in mocap heel strikes); lowering up to 5 cm.
    Planted,
}

impl FootHold {
    /// How far (m) the body may be lowered so the legs reach held feet.
    pub fn max_body_lowering_m(self) -> f32 {
        match self {
            FootHold::Planted => 0.05,
            _ => 0.10,
        }
    }
}

/// Weights of the feature blocks (Holden's defaults).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct FeatureWeights {
    pub foot_position: f32,
    pub foot_velocity: f32,
    pub hip_velocity: f32,
    pub trajectory_position: f32,
    pub trajectory_direction: f32,
}

impl Default for FeatureWeights {
    fn default() -> Self {
        Self {
            foot_position: 0.75,
            foot_velocity: 1.0,
            hip_velocity: 1.0,
            trajectory_position: 1.0,
            trajectory_direction: 1.5,
        }
    }
}

/// `[motion]`: the database and the matching controller.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotionConfig {
    /// Folder of BVH files (searched recursively); none = the built-in synthetic database.
    pub bvh_dir: Option<PathBuf>,
    pub units: Units,
    /// Joint names for the roles, when auto-detection does not find them.
    pub joints: RoleNames,
    pub forward: Forward,
    /// Add left/right mirrored copies of every clip.
    pub mirror: bool,
    /// The three future times of the trajectory features (s).
    pub future_seconds: [f32; 3],
    pub weights: FeatureWeights,
    /// Extra time (s) a frame must have left in its clip beyond the last future time to be
    /// searchable.
    pub searchable_margin_s: f32,
    /// Gaussian smoothing (standard deviation, s) of the ground-projected root.
    pub root_smoothing_s: f32,
    /// Time between searches (s): one task step.
    pub step_seconds: f32,
    /// Half-life (s) of the inertialization offset decay.
    pub blend_halflife_s: f32,
    /// The velocity difference at a jump: `shrink` or `carry` (see [`BlendVelocity`]).
    pub blend_velocity: BlendVelocity,
    /// A best match within this many frames of the current frame (same clip) is no jump.
    pub same_frame_window: usize,
    /// A jump must lower the matching cost by at least this much (squared normalized
    /// distance), so playback does not hop between near-equal frames.
    pub jump_cost_bias: f32,
    /// Hold planted feet in place with two-bone leg IK (display only; features are untouched).
    pub foot_lock: bool,
    /// While a jump is blended, no foot is shown higher than it is in the clip jumped from
    /// (played on) or the one jumped to: the leg is bent down with IK where the joint-by-joint
    /// blend would lift it (display only). Off by default: it slides the feet more (see
    /// docs/configuration.md).
    pub foot_ceiling: bool,
    /// Which feet are held: `auto`, `down` or `planted`.
    pub foot_hold: FootHold,
    /// A foot is down while within this height (m) of its ground level, and planted while
    /// also slower than `contact_speed_m_per_s`.
    pub contact_height_m: f32,
    pub contact_speed_m_per_s: f32,
    /// No longer used (held feet are dragged only where the leg cannot reach); still read so
    /// that older configs and checkpoints load.
    pub foot_unlock_radius_m: f32,
}

impl Default for MotionConfig {
    fn default() -> Self {
        Self {
            bvh_dir: None,
            units: Units::Auto,
            joints: RoleNames::default(),
            forward: Forward::HipLine,
            mirror: true,
            future_seconds: [1.0 / 3.0, 2.0 / 3.0, 1.0],
            weights: FeatureWeights::default(),
            searchable_margin_s: 0.0,
            root_smoothing_s: 0.1,
            step_seconds: 0.2,
            blend_halflife_s: 0.1,
            blend_velocity: BlendVelocity::Shrink,
            same_frame_window: 3,
            jump_cost_bias: 0.0,
            foot_lock: true,
            foot_ceiling: false,
            foot_hold: FootHold::Auto,
            contact_height_m: 0.045,
            contact_speed_m_per_s: 1.0,
            foot_unlock_radius_m: 0.2,
        }
    }
}

/// `[motion]`'s ranges (see [`Range`]).
pub const RANGES: &[Range] = &[
    Range::above("future_seconds", 0.0, 10.0),
    Range::closed("weights.foot_position", 0.0, 100.0),
    Range::closed("weights.foot_velocity", 0.0, 100.0),
    Range::closed("weights.hip_velocity", 0.0, 100.0),
    Range::closed("weights.trajectory_position", 0.0, 100.0),
    Range::closed("weights.trajectory_direction", 0.0, 100.0),
    Range::closed("searchable_margin_s", 0.0, 10.0),
    Range::closed("root_smoothing_s", 0.0, 5.0),
    Range::above("step_seconds", 0.0, 2.0),
    Range::above("blend_halflife_s", 0.0, 5.0),
    Range::closed("same_frame_window", 0.0, 1000.0),
    Range::closed("jump_cost_bias", 0.0, 1000.0),
    Range::closed("contact_height_m", 0.0, 1.0),
    Range::closed("contact_speed_m_per_s", 0.0, 10.0),
    Range::closed("foot_unlock_radius_m", 0.0, 1.0),
];

impl MotionConfig {
    /// Every key in its range ([`RANGES`]), the future times increasing, the folder there.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_ranges("motion", self, RANGES)?;
        let f = &self.future_seconds;
        require(f[0] < f[1] && f[1] < f[2], "motion.future_seconds", || {
            format!("must be increasing, got {f:?}")
        })?;
        if let Some(dir) = &self.bvh_dir {
            require(dir.is_dir(), "motion.bvh_dir", || {
                format!("names no folder: {}", dir.display())
            })?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auto_units_name_the_unit_of_a_human_hip_and_scale_any_other() {
        let auto = |hip: f32| Units::Auto.metres_per_unit(hip);
        assert_eq!(auto(0.95), 1.0);
        assert_eq!(auto(92.0), 0.01);
        assert_eq!(auto(1050.0), 0.001);
        // CMU's unit (~0.0564 m): hips at ~15.6 units stand at 0.9 m.
        assert!((auto(15.6) * 15.6 - TYPICAL_HIP_HEIGHT_M).abs() < 1e-6);
        assert!((auto(0.2) * 0.2 - TYPICAL_HIP_HEIGHT_M).abs() < 1e-6);
        assert_eq!(auto(0.0), 1.0);
        assert_eq!(auto(f32::NAN), 1.0);
        assert_eq!(Units::Metres(0.0564).metres_per_unit(15.6), 0.0564);
    }
}
