//! From model output to action and command: the thesis's unit-vector post-processing (§5.2.6),
//! and the mapping of an action (fractions of full stick: forward, left, yaw) to a velocity
//! setpoint.

use hitl_schemas::Velocity;

/// `raw / |raw| · speed`, or `raw` unchanged when `speed` is `None`. A zero or non-finite output
/// becomes "hold still".
pub fn unit_speed(raw: &[f32], speed: Option<f32>) -> Vec<f32> {
    if raw.iter().any(|v| !v.is_finite()) {
        return vec![0.0; raw.len()];
    }
    let Some(speed) = speed else {
        return raw.to_vec();
    };
    let norm = raw.iter().map(|v| v * v).sum::<f32>().sqrt();
    if norm < 1e-6 {
        return vec![0.0; raw.len()];
    }
    raw.iter().map(|v| v / norm * speed).collect()
}

/// An action `[forward, left, yaw]` in -1..1 as a body-frame velocity setpoint.
pub fn to_command(action: &[f32], max_velocity_m_s: [f64; 2], max_yaw_rate_deg_s: f64) -> Velocity {
    let at = |i: usize| f64::from(action.get(i).copied().unwrap_or(0.0).clamp(-1.0, 1.0));
    Velocity {
        vx_m_s: at(0) * max_velocity_m_s[0],
        vy_m_s: at(1) * max_velocity_m_s[1],
        vz_m_s: 0.0,
        yaw_rate_rad_s: at(2) * max_yaw_rate_deg_s.to_radians(),
    }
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
    fn commands_are_clamped_to_full_stick() {
        let v = to_command(&[2.0, -0.5, 1.0], [1.5, 1.5], 90.0);
        assert_eq!((v.vx_m_s, v.vy_m_s), (1.5, -0.75));
        assert!((v.yaw_rate_rad_s - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
    }
}
