//! The tag the sim paints: the tag36h11 pattern of one id as the AprilTag C library draws it
//! (hitl-tag-pattern), so the rendered tag is a real tag36h11 and not our own idea of one, kept
//! as one white-or-not flag per cell for the renderer's per-sample lookups.

/// The side of a tag36h11 rendering in cells, for the blank pattern of an id that is not one.
const TAG36H11_SIDE: usize = 10;

/// A tag's cells, row-major from the top-left as seen from the front: `true` is white.
/// `cells` is the side including the one-cell white border (10 for tag36h11); the black square
/// is the inner `cells - 2`.
#[derive(Debug, Clone)]
pub struct TagPattern {
    pub cells: usize,
    white: Vec<bool>,
}

impl TagPattern {
    /// The pattern of tag36h11 `id`. An id outside 0..=586 gets a blank (all white) pattern of
    /// the same side: `World::load` refuses such ids, so only a world built by hand gets here,
    /// and it sees no tag rather than a wrong one or a crash.
    pub fn tag36h11(id: u32) -> TagPattern {
        match hitl_tag_pattern::tag36h11(id) {
            Some(tag) => TagPattern {
                cells: tag.side,
                white: tag.bytes.iter().map(|&v| v > 127).collect(),
            },
            None => TagPattern {
                cells: TAG36H11_SIDE,
                white: vec![true; TAG36H11_SIDE * TAG36H11_SIDE],
            },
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

    #[test]
    fn an_id_outside_tag36h11_is_blank() {
        for id in [587, u32::MAX] {
            let tag = TagPattern::tag36h11(id);
            assert_eq!(tag.cells, 10);
            assert!((0..10).all(|row| (0..10).all(|col| tag.is_white(col, row))));
        }
    }
}
