//! The panels around the 3D view: the top bar (run, time, play controls), the timeline to
//! scrub (bottom), and the side panel (controller state, speed scale, separation terms, the
//! closest pair, replay check, point counts, layers and the legend).

use eframe::egui;

use super::ViewerApp;
use crate::scene::{Rgba, class_colour, class_name, legend};
use crate::session::classify::PointClass;

fn colour(c: Rgba) -> egui::Color32 {
    egui::Color32::from_rgb(c[0], c[1], c[2])
}

fn swatch(ui: &mut egui::Ui, c: Rgba, text: &str) {
    ui.horizontal(|ui| {
        let (rect, _) = ui.allocate_exact_size(egui::vec2(14.0, 14.0), egui::Sense::hover());
        ui.painter().rect_filled(rect, 2.0, colour(c));
        ui.label(text);
    });
}

fn metres(v: Option<f64>) -> String {
    v.map_or_else(|| "n/a".into(), |v| format!("{v:.3} m"))
}

pub(super) fn top(app: &mut ViewerApp, ui: &mut egui::Ui) {
    egui::Panel::top("run").show(ui, |ui| {
        ui.horizontal(|ui| {
            let mode = if app.session.replay().is_some() {
                "replay"
            } else {
                "live"
            };
            ui.strong(format!("{} ({mode})", app.session.name()));
            let world = app.session.sim().world();
            ui.label(format!(
                "t = {:.2} s   step {} / {}",
                app.session.sim().time(),
                world.steps(),
                world.total_steps()
            ));
            ui.separator();
            let play = if app.paused {
                "play (Space)"
            } else {
                "pause (Space)"
            };
            if ui.button(play).clicked() {
                app.paused = !app.paused;
            }
            if ui.button("step (.)").clicked() {
                app.paused = true;
                app.step_once();
            }
            if ui.button("-").clicked() {
                app.speed = (app.speed / 2.0).max(1.0 / 16.0);
            }
            ui.label(format!("speed ×{}", app.speed));
            if ui.button("+").clicked() {
                app.speed = (app.speed * 2.0).min(16.0);
            }
            if ui.button("frame all (F)").clicked() {
                let (c, r) = super::home(&app.session);
                app.camera.frame(c, r);
            }
            if app.session.is_finished() {
                ui.colored_label(egui::Color32::LIGHT_BLUE, "finished");
            }
            if let Some(e) = &app.error {
                ui.colored_label(egui::Color32::LIGHT_RED, e);
            }
        });
    });
}

pub(super) fn timeline(app: &mut ViewerApp, ui: &mut egui::Ui) {
    egui::Panel::bottom("timeline").show(ui, |ui| {
        let last = app.session.history().len() - 1;
        let mut at = app.shown.unwrap_or(last);
        ui.horizontal(|ui| {
            ui.label("timeline");
            let width = (ui.available_width() - 160.0).max(100.0);
            ui.spacing_mut().slider_width = width;
            let changed = ui
                .add(egui::Slider::new(&mut at, 0..=last.max(1)).show_value(false))
                .changed();
            if changed {
                app.paused = true;
                app.shown = (at < last).then_some(at.min(last));
            }
            let t = app.session.history()[at.min(last)].t;
            ui.label(format!("{t:.2} s"));
            if app.shown.is_some() && ui.button("newest (End)").clicked() {
                app.shown = None;
            }
        });
    });
}

pub(super) fn side(app: &mut ViewerApp, ui: &mut egui::Ui) {
    egui::Panel::left("state")
        .default_size(270.0)
        .show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| side_contents(app, ui));
        });
}

