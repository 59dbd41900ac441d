//! Counter-based randomness: one independent stream per initial pose.
//!
//! Each initial pose draws from a ChaCha8 stream keyed by the run's seed and selected by the
//! pose's index, so pose `i` is the same whether it is computed alone, in a shard, or in a full
//! run on any number of threads.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Domain tag mixed into the key so that other users of the same seed get unrelated streams.
const DOMAIN: u64 = 0x6465_7867_7261_7370; // "dexgrasp"

/// The random stream of initial pose `index` of a run seeded with `seed`.
pub fn pose_rng(seed: u64, index: u64) -> ChaCha8Rng {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    key[8..16].copy_from_slice(&DOMAIN.to_le_bytes());
    let mut rng = ChaCha8Rng::from_seed(key);
    rng.set_stream(index);
    rng
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn streams_depend_on_seed_and_index_only() {
        let a: Vec<u64> = (0..4).map(|_| pose_rng(7, 3).gen()).collect();
        let b: Vec<u64> = (0..4).map(|_| pose_rng(7, 3).gen()).collect();
        assert_eq!(a, b);
        let first = |seed, index| pose_rng(seed, index).gen::<u64>();
        assert_ne!(first(7, 3), first(7, 4));
        assert_ne!(first(7, 3), first(8, 3));
    }
}
