//! The taught states of earlier rollouts (`ppo.teacher_memory`), which the teacher term fits
//! alongside the current rollout's: DAgger's aggregated dataset, bounded to the last few
//! rollouts. Without it each state is imitated only during the epochs of its own update.
//!
//! A ring buffer of rows allocated up front; observations are kept normalized as the policy
//! saw them (with the statistics of their own rollout, which move little over a few updates).

use std::ops::Range;

use rand::Rng;

use super::rollout::Rollout;

/// Rows of taught states: observations and the teacher's actions, and with mirror images
/// (`ppo.teacher_mirror`) each state's mirror and its mirrored answer (else empty).
#[derive(Debug, Clone, Default)]
pub struct TaughtStates {
    pub obs: Vec<f32>,
    pub teacher_actions: Vec<f32>,
    pub mirrored_obs: Vec<f32>,
    pub mirrored_teacher_actions: Vec<f32>,
}

impl TaughtStates {
    fn with_rows(rows: usize, obs_dim: usize, act_dim: usize, mirror: bool) -> Self {
        let mirrored = if mirror { rows } else { 0 };
        Self {
            obs: vec![0.0; rows * obs_dim],
            teacher_actions: vec![0.0; rows * act_dim],
            mirrored_obs: vec![0.0; mirrored * obs_dim],
            mirrored_teacher_actions: vec![0.0; mirrored * act_dim],
        }
    }

    pub fn clear(&mut self) {
        self.obs.clear();
        self.teacher_actions.clear();
        self.mirrored_obs.clear();
        self.mirrored_teacher_actions.clear();
    }

    pub fn is_empty(&self) -> bool {
        self.teacher_actions.is_empty()
    }
}

/// The last `rollouts` rollouts' taught states (those with a teacher action).
///
/// ```
/// use mmrl::rl::teacher_memory::TeacherMemory;
/// // 4 rollouts of 256 states, 17-d observations, 12-d actions, no mirror images.
/// let memory = TeacherMemory::new(4, 256, 17, 12, false);
/// assert_eq!((memory.len(), memory.capacity()), (0, 4 * 256));
/// ```
#[derive(Debug, Clone)]
pub struct TeacherMemory {
    obs_dim: usize,
    act_dim: usize,
    /// `capacity` rows, allocated up front; the mirror buffers are empty without mirrors.
    rows: TaughtStates,
    len: usize,
    /// The row the next state overwrites.
    next: usize,
}

