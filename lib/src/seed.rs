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

/// One N(0, 1) draw (Box–Muller; `rand_distr` is not a dependency for this): the one
/// normal draw of the library, except the network's initial weights (`model/init.rs`),
/// whose own variant is kept so that a seed still gives the networks it gave.
pub fn normal(rng: &mut rand::rngs::StdRng) -> f64 {
    use rand::Rng;
    let u1: f64 = rng.random::<f64>().max(1e-300);
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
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
