//! Seeded, portable random streams.
//!
//! Every random draw in cpsbench comes from a [`Rng`] derived from a seed and a
//! *stream name* (for example `"reset"`, `"obs-noise"`, `"policy-init"`). Deriving
//! independent streams by name, instead of sharing one generator, is what makes a
//! run a pure function of its config: adding a noise source never shifts the
//! draws of another, and matrix cells never share state across threads.

use rand::{Rng as _, SeedableRng};
use rand_distr::{Distribution, StandardNormal};

/// The generator used everywhere: ChaCha8 is portable (same stream on every
/// platform and word size) and fast enough for per-step noise.
pub type Rng = rand_chacha::ChaCha8Rng;

/// 64-bit FNV-1a, used to turn stream names and cell keys into seeds.
/// Stable across Rust versions, unlike `std::hash`.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// SplitMix64 finaliser: spreads nearby seeds (0, 1, 2…) over the whole space.
pub fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A generator for the named stream of `seed`.
pub fn stream(seed: u64, name: &str) -> Rng {
    Rng::seed_from_u64(mix(seed ^ fnv1a(name.as_bytes())))
}

/// Uniform draw in `[lo, hi)`.
pub fn uniform(rng: &mut Rng, lo: f64, hi: f64) -> f64 {
    // 53 random mantissa bits: exact, portable, no rejection loop.
    let u = (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
    lo + (hi - lo) * u
}

/// Standard normal draw.
pub fn normal(rng: &mut Rng) -> f64 {
    StandardNormal.sample(rng)
}

/// Draws an index from a categorical distribution given by `probs`
/// (non-negative, summing to ~1). Falls back to the last index on rounding.
pub fn categorical(rng: &mut Rng, probs: &[f64]) -> usize {
    let u = uniform(rng, 0.0, 1.0);
    let mut acc = 0.0;
    for (i, p) in probs.iter().enumerate() {
        acc += p;
        if u < acc {
            return i;
        }
    }
    probs.len() - 1
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let a: Vec<u64> = (0..4).map(|_| stream(7, "x").next_u64()).collect();
        assert!(a.windows(2).all(|w| w[0] == w[1]));
        assert_ne!(stream(7, "x").next_u64(), stream(7, "y").next_u64());
        assert_ne!(stream(7, "x").next_u64(), stream(8, "x").next_u64());
    }

    #[test]
    fn uniform_stays_in_range() {
        let mut r = stream(1, "u");
        for _ in 0..10_000 {
            let v = uniform(&mut r, -0.05, 0.05);
            assert!((-0.05..0.05).contains(&v));
        }
    }
}
