//! How passable an obstacle layout is: could anything have reached the goal in time?
//!
//! Space-time reachability on a ground grid. Starting from the character's cell, the set of
//! cells a point of top speed `speed` can be in grows by one cell every `cell / speed` seconds
//! (8- and 4-connected steps alternate, so no direction is more than ~12% faster than
//! `speed`), and loses the cells the boxes cover at that moment; the boxes move as in the task
//! (bounces at the edge included; a point has no circle for them to bounce off). The first
//! moment the set holds a cell within the success radius of the goal is the earliest arrival. The point has no inertia, needs no time to
//! turn and sees every box, so this is (up to the grid) an upper bound on what any controller
//! could do, not a controller.
//!
//! ```
//! use glam::Vec2;
//! use mmrl::tasks::obstacles::boxes::MovingBox;
//! use mmrl::tasks::obstacles::reachability::Reachability;
//!
//! // A wall 1 m ahead, moving out of the way at 0.5 m/s: at 2 m/s, the goal 3 m ahead is
//! // reached once the wall has cleared the straight line, later than the 1.5 s of open ground.
//! let wall = MovingBox {
//!     center: Vec2::new(0.0, 1.0),
//!     axis: Vec2::X,
//!     half_extents: Vec2::new(1.0, 0.1),
//!     velocity: Vec2::new(0.5, 0.0),
//! };
//! let mut reach = Reachability::new(Vec2::ZERO, 10.0, 0.1);
//! let arrival = reach
//!     .earliest_arrival(&[wall], Vec2::ZERO, Vec2::new(0.0, 3.0), 2.0, 0.3, 0.3, 10.0)
//!     .expect("reachable");
//! assert!(arrival > 1.3 && arrival < 3.0, "{arrival}");
//! ```

use crate::tasks::obstacles::boxes::MovingBox;
use crate::tasks::obstacles::path_field::PathField;
use glam::Vec2;

/// Reusable buffers of the reachability search over a square area.
pub struct Reachability {
    /// The blocked cells at each moment (only its marking is used).
    grid: PathField,
    origin: Vec2,
    half_area: f32,
    cell: f32,
    reached: Vec<bool>,
    next: Vec<bool>,
    boxes: Vec<MovingBox>,
}

impl Reachability {
    /// A grid of `cell`-metre cells over the square `[-half_area, half_area]^2` around
    /// `origin`, where the boxes bounce.
    pub fn new(origin: Vec2, half_area: f32, cell: f32) -> Self {
        let grid = PathField::new(origin, half_area, cell);
        let n = grid.cells_per_side();
        Self {
            grid,
            origin,
            half_area,
            cell,
            reached: vec![false; n * n],
            next: vec![false; n * n],
            boxes: Vec::new(),
        }
    }

    /// Moves the grid (and the boxes' bouncing area) to be centred on `origin`.
    pub fn recenter(&mut self, origin: Vec2) {
        self.origin = origin;
        self.grid.recenter(origin);
    }

