//! Shortest-path distances to the goal around the boxes (as they stand), on a ground grid.
//!
//! The obstacle task's progress reward measures progress along this path rather than in a
//! straight line: with walls up to 10 m long, straight-line progress rewards pushing into a
//! wall that stands between the character and the goal, and punishes going around it.
//!
//! ```
//! use glam::Vec2;
//! use mmrl::tasks::boxes::MovingBox;
//! use mmrl::tasks::path_field::PathField;
//!
//! // A 4 m wall between the character at (0, -2) and the goal at (0, 2).
//! let wall = MovingBox {
//!     center: Vec2::ZERO,
//!     axis: Vec2::X,
//!     half_extents: Vec2::new(2.0, 0.1),
//!     velocity: Vec2::ZERO,
//! };
//! let mut field = PathField::new(Vec2::ZERO, 5.0, 0.25);
//! let (start, goal) = (Vec2::new(0.0, -2.0), Vec2::new(0.0, 2.0));
//! field.compute(&[wall], 0.3, goal, Some(start));
//! let around = field.distance(start);
//! // Around an end of the wall: at least 2 * sqrt(2.3^2 + 2^2) = 6.1 m, not 4 m (paths on an
//! // 8-connected grid run up to ~10% long).
//! assert!(around > 6.0 && around < 6.9, "{around}");
//! ```

use crate::tasks::boxes::MovingBox;
use glam::Vec2;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// The `x` with `|slope * x + offset| < half` (a little wider, for rounding): an interval,
/// everything when `slope` is zero and `|offset| < half`, else nothing.
fn slab(slope: f32, offset: f32, half: f32) -> (f32, f32) {
    const PAD: f32 = 1e-3;
    if slope.abs() < 1e-6 {
        return if offset.abs() < half + PAD {
            (f32::NEG_INFINITY, f32::INFINITY)
        } else {
            (f32::INFINITY, f32::NEG_INFINITY)
        };
    }
    let (u, v) = ((-half - offset) / slope, (half - offset) / slope);
    (u.min(v) - PAD, u.max(v) + PAD)
}

/// Distances (in cells) within which the 4 cells around a point count as consistent.
const CONSISTENT: f32 = 1.5;

/// Distances (m) from every free cell of a square grid to the goal, for a circle of some
/// radius among frozen boxes. Buffers are kept, so recomputing does not allocate.
pub struct PathField {
    /// Cells per side, cell size (m) and the grid's lower corner.
    n: usize,
    cell: f32,
    corner: Vec2,
    blocked: Vec<bool>,
    distance: Vec<f32>,
    heap: BinaryHeap<Reverse<(u32, usize)>>,
}

impl PathField {
    /// A grid of `cell`-metre cells over the square `[-half_area, half_area]^2` around `origin`.
    pub fn new(origin: Vec2, half_area: f32, cell: f32) -> Self {
        let n = ((2.0 * half_area) / cell).ceil() as usize;
        Self {
            n,
            cell,
            corner: origin - Vec2::splat(half_area),
            blocked: vec![false; n * n],
            distance: vec![f32::INFINITY; n * n],
            heap: BinaryHeap::with_capacity(n * n),
        }
    }

    /// Moves the grid to be centred on `origin` (same size).
    pub fn recenter(&mut self, origin: Vec2) {
        self.corner = origin - Vec2::splat(0.5 * self.n as f32 * self.cell);
    }

    /// The cell holding `p`, if inside the grid.
    pub fn index(&self, p: Vec2) -> Option<usize> {
        let q = (p - self.corner) / self.cell;
        (q.x >= 0.0 && q.y >= 0.0 && (q.x as usize) < self.n && (q.y as usize) < self.n)
            .then(|| q.y as usize * self.n + q.x as usize)
    }

    /// Cells per side.
    pub fn cells_per_side(&self) -> usize {
        self.n
    }

    /// Whether cell `i` was marked by the last [`PathField::mark_blocked`].
    pub fn is_blocked(&self, i: usize) -> bool {
        self.blocked[i]
    }

    /// Centre of cell `i` (m).
    pub fn center(&self, i: usize) -> Vec2 {
        self.center_of(i % self.n, i / self.n)
    }

    /// Centre of the cell in column `x` and row `y` (m).
    #[inline]
    fn center_of(&self, x: usize, y: usize) -> Vec2 {
        self.corner + Vec2::new(x as f32 + 0.5, y as f32 + 0.5) * self.cell
    }

