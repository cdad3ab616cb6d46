//! Seeded random streams. Every consumer derives its own ChaCha stream from
//! (seed, purpose, index), so results never depend on thread count or scheduling order.

use rand::SeedableRng;
pub use rand_chacha::ChaCha8Rng as Rng;

/// FNV-1a: a stable hash, unlike `std`'s hasher, whose output may change between releases.
fn fnv1a(text: &str) -> u64 {
    text.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    })
}

/// The random stream for one purpose (e.g. "maze-reset") and one index (episode, worker).
pub fn stream(seed: u64, purpose: &str, index: u64) -> Rng {
    let mut rng = Rng::seed_from_u64(seed ^ fnv1a(purpose).rotate_left(17));
    rng.set_stream(index);
    rng
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng as _;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let a: u64 = stream(7, "reset", 0).random();
        let b: u64 = stream(7, "reset", 0).random();
        let c: u64 = stream(7, "reset", 1).random();
        let d: u64 = stream(7, "noise", 0).random();
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_ne!(a, d);
    }
}
