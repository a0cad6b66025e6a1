//! Where a random stream stands, so that a saved run continues on the very numbers it would
//! have drawn.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Position of a ChaCha8 stream.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct RngState {
    /// The 32-byte ChaCha8 seed.
    pub seed: [u8; 32],
    /// Stream number.
    pub stream: u64,
    /// Position in the stream, in 32-bit words.
    pub word_pos: u128,
}

impl RngState {
    /// Captures where `rng` stands.
    pub fn of(rng: &ChaCha8Rng) -> Self {
        Self {
            seed: rng.get_seed(),
            stream: rng.get_stream(),
            word_pos: rng.get_word_pos(),
        }
    }

    /// A generator at exactly the captured position.
    pub fn restore(&self) -> ChaCha8Rng {
        let mut rng = ChaCha8Rng::from_seed(self.seed);
        rng.set_stream(self.stream);
        rng.set_word_pos(self.word_pos);
        rng
    }
}

#[cfg(test)]
mod tests {
    use rand::Rng;

    use super::*;

    #[test]
    fn a_restored_stream_draws_what_the_original_draws_next() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        rng.set_stream(3);
        // An odd number of 32-bit words, so the position is not on a block boundary.
        let _: u32 = rng.gen();
        let _: f64 = rng.gen();
        let saved = RngState::of(&rng);
        let json = serde_json::to_string(&saved).unwrap();
        let mut back: ChaCha8Rng = serde_json::from_str::<RngState>(&json).unwrap().restore();
        let ahead: Vec<u64> = (0..9).map(|_| rng.gen()).collect();
        let replay: Vec<u64> = (0..9).map(|_| back.gen()).collect();
        assert_eq!(ahead, replay);
    }
}
