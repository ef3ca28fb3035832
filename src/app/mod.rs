//! The interactive app (feature `gui`): eframe on its wgpu backend. One state struct ([`AppState`]) with
//! the panels as `*_ui` functions, the way egui's own apps are written; the simulation runs in its own
//! thread ([`crate::runner::live`]) and the app only reads its snapshots and sends it commands, so a slow
//! frame never holds the simulation back.
//!
//! The 3D viewport ([`render`], [`view`]) draws into an offscreen texture that egui shows as an image.

pub mod render;
pub mod view;

use crate::runner::live::{Command, LiveHandle, LiveOptions, NetworkThreshold, OperatingPoint, RateMeter, SceneSource, Snapshot, Stage};
use eframe::egui;
use egui_plot::{Line, Plot};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use view::{ColourBy, OrbitCamera, ViewSettings};

/// The scene the app opens when none is given.
pub const DEFAULT_SCENE: &str = "presets/bowl-filled.toml";

/// Time series for the plots (one point per new snapshot, thinned when long).
#[derive(Default, Debug, Clone)]
pub struct History {
    pub time: Vec<f64>,
    /// Container displacement [m] and tilt (rotation vector) [rad].
    pub displacement: Vec<[f64; 3]>,
    pub tilt: Vec<[f64; 3]>,
    /// [m/s]
    pub circulation: Vec<f64>,
    pub rollover: Vec<f64>,
    /// [J]
    pub kinetic_energy: Vec<f64>,
}

impl History {
    const MAX: usize = 4000;

    fn push(&mut self, s: &Snapshot) {
        if self.time.last().is_some_and(|&t| s.time <= t) {
            if s.time < self.time[self.time.len() - 1] {
                *self = History::default(); // a reset went back in time
            } else {
                return;
            }
        }
        let c = s.container.unwrap_or(crate::runner::live::ContainerView { displacement: Default::default(), tilt: Default::default(), shaft_angle: 0.0 });
        self.time.push(s.time);
        self.displacement.push(c.displacement.to_array());
        self.tilt.push(c.tilt.to_array());
        self.circulation.push(s.circulation);
        self.rollover.push(s.rollover);
        self.kinetic_energy.push(s.kinetic_energy);
        if self.time.len() > Self::MAX {
            // keep every other point of the older half
            fn keep<T>(v: &mut Vec<T>) {
                let half = v.len() / 2;
                let mut k = 0;
                v.retain(|_| {
                    k += 1;
                    k > half || k % 2 == 0
                });
            }
            keep(&mut self.time);
            keep(&mut self.displacement);
            keep(&mut self.tilt);
            keep(&mut self.circulation);
            keep(&mut self.rollover);
            keep(&mut self.kinetic_energy);
        }
    }

    fn series(&self, f: impl Fn(usize) -> f64) -> Vec<[f64; 2]> {
        (0..self.time.len()).map(|k| [self.time[k], f(k)]).collect()
    }
}

/// The slider values (what the user asks for; the snapshot says what the engine runs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Controls {
    pub op: OperatingPoint,
    pub media_count: usize,
    pub contact_threshold: NetworkThreshold,
}

/// Everything the app shows and controls, without the GPU parts (so the panels test without a GPU).
pub struct AppState {
    pub presets: Vec<PathBuf>,
    pub scene_path: PathBuf,
    pub sim: LiveHandle,
    pub latest: Arc<Snapshot>,
    pub controls: Option<Controls>,
    /// An operating point the queue has not taken yet.
    pending_op: Option<OperatingPoint>,
    pub view: ViewSettings,
    pub camera: OrbitCamera,
    camera_framed: bool,
    pub history: History,
    pub threads: usize,
    pub backend: crate::runner::Backend,
    /// The app's own device, for a GPU engine whose spheres the viewport draws in place.
    pub device: Option<crate::gpu::SharedDevice>,
    /// The record toggle (feature `rerun`): the .rrd the live run records to (a sink in the simulation
    /// thread).
    #[cfg(feature = "rerun")]
    pub recording: Option<PathBuf>,
    #[cfg(feature = "rerun")]
    pub recording_error: Option<String>,
}

impl AppState {
    pub fn new(scene_path: &Path, threads: usize) -> Self {
        Self::with_backend(scene_path, threads, crate::runner::Backend::Cpu)
    }

    pub fn with_backend(scene_path: &Path, threads: usize, backend: crate::runner::Backend) -> Self {
        Self::with_device(scene_path, threads, backend, None)
    }

