//! Obstacle tracking: the pipeline's clusters of each camera frame are associated with the
//! tracks of that camera (nearest centroid within a gate, greedy, in a fixed order), and each
//! track's velocity is a smoothed finite difference of its centroid between frames. Tracks of
//! different cameras whose boxes overlap (with a margin) fuse into one [`Obstacle`]: the union
//! of their boxes and points, the largest of their speeds. Tracks are per camera because two
//! cameras see different faces of a body: their centroids differ, and mixing them would fake
//! a velocity.
//!
//! Everything is deterministic: clusters come in the pipeline's order, ties go to the lower
//! index, no hashing.

use nalgebra::{Point3, Vector3};
use reflex_core::collision::Cluster;

/// Parameters of tracking.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackingParams {
    /// Largest centroid jump between two frames of one track, metres.
    pub gate: f64,
    /// A track not seen for longer is dropped, seconds.
    pub max_age: f64,
    /// Weight of the newest velocity sample, (0, 1].
    pub smoothing: f64,
    /// Speeds above this are clamped (centroid jumps when a body enters the view), m/s.
    pub max_speed: f64,
    /// Margin by which boxes of two cameras' tracks may miss each other and still fuse, metres.
    pub fuse_margin: f64,
}

impl Default for TrackingParams {
    fn default() -> Self {
        Self {
            gate: 0.5,
            max_age: 0.25,
            smoothing: 0.5,
            max_speed: 5.0,
            fuse_margin: 0.10,
        }
    }
}

/// One camera's track of one body.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    /// Unique id (in order of creation).
    pub id: u64,
    /// The camera that sees it.
    pub camera: usize,
    /// Centroid at the last sighting.
    pub centroid: Point3<f64>,
    /// Box at the last sighting.
    pub min: [f64; 3],
    /// Box at the last sighting.
    pub max: [f64; 3],
    /// Smoothed velocity, m/s (meaningful once `samples > 0`).
    pub velocity: Vector3<f64>,
    /// Velocity samples so far (0: speed unknown).
    pub samples: u32,
    /// Time of the last sighting.
    pub last_seen: f64,
    /// Index of the cluster in the camera's last frame that updated it (`None`: not seen in
    /// the last frame).
    pub cluster: Option<usize>,
}

/// A fused obstacle: what the controller measures against.
#[derive(Debug, Clone, PartialEq)]
pub struct Obstacle {
    /// Smallest track id among its tracks (a stable name).
    pub id: u64,
    /// Union of the tracks' boxes.
    pub min: [f64; 3],
    /// Union of the tracks' boxes.
    pub max: [f64; 3],
    /// Largest tracked speed, m/s (`None`: no track has a velocity yet).
    pub speed: Option<f64>,
    /// Velocity of the fastest track, m/s (zero when unknown).
    pub velocity: Vector3<f64>,
    /// (camera, cluster index in that camera's last frame) of its members.
    pub members: Vec<(usize, usize)>,
}

/// Tracks per camera.
#[derive(Debug, Clone, Default)]
pub struct Tracker {
    params: TrackingParams,
    tracks: Vec<Vec<Track>>,
    next_id: u64,
}

impl Tracker {
    /// A tracker for `cameras` cameras.
    pub fn new(params: TrackingParams, cameras: usize) -> Self {
        Self {
            params,
            tracks: vec![Vec::new(); cameras],
            next_id: 0,
        }
    }

    /// Adds a camera.
    pub fn add_camera(&mut self) {
        self.tracks.push(Vec::new());
    }

    /// Every live track of a camera.
    pub fn tracks(&self, camera: usize) -> &[Track] {
        self.tracks.get(camera).map_or(&[], Vec::as_slice)
    }

    /// Updates the tracks of `camera` with the clusters of its frame at time `t`.
    pub fn update(&mut self, camera: usize, t: f64, clusters: &[Cluster]) {
        let p = self.params;
        let Some(tracks) = self.tracks.get_mut(camera) else {
            return;
        };
        tracks.retain(|tr| t - tr.last_seen <= p.max_age && t >= tr.last_seen);
        for tr in tracks.iter_mut() {
            tr.cluster = None;
        }
        let mut taken = vec![false; tracks.len()];
        for (ci, c) in clusters.iter().enumerate() {
            // Nearest free track within the gate.
            let mut best: Option<(usize, f64)> = None;
            for (k, tr) in tracks.iter().enumerate() {
                if taken[k] {
                    continue;
                }
                let d = (c.centroid - tr.centroid).norm();
                if d <= p.gate && best.is_none_or(|(_, bd)| d < bd) {
                    best = Some((k, d));
                }
            }
            let min = c.min.map(f64::from);
            let max = c.max.map(f64::from);
            match best {
                Some((k, _)) => {
                    taken[k] = true;
                    let tr = &mut tracks[k];
                    let dt = t - tr.last_seen;
                    if dt > 1e-9 {
                        let mut v = (c.centroid - tr.centroid) / dt;
                        let speed = v.norm();
                        if speed > p.max_speed {
                            v *= p.max_speed / speed;
                        }
                        tr.velocity = if tr.samples == 0 {
                            v
                        } else {
                            tr.velocity * (1.0 - p.smoothing) + v * p.smoothing
                        };
                        tr.samples += 1;
                    }
                    tr.centroid = c.centroid;
                    tr.min = min;
                    tr.max = max;
                    tr.last_seen = t;
                    tr.cluster = Some(ci);
                }
                None => {
                    tracks.push(Track {
                        id: self.next_id,
                        camera,
                        centroid: c.centroid,
                        min,
                        max,
                        velocity: Vector3::zeros(),
                        samples: 0,
                        last_seen: t,
                        cluster: Some(ci),
                    });
                    taken.push(true);
                    self.next_id += 1;
                }
            }
        }
    }

