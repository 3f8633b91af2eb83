//! Where on the screen the image is shown, and how far the eye is from it: image coordinates to
//! degrees of visual angle, the unit the velocity threshold is in.

use schemars::JsonSchema;
use serde::Deserialize;

/// The display (`params.screen`); the default is the thesis's (23.8", 1920×1080).
#[derive(Debug, Clone, Copy, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct Screen {
    pub width_px: u32,
    pub height_px: u32,
    /// The diagonal, inches (square pixels assumed).
    pub diagonal_in: f64,
}

impl Default for Screen {
    fn default() -> Self {
        Screen {
            width_px: 1920,
            height_px: 1080,
            diagonal_in: 23.8,
        }
    }
}

/// Where the first-person image is shown on the screen, in screen pixels (`params.window`);
/// absent = the whole screen.
#[derive(Debug, Clone, Copy, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Window {
    pub x: f64,
    pub y: f64,
    pub width: f64,
    pub height: f64,
}

/// Image coordinates → degrees, for one screen, window and viewing distance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Viewing {
    /// Screen centre, pixels.
    centre: [f64; 2],
    window: [f64; 4],
    cm_per_px: f64,
    distance_cm: f64,
}

impl Viewing {
    pub fn new(screen: Screen, window: Option<Window>, distance_cm: f64) -> Viewing {
        let (w, h) = (f64::from(screen.width_px), f64::from(screen.height_px));
        let window = window.map_or([0.0, 0.0, w, h], |win| {
            [win.x, win.y, win.width, win.height]
        });
        Viewing {
            centre: [w / 2.0, h / 2.0],
            window,
            cm_per_px: screen.diagonal_in * 2.54 / w.hypot(h),
            distance_cm,
        }
    }

    /// The gaze direction for image point (x, y) (0..1, origin top left): azimuth right and
    /// elevation down from the line to the screen's centre, in degrees. Distances in this
    /// frame are angles between directions to within 1 % over the thesis's screen.
    pub fn degrees(&self, x: f64, y: f64) -> [f64; 2] {
        let [wx, wy, ww, wh] = self.window;
        let dx = (wx + x * ww - self.centre[0]) * self.cm_per_px;
        let dy = (wy + y * wh - self.centre[1]) * self.cm_per_px;
        let azimuth = dx.atan2(self.distance_cm);
        let elevation = dy.atan2(dx.hypot(self.distance_cm));
        [azimuth.to_degrees(), elevation.to_degrees()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_thesis_screen_spans_about_48_degrees() {
        let viewing = Viewing::new(Screen::default(), None, 61.0);
        let left = viewing.degrees(0.0, 0.5);
        let right = viewing.degrees(1.0, 0.5);
        // 52.7 cm wide at 61 cm: 2·atan(26.35/61) = 46.7°.
        assert!(
            (right[0] - left[0] - 46.7).abs() < 0.1,
            "{left:?} {right:?}"
        );
        assert_eq!(viewing.degrees(0.5, 0.5), [0.0, 0.0]);
    }

    #[test]
    fn a_window_maps_the_image_into_its_part_of_the_screen() {
        let window = Window {
            x: 960.0,
            y: 540.0,
            width: 960.0,
            height: 540.0,
        };
        let viewing = Viewing::new(Screen::default(), Some(window), 61.0);
        assert_eq!(viewing.degrees(0.0, 0.0), [0.0, 0.0]);
        assert!(viewing.degrees(1.0, 1.0)[0] > 20.0);
    }
}