    /// With `device` (the viewport's), a GPU engine runs on it and the viewport draws its spheres from
    /// the engine's buffer.
    pub fn with_device(scene_path: &Path, threads: usize, backend: crate::runner::Backend, device: Option<crate::gpu::SharedDevice>) -> Self {
        Self::in_folder(scene_path, threads, backend, device, Path::new("presets"))
    }

    /// The app with its preset menu on the presets in `presets_dir` and the built-in ones.
    pub fn in_folder(scene_path: &Path, threads: usize, backend: crate::runner::Backend, device: Option<crate::gpu::SharedDevice>, presets_dir: &Path) -> Self {
        let presets = list_presets(scene_path, presets_dir);
        let sim = spawn(scene_path, threads, backend, device.clone());
        let latest = sim.latest();
        AppState {
            presets,
            scene_path: scene_path.to_path_buf(),
            sim,
            latest,
            controls: None,
            pending_op: None,
            view: ViewSettings::default(),
            camera: OrbitCamera::default(),
            camera_framed: false,
            history: History::default(),
            threads,
            backend,
            device,
            #[cfg(feature = "rerun")]
            recording: None,
            #[cfg(feature = "rerun")]
            recording_error: None,
        }
    }

    /// Takes the latest snapshot (call once a frame).
    pub fn poll(&mut self) {
        let s = self.sim.latest();
        if s.seq != self.latest.seq {
            self.history.push(&s);
            if self.controls.is_none()
                && let Some(op) = s.operating_point
            {
                self.controls = Some(Controls { op, media_count: s.positions.len().max(1), contact_threshold: LiveOptions::default().contact_threshold });
            }
            if !self.camera_framed && !s.positions.is_empty() {
                let (lo, hi) = view::media_bounds(&s);
                self.camera.frame(lo, hi);
                self.camera_framed = true;
            }
            self.latest = s;
        }
    }

    /// Starts or stops recording to out/vibrobowl-<unix seconds>.rrd: the recording is a sink of the live
    /// run (frames 30 per simulated second, the machine at every timeseries sample), closed on stop.
    #[cfg(feature = "rerun")]
    fn record_ui(&mut self, ui: &mut egui::Ui) {
        use crate::rerun_sink::{RerunOptions, RerunSink, RerunTarget};
        use crate::runner::live::AttachedSink;
        let mut on = self.recording.is_some();
        if ui.checkbox(&mut on, "record to Rerun (.rrd)").changed() {
            if on {
                let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
                let path = PathBuf::from("out").join(format!("vibrobowl-{secs}.rrd"));
                let _ = std::fs::create_dir_all("out");
                match RerunSink::new(RerunTarget::Save(path.clone()), &self.latest.scene_name, RerunOptions::default()) {
                    Ok(sink) => {
                        if self.sim.send(Command::Attach(AttachedSink(Box::new(sink)))) {
                            self.recording = Some(path);
                            self.recording_error = None;
                        } else {
                            self.recording_error = Some("the simulation did not take the recording (busy or ended): try again".into());
                        }
                    }
                    Err(e) => self.recording_error = Some(e.to_string()),
                }
            } else if let Some(path) = self.recording.take() {
                self.sim.send(Command::DetachAll);
                self.recording_error = Some(format!("saved {p}: rerun {p}", p = path.display()));
            }
        }
        if let Some(path) = &self.recording {
            ui.label(format!("recording {}", path.display()));
        }
        if let Some(e) = &self.recording_error {
            ui.label(e);
        }
    }

    fn open(&mut self, path: PathBuf) {
        // the old thread ends as its handle drops, and finishes its recording with it
        self.sim = spawn(&path, self.threads, self.backend, self.device.clone());
        #[cfg(feature = "rerun")]
        if let Some(p) = self.recording.take() {
            self.recording_error = Some(format!("saved {p}: rerun {p}", p = p.display()));
        }
        self.scene_path = path;
        self.latest = self.sim.latest();
        self.controls = None;
        self.pending_op = None;
        self.camera_framed = false;
        self.history = History::default();
    }

