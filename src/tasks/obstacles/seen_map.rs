//! What the sensor has seen, remembered: a ground map that keeps each place's occupancy as
//! the sensor last saw it, read back around the character over a wider square than the
//! sensor covers. A policy with no memory times out behind walls longer than its 6 m window;
//! with this it still sees the wall it walked along once the wall has left the window.
//!
//! ```
//! use glam::Vec2;
//! use mmrl::tasks::obstacles::boxes::SensorGrid;
//! use mmrl::tasks::obstacles::seen_map::SeenMap;
//!
//! let grid = SensorGrid { cells: 4, size: 2.0, coverage: false };
//! let mut map = SeenMap::new(Vec2::ZERO, 10.0, 0.25, 10.0);
//! // The sensor at the origin facing +z sees a box in its front-left cell (row 3, col 3).
//! let mut seen = [0.0; 16];
//! seen[15] = 1.0;
//! map.record(&grid, &seen, Vec2::ZERO, Vec2::Y, 0.0);
//! // 4 m further on, a 4 x 4 view of 8 m around the character still holds it, behind.
//! let mut view = [0.0; 16];
//! map.observe(4, 8.0, Vec2::new(0.0, 4.0), Vec2::Y, 1.0, &mut view);
//! assert!(view[2] > 0.0); // row 0 (behind), col 2 (a little left)
//! assert_eq!(view.iter().filter(|&&v| v > 0.0).count(), 1);
//! ```

use crate::tasks::obstacles::boxes::{left_of, SensorGrid};
use glam::Vec2;

/// A square ground map of occupancy as last seen, and when (s).
pub struct SeenMap {
    n: usize,
    cell: f32,
    corner: Vec2,
    /// How long (s) a sighting lasts: it fades linearly to nothing over this time, as the
    /// boxes it showed move on.
    fade_s: f32,
    occupancy: Vec<f32>,
    seen_at: Vec<f32>,
}

impl SeenMap {
    /// A map of `cell`-metre cells over the square `[-half_area, half_area]^2` around
    /// `origin`, nothing seen yet.
    pub fn new(origin: Vec2, half_area: f32, cell: f32, fade_s: f32) -> Self {
        let n = ((2.0 * half_area) / cell).ceil() as usize;
        Self {
            n,
            cell,
            corner: origin - Vec2::splat(half_area),
            fade_s,
            occupancy: vec![0.0; n * n],
            seen_at: vec![f32::NEG_INFINITY; n * n],
        }
    }

    /// Forgets everything and centres the map on `origin` (same size).
    pub fn clear(&mut self, origin: Vec2) {
        self.corner = origin - Vec2::splat(0.5 * self.n as f32 * self.cell);
        self.occupancy.fill(0.0);
        self.seen_at.fill(f32::NEG_INFINITY);
    }

    fn index(&self, p: Vec2) -> Option<usize> {
        let q = (p - self.corner) / self.cell;
        (q.x >= 0.0 && q.y >= 0.0 && (q.x as usize) < self.n && (q.y as usize) < self.n)
            .then(|| q.y as usize * self.n + q.x as usize)
    }

