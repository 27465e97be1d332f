//! A way to follow as a polyline on the ground, and what a policy sees of it: points at fixed
//! spacings along it, in the character's frame.
//!
//! The obstacle task's route (the shortest way to the goal around the boxes, traced by
//! [`crate::tasks::obstacles::path_field::PathField::trace_route`]) is one; a path a user draws is
//! another. Both reach the policy through [`observe_ahead`].
//!
//! ```
//! use glam::{Quat, Vec2, Vec3};
//! use mmrl::tasks::route::{observe_ahead, Polyline};
//!
//! // An L: 2 m along +z, then 2 m along +x.
//! let mut way = Polyline::default();
//! for p in [Vec2::ZERO, Vec2::new(0.0, 2.0), Vec2::new(2.0, 2.0)] {
//!     way.push(p);
//! }
//! assert_eq!(way.length(), 4.0);
//! assert_eq!(way.point_at(3.0), Vec2::new(1.0, 2.0));
//!
//! // A character at the start facing +z sees the points 1, 2, 3 m along: ahead, then left.
//! let mut seen = [0.0; 6];
//! observe_ahead(&way, 0.0, 1.0, Vec3::ZERO, Quat::IDENTITY, &mut seen);
//! assert_eq!(seen, [0.0, 1.0, 0.0, 2.0, 1.0, 2.0]);
//! ```

use glam::{Quat, Vec2, Vec3};

/// Points on the ground (x, z), joined by straight segments, with the arc length at each.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Polyline {
    points: Vec<Vec2>,
    /// Arc length (m) from the first point to each point.
    arc: Vec<f32>,
}

impl Polyline {
    /// An empty polyline with room for `capacity` points (pushing up to that many does not
    /// allocate).
    pub fn with_capacity(capacity: usize) -> Self {
        Self {
            points: Vec::with_capacity(capacity),
            arc: Vec::with_capacity(capacity),
        }
    }

    /// Forgets every point, keeping the buffers.
    pub fn clear(&mut self) {
        self.points.clear();
        self.arc.clear();
    }

    /// Appends `p` (a point on the last one adds nothing).
    pub fn push(&mut self, p: Vec2) {
        let arc = match (self.points.last(), self.arc.last()) {
            (Some(&last), _) if last == p => return,
            (Some(&last), Some(&s)) => s + last.distance(p),
            _ => 0.0,
        };
        self.points.push(p);
        self.arc.push(arc);
    }

