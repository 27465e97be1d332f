//! Moving boxes on the ground plane: geometry, motion, collision, the character's sensor grid
//! and the connectivity check that keeps start and goal from being walled off.
//!
//! Everything is 2-D on the ground: a point `(x, z)` is a [`Vec2`] with `x` in `.x` and `z` in `.y`.

use glam::Vec2;

/// How the boxes move between frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BoxMotion {
    /// As in training: bouncing off the area's edge around the episode's start
    /// (`ObstacleEnv::origin`) and, with `task.boxes_yield`, off the character (what
    /// `mmrl eval` plays).
    AsTrained,
    /// In straight lines at their velocities, through the edge and the character: boxes a
    /// game owns and hands in.
    Straight,
}

/// How the task moves its boxes each frame: what the task plays, and what a planner that
/// foresees them must play too.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxRules {
    pub motion: BoxMotion,
    /// The boxes' area ([`BoxMotion::AsTrained`]: they bounce at its edge).
    pub origin: Vec2,
    pub half_area: f32,
    /// Boxes bounce off the character (`task.boxes_yield`; [`BoxMotion::AsTrained`] only).
    pub yields: bool,
    /// The character's radius (m), as the task judges a contact.
    pub radius: f32,
}

impl BoxRules {
    /// Moves `b` by one frame of `dt` s, the character's circle at `at`.
    #[inline]
    pub fn advance(&self, b: &mut MovingBox, dt: f32, at: Vec2) {
        match self.motion {
            BoxMotion::Straight => b.drift(dt),
            BoxMotion::AsTrained if self.yields => {
                b.advance_yielding(dt, self.origin, self.half_area, at, self.radius)
            }
            BoxMotion::AsTrained => b.advance(dt, self.origin, self.half_area),
        }
    }
}

/// An oriented rectangle moving at constant velocity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MovingBox {
    pub center: Vec2,
    /// Unit vector along the box's length.
    pub axis: Vec2,
    /// Half the length (along `axis`) and half the width.
    pub half_extents: Vec2,
    pub velocity: Vec2,
}

impl MovingBox {
    /// `p` in the box's own frame (x along the length).
    #[inline]
    fn local(&self, p: Vec2) -> Vec2 {
        let d = p - self.center;
        Vec2::new(d.dot(self.axis), d.perp_dot(self.axis))
    }

    /// Whether the point lies inside the box.
    #[inline]
    pub fn contains(&self, p: Vec2) -> bool {
        let l = self.local(p);
        l.x.abs() <= self.half_extents.x && l.y.abs() <= self.half_extents.y
    }

    /// Distance from `p` to the box (0 inside).
    #[inline]
    pub fn distance(&self, p: Vec2) -> f32 {
        let l = self.local(p).abs() - self.half_extents;
        l.max(Vec2::ZERO).length()
    }

    /// The point of the box nearest to `p` (`p` itself inside).
    #[inline]
    pub fn closest_point(&self, p: Vec2) -> Vec2 {
        let l = self.local(p).clamp(-self.half_extents, self.half_extents);
        self.center + self.axis * l.x - self.axis.perp() * l.y
    }

    /// Whether a circle touches the box.
    #[inline]
    pub fn touches_circle(&self, center: Vec2, radius: f32) -> bool {
        self.distance(center) < radius
    }

    /// Whether the box overlaps the square of half-side `half` centred at `center` with sides
    /// along the unit vectors `u` and `v` (separating-axis test on the four edge directions).
    #[inline]
    pub fn overlaps_square(&self, center: Vec2, u: Vec2, v: Vec2, half: f32) -> bool {
        let d = center - self.center;
        let side = self.axis.perp();
        [self.axis, side, u, v].iter().all(|&n| {
            let box_extent = self.half_extents.x * self.axis.dot(n).abs()
                + self.half_extents.y * side.dot(n).abs();
            let square_extent = half * (u.dot(n).abs() + v.dot(n).abs());
            d.dot(n).abs() < box_extent + square_extent
        })
    }

    /// Radius of the circle around the center that holds the whole box.
    #[inline]
    pub fn bounding_radius(&self) -> f32 {
        self.half_extents.length()
    }

    /// Moves for `dt` seconds in a straight line.
    #[inline]
    pub fn drift(&mut self, dt: f32) {
        self.center += self.velocity * dt;
    }

