//! The layout of the numbers a policy reads: what a task writes and a bundle's manifest
//! records.

/// What an observation is made of, so a network can split it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct ObservationSpec {
    /// Length of the flat state vector (e.g. 17 for the goal task).
    pub state: usize,
    /// Optional occupancy grid `[channels, height, width]`, stored first in the observation,
    /// row-major, before the state vector.
    pub grid: Option<[usize; 3]>,
    /// Numbers after the state that only the value network reads (privileged inputs of an
    /// asymmetric critic, known in simulation but not to the character): the policy never
    /// sees them, so its actions do not depend on them.
    #[serde(default)]
    pub critic: usize,
}

impl ObservationSpec {
    /// Total number of floats in one observation.
    pub fn size(&self) -> usize {
        self.grid_len() + self.state + self.critic
    }

    /// Floats of the grid, first in the observation (0 without one).
    pub fn grid_len(&self) -> usize {
        self.grid.map_or(0, |[c, h, w]| c * h * w)
    }

    /// Floats after the grid, which the observation normalizer scales: the state and the
    /// critic's inputs.
    pub fn normalized(&self) -> usize {
        self.state + self.critic
    }
}
