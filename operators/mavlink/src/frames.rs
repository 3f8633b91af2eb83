//! Frame conversions. The flow speaks FLU body axes (x forward, y left, z up, yaw rate
//! counter-clockwise); MAVLink speaks FRD body axes (x forward, y right, z down, yaw rate
//! clockwise) and NED local axes. FLU ↔ FRD flips y and z; NED → FLU body also turns by the
//! heading (roll and pitch are left out: a velocity in the horizontal plane of the body).

/// FLU → FRD (or back: the flip is its own inverse).
pub fn flu_to_frd(v: [f64; 3]) -> [f64; 3] {
    [v[0], -v[1], -v[2]]
}

/// A yaw rate counter-clockwise (FLU, about up) as MAVLink's clockwise (FRD, about down).
pub fn yaw_rate_flu_to_frd(yaw_rate_rad_s: f64) -> f64 {
    -yaw_rate_rad_s
}

/// A NED velocity as FLU body axes, for a vehicle heading `yaw_rad` (from north, clockwise).
pub fn ned_to_flu_body(v_ned: [f64; 3], yaw_rad: f64) -> [f64; 3] {
    let (sin, cos) = yaw_rad.sin_cos();
    // NED → body FRD: rotate by −yaw about down.
    let forward = cos * v_ned[0] + sin * v_ned[1];
    let right = -sin * v_ned[0] + cos * v_ned[1];
    flu_to_frd([forward, right, v_ned[2]])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: [f64; 3], b: [f64; 3]) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-9)
    }

    #[test]
    fn left_and_up_are_minus_right_and_down() {
        assert_eq!(flu_to_frd([1.0, 2.0, 3.0]), [1.0, -2.0, -3.0]);
        assert_eq!(flu_to_frd(flu_to_frd([1.0, 2.0, 3.0])), [1.0, 2.0, 3.0]);
        assert_eq!(yaw_rate_flu_to_frd(0.5), -0.5);
    }

    #[test]
    fn heading_east_north_is_left_and_down_is_minus_up() {
        let east = std::f64::consts::FRAC_PI_2;
        // Facing east, moving north is moving to the left; climbing is −down.
        assert!(close(
            ned_to_flu_body([1.0, 0.0, -0.5], east),
            [0.0, 1.0, 0.5]
        ));
        // Facing north, NED is FRD.
        assert!(close(
            ned_to_flu_body([1.0, 2.0, 3.0], 0.0),
            [1.0, -2.0, -3.0]
        ));
    }
}
