//! The configuration of the operators' long properties.

use proptest::test_runner::{Config, RngAlgorithm};

/// How many cases an operator's main property runs: enough that each rare value of
/// [`crate::hostile`] is drawn many times over a sequence of inputs.
pub const CASES: u32 = 10_000;

/// [`CASES`] cases on proptest's fast generator.
pub fn proptest_config() -> Config {
    proptest_config_with_cases(CASES)
}

/// `cases` cases on XorShift instead of proptest's default ChaCha, which is slow in a debug
/// build: these properties draw millions of numbers, and `cargo test` builds them unoptimised.
pub fn proptest_config_with_cases(cases: u32) -> Config {
    Config {
        cases,
        rng_algorithm: RngAlgorithm::XorShift,
        ..Config::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_config_keeps_its_cases_and_fast_generator() {
        let config = proptest_config();
        assert_eq!(config.cases, 10_000);
        assert_eq!(config.rng_algorithm, RngAlgorithm::XorShift);
        assert_eq!(proptest_config_with_cases(500).cases, 500);
    }
}
