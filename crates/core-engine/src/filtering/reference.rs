//! The report's static filter, brute force: a point is static when it lies within the radius
//! of any baseline point, found by comparing it with every baseline point (O(N x M)).
//!
//! This is the test oracle of the fast methods and the baseline of the benchmarks, not a
//! production path: at 512 x 424 against a baseline of the same size it costs seconds per
//! frame. It also holds the one definition of the rule, [`within`], that every implementation
//! calls, so that they agree bit for bit.

use crate::error::{CoreError, Result};
use crate::sensing::PointCloud;

use super::util::{check_cloud, retain_dynamic};

/// Default radius of the 3D static filter, metres: twice the report's Kinect noise at 4 m,
/// and a few pixel footprints at working distance.
pub const DEFAULT_RADIUS: f32 = 0.02;

/// The rule, defined once: `a` is within `sqrt(r2)` of `b`, computed as the `f32` squared
/// distance `dx*dx + dy*dy + dz*dz` (in that order) compared with `r2`.
///
/// Every implementation calls this function, so their answers are the same bit for bit. The
/// fast ones prune only where a proof over these exact `f32` operations says no point could
/// pass (rounding is monotone, and a sum of non-negative terms is at least each term).
/// Non-finite coordinates never pass.
#[inline]
pub fn within(a: [f32; 3], b: [f32; 3], r2: f32) -> bool {
    let dx = a[0] - b[0];
    let dy = a[1] - b[1];
    let dz = a[2] - b[2];
    dx * dx + dy * dy + dz * dz <= r2
}

/// Checks a filter radius (finite, positive, with a normal `f32` square) and returns `r * r`,
/// the `r2` that [`within`] takes.
pub fn radius_squared(radius: f32) -> Result<f32> {
    let r2 = radius * radius;
    if !(radius.is_finite() && radius > 0.0 && r2.is_normal()) {
        return Err(CoreError::Parameter {
            name: "static filter radius",
            value: radius as f64,
            message: format!(
                "must be a positive, finite distance in metres whose square is a normal f32 \
                 (the default is {DEFAULT_RADIUS} m)"
            ),
        });
    }
    Ok(r2)
}

/// Whether `point` is static: within the radius (`r2` = radius squared) of some baseline point.
#[inline]
pub fn is_static(baseline: &[[f32; 3]], r2: f32, point: [f32; 3]) -> bool {
    baseline.iter().any(|&b| within(point, b, r2))
}

/// Writes the dynamic points of `input` (not within `radius` of any baseline point) into `out`
/// (cleared first, capacity kept), in input order with their pixels; returns how many.
pub fn filter(
    baseline: &[[f32; 3]],
    radius: f32,
    input: &PointCloud,
    out: &mut PointCloud,
) -> Result<usize> {
    let r2 = radius_squared(radius)?;
    check_cloud(input)?;
    Ok(retain_dynamic(input, out, |p| is_static(baseline, r2, p)))
}

/// Counts the dynamic points of `input` without writing them.
pub fn count_dynamic(baseline: &[[f32; 3]], radius: f32, input: &PointCloud) -> Result<usize> {
    let r2 = radius_squared(radius)?;
    Ok(input
        .points
        .iter()
        .filter(|&&p| !is_static(baseline, r2, p))
        .count())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn within_is_inclusive_and_rejects_non_finite() {
        let r2 = radius_squared(0.5).unwrap();
        assert!(within([0.0; 3], [0.5, 0.0, 0.0], r2));
        assert!(!within([0.0; 3], [0.500_001, 0.0, 0.0], r2));
        assert!(!within([f32::NAN, 0.0, 0.0], [0.0; 3], r2));
        assert!(!within([f32::INFINITY, 0.0, 0.0], [0.0; 3], r2));
    }

    #[test]
    fn bad_radii_are_errors_that_name_the_value() {
        for r in [0.0, -0.1, f32::NAN, f32::INFINITY, 1e-30, 1e30] {
            let err = radius_squared(r).unwrap_err().to_string();
            assert!(err.contains("static filter radius"), "{err}");
        }
        assert_eq!(radius_squared(0.02).unwrap(), 0.02f32 * 0.02);
    }

    #[test]
    fn brute_force_keeps_far_points_in_order() {
        let baseline = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]];
        let mut input = PointCloud::default();
        input.push([0.01, 0.0, 0.0], 7);
        input.push([0.5, 0.0, 0.0], 8);
        input.push([1.0, 0.015, 0.0], 9);
        input.push([3.0, 0.0, 0.0], 10);
        let mut out = PointCloud::default();
        assert_eq!(filter(&baseline, 0.02, &input, &mut out).unwrap(), 2);
        assert_eq!(out.pixels, vec![8, 10]);
        assert_eq!(count_dynamic(&baseline, 0.02, &input).unwrap(), 2);
        assert_eq!(count_dynamic(&[], 0.02, &input).unwrap(), 4);
    }
}
