//! Scoring the controller against the ground truth: stops (false or not, the true distance
//! while stopped), detection latency from the true entry into clearance + `S_p`, missed
//! entries, and the per-step timeline. Reads the world; never feeds the controller.

use reflex_app::control::ssm::{SsmInputs, protective_distance};
use reflex_app::control::{Reason, State};
use reflex_app::host::SafetySample;
use reflex_app::host::safety::{SPEED_EPSILON, audit};
use reflex_app::{ControlEvent, Controller};

use crate::error::Result;
use crate::events::{
    ContactRecord, ControlSummary, DETECTION_LATENCY, LatencyBudget, SensingBudgetRecord,
    StopRecord, Unavoidable,
};
use crate::world::World;

/// One row of the run's timeline (for plots; not part of the summary).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimelineRow {
    /// Time, seconds.
    pub t: f64,
    /// True separation (nearest obstacle present), metres.
    pub true_distance: Option<f64>,
    /// Measured separation, metres.
    pub measured_distance: Option<f64>,
    /// The robot's speed scale.
    pub speed_scale: f64,
    /// `clearance + S_p` of the nearest tracked obstacle, metres.
    pub threshold: Option<f64>,
    /// The controller's state.
    pub state: State,
}

pub(super) struct Scoring {
    pub timeline: Vec<TimelineRow>,
    stops: Vec<StopRecord>,
    /// The stop being scored (until the robot moves again).
    open_stop: Option<usize>,
    /// True entry into clearance + S_p while moving, not yet followed by a stop.
    entry: Option<f64>,
    latencies: Vec<f64>,
    missed: u64,
    clearance: f64,
    /// The safety log, with the true separation.
    pub safety: Vec<SafetySample>,
    /// Contact episodes, classified by the robot's speed.
    contacts: Vec<ContactRecord>,
    /// Per obstacle: the open contact episode's index in `contacts`.
    open_contacts: Vec<Option<usize>>,
    /// Per obstacle: when a camera first saw it, its true separation and clearance + `S_p`
    /// (true speed) at that step.
    seen: Vec<Option<FirstSight>>,
}

/// An obstacle's first sight by a camera, against the ground truth.
#[derive(Debug, Clone, Copy)]
struct FirstSight {
    t: f64,
    separation: f64,
    protective: f64,
}

impl Scoring {
    pub fn new(clearance: f64) -> Self {
        Self {
            timeline: Vec::new(),
            stops: Vec::new(),
            open_stop: None,
            entry: None,
            latencies: Vec::new(),
            missed: 0,
            clearance,
            safety: Vec::new(),
            contacts: Vec::new(),
            open_contacts: Vec::new(),
            seen: Vec::new(),
        }
    }

    /// A controller event of this step: stops open a record.
    pub fn on_event(
        &mut self,
        e: &ControlEvent,
        controller: &Controller,
        world: &World,
    ) -> Result<()> {
        let ControlEvent::StateChanged(tr) = e else {
            return Ok(());
        };
        if tr.to == State::Stopping || (tr.to == State::Fault && tr.from.moves()) {
            let predicted_true_distance = if tr.reason == Reason::CollisionPredicted {
                world.preview_true_distance(controller.preview())?
            } else {
                None
            };
            self.stops.push(StopRecord {
                t: tr.t,
                reason: tr.reason,
                measured_distance: tr.min_distance,
                true_distance: None,
                min_true_distance: None,
                separation: tr.separation,
                predicted_true_distance,
                false_stop: false,
            });
            self.open_stop = Some(self.stops.len() - 1);
            if !tr.reason.is_fault()
                && let Some(e) = self.entry.take()
            {
                self.latencies.push(tr.t - e);
            }
        }
        if tr.to.moves() {
            self.open_stop = None;
        }
        Ok(())
    }