    /// Moves for `dt` seconds, bouncing off the walls of the square `[-half_area, half_area]^2`
    /// (around `origin`) when the center crosses them.
    pub fn advance(&mut self, dt: f32, origin: Vec2, half_area: f32) {
        self.drift(dt);
        let rel = self.center - origin;
        if rel.x.abs() > half_area {
            self.velocity.x = -self.velocity.x.abs() * rel.x.signum();
            self.center.x = origin.x + half_area * rel.x.signum();
        }
        if rel.y.abs() > half_area {
            self.velocity.y = -self.velocity.y.abs() * rel.y.signum();
            self.center.y = origin.y + half_area * rel.y.signum();
        }
    }
}

impl MovingBox {
    /// [`Self::advance`], with the character's circle (`center`, `radius`) as a solid body: a
    /// move that would make the box touch the circle, when it did not touch it before, is
    /// undone and the box's velocity reversed, as at the area's edge (which it may meet in the
    /// same move: the reversed velocity leaves both). A box that touches the circle after
    /// this was walked into by the character.
    pub fn advance_yielding(
        &mut self,
        dt: f32,
        origin: Vec2,
        half_area: f32,
        center: Vec2,
        radius: f32,
    ) {
        let before = *self;
        self.advance(dt, origin, half_area);
        if self.touches_circle(center, radius) && !before.touches_circle(center, radius) {
            self.center = before.center;
            self.velocity = -before.velocity;
        }
    }
}

/// Samples per side of a cell of a [`SensorGrid`] with `coverage`.
pub const COVERAGE_SAMPLES: usize = 4;
const SAMPLE_BITS: u32 = (1 << (COVERAGE_SAMPLES * COVERAGE_SAMPLES)) - 1;
const OVERLAP_BIT: u32 = 1 << (COVERAGE_SAMPLES * COVERAGE_SAMPLES);

/// The character's view of the boxes: `cells x cells` occupancy over a square of `size` metres
/// centred on the character, in its frame (rows run forward along +z, columns along +x).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorGrid {
    pub cells: usize,
    pub size: f32,
    /// Each cell holds the fraction of it the boxes cover, measured on [`COVERAGE_SAMPLES`]²
    /// points, and at least one sample's worth where a box overlaps it at all: where in the
    /// cell an edge lies, which a binary cell leaves to within its width. `false`: 1 for any
    /// overlap.
    pub coverage: bool,
}

impl SensorGrid {
    /// Centre of cell `(row, col)` in the character frame.
    #[inline]
    pub fn cell_center(&self, row: usize, col: usize) -> Vec2 {
        let cell = self.size / self.cells as f32;
        Vec2::new(
            (col as f32 + 0.5) * cell - self.size / 2.0,
            (row as f32 + 0.5) * cell - self.size / 2.0,
        )
    }

    /// Writes 1 for cells that overlap a box, else 0 (with `coverage`, the covered fraction),
    /// for a character at `position` whose facing turns +z into `forward` (unit, world).
    /// Overlap, not "the cell's centre is inside", so a wall thinner than a cell is never
    /// missed. The boxes are taken where their velocity puts them `ahead_s` seconds from now
    /// (0: where they are; bounces are not foreseen).
    pub fn rasterize(
        &self,
        boxes: &[MovingBox],
        ahead_s: f32,
        position: Vec2,
        forward: Vec2,
        out: &mut [f32],
    ) {
        out[..self.cells * self.cells].fill(0.0);
        let left = left_of(forward);
        let half_cell = 0.5 * self.size / self.cells as f32;
        // Coverage: where each sample sits from its cell's centre (world axes).
        let step = 2.0 * half_cell / COVERAGE_SAMPLES as f32;
        let samples: [Vec2; COVERAGE_SAMPLES * COVERAGE_SAMPLES] = std::array::from_fn(|k| {
            let x = ((k % COVERAGE_SAMPLES) as f32 + 0.5) * step - half_cell;
            let z = ((k / COVERAGE_SAMPLES) as f32 + 0.5) * step - half_cell;
            left * x + forward * z
        });
        for b in boxes {
            let b = MovingBox {
                center: b.center + b.velocity * ahead_s,
                ..*b
            };
            self.for_each_overlapped_cell(&b, position, forward, |i, world| {
                let cell = &mut out[i];
                if !self.coverage {
                    *cell = 1.0;
                    return;
                }
                // Bit k of the samples (row-major, k < 16) for each sample inside the box,
                // and bit 16 for "overlapped".
                let mut bits = *cell as u32 | OVERLAP_BIT;
                for (k, &offset) in samples.iter().enumerate() {
                    if b.contains(world + offset) {
                        bits |= 1 << k;
                    }
                }
                *cell = bits as f32;
            });
        }
        if self.coverage {
            let samples = (COVERAGE_SAMPLES * COVERAGE_SAMPLES) as f32;
            for c in &mut out[..self.cells * self.cells] {
                // While rasterizing, a cell held its covered samples' bits (exact in an f32).
                let bits = *c as u32;
                *c = if bits == 0 {
                    0.0
                } else {
                    ((bits & SAMPLE_BITS).count_ones() as f32).max(1.0) / samples
                };
            }
        }
    }
}

