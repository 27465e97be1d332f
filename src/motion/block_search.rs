//! Exact nearest-neighbour search by bounding boxes over blocks of frames.
//!
//! The searchable frames are ordered so that frames near in feature space sit together
//! (a median split on the widest feature, recursively), cut into leaves of [`LEAF`] frames,
//! and the leaves grouped [`FANOUT`] at a time, level above level, into a tree of
//! axis-aligned bounding boxes. A query descends it nearest box first and skips every box
//! whose distance already exceeds the best frame found. Leaves store their features as a
//! structure of arrays (`[dimension][frame]`), so the distance of 16 frames is one loop over
//! 27 dimensions of 16-wide sums that the compiler vectorizes.
//!
//! The answer is exactly [`BruteForce`](crate::motion::search::BruteForce)'s: every distance
//! is summed over the dimensions in the same order as [`squared_distance`], a box's distance
//! rounds to no more than any of its frames' (so a box is skipped only when none of its frames
//! could win), and equal costs go to the lowest frame index.
//!
//! ```no_run
//! # use mmrl::motion::{database::Database, settings::MotionConfig, block_search::BlockSearch};
//! let db = Database::load(&MotionConfig::default()).unwrap();
//! let search = BlockSearch::new(&db);
//! let best = search.nearest(&db.features[100]);
//! assert_eq!((best.frame, best.cost), (100, 0.0));
//! // As the matcher asks: only a frame that beats the frame playing now (cost 0.5).
//! let better = search.nearest_within(&db.features[100], 0.5);
//! ```
//!
//! [`squared_distance`]: crate::motion::search::squared_distance

use crate::motion::database::Database;
use crate::motion::features::{Feature, FEATURE_DIM};
use crate::motion::search::Match;

/// Frames per leaf: one 16-wide distance loop.
pub const LEAF: usize = 16;
/// Children per box above the leaves.
pub const FANOUT: usize = 4;
/// Frame id of the padding that fills the last leaf.
const EMPTY: u32 = u32::MAX;

/// Bounding boxes over blocks of frames, searched exactly.
pub struct BlockSearch {
    /// `[leaf][dimension][LEAF]`: the features of the leaves' frames (padding: infinity).
    leaf_features: Vec<[[f32; LEAF]; FEATURE_DIM]>,
    /// `[leaf][LEAF]`: database frame of each slot.
    leaf_frames: Vec<[u32; LEAF]>,
    /// Levels of boxes from the leaves up: `levels[0][i]` bounds leaf `i`, and box `i` of
    /// level `l + 1` bounds boxes `FANOUT * i ..` of level `l`.
    levels: Vec<Vec<Bounds>>,
}

/// An axis-aligned box in feature space (empty: `lo` = +inf, `hi` = -inf).
#[derive(Clone, Copy)]
struct Bounds {
    lo: Feature,
    hi: Feature,
}

impl Bounds {
    const EMPTY: Bounds = Bounds {
        lo: [f32::INFINITY; FEATURE_DIM],
        hi: [f32::NEG_INFINITY; FEATURE_DIM],
    };

    fn include(&mut self, f: &Feature) {
        for d in 0..FEATURE_DIM {
            self.lo[d] = self.lo[d].min(f[d]);
            self.hi[d] = self.hi[d].max(f[d]);
        }
    }

    fn union(&mut self, o: &Bounds) {
        for d in 0..FEATURE_DIM {
            self.lo[d] = self.lo[d].min(o.lo[d]);
            self.hi[d] = self.hi[d].max(o.hi[d]);
        }
    }

    /// Squared distance from `q` to the box, summed in dimension order: never above the
    /// rounded distance of a point inside, since each term is the rounded gap to the nearer
    /// face, no larger than the gap to the point. Infinite for an empty box.
    #[inline]
    fn distance(&self, q: &Feature) -> f32 {
        let mut s = 0.0;
        for d in 0..FEATURE_DIM {
            let gap = (self.lo[d] - q[d]).max(q[d] - self.hi[d]).max(0.0);
            s += gap * gap;
        }
        s
    }
}

/// The best frame so far; a frame wins with a lower cost, or an equal one and a lower index.
#[derive(Clone, Copy)]
struct Best {
    cost: f32,
    frame: u32,
    found: bool,
}

impl Best {
    #[inline]
    fn offer(&mut self, cost: f32, frame: u32) {
        if cost < self.cost || (self.found && cost == self.cost && frame < self.frame) {
            *self = Best {
                cost,
                frame,
                found: true,
            };
        }
    }
}

