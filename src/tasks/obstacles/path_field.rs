//! Shortest-path distances to the goal around the boxes (as they stand), on a ground grid.
//!
//! The obstacle task's progress reward measures progress along this path rather than in a
//! straight line: with walls up to 10 m long, straight-line progress rewards pushing into a
//! wall that stands between the character and the goal, and punishes going around it.
//!
//! ```
//! use glam::Vec2;
//! use mmrl::tasks::obstacles::boxes::MovingBox;
//! use mmrl::tasks::obstacles::path_field::PathField;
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

use crate::tasks::obstacles::boxes::MovingBox;
use crate::tasks::route::Polyline;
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
    /// Cells to visit, least distance first: the distance's bits (non-negative floats order
    /// like them) above the cell's index, in one word.
    heap: BinaryHeap<Reverse<u64>>,
    /// The goal of the last [`PathField::solve`].
    goal: Vec2,
    /// Scratch space of [`PathField::trace_route`]: the cells of the way down the field.
    descent: Vec<usize>,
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
            goal: Vec2::ZERO,
            descent: Vec::with_capacity(n * n),
        }
    }

    /// Moves the grid to be centred on `origin` (same size).
    pub fn recenter(&mut self, origin: Vec2) {
        self.corner = origin - Vec2::splat(0.5 * self.n as f32 * self.cell);
    }

    /// Moves the grid to be centred near `p`, its corner on the lattice of whole cells from
    /// the coordinates' origin: a window that follows a character keeps every cell where it
    /// was, so the distances it solves do not change with the move but at its edges.
    pub fn follow(&mut self, p: Vec2) {
        let half = Vec2::splat(0.5 * self.n as f32 * self.cell);
        self.corner = ((p - half) / self.cell).round() * self.cell;
    }

    /// The centre of the grid (m).
    pub fn window_center(&self) -> Vec2 {
        self.corner + Vec2::splat(0.5 * self.n as f32 * self.cell)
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

    /// Frees the cells within `reach` of `p` that [`PathField::mark_blocked`] marked: where a
    /// character stands is free, and with cells of half a metre a slot it stands in between
    /// two boxes can have every cell centre near it within its radius of one of them.
    pub fn unblock_around(&mut self, p: Vec2, reach: f32) {
        let n = self.n as isize;
        let q = ((p - self.corner) / self.cell).floor();
        let k = (reach / self.cell).ceil() as isize;
        for y in (q.y as isize - k).max(0)..=(q.y as isize + k).min(n - 1) {
            for x in (q.x as isize - k).max(0)..=(q.x as isize + k).min(n - 1) {
                if self.center_of(x as usize, y as usize).distance(p) <= reach {
                    self.blocked[(y * n + x) as usize] = false;
                }
            }
        }
    }

    /// The second half of [`PathField::compute`]: distances to `goal` over the marked cells.
    /// A goal outside the grid is reached through its border: each free border cell starts
    /// at its straight line to the goal, so the way leaves the grid where that is shortest.
    pub fn solve(&mut self, goal: Vec2, until: Option<Vec2>) {
        let n = self.n;
        self.distance.fill(f32::INFINITY);
        self.heap.clear();
        self.goal = goal;
        let Some(g) = self.index(goal) else {
            self.seed_border(goal);
            self.expand(until);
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
                    self.heap.push(Reverse(heap_key(d0, i)));
                }
            }
        }
        self.expand(until);
    }

    /// A goal beyond the grid: its free border cells start at their straight-line distance
    /// to it, as if the ground past the grid were open (it is not seen).
    fn seed_border(&mut self, goal: Vec2) {
        let n = self.n;
        for k in 0..n {
            for i in [k, (n - 1) * n + k, k * n, k * n + n - 1] {
                if !self.blocked[i] && self.distance[i].is_infinite() {
                    let d0 = goal.distance(self.center(i));
                    self.distance[i] = d0;
                    self.heap.push(Reverse(heap_key(d0, i)));
                }
            }
        }
    }

    /// Dijkstra from the cells seeded in the heap (see [`PathField::solve`]).
    fn expand(&mut self, until: Option<Vec2>) {
        let n = self.n;
        let straight = self.cell;
        let diagonal = self.cell * std::f32::consts::SQRT_2;
        // The 2 x 2 cells `distance(until)` looks at, and the best way through them so far.
        let target = until.map(|p| (p, self.near_cells(p)));
        let mut best = f32::INFINITY;
        while let Some(Reverse(key)) = self.heap.pop() {
            let (d, i) = (f32::from_bits((key >> 32) as u32), key as u32 as usize);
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
            for (dx, dy) in MOVES {
                let (xx, yy) = (x + dx, y + dy);
                if !self.free(xx, yy) {
                    continue;
                }
                let step = if dx != 0 && dy != 0 {
                    if !self.free(x + dx, y) || !self.free(x, y + dy) {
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
                    self.heap.push(Reverse(heap_key(nd, j)));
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

/// The heap's key of cell `i` at distance `d` (see [`PathField::heap`]).
#[inline]
fn heap_key(d: f32, i: usize) -> u64 {
    ((d.to_bits() as u64) << 32) | i as u64
}

/// The 8 moves between neighbouring cells: 4 straight, then 4 diagonal.
const MOVES: [(isize, isize); 8] = [
    (1, 0),
    (-1, 0),
    (0, 1),
    (0, -1),
    (1, 1),
    (1, -1),
    (-1, 1),
    (-1, -1),
];

impl PathField {
    /// Whether the cell in column `x` and row `y` is inside the grid and free.
    fn free(&self, x: isize, y: isize) -> bool {
        x >= 0
            && y >= 0
            && (x as usize) < self.n
            && (y as usize) < self.n
            && !self.blocked[y as usize * self.n + x as usize]
    }

    /// After a [`PathField::solve`] (its early exit at `start` is enough): the shortest way
    /// from `start` towards the goal, its first `max_length` metres (the whole way if
    /// shorter), into `route`. It walks down the field cell by cell (each cell's best
    /// neighbour, as the solve joined them), then pulls the string: a corner is kept only
    /// where the straight line past it would cross a blocked cell. With no way known from
    /// `start`, the straight line to the goal. Does not allocate once the buffers have grown.
    pub fn trace_route(&mut self, start: Vec2, max_length: f32, route: &mut Polyline) {
        route.clear();
        route.push(start);
        let goal = self.goal;
        let at_goal = self.descend_from(start, max_length);
        if self.descent.is_empty() {
            route.push(goal);
            return;
        }
        // String pulling: from the last corner, go as far down the cells as the line of
        // sight reaches, and make the cell before the first it cannot reach a corner.
        let mut corner = start;
        let mut last_seen = self.center(self.descent[0]);
        for k in 1..self.descent.len() {
            let p = self.center(self.descent[k]);
            if !self.sees(corner, p) {
                route.push(last_seen);
                corner = last_seen;
            }
            last_seen = p;
        }
        if at_goal && self.sees(corner, goal) {
            route.push(goal);
        } else {
            route.push(last_seen);
            if at_goal {
                route.push(goal);
            }
        }
    }

    /// Fills `descent` with the cells from the one `start` is in (or the best free one
    /// beside it) down the field's distances to the goal's, or until `max_length` metres of
    /// cells; empty if no cell near `start` has a way to the goal. Whether it got to the
    /// goal's cells.
    fn descend_from(&mut self, start: Vec2, max_length: f32) -> bool {
        self.descent.clear();
        let n = self.n as isize;
        let q = ((start - self.corner) / self.cell).floor();
        let (sx, sy) = (q.x as isize, q.y as isize);
        let index = |(x, y): (isize, isize)| {
            ((0..n).contains(&x) && (0..n).contains(&y)).then_some((y * n + x) as usize)
        };
        let own = index((sx, sy)).filter(|&i| self.distance[i].is_finite());
        let beside = || {
            MOVES
                .iter()
                .filter_map(|&(dx, dy)| index((sx + dx, sy + dy)).map(|i| (i, sx + dx, sy + dy)))
                .map(|(i, x, y)| (self.distance[i] + start.distance(self.center(i)), x, y))
                .filter(|(d, _, _)| d.is_finite())
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .map(|(_, x, y)| (x, y))
        };
        let Some((mut x, mut y)) = own.map(|_| (sx, sy)).or_else(beside) else {
            return false;
        };
        let mut walked = 0.0;
        loop {
            let i = (y * n + x) as usize;
            self.descent.push(i);
            if walked >= max_length {
                return false;
            }
            // The neighbour the solve reached this cell from: the least distance plus move.
            let mut next = None;
            let mut lowest = self.distance[i];
            for (dx, dy) in MOVES {
                let (xx, yy) = (x + dx, y + dy);
                if !self.free(xx, yy) {
                    continue;
                }
                let diagonal = dx != 0 && dy != 0;
                if diagonal && (!self.free(x + dx, y) || !self.free(x, y + dy)) {
                    continue;
                }
                let step = if diagonal {
                    self.cell * std::f32::consts::SQRT_2
                } else {
                    self.cell
                };
                let j = (yy * n + xx) as usize;
                if self.distance[j] + step <= lowest + 1e-4 && self.distance[j] < self.distance[i] {
                    (next, lowest) = (Some((xx, yy, step)), self.distance[j] + step);
                }
            }
            let Some((xx, yy, step)) = next else {
                // No neighbour is nearer: this is one of the cells the solve started from.
                return true;
            };
            (x, y, walked) = (xx, yy, walked + step);
        }
    }

    /// Whether the straight line from `a` to `b` crosses only free cells (sampled every
    /// half cell).
    fn sees(&self, a: Vec2, b: Vec2) -> bool {
        let samples = (a.distance(b) / (0.5 * self.cell)).ceil().max(1.0) as usize;
        (0..=samples).all(|k| {
            let q = (a.lerp(b, k as f32 / samples as f32) - self.corner) / self.cell;
            self.free(q.x.floor() as isize, q.y.floor() as isize)
        })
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

    use crate::tasks::obstacles::boxes::still_box as rotated_box;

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
        // With no way, the route is the straight line.
        let mut route = Polyline::default();
        field.trace_route(Vec2::ZERO, 100.0, &mut route);
        assert_eq!(route.points(), &[Vec2::ZERO, goal]);
        // Three walls: the way in is around the open side (x > 7), longer than the straight line.
        field.compute(&walls[..3], 0.3, goal, None);
        let full = field.distance(Vec2::ZERO);
        assert!(full.is_finite() && full > 10.0, "{full}");
        field.compute(&walls[..3], 0.3, goal, Some(Vec2::ZERO));
        assert_eq!(field.distance(Vec2::ZERO), full);
    }

    #[test]
    fn the_route_goes_round_a_wall_taut_and_ends_at_the_goal() {
        // A 6 m wall across the straight line from (0, -3) to (0, 3), its right end at x = 3.
        let walls = [wall(Vec2::new(0.0, 0.0), true, 6.0)];
        let (start, goal) = (Vec2::new(0.0, -3.0), Vec2::new(0.0, 3.0));
        let mut field = PathField::new(Vec2::ZERO, 10.0, 0.5);
        field.compute(&walls, 0.3, goal, Some(start));
        let mut route = Polyline::default();
        field.trace_route(start, 100.0, &mut route);
        let points = route.points();
        assert_eq!((points[0], *points.last().unwrap()), (start, goal));
        // Taut: a corner at each side of an end of the wall (it is 1 m thick to the
        // character's centre), and no longer than the field's way.
        assert!((3..=4).contains(&points.len()), "{points:?}");
        let corners = &points[1..points.len() - 1];
        assert!(
            corners.iter().all(|c| c.x.abs() > 3.0 && c.y.abs() < 1.5),
            "{points:?}"
        );
        let (length, field_length) = (route.length(), field.distance(start));
        assert!(
            length > 2.0 * 3.6 && length <= field_length,
            "{length} vs {field_length}"
        );
        for pair in points.windows(2) {
            assert!(field.sees(pair[0], pair[1]), "{pair:?} crosses the wall");
        }
        // Its first 2 m only, and without a wall, the straight line.
        field.trace_route(start, 2.0, &mut route);
        assert!(route.length() < 4.0, "{:?}", route.points());
        field.compute(&[], 0.3, goal, Some(start));
        field.trace_route(start, 100.0, &mut route);
        assert_eq!(route.points(), &[start, goal]);
    }

    #[test]
    fn a_goal_beyond_the_grid_is_reached_round_a_wall_through_the_border() {
        // The goal 100 m ahead, a 6 m wall across the way 2 m ahead: the route goes round an
        // end of the wall and on to the goal.
        let walls = [wall(Vec2::new(0.0, 2.0), true, 6.0)];
        let goal = Vec2::new(0.0, 100.0);
        let mut field = PathField::new(Vec2::ZERO, 10.0, 0.5);
        field.compute(&walls, 0.3, goal, Some(Vec2::ZERO));
        // Round an end: at least 3.9 m to it and 98.1 m on (grid paths run a little long).
        let d = field.distance(Vec2::ZERO);
        assert!(d > 101.0 && d < 104.0, "{d}");
        let mut route = Polyline::default();
        field.trace_route(Vec2::ZERO, 8.0, &mut route);
        let p = route.points();
        assert!(p.iter().any(|q| q.x.abs() > 3.0), "round the wall: {p:?}");
        // A window that follows keeps its cells on the lattice: moved by whole cells, the
        // distances it solves are those of the grid it left.
        let mut moved = PathField::new(Vec2::ZERO, 10.0, 0.5);
        moved.follow(Vec2::new(0.26, -0.74));
        assert_eq!(moved.window_center(), Vec2::new(0.5, -0.5));
        moved.compute(&walls, 0.3, Vec2::new(0.0, 5.0), None);
        field.compute(&walls, 0.3, Vec2::new(0.0, 5.0), None);
        assert_eq!(
            moved.distance(Vec2::new(1.0, -2.0)),
            field.distance(Vec2::new(1.0, -2.0))
        );
    }
}
