//! Small helpers shared by the filters: cloud checks, the order-keeping retain loop, and a
//! fast hasher for integer cell keys.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use crate::error::{CoreError, Result};
use crate::sensing::PointCloud;

/// A cloud whose arrays disagree in length cannot be filtered point by point.
pub(crate) fn check_cloud(input: &PointCloud) -> Result<()> {
    if input.points.len() != input.pixels.len() {
        return Err(CoreError::WrongLength {
            what: "point cloud pixels (one per point)",
            expected: input.points.len(),
            actual: input.pixels.len(),
        });
    }
    Ok(())
}

/// Clears `out` (keeping its memory) and appends, in input order, every point of `input` for
/// which `is_static` is false, with its pixel. Returns how many were kept.
#[inline]
pub(crate) fn retain_dynamic(
    input: &PointCloud,
    out: &mut PointCloud,
    mut is_static: impl FnMut([f32; 3]) -> bool,
) -> usize {
    out.assign_retained(input, |p, _| !is_static(*p));
    out.len()
}

/// Like [`retain_dynamic`], for filters that decide by the point's pixel as well.
#[inline]
pub(crate) fn retain_dynamic_pixels(
    input: &PointCloud,
    out: &mut PointCloud,
    mut is_static: impl FnMut([f32; 3], u32) -> bool,
) -> usize {
    out.assign_retained(input, |p, pixel| !is_static(*p, pixel));
    out.len()
}

/// Multiply-xorshift hasher for `u64` cell keys: std's SipHash is several times slower and
/// these keys come from our own arithmetic, not from an adversary.
#[derive(Default, Clone, Copy)]
pub(crate) struct CellHasher(u64);

impl Hasher for CellHasher {
    #[inline]
    fn finish(&self) -> u64 {
        self.0
    }

    #[inline]
    fn write_u64(&mut self, key: u64) {
        let h = (self.0 ^ key).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        self.0 = h ^ (h >> 29);
    }

    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(b as u64);
        }
    }
}

/// A hash map from cell keys.
pub(crate) type CellMap<V> = HashMap<u64, V, BuildHasherDefault<CellHasher>>;