    /// Scene picker, run controls and the sliders.
    pub fn controls_ui(&mut self, ui: &mut egui::Ui) {
        ui.heading("Scene");
        let mut pick = None;
        egui::ComboBox::from_label("preset").selected_text(self.scene_path.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default()).show_ui(
            ui,
            |ui| {
                for p in &self.presets {
                    let name = p.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default();
                    if ui.selectable_label(*p == self.scene_path, name).clicked() {
                        pick = Some(p.clone());
                    }
                }
            },
        );
        if let Some(p) = pick.filter(|p| *p != self.scene_path) {
            self.open(p);
        }
        ui.label(&self.latest.scene_name);
        ui.horizontal(|ui| {
            let running = self.latest.running;
            if ui.button(if running { "Pause" } else { "Play" }).clicked() {
                self.sim.send(if running { Command::Pause } else { Command::Play });
            }
            if ui.button("Step").on_hover_text("advance 10 steps").clicked() {
                self.sim.send(Command::Step(10));
            }
            if ui.button("Reset").clicked() {
                self.sim.send(Command::Reset);
            }
        });
        let Some(mut c) = self.controls else {
            ui.label("waiting for the simulation...");
            return;
        };
        ui.horizontal(|ui| {
            ui.add(egui::DragValue::new(&mut c.media_count).range(1..=1_000_000).prefix("media "));
            if ui.button("Refill").clicked() {
                self.sim.send(Command::Refill { count: c.media_count });
            }
        });
        ui.separator();
        ui.heading("Operating point");
        let before = c.op;
        if let Some(phase) = c.op.phase_deg.as_mut() {
            ui.add(egui::Slider::new(phase, 0.0..=180.0).text("phase angle").suffix(" deg"));
        }
        if let Some(omega) = c.op.omega.as_mut() {
            ui.add(egui::Slider::new(omega, 10.0..=400.0).text("shaft speed").suffix(" rad/s"));
            ui.label(format!("      = {:.0} rpm", *omega * 60.0 / std::f64::consts::TAU));
        }
        // engineering notation: 1.00e8 Pa, not 100000000 Pa
        let modulus = egui::Slider::new(&mut c.op.young_modulus, 1e5..=2e11).logarithmic(true).text("Young's modulus").suffix(" Pa");
        ui.add(modulus.custom_formatter(|v, _| format!("{v:.2e}")));
        ui.add(egui::Slider::new(&mut c.op.friction_media, 0.0..=1.0).text("friction media-media"));
        ui.add(egui::Slider::new(&mut c.op.friction_wall, 0.0..=1.0).text("friction media-wall"));
        ui.add(egui::Slider::new(&mut c.op.restitution, 0.01..=1.0).text("restitution"));
        if c.op != before {
            self.pending_op = Some(c.op);
        }
        // sent until the bounded queue takes it, so the last value of a drag is never lost
        if let Some(op) = self.pending_op
            && self.sim.send(Command::SetOperatingPoint(op))
        {
            self.pending_op = None;
        }
        let threshold_before = c.contact_threshold;
        network_threshold_ui(ui, &mut c.contact_threshold, self.latest.contact_threshold);
        if c.contact_threshold != threshold_before {
            self.sim.send(Command::SetContactThreshold(c.contact_threshold));
        }
        self.controls = Some(c);
        ui.separator();
        ui.heading("View");
        ui.horizontal(|ui| {
            ui.label("colour by");
            ui.selectable_value(&mut self.view.colour_by, ColourBy::Speed, "speed");
            ui.selectable_value(&mut self.view.colour_by, ColourBy::ContactForce, "force");
            ui.selectable_value(&mut self.view.colour_by, ColourBy::Height, "height");
        });
        if !self.latest.surfaces.is_empty() {
            self.surfaces_ui(ui);
        }
        ui.checkbox(&mut self.view.show_contacts, "contact-force network");
        ui.checkbox(&mut self.view.show_grid, "ground grid and axes");
        ui.add(egui::Slider::new(&mut self.view.magnification, 1.0..=100.0).logarithmic(true).text("container motion x"));
        #[cfg(feature = "rerun")]
        {
            ui.separator();
            self.record_ui(ui);
        }
    }