    /// Drops every track of a camera (its frames went bad).
    pub fn clear_camera(&mut self, camera: usize) {
        if let Some(t) = self.tracks.get_mut(camera) {
            t.clear();
        }
    }

    /// The fused obstacles at time `t`: tracks seen within `max_age` and in their camera's
    /// last frame, merged across cameras where their boxes overlap.
    pub fn obstacles(&self, t: f64, out: &mut Vec<Obstacle>) {
        out.clear();
        let p = self.params;
        for tracks in &self.tracks {
            for tr in tracks {
                let Some(cluster) = tr.cluster else { continue };
                if t - tr.last_seen > p.max_age {
                    continue;
                }
                let speed = (tr.samples > 0).then(|| tr.velocity.norm());
                out.push(Obstacle {
                    id: tr.id,
                    min: tr.min,
                    max: tr.max,
                    speed,
                    velocity: if speed.is_some() {
                        tr.velocity
                    } else {
                        Vector3::zeros()
                    },
                    members: vec![(tr.camera, cluster)],
                });
            }
        }
        // Merge overlapping boxes until nothing changes (few obstacles: quadratic is fine).
        let mut merged = true;
        while merged {
            merged = false;
            'outer: for a in 0..out.len() {
                for b in a + 1..out.len() {
                    if overlap(&out[a], &out[b], p.fuse_margin) {
                        let o = out.remove(b);
                        let m = &mut out[a];
                        for k in 0..3 {
                            m.min[k] = m.min[k].min(o.min[k]);
                            m.max[k] = m.max[k].max(o.max[k]);
                        }
                        m.id = m.id.min(o.id);
                        match (m.speed, o.speed) {
                            (Some(x), Some(y)) if y > x => {
                                m.speed = Some(y);
                                m.velocity = o.velocity;
                            }
                            (None, Some(y)) => {
                                m.speed = Some(y);
                                m.velocity = o.velocity;
                            }
                            _ => {}
                        }
                        m.members.extend(o.members);
                        merged = true;
                        break 'outer;
                    }
                }
            }
        }
    }
}

fn overlap(a: &Obstacle, b: &Obstacle, margin: f64) -> bool {
    (0..3).all(|k| a.min[k] - margin <= b.max[k] && b.min[k] - margin <= a.max[k])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cluster(x: f64, y: f64, z: f64, half: f32) -> Cluster {
        let c = [x as f32, y as f32, z as f32];
        Cluster {
            points: 100,
            centroid: Point3::new(x, y, z),
            min: [c[0] - half, c[1] - half, c[2] - half],
            max: [c[0] + half, c[1] + half, c[2] + half],
        }
    }

    #[test]
    fn a_moving_cluster_gets_its_velocity_and_two_cameras_fuse() {
        let mut tr = Tracker::new(TrackingParams::default(), 2);
        let mut out = Vec::new();
        for k in 0..10 {
            let t = k as f64 / 30.0;
            tr.update(0, t, &[cluster(0.5, -1.0 + 0.6 * t, 1.0, 0.15)]);
            tr.update(1, t, &[cluster(0.52, -1.0 + 0.6 * t + 0.05, 1.02, 0.1)]);
        }
        tr.obstacles(9.0 / 30.0, &mut out);
        assert_eq!(out.len(), 1, "{out:?}");
        let o = &out[0];
        assert_eq!(o.members.len(), 2);
        let v = o.speed.unwrap();
        assert!((v - 0.6).abs() < 1e-6, "speed {v}");
        assert!(o.velocity.y > 0.59);
        // A far second body stays separate, with an unknown speed.
        tr.update(
            0,
            10.0 / 30.0,
            &[
                cluster(0.5, -1.0 + 0.2, 1.0, 0.15),
                cluster(-1.0, 1.0, 1.0, 0.1),
            ],
        );
        tr.obstacles(10.0 / 30.0, &mut out);
        assert_eq!(out.len(), 2);
        assert!(out.iter().any(|o| o.speed.is_none()));
    }

    #[test]
    fn old_tracks_are_dropped() {
        let mut tr = Tracker::new(TrackingParams::default(), 1);
        tr.update(0, 0.0, &[cluster(0.0, 0.0, 0.0, 0.1)]);
        let mut out = Vec::new();
        tr.obstacles(1.0, &mut out);
        assert!(out.is_empty());
        tr.update(0, 1.0, &[]);
        assert!(tr.tracks(0).is_empty());
    }
}
