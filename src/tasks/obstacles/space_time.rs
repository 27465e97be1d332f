//! Time to the goal from every place and moment of the next few seconds, among moving boxes.
//!
//! A greedy planner that scores where a move ends by the path to the goal around the boxes *as
//! they stand* walks into traps: gaps that close and walls that sweep over it while it follows
//! that path. This field knows where the boxes go. Over a square window of ground cells and
//! time slices of `cell / speed` seconds (one cell per slice, 8- and 4-connected slices
//! alternating as in [`crate::tasks::obstacles::reachability`]), a backward sweep gives each cell and
//! slice the least time a point of top speed `speed` (no inertia) needs from there and then to
//! the goal: staying or stepping to a neighbour costs a slice, a cell a box covers at that
//! moment is closed, and past the last slice (or out of the window) the way left is a
//! caller-given time, such as a static path distance over the speed.
//!
//! ```
//! use glam::Vec2;
//! use mmrl::tasks::obstacles::boxes::MovingBox;
//! use mmrl::tasks::obstacles::space_time::SpaceTimeField;
//!
//! // A wall sweeping in from the right will cover the straight way to a goal 2 m ahead.
//! let wall = MovingBox {
//!     center: Vec2::new(1.5, 1.0),
//!     axis: Vec2::Y,
//!     half_extents: Vec2::new(1.0, 0.1),
//!     velocity: Vec2::new(-0.5, 0.0),
//! };
//! let goal = Vec2::new(0.0, 2.0);
//! let mut field = SpaceTimeField::new(4.0, 0.2, 4.0);
//! field.compute(Vec2::ZERO, 1.0, &[wall], (Vec2::ZERO, 20.0), 0.3, goal, 0.3, |p| p.distance(goal));
//! // Leaving now, the point slips past before the wall arrives (~1.7 s); a second later the
//! // wall stands in the way and it must wait for it to pass.
//! let now = field.time_to_goal(Vec2::ZERO, 0.0).unwrap();
//! let later = field.time_to_goal(Vec2::ZERO, 1.0).unwrap();
//! assert!(now < 2.0 && later > now + 0.5, "{now} {later}");
//! ```

use crate::tasks::obstacles::boxes::MovingBox;
use crate::tasks::obstacles::path_field::PathField;
use glam::Vec2;

/// Reusable buffers of the space-time field over a square window.
pub struct SpaceTimeField {
    /// The window's cells (only its marking of blocked cells is used).
    grid: PathField,
    n: usize,
    cell: f32,
    horizon_s: f32,
    /// Set by the speed of the last [`SpaceTimeField::compute`]: a slice is one cell's move.
    slice_s: f32,
    slices: usize,
    /// `(slices + 1) x n x n` seconds to the goal from each slice and cell; infinite where
    /// the point is inside a box's reach or cannot escape one.
    cost: Vec<f32>,
    /// Each cell's time to the goal past the field (the caller's `beyond`).
    beyond: Vec<f32>,
    /// Cells whose centre is within the goal's radius.
    at_goal: Vec<bool>,
    /// Scratch: the least of each cell of a slice and its two neighbours along the row, and
    /// the least over each cell's neighbourhood.
    row_min: Vec<f32>,
    least: Vec<f32>,
    boxes: Vec<MovingBox>,
}

impl SpaceTimeField {
    /// A window of `cell`-metre cells over `[-half_window, half_window]^2` (moved by
    /// [`SpaceTimeField::compute`]), `horizon_s` seconds ahead.
    pub fn new(half_window: f32, cell: f32, horizon_s: f32) -> Self {
        let grid = PathField::new(Vec2::ZERO, half_window, cell);
        let n = grid.cells_per_side();
        Self {
            grid,
            n,
            cell,
            horizon_s,
            slice_s: 0.0,
            slices: 0,
            cost: Vec::new(),
            beyond: vec![f32::INFINITY; n * n],
            at_goal: vec![false; n * n],
            row_min: vec![f32::INFINITY; n * n],
            least: vec![f32::INFINITY; n * n],
            boxes: Vec::new(),
        }
    }

