#![doc = include_str!("../README.md")]

use std::os::raw::c_int;

/// A tag's cells: `side`×`side`, row-major from the top-left as seen from the front, one byte
/// each (0 black, 255 white, the values the C library draws). The side includes the one-cell
/// white border: 10 for tag36h11, whose black square is the inner 8.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Cells {
    pub side: usize,
    pub bytes: Vec<u8>,
}

/// The cells of tag36h11 `id`, or `None` when `id` is not one of the family's 587 ids: the C
/// library only asserts the range, so an id past it would read past its code table.
pub fn tag36h11(id: u32) -> Option<Cells> {
    let index = c_int::try_from(id).ok()?;
    #[expect(unsafe_code, reason = "calling the C library's tag renderer")]
    // SAFETY: the family is created here and destroyed exactly once, after its last use; `id` is
    // checked against its `ncodes` before `apriltag_to_image` indexes the code table with it. The
    // image it returns is square (`total_width` a side, non-negative) with rows `stride` ≥ width
    // bytes apart, so every read within width×height through the stride is inside its buffer;
    // it is destroyed exactly once, after the last read. (The C library does not check its
    // allocations: a null would already have crashed inside it, so neither pointer is null here.)
    unsafe {
        let family = apriltag_sys::tag36h11_create();
        let cells = (id < (*family).ncodes).then(|| {
            let image = apriltag_sys::apriltag_to_image(family, index);
            let (width, height, stride) = (
                (*image).width as usize,
                (*image).height as usize,
                (*image).stride as usize,
            );
            let bytes = (0..height)
                .flat_map(|y| (0..width).map(move |x| y * stride + x))
                .map(|i| *(*image).buf.add(i))
                .collect();
            apriltag_sys::image_u8_destroy(image);
            Cells { side: width, bytes }
        });
        apriltag_sys::tag36h11_destroy(family);
        cells
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// tag36h11 id 0, `#` black, `.` white: its code word 0x0000000d7e00984b laid out by hand
    /// (most significant bit first) at the family's bit positions in the C library's
    /// `tag36h11.c`, inside the black border and the white one.
    const ID_0: [&str; 10] = [
        "..........",
        ".########.",
        ".#..#.#.#.",
        ".##...#.#.",
        ".##..####.",
        ".#.#.####.",
        ".##.#..##.",
        ".####.###.",
        ".########.",
        "..........",
    ];

    #[test]
    fn id_0_is_its_code_word_laid_out() {
        let tag = tag36h11(0);
        let drawn: Vec<String> = tag
            .iter()
            .flat_map(|t| t.bytes.chunks(t.side))
            .map(|row| {
                row.iter()
                    .map(|&b| if b == 255 { '.' } else { '#' })
                    .collect()
            })
            .collect();
        assert_eq!(drawn, ID_0);
    }

    #[test]
    fn every_id_is_a_white_bordered_black_square_of_its_own() {
        let mut seen = std::collections::HashSet::new();
        for id in 0..587 {
            let Some(tag) = tag36h11(id) else {
                panic!("{id} is a tag36h11 id");
            };
            assert_eq!((tag.side, tag.bytes.len()), (10, 100), "id {id}");
            assert!(tag.bytes.iter().all(|&b| b == 0 || b == 255), "id {id}");
            let at = |col: usize, row: usize| tag.bytes[row * 10 + col];
            for i in 0..10 {
                assert_eq!(
                    [at(i, 0), at(0, i), at(i, 9), at(9, i)],
                    [255; 4],
                    "id {id}"
                );
            }
            for i in 1..9 {
                assert_eq!([at(i, 1), at(1, i), at(i, 8), at(8, i)], [0; 4], "id {id}");
            }
            assert!(seen.insert(tag.bytes), "id {id} looks like another id");
        }
    }

    #[test]
    fn ids_past_the_family_are_refused() {
        for id in [587, 588, 1 << 31, u32::MAX] {
            assert_eq!(tag36h11(id), None, "id {id}");
        }
    }
}
