//! Seeded random streams. Every consumer derives its own ChaCha stream from
//! (seed, purpose, index), so results never depend on thread count or scheduling order.
#![warn(missing_docs)]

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

/// The seed of one (seed, task) run: every stream and network seed of a target-task run is
/// derived from it, so two tasks of one seed share no exploration noise, reset noise or initial
/// weights. SplitMix64's finaliser over the pair; task 0 does not map to the bare seed.
pub fn task_seed(seed: u64, task: u64) -> u64 {
    let mut z = seed ^ fnv1a("task").wrapping_add(task.wrapping_mul(0x9e37_79b9_7f4a_7c15));
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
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

    #[test]
    fn task_seeds_differ_across_tasks_and_seeds() {
        let mut seen = std::collections::BTreeSet::new();
        for seed in 0..5 {
            for task in 0..10 {
                assert!(
                    seen.insert(task_seed(seed, task)),
                    "({seed}, {task}) collides"
                );
            }
        }
        assert_ne!(task_seed(0, 0), 0);
        assert_eq!(task_seed(3, 4), task_seed(3, 4));
    }
}
