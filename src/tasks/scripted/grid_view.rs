//! The sensor grid as the scripted planners read it: cells, their centres and neighbours,
//! and shortest paths over the free ones.

use crate::tasks::obstacles::boxes::SensorGrid;
use glam::Vec2;
use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::f32::consts::SQRT_2;

/// The sensor grid's two channels, with the cell arithmetic the planners share.
pub(super) struct GridView<'a> {
    pub(super) grid: &'a SensorGrid,
    pub(super) cells: &'a [f32],
    pub(super) ahead: &'a [f32],
}

impl GridView<'_> {
    pub(super) fn occupied(&self, i: usize) -> bool {
        self.cells[i] > 0.0 || self.ahead_occupied(i)
    }

    pub(super) fn ahead_occupied(&self, i: usize) -> bool {
        self.ahead.get(i).is_some_and(|&a| a > 0.0)
    }

    pub(super) fn center(&self, i: usize) -> Vec2 {
        let n = self.grid.cells;
        self.grid.cell_center(i / n, i % n)
    }

    pub(super) fn on_border(&self, i: usize) -> bool {
        let n = self.grid.cells;
        let (r, c) = (i / n, i % n);
        r == 0 || c == 0 || r == n - 1 || c == n - 1
    }

    /// The cell holding `p` (character frame), if the grid does.
    pub(super) fn cell_of(&self, p: Vec2) -> Option<usize> {
        let n = self.grid.cells;
        let half = self.grid.size / 2.0;
        if p.x.abs() >= half || p.y.abs() >= half {
            return None;
        }
        let q = (p + Vec2::splat(half)) / (self.grid.size / n as f32);
        Some((q.y as usize).min(n - 1) * n + (q.x as usize).min(n - 1))
    }

    /// The up to 8 cells around cell `i`.
    pub(super) fn neighbours(&self, i: usize) -> impl Iterator<Item = usize> + '_ {
        let n = self.grid.cells as isize;
        let (r, c) = ((i as isize) / n, (i as isize) % n);
        NEIGHBOURS.iter().filter_map(move |&(dr, dc)| {
            let (rr, cc) = (r + dr, c + dc);
            (rr >= 0 && cc >= 0 && rr < n && cc < n).then_some((rr * n + cc) as usize)
        })
    }

    /// Cells that are occupied or touch an occupied cell: the character is ~one cell wide.
    pub(super) fn blocked(&self) -> Vec<bool> {
        let n = self.grid.cells;
        (0..n * n)
            .map(|i| self.occupied(i) || self.neighbours(i).any(|j| self.occupied(j)))
            .collect()
    }

    /// Dijkstra over the free cells (8-connected) from `sources` (cell, starting cost):
    /// each cell's cost and the cell it was reached from (`usize::MAX` for a source).
    pub(super) fn shortest_paths(
        &self,
        blocked: &[bool],
        sources: impl IntoIterator<Item = (usize, f32)>,
    ) -> (Vec<f32>, Vec<usize>) {
        let n = self.grid.cells;
        let cell = self.grid.size / n as f32;
        let mut dist = vec![f32::INFINITY; n * n];
        let mut parent = vec![usize::MAX; n * n];
        let mut heap = BinaryHeap::with_capacity(n * n);
        for (i, d) in sources {
            if d < dist[i] {
                dist[i] = d;
                // Non-negative f32s order like their bit patterns.
                heap.push(Reverse((d.to_bits(), i)));
            }
        }
        while let Some(Reverse((d_bits, i))) = heap.pop() {
            if f32::from_bits(d_bits) > dist[i] {
                continue; // a stale entry
            }
            for j in self.neighbours(i) {
                if blocked[j] {
                    continue;
                }
                let diagonal = j / n != i / n && j % n != i % n;
                let d = dist[i] + if diagonal { cell * SQRT_2 } else { cell };
                if d < dist[j] {
                    dist[j] = d;
                    parent[j] = i;
                    heap.push(Reverse((d.to_bits(), j)));
                }
            }
        }
        (dist, parent)
    }
}

const NEIGHBOURS: [(isize, isize); 8] = [
    (-1, 0),
    (1, 0),
    (0, -1),
    (0, 1),
    (-1, -1),
    (-1, 1),
    (1, -1),
    (1, 1),
];