    /// Solves the field for the window centred on `center`, from now, for a point of top speed
    /// `speed` (m/s): `boxes` move (bouncing in the square `bounce` = (origin, half side) as in
    /// the task), the point may not come within `radius` of a box, reaching `goal_radius` of
    /// `goal` ends the way, and `beyond(p)` is the time left from `p` past the last slice or
    /// outside the window. Allocates only when `speed` needs more slices than before.
    #[allow(clippy::too_many_arguments)]
    pub fn compute(
        &mut self,
        center: Vec2,
        speed: f32,
        boxes: &[MovingBox],
        bounce: (Vec2, f32),
        radius: f32,
        goal: Vec2,
        goal_radius: f32,
        beyond: impl Fn(Vec2) -> f32,
    ) {
        let (n, cells) = (self.n, self.n * self.n);
        self.slice_s = self.cell / speed;
        self.slices = (self.horizon_s / self.slice_s).ceil().max(1.0) as usize;
        self.cost.resize((self.slices + 1) * cells, f32::INFINITY);
        self.grid.recenter(center);
        // Only boxes that can reach the window within the horizon matter.
        let half = 0.5 * n as f32 * self.cell;
        let horizon = self.slices as f32 * self.slice_s;
        self.boxes.clear();
        self.boxes.extend(boxes.iter().filter(|b| {
            let reach = half * std::f32::consts::SQRT_2
                + b.bounding_radius()
                + radius
                + b.velocity.length() * horizon;
            b.center.distance(center) < reach
        }));
        for i in 0..cells {
            self.beyond[i] = beyond(self.grid.center(i));
        }
        // Mark every slice's closed cells first (the boxes only move forwards), then sweep
        // back from the last slice.
        for k in 0..=self.slices {
            self.grid.mark_blocked(&self.boxes, radius);
            let slice = &mut self.cost[k * cells..(k + 1) * cells];
            for (i, c) in slice.iter_mut().enumerate() {
                *c = if self.grid.is_blocked(i) {
                    f32::INFINITY
                } else {
                    0.0
                };
            }
            for b in &mut self.boxes {
                b.advance(self.slice_s, bounce.0, bounce.1);
            }
        }
        let goal_radius_sq = goal_radius * goal_radius;
        for i in 0..cells {
            self.at_goal[i] = self.grid.center(i).distance_squared(goal) < goal_radius_sq;
        }
        let last = self.slices * cells;
        for i in 0..cells {
            if self.cost[last + i].is_finite() {
                self.cost[last + i] = if self.at_goal[i] { 0.0 } else { self.beyond[i] };
            }
        }
        for k in (0..self.slices).rev() {
            let (now, next) = self.cost[k * cells..(k + 2) * cells].split_at_mut(cells);
            // Slices alternate 8- and 4-connected moves (see the module doc).
            let least = &mut self.least;
            if k % 2 == 0 {
                least_of_8_neighbourhood(n, next, &mut self.row_min, least);
            } else {
                least_of_4_neighbourhood(n, next, least);
            }
            for y in 0..n {
                for x in 0..n {
                    let i = y * n + x;
                    if now[i].is_infinite() {
                        continue; // closed
                    }
                    let border = x == 0 || y == 0 || x == n - 1 || y == n - 1;
                    now[i] = if self.at_goal[i] {
                        0.0
                    } else if border {
                        self.slice_s + least[i].min(self.beyond[i])
                    } else {
                        self.slice_s + least[i]
                    };
                }
            }
        }
    }

    /// Seconds from `p` (world), `t` seconds after the field's moment, to the goal, blended
    /// over the 2 x 2 nearest cells that are open (past the last slice, the last slice's);
    /// `None` outside the window, infinite where every nearby cell is closed or doomed.
    pub fn time_to_goal(&self, p: Vec2, t: f32) -> Option<f32> {
        let cells = self.n * self.n;
        if self.slices == 0 {
            return None; // never computed
        }
        let k = ((t / self.slice_s).round() as usize).min(self.slices);
        let slice = &self.cost[k * cells..(k + 1) * cells];
        self.grid.index(p)?;
        // Bilinear weights over the cells whose centres surround `p`.
        let q = (p - self.grid.center(0)) / self.cell;
        let (x0, y0) = (q.x.floor(), q.y.floor());
        let (fx, fy) = (q.x - x0, q.y - y0);
        let (mut sum, mut weight) = (0.0, 0.0);
        for (dx, dy, w) in [
            (0, 0, (1.0 - fx) * (1.0 - fy)),
            (1, 0, fx * (1.0 - fy)),
            (0, 1, (1.0 - fx) * fy),
            (1, 1, fx * fy),
        ] {
            let (x, y) = (x0 as isize + dx, y0 as isize + dy);
            if x < 0 || y < 0 || x as usize >= self.n || y as usize >= self.n {
                continue;
            }
            let c = slice[y as usize * self.n + x as usize];
            if c.is_finite() {
                sum += w * c;
                weight += w;
            }
        }
        Some(if weight > 1e-6 {
            sum / weight
        } else {
            f32::INFINITY
        })
    }
}