    /// The surface map: which field colours the accounted surfaces, its colour bar with units, and a
    /// reset of the accounts (so that after a change of operating point the map shows the new one).
    fn surfaces_ui(&mut self, ui: &mut egui::Ui) {
        use crate::surface::Intensity;
        ui.horizontal(|ui| {
            ui.label("surfaces by");
            ui.selectable_value(&mut self.view.surface_map, None, "off");
            for i in Intensity::ALL {
                let short = match i {
                    Intensity::ImpactEnergy => "impact energy",
                    Intensity::SlidingWork => "sliding work",
                    Intensity::Pressure => "pressure",
                };
                ui.selectable_value(&mut self.view.surface_map, Some(i), short);
            }
        });
        if let Some(i) = self.view.surface_map {
            let top = view::surface_map_top(&self.latest, i);
            ui.horizontal(|ui| {
                ui.label("0");
                let (rect, _) = ui.allocate_exact_size(egui::vec2(160.0, 12.0), egui::Sense::hover());
                paint_gradient(ui.painter(), rect, crate::io::viridis);
                ui.label(format!("{top:.2e} {}", i.unit()));
            });
            ui.label(format!("{} per triangle, over {:.2} s of accounts", i.label(), self.latest.surfaces.first().map_or(0.0, |v| v.seconds)));
        }
        if ui.button("reset accumulators").on_hover_text("set every surface's totals to zero: the maps then show the operating point from now on").clicked() {
            self.sim.send(Command::ResetSurfaces);
        }
    }

    /// Simulated time, rates, dt and what the engine reports back.
    pub fn readouts_ui(&self, ui: &mut egui::Ui) {
        let s = &self.latest;
        ui.heading("Simulation");
        let driven = s.operating_point.is_some_and(|o| o.omega.is_some());
        let stage = match s.stage {
            Stage::Steady | Stage::RampingUp if !driven => "running (filled)",
            stage => stage.describe(),
        };
        egui::Grid::new("readouts").num_columns(2).show(ui, |ui| {
            let frame = ui.ctx().input(|i| i.stable_dt);
            let mut row = |k: &str, v: String| {
                ui.label(k);
                ui.label(v);
                ui.end_row();
            };
            row("stage", format!("{stage}{}", if s.running { "" } else { " (paused)" }));
            row("simulated time", format!("{:.4} s", s.time));
            // rates are of the stepping: while paused there is none to show
            let rate = |v: String| if s.running { v } else { "paused".to_string() };
            row("real-time factor", rate(format!("{:.3}", s.real_time_factor)));
            row("dt", format!("{:.3e} s (limit {:.3e} s)", s.dt, s.dt_limit));
            row("steps/s", rate(format!("{:.0}", s.steps_per_second)));
            row("particle-steps/s", rate(format!("{:.3e}", s.particle_steps_per_second)));
            row("frame rate", format!("{:.0} frames/s", 1.0 / frame.max(1e-3)));
            row("media", format!("{}", s.positions.len()));
            row("engine", s.engine.clone());
            row("contacts", format!("{} ({} drawn)", s.contact_count, s.contacts.len()));
            if let Some(op) = s.operating_point {
                if let Some(p) = op.phase_deg {
                    row("phase angle (engine)", format!("{p:.1} deg"));
                }
                if let Some(w) = op.omega {
                    row("shaft speed (engine)", format!("{w:.1} rad/s"));
                }
            }
            if let Some(c) = s.container {
                row("displacement", format!("{:.2} {:.2} {:.2} mm", c.displacement.x * 1e3, c.displacement.y * 1e3, c.displacement.z * 1e3));
            }
            row("circulation", format!("{:.1} mm/s", s.circulation * 1e3));
            for v in &s.surfaces {
                row(&format!("{}: impact, sliding power", v.name), format!("{:.3e} W, {:.3e} W", v.impact_power, v.sliding_power));
            }
        });
        if let Some(n) = &s.notice {
            ui.label(n);
        }
        if let Some(e) = &s.error {
            ui.colored_label(egui::Color32::from_rgb(255, 110, 90), format!("stopped: {e}"));
            ui.label("Reset (or refill, or change the operating point and reset) to go on.");
        }
    }

