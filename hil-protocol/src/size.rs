//! Worst-case postcard encoded sizes, in bytes, as constants.
//!
//! postcard writes `u8` as one raw byte, `f32` as four little-endian bytes,
//! wider integers as LEB128 varints (signed ones zigzag-mapped first), an
//! `Option` as a `0x00`/`0x01` tag and then the value, an enum as the
//! varint of its variant index and then the variant's fields, a
//! fixed-size array as its elements with no length, and a sequence as the
//! varint of its length and then its elements. Each wire type's
//! `MAX_WIRE_LEN` is built from these, field by field, and the frame bounds
//! in [`crate::frame`] from those; the tests encode a message with every
//! varint at its longest and check it meets the bound exactly.
//!
//! # Examples
//!
//! ```
//! use hil_protocol::size;
//! assert_eq!(size::U32, 5); // u32::MAX as a varint
//! assert_eq!(size::varint(127), 1);
//! assert_eq!(size::varint(128), 2);
//! assert_eq!(size::seq(32, 8), 1 + 32 * 8);
//! ```

/// A `u8` (raw byte).
pub const U8: usize = 1;
/// A `u16` at its longest (varint of `u16::MAX`).
pub const U16: usize = varint(u16::MAX as u64);
/// A `u32` at its longest (varint of `u32::MAX`).
pub const U32: usize = varint(u32::MAX as u64);
/// An `i32` at its longest (varint of the zigzag of `i32::MIN`).
pub const I32: usize = varint(u32::MAX as u64);
/// A `u64` at its longest (varint of `u64::MAX`).
pub const U64: usize = varint(u64::MAX);
/// An `f32` (four little-endian bytes).
pub const F32: usize = 4;
/// An enum's variant index, for enums of fewer than 128 variants.
pub const TAG: usize = 1;

/// Bytes of the LEB128 varint of `v`.
pub const fn varint(v: u64) -> usize {
    let mut n = 1;
    let mut v = v >> 7;
    while v != 0 {
        n += 1;
        v >>= 7;
    }
    n
}

/// An `Option` whose value is at most `inner` bytes.
pub const fn option(inner: usize) -> usize {
    1 + inner
}

/// A sequence of at most `max_len` elements of at most `elem` bytes each.
pub const fn seq(max_len: usize, elem: usize) -> usize {
    varint(max_len as u64) + max_len * elem
}

/// The larger of two sizes.
pub const fn max(a: usize, b: usize) -> usize {
    if a > b {
        a
    } else {
        b
    }
}
