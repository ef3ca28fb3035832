//! The app without a GPU: the control panel through egui_kittest (the slider reaches the simulation
//! thread and the engine reports the value back), and the viewport rendered offscreen through wgpu on
//! whatever adapter there is (Mesa's lavapipe on CI), checked for spheres where the camera looks.
#![cfg(feature = "gui")]
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use eframe::wgpu;
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use std::path::Path;
use std::time::{Duration, Instant};
use vibrobowl::app::AppState;
use vibrobowl::app::render::{Frame, SceneRenderer, headless_device};
use vibrobowl::app::view::{FrameGeometry, OrbitCamera, ViewSettings, build_frame};
use vibrobowl::runner::live::{Command, LiveHandle, LiveOptions, SceneSource, Stage};

#[test]
fn moving_the_phase_slider_reaches_the_simulation_which_reports_the_new_value() {
    let state = AppState::new(Path::new("presets/bowl-small.toml"), 1);
    let mut harness = Harness::builder().with_size([380.0, 1000.0]).build_ui_state(
        |ui, s: &mut AppState| {
            s.poll();
            s.controls_ui(ui);
            s.readouts_ui(ui);
        },
        state,
    );
    let start = Instant::now();
    while harness.state().controls.is_none() {
        assert!(start.elapsed() < Duration::from_secs(60), "the simulation never reported its operating point");
        std::thread::sleep(Duration::from_millis(20));
        harness.run_steps(1);
    }
    // Table 1's phase angle, as the preset has it
    let before = harness.state().latest.operating_point.unwrap().phase_deg.unwrap();
    assert!((before - 67.0).abs() < 1e-9, "{before}");
    harness.get_by_role_and_label(eframe::egui::accesskit::Role::Slider, "phase angle").set_value_accesskit(120.0);
    harness.run_steps(2);
    // the engine reads the phase back from the drive's weights (bottom lead over top)
    let s = harness
        .state()
        .sim
        .wait_for(Duration::from_secs(30), |s| s.operating_point.and_then(|o| o.phase_deg).is_some_and(|p| (p - 120.0).abs() < 1e-6))
        .expect("the simulation did not report the new phase angle");
    assert!(s.error.is_none(), "{:?}", s.error);
    // and the panel shows what the engine reports
    let start = Instant::now();
    loop {
        harness.run_steps(1);
        if harness.query_by_label("120.0 deg").is_some() {
            break;
        }
        assert!(start.elapsed() < Duration::from_secs(30), "the readout never showed the engine's phase angle");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_stiffer_medium_makes_the_simulation_re_derive_its_time_step() {
    let sim = LiveHandle::spawn(SceneSource::from_file(Path::new("presets/bowl-small.toml")).unwrap(), LiveOptions::default());
    let s0 = sim.wait_for(Duration::from_secs(60), |s| s.operating_point.is_some() && s.step > 0).expect("no first snapshot");
    let mut op = s0.operating_point.unwrap();
    op.young_modulus *= 100.0;
    assert!(sim.send(Command::SetOperatingPoint(op)));
    let s1 = sim
        .wait_for(Duration::from_secs(30), |s| s.operating_point.is_some_and(|o| o.young_modulus == op.young_modulus) && s.dt < s0.dt)
        .expect("dt was not re-derived");
    // Hertz contact time scales as E^(-2/5) and the Rayleigh time as E^(-1/2); auto dt is the smaller of
    // fractions of both, so it must fall by a factor between 100^(2/5) = 6.3 and 100^(1/2) = 10
    // (or hit the machine's own bound, which does not depend on E)
    let ratio = s0.dt / s1.dt;
    assert!(ratio > 6.3 * 0.99 && ratio < 10.0 * 1.01, "dt ratio {ratio}");
    assert!(s1.dt <= s1.dt_limit);
    assert!(s1.notice.as_deref().unwrap_or("").contains("re-derived"), "{:?}", s1.notice);
    // the simulation goes on at the new dt
    let s2 = sim.wait_for(Duration::from_secs(30), |s| s.step > s1.step + 20).expect("the simulation stopped");
    assert!(s2.error.is_none(), "{:?}", s2.error);
}

#[test]
fn a_blow_up_shows_its_cause_and_a_reset_goes_on() {
    // dt 30x the limit (allowed on purpose): the guards stop the run with a named cause
    let text = std::fs::read_to_string("presets/box-settle.toml").unwrap().replace("dt = \"auto\"", "dt = 1e-3\nallow_unstable = true");
    assert!(text.contains("dt = 1e-3"), "box-settle.toml has no auto dt to replace");
    let source = SceneSource { base_dir: ".".into(), ..SceneSource::from_text(text, "unstable box") };
    let sim = LiveHandle::spawn(source, LiveOptions::default());
    let s = sim.wait_for(Duration::from_secs(60), |s| s.error.is_some()).expect("the blow-up was not reported");
    let e = s.error.clone().unwrap();
    assert!(e.contains("blew up") && e.contains("fix:"), "{e}");
    assert!(!s.running);
    assert!(s.positions.iter().flatten().all(|x| x.is_finite()) || s.positions.is_empty());
    assert!(sim.send(Command::Reset));
    let r = sim.wait_for(Duration::from_secs(30), |r| r.seq > s.seq && r.error.is_none()).expect("reset did not clear the error");
    assert_eq!(r.step, 0);
    assert_eq!(r.stage, Stage::Filling);
}

/// A headless device (lavapipe on CI); `None` (the test skips) only where CI does not require one
/// (VIBROBOWL_REQUIRE_GPU_TESTS unset).
fn device_or_skip() -> Option<(wgpu::Device, wgpu::Queue, wgpu::AdapterInfo)> {
    match headless_device() {
        Ok(d) => Some(d),
        Err(e) if std::env::var_os("VIBROBOWL_REQUIRE_GPU_TESTS").is_none() => {
            eprintln!("skipped: {e}");
            None
        }
        Err(e) => panic!("{e}"),
    }
}

/// Renders the small bowl, settled, from the default camera and checks the image.
#[test]
fn the_viewport_renders_spheres_where_the_camera_sees_them() {
    let Some((device, queue, info)) = device_or_skip() else {
        return;
    };
    eprintln!("adapter: {} ({:?})", info.name, info.backend);
    let sim = LiveHandle::spawn(SceneSource::from_file(Path::new("presets/bowl-small.toml")).unwrap(), LiveOptions { autoplay: false, ..Default::default() });
    let s = sim.wait_for(Duration::from_secs(60), |s| !s.positions.is_empty()).expect("no snapshot");
    let mut camera = OrbitCamera::default();
    let (lo, hi) = vibrobowl::app::view::media_bounds(&s);
    camera.frame(lo, hi);
    let size = [320u32, 240u32];
    let mut g = FrameGeometry::default();
    let settings = ViewSettings { show_grid: false, show_contacts: false, ..Default::default() };
    let cam = build_frame(&s, &settings, &camera, size, false, &mut g);
    let spheres = g.spheres;
    let mut renderer = SceneRenderer::new(&device);
    let background = [0.0, 0.0, 0.0, 1.0];
    renderer.render(&device, &queue, size, &Frame { camera: cam, spheres: &spheres, device_spheres: None, lines: &[], overlay: &[], background });
    let (w, h, px) = renderer.read_pixels(&device, &queue).unwrap();
    assert_eq!((w, h), (320, 240));
    // project every centre with the same matrices: the pixel there must be lit (not background), and a
    // pixel far from every sphere's disc must be background
    let view = glam::Mat4::from_cols_array_2d(&cam.view);
    let proj = glam::Mat4::from_cols_array_2d(&cam.proj);
    let to_pixel = |p: glam::Vec3| {
        let c = proj * view * p.extend(1.0);
        let ndc = c.truncate() / c.w;
        (((ndc.x + 1.0) * 0.5 * w as f32) as i32, ((1.0 - ndc.y) * 0.5 * h as f32) as i32)
    };
    let lit = |x: i32, y: i32| {
        let k = ((y as u32 * w + x as u32) * 4) as usize;
        px[k] as u32 + px[k + 1] as u32 + px[k + 2] as u32 > 30
    };
    let mut hits = 0;
    let mut inside = 0;
    for p in &s.positions {
        let (x, y) = to_pixel(glam::Vec3::from_array(*p));
        if x >= 0 && y >= 0 && x < w as i32 && y < h as i32 {
            inside += 1;
            if lit(x, y) {
                hits += 1;
            }
        }
    }
    assert!(inside > s.positions.len() / 2, "the camera sees {inside} of {} centres", s.positions.len());
    // a centre may be hidden behind a nearer sphere, whose pixel is lit as well: every visible centre hits
    assert_eq!(hits, inside, "{hits} of {inside} projected centres are lit");
    // corners are far from the framed media: background
    for (x, y) in [(0, 0), (w as i32 - 1, 0)] {
        assert!(!lit(x, y), "corner ({x}, {y}) is not background");
    }
    // and the sphere count on screen is plausible: lit area over the area of the projected discs
    let lit_pixels = (0..h as i32).flat_map(|y| (0..w as i32).map(move |x| (x, y))).filter(|&(x, y)| lit(x, y)).count();
    assert!(lit_pixels > 500, "only {lit_pixels} lit pixels");
}

/// The GPU engine's spheres drawn straight from its buffer (the app's path with `--backend gpu`) cover the
/// same pixels as the same spheres drawn from CPU instances: the settled small bowl on one device, one
/// engine step, then both renderings compared. The two differ only where the f32 positions (device) and
/// the f32 rounding of the CPU mirror's f64 (instances) put a disc's edge on either side of a pixel
/// centre: under 1 % of the lit pixels.
#[test]
fn spheres_drawn_from_the_gpu_buffer_match_the_cpu_instances() {
    let Some((device, queue, info)) = device_or_skip() else {
        return;
    };
    let scene = vibrobowl::scene::Scene::load(Path::new("presets/bowl-small.toml"), &[]).unwrap();
    let world = vibrobowl::runner::build_world(&scene).unwrap();
    let mut engine = vibrobowl::gpu::GpuEngine::with_device(&scene, world, device.clone(), queue.clone(), info).unwrap();
    use vibrobowl::step::Stepper;
    engine.step_n(2000).unwrap();
    let handle = vibrobowl::step::OnDevice::device_particles(&engine);
    let particles = handle.downcast_ref::<vibrobowl::gpu::DeviceParticles>().unwrap();
    let mut s = vibrobowl::runner::live::Snapshot::empty("bowl".into());
    let mut forces = Vec::new();
    vibrobowl::runner::live::fill_snapshot(&mut s, &engine, &scene, vibrobowl::runner::live::NetworkThreshold::Newtons(0.02), &mut forces);
    let mut camera = OrbitCamera::default();
    let (lo, hi) = vibrobowl::app::view::media_bounds(&s);
    camera.frame(lo, hi);
    let size = [320u32, 240u32];
    let settings = ViewSettings { show_grid: false, show_contacts: false, ..Default::default() };
    let mut renderer = SceneRenderer::new(&device);
    let background = [0.0, 0.0, 0.0, 1.0];
    let lit = |px: &[u8]| px.chunks(4).map(|c| c[0] as u32 + c[1] as u32 + c[2] as u32 > 30).collect::<Vec<bool>>();
    let mut g = FrameGeometry::default();
    let cam = build_frame(&s, &settings, &camera, size, false, &mut g);
    renderer.render(&device, &queue, size, &Frame { camera: cam, spheres: &g.spheres, device_spheres: None, lines: &[], overlay: &[], background });
    let cpu = lit(&renderer.read_pixels(&device, &queue).unwrap().2);
    let cam = build_frame(&s, &settings, &camera, size, true, &mut g);
    assert!(g.spheres.is_empty(), "no CPU instances when the spheres are on the device");
    let colouring = vibrobowl::app::view::device_colouring(&s, &settings).unwrap();
    let on_device = vibrobowl::app::render::DeviceSpheres { buffer: &particles.buffer, count: particles.count, colouring };
    renderer.render(&device, &queue, size, &Frame { camera: cam, spheres: &[], device_spheres: Some(on_device), lines: &[], overlay: &[], background });
    let gpu = lit(&renderer.read_pixels(&device, &queue).unwrap().2);
    let lit_cpu = cpu.iter().filter(|&&x| x).count();
    let differ = cpu.iter().zip(&gpu).filter(|(a, b)| a != b).count();
    eprintln!("lit pixels: {lit_cpu} (instances), {} (device); {differ} differ", gpu.iter().filter(|&&x| x).count());
    assert!(lit_cpu > 500, "only {lit_cpu} lit pixels");
    assert!((differ as f64) < 0.01 * lit_cpu as f64, "{differ} of {lit_cpu} pixels differ");
}

/// The live thread on the viewer's device (the app with `--backend gpu`): the snapshots carry the engine's
/// sphere buffer, and the CPU figures (positions for plots and contacts) still come, refreshed at a lower
/// rate.
#[test]
fn the_live_thread_on_the_apps_device_hands_out_the_sphere_buffer() {
    let Some((device, queue, adapter)) = device_or_skip() else {
        return;
    };
    let shared = vibrobowl::gpu::SharedDevice { device, queue, adapter };
    let options = LiveOptions { backend: vibrobowl::runner::Backend::Gpu, device: Some(shared), ..Default::default() };
    let sim = LiveHandle::spawn(SceneSource::from_file(Path::new("presets/bowl-small.toml")).unwrap(), options);
    let s = sim.wait_for(Duration::from_secs(120), |s| s.step > 200 && s.device_particles.is_some()).expect("no snapshot from the GPU engine");
    let d = s.device_particles.as_ref().unwrap().0.downcast_ref::<vibrobowl::gpu::DeviceParticles>().expect("a GPU buffer");
    assert_eq!(d.count as usize, s.positions.len());
    // the deferred mirror is brought back for the CPU figures: the media have left their fill positions
    let later = sim.wait_for(Duration::from_secs(120), |x| x.time > s.time + 0.01).expect("the run goes on");
    assert!(later.positions.iter().zip(&s.positions).any(|(a, b)| a != b), "the CPU positions are refreshed");
}

/// The app started away from the repository (no `presets/` beside it): the default preset comes from the
/// program itself, the picker lists the built-in presets, and a scene file that is not there opens a
/// window that says "not found" (it said "missing field `format_version`").
#[test]
fn the_presets_are_built_in_and_a_missing_file_says_not_found() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("presets/bowl-small.toml");
    let scene = vibrobowl::app::scene_source(&missing).scene().unwrap();
    assert_eq!(scene.name, "small bowl (paper machine, 300 media)");
    let list = vibrobowl::app::list_presets(&missing, &dir.path().join("presets"));
    for name in ["bowl-filled.toml", "bowl-small.toml", "box-settle.toml", "paper-table1.toml", "bowl-small-prescribed.toml"] {
        assert!(list.iter().any(|p| p.file_name().is_some_and(|f| f == name)), "{name} not in {list:?}");
    }
    let e = vibrobowl::app::scene_source(&dir.path().join("mine.toml")).scene().unwrap_err().to_string();
    assert!(e.contains("not found") && e.contains("fix:"), "{e}");
}

/// The preset menu from an empty folder (egui_kittest on the control panel): the app opens on the
/// built-in default scene, the menu lists the built-in presets, and picking one runs it, although no
/// preset file is there.
#[test]
fn the_preset_menu_works_from_an_empty_folder() {
    let dir = tempfile::tempdir().unwrap();
    let presets = dir.path().join("presets");
    let state = AppState::in_folder(&presets.join("bowl-small.toml"), 1, vibrobowl::runner::Backend::Cpu, None, &presets);
    let mut harness = Harness::builder().with_size([380.0, 1000.0]).build_ui_state(
        |ui, s: &mut AppState| {
            s.poll();
            s.controls_ui(ui);
        },
        state,
    );
    let wait_for = |harness: &mut Harness<'_, AppState>, what: &str, done: &dyn Fn(&AppState) -> bool| {
        let start = Instant::now();
        while !done(harness.state()) {
            assert!(start.elapsed() < Duration::from_secs(60), "{what}: {:?}", harness.state().latest.error);
            std::thread::sleep(Duration::from_millis(20));
            harness.run_steps(1);
        }
    };
    wait_for(&mut harness, "the built-in default scene did not start", &|s| s.latest.scene_name.starts_with("small bowl") && !s.latest.positions.is_empty());
    assert!(harness.state().latest.error.is_none());
    harness.get_by_label("preset").click();
    harness.run_steps(2);
    harness.get_by_label("box-settle.toml").click();
    harness.run_steps(2);
    wait_for(&mut harness, "the picked preset did not start", &|s| s.latest.scene_name == "box settle and shake" && !s.latest.positions.is_empty());
    let s = harness.state();
    assert!(s.latest.error.is_none(), "{:?}", s.latest.error);
    assert_eq!(s.scene_path, presets.join("box-settle.toml"));
    assert!(!s.scene_path.exists(), "the test folder was meant to be empty");
}