    /// Container displacement, container tilt, flow speeds and kinetic energy against simulated time: a
    /// plot each, one unit on each y axis, the series named in a row above the plot (never over the data).
    pub fn plots_ui(&self, ui: &mut egui::Ui) {
        let h = &self.history;
        let xyz = [egui::Color32::from_rgb(230, 100, 90), egui::Color32::from_rgb(110, 200, 110), egui::Color32::from_rgb(100, 150, 240)];
        let displacement: Vec<Series> =
            ["x", "y", "z"].iter().enumerate().map(|(k, n)| Series { name: n, colour: xyz[k], points: h.series(|i| h.displacement[i][k] * 1e3) }).collect();
        let tilt: Vec<Series> =
            ["about x", "about y"].iter().enumerate().map(|(k, n)| Series { name: n, colour: xyz[k], points: h.series(|i| h.tilt[i][k] * 1e3) }).collect();
        let flow = vec![
            Series { name: "circulation", colour: xyz[0], points: h.series(|i| h.circulation[i] * 1e3) },
            Series { name: "roll-over", colour: xyz[2], points: h.series(|i| h.rollover[i] * 1e3) },
        ];
        let energy = vec![Series { name: "media", colour: xyz[1], points: h.series(|i| h.kinetic_energy[i]) }];
        let plots =
            [("container displacement", "mm", displacement), ("container tilt", "mrad", tilt), ("flow speed", "mm/s", flow), ("kinetic energy", "J", energy)];
        ui.columns(plots.len(), |cols| {
            for (col, (title, unit, series)) in cols.iter_mut().zip(plots) {
                plot_with_legend(col, title, unit, series);
            }
        });
    }

    /// Orbit (primary drag), pan (secondary or middle drag), zoom (scroll) on the viewport's response.
    pub fn camera_input(&mut self, ui: &egui::Ui, response: &egui::Response) {
        let d = response.drag_delta();
        if response.dragged_by(egui::PointerButton::Primary) {
            self.camera.orbit(d.x, d.y);
        } else if response.dragged_by(egui::PointerButton::Secondary) || response.dragged_by(egui::PointerButton::Middle) {
            self.camera.pan(d.x, d.y, response.rect.height());
        }
        if response.hovered() {
            let scroll = ui.input(|i| i.smooth_scroll_delta.y);
            if scroll != 0.0 {
                self.camera.zoom(scroll);
            }
        }
        if response.double_clicked() {
            self.camera_framed = false;
        }
    }
}

/// Which contacts the force network draws: the strong network (at or above the frame's mean force, the
/// default) or from a force the user sets; `resolved` is the frame's threshold in newtons.
fn network_threshold_ui(ui: &mut egui::Ui, t: &mut NetworkThreshold, resolved: f64) {
    let mut strong = *t == NetworkThreshold::StrongNetwork;
    let label = format!("force network: contacts above the mean force ({resolved:.2e} N)");
    if ui.checkbox(&mut strong, label).on_hover_text("the strong network, which carries most of the load (Radjai et al. 1998)").changed() {
        *t = if strong { NetworkThreshold::StrongNetwork } else { NetworkThreshold::Newtons(resolved.max(1e-3)) };
    }
    if let NetworkThreshold::Newtons(f) = t {
        let slider = egui::Slider::new(f, 1e-4..=100.0).logarithmic(true).text("force network from").suffix(" N");
        ui.add(slider.custom_formatter(|v, _| format!("{v:.2e}")));
    }
}

/// One line of a plot: its name in the legend, its colour and its points (t [s], value).
struct Series {
    name: &'static str,
    colour: egui::Color32,
    points: Vec<[f64; 2]>,
}

/// A plot with its title and unit above it and its series named in a row beside the title, outside the
/// plotted area, so that no legend covers data.
fn plot_with_legend(ui: &mut egui::Ui, title: &str, unit: &str, series: Vec<Series>) {
    ui.horizontal_wrapped(|ui| {
        ui.strong(format!("{title} [{unit}]"));
        for s in &series {
            ui.colored_label(s.colour, format!("\u{2014} {}", s.name));
        }
    });
    let height = (ui.available_height() - 4.0).max(60.0);
    Plot::new(title).height(height).x_axis_label("t [s]").y_axis_label(unit).show(ui, |p| {
        for s in series {
            p.line(Line::new(s.name, s.points).color(s.colour));
        }
    });
}

/// The presets built into the program, so that the app and its preset menu work from any folder (those
/// that need files beside them, a part's STL, are read from `presets/` only).
pub const BUILT_IN_PRESETS: &[(&str, &str)] = &[
    ("bowl-filled.toml", include_str!("../../presets/bowl-filled.toml")),
    ("bowl-small.toml", include_str!("../../presets/bowl-small.toml")),
    ("bowl-small-prescribed.toml", include_str!("../../presets/bowl-small-prescribed.toml")),
    ("bowl-fill.toml", include_str!("../../presets/bowl-fill.toml")),
    ("paper-table1.toml", include_str!("../../presets/paper-table1.toml")),
    ("box-settle.toml", include_str!("../../presets/box-settle.toml")),
    ("single-impact.toml", include_str!("../../presets/single-impact.toml")),
];

