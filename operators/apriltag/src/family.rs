//! The tag families the operator detects, with what the C library's family structs say about
//! them (codes, bits, minimum Hamming distance): what the params check needs without creating
//! a family.

use std::fmt;

use apriltag::Family;
use schemars::JsonSchema;
use serde::Deserialize;

/// The tag families of the AprilTag library, by their usual names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, JsonSchema)]
pub enum TagFamily {
    #[serde(rename = "tag36h11")]
    Tag36h11,
    #[serde(rename = "tag25h9")]
    Tag25h9,
    #[serde(rename = "tag16h5")]
    Tag16h5,
    #[serde(rename = "tagStandard41h12")]
    TagStandard41h12,
}

impl TagFamily {
    pub fn name(self) -> &'static str {
        match self {
            TagFamily::Tag36h11 => "tag36h11",
            TagFamily::Tag25h9 => "tag25h9",
            TagFamily::Tag16h5 => "tag16h5",
            TagFamily::TagStandard41h12 => "tagStandard41h12",
        }
    }

    /// (`ncodes`, `nbits`, `h`) of the C family struct (`tag36h11.c` and its siblings).
    fn shape(self) -> (u32, u32, u32) {
        match self {
            TagFamily::Tag36h11 => (587, 36, 11),
            TagFamily::Tag25h9 => (35, 25, 9),
            TagFamily::Tag16h5 => (30, 16, 5),
            TagFamily::TagStandard41h12 => (2115, 41, 12),
        }
    }

    /// How many ids the family has (ids are 0 to this − 1).
    pub fn codes(self) -> u32 {
        self.shape().0
    }

    /// The least number of bits in which any two codes differ.
    pub fn min_hamming(self) -> u32 {
        self.shape().2
    }

    /// The most bits the decoder can correct and still tell every two codes apart.
    pub fn max_bits_corrected(self) -> u8 {
        u8::try_from((self.min_hamming() - 1) / 2).unwrap_or(u8::MAX)
    }

    /// Memory of the C library's decode table for `bits` corrected bits, as `quick_decode_init`
    /// sizes it: every code with every pattern of up to `bits` flipped bits (counted as ordered
    /// choices), three slots per entry, 16 bytes a slot.
    pub fn decode_table_bytes(self, bits: u8) -> u64 {
        let (codes, nbits, _) = self.shape();
        let (codes, n) = (u64::from(codes), u64::from(nbits));
        let mut per_code = 1;
        let mut flips = 1;
        for k in 0..u64::from(bits.min(3)) {
            flips *= n.saturating_sub(k);
            per_code += flips;
        }
        codes * per_code * 3 * 16
    }

    /// A new C family (the detector that it is added to frees its decode table).
    pub(crate) fn create(self) -> Family {
        match self {
            TagFamily::Tag36h11 => Family::tag_36h11(),
            TagFamily::Tag25h9 => Family::tag_25h9(),
            TagFamily::Tag16h5 => Family::tag_16h5(),
            TagFamily::TagStandard41h12 => Family::tag_standard_41h12(),
        }
    }
}

impl fmt::Display for TagFamily {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use apriltag::families::ApriltagFamily;

    const ALL: [TagFamily; 4] = [
        TagFamily::Tag36h11,
        TagFamily::Tag25h9,
        TagFamily::Tag16h5,
        TagFamily::TagStandard41h12,
    ];

    #[test]
    fn shapes_are_the_c_structs() {
        for family in ALL {
            let raw = family.create().into_raw();
            #[expect(unsafe_code, reason = "reading the C family struct")]
            // SAFETY: a live family just created (leaked: a few kB in a test).
            let (ncodes, nbits, h) = unsafe { ((*raw).ncodes, (*raw).nbits, (*raw).h) };
            assert_eq!(family.shape(), (ncodes, nbits, h), "{family}");
        }
    }

    #[test]
    fn decode_tables_as_the_library_sizes_them() {
        // 587 × (1 + 36 + 36·35) entries, three slots of 16 bytes.
        assert_eq!(TagFamily::Tag36h11.decode_table_bytes(2), 36_544_272);
        assert_eq!(TagFamily::Tag36h11.decode_table_bytes(0), 587 * 48);
        assert!(TagFamily::Tag36h11.decode_table_bytes(3) > 1 << 30);
        assert_eq!(TagFamily::Tag16h5.max_bits_corrected(), 2);
        assert_eq!(TagFamily::Tag36h11.max_bits_corrected(), 5);
    }
}