/// The force network at the app's default threshold on the small bowl while the shaft spins: lines are
/// drawn (the strong network: every contact at or above the frame's mean force, so at least one), their
/// width spans 1.5 to 6 px from the weakest to the strongest drawn contact, and the viewport's colour
/// bars name the network's range in newtons.
#[test]
fn the_force_network_is_drawn_at_the_default_threshold_on_the_small_bowl() {
    use vibrobowl::app::view::{colour_bars, network_lines};
    let sim = LiveHandle::spawn(SceneSource::from_file(Path::new("presets/bowl-small.toml")).unwrap(), LiveOptions::default());
    let s = sim
        .wait_for(Duration::from_secs(120), |s| s.stage.spinning() && s.contacts.len() >= 2 && s.contacts.iter().any(|c| c.force != s.contacts[0].force))
        .expect("the spinning bowl never had contacts");
    assert!(s.contacts.len() <= s.contact_count);
    assert!(s.contacts.iter().all(|c| c.force as f64 >= s.contact_threshold), "a contact under the threshold {}", s.contact_threshold);
    let mut lines = Vec::new();
    network_lines(&s, &mut lines);
    assert_eq!(lines.len(), s.contacts.len());
    let (thin, thick) = lines.iter().fold((f32::MAX, 0.0f32), |(lo, hi), l| (lo.min(l.width), hi.max(l.width)));
    assert!((thin - 1.5).abs() < 1e-4 && (thick - 6.0).abs() < 1e-4, "widths {thin}..{thick}");
    let bars = colour_bars(&s, &ViewSettings::default());
    let network = bars.iter().find(|b| b.label == "contact force").expect("no colour bar for the network");
    assert_eq!(network.unit, "N");
    assert!(network.lo as f64 >= s.contact_threshold * (1.0 - 1e-6) && network.hi > network.lo, "{network:?}");
}