/// The scene at `path`: the file; where there is none, the built-in preset of that file name; else a
/// scene that is the error (the app still opens and says it).
pub fn scene_source(path: &Path) -> SceneSource {
    let origin = path.display().to_string();
    match SceneSource::from_file(path) {
        Ok(s) => s,
        Err(_) if !path.exists() => {
            let name = path.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default();
            match BUILT_IN_PRESETS.iter().find(|(n, _)| *n == name) {
                Some((n, text)) => SceneSource::from_text(*text, format!("{n} (built in)")),
                None => SceneSource::failed(origin, "not found"),
            }
        }
        Err(e) => SceneSource::failed(origin, e.to_string()),
    }
}

fn spawn(path: &Path, threads: usize, backend: crate::runner::Backend, device: Option<crate::gpu::SharedDevice>) -> LiveHandle {
    LiveHandle::spawn(scene_source(path), LiveOptions { threads, backend, device, ..Default::default() })
}

/// The presets next to the scene and in `presets_dir`, and the built-in ones where no file of their name
/// is there (as `presets_dir/NAME`, which [`scene_source`] reads from the program), for the picker.
pub fn list_presets(scene: &Path, presets_dir: &Path) -> Vec<PathBuf> {
    let mut out = vec![scene.to_path_buf()];
    for dir in [scene.parent().map(Path::to_path_buf).unwrap_or_default(), presets_dir.to_path_buf()] {
        if let Ok(entries) = std::fs::read_dir(&dir) {
            for e in entries.flatten() {
                let p = e.path();
                if p.extension().is_some_and(|x| x == "toml") && !out.iter().any(|q| same_file(q, &p)) {
                    out.push(p);
                }
            }
        }
    }
    for (name, _) in BUILT_IN_PRESETS {
        if !out.iter().any(|p| p.file_name().is_some_and(|f| f == *name)) {
            out.push(presets_dir.join(name));
        }
    }
    out.sort();
    out
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => a == b,
    }
}

/// The viewport's colour bars, stacked in its lower left corner: each a gradient with its name, unit
/// and the values at its ends.
fn colour_bars_overlay(painter: &egui::Painter, rect: egui::Rect, bars: &[view::ColourBar]) {
    let (width, height, gap) = (180.0, 10.0, 34.0);
    let font = egui::FontId::proportional(12.0);
    let text = egui::Color32::from_gray(220);
    for (k, bar) in bars.iter().enumerate() {
        let top = rect.bottom() - 12.0 - gap * (bars.len() - k) as f32 + 16.0;
        let left = rect.left() + 12.0;
        painter.text(egui::pos2(left, top - 2.0), egui::Align2::LEFT_BOTTOM, format!("{} [{}]", bar.label, bar.unit), font.clone(), text);
        paint_gradient(painter, egui::Rect::from_min_size(egui::pos2(left, top), egui::vec2(width, height)), bar.map);
        let ends = egui::pos2(left + width + 6.0, top + height * 0.5);
        painter.text(ends, egui::Align2::LEFT_CENTER, format!("{} .. {}", engineering(bar.lo), engineering(bar.hi)), font.clone(), text);
    }
}

/// A colour map (t in [0, 1] -> sRGB) painted left to right across `rect`, in 32 cells.
fn paint_gradient(painter: &egui::Painter, rect: egui::Rect, map: fn(f32) -> [f32; 3]) {
    let steps = 32;
    for k in 0..steps {
        let [r, g, b] = map((k as f32 + 0.5) / steps as f32);
        let x0 = rect.left() + rect.width() * k as f32 / steps as f32;
        let cell = egui::Rect::from_min_max(egui::pos2(x0, rect.top()), egui::pos2(x0 + rect.width() / steps as f32 + 0.5, rect.bottom()));
        painter.rect_filled(cell, 0.0, egui::Color32::from_rgb((r * 255.0) as u8, (g * 255.0) as u8, (b * 255.0) as u8));
    }
}

/// A number for a readout: plain between 0.01 and 1e4, else in engineering notation (1.00e8).
fn engineering(v: f32) -> String {
    let a = v.abs();
    if a == 0.0 || (1e-2..1e4).contains(&a) { format!("{v:.3}") } else { format!("{v:.2e}") }
}

