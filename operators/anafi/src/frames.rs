//! The Anafi's frames: Olympe reports speed in NED (north, east, down) and yaw from north,
//! clockwise; the flow speaks FLU body axes (forward, left, up).

/// NED speed seen from a drone heading `yaw_rad` (clockwise from north), in FLU body axes.
pub fn body_flu(speed_ned: [f64; 3], yaw_rad: f64) -> [f64; 3] {
    let [north, east, down] = speed_ned;
    let (sin, cos) = yaw_rad.sin_cos();
    let forward = cos * north + sin * east;
    let right = -sin * north + cos * east;
    [forward, -right, -down]
}

#[cfg(test)]
mod tests {
    use std::f64::consts::FRAC_PI_2;

    use super::*;

    fn close(a: [f64; 3], b: [f64; 3]) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-9)
    }

    #[test]
    fn north_is_ahead_when_facing_north_and_to_the_left_when_facing_east() {
        assert!(close(body_flu([1.0, 0.0, 0.0], 0.0), [1.0, 0.0, 0.0]));
        assert!(close(body_flu([1.0, 0.0, 0.0], FRAC_PI_2), [0.0, 1.0, 0.0]));
        assert!(close(body_flu([0.0, 1.0, 0.0], FRAC_PI_2), [1.0, 0.0, 0.0]));
        assert!(
            close(body_flu([0.0, 0.0, 1.0], 0.3), [0.0, 0.0, -1.0]),
            "down is −up"
        );
    }
}