impl SensorGrid {
    /// Writes each cell's box velocity in the character's frame (m/s; x left, z forward):
    /// `out[..cells²]` the x part, `out[cells²..]` the z part, 0 where no box overlaps the
    /// cell, the fastest box's where several do (the boxes now, as [`Self::rasterize`] with
    /// `ahead_s` 0). The velocity channels of DeepLoco's high-level controller: what a
    /// second occupancy grid shows only to within a cell.
    pub fn rasterize_velocity(
        &self,
        boxes: &[MovingBox],
        position: Vec2,
        forward: Vec2,
        out: &mut [f32],
    ) {
        let n = self.cells * self.cells;
        out[..2 * n].fill(0.0);
        let left = left_of(forward);
        for b in boxes {
            let local = Vec2::new(b.velocity.dot(left), b.velocity.dot(forward));
            self.for_each_overlapped_cell(b, position, forward, |i, _| {
                if local.length_squared() > out[i] * out[i] + out[n + i] * out[n + i] {
                    (out[i], out[n + i]) = (local.x, local.y);
                }
            });
        }
    }

    /// Calls `visit(index, world centre)` for every cell that box `b` overlaps, for a character
    /// at `position` facing `forward`; a box beyond the grid's reach is skipped whole.
    fn for_each_overlapped_cell(
        &self,
        b: &MovingBox,
        position: Vec2,
        forward: Vec2,
        mut visit: impl FnMut(usize, Vec2),
    ) {
        let reach = self.size * std::f32::consts::FRAC_1_SQRT_2;
        if b.center.distance(position) > reach + b.bounding_radius() {
            return;
        }
        let left = left_of(forward);
        let half_cell = 0.5 * self.size / self.cells as f32;
        for row in 0..self.cells {
            for col in 0..self.cells {
                let c = self.cell_center(row, col);
                let world = position + left * c.x + forward * c.y;
                if b.overlaps_square(world, left, forward, half_cell) {
                    visit(row * self.cells + col, world);
                }
            }
        }
    }
}

/// The character frame's +x for a facing `forward` (its +z): left of forward, i.e. forward
/// turned by -90 degrees.
#[inline]
pub(crate) fn left_of(forward: Vec2) -> Vec2 {
    Vec2::new(forward.y, -forward.x)
}

