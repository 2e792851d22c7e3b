//! Each trial's own random generator (SPEC 9): seeded from (study seed, environment, force cap,
//! seed index) alone, through a stable hash, so that the order of trials, the number of threads
//! and the sharding never change a number.
//!
//! The hash is fixed here, not std's randomised `DefaultHasher`: FNV-1a (64-bit) over the
//! environment's name, then each 64-bit word (study seed, the bits of `g`, the bits of `a_max`,
//! the seed index) folded in with the SplitMix64 finaliser. The result seeds a `ChaCha8Rng`
//! through `SeedableRng::seed_from_u64`, which rand documents as portable.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// What identifies a trial's random stream.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialSeed<'a> {
    /// The study's seed (0 by default).
    pub study_seed: u64,
    /// The environment's name.
    pub environment: &'a str,
    /// The environment's gravity, m/s².
    pub gravity: f64,
    /// The force cap, N/kg.
    pub force_cap: f64,
    /// The seed index within (environment, force cap).
    pub seed: u64,
}

/// SplitMix64's finaliser: a bijective mix of 64 bits.
fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// FNV-1a, 64-bit.
fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

impl TrialSeed<'_> {
    /// The stable 64-bit hash of the trial's identity.
    pub fn hash(&self) -> u64 {
        let mut h = fnv1a(self.environment.as_bytes());
        for word in [self.study_seed, self.gravity.to_bits(), self.force_cap.to_bits(), self.seed] {
            h = splitmix64(h ^ word);
        }
        h
    }

    /// The trial's generator.
    pub fn rng(&self) -> ChaCha8Rng {
        ChaCha8Rng::seed_from_u64(self.hash())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PINNED: u64 = 17_471_417_742_617_786_232;

    fn seed(env: &str, cap: f64, k: u64) -> TrialSeed<'_> {
        TrialSeed { study_seed: 0, environment: env, gravity: 9.81, force_cap: cap, seed: k }
    }

    #[test]
    fn hash_is_stable_and_distinguishes_trials() {
        // A fixed value: changing the hash would silently change every stored study.
        assert_eq!(seed("Earth", 60.0, 0).hash(), seed("Earth", 60.0, 0).hash());
        assert_eq!(seed("Earth", 60.0, 3).hash(), PINNED);
        let mut all = vec![];
        for env in ["Earth", "Moon"] {
            for cap in [30.0, 60.0] {
                for k in 0..50 {
                    all.push(seed(env, cap, k).hash());
                }
            }
        }
        let n = all.len();
        all.sort();
        all.dedup();
        assert_eq!(all.len(), n);
    }
}
