//! The orbit camera of the 3D view, as in RViz and Foxglove: a target point, a distance and
//! two angles; left drag orbits, right or middle drag pans, the wheel zooms. World Z is up.

use nalgebra::{Matrix4, Point3, Vector3};

/// Near and far planes, metres.
const NEAR: f32 = 0.02;
const FAR: f32 = 100.0;

/// An orbit camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrbitCamera {
    pub target: Point3<f32>,
    pub distance: f32,
    /// Angle around Z from +X, radians.
    pub yaw: f32,
    /// Angle above the XY plane, radians.
    pub pitch: f32,
    /// Vertical field of view, radians.
    pub fov_y: f32,
}

impl OrbitCamera {
    /// A camera looking at a sphere (`centre`, `radius`) from the front right, above.
    pub fn framing(centre: Point3<f32>, radius: f32) -> Self {
        let mut c = Self {
            target: centre,
            distance: 1.0,
            yaw: (-50.0f32).to_radians(),
            pitch: 30.0f32.to_radians(),
            fov_y: 45.0f32.to_radians(),
        };
        c.frame(centre, radius);
        c
    }

    /// Keeps the angles and moves so that the sphere fills the view.
    pub fn frame(&mut self, centre: Point3<f32>, radius: f32) {
        self.target = centre;
        let r = radius.max(0.05);
        self.distance = (r / (0.5 * self.fov_y).sin()).clamp(0.1, 50.0);
    }

    /// The eye position.
    pub fn eye(&self) -> Point3<f32> {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        self.target + Vector3::new(cp * cy, cp * sy, sp) * self.distance
    }

    /// World to view.
    pub fn view(&self) -> Matrix4<f32> {
        Matrix4::look_at_rh(&self.eye(), &self.target, &Vector3::z())
    }

    /// View to clip, wgpu's depth range 0 to 1.
    pub fn projection(&self, aspect: f32) -> Matrix4<f32> {
        let f = 1.0 / (0.5 * self.fov_y).tan();
        let a = aspect.max(1e-3);
        let (n, fa) = (NEAR, FAR);
        Matrix4::new(
            f / a,
            0.0,
            0.0,
            0.0, //
            0.0,
            f,
            0.0,
            0.0, //
            0.0,
            0.0,
            fa / (n - fa),
            fa * n / (n - fa), //
            0.0,
            0.0,
            -1.0,
            0.0,
        )
    }

    /// Projection times view.
    pub fn view_projection(&self, aspect: f32) -> Matrix4<f32> {
        self.projection(aspect) * self.view()
    }

    /// Orbits by a drag of `dx`, `dy` pixels.
    pub fn orbit(&mut self, dx: f32, dy: f32) {
        self.yaw -= dx * 0.008;
        self.pitch = (self.pitch + dy * 0.008).clamp(-1.55, 1.55);
    }

    /// Pans by a drag of `dx`, `dy` pixels in a view `height` pixels high.
    pub fn pan(&mut self, dx: f32, dy: f32, height: f32) {
        let view = self.view();
        let right = Vector3::new(view[(0, 0)], view[(0, 1)], view[(0, 2)]);
        let up = Vector3::new(view[(1, 0)], view[(1, 1)], view[(1, 2)]);
        let per_pixel = 2.0 * self.distance * (0.5 * self.fov_y).tan() / height.max(1.0);
        self.target += (-right * dx + up * dy) * per_pixel;
    }

    /// Zooms by `steps` wheel steps (positive: closer).
    pub fn zoom(&mut self, steps: f32) {
        self.distance = (self.distance * 0.9f32.powf(steps)).clamp(0.05, 80.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_target_projects_to_the_centre_and_depth_is_in_range() {
        let c = OrbitCamera::framing(Point3::new(0.3, -0.2, 1.0), 0.8);
        let m = c.view_projection(1.5);
        let p = m * c.target.to_homogeneous();
        let ndc = p.xyz() / p.w;
        assert!(ndc.x.abs() < 1e-5 && ndc.y.abs() < 1e-5, "{ndc:?}");
        assert!(ndc.z > 0.0 && ndc.z < 1.0, "{ndc:?}");
        // A point above the target is above the centre of the image.
        let up = m * Point3::new(0.3, -0.2, 1.2).to_homogeneous();
        assert!(up.y / up.w > 0.0);
    }

    #[test]
    fn framing_keeps_the_sphere_in_view() {
        let c = OrbitCamera::framing(Point3::origin(), 1.0);
        let m = c.view_projection(1.0);
        for p in [
            Point3::new(1.0, 0.0, 0.0),
            Point3::new(0.0, 1.0, 0.0),
            Point3::new(0.0, 0.0, 1.0),
        ] {
            let q = m * p.to_homogeneous();
            assert!(
                (q.x / q.w).abs() <= 1.0 && (q.y / q.w).abs() <= 1.0,
                "{p:?}"
            );
        }
    }

    #[test]
    fn orbit_keeps_the_distance_and_pan_moves_the_target() {
        let mut c = OrbitCamera::framing(Point3::origin(), 1.0);
        let d = (c.eye() - c.target).norm();
        c.orbit(120.0, -40.0);
        assert!(((c.eye() - c.target).norm() - d).abs() < 1e-4);
        let t = c.target;
        c.pan(50.0, 0.0, 600.0);
        assert!((c.target - t).norm() > 1e-3);
        let before = c.distance;
        c.zoom(2.0);
        assert!(c.distance < before);
    }
}
