//! The statistics of `metrics`: SPL (Anderson et al. 2018) and the two-proportion z-test.

/// One episode's SPL term: S · l / max(p, l), with S 1 on success, l the straight-line length
/// and p the flown path.
pub fn spl_term(success: bool, straight_m: f64, path_m: f64) -> f64 {
    let longest = path_m.max(straight_m);
    if !success || longest <= 0.0 {
        return 0.0;
    }
    straight_m / longest
}

/// Two-sided two-proportion z-test of k1/n1 against k2/n2 with the pooled proportion: (z, p).
/// `None` when either sample is empty or the pooled proportion is 0 or 1 (no variance: the
/// test says nothing).
pub fn two_proportion_z(k1: u64, n1: u64, k2: u64, n2: u64) -> Option<(f64, f64)> {
    if n1 == 0 || n2 == 0 {
        return None;
    }
    let (k1, n1, k2, n2) = (k1 as f64, n1 as f64, k2 as f64, n2 as f64);
    let pooled = (k1 + k2) / (n1 + n2);
    let variance = pooled * (1.0 - pooled) * (1.0 / n1 + 1.0 / n2);
    if variance <= 0.0 {
        return None;
    }
    let z = (k1 / n1 - k2 / n2) / variance.sqrt();
    // P(|Z| ≥ |z|) = erfc(|z| / √2).
    Some((z, libm::erfc(z.abs() / std::f64::consts::SQRT_2)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_thesis_numbers_give_a_small_p_value() {
        // 65 % vs 35 % completion over 20 episodes each.
        let (z, p) = two_proportion_z(13, 20, 7, 20).unwrap_or((0.0, 1.0));
        assert!((z - 1.897).abs() < 1e-3, "{z}");
        assert!((p - 0.0578).abs() < 1e-3, "{p}");
        assert_eq!(two_proportion_z(0, 5, 0, 5), None);
        assert_eq!(two_proportion_z(1, 0, 0, 5), None);
    }

    #[test]
    fn spl_rewards_the_straight_line() {
        assert_eq!(spl_term(true, 5.0, 5.0), 1.0);
        assert_eq!(spl_term(true, 5.0, 10.0), 0.5);
        assert_eq!(spl_term(false, 5.0, 5.0), 0.0);
        assert_eq!(spl_term(true, 0.0, 0.0), 0.0);
    }
}