    /// After a full [`PathField::compute`] towards `goal`: whether a circle can stand at `start`
    /// and at `goal` and get from one to the other.
    pub fn connects(&self, start: Vec2, goal: Vec2) -> bool {
        let (Some(s), Some(g)) = (self.index(start), self.index(goal)) else {
            return false;
        };
        !self.blocked[s] && !self.blocked[g] && self.distance[s].is_finite()
    }

    /// Marks the cells a circle of `radius` cannot stand in, then runs Dijkstra from the goal's
    /// cell (8-connected; a diagonal move needs both cells beside it free, so no corner is cut).
    /// With `until`, it stops as soon as [`PathField::distance`] at that point is final, which
    /// leaves the rest of the field unfinished.
    pub fn compute(&mut self, boxes: &[MovingBox], radius: f32, goal: Vec2, until: Option<Vec2>) {
        self.mark_blocked(boxes, radius);
        self.solve(goal, until);
    }

    /// The first half of [`PathField::compute`]: the cells a circle of `radius` cannot stand in.
    pub fn mark_blocked(&mut self, boxes: &[MovingBox], radius: f32) {
        let n = self.n;
        self.blocked.fill(false);
        for b in boxes {
            // Only cells near the box can be blocked by it.
            let r = b.bounding_radius() + radius + self.cell;
            let lo = ((b.center - self.corner - Vec2::splat(r)) / self.cell).max(Vec2::ZERO);
            let hi = ((b.center - self.corner + Vec2::splat(r)) / self.cell)
                .min(Vec2::splat(n as f32 - 1.0));
            if hi.x < 0.0 || hi.y < 0.0 || lo.x > hi.x || lo.y > hi.y {
                continue;
            }
            let (a, c) = (b.axis, b.center);
            let reach = b.half_extents + Vec2::splat(radius);
            for y in lo.y as usize..=hi.y as usize {
                // Along the row, only the cells whose centres lie in the box grown by `radius`
                // (a rectangle holding the rounded one) can be blocked: the centre's offsets
                // along and across the box are linear in its x.
                let dy = self.corner.y + (y as f32 + 0.5) * self.cell - c.y;
                let (along, across) = (
                    slab(a.x, dy * a.y - c.x * a.x, reach.x),
                    slab(a.y, -dy * a.x - c.x * a.y, reach.y),
                );
                let (x0, x1) = (along.0.max(across.0), along.1.min(across.1));
                let first = ((x0 - self.corner.x) / self.cell - 0.5).ceil().max(lo.x);
                let last = ((x1 - self.corner.x) / self.cell - 0.5).floor().min(hi.x);
                if first > last {
                    continue;
                }
                for x in first as usize..=last as usize {
                    let i = y * n + x;
                    if !self.blocked[i] && b.distance(self.center_of(x, y)) < radius {
                        self.blocked[i] = true;
                    }
                }
            }
        }
    }

    /// The second half of [`PathField::compute`]: distances to `goal` over the marked cells.
    pub fn solve(&mut self, goal: Vec2, until: Option<Vec2>) {
        let n = self.n;
        self.distance.fill(f32::INFINITY);
        self.heap.clear();
        let Some(g) = self.index(goal) else {
            return;
        };
        // The free cells around the goal start at their straight-line distance to it.
        let (gx, gy) = ((g % n) as isize, (g / n) as isize);
        for yy in gy - 1..=gy + 1 {
            for xx in gx - 1..=gx + 1 {
                if xx < 0 || yy < 0 || xx as usize >= n || yy as usize >= n {
                    continue;
                }
                let i = yy as usize * n + xx as usize;
                if i == g || !self.blocked[i] {
                    let d0 = goal.distance(self.center(i));
                    self.distance[i] = d0;
                    // Non-negative floats order like their bit patterns.
                    self.heap.push(Reverse((d0.to_bits(), i)));
                }
            }
        }
        let straight = self.cell;
        let diagonal = self.cell * std::f32::consts::SQRT_2;
        // The 2 x 2 cells `distance(until)` looks at, and the best way through them so far.
        let target = until.map(|p| (p, self.near_cells(p)));
        let mut best = f32::INFINITY;
        while let Some(Reverse((bits, i))) = self.heap.pop() {
            let d = f32::from_bits(bits);
            if d > self.distance[i] {
                continue;
            }
            // Every cell within CONSISTENT of the best way through the 2 x 2 cells is final
            // now, which is all `distance(until)` can use (see `bilinear`).
            if d > best + CONSISTENT * self.cell {
                break;
            }
            if let Some((p, (x0, y0))) = target {
                let (x, y) = ((i % n) as isize, (i / n) as isize);
                if (x0..x0 + 2).contains(&x) && (y0..y0 + 2).contains(&y) {
                    best = best.min(d + p.distance(self.center(i)));
                }
            }
            let (x, y) = ((i % n) as isize, (i / n) as isize);
            let free = |xx: isize, yy: isize| {
                xx >= 0
                    && yy >= 0
                    && (xx as usize) < n
                    && (yy as usize) < n
                    && !self.blocked[yy as usize * n + xx as usize]
            };
            for (dx, dy) in [
                (1, 0),
                (-1, 0),
                (0, 1),
                (0, -1),
                (1, 1),
                (1, -1),
                (-1, 1),
                (-1, -1),
            ] {
                let (xx, yy) = (x + dx, y + dy);
                if !free(xx, yy) {
                    continue;
                }
                let step = if dx != 0 && dy != 0 {
                    if !free(x + dx, y) || !free(x, y + dy) {
                        continue;
                    }
                    diagonal
                } else {
                    straight
                };
                let j = yy as usize * n + xx as usize;
                let nd = d + step;
                if nd < self.distance[j] {
                    self.distance[j] = nd;
                    self.heap.push(Reverse((nd.to_bits(), j)));
                }
            }
        }
    }

