//! Exact nearest-neighbour search over the normalized features of the searchable frames.
//!
//! [`BlockSearch`](crate::motion::block_search::BlockSearch) (bounding boxes over blocks of
//! frames) is what the matcher runs; [`KdSearch`] (kiddo's immutable k-d tree) is the rival it
//! is measured against (`mmrl bench search`), and [`BruteForce`] the reference both are tested
//! against.
//!
//! ```no_run
//! # use mmrl::motion::{database::Database, settings::MotionConfig, search::KdSearch};
//! let db = Database::load(&MotionConfig::default()).unwrap();
//! let search = KdSearch::new(&db);
//! let best = search.nearest(&db.features[100]);
//! assert_eq!(best.cost, 0.0);
//! ```

use crate::motion::database::Database;
use crate::motion::features::{Feature, FEATURE_DIM};
use crate::motion::pca::principal_axes;
use kiddo::immutable::float::kdtree::ImmutableKdTree;
use kiddo::SquaredEuclidean;

/// A search result: a database frame and its squared distance to the query.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Match {
    pub frame: usize,
    pub cost: f32,
}

/// Squared Euclidean distance, the cost motion matching minimizes.
#[inline]
pub fn squared_distance(a: &Feature, b: &Feature) -> f32 {
    let mut s = 0.0;
    for d in 0..FEATURE_DIM {
        let e = a[d] - b[d];
        s += e * e;
    }
    s
}

/// Points per k-d tree leaf: measured on the mirrored Bandai database (66k frames), 128
/// answers the scripted controller's queries ~25% faster than kiddo's usual 32.
const LEAF_SIZE: usize = 128;

/// k-d tree over the searchable frames, in principal axes (see [`crate::motion::pca`]).
pub struct KdSearch {
    tree: ImmutableKdTree<f32, u32, FEATURE_DIM, LEAF_SIZE>,
    /// Rows: principal axes, by decreasing variance.
    axes: [Feature; FEATURE_DIM],
    /// Tree item -> database frame.
    frames: Vec<u32>,
    /// The searchable frames' features, by tree item, to report costs in feature space.
    features: Vec<Feature>,
}

impl KdSearch {
    pub fn new(db: &Database) -> KdSearch {
        let features: Vec<Feature> = db
            .searchable
            .iter()
            .map(|&f| db.features[f as usize])
            .collect();
        let axes = principal_axes(&features).map(|row| row.map(|v| v as f32));
        let rotated: Vec<Feature> = features.iter().map(|f| rotate(&axes, f)).collect();
        KdSearch {
            tree: ImmutableKdTree::new_from_slice(&rotated),
            axes,
            frames: db.searchable.clone(),
            features,
        }
    }

    /// The searchable frame nearest to `query`.
    pub fn nearest(&self, query: &Feature) -> Match {
        let n = self
            .tree
            .nearest_one::<SquaredEuclidean>(&rotate(&self.axes, query));
        let item = n.item as usize;
        Match {
            frame: self.frames[item] as usize,
            cost: squared_distance(query, &self.features[item]),
        }
    }
}

impl KdSearch {
    /// The searchable frame nearest to `query` if its cost is below `bound` (as when the
    /// frame playing now costs `bound`: the tree then prunes from the start, and a tie with
    /// the frame playing is no reason to jump).
    pub fn nearest_within(&self, query: &Feature, bound: f32) -> Option<Match> {
        let found = self.tree.nearest_n_within_exclusive::<SquaredEuclidean>(
            &rotate(&self.axes, query),
            bound,
            std::num::NonZero::<usize>::MIN,
            false,
            false,
        );
        found.first().map(|n| {
            let item = n.item as usize;
            Match {
                frame: self.frames[item] as usize,
                cost: squared_distance(query, &self.features[item]),
            }
        })
    }
}

/// `axes * f`: the feature in principal-axis coordinates.
#[inline]
fn rotate(axes: &[Feature; FEATURE_DIM], f: &Feature) -> Feature {
    std::array::from_fn(|r| {
        let mut s = 0.0;
        for d in 0..FEATURE_DIM {
            s += axes[r][d] * f[d];
        }
        s
    })
}

/// Scans every searchable frame: slow, obviously right.
pub struct BruteForce<'a> {
    db: &'a Database,
}

impl<'a> BruteForce<'a> {
    pub fn new(db: &'a Database) -> Self {
        Self { db }
    }

    pub fn nearest(&self, query: &Feature) -> Match {
        let mut best = Match {
            frame: usize::MAX,
            cost: f32::INFINITY,
        };
        for &f in &self.db.searchable {
            let cost = squared_distance(query, &self.db.features[f as usize]);
            if cost < best.cost {
                best = Match {
                    frame: f as usize,
                    cost,
                };
            }
        }
        best
    }
}

/// Whether two answers to one query agree: the same frame, or an exact tie in cost (up to
/// float rounding of the distance sum).
pub fn agree(a: &Match, b: &Match) -> bool {
    a.frame == b.frame || (a.cost - b.cost).abs() <= 1e-5 * a.cost.max(b.cost).max(1.0)
}
