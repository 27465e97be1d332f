//! Foot sliding: how far feet move horizontally while they should be planted.
//!
//! Per frame and foot, the horizontal displacement is weighted by
//! `clamp(2 - 2^(h / H), 0, 1)` with `h` the foot's height above its ground level and
//! `H` = 3 cm, so a foot on the ground counts fully and a foot 3 cm up not at all. The sum over
//! frames and feet, divided by the duration, is the figure in cm/s.

use glam::Vec3;

/// Height (m) at which a foot stops counting as planted.
pub const CONTACT_HEIGHT_M: f32 = 0.03;

/// Weight of a foot `h` metres above its ground level.
pub fn contact_weight(h: f32) -> f32 {
    (2.0 - 2f32.powf(h / CONTACT_HEIGHT_M)).clamp(0.0, 1.0)
}

/// Ground level of one foot joint: a low percentile (2%) of its heights, since the foot joint
/// (the ankle) sits above the floor even when planted.
pub fn ground_level(heights: &mut [f32]) -> f32 {
    if heights.is_empty() {
        return 0.0;
    }
    let k = (heights.len() as f32 * 0.02) as usize;
    let (_, v, _) = heights.select_nth_unstable_by(k.min(heights.len() - 1), f32::total_cmp);
    *v
}

/// Accumulates the sliding of two feet frame by frame.
#[derive(Debug, Clone, Default)]
pub struct SlidingMeter {
    /// Ground level of the left and right foot joints (m).
    pub ground: [f32; 2],
    last: Option<[Vec3; 2]>,
    weighted_m: f64,
    seconds: f64,
}

impl SlidingMeter {
    pub fn new(ground: [f32; 2]) -> Self {
        Self {
            ground,
            ..Default::default()
        }
    }

    /// Forgets the previous frame, e.g. at a clip or episode boundary (time still counts).
    pub fn cut(&mut self) {
        self.last = None;
    }

    /// Adds one frame of world foot positions (m), `dt` seconds after the previous one.
    pub fn add(&mut self, feet: [Vec3; 2], dt: f32) {
        if let Some(last) = self.last {
            for i in 0..2 {
                let d = feet[i] - last[i];
                let horizontal = (d.x * d.x + d.z * d.z).sqrt();
                // Height at the midpoint of the step.
                let h = 0.5 * (feet[i].y + last[i].y) - self.ground[i];
                self.weighted_m += (horizontal * contact_weight(h)) as f64;
            }
            self.seconds += dt as f64;
        }
        self.last = Some(feet);
    }

    /// Weighted horizontal distance slid so far (cm), for a per-episode share of the total.
    pub fn total_cm(&self) -> f64 {
        100.0 * self.weighted_m
    }

    /// Sliding so far, in cm/s (0 with no time measured).
    pub fn cm_per_s(&self) -> f32 {
        if self.seconds > 0.0 {
            (100.0 * self.weighted_m / self.seconds) as f32
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weight_is_one_on_the_ground_and_zero_at_contact_height() {
        assert_eq!(contact_weight(0.0), 1.0);
        assert!(contact_weight(CONTACT_HEIGHT_M).abs() < 1e-6);
        assert_eq!(contact_weight(0.2), 0.0);
        assert_eq!(contact_weight(-0.05), 1.0);
    }

    #[test]
    fn a_planted_foot_dragged_at_10_cm_per_s_slides_10_cm_per_s() {
        let mut m = SlidingMeter::new([0.0, 0.0]);
        for f in 0..31 {
            let x = 0.1 * f as f32 / 30.0;
            // Left foot dragged on the floor, right foot high in the air moving fast.
            m.add(
                [Vec3::new(x, 0.0, 0.0), Vec3::new(10.0 * x, 0.5, 0.0)],
                1.0 / 30.0,
            );
        }
        assert!((m.cm_per_s() - 10.0).abs() < 1e-3, "{}", m.cm_per_s());
    }
}
