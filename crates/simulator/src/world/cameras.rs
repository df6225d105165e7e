//! Capturing: each camera at its own rate, with the scenario's injected faults applied to what
//! it delivers; static baselines of the empty cell.

use std::collections::VecDeque;

use reflex_core::sensing::DepthFrame;
use reflex_core::sensing::virtual_camera::noise::derive_seed;

use super::World;
use crate::error::{Result, SimError};
use crate::events::Event;
use crate::scenario::FaultKind;
use crate::scenario::fault::garbage;

/// How a camera's frame reaches the controller this step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DeliveryKind {
    /// The frame just rendered (garbage while a garbage fault is active).
    Fresh,
    /// The last delivered frame again, with its old timestamp (a frozen camera).
    Frozen,
}

/// The way from a camera with errors ([`crate::scenario::CameraErrorSpec`]) to the
/// controller: frames wait out the delay in a queue, some are lost.
#[derive(Debug, Clone, Default)]
pub(crate) struct Transport {
    pub latency: f64,
    pub frame_drop: f64,
    /// Frames on their way: (due time, kind, (stamp, depth)).
    pub queue: VecDeque<(f64, DeliveryKind, (f64, Vec<f32>))>,
    /// The last frame sent (what a frozen camera repeats).
    pub last_sent: Option<(f64, Vec<f32>)>,
}

/// A frame a camera delivers in this step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Delivery {
    /// The camera's index.
    pub camera: usize,
    /// Fresh or frozen.
    pub kind: DeliveryKind,
}

impl World {
    /// Captures every camera whose next frame is due at the current time (each at its own
    /// rate), with the injected faults: a dropped-out camera delivers nothing, a frozen one
    /// its last frame again, a garbage one a seeded garbage image. Returns what is delivered;
    /// [`World::delivered_frame`] gives each frame and its stamp.
    pub fn capture(&mut self) -> Result<&[Delivery]> {
        let t = self.time();
        for f in &mut self.faults {
            let active = t + 1e-9 >= f.from && t + 1e-9 < f.to;
            if active != f.active {
                f.active = active;
                self.pending.push(Event::FaultInjected {
                    t,
                    camera: self.cameras[f.camera].summary.name.clone(),
                    fault: f.kind.to_string(),
                    active,
                });
            }
        }
        self.deliveries.clear();
        if !self.capture {
            return Ok(&self.deliveries);
        }
        for i in 0..self.cameras.len() {
            let c = &self.cameras[i];
            let due = t + 1e-9 >= c.next_index as f64 / c.rate;
            let mut captured = None;
            if due {
                self.cameras[i].next_index = ((t + 1e-9) * c.rate).floor() as u64 + 1;
                let fault = self
                    .faults
                    .iter()
                    .find(|f| f.active && f.camera == i)
                    .map(|f| f.kind);
                captured = match fault {
                    Some(FaultKind::CameraDropout) => None,
                    Some(FaultKind::FrozenFrames) => {
                        let c = &self.cameras[i];
                        // Nothing to repeat yet: nothing delivered.
                        let sent = match &c.transport {
                            Some(tr) => tr.last_sent.is_some(),
                            None => c.last_delivered.is_some(),
                        };
                        sent.then_some(DeliveryKind::Frozen)
                    }
                    Some(FaultKind::DepthGarbage) => {
                        self.capture_camera(i, t)?;
                        let seed = derive_seed(self.seed ^ 0x6a09_e667, i as u64, self.step);
                        garbage(&mut self.cameras[i].frame.depth, seed);
                        Some(DeliveryKind::Fresh)
                    }
                    None => {
                        self.capture_camera(i, t)?;
                        Some(DeliveryKind::Fresh)
                    }
                };
            }
            let drop_draw = derive_seed(self.seed ^ 0x3c6e_f372, i as u64, self.step);
            let c = &mut self.cameras[i];
            let delivered = match &mut c.transport {
                None => {
                    if captured == Some(DeliveryKind::Fresh) {
                        match &mut c.last_delivered {
                            Some((stamp, buf)) => {
                                *stamp = t;
                                buf.clear();
                                buf.extend_from_slice(&c.frame.depth);
                            }
                            slot => *slot = Some((t, c.frame.depth.clone())),
                        }
                    }
                    captured
                }
                Some(tr) => {
                    if let Some(kind) = captured {
                        let frame = match kind {
                            DeliveryKind::Fresh => {
                                let f = (t, c.frame.depth.clone());
                                tr.last_sent = Some(f.clone());
                                f
                            }
                            DeliveryKind::Frozen => tr.last_sent.clone().expect("checked"),
                        };
                        let u = (drop_draw >> 11) as f64 / (1u64 << 53) as f64;
                        if u < tr.frame_drop {
                            c.summary.frames_dropped += 1;
                        } else {
                            tr.queue.push_back((t + tr.latency, kind, frame));
                        }
                    }
                    // The newest frame whose delay has passed reaches the controller.
                    let mut out = None;
                    while tr.queue.front().is_some_and(|q| q.0 <= t + 1e-9) {
                        out = tr.queue.pop_front();
                    }
                    out.map(|(_, kind, frame)| {
                        c.last_delivered = Some(frame);
                        kind
                    })
                }
            };
            if let Some(kind) = delivered {
                self.deliveries.push(Delivery { camera: i, kind });
            }
        }
        Ok(&self.deliveries)
    }

