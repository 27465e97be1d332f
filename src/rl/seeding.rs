//! Seeds and RNG state: every random stream of training derives from the run seed, so a run
//! does not depend on scheduling, and every stream's state can be saved and restored.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

fn splitmix64(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// Seed of episode number `episode` of env `env` in a run seeded `seed`.
pub fn episode_seed(seed: u64, env: usize, episode: u64) -> u64 {
    splitmix64(splitmix64(seed ^ 0x5EED_0000_E715_0DE5) ^ splitmix64((env as u64) << 40 ^ episode))
}

/// The RNG of purpose `stream` (0 = minibatch shuffling, 1 + i = action noise of env i).
pub(crate) fn rng_for(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(splitmix64(seed));
    rng.set_stream(stream);
    rng
}

/// A ChaCha8 RNG's exact position, for checkpoints.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct RngState {
    /// 32-byte seed, hex.
    pub seed: String,
    pub stream: u64,
    /// Word position (u128), decimal.
    pub word_pos: String,
}

impl RngState {
    pub fn of(rng: &ChaCha8Rng) -> Self {
        let seed = rng.get_seed().iter().map(|b| format!("{b:02x}")).collect();
        Self {
            seed,
            stream: rng.get_stream(),
            word_pos: rng.get_word_pos().to_string(),
        }
    }

    pub fn restore(&self) -> Result<ChaCha8Rng, String> {
        let bad = || format!("bad RNG state {self:?}");
        if self.seed.len() != 64 {
            return Err(bad());
        }
        let mut seed = [0u8; 32];
        for (i, b) in seed.iter_mut().enumerate() {
            *b = u8::from_str_radix(&self.seed[2 * i..2 * i + 2], 16).map_err(|_| bad())?;
        }
        let mut rng = ChaCha8Rng::from_seed(seed);
        rng.set_stream(self.stream);
        rng.set_word_pos(self.word_pos.parse().map_err(|_| bad())?);
        Ok(rng)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn rng_state_round_trips() {
        let mut rng = rng_for(3, 7);
        let _: u64 = rng.random();
        let state = RngState::of(&rng);
        let mut back = state.restore().unwrap();
        assert_eq!(rng.random::<u64>(), back.random::<u64>());
    }
}
