//! The run summary as `summary.json` and `reflex run --json` write it: the simulator's
//! [`Summary`] with its times rounded to the time step, under the `reflex.run.summary` schema.

use reflex_sim::Summary;

use super::schema::{Document, RUN_SUMMARY, round_to_step};

/// A copy of `summary` with every time on the step grid rounded to the time step.
pub fn rounded(summary: &Summary) -> Summary {
    let dt = summary.time_step;
    let r = |t: f64| round_to_step(t, dt);
    let ro = |t: Option<f64>| t.map(r);
    let mut s = summary.clone();
    s.simulated_time = r(s.simulated_time);
    for o in &mut s.obstacles {
        o.appeared_at = ro(o.appeared_at);
        o.min_distance_time = ro(o.min_distance_time);
        o.first_contact = ro(o.first_contact);
    }
    if let Some(c) = &mut s.control {
        c.cycle_time = ro(c.cycle_time);
        c.unobstructed_cycle_time = r(c.unobstructed_cycle_time);
        for stop in &mut c.stop_records {
            stop.t = r(stop.t);
        }
        for l in &mut c.detection_latencies {
            *l = r(*l);
        }
        for contact in &mut c.contact_records {
            contact.t = r(contact.t);
        }
        if let Some(worst) = &mut c.ssm_audit.worst {
            worst.t = r(worst.t);
        }
    }
    s
}

/// The summary document (pretty JSON, final newline).
pub fn to_json(summary: &Summary) -> Result<String, serde_json::Error> {
    Document::new(RUN_SUMMARY, &rounded(summary)).to_pretty()
}
