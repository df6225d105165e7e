//! Object flows: an obstacle's centre along straight segments between waypoints, at a constant
//! speed or with given times, once or looped.

use nalgebra::Vector3;

/// A flow ready to sample: knots (time, position) with times from 0.
#[derive(Debug, Clone)]
pub struct Flow {
    times: Vec<f64>,
    points: Vec<Vector3<f64>>,
    looped: bool,
}

impl Flow {
    /// Waypoints visited at `speed` m/s; a looped flow closes back to the first point.
    pub fn with_speed(waypoints: &[[f64; 3]], speed: f64, looped: bool) -> Self {
        let mut points: Vec<Vector3<f64>> = waypoints.iter().map(|w| Vector3::from(*w)).collect();
        if looped && points.len() > 1 {
            points.push(points[0]);
        }
        let mut times = Vec::with_capacity(points.len());
        let mut t = 0.0;
        for (k, p) in points.iter().enumerate() {
            if k > 0 {
                t += (p - points[k - 1]).norm() / speed;
            }
            times.push(t);
        }
        Self {
            times,
            points,
            looped,
        }
    }

    /// Waypoints with times (increasing, the first at 0).
    pub fn with_times(points: &[(f64, [f64; 3])], looped: bool) -> Self {
        Self {
            times: points.iter().map(|p| p.0).collect(),
            points: points.iter().map(|p| Vector3::from(p.1)).collect(),
            looped,
        }
    }

    /// Time to the last point, seconds.
    pub fn period(&self) -> f64 {
        self.times.last().copied().unwrap_or(0.0)
    }

    /// Position `t` seconds after the flow's start (clamped to its ends when not looped).
    pub fn position(&self, t: f64) -> Vector3<f64> {
        let period = self.period();
        let mut t = t.max(0.0);
        if self.looped && period > 0.0 {
            t -= (t / period).floor() * period;
        }
        if t >= period {
            return *self.points.last().expect("flows have points");
        }
        // First knot after t.
        let k = self.times.partition_point(|&x| x <= t).max(1);
        let (t0, t1) = (self.times[k - 1], self.times[k]);
        let f = if t1 > t0 { (t - t0) / (t1 - t0) } else { 1.0 };
        self.points[k - 1] + (self.points[k] - self.points[k - 1]) * f
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speed_flows_move_at_their_speed_and_stop_or_loop() {
        let f = Flow::with_speed(
            &[[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [2.0, 1.0, 0.0]],
            0.5,
            false,
        );
        assert_eq!(f.period(), 6.0);
        assert!((f.position(1.0) - Vector3::new(0.5, 0.0, 0.0)).norm() < 1e-12);
        assert!((f.position(5.0) - Vector3::new(2.0, 0.5, 0.0)).norm() < 1e-12);
        assert_eq!(f.position(100.0), Vector3::new(2.0, 1.0, 0.0));
        let looped = Flow::with_speed(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]], 1.0, true);
        assert_eq!(looped.period(), 2.0);
        assert!((looped.position(1.5) - Vector3::new(0.5, 0.0, 0.0)).norm() < 1e-12);
        assert!((looped.position(4.25) - Vector3::new(0.25, 0.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn timed_flows_interpolate() {
        let f = Flow::with_times(&[(0.0, [0.0; 3]), (2.0, [0.0, 0.0, 4.0])], false);
        assert!((f.position(0.5).z - 1.0).abs() < 1e-12);
        assert_eq!(f.position(-1.0), Vector3::zeros());
        let single = Flow::with_times(&[(0.0, [1.0, 2.0, 3.0])], true);
        assert_eq!(single.position(7.0), Vector3::new(1.0, 2.0, 3.0));
    }
}