    /// Path distance (m) from `p` to the goal: interpolated between the 4 cell centres around
    /// `p` when all four have a consistent way to the goal (a smooth potential for the progress reward);
    /// else the best of those that do (all within 0.71 cells, too near to have a wall between
    /// them and `p`; if none does, the 3 x 3 cells around `p`'s cell), each its distance plus
    /// the straight line to `p`. Infinite if none of them has a way to the goal.
    pub fn distance(&self, p: Vec2) -> f32 {
        let (x0, y0) = self.near_cells(p);
        if let Some(d) = self.bilinear(p, x0, y0) {
            return d;
        }
        let best = self.best_of(p, x0, y0, 2);
        if best.is_finite() {
            return best;
        }
        let q = (p - self.corner) / self.cell;
        self.best_of(p, q.x.floor() as isize - 1, q.y.floor() as isize - 1, 3)
    }

    /// Bilinear interpolation of the distances of the 2 x 2 cells from `(x0, y0)`, if all four
    /// are inside the grid, finite and consistent with each other.
    fn bilinear(&self, p: Vec2, x0: isize, y0: isize) -> Option<f32> {
        if x0 < 0 || y0 < 0 || x0 as usize + 1 >= self.n || y0 as usize + 1 >= self.n {
            return None;
        }
        let i = y0 as usize * self.n + x0 as usize;
        let [d00, d10, d01, d11] = [i, i + 1, i + self.n, i + self.n + 1].map(|j| self.distance[j]);
        let (lo, hi) = (
            d00.min(d10).min(d01.min(d11)),
            d00.max(d10).max(d01.max(d11)),
        );
        // Neighbouring centres joined directly differ by at most a diagonal step; more means
        // one of them is across a wall, and interpolating would mix in its detour.
        if !hi.is_finite() || hi - lo > CONSISTENT * self.cell {
            return None;
        }
        let t = (p - self.center(i)) / self.cell;
        let bottom = d00 + (d10 - d00) * t.x;
        let top = d01 + (d11 - d01) * t.x;
        Some(bottom + (top - bottom) * t.y)
    }

    /// Lower corner (column, row) of the 2 x 2 cells whose centres surround `p`.
    fn near_cells(&self, p: Vec2) -> (isize, isize) {
        let near = ((p - self.corner) / self.cell - Vec2::splat(0.5)).floor();
        (near.x as isize, near.y as isize)
    }

    /// The best distance via the `size x size` cells from `(x0, y0)`.
    fn best_of(&self, p: Vec2, x0: isize, y0: isize, size: isize) -> f32 {
        let mut best = f32::INFINITY;
        for yy in y0..y0 + size {
            for xx in x0..x0 + size {
                if xx < 0 || yy < 0 || xx as usize >= self.n || yy as usize >= self.n {
                    continue;
                }
                let i = yy as usize * self.n + xx as usize;
                let d = self.distance[i];
                if d.is_finite() {
                    best = best.min(d + p.distance(self.center(i)));
                }
            }
        }
        best
    }
}

