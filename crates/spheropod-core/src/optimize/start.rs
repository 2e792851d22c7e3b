//! SPEC 9's start distribution: where every trial starts, and where random search and
//! multi-start Adam draw their samples.

use crate::model::design::{N_MORPHOLOGY, N_PARAMS};
use rand::distr::{Distribution, Uniform};
use rand_chacha::ChaCha8Rng;

/// SPEC 9's start: `u_0..u_7 ~ Uniform(-1.5, 1.5)`, then `u_8..u_10 ~ Uniform(0, 2·pi)`, drawn
/// in that order from the trial's generator.
pub fn initial_raw(rng: &mut ChaCha8Rng) -> [f64; N_PARAMS] {
    let morphology = Uniform::new(-1.5, 1.5).expect("valid range");
    let phase = Uniform::new(0.0, std::f64::consts::TAU).expect("valid range");
    let mut u = [0.0; N_PARAMS];
    for (j, x) in u.iter_mut().enumerate() {
        *x = if j < N_MORPHOLOGY { morphology.sample(rng) } else { phase.sample(rng) };
    }
    u
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn start_is_in_spec_ranges_and_seeded() {
        let a = initial_raw(&mut ChaCha8Rng::seed_from_u64(2));
        let b = initial_raw(&mut ChaCha8Rng::seed_from_u64(2));
        assert_eq!(a, b);
        for (j, &u) in a.iter().enumerate() {
            if j < 8 {
                assert!((-1.5..1.5).contains(&u));
            } else {
                assert!((0.0..std::f64::consts::TAU).contains(&u));
            }
        }
        assert_ne!(initial_raw(&mut ChaCha8Rng::seed_from_u64(3)), a);
    }
}
