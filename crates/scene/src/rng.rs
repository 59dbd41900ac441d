//! Counter-based randomness: one independent ChaCha8 stream per item (a drop, a view), keyed by
//! the run's seed and a domain tag and selected by the item's index, so an item's numbers do not
//! depend on which thread draws them or in which order.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The stream of item `index` of a run seeded with `seed`, in `domain`.
pub(crate) fn stream(domain: u64, seed: u64, index: u64) -> ChaCha8Rng {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    key[8..16].copy_from_slice(&domain.to_le_bytes());
    let mut rng = ChaCha8Rng::from_seed(key);
    rng.set_stream(index);
    rng
}
