//! The pinhole camera: intrinsics, where it sits on the vehicle, and projection of world points
//! to pixels. Pixel `(u, v)` covers `[u, u+1) × [v, v+1)`, so its centre is `(u + 0.5, v + 0.5)`.

use nalgebra::{Matrix3, Rotation3, Vector2, Vector3};
use schemars::JsonSchema;
use serde::Deserialize;

/// Camera settings (`params.camera`).
#[derive(Debug, Clone, Copy, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct CameraParams {
    pub width: u32,
    pub height: u32,
    /// Focal lengths in pixels.
    pub fx: f64,
    pub fy: f64,
    /// Principal point in pixels; absent = the image centre.
    pub cx: Option<f64>,
    pub cy: Option<f64>,
    pub rate_hz: f64,
    /// Camera tilt down from the vehicle's forward axis, degrees.
    pub pitch_down_deg: f64,
}

impl Default for CameraParams {
    fn default() -> Self {
        // 640×480 with a 65° horizontal field of view, like a small drone's forward camera.
        CameraParams {
            width: 640,
            height: 480,
            fx: 500.0,
            fy: 500.0,
            cx: None,
            cy: None,
            rate_hz: 30.0,
            pitch_down_deg: 0.0,
        }
    }
}

/// A posed pinhole camera.
#[derive(Debug, Clone)]
pub struct Camera {
    pub width: u32,
    pub height: u32,
    k: Matrix3<f64>,
    /// World → camera (OpenCV axes: x right, y down, z forward).
    world_to_camera: Rotation3<f64>,
    /// Pixel (u, v, 1) → world ray direction: R⁻¹ K⁻¹.
    camera_to_world_k: Matrix3<f64>,
    position: Vector3<f64>,
}

impl Camera {
    /// The camera on a vehicle at `position` with `yaw`.
    pub fn posed(params: &CameraParams, position: Vector3<f64>, yaw: f64) -> Camera {
        let cx = params.cx.unwrap_or(f64::from(params.width) / 2.0);
        let cy = params.cy.unwrap_or(f64::from(params.height) / 2.0);
        let k = Matrix3::new(params.fx, 0.0, cx, 0.0, params.fy, cy, 0.0, 0.0, 1.0);
        // Body (x forward, y left, z up) → camera (x right, y down, z forward).
        let body_to_camera = Rotation3::from_matrix_unchecked(Matrix3::new(
            0.0, -1.0, 0.0, //
            0.0, 0.0, -1.0, //
            1.0, 0.0, 0.0,
        ));
        let pitch =
            Rotation3::from_axis_angle(&Vector3::y_axis(), params.pitch_down_deg.to_radians());
        let world_to_body = Rotation3::from_axis_angle(&Vector3::z_axis(), yaw).inverse();
        let world_to_camera = body_to_camera * pitch.inverse() * world_to_body;
        let k_inverse = k.try_inverse().unwrap_or_else(Matrix3::identity);
        Camera {
            width: params.width,
            height: params.height,
            k,
            world_to_camera,
            camera_to_world_k: world_to_camera.inverse().matrix() * k_inverse,
            position,
        }
    }

    /// The pixel a world point lands on, or `None` behind the camera.
    pub fn project(&self, point: &Vector3<f64>) -> Option<Vector2<f64>> {
        let p = self.world_to_camera * (point - self.position);
        if p.z <= 1e-6 {
            return None;
        }
        let uv = self.k * (p / p.z);
        Some(Vector2::new(uv.x, uv.y))
    }

    /// The world-space direction of the ray through pixel position `(u, v)` (not normalised).
    /// Linear in `(u, v)`: renderers step it across a row without recomputing.
    #[inline]
    pub fn ray(&self, u: f64, v: f64) -> Vector3<f64> {
        self.camera_to_world_k * Vector3::new(u, v, 1.0)
    }

    pub fn position(&self) -> &Vector3<f64> {
        &self.position
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_point_ahead_projects_to_the_principal_point() {
        let camera = Camera::posed(&CameraParams::default(), Vector3::new(0.0, 0.0, 1.0), 0.0);
        let uv = camera.project(&Vector3::new(3.0, 0.0, 1.0)).unwrap();
        assert!((uv - Vector2::new(320.0, 240.0)).norm() < 1e-9);
        // Left of the vehicle is left in the image, up is up.
        let left_up = camera.project(&Vector3::new(3.0, 0.5, 1.5)).unwrap();
        assert!(left_up.x < 320.0 && left_up.y < 240.0);
        assert!(camera.project(&Vector3::new(-3.0, 0.0, 1.0)).is_none());
    }

    #[test]
    fn a_pixel_ray_passes_through_the_point_that_projects_there() {
        let camera = Camera::posed(&CameraParams::default(), Vector3::new(0.2, -0.3, 1.1), 0.3);
        let point = Vector3::new(5.0, 0.4, 0.9);
        let uv = camera.project(&point).unwrap();
        let ray = camera.ray(uv.x, uv.y).normalize();
        let to_point = (point - camera.position()).normalize();
        assert!((ray - to_point).norm() < 1e-9);
    }
}
