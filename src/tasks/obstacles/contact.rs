//! Time to contact along rays (`task.contact_rays`): for each of a few speeds and evenly
//! spaced headings in the character's frame, how soon its circle, walking straight at that
//! velocity, would touch a box moving on at its own velocity. The velocity obstacles of crowd
//! simulation, sampled: which ways are free for how long, the thing a dodge is chosen by,
//! computed rather than left for the network to work out from the grid.
//!
//! ```
//! use glam::Vec2;
//! use mmrl::tasks::obstacles::boxes::MovingBox;
//! use mmrl::tasks::obstacles::contact::time_to_contact;
//!
//! // A still wall 2 m ahead, 0.2 m thick: a circle of 0.3 m walking at 1 m/s touches it
//! // after 2 - 0.1 - 0.3 = 1.6 m.
//! let wall = MovingBox {
//!     center: Vec2::new(0.0, 2.0),
//!     axis: Vec2::X,
//!     half_extents: Vec2::new(5.0, 0.1),
//!     velocity: Vec2::ZERO,
//! };
//! let t = time_to_contact(&wall, Vec2::ZERO, Vec2::Y, 0.3, 5.0).unwrap();
//! assert!((t - 1.6).abs() < 1e-5);
//! ```

use crate::tasks::obstacles::boxes::{left_of, MovingBox};
use glam::Vec2;

/// The first time in `[0, horizon]` at which a circle of `radius` starting at `p` and moving
/// at `velocity` touches `b` moving at its own velocity (bounces not foreseen); `None` if it
/// does not within `horizon`. 0 if it touches now.
pub fn time_to_contact(
    b: &MovingBox,
    p: Vec2,
    velocity: Vec2,
    radius: f32,
    horizon: f32,
) -> Option<f32> {
    // In the box's frame (x along its length) the box stands and the circle moves at the
    // relative velocity; the circle touches the box when its centre enters the box grown by
    // the radius: two rectangles and four corner circles.
    let d = p - b.center;
    let q = Vec2::new(d.dot(b.axis), d.perp_dot(b.axis));
    let v = velocity - b.velocity;
    let w = Vec2::new(v.dot(b.axis), v.perp_dot(b.axis));
    let h = b.half_extents;
    let mut first = None::<f32>;
    let mut keep = |t: Option<f32>| {
        if let Some(t) = t.filter(|&t| t <= horizon) {
            first = Some(first.map_or(t, |f| f.min(t)));
        }
    };
    keep(enters_rectangle(q, w, Vec2::new(h.x + radius, h.y)));
    keep(enters_rectangle(q, w, Vec2::new(h.x, h.y + radius)));
    for corner in [
        Vec2::new(h.x, h.y),
        Vec2::new(-h.x, h.y),
        Vec2::new(h.x, -h.y),
        Vec2::new(-h.x, -h.y),
    ] {
        keep(enters_circle(q - corner, w, radius));
    }
    first
}

/// The first `t >= 0` at which `q + w t` lies in the rectangle of half sides `half` around
/// the origin (slab test).
fn enters_rectangle(q: Vec2, w: Vec2, half: Vec2) -> Option<f32> {
    let (mut enter, mut exit) = (0.0f32, f32::INFINITY);
    for (q, w, half) in [(q.x, w.x, half.x), (q.y, w.y, half.y)] {
        if w.abs() < 1e-9 {
            if q.abs() > half {
                return None;
            }
            continue;
        }
        let (a, b) = ((-half - q) / w, (half - q) / w);
        enter = enter.max(a.min(b));
        exit = exit.min(a.max(b));
    }
    (enter <= exit).then_some(enter)
}

/// The first `t >= 0` at which `q + w t` lies within `radius` of the origin.
fn enters_circle(q: Vec2, w: Vec2, radius: f32) -> Option<f32> {
    let c = q.length_squared() - radius * radius;
    if c <= 0.0 {
        return Some(0.0);
    }
    let a = w.length_squared();
    let b = q.dot(w);
    // Moving away, or never within the radius.
    if b >= 0.0 || a < 1e-12 || b * b < a * c {
        return None;
    }
    Some((-b - (b * b - a * c).sqrt()) / a)
}

/// Most headings per speed (`task.contact_rays`' range).
pub const MAX_RAYS: usize = 64;

/// The rays' headings and speeds, and how far ahead they look.
#[derive(Debug, Clone, Copy)]
pub struct ContactRays {
    /// Headings per speed, evenly spaced from straight ahead towards the left.
    pub rays: usize,
    pub speeds: [f32; 2],
    pub horizon_s: f32,
    pub radius: f32,
}

impl ContactRays {
    /// The rays `task` asks for, around a character of its `character_radius_m`.
    pub fn of(task: &crate::tasks::TaskConfig) -> ContactRays {
        ContactRays {
            rays: task.contact_rays,
            speeds: task.contact_speeds_m_s,
            horizon_s: task.contact_horizon_s,
            radius: task.character_radius_m,
        }
    }

    /// How far (m) the fastest ray walks within the horizon; 0 with no rays.
    pub fn walk_m(&self) -> f32 {
        if self.is_empty() {
            return 0.0;
        }
        self.speeds.iter().fold(0.0f32, |a, &s| a.max(s)) * self.horizon_s
    }

    /// Numbers written by [`Self::observe`].
    pub fn len(&self) -> usize {
        self.rays * self.speeds.len()
    }

    pub fn is_empty(&self) -> bool {
        self.rays == 0
    }

