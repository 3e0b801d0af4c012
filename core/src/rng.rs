//! Deterministic random streams.
//!
//! Every entity draws from its own stream derived from (scenario seed, stream tag, id), so adding
//! a robot or moving a controller into another process never changes what the others draw
//! (`docs/style.md` 5). The generator is xoshiro256** seeded through SplitMix64: small, fast, and
//! fixed here so that results never change with a dependency's version.

/// Stream tags: one per kind of consumer of randomness.
pub mod stream {
    pub const PLACEMENT: u64 = 1;
    pub const RADIO: u64 = 2;
    pub const WORKER: u64 = 3;
    pub const COURIER: u64 = 4;
    pub const STATION: u64 = 5;
    pub const COLORS: u64 = 6;
    pub const FAULTS: u64 = 7;
}

fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// xoshiro256**: the generator of every random decision in chapar.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Rng {
    s: [u64; 4],
}

impl Rng {
    /// A stream for `(seed, tag, id)`; distinct triples give independent-looking streams.
    pub fn stream(seed: u64, tag: u64, id: u64) -> Self {
        let mut sm = seed ^ tag.wrapping_mul(0xD1B5_4A32_D192_ED03) ^ id.wrapping_mul(0x8CB9_2BA7_2F3D_8DD7);
        let s = [splitmix64(&mut sm), splitmix64(&mut sm), splitmix64(&mut sm), splitmix64(&mut sm)];
        Self { s }
    }

    pub fn next_u64(&mut self) -> u64 {
        let result = self.s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = self.s[1] << 17;
        self.s[2] ^= self.s[0];
        self.s[3] ^= self.s[1];
        self.s[1] ^= self.s[2];
        self.s[0] ^= self.s[3];
        self.s[2] ^= t;
        self.s[3] = self.s[3].rotate_left(45);
        result
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// Uniform integer in [0, n); n must be > 0.
    pub fn below(&mut self, n: u64) -> u64 {
        debug_assert!(n > 0);
        // Lemire's multiply-shift; the tiny bias is irrelevant at our n.
        ((self.next_u64() as u128 * n as u128) >> 64) as u64
    }

    /// True with probability p.
    pub fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }

    /// Fisher-Yates shuffle.
    pub fn shuffle<T>(&mut self, items: &mut [T]) {
        for i in (1..items.len()).rev() {
            let j = self.below(i as u64 + 1) as usize;
            items.swap(i, j);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let a: Vec<u64> = (0..4).scan(Rng::stream(7, 1, 2), |r, _| Some(r.next_u64())).collect();
        let b: Vec<u64> = (0..4).scan(Rng::stream(7, 1, 2), |r, _| Some(r.next_u64())).collect();
        let c: Vec<u64> = (0..4).scan(Rng::stream(7, 1, 3), |r, _| Some(r.next_u64())).collect();
        assert_eq!(a, b);
        assert_ne!(a, c);
    }

    #[test]
    fn known_answers_from_an_independent_implementation() {
        // SplitMix64's published first output for state 0, and xoshiro256** streams, ranges,
        // draws and a shuffle computed by a separate implementation (Python) of the same
        // algorithms: results must never change with a refactoring (`docs/style.md` 5).
        let mut state = 0;
        assert_eq!(splitmix64(&mut state), 0xE220_A839_7B1D_CDAF);
        let mut r = Rng::stream(1, 2, 3);
        assert_eq!(
            [r.next_u64(), r.next_u64(), r.next_u64()],
            [0xBF31_23C8_D5DD_E3BD, 0x773F_C06A_38FC_8A38, 0xBDCB_31F7_DEB9_EC0A]
        );
        let mut r = Rng::stream(1, 2, 3);
        assert_eq!(r.unit(), 0.746843563587269);
        assert_eq!(r.range(2.0, 5.0), 3.3974495676038345);
        assert_eq!(r.below(10), 7);
        let mut items: Vec<u32> = (0..8).collect();
        r.shuffle(&mut items);
        assert_eq!(items, vec![4, 1, 7, 5, 2, 6, 0, 3]);
    }

    #[test]
    fn ranges_stay_in_their_bounds() {
        let mut r = Rng::stream(4, 5, 6);
        for _ in 0..10_000 {
            let x = r.range(-2.0, 3.0);
            assert!((-2.0..3.0).contains(&x), "{x}");
            assert!(r.below(7) < 7);
        }
        let mut items: Vec<u32> = (0..50).collect();
        r.shuffle(&mut items);
        let mut sorted = items.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..50).collect::<Vec<_>>(), "a permutation");
        assert_ne!(items, sorted, "that moved things");
    }

    #[test]
    fn unit_is_uniform_enough() {
        let mut r = Rng::stream(1, 2, 3);
        let n = 100_000;
        let mean = (0..n).map(|_| r.unit()).sum::<f64>() / n as f64;
        assert!((mean - 0.5).abs() < 0.01, "mean {mean}");
        let mut counts = [0u32; 4];
        for _ in 0..n {
            counts[r.below(4) as usize] += 1;
        }
        for c in counts {
            assert!((c as f64 / n as f64 - 0.25).abs() < 0.01, "{counts:?}");
        }
    }
}
