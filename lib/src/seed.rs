//! Seeds derived from seeds: every draw of the library is a function of the user's `--seed`
//! and of where it happens (stage, step, item), through SplitMix64's finaliser, so runs are
//! reproducible and resumable whatever the thread count. The one home of that mix
//! (registration, training and synthesis all use it).

/// SplitMix64's finaliser: a bijective 64-bit mix with good avalanche.
pub fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    #[test]
    fn splitmix64_known_values() {
        // SplitMix64 from state 0: the first outputs of the reference generator.
        assert_eq!(super::mix(0), 0xE220_A839_7B1D_CDAF);
        assert_eq!(super::mix(0x9E37_79B9_7F4A_7C15), 0x6E78_9E6A_A1B9_65F4);
    }
}