/// A still box of `length` x `width` centred at `center`, its length along `angle` (tests).
#[cfg(test)]
pub(crate) fn still_box(center: Vec2, angle: f32, length: f32, width: f32) -> MovingBox {
    MovingBox {
        center,
        axis: Vec2::from_angle(angle),
        half_extents: Vec2::new(length / 2.0, width / 2.0),
        velocity: Vec2::ZERO,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::tasks::obstacles::boxes::still_box as unit_box;

    #[test]
    fn circle_box_collision_matches_hand_computed_cases() {
        // A 4 x 1 box along x at the origin.
        let b = unit_box(Vec2::ZERO, 0.0, 4.0, 1.0);
        assert!(b.touches_circle(Vec2::new(0.0, 0.7), 0.3)); // 0.2 from the long side
        assert!(!b.touches_circle(Vec2::new(0.0, 0.85), 0.3)); // 0.35 away
        assert!(b.touches_circle(Vec2::new(2.2, 0.0), 0.3)); // 0.2 from the end
                                                             // Corner (2, 0.5): a point at (2.2, 0.7) is 0.283 from it.
        assert!(b.touches_circle(Vec2::new(2.2, 0.7), 0.3));
        assert!(!b.touches_circle(Vec2::new(2.2, 0.7), 0.28));
        // Rotated 90 degrees: the long side now runs along z.
        let r = unit_box(Vec2::ZERO, std::f32::consts::FRAC_PI_2, 4.0, 1.0);
        assert!(r.touches_circle(Vec2::new(0.0, 2.2), 0.3));
        assert!(!r.touches_circle(Vec2::new(2.2, 0.0), 0.3));
        assert!((r.distance(Vec2::new(1.5, 0.0)) - 1.0).abs() < 1e-6);
        // The nearest points: on the long side, at a corner, the point itself inside.
        let near = |b: &MovingBox, p: Vec2, want: Vec2| {
            let got = b.closest_point(p);
            assert!(got.distance(want) < 1e-6, "{p} -> {got}, want {want}");
        };
        near(&b, Vec2::new(0.0, 0.7), Vec2::new(0.0, 0.5));
        near(&b, Vec2::new(2.2, -0.7), Vec2::new(2.0, -0.5));
        near(&b, Vec2::new(1.0, 0.2), Vec2::new(1.0, 0.2));
        near(&r, Vec2::new(1.5, 0.0), Vec2::new(0.5, 0.0));
        near(&r, Vec2::new(-1.0, 3.0), Vec2::new(-0.5, 2.0));
    }

    #[test]
    fn boxes_bounce_at_the_area_edge() {
        let mut b = unit_box(Vec2::new(19.9, 0.0), 0.0, 2.0, 1.0);
        b.velocity = Vec2::new(0.4, -0.3);
        b.advance(1.0, Vec2::ZERO, 20.0);
        assert_eq!(b.center.x, 20.0);
        assert!((b.velocity - Vec2::new(-0.4, -0.3)).length() < 1e-6);
        b.advance(1.0, Vec2::ZERO, 20.0);
        assert!((b.center - Vec2::new(19.6, -0.6)).length() < 1e-5);
        // The far wall too.
        let mut c = unit_box(Vec2::new(0.0, -19.95), 0.0, 2.0, 1.0);
        c.velocity = Vec2::new(0.0, -0.5);
        c.advance(0.2, Vec2::ZERO, 20.0);
        assert!(c.velocity.y > 0.0 && c.center.y == -20.0);
    }

    #[test]
    fn a_box_bounces_off_the_character_and_the_edge_in_the_same_frame() {
        let radius = 0.3;
        // Moving right into the edge at x = 20 and down at a character 0.35 m below it.
        let start = unit_box(Vec2::new(19.95, 0.0), 0.0, 1.0, 0.2);
        let moving = MovingBox {
            velocity: Vec2::new(0.5, -0.5),
            ..start
        };
        let character = Vec2::new(19.5, -0.45);
        assert!(!moving.touches_circle(character, radius));
        let mut b = moving;
        b.advance_yielding(0.2, Vec2::ZERO, 20.0, character, radius);
        assert_eq!(b.center, start.center, "stays where it was");
        assert_eq!(b.velocity, Vec2::new(-0.5, 0.5), "away from both");
        // Then it moves away from both.
        b.advance_yielding(0.2, Vec2::ZERO, 20.0, character, radius);
        assert!(b.center.x < 19.95 && b.distance(character) > 0.35 - 1e-6);
        // Off the edge alone, with the character clear: as `advance`.
        let mut edge_only = moving;
        let mut plain = moving;
        edge_only.advance_yielding(0.2, Vec2::ZERO, 20.0, Vec2::new(0.0, -5.0), radius);
        plain.advance(0.2, Vec2::ZERO, 20.0);
        assert_eq!(edge_only, plain);
        // A box the character already touches (it walked into it) moves on.
        let mut touched = moving;
        touched.advance_yielding(0.2, Vec2::ZERO, 20.0, Vec2::new(19.5, -0.2), radius);
        assert_eq!(touched, plain);
    }

    /// The 16 x 16 sensor over 6 m, and two walls across the path of a character at the
    /// origin facing +x (world). Rows are 0.375 m: row r covers [0.375 r - 3, 0.375 (r + 1) - 3].
    /// The wall spans [1.85, 2.35] m ahead, so rows 12 [1.5, 1.875], 13 [1.875, 2.25] and 14
    /// [2.25, 2.625] overlap it, in every column. The 10 cm wall spans [-1.1, -1.0]: inside
    /// row 5 [-1.125, -0.75] but clear of its centre (-0.9375), which a centre-sampling grid
    /// would miss.
    fn grid_and_walls() -> (SensorGrid, MovingBox, MovingBox) {
        let grid = SensorGrid {
            cells: 16,
            size: 6.0,
            coverage: false,
        };
        let across = std::f32::consts::FRAC_PI_2;
        let wall = unit_box(Vec2::new(2.1, 0.0), across, 10.0, 0.5);
        let thin = unit_box(Vec2::new(-1.05, 0.0), across, 10.0, 0.1);
        (grid, wall, thin)
    }

    /// Every cell of each row of the 16 x 16 `cells` holds `expected(row)`.
    fn assert_rows(cells: &[f32], expected: impl Fn(usize) -> f32) {
        for row in 0..16 {
            for col in 0..16 {
                assert_eq!(cells[row * 16 + col], expected(row), "row {row} col {col}");
            }
        }
    }

    #[test]
    fn the_sensor_grid_sees_in_the_character_frame() {
        let (grid, wall, thin) = grid_and_walls();
        let mut cells = vec![0.0; 256];
        grid.rasterize(&[wall, thin], 0.0, Vec2::ZERO, Vec2::X, &mut cells);
        assert_rows(&cells, |row| {
            if (12..=14).contains(&row) || row == 5 {
                1.0
            } else {
                0.0
            }
        });
        // Looking 1 s ahead: a wall at 1.6 m moving away at 0.5 m/s shows where the first wall is.
        let moving = MovingBox {
            velocity: Vec2::new(0.5, 0.0),
            ..unit_box(Vec2::new(1.6, 0.0), std::f32::consts::FRAC_PI_2, 10.0, 0.5)
        };
        let mut ahead = vec![0.0; 256];
        grid.rasterize(&[moving], 1.0, Vec2::ZERO, Vec2::X, &mut ahead);
        grid.rasterize(&[wall], 0.0, Vec2::ZERO, Vec2::X, &mut cells);
        assert_eq!(ahead, cells);
        // A box on the character's left (+x in its frame) when facing +z in the world:
        // left of +z is +x in the world. It spans x in [1.5, 2.5] (columns 12-14) and z in
        // [-0.5, 0.5] (rows 6-9); column 11 only touches it.
        let side = unit_box(Vec2::new(2.0, 0.0), 0.0, 1.0, 1.0);
        grid.rasterize(&[side], 0.0, Vec2::ZERO, Vec2::Y, &mut cells);
        let occupied: Vec<(usize, usize)> = (0..256)
            .filter(|&i| cells[i] > 0.0)
            .map(|i| (i / 16, i % 16))
            .collect();
        let expected: Vec<(usize, usize)> = (6..=9)
            .flat_map(|row| (12..=14).map(move |col| (row, col)))
            .collect();
        assert_eq!(occupied, expected);
    }

    #[test]
    fn the_velocity_grid_holds_each_cell_s_box_velocity_in_the_character_frame() {
        let (grid, wall, _) = grid_and_walls();
        // The wall ahead of a character facing +x (world), moving along +z (world): to the
        // character's right, -x in its frame. A slower box overlapping the same cells loses.
        let moving = MovingBox {
            velocity: Vec2::new(0.1, 0.4),
            ..wall
        };
        let slow = MovingBox {
            velocity: Vec2::new(0.0, 0.1),
            ..wall
        };
        let mut velocity = vec![0.0; 512];
        grid.rasterize_velocity(&[slow, moving], Vec2::ZERO, Vec2::X, &mut velocity);
        let mut cells = vec![0.0; 256];
        grid.rasterize(&[wall], 0.0, Vec2::ZERO, Vec2::X, &mut cells);
        for i in 0..256 {
            let want = if cells[i] > 0.0 {
                (-0.4, 0.1)
            } else {
                (0.0, 0.0)
            };
            assert_eq!((velocity[i], velocity[256 + i]), want, "cell {i}");
        }
    }

    #[test]
    fn the_coverage_grid_holds_the_covered_fraction_of_each_cell() {
        // Samples sit at 1/8, 3/8, 5/8, 7/8 of a 0.375 m cell. The wall over [1.85, 2.35] m
        // ahead: row 12 [1.5, 1.875] is touched but holds no sample (its last is at 1.828):
        // one sample's worth, 1/16; row 13 is covered; row 14 [2.25, 2.625] holds one row of
        // samples (2.297): 4/16. The 10 cm wall over [-1.1, -1.0] holds row 5's first row of
        // samples (-1.078): 4/16.
        let (binary_grid, wall, thin) = grid_and_walls();
        let grid = SensorGrid {
            coverage: true,
            ..binary_grid
        };
        let mut cells = vec![0.0; 256];
        grid.rasterize(&[wall, thin], 0.0, Vec2::ZERO, Vec2::X, &mut cells);
        assert_rows(&cells, |row| match row {
            12 => 1.0 / 16.0,
            13 => 1.0,
            14 | 5 => 0.25,
            _ => 0.0,
        });
        // Two boxes in one cell count their union once: the same wall twice changes nothing.
        let mut twice = vec![0.0; 256];
        grid.rasterize(&[wall, wall, thin], 0.0, Vec2::ZERO, Vec2::X, &mut twice);
        assert_eq!(twice, cells);
        // Occupied exactly where the binary grid says so.
        let mut binary = vec![0.0; 256];
        binary_grid.rasterize(&[wall, thin], 0.0, Vec2::ZERO, Vec2::X, &mut binary);
        let occupied = |g: &[f32]| g.iter().map(|&c| c > 0.0).collect::<Vec<_>>();
        assert_eq!(occupied(&cells), occupied(&binary));
    }
}