    pub fn points(&self) -> &[Vec2] {
        &self.points
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Length (m) from the first point to the last.
    pub fn length(&self) -> f32 {
        self.arc.last().copied().unwrap_or(0.0)
    }

    /// The point `s` metres along, clamped to the ends (the origin when empty).
    pub fn point_at(&self, s: f32) -> Vec2 {
        let Some(&last) = self.points.last() else {
            return Vec2::ZERO;
        };
        if s <= 0.0 {
            return self.points[0];
        }
        // The first point at least `s` along; the segment ending there holds `s`.
        let k = self.arc.partition_point(|&a| a < s);
        if k >= self.points.len() {
            return last;
        }
        let (a0, a1) = (self.arc[k - 1], self.arc[k]);
        let t = (s - a0) / (a1 - a0);
        self.points[k - 1].lerp(self.points[k], t)
    }

    /// The unit direction of the way at `s` metres along: of the segment that holds `s`
    /// (clamped to the ends; +z for fewer than two points).
    pub fn direction_at(&self, s: f32) -> Vec2 {
        if self.points.len() < 2 {
            return Vec2::Y;
        }
        let k = self
            .arc
            .partition_point(|&a| a < s)
            .clamp(1, self.points.len() - 1);
        (self.points[k] - self.points[k - 1]).normalize_or(Vec2::Y)
    }

    /// The same way with a point every `spacing` metres along it (and its last point): a
    /// drawn path's uneven points made even, so that turns can be measured over a fixed arc.
    pub fn resampled(&self, spacing: f32) -> Polyline {
        let n = (self.length() / spacing).ceil() as usize;
        let mut even = Polyline::with_capacity(n + 1);
        for k in 0..n {
            even.push(self.point_at(k as f32 * spacing));
        }
        if let Some(&last) = self.points.last() {
            even.push(last);
        }
        even
    }

    /// The point of the way nearest `p` among those from `from` to `from + window` metres
    /// along: its arc length and its distance from `p`. Searching forward only from where the
    /// character was, a way that crosses itself (a figure-8) cannot be short-cut at the
    /// crossing.
    pub fn project_forward(&self, p: Vec2, from: f32, window: f32) -> (f32, f32) {
        let to = from + window;
        let mut best = (from, self.point_at(from).distance(p));
        let first = self.arc.partition_point(|&a| a <= from).max(1);
        for k in first..self.points.len() {
            let (a0, a1) = (self.arc[k - 1], self.arc[k]);
            if a0 > to {
                break;
            }
            let (q0, q1) = (self.points[k - 1], self.points[k]);
            let along = (p - q0).dot(q1 - q0) / (a1 - a0);
            let s = (a0 + along).clamp(from.max(a0), to.min(a1));
            let d = q0.lerp(q1, (s - a0) / (a1 - a0)).distance(p);
            if d < best.1 {
                best = (s, d);
            }
        }
        best
    }
}

/// Writes `out.len() / 2` points of `way`, `spacing` metres apart from `from + spacing` on
/// (clamped to its end), as (x, z) in the frame of a character at `root_position` turned by
/// `root_rotation` (x left, z forward, as the goal task's goal).
pub fn observe_ahead(
    way: &Polyline,
    from: f32,
    spacing: f32,
    root_position: Vec3,
    root_rotation: Quat,
    out: &mut [f32],
) {
    let to_root = root_rotation.inverse();
    for (k, xz) in out.chunks_exact_mut(2).enumerate() {
        let p = way.point_at(from + (k + 1) as f32 * spacing);
        let local = to_root * (Vec3::new(p.x, 0.0, p.y) - root_position);
        xz.copy_from_slice(&[local.x, local.z]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_along_are_clamped_to_the_ends() {
        let mut way = Polyline::default();
        assert_eq!(way.point_at(1.0), Vec2::ZERO);
        way.push(Vec2::new(1.0, 1.0));
        assert_eq!(way.point_at(5.0), Vec2::new(1.0, 1.0));
        way.push(Vec2::new(1.0, 1.0));
        way.push(Vec2::new(4.0, 5.0));
        assert_eq!(way.points().len(), 2, "a repeated point adds nothing");
        assert_eq!(way.length(), 5.0);
        assert_eq!(way.point_at(-1.0), Vec2::new(1.0, 1.0));
        assert_eq!(way.point_at(2.5), Vec2::new(2.5, 3.0));
        assert_eq!(way.point_at(9.0), Vec2::new(4.0, 5.0));
    }

    #[test]
    fn projection_searches_forward_only() {
        // A hairpin: 4 m up +z, then back down 1 m to the right.
        let mut way = Polyline::default();
        for p in [
            Vec2::ZERO,
            Vec2::new(0.0, 4.0),
            Vec2::new(1.0, 4.0),
            Vec2::new(1.0, 0.0),
        ] {
            way.push(p);
        }
        let beside_the_way_back = Vec2::new(0.9, 1.0);
        let (s, d) = way.project_forward(beside_the_way_back, 0.0, 2.0);
        assert!((s - 1.0).abs() < 1e-5 && (d - 0.9).abs() < 1e-5, "{s} {d}");
        let (s, d) = way.project_forward(beside_the_way_back, 0.0, 10.0);
        assert!((s - 8.0).abs() < 1e-5 && (d - 0.1).abs() < 1e-5, "{s} {d}");
        let (s, _) = way.project_forward(Vec2::new(0.0, -3.0), 2.0, 3.0);
        assert_eq!(s, 2.0, "never behind where the search starts");
        assert_eq!(way.direction_at(4.5), Vec2::X);
        let even = way.resampled(0.5);
        assert_eq!(even.points().len(), 19);
        assert!((even.length() - 9.0).abs() < 1e-5);
    }

    #[test]
    fn observed_points_turn_with_the_character() {
        let mut way = Polyline::default();
        way.push(Vec2::new(1.0, 0.0));
        way.push(Vec2::new(5.0, 0.0));
        // At (1, 0) facing +x (yaw +90 degrees about y): the way runs straight ahead.
        let turn = Quat::from_rotation_y(std::f32::consts::FRAC_PI_2);
        let mut seen = [0.0; 4];
        observe_ahead(&way, 0.0, 2.0, Vec3::new(1.0, 0.0, 0.0), turn, &mut seen);
        for (got, want) in seen.iter().zip([0.0, 2.0, 0.0, 4.0]) {
            assert!((got - want).abs() < 1e-5, "{seen:?}");
        }
    }
}