/// Every medium stands out from the viewport's background in every colouring: the contrast ratio of
/// its colour to the background (WCAG 2 relative luminance, (L1 + 0.05) / (L2 + 0.05)) is at least
/// 1.5. Viridis from its bottom (near-black purple, 0.86 against this background) failed: with colour
/// by contact force a bed whose loads are mostly small drew black on black.
#[test]
fn the_media_stand_out_from_the_background_in_every_colouring() {
    use vibrobowl::app::view::{BACKGROUND, ColourBy};
    let sim = LiveHandle::spawn(SceneSource::from_file(Path::new("presets/bowl-small.toml")).unwrap(), LiveOptions::default());
    let s = sim.wait_for(Duration::from_secs(120), |s| s.stage.spinning() && s.contact_count > 0).expect("no spin");
    let luminance = |c: [f32; 3]| 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2];
    let background = luminance([BACKGROUND[0] as f32, BACKGROUND[1] as f32, BACKGROUND[2] as f32]);
    for colour_by in [ColourBy::Speed, ColourBy::ContactForce, ColourBy::Height] {
        let settings = ViewSettings { colour_by, ..Default::default() };
        let mut g = FrameGeometry::default();
        build_frame(&s, &settings, &OrbitCamera::default(), [64, 64], false, &mut g);
        assert_eq!(g.spheres.len(), s.positions.len());
        let worst = g.spheres.iter().map(|k| (luminance([k.colour[0], k.colour[1], k.colour[2]]) + 0.05) / (background + 0.05)).fold(f32::MAX, f32::min);
        assert!(worst >= 1.5, "{colour_by:?}: a medium's contrast to the background is {worst:.2}");
    }
}