/// `least[i]`: the least of `next` over cell `i` and its 8 neighbours (fewer at the edges).
fn least_of_8_neighbourhood(n: usize, next: &[f32], row_min: &mut [f32], least: &mut [f32]) {
    for y in 0..n {
        let (row, out) = (&next[y * n..(y + 1) * n], &mut row_min[y * n..(y + 1) * n]);
        for x in 0..n {
            let (left, right) = (x.saturating_sub(1), (x + 1).min(n - 1));
            out[x] = row[left].min(row[x]).min(row[right]);
        }
    }
    for y in 0..n {
        let (above, below) = (y.saturating_sub(1), (y + 1).min(n - 1));
        for x in 0..n {
            least[y * n + x] = row_min[above * n + x]
                .min(row_min[y * n + x])
                .min(row_min[below * n + x]);
        }
    }
}

/// [`least_of_8_neighbourhood`] over the 4 neighbours that share a side.
fn least_of_4_neighbourhood(n: usize, next: &[f32], least: &mut [f32]) {
    for y in 0..n {
        let (above, below) = (y.saturating_sub(1), (y + 1).min(n - 1));
        for x in 0..n {
            let (left, right) = (x.saturating_sub(1), (x + 1).min(n - 1));
            least[y * n + x] = next[y * n + x]
                .min(next[y * n + left])
                .min(next[y * n + right])
                .min(next[above * n + x])
                .min(next[below * n + x]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wall(center: Vec2, axis: Vec2, length: f32, velocity: Vec2) -> MovingBox {
        MovingBox {
            center,
            axis,
            half_extents: Vec2::new(length / 2.0, 0.1),
            velocity,
        }
    }

    const FAR: (Vec2, f32) = (Vec2::ZERO, 50.0);

    #[test]
    fn open_ground_takes_the_straight_line_time() {
        let goal = Vec2::new(0.0, 3.0);
        let mut field = SpaceTimeField::new(5.0, 0.1, 3.0);
        field.compute(Vec2::ZERO, 2.0, &[], FAR, 0.3, goal, 0.3, |p| {
            p.distance(goal) / 2.0
        });
        let t = field.time_to_goal(Vec2::ZERO, 0.0).unwrap();
        // 2.7 m to the success circle at 2 m/s, to a cell or two.
        assert!((t - 1.35).abs() < 0.15, "{t}");
        // Past the window: not the field's to say.
        assert_eq!(field.time_to_goal(Vec2::new(6.0, 0.0), 0.0), None);
    }

    #[test]
    fn a_closing_ring_dooms_the_point_inside_it() {
        let goal = Vec2::new(4.0, 0.0);
        let ring = [
            wall(Vec2::new(0.0, 1.0), Vec2::X, 3.0, Vec2::new(0.0, -0.5)),
            wall(Vec2::new(0.0, -1.0), Vec2::X, 3.0, Vec2::new(0.0, 0.5)),
            wall(Vec2::new(1.0, 0.0), Vec2::Y, 3.0, Vec2::new(-0.5, 0.0)),
            wall(Vec2::new(-1.0, 0.0), Vec2::Y, 3.0, Vec2::new(0.5, 0.0)),
        ];
        let mut field = SpaceTimeField::new(5.0, 0.1, 3.0);
        field.compute(Vec2::ZERO, 2.0, &ring, FAR, 0.3, goal, 0.3, |p| {
            p.distance(goal) / 2.0
        });
        assert_eq!(
            field.time_to_goal(Vec2::ZERO, 0.0),
            Some(f32::INFINITY),
            "nothing inside survives the walls' meeting"
        );
        // Outside the ring the way is open.
        let outside = field.time_to_goal(Vec2::new(0.0, -3.0), 0.0).unwrap();
        assert!(outside.is_finite() && outside < 5.0, "{outside}");
    }

    #[test]
    fn a_wall_standing_still_costs_the_detour_a_static_path_would() {
        // A 4 m wall halfway to a goal 4 m ahead, inside the window: around an end, at least
        // 2 * sqrt(2.3^2 + 2^2) - 0.3 = 5.8 m at 2 m/s (cells near the wall count as blocked).
        let goal = Vec2::new(0.0, 4.0);
        let w = wall(Vec2::new(0.0, 2.0), Vec2::X, 4.0, Vec2::ZERO);
        let mut field = SpaceTimeField::new(5.0, 0.05, 6.0);
        field.compute(Vec2::ZERO, 2.0, &[w], FAR, 0.3, goal, 0.3, |p| {
            p.distance(goal) / 2.0
        });
        let t = field.time_to_goal(Vec2::ZERO, 0.0).unwrap();
        assert!(t > 5.8 / 2.0 / 1.12 && t < 6.6 / 2.0, "{t}");
    }
}
