//! The obstacle task's layouts: boxes drawn clear of the start and the goal, redrawn until
//! the goal can be reached, and the check that a config can be laid out at all.

use super::{ground, ObstacleEnv};
use crate::tasks::obstacles::boxes::MovingBox;
use glam::Vec2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Most boxes drawn for one place in a layout, each too near the start or the goal, before
/// the layout gives up.
pub const MAX_BOX_DRAWS: usize = 1000;
/// Most layouts drawn for one episode, each with the goal walled off, before it gives up.
pub const MAX_LAYOUT_DRAWS: usize = 1000;

/// Boxes that cannot be laid out as the config asks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum LayoutError {
    #[error(
        "no box clear of the start and the goal in {MAX_BOX_DRAWS} draws: a larger \
         task.area_size, or a smaller task.clearance_m, task.character_radius_m or \
         task.obstacle_max_length"
    )]
    NoClearBox,
    #[error(
        "no passable layout in {MAX_LAYOUT_DRAWS} draws: fewer, shorter or thinner boxes \
         (task.obstacle_count, task.obstacle_max_length, task.obstacle_width), a smaller \
         task.character_radius_m or a larger task.area_size"
    )]
    NoPassableLayout,
}

impl ObstacleEnv {
    /// One random box clear of the start and the goal (still with probability
    /// `still_share`), or `None` after [`MAX_BOX_DRAWS`] boxes that were not.
    fn sample_box(&self, rng: &mut impl Rng) -> Option<MovingBox> {
        let c = self.config();
        let half = c.area_size / 2.0;
        let goal = ground(self.inner.goal);
        let clear = c.clearance_m + c.character_radius_m;
        let length = 0.5f32.min(c.obstacle_max_length)..=c.obstacle_max_length;
        let width = c.obstacle_width[0]..=c.obstacle_width[1];
        let mut b = (0..MAX_BOX_DRAWS).find_map(|_| {
            let b = MovingBox {
                center: self.origin
                    + Vec2::new(rng.random_range(-half..half), rng.random_range(-half..half)),
                axis: Vec2::from_angle(rng.random_range(0.0..std::f32::consts::PI)),
                half_extents: Vec2::new(
                    rng.random_range(length.clone()) / 2.0,
                    rng.random_range(width.clone()) / 2.0,
                ),
                velocity: Vec2::from_angle(rng.random_range(0.0..std::f32::consts::TAU))
                    * rng.random_range(0.0..=1.0f32)
                    * self.max_speed,
            };
            (b.distance(self.origin) >= clear && b.distance(goal) >= clear).then_some(b)
        })?;
        // No draw is spent on standing still at a share of 0: those layouts are as before.
        if self.still_share > 0.0 && rng.random::<f32>() < self.still_share {
            b.velocity = Vec2::ZERO;
        }
        Some(b)
    }

    /// Draws layouts of `count` boxes until the goal can be reached from the start, at most
    /// [`MAX_LAYOUT_DRAWS`] of them. Leaves `paths` solved for the layout drawn.
    fn try_layout(&mut self, count: usize, rng: &mut impl Rng) -> Result<(), LayoutError> {
        let radius = self.config().character_radius_m;
        let goal = ground(self.inner.goal);
        self.paths.recenter(self.origin);
        for _ in 0..MAX_LAYOUT_DRAWS {
            self.layouts += 1;
            self.boxes.clear();
            for _ in 0..count {
                let b = self.sample_box(rng).ok_or(LayoutError::NoClearBox)?;
                self.boxes.push(b);
            }
            self.paths.compute(&self.boxes, radius, goal, None);
            if self.paths.connects(self.origin, goal) {
                return Ok(());
            }
            self.layouts_resampled += 1;
        }
        Err(LayoutError::NoPassableLayout)
    }

    /// A layout of `box_count` boxes with a way through; should none be found (a config at
    /// the edge of the possible that [`Self::check_layouts`] let pass), one of fewer boxes,
    /// halving the count until one is (or there are none), counted in `layouts_thinned`.
    pub(super) fn sample_layout(&mut self, rng: &mut impl Rng) {
        let mut count = self.box_count;
        while self.try_layout(count, rng).is_err() && count > 0 {
            self.layouts_thinned += 1;
            count /= 2;
        }
    }

    /// Whether the config's boxes can be laid out with a way through: one episode's start and
    /// goal (from `seed`) and up to [`MAX_LAYOUT_DRAWS`] layouts of `task.obstacle_count`
    /// boxes. Commands call it once before they run, so that an impossible config is an error
    /// that says what to change, not a run that never gets going.
    pub fn check_layouts(&mut self, seed: u64) -> Result<(), LayoutError> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        self.inner.reset_episode(&mut rng);
        self.origin = ground(self.inner.matcher.root_position);
        let result = self.try_layout(self.config().obstacle_count, &mut rng);
        self.boxes.clear();
        result
    }
}