    /// Seconds until a point of top speed `speed` (m/s) and radius `radius`, leaving `start`
    /// now, can first be within `success_radius` of `goal` without touching one of `boxes` as
    /// they move; `None` if not within `max_s` seconds.
    #[allow(clippy::too_many_arguments)]
    pub fn earliest_arrival(
        &mut self,
        boxes: &[MovingBox],
        start: Vec2,
        goal: Vec2,
        speed: f32,
        radius: f32,
        success_radius: f32,
        max_s: f32,
    ) -> Option<f32> {
        let n = self.grid.cells_per_side();
        let start_cell = self.grid.index(start)?;
        let dt = self.cell / speed;
        self.boxes.clear();
        self.boxes.extend_from_slice(boxes);
        self.reached.fill(false);
        self.reached[start_cell] = true;
        let mut t = 0.0;
        let mut step = 0usize;
        while t < max_s {
            t += dt;
            step += 1;
            let diagonal = step % 2 == 1;
            for b in &mut self.boxes {
                b.advance(dt, self.origin, self.half_area);
            }
            self.grid.mark_blocked(&self.boxes, radius);
            self.next.fill(false);
            let mut any = false;
            for y in 0..n {
                for x in 0..n {
                    let i = y * n + x;
                    if self.grid.is_blocked(i) {
                        continue;
                    }
                    let from_neighbour = (y.saturating_sub(1)..=(y + 1).min(n - 1)).any(|yy| {
                        (x.saturating_sub(1)..=(x + 1).min(n - 1))
                            .any(|xx| (diagonal || xx == x || yy == y) && self.reached[yy * n + xx])
                    });
                    if from_neighbour {
                        if self.grid.center(i).distance(goal) < success_radius {
                            return Some(t);
                        }
                        self.next[i] = true;
                        any = true;
                    }
                }
            }
            if !any {
                // Every way was closed: nothing survives.
                return None;
            }
            std::mem::swap(&mut self.reached, &mut self.next);
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wall(center: Vec2, length: f32, velocity: Vec2) -> MovingBox {
        MovingBox {
            center,
            axis: Vec2::X,
            half_extents: Vec2::new(length / 2.0, 0.1),
            velocity,
        }
    }

    #[test]
    fn open_ground_takes_the_straight_line_time() {
        let mut reach = Reachability::new(Vec2::ZERO, 10.0, 0.1);
        let t = reach
            .earliest_arrival(&[], Vec2::ZERO, Vec2::new(0.0, 4.0), 2.0, 0.3, 0.3, 10.0)
            .unwrap();
        // 3.7 m to the success circle at 2 m/s: 1.85 s, to a cell.
        assert!((t - 1.85).abs() <= 0.1, "{t}");
    }

    #[test]
    fn a_wall_across_the_area_blocks_and_a_closing_ring_kills() {
        let mut reach = Reachability::new(Vec2::ZERO, 10.0, 0.1);
        let across = wall(Vec2::new(0.0, 2.0), 30.0, Vec2::ZERO);
        let goal = Vec2::new(0.0, 4.0);
        assert_eq!(
            reach.earliest_arrival(&[across], Vec2::ZERO, goal, 2.0, 0.3, 0.3, 5.0),
            None
        );
        // Four walls closing in on the start: no cell survives, whatever the goal.
        let ring = [
            wall(Vec2::new(0.0, 1.0), 3.0, Vec2::new(0.0, -0.5)),
            wall(Vec2::new(0.0, -1.0), 3.0, Vec2::new(0.0, 0.5)),
            MovingBox {
                axis: Vec2::Y,
                ..wall(Vec2::new(1.0, 0.0), 3.0, Vec2::new(-0.5, 0.0))
            },
            MovingBox {
                axis: Vec2::Y,
                ..wall(Vec2::new(-1.0, 0.0), 3.0, Vec2::new(0.5, 0.0))
            },
        ];
        assert_eq!(
            reach.earliest_arrival(&ring, Vec2::ZERO, Vec2::new(5.0, 0.0), 2.0, 0.3, 0.3, 10.0),
            None
        );
    }

    #[test]
    fn a_wall_in_the_way_costs_the_detour_around_it() {
        let mut reach = Reachability::new(Vec2::ZERO, 10.0, 0.05);
        // A 4 m wall halfway to a goal 4 m ahead: around an end, at least
        // 2 * sqrt(2.3^2 + 2^2) - 0.3 = 5.8 m (cells near the wall count as blocked).
        let t = reach
            .earliest_arrival(
                &[wall(Vec2::new(0.0, 2.0), 4.0, Vec2::ZERO)],
                Vec2::ZERO,
                Vec2::new(0.0, 4.0),
                2.0,
                0.3,
                0.3,
                10.0,
            )
            .unwrap();
        assert!(t > 5.8 / 2.0 / 1.12 && t < 6.6 / 2.0, "{t}");
    }
}