/// The eframe app: the state and the viewport's GPU side.
pub struct VibrobowlApp {
    pub state: AppState,
    /// The window's wgpu device, queue and egui renderer (`None`: no 3D view).
    render_state: Option<eframe::egui_wgpu::RenderState>,
    renderer: Option<render::SceneRenderer>,
    texture: Option<egui::TextureId>,
    geometry: view::FrameGeometry,
    /// `--measure`: seconds to time with the window open, the meter, and the rate without a window.
    measure: Option<(f64, RateMeter, f64)>,
    /// Time between redraws: a software rasteriser (no GPU) takes CPU from the simulation, so it draws
    /// less often.
    repaint: std::time::Duration,
}

impl VibrobowlApp {
    pub fn new(cc: &eframe::CreationContext<'_>, scene: &Path, threads: usize, backend: crate::runner::Backend) -> Self {
        Self::with_render_state(cc.wgpu_render_state.clone(), scene, threads, backend)
    }

    /// The app drawing its viewport with `render_state` (the window's; a test harness's offscreen one).
    pub fn with_render_state(render_state: Option<eframe::egui_wgpu::RenderState>, scene: &Path, threads: usize, backend: crate::runner::Backend) -> Self {
        let renderer = render_state.as_ref().map(|rs| render::SceneRenderer::new(&rs.device));
        let software = render_state.as_ref().is_some_and(|rs| rs.adapter.get_info().device_type == eframe::wgpu::DeviceType::Cpu);
        let repaint = std::time::Duration::from_millis(if software { 100 } else { 30 });
        // a GPU engine on the viewport's own device, so that its spheres are drawn where they are
        let device = render_state.as_ref().filter(|_| backend != crate::runner::Backend::Cpu).map(|rs| crate::gpu::SharedDevice {
            device: rs.device.clone(),
            queue: rs.queue.clone(),
            adapter: rs.adapter.get_info(),
        });
        VibrobowlApp {
            state: AppState::with_device(scene, threads, backend, device),
            render_state,
            renderer,
            texture: None,
            geometry: Default::default(),
            measure: None,
            repaint,
        }
    }

    /// The whole window: the controls and readouts on the left, the plots below, the viewport.
    pub fn show(&mut self, ui: &mut egui::Ui) {
        self.state.poll();
        egui::Panel::left("controls").default_size(300.0).show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| {
                self.state.controls_ui(ui);
                ui.separator();
                self.state.readouts_ui(ui);
            });
        });
        egui::Panel::bottom("plots").default_size(220.0).min_size(160.0).resizable(true).show(ui, |ui| self.state.plots_ui(ui));
        egui::CentralPanel::no_frame().show(ui, |ui| self.viewport_ui(ui));
    }

    fn viewport_ui(&mut self, ui: &mut egui::Ui) {
        let size = ui.available_size();
        let (rect, response) = ui.allocate_exact_size(size, egui::Sense::click_and_drag());
        self.state.camera_input(ui, &response);
        let (Some(renderer), Some(rs)) = (self.renderer.as_mut(), self.render_state.as_ref()) else {
            ui.painter().text(
                rect.center(),
                egui::Align2::CENTER_CENTER,
                "no wgpu device: the 3D view is off",
                egui::FontId::proportional(16.0),
                egui::Color32::LIGHT_GRAY,
            );
            return;
        };
        let ppp = ui.pixels_per_point();
        let px = [(rect.width() * ppp).round() as u32, (rect.height() * ppp).round() as u32];
        // a GPU engine on this device: its spheres are drawn from its own buffer, as they are now
        let on_device = self
            .state
            .latest
            .device_particles
            .as_ref()
            .and_then(|d| d.0.downcast_ref::<crate::gpu::DeviceParticles>())
            .zip(view::device_colouring(&self.state.latest, &self.state.view));
        let camera = view::build_frame(&self.state.latest, &self.state.view, &self.state.camera, px, on_device.is_some(), &mut self.geometry);
        let device_spheres = on_device.map(|(d, colouring)| render::DeviceSpheres { buffer: &d.buffer, count: d.count, colouring });
        let g = &self.geometry;
        let f = render::Frame { camera, spheres: &g.spheres, device_spheres, lines: &g.lines, overlay: &g.overlay, background: view::BACKGROUND };
        let remade = renderer.render(&rs.device, &rs.queue, px, &f);
        let view = renderer.view().expect("rendered");
        let mut egui_renderer = rs.renderer.write();
        match self.texture {
            Some(id) if remade => egui_renderer.update_egui_texture_from_wgpu_texture(&rs.device, view, eframe::wgpu::FilterMode::Linear, id),
            Some(_) => {}
            None => self.texture = Some(egui_renderer.register_native_texture(&rs.device, view, eframe::wgpu::FilterMode::Linear)),
        }
        drop(egui_renderer);
        if let Some(id) = self.texture {
            ui.painter().image(id, rect, egui::Rect::from_min_max(egui::pos2(0.0, 0.0), egui::pos2(1.0, 1.0)), egui::Color32::WHITE);
        }
        colour_bars_overlay(ui.painter(), rect, &view::colour_bars(&self.state.latest, &self.state.view));
    }
}