impl BlockSearch {
    pub fn new(db: &Database) -> BlockSearch {
        let mut order: Vec<u32> = db.searchable.clone();
        let features = &db.features;
        split(&mut order, features);
        let leaves = order.len().div_ceil(LEAF);
        let mut leaf_features = vec![[[f32::INFINITY; LEAF]; FEATURE_DIM]; leaves];
        let mut leaf_frames = vec![[EMPTY; LEAF]; leaves];
        let mut bottom = vec![Bounds::EMPTY; leaves];
        for (slot, &frame) in order.iter().enumerate() {
            let (leaf, lane) = (slot / LEAF, slot % LEAF);
            let f = &features[frame as usize];
            for d in 0..FEATURE_DIM {
                leaf_features[leaf][d][lane] = f[d];
            }
            leaf_frames[leaf][lane] = frame;
            bottom[leaf].include(f);
        }
        let mut levels = vec![bottom];
        while levels.last().is_some_and(|l| l.len() > FANOUT) {
            let below = levels.last().unwrap();
            let above = below
                .chunks(FANOUT)
                .map(|children| {
                    let mut b = Bounds::EMPTY;
                    children.iter().for_each(|c| b.union(c));
                    b
                })
                .collect();
            levels.push(above);
        }
        BlockSearch {
            leaf_features,
            leaf_frames,
            levels,
        }
    }

    /// The searchable frame nearest to `query` (ties: the lowest frame index).
    pub fn nearest(&self, query: &Feature) -> Match {
        self.search(query, f32::INFINITY)
            .expect("a database has searchable frames")
    }

    /// The searchable frame nearest to `query` if its cost is below `bound` (as when the
    /// frame playing now costs `bound`: the search prunes from the start, and a tie with the
    /// frame playing is no reason to jump).
    pub fn nearest_within(&self, query: &Feature, bound: f32) -> Option<Match> {
        self.search(query, bound)
    }

    fn search(&self, query: &Feature, bound: f32) -> Option<Match> {
        let mut best = Best {
            cost: bound,
            frame: EMPTY,
            found: false,
        };
        let top = self.levels.len() - 1;
        let roots = self.levels[top].len();
        self.visit(top, 0..roots, query, &mut best);
        best.found.then_some(Match {
            frame: best.frame as usize,
            cost: best.cost,
        })
    }

    /// Visits boxes `range` of `level`, nearest first, skipping those that cannot hold a
    /// frame better than `best`.
    fn visit(&self, level: usize, range: std::ops::Range<usize>, q: &Feature, best: &mut Best) {
        let mut near = [(0f32, 0usize); FANOUT];
        let n = range.len();
        for (slot, i) in near.iter_mut().zip(range) {
            *slot = (self.levels[level][i].distance(q), i);
        }
        let near = &mut near[..n];
        near.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
        for &(d, i) in near.iter() {
            // Equal distance may still hold an equal cost at a lower frame index.
            if d > best.cost || (d == best.cost && !best.found) {
                break;
            }
            if level == 0 {
                self.scan_leaf(i, q, best);
            } else {
                let below = self.levels[level - 1].len();
                let first = i * FANOUT;
                self.visit(level - 1, first..(first + FANOUT).min(below), q, best);
            }
        }
    }

    /// The cost of every frame of leaf `i`, offered to `best`.
    #[inline]
    fn scan_leaf(&self, i: usize, q: &Feature, best: &mut Best) {
        let features = &self.leaf_features[i];
        let mut cost = [0f32; LEAF];
        for d in 0..FEATURE_DIM {
            let (x, row) = (q[d], &features[d]);
            for lane in 0..LEAF {
                let e = row[lane] - x;
                cost[lane] += e * e;
            }
        }
        for (lane, &c) in cost.iter().enumerate() {
            best.offer(c, self.leaf_frames[i][lane]);
        }
    }
}

/// Orders `frames` so that each run of [`LEAF`] (and of `LEAF * FANOUT^k`) is compact: a
/// median split on the feature dimension of widest spread, recursively, at multiples of
/// the leaf size.
fn split(frames: &mut [u32], features: &[Feature]) {
    if frames.len() <= LEAF {
        return;
    }
    let mut bounds = Bounds::EMPTY;
    frames
        .iter()
        .for_each(|&f| bounds.include(&features[f as usize]));
    let widest = (0..FEATURE_DIM)
        .max_by(|&a, &b| (bounds.hi[a] - bounds.lo[a]).total_cmp(&(bounds.hi[b] - bounds.lo[b])))
        .unwrap_or(0);
    // The largest block of whole subtrees that fits in the left half.
    let mut unit = LEAF;
    while unit * FANOUT * 2 <= frames.len() {
        unit *= FANOUT;
    }
    let mid = (frames.len() / 2).div_ceil(unit) * unit;
    let mid = mid.clamp(LEAF, frames.len() - 1);
    frames.select_nth_unstable_by(mid, |&a, &b| {
        features[a as usize][widest].total_cmp(&features[b as usize][widest])
    });
    let (left, right) = frames.split_at_mut(mid);
    split(left, features);
    split(right, features);
}