    /// Scores the controller's step against the ground truth.
    pub fn score(&mut self, controller: &Controller, world: &World) {
        let t = world.time();
        let reactor = controller.reactor();
        let report = reactor.report();
        let cfg = *reactor.config();
        let scale = controller.executor().speed_scale();
        let frame_period = world.slowest_frame_period();
        let mut true_min: Option<f64> = None;
        let mut inside = false;
        self.seen.resize(world.obstacles.len(), None);
        for (k, (d, speed)) in world.obstacle_speeds().enumerate() {
            let Some(d) = d else { continue };
            true_min = Some(true_min.map_or(d, |m: f64| m.min(d)));
            let sep = protective_distance(
                &cfg.ssm,
                &cfg.stopping,
                &SsmInputs {
                    obstacle_speed: Some(speed),
                    robot_speed_full: report.robot_speed_full,
                    speed_scale: scale,
                    frame_period,
                    control_period: cfg.control_period,
                    robot_padding: cfg.pipeline.robot_filter.padding,
                },
            );
            if d < self.clearance + sep.s_p {
                inside = true;
            }
            if let (None, Some(seen)) = (self.seen[k], world.obstacles[k].first_seen) {
                self.seen[k] = Some(FirstSight {
                    t: seen,
                    separation: d,
                    protective: self.clearance + sep.s_p,
                });
            }
        }
        let state = controller.state();
        if inside && state.moves() && self.entry.is_none() && scale > 0.0 {
            self.entry = Some(t);
        }
        if !inside && self.entry.take().is_some() {
            self.missed += 1;
        }
        if let Some(k) = self.open_stop {
            let s = &mut self.stops[k];
            if s.true_distance.is_none() {
                s.true_distance = true_min;
            }
            if let Some(d) = true_min {
                s.min_true_distance = Some(s.min_true_distance.map_or(d, |m| m.min(d)));
            }
            let threshold = self.clearance + s.separation.map_or(0.0, |x| x.s_p);
            let path_was_clear = s.predicted_true_distance.is_none_or(|d| d > threshold);
            s.false_stop = !s.reason.is_fault()
                && s.min_true_distance.is_none_or(|m| m > threshold)
                && path_was_clear;
        }
        // The safety log and the contacts: a contact is scored with the speed the robot
        // arrived with (the last step's command) and every speed it had while in contact.
        let arrival_speed = self.safety.last().map_or(0.0, |s| s.robot_speed);
        if let Some(sample) = controller.safety_sample() {
            let mut sample = *sample;
            sample.true_separation = true_min;
            self.safety.push(sample);
        }
        let speed_now = self.safety.last().map_or(0.0, |s| s.robot_speed);
        self.open_contacts.resize(world.obstacles.len(), None);
        for (k, o) in world.obstacles.iter().enumerate() {
            match (o.in_contact && o.present, self.open_contacts[k]) {
                (true, None) => {
                    let speed = arrival_speed.max(speed_now);
                    let (link, link_fixed) = world
                        .nearest_body(k)
                        .map_or((String::new(), false), |(l, f)| (l.to_owned(), f));
                    let seen = self.seen[k];
                    let mut record = ContactRecord {
                        t,
                        obstacle: o.name.clone(),
                        link,
                        link_fixed,
                        no_escape: !link_fixed && world.contact_has_no_escape(k),
                        state,
                        speed_at_contact: arrival_speed,
                        max_robot_speed: speed,
                        robot_moving: speed > SPEED_EPSILON,
                        first_seen: seen.map(|s| s.t),
                        separation_when_seen: seen.map(|s| s.separation),
                        protective_when_seen: seen.map(|s| s.protective),
                        unavoidable: None,
                    };
                    record.unavoidable = Unavoidable::judge(&record);
                    self.contacts.push(record);
                    self.open_contacts[k] = Some(self.contacts.len() - 1);
                }
                (true, Some(i)) => {
                    let c = &mut self.contacts[i];
                    c.max_robot_speed = c.max_robot_speed.max(arrival_speed).max(speed_now);
                    c.robot_moving = c.max_robot_speed > SPEED_EPSILON;
                    c.unavoidable = Unavoidable::judge(c);
                }
                (false, Some(_)) => self.open_contacts[k] = None,
                (false, None) => {}
            }
        }
        self.timeline.push(TimelineRow {
            t,
            true_distance: true_min,
            measured_distance: report.min_distance,
            speed_scale: scale,
            threshold: report.separation.map(|s| s.s_p + self.clearance),
            state,
        });
    }

    pub fn summary(&self, controller: &Controller) -> ControlSummary {
        let stats = controller.stats();
        let contacts_moving = self.contacts.iter().filter(|c| c.robot_moving).count() as u64;
        let obstacle_stops: Vec<&StopRecord> =
            self.stops.iter().filter(|s| !s.reason.is_fault()).collect();
        ControlSummary {
            task_completed: stats.task_completed,
            cycle_time: stats.cycle_time,
            unobstructed_cycle_time: stats.unobstructed_cycle_time,
            stops: obstacle_stops.len() as u64,
            false_stops: obstacle_stops.iter().filter(|s| s.false_stop).count() as u64,
            fault_stops: self.stops.iter().filter(|s| s.reason.is_fault()).count() as u64,
            stop_records: self.stops.clone(),
            min_measured_distance: stats.min_measured_distance,
            detection_latencies: self.latencies.clone(),
            detection_latency_definition: DETECTION_LATENCY,
            missed_entries: self.missed,
            transitions: stats.transitions,
            replans: stats.replans,
            final_state: stats.final_state,
            modelled_latency: controller.reactor().config().ssm.processing_latency,
            latency_budget: latency_budget(controller),
            late_frames: controller.frame_ages().0,
            worst_frame_age: controller.frame_ages().1,
            sensing_budget: controller
                .sensing_budgets()
                .iter()
                .zip(controller.cameras())
                .map(|(b, c)| SensingBudgetRecord {
                    camera: c.name.clone(),
                    range: b.range,
                    sigma: b.sigma,
                    noise: b.noise,
                    quantization: b.quantization,
                    footprint: b.footprint,
                    calibration: b.calibration,
                    z_d_model: b.z_d,
                    z_d: controller.reactor().config().ssm.sensing_uncertainty,
                })
                .collect(),
            ssm_audit: audit(&self.safety, SPEED_EPSILON),
            contacts_moving,
            contacts_stationary: self.contacts.len() as u64 - contacts_moving,
            contact_records: self.contacts.clone(),
        }
    }
}

/// The controller's latency budget, term by term (as `control/ssm.rs` computes `T_r`).
pub fn latency_budget(controller: &Controller) -> LatencyBudget {
    let cfg = controller.reactor().config();
    let frame_period = controller
        .cameras()
        .iter()
        .map(|c| 1.0 / c.rate_hz)
        .fold(0.0, f64::max);
    let (frame_age, processing) = (cfg.ssm.frame_latency, cfg.ssm.processing_latency);
    let command = cfg.control_period + cfg.ssm.command_latency;
    let reaction_time = frame_period + frame_age + processing + command;
    LatencyBudget {
        frame_period,
        frame_age,
        processing,
        command,
        reaction_time,
        brake_delay: cfg.stopping.brake_delay,
        to_braking: reaction_time + cfg.stopping.brake_delay,
    }
}