    /// What [`World::capture`] delivered in this step.
    pub fn deliveries(&self) -> &[Delivery] {
        &self.deliveries
    }

    /// The frame a camera delivered in this step, with its stamp: `None` when it delivered
    /// nothing.
    pub fn delivered_frame(&self, camera: usize) -> Option<(f64, &[f32])> {
        if !self.deliveries.iter().any(|d| d.camera == camera) {
            return None;
        }
        let (stamp, depth) = self.cameras.get(camera)?.last_delivered.as_ref()?;
        Some((*stamp, depth.as_slice()))
    }

    /// Renders camera `index` now, whatever its rate and faults (no delivery is recorded).
    pub fn capture_now(&mut self, index: usize) -> Result<&DepthFrame> {
        if index >= self.cameras.len() {
            return Err(SimError::Request(format!(
                "camera index {index}: the scenario has {} cameras",
                self.cameras.len()
            )));
        }
        self.capture_camera(index, self.time())?;
        Ok(&self.cameras[index].frame)
    }

    /// Static baseline frames of camera `index`: the cell rendered with the robot and every
    /// obstacle hidden, `count` noisy frames (seeds apart from every frame's). Visibility is
    /// restored afterwards.
    pub fn baseline_frames(&mut self, index: usize, count: usize) -> Result<Vec<Vec<f32>>> {
        if index >= self.cameras.len() {
            return Err(SimError::Request(format!(
                "camera index {index}: the scenario has {} cameras",
                self.cameras.len()
            )));
        }
        let hidden: Vec<_> = self
            .robot_bodies
            .iter()
            .map(|b| b.scene_id)
            .chain(self.obstacles.iter().map(|o| o.scene_id))
            .collect();
        let was: Vec<bool> = hidden
            .iter()
            .map(|id| self.scene.dynamics()[id.0].visible)
            .collect();
        for id in &hidden {
            self.scene.set_visible(*id, false);
        }
        let c = &mut self.cameras[index];
        let mut frames = Vec::with_capacity(count);
        let mut result = Ok(());
        for k in 0..count as u64 {
            let mut frame = DepthFrame::new(&c.model);
            let seed = derive_seed(self.seed ^ 0xba5e_11e5, index as u64, k);
            if let Err(e) = c.renderer.render(&self.scene, seed, &mut frame) {
                result = Err(e);
                break;
            }
            frames.push(frame.depth);
        }
        for (id, v) in hidden.iter().zip(was) {
            self.scene.set_visible(*id, v);
        }
        result?;
        Ok(frames)
    }

    pub(crate) fn capture_camera(&mut self, i: usize, t: f64) -> Result<()> {
        let first_obstacle = self.first_obstacle_label;
        let c = &mut self.cameras[i];
        let index = c.summary.frames;
        let frame_seed = derive_seed(self.seed, i as u64, self.step);
        c.renderer.render(&self.scene, frame_seed, &mut c.frame)?;
        c.frame_time = Some(t);
        c.summary.frames += 1;
        // One pass: count the obstacle pixels and mark every obstacle seen (obstacles carry
        // consecutive labels from `first_obstacle`, in scenario order).
        let mut obstacle_pixels = 0;
        for &l in c.frame.labels.iter().filter(|&&l| l >= first_obstacle) {
            obstacle_pixels += 1;
            if let Some(o) = self.obstacles.get_mut((l - first_obstacle) as usize)
                && o.first_seen.is_none()
            {
                o.first_seen = Some(t);
            }
        }
        if obstacle_pixels > 0 {
            c.summary.frames_with_obstacle += 1;
        }
        self.pending.push(Event::Frame {
            t,
            camera: c.summary.name.clone(),
            index,
            valid_pixels: c.frame.valid_count(),
            obstacle_pixels,
            digest: format!("{:016x}", c.frame.digest()),
        });
        Ok(())
    }
}
