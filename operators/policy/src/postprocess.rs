//! From model output to action: the thesis's unit-vector post-processing (§5.2.6). The action
//! (fractions of full stick: forward, left, yaw) becomes a velocity setpoint in the arbiter.

/// `raw / |raw| · speed`, or `raw` unchanged when `speed` is `None`. A zero or non-finite output
/// becomes "hold still". The norm is taken in f64, so a huge but finite output (`f32::MAX`)
/// keeps its direction instead of overflowing to a zero action.
pub fn unit_speed(raw: &[f32], speed: Option<f32>) -> Vec<f32> {
    if raw.iter().any(|v| !v.is_finite()) {
        return vec![0.0; raw.len()];
    }
    let Some(speed) = speed else {
        return raw.to_vec();
    };
    let norm = raw
        .iter()
        .map(|&v| f64::from(v) * f64::from(v))
        .sum::<f64>()
        .sqrt();
    if norm < 1e-6 {
        return vec![0.0; raw.len()];
    }
    raw.iter()
        .map(|&v| (f64::from(v) / norm * f64::from(speed)) as f32)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_vector_times_speed() {
        let a = unit_speed(&[3.0, 0.0, 4.0], Some(0.5));
        assert!((a[0] - 0.3).abs() < 1e-6 && (a[2] - 0.4).abs() < 1e-6);
        assert_eq!(unit_speed(&[0.0, 0.0, 0.0], Some(0.5)), vec![0.0; 3]);
        assert_eq!(unit_speed(&[f32::NAN, 1.0, 0.0], Some(0.5)), vec![0.0; 3]);
        assert_eq!(unit_speed(&[0.2, -0.1, 0.0], None), vec![0.2, -0.1, 0.0]);
    }

    #[test]
    fn huge_outputs_keep_their_direction() {
        let a = unit_speed(&[f32::MAX, 0.0, -f32::MAX], Some(0.5));
        let half = 0.5 / 2f32.sqrt();
        assert!((a[0] - half).abs() < 1e-6 && a[1] == 0.0 && (a[2] + half).abs() < 1e-6);
        assert_eq!(unit_speed(&[], Some(0.5)), Vec::<f32>::new());
    }
}
