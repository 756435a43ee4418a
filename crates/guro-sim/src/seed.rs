//! Seeding: how every random stream in GuRO-rs is derived from a run's seed, so that results
//! depend on the seed alone (not on threads or call order). Streams are ChaCha8
//! ([`SimRng`]) keyed by a mixed 64-bit seed and, where many run side by side, a stream number.

use rand::SeedableRng;

use crate::task::SimRng;

/// SplitMix64 mixing of (`seed`, `a`, `b`) into one seed: the seed of the training run's
/// episode `a`, update `b`, and so on.
///
/// # Example
/// ```
/// use guro_sim::seed::mix;
/// assert_eq!(mix(1, 2, 3), mix(1, 2, 3));
/// assert_ne!(mix(1, 2, 3), mix(1, 3, 2));
/// ```
#[must_use]
pub fn mix(seed: u64, a: u64, b: u64) -> u64 {
    let mut z = seed ^ a.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ b.wrapping_mul(0xD1B5_4A32_D192_ED03);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The random stream of one planner sample: `seed` mixed with the control `step`, the
/// refinement `iteration` and the `purpose` (e.g. exploration noise or process noise), on
/// stream number `sample`. Independent of which thread draws it.
///
/// # Example
/// ```
/// use rand::RngExt;
/// let mut a = guro_sim::seed::sample_stream(7, 3, 0, 12, 1);
/// let mut b = guro_sim::seed::sample_stream(7, 3, 0, 12, 1);
/// assert_eq!(a.random::<u64>(), b.random::<u64>());
/// ```
#[must_use]
pub fn sample_stream(seed: u64, step: u64, iteration: usize, sample: usize, purpose: u64) -> SimRng {
    // splitmix-style mixing of the coordinates into one 64-bit seed
    let mut z = seed ^ 0x9e37_79b9_7f4a_7c15;
    for v in [step, iteration as u64, purpose] {
        z = (z ^ v).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z ^= z >> 31;
    }
    let mut rng = SimRng::seed_from_u64(z);
    rng.set_stream(sample as u64);
    rng
}