    /// The time to contact over the horizon, in [0, 1] (1: free for the whole horizon), of
    /// each speed's rays in turn, ray `k` at `k / rays` of a turn left of `forward`, for a
    /// character at `at`.
    pub fn observe(&self, boxes: &[MovingBox], at: Vec2, forward: Vec2, out: &mut [f32]) {
        out.fill(1.0);
        let left = left_of(forward);
        let walk = self.walk_m();
        let mut headings = [Vec2::ZERO; MAX_RAYS];
        for (k, heading) in headings.iter_mut().take(self.rays).enumerate() {
            let angle = k as f32 / self.rays as f32 * std::f32::consts::TAU;
            *heading = forward * angle.cos() + left * angle.sin();
        }
        for b in boxes {
            // Cheap rejection: out of reach of the fastest ray within the horizon.
            let reach =
                b.bounding_radius() + self.radius + walk + b.velocity.length() * self.horizon_s;
            if b.center.distance_squared(at) > reach * reach {
                continue;
            }
            for (s, &speed) in self.speeds.iter().enumerate() {
                for (k, &heading) in headings.iter().take(self.rays).enumerate() {
                    let slot = &mut out[s * self.rays + k];
                    if let Some(t) =
                        time_to_contact(b, at, heading * speed, self.radius, self.horizon_s)
                    {
                        *slot = slot.min(t / self.horizon_s);
                    }
                }
            }
        }
    }

    /// Mirrors [`Self::observe`]'s output left to right: ray `k` becomes ray `rays - k`.
    pub fn mirror(&self, out: &mut [f32]) {
        if self.rays == 0 {
            return;
        }
        for block in out.chunks_mut(self.rays) {
            block[1..].reverse();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wall(center: Vec2, axis: Vec2, velocity: Vec2) -> MovingBox {
        MovingBox {
            center,
            axis,
            half_extents: Vec2::new(2.0, 0.1),
            velocity,
        }
    }

    #[test]
    fn a_box_walked_into_is_touched_when_the_circle_reaches_it() {
        let b = wall(Vec2::new(0.0, 3.0), Vec2::X, Vec2::ZERO);
        // 3 - 0.1 - 0.3 = 2.6 m at 2 m/s.
        let t = time_to_contact(&b, Vec2::ZERO, Vec2::new(0.0, 2.0), 0.3, 5.0).unwrap();
        assert!((t - 1.3).abs() < 1e-5, "{t}");
        // Too far for the horizon, walking away, or passing beside it: no contact.
        assert_eq!(time_to_contact(&b, Vec2::ZERO, Vec2::Y, 0.3, 2.0), None);
        assert_eq!(time_to_contact(&b, Vec2::ZERO, -Vec2::Y, 0.3, 5.0), None);
        let beside = Vec2::new(3.0, 0.0);
        assert_eq!(time_to_contact(&b, beside, Vec2::Y, 0.3, 10.0), None);
    }

    #[test]
    fn a_moving_box_is_met_where_it_will_be() {
        // The wall comes towards a standing circle at 0.5 m/s: 2.6 m in 5.2 s.
        let b = wall(Vec2::new(0.0, 3.0), Vec2::X, Vec2::new(0.0, -0.5));
        let t = time_to_contact(&b, Vec2::ZERO, Vec2::ZERO, 0.3, 10.0).unwrap();
        assert!((t - 5.2).abs() < 1e-4, "{t}");
        // Touching now is contact at 0.
        let t = time_to_contact(&b, Vec2::new(0.0, 2.65), Vec2::ZERO, 0.3, 1.0);
        assert_eq!(t, Some(0.0));
    }

    #[test]
    fn a_corner_is_rounded_by_the_radius() {
        // Walking diagonally past the wall's end (the corner at (2, 0.1)) on lines x + z = c:
        // the corner's circle reaches c = 2.1 + 0.3 sqrt 2 = 2.52, the rectangle grown by the
        // radius on both axes would reach 2.7. So c = 2.6 misses, c = 2.4 touches.
        let b = wall(Vec2::ZERO, Vec2::X, Vec2::ZERO);
        let run = Vec2::new(-1.0, 1.0).normalize();
        assert_eq!(
            time_to_contact(&b, Vec2::new(4.6, -2.0), run, 0.3, 10.0),
            None
        );
        assert!(time_to_contact(&b, Vec2::new(4.4, -2.0), run, 0.3, 10.0).is_some());
    }

    #[test]
    fn mirrored_boxes_give_the_mirrored_rays() {
        let rays = ContactRays {
            rays: 8,
            speeds: [1.3, 3.0],
            horizon_s: 2.0,
            radius: 0.3,
        };
        let boxes = [
            wall(
                Vec2::new(1.0, 2.0),
                Vec2::new(0.6, 0.8),
                Vec2::new(0.2, -0.1),
            ),
            wall(Vec2::new(-2.0, 0.5), Vec2::Y, Vec2::new(0.3, 0.0)),
        ];
        let mirrored: Vec<MovingBox> = boxes
            .iter()
            .map(|b| MovingBox {
                center: b.center * Vec2::new(-1.0, 1.0),
                axis: b.axis * Vec2::new(-1.0, 1.0),
                velocity: b.velocity * Vec2::new(-1.0, 1.0),
                ..*b
            })
            .collect();
        // x is the character's left here (forward +z, left +x, as `left_of(Y)` gives).
        assert_eq!(left_of(Vec2::Y), Vec2::new(1.0, 0.0));
        let (mut seen, mut seen_mirrored) = ([0f32; 16], [0f32; 16]);
        rays.observe(&boxes, Vec2::ZERO, Vec2::Y, &mut seen);
        rays.observe(&mirrored, Vec2::ZERO, Vec2::Y, &mut seen_mirrored);
        assert!(seen.iter().any(|&t| t < 1.0), "{seen:?}");
        rays.mirror(&mut seen);
        for (a, b) in seen.iter().zip(&seen_mirrored) {
            assert!((a - b).abs() < 1e-5, "{seen:?} vs {seen_mirrored:?}");
        }
    }
}