impl eframe::App for VibrobowlApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.show(ui);
        if let Some((secs, meter, baseline)) = self.measure.as_mut()
            && meter.feed(&self.state.latest, *secs)
        {
            let with = meter.mean();
            println!(
                "viewer cost, {} ({} media, {} thread(s)): without a window {:.4e} particle-steps/s, with the window {:.4e} ({} windows of 1 s); with/without = {:.3}",
                self.state.latest.scene_name,
                self.state.latest.positions.len(),
                self.state.threads,
                baseline,
                with,
                meter.windows.len(),
                with / *baseline
            );
            ui.ctx().send_viewport_cmd(egui::ViewportCommand::Close);
            self.measure = None;
        }
        // the simulation publishes about 30 times a second; draw as they come (less often in software)
        ui.ctx().request_repaint_after(self.repaint);
    }
}

/// Opens the window. Without a display, says so and points to the headless run. With `measure`, first
/// eframe's wgpu setup, asking the adapter for its own limits: the GPU engine built on the app's device
/// binds more storage buffers than WebGPU's defaults allow.
fn wgpu_options() -> eframe::egui_wgpu::WgpuConfiguration {
    use eframe::egui_wgpu;
    let mut create = egui_wgpu::WgpuSetupCreateNew::without_display_handle();
    create.device_descriptor = std::sync::Arc::new(|adapter| eframe::wgpu::DeviceDescriptor {
        label: Some("vibrobowl app"),
        required_limits: crate::gpu::device_limits(adapter),
        ..Default::default()
    });
    egui_wgpu::WgpuConfiguration { wgpu_setup: egui_wgpu::WgpuSetup::CreateNew(create), ..Default::default() }
}

/// Why the app did not run.
#[derive(Debug, thiserror::Error)]
pub enum AppError {
    #[error(
        "no display (neither DISPLAY nor WAYLAND_DISPLAY is set), so the app cannot open a window.\n  \
         Run the scene headless instead:\n    cargo run --release -- run {} --headless --out out/app-scene\n  \
         or start a virtual display: xvfb-run -a cargo run --release", scene.display()
    )]
    NoDisplay { scene: PathBuf },
    #[error("the window did not open: {0}\n  run headless instead: cargo run --release -- run {DEFAULT_SCENE} --headless")]
    Window(eframe::Error),
}

/// Opens the app on `scene` (default: the built-in default scene). With `measure` (seconds), first
/// times the live simulation for that many seconds without a window, then with it, prints both and
/// closes (the viewer's cost, measured in one run).
pub fn run(scene: Option<PathBuf>, threads: usize, backend: crate::runner::Backend, measure: Option<f64>) -> Result<(), AppError> {
    let scene = scene.unwrap_or_else(|| PathBuf::from(DEFAULT_SCENE));
    if std::env::var_os("DISPLAY").is_none() && std::env::var_os("WAYLAND_DISPLAY").is_none() {
        return Err(AppError::NoDisplay { scene });
    }
    let baseline = measure.map(|secs| {
        let sim = spawn(&scene, threads, backend, None);
        let mut meter = RateMeter::default();
        while !meter.feed(&sim.latest(), secs) {
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
        meter.mean()
    });
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default().with_title("vibrobowl").with_inner_size([1400.0, 900.0]),
        renderer: eframe::Renderer::Wgpu,
        wgpu_options: wgpu_options(),
        ..Default::default()
    };
    eframe::run_native(
        "vibrobowl",
        options,
        Box::new(move |cc| {
            let mut app = VibrobowlApp::new(cc, &scene, threads, backend);
            app.measure = measure.zip(baseline).map(|(secs, b)| (secs, RateMeter::default(), b));
            Ok(Box::new(app))
        }),
    )
    .map_err(AppError::Window)
}
