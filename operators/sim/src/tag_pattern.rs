//! The tag36h11 pattern of one id, as the AprilTag C library draws it: the source of truth for
//! what the sim paints, so the rendered tag is a real tag36h11 and not our own idea of one.

/// A tag's cells, row-major from the top-left as seen from the front: `true` is white.
/// `cells` is the side including the one-cell white border (10 for tag36h11); the black square
/// is the inner `cells - 2`.
#[derive(Debug, Clone)]
pub struct TagPattern {
    pub cells: usize,
    white: Vec<bool>,
}

impl TagPattern {
    pub fn tag36h11(id: u32) -> TagPattern {
        use apriltag::families::ApriltagFamily;
        let family = apriltag::Family::tag_36h11().into_raw();
        let id = i32::try_from(id).unwrap_or(0);
        #[expect(unsafe_code, reason = "calling the C library's tag renderer")]
        // SAFETY: `family` is a valid family (leaked on purpose: created once per world load);
        // the image it returns is read within width×height through its stride, then destroyed
        // exactly once.
        unsafe {
            let image = apriltag_sys::apriltag_to_image(family, id);
            let (w, h, stride) = (
                (*image).width as usize,
                (*image).height as usize,
                (*image).stride as usize,
            );
            let white = (0..h)
                .flat_map(|y| (0..w).map(move |x| y * stride + x))
                .map(|i| *(*image).buf.add(i) > 127)
                .collect();
            apriltag_sys::image_u8_destroy(image);
            TagPattern { cells: w, white }
        }
    }

    /// Whether the cell at (`col`, `row`) is white.
    #[inline]
    pub fn is_white(&self, col: usize, row: usize) -> bool {
        self.white
            .get(row * self.cells + col)
            .copied()
            .unwrap_or(true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tag36h11_has_a_white_border_around_a_black_one() {
        let tag = TagPattern::tag36h11(0);
        assert_eq!(tag.cells, 10);
        for i in 0..10 {
            assert!(tag.is_white(i, 0) && tag.is_white(0, i) && tag.is_white(i, 9));
        }
        for i in 1..9 {
            assert!(!tag.is_white(i, 1) && !tag.is_white(1, i) && !tag.is_white(i, 8));
        }
    }
}