/// The whole window (controls, readouts, plots and the 3D view) on `scene`, rendered offscreen with
/// egui's wgpu renderer on the harness's own device once the shaft has spun (the box has shaken) for
/// `spin` simulated seconds: (width, height, RGBA8 pixels row by row).
fn render_app_window(scene: &str, view: ViewSettings, spin: f64) -> (u32, u32, Vec<u8>) {
    use egui_kittest::wgpu::{WgpuTestRenderer, create_render_state, default_wgpu_setup};
    let rs = create_render_state(default_wgpu_setup(), Default::default());
    let mut app = vibrobowl::app::VibrobowlApp::with_render_state(Some(rs.clone()), Path::new(scene), 2, vibrobowl::runner::Backend::Cpu);
    app.state.view = view;
    let mut harness = Harness::builder()
        .with_size([1400.0, 900.0])
        .renderer(WgpuTestRenderer::from_render_state(rs))
        .build_ui_state(|ui, app: &mut vibrobowl::app::VibrobowlApp| app.show(ui), app);
    let start = Instant::now();
    let mut spin_start = None;
    loop {
        harness.run_steps(1);
        let s = &harness.state().state.latest;
        assert!(s.error.is_none(), "{:?}", s.error);
        if s.stage.spinning() {
            let t0 = *spin_start.get_or_insert(s.time);
            if s.time > t0 + spin {
                break;
            }
        }
        assert!(start.elapsed() < Duration::from_secs(300), "{scene}: {spin} s of spin not reached in 300 s (t = {} s)", s.time);
        std::thread::sleep(Duration::from_millis(30));
    }
    let shot = harness.render().unwrap();
    let (w, h) = shot.dimensions();
    (w, h, shot.into_raw())
}