impl TeacherMemory {
    /// Room for `rollouts` rollouts of `batch` states each.
    pub fn new(
        rollouts: usize,
        batch: usize,
        obs_dim: usize,
        act_dim: usize,
        mirror: bool,
    ) -> Self {
        Self {
            obs_dim,
            act_dim,
            rows: TaughtStates::with_rows(rollouts * batch, obs_dim, act_dim, mirror),
            len: 0,
            next: 0,
        }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub fn capacity(&self) -> usize {
        self.rows
            .teacher_actions
            .len()
            .checked_div(self.act_dim)
            .unwrap_or(0)
    }

    fn mirrored(&self) -> bool {
        !self.rows.mirrored_obs.is_empty()
    }

    /// Adds the rollout's taught states, overwriting the oldest once full.
    pub fn push(&mut self, r: &Rollout) {
        let (od, ad, capacity, mirrored) =
            (self.obs_dim, self.act_dim, self.capacity(), self.mirrored());
        if capacity == 0 {
            return;
        }
        for k in (0..r.teacher_mask.len()).filter(|&k| r.teacher_mask[k] > 0.0) {
            let (to, rows) = (self.next, &mut self.rows);
            rows.obs[row(to, od)].copy_from_slice(&r.obs[row(k, od)]);
            rows.teacher_actions[row(to, ad)].copy_from_slice(&r.teacher_actions[row(k, ad)]);
            if mirrored {
                rows.mirrored_obs[row(to, od)].copy_from_slice(&r.mirrored_obs[row(k, od)]);
                rows.mirrored_teacher_actions[row(to, ad)]
                    .copy_from_slice(&r.mirrored_teacher_actions[row(k, ad)]);
            }
            self.next = (to + 1) % capacity;
            self.len = (self.len + 1).min(capacity);
        }
    }

    /// Fills `out` with `n` rows drawn uniformly (with replacement); empty if the memory is.
    pub fn sample(&self, n: usize, rng: &mut impl Rng, out: &mut TaughtStates) {
        out.clear();
        if self.len == 0 {
            return;
        }
        let (od, ad, rows) = (self.obs_dim, self.act_dim, &self.rows);
        for _ in 0..n {
            let i = rng.random_range(0..self.len);
            out.obs.extend_from_slice(&rows.obs[row(i, od)]);
            out.teacher_actions
                .extend_from_slice(&rows.teacher_actions[row(i, ad)]);
            if self.mirrored() {
                out.mirrored_obs
                    .extend_from_slice(&rows.mirrored_obs[row(i, od)]);
                out.mirrored_teacher_actions
                    .extend_from_slice(&rows.mirrored_teacher_actions[row(i, ad)]);
            }
        }
    }
}

/// Row `i` of a row-major buffer of `dim` numbers per row.
fn row(i: usize, dim: usize) -> Range<usize> {
    i * dim..(i + 1) * dim
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// A rollout of one env and `steps` states whose observation and teacher action are the
    /// state's label, `first + k`, taught where `taught(k)`.
    fn rollout(steps: usize, first: f32, taught: impl Fn(usize) -> bool) -> Rollout {
        let mut r = Rollout::new(1, steps, 2, 1, true, 0);
        for k in 0..steps {
            let label = first + k as f32;
            r.obs[2 * k..2 * k + 2].copy_from_slice(&[label, label]);
            r.teacher_actions[k] = label;
            r.mirrored_obs[2 * k..2 * k + 2].copy_from_slice(&[-label, label]);
            r.mirrored_teacher_actions[k] = -label;
            r.teacher_mask[k] = if taught(k) { 1.0 } else { 0.0 };
        }
        r
    }

    #[test]
    fn keeps_the_last_taught_states_and_draws_only_them() {
        let mut memory = TeacherMemory::new(2, 4, 2, 1, true);
        let mut out = TaughtStates::default();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        memory.sample(8, &mut rng, &mut out);
        assert!(out.is_empty(), "an empty memory draws nothing");

        // 2 of 4 taught, then 4 of 4: 6 states kept. The next rollout's 4 fill the memory
        // (capacity 8) and then overwrite the 2 oldest.
        memory.push(&rollout(4, 0.0, |k| k % 2 == 0)); // labels 0, 2
        memory.push(&rollout(4, 10.0, |_| true)); // 10..=13
        assert_eq!(memory.len(), 6);
        memory.push(&rollout(4, 20.0, |_| true)); // 22 and 23 overwrite 0 and 2
        assert_eq!(memory.len(), 8);
        let kept = [10.0, 11.0, 12.0, 13.0, 20.0, 21.0, 22.0, 23.0];

        memory.sample(200, &mut rng, &mut out);
        assert_eq!(out.teacher_actions.len(), 200);
        assert_eq!((out.obs.len(), out.mirrored_obs.len()), (400, 400));
        let mut seen = std::collections::BTreeSet::new();
        for (i, &label) in out.teacher_actions.iter().enumerate() {
            assert!(kept.contains(&label), "drew {label}, not one of {kept:?}");
            // Each row's parts stay together.
            assert_eq!(out.obs[2 * i..2 * i + 2], [label, label]);
            assert_eq!(out.mirrored_obs[2 * i..2 * i + 2], [-label, label]);
            assert_eq!(out.mirrored_teacher_actions[i], -label);
            seen.insert(label as i32);
        }
        assert_eq!(seen.len(), kept.len(), "200 draws reach all 8 kept states");
    }

    #[test]
    fn a_memory_of_no_rollouts_stays_empty() {
        let mut memory = TeacherMemory::new(0, 4, 2, 1, false);
        let mut r = rollout(4, 0.0, |_| true);
        r.mirrored_obs.clear();
        r.mirrored_teacher_actions.clear();
        memory.push(&r);
        assert!(memory.is_empty());
    }
}