/// Whether `goal` can be reached from `start` by a circle of `radius` among the (frozen)
/// boxes, on a grid of `cell` metres over the square `[-half_area, half_area]^2` around
/// `origin`: both cells free (centre at least `radius` from every box) and joined by a path
/// of free cells (see [`PathField`]).
pub fn reachable(
    boxes: &[MovingBox],
    origin: Vec2,
    half_area: f32,
    cell: f32,
    radius: f32,
    start: Vec2,
    goal: Vec2,
) -> bool {
    let mut field = PathField::new(origin, half_area, cell);
    field.compute(boxes, radius, goal, None);
    field.connects(start, goal)
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::tasks::boxes::still_box as rotated_box;

    #[test]
    fn an_enclosed_goal_is_unreachable() {
        let goal = Vec2::new(5.0, 5.0);
        // Four walls around the goal.
        let walls = [
            rotated_box(Vec2::new(5.0, 7.0), 0.0, 5.0, 0.4),
            rotated_box(Vec2::new(5.0, 3.0), 0.0, 5.0, 0.4),
            rotated_box(Vec2::new(3.0, 5.0), std::f32::consts::FRAC_PI_2, 5.0, 0.4),
            rotated_box(Vec2::new(7.0, 5.0), std::f32::consts::FRAC_PI_2, 5.0, 0.4),
        ];
        assert!(!reachable(
            &walls,
            Vec2::ZERO,
            20.0,
            0.5,
            0.3,
            Vec2::ZERO,
            goal
        ));
        // Three walls leave a way in.
        assert!(reachable(
            &walls[..3],
            Vec2::ZERO,
            20.0,
            0.5,
            0.3,
            Vec2::ZERO,
            goal
        ));
    }

    use rand::{Rng, SeedableRng};

    #[test]
    fn blocked_cells_are_exactly_those_within_the_radius_of_a_box() {
        // The row-by-row marking against checking every cell, for boxes at every angle.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut field = PathField::new(Vec2::new(0.7, -0.3), 6.0, 0.3);
        for _ in 0..50 {
            let boxes: Vec<MovingBox> = (0..5)
                .map(|_| MovingBox {
                    center: Vec2::new(rng.random_range(-8.0..8.0), rng.random_range(-8.0..8.0)),
                    axis: Vec2::from_angle(rng.random_range(0.0..std::f32::consts::TAU)),
                    half_extents: Vec2::new(
                        rng.random_range(0.1..5.0),
                        rng.random_range(0.05..0.3),
                    ),
                    velocity: Vec2::ZERO,
                })
                .collect();
            let radius = rng.random_range(0.0..0.5);
            field.mark_blocked(&boxes, radius);
            let n = field.cells_per_side();
            for i in 0..n * n {
                let near = boxes.iter().any(|b| b.distance(field.center(i)) < radius);
                assert_eq!(field.is_blocked(i), near, "cell {i}");
            }
        }
    }

    fn wall(center: Vec2, along_x: bool, length: f32) -> MovingBox {
        MovingBox {
            center,
            axis: if along_x { Vec2::X } else { Vec2::Y },
            half_extents: Vec2::new(length / 2.0, 0.2),
            velocity: Vec2::ZERO,
        }
    }

    #[test]
    fn free_space_distances_are_nearly_straight_lines() {
        let mut field = PathField::new(Vec2::ZERO, 10.0, 0.5);
        field.compute(&[], 0.3, Vec2::new(3.0, 4.0), None);
        // 5 m away: octile grid paths are at most ~8% long.
        let d = field.distance(Vec2::ZERO);
        assert!((5.0..5.45).contains(&d), "{d}");
        let d = field.distance(Vec2::new(-4.0, 4.0));
        assert!((7.0..7.6).contains(&d), "{d}");
        // At the goal itself: within a cell.
        assert!(field.distance(Vec2::new(3.0, 4.0)) < 0.5);
    }

    #[test]
    fn an_enclosed_goal_has_no_path_and_early_exit_agrees_with_the_full_field() {
        let goal = Vec2::new(5.0, 5.0);
        let walls = [
            wall(Vec2::new(5.0, 7.0), true, 5.0),
            wall(Vec2::new(5.0, 3.0), true, 5.0),
            wall(Vec2::new(3.0, 5.0), false, 5.0),
            wall(Vec2::new(7.0, 5.0), false, 5.0),
        ];
        let mut field = PathField::new(Vec2::ZERO, 10.0, 0.5);
        field.compute(&walls, 0.3, goal, None);
        assert_eq!(field.distance(Vec2::ZERO), f32::INFINITY);
        // Three walls: the way in is around the open side (x > 7), longer than the straight line.
        field.compute(&walls[..3], 0.3, goal, None);
        let full = field.distance(Vec2::ZERO);
        assert!(full.is_finite() && full > 10.0, "{full}");
        field.compute(&walls[..3], 0.3, goal, Some(Vec2::ZERO));
        assert_eq!(field.distance(Vec2::ZERO), full);
    }
}