fn side_contents(app: &mut ViewerApp, ui: &mut egui::Ui) {
    let history = app.session.history();
    let record = &history[app
        .shown
        .unwrap_or(history.len() - 1)
        .min(history.len() - 1)];
    ui.heading("controller");
    match record.state {
        Some(state) => {
            ui.label(format!("state: {state:?}"));
        }
        None => {
            ui.label("no controller (the task runs blindly)");
        }
    }
    ui.label(format!("speed scale: {:.3}", record.speed_scale));
    ui.add(egui::ProgressBar::new(record.speed_scale as f32).desired_height(8.0));
    if let Some(s) = &record.safety {
        ui.label(format!("target scale: {:.3}", s.target_scale));
        ui.label(format!("robot speed: {:.3} m/s", s.robot_speed));
        ui.label(format!(
            "measured separation: {}",
            metres(s.measured_separation)
        ));
    }
    ui.label(format!(
        "true separation: {}",
        metres(record.true_separation)
    ));
    if let Some(c) = &record.closest {
        ui.label(format!("closest pair: {} at {:.3} m", c.link, c.distance));
    }
    if record.on_detour {
        ui.colored_label(colour(legend::PATH), "on a planned detour");
    }
    ui.separator();
    ui.heading("separation (ISO/TS 15066)");
    match record.safety.as_ref().and_then(|s| s.separation.as_ref()) {
        Some(sep) => {
            egui::Grid::new("terms").striped(true).show(ui, |ui| {
                let rows = [
                    ("S_p", sep.s_p, "m"),
                    ("S_h", sep.s_h, "m"),
                    ("S_r", sep.s_r, "m"),
                    ("S_s", sep.s_s, "m"),
                    ("C", sep.c, "m"),
                    ("Z_d", sep.z_d, "m"),
                    ("Z_r", sep.z_r, "m"),
                    ("v_h", sep.obstacle_speed, "m/s"),
                    ("v_r", sep.robot_speed, "m/s"),
                    ("T_r", sep.reaction_time, "s"),
                    ("T_s", sep.stopping_time, "s"),
                ];
                for (name, v, unit) in rows {
                    ui.label(name);
                    ui.label(format!("{v:.3} {unit}"));
                    ui.end_row();
                }
            });
            if !sep.speed_known {
                ui.label("obstacle speed not tracked: the standard's 1.6 m/s");
            }
        }
        None => {
            ui.label("no obstacle: no S_p");
        }
    }
    if let Some((folder, check)) = app.session.replay() {
        ui.separator();
        ui.heading("replay");
        ui.label(format!("{}", folder.dir.display()));
        match check.divergence() {
            None => ui.label(format!(
                "events match the recording: {} of {} lines",
                check.matched(),
                check.recorded()
            )),
            Some(d) => ui.colored_label(
                egui::Color32::LIGHT_RED,
                format!("differs from events.jsonl at line {}", d.line),
            ),
        };
    }
    ui.separator();
    ui.heading("cloud (newest frames)");
    for class in PointClass::ALL {
        swatch(
            ui,
            class_colour(class),
            &format!("{}: {}", class_name(class), app.counts[class as usize]),
        );
    }
    ui.checkbox(&mut app.layers.truth_colours, "colour by ground truth");
    ui.add(egui::Slider::new(&mut app.point_size, 1.0..=6.0).text("point size (px)"));
    ui.separator();
    ui.heading("legend and layers");
    let l = &mut app.layers;
    layer(ui, &mut l.robot, legend::ROBOT, "robot");
    layer(ui, &mut l.statics, legend::STATIC_BODY, "static scene");
    layer(
        ui,
        &mut l.obstacles,
        legend::OBSTACLE_BODY,
        "obstacles (true bodies)",
    );
    layer(ui, &mut l.cloud, legend::OBSTACLE_POINTS, "cloud");
    layer(ui, &mut l.shell, legend::SHELL, "S_p shell");
    layer(ui, &mut l.closest, legend::CLOSEST, "closest pair");
    layer(ui, &mut l.path, legend::PATH, "planned path / ghost");
    layer(ui, &mut l.frusta, legend::FRUSTUM, "camera frusta");
    ui.separator();
    ui.label("mouse: left drag orbit, right or middle drag pan, wheel zoom");
    ui.label(
        "keys: Space pause, . or N step, + / - speed, F frame all, Left / Right scrub, End newest",
    );
}

fn layer(ui: &mut egui::Ui, on: &mut bool, c: Rgba, text: &str) {
    ui.horizontal(|ui| {
        ui.checkbox(on, "");
        swatch(ui, c, text);
    });
}