    /// Writes what `grid` shows now (`values`, row-major, as [`SensorGrid::rasterize`] wrote
    /// them for a character at `position` facing `forward`) at time `now` (s): every map cell
    /// whose centre lies in the sensor's square takes the value of the sensor cell over it.
    pub fn record(
        &mut self,
        grid: &SensorGrid,
        values: &[f32],
        position: Vec2,
        forward: Vec2,
        now: f32,
    ) {
        let left = left_of(forward);
        let half = grid.size / 2.0;
        let sensor_cell = grid.size / grid.cells as f32;
        // The map cells under the sensor's square: within its half-diagonal.
        let reach = half * std::f32::consts::SQRT_2;
        let lo = ((position - self.corner - Vec2::splat(reach)) / self.cell).floor();
        let hi = ((position - self.corner + Vec2::splat(reach)) / self.cell).ceil();
        let last = self.n as f32 - 1.0;
        let (x0, y0) = (lo.x.max(0.0) as usize, lo.y.max(0.0) as usize);
        let (x1, y1) = (hi.x.min(last), hi.y.min(last));
        if x1 < 0.0 || y1 < 0.0 {
            return;
        }
        for y in y0..=y1 as usize {
            for x in x0..=x1 as usize {
                let world = self.corner + Vec2::new(x as f32 + 0.5, y as f32 + 0.5) * self.cell;
                let d = world - position;
                let (along_left, along_forward) = (d.dot(left) + half, d.dot(forward) + half);
                if along_left < 0.0 || along_forward < 0.0 {
                    continue;
                }
                let (col, row) = (
                    (along_left / sensor_cell) as usize,
                    (along_forward / sensor_cell) as usize,
                );
                if col < grid.cells && row < grid.cells {
                    let i = y * self.n + x;
                    self.occupancy[i] = values[row * grid.cells + col].min(1.0);
                    self.seen_at[i] = now;
                }
            }
        }
    }

    /// Writes `cells x cells` values over the square of `size` metres around a character at
    /// `position` facing `forward` (rows forward, columns to its left, as the sensor's), at
    /// time `now`: each the most occupied place seen in its cell, faded by the sighting's
    /// age; 0 where nothing was seen or the sighting has faded.
    pub fn observe(
        &self,
        cells: usize,
        size: f32,
        position: Vec2,
        forward: Vec2,
        now: f32,
        out: &mut [f32],
    ) {
        let left = left_of(forward);
        let out_cell = size / cells as f32;
        // Samples per side of an output cell: one per map cell, so no wall slips between.
        let k = (out_cell / self.cell).ceil().max(1.0) as usize;
        for row in 0..cells {
            for col in 0..cells {
                let mut most = 0f32;
                for sy in 0..k {
                    for sx in 0..k {
                        let c = Vec2::new(
                            col as f32 * out_cell + (sx as f32 + 0.5) * out_cell / k as f32,
                            row as f32 * out_cell + (sy as f32 + 0.5) * out_cell / k as f32,
                        ) - Vec2::splat(size / 2.0);
                        let Some(i) = self.index(position + left * c.x + forward * c.y) else {
                            continue;
                        };
                        let fade = 1.0 - (now - self.seen_at[i]) / self.fade_s;
                        if fade > 0.0 {
                            most = most.max(self.occupancy[i] * fade);
                        }
                    }
                }
                out[row * cells + col] = most;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sightings_fade_and_are_overwritten_by_newer_ones() {
        let grid = SensorGrid {
            cells: 2,
            size: 2.0,
            coverage: false,
        };
        let mut map = SeenMap::new(Vec2::ZERO, 5.0, 0.5, 10.0);
        map.record(&grid, &[1.0, 1.0, 1.0, 1.0], Vec2::ZERO, Vec2::Y, 0.0);
        let mut view = [0.0; 4];
        map.observe(2, 2.0, Vec2::ZERO, Vec2::Y, 5.0, &mut view);
        assert_eq!(view, [0.5; 4], "half faded after 5 of 10 s");
        map.observe(2, 2.0, Vec2::ZERO, Vec2::Y, 10.0, &mut view);
        assert_eq!(view, [0.0; 4], "gone after 10 s");
        // Seen free since: free, whatever was seen before.
        map.record(&grid, &[1.0, 0.0, 1.0, 1.0], Vec2::ZERO, Vec2::Y, 6.0);
        map.observe(2, 2.0, Vec2::ZERO, Vec2::Y, 6.0, &mut view);
        assert_eq!(view, [1.0, 0.0, 1.0, 1.0]);
        // Turned half round, the same places appear mirrored in both axes.
        map.observe(2, 2.0, Vec2::ZERO, -Vec2::Y, 6.0, &mut view);
        assert_eq!(view, [1.0, 1.0, 0.0, 1.0]);
        map.clear(Vec2::ZERO);
        map.observe(2, 2.0, Vec2::ZERO, Vec2::Y, 6.0, &mut view);
        assert_eq!(view, [0.0; 4]);
    }
}