/// The app's window on its default scene, the filled bowl half a second into the spin (lavapipe on CI),
/// is drawn: many colours where the viewport is.
/// With VIBROBOWL_SCREENSHOTS=DIR the README's screenshots are written to DIR: this one, and the box bed just
/// settled, coloured by contact load, with its force network (`VIBROBOWL_SCREENSHOTS=assets cargo test --release
/// --all-features --test app -- the_app_window`).
#[test]
fn the_app_window_renders_its_default_scene() {
    if device_or_skip().is_none() {
        return;
    }
    let shot = render_app_window(vibrobowl::app::DEFAULT_SCENE, ViewSettings::default(), 0.5);
    let (w, h, px) = &shot;
    let (w, h) = (*w, *h);
    assert_eq!((w, h), (1400, 900));
    // the viewport: right of the 300 px panel, above the plots; count its distinct colours (coarsened)
    let colours: std::collections::BTreeSet<[u8; 3]> = (100..h / 2)
        .flat_map(|y| (400..w - 100).step_by(3).map(move |x| (x, y)))
        .map(|(x, y)| {
            let k = 4 * (y * w + x) as usize;
            [px[k] >> 3, px[k + 1] >> 3, px[k + 2] >> 3]
        })
        .collect();
    assert!(colours.len() > 50, "the viewport shows {} colours: is it drawn?", colours.len());
    // the viewport's empty top-right corner is the background as the window shows it: the linear value
    // sRGB-encoded (IEC 61966-2-1), within 3/255; egui once read the target decoded to linear and showed
    // 8/255 for 48/255, the whole view far too dark
    let encode = |c: f64| if c <= 0.0031308 { 12.92 * c } else { 1.055 * c.powf(1.0 / 2.4) - 0.055 };
    let k = 4 * (20 * w + w - 20) as usize;
    for (channel, linear) in vibrobowl::app::view::BACKGROUND[..3].iter().enumerate() {
        let expected = encode(*linear) * 255.0;
        assert!((px[k + channel] as f64 - expected).abs() <= 3.0, "background channel {channel}: {} shown, {expected:.1} meant", px[k + channel]);
    }
    let Some(dir) = std::env::var_os("VIBROBOWL_SCREENSHOTS") else { return };
    let save = |(w, h, px): &(u32, u32, Vec<u8>), name: &str| {
        let path = Path::new(&dir).join(name);
        image::save_buffer(&path, px, *w, *h, image::ColorType::Rgba8).unwrap();
        eprintln!("wrote {}", path.display());
    };
    save(&shot, "app-bowl-filled.png");
    let by_force = ViewSettings { colour_by: vibrobowl::app::view::ColourBy::ContactForce, ..Default::default() };
    save(&render_app_window("presets/box-settle.toml", by_force, 0.0), "app-box-force-network.png");
}
