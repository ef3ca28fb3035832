//! The GPU backend (wgpu compute shaders) against the CPU engine and the published impacts. Runs on any
//! adapter: on CI, Mesa's software Vulkan (lavapipe). Without an adapter the tests skip, unless
//! VIBROBOWL_REQUIRE_GPU_TESTS is set (CI sets it), when they fail.
#![cfg(feature = "gpu")]
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

mod common;
use common::*;
use vibrobowl::runner::{Backend, RunOptions, build_world, run_headless};
use vibrobowl::step::Stepper;
use vibrobowl::study::impact::{Impact, ImpactCase, material, measure_on, pair_overlap, sphere_on_rigid_plane};

/// Whether an adapter is there; `false` (skip) only when CI does not require one.
fn have_gpu() -> bool {
    match vibrobowl::gpu::open_device() {
        Ok((_, _, info)) => {
            eprintln!("adapter: {} ({:?})", info.name, info.backend);
            true
        }
        Err(e) if std::env::var_os("VIBROBOWL_REQUIRE_GPU_TESTS").is_none() => {
            eprintln!("skipped: {e}");
            false
        }
        Err(e) => panic!("{e}"),
    }
}

fn gpu_measure(text: &str, overlap_of: impl Fn(&dyn Stepper) -> f64) -> Impact {
    measure_on(text, Backend::Gpu, overlap_of).unwrap_or_else(|e| panic!("{e}"))
}

/// Chung & Ooi (2011) tests 1 and 2 on the GPU, with the CPU test's tolerances (tests/impact.rs): 1 % of
/// the Hertz duration, peak force and peak overlap. Single precision costs ~1e-6 of the overlap (the
/// positions are hi + lo pairs), far inside that.
#[test]
fn chung_ooi_1_and_2_on_the_gpu() {
    if !have_gpu() {
        return;
    }
    for case in [ImpactCase::chung_ooi_1(), ImpactCase::chung_ooi_2()] {
        let dt = case.contact_time / 1000.0;
        let text = case.scene_text(dt, "");
        let got = if case.pair {
            gpu_measure(&text, pair_overlap(case.radius))
        } else {
            let r = case.radius;
            gpu_measure(&text, move |s| r - pos(s, 0).z)
        };
        assert!(rel(got.duration, case.contact_time) < 0.01, "{}: duration {} vs {}", case.name, got.duration, case.contact_time);
        assert!(rel(got.peak_force, case.peak_force) < 0.01, "{}: force {} vs {}", case.name, got.peak_force, case.peak_force);
        assert!(rel(got.peak_overlap, case.peak_overlap) < 0.01, "{}: overlap {} vs {}", case.name, got.peak_overlap, case.peak_overlap);
        assert!(rel(got.rebound_speed, case.speed) < 1e-4, "{}: elastic rebound {}", case.name, got.rebound_speed);
        // and the CPU engine on the same scene agrees with it: 1e-3 bounds the f32 floor the convergence
        // study measures in the peak force (4.7e-4 in test 2, README "GPU backend")
        let cpu = case.run(dt, "").unwrap();
        assert!(rel(got.peak_force, cpu.peak_force) < 1e-3, "{}: gpu {} vs cpu {}", case.name, got.peak_force, cpu.peak_force);
    }
}

/// Chung & Ooi test 3 on the GPU: the rebound ratio equals the restitution to 1e-3 (the CPU test's
/// tolerance) with the attractive end of contact allowed.
#[test]
fn chung_ooi_3_on_the_gpu() {
    if !have_gpu() {
        return;
    }
    for e in [0.2, 0.6, 1.0] {
        let case = ImpactCase::chung_ooi_3(e);
        let text = sphere_on_rigid_plane(
            case.radius,
            case.speed,
            &material("m", case.young_modulus, case.poisson_ratio, case.density, e, 0.0),
            case.contact_time / 2000.0,
            "[contact]\nattractive = true\n",
            e,
        );
        let r = case.radius;
        let got = gpu_measure(&text, move |s| r - pos(s, 0).z);
        let ratio = got.rebound_speed / case.speed;
        assert!((ratio - e).abs() < 1e-3, "e = {e}: rebound ratio {ratio}");
    }
}

/// A slow drift is not lost in single precision: a free sphere at z = 0.3 m (one f32 ulp: 3e-8 m) moving
/// at 1 mm/s with dt = 10 us (1e-8 m a step) covers v t. Tolerance 1e-6 of the distance: v, dt and each
/// step's v dt are rounded to f32 (relative 6e-8 each, adding up coherently over the steps); a position
/// held in plain f32 would not move at all (it did not, in a first version whose hi + lo carry the
/// compiler simplified away).
#[test]
fn a_slow_drift_is_kept_in_single_precision() {
    if !have_gpu() {
        return;
    }
    let text = format!(
        "format_version = 1\nduration = 1.0\ngravity = [0, 0, 0]\n[time_step]\ndt = 1e-5\n{}\n[[particles]]\nposition = [0, 0, 0.3]\nvelocity = [0, 0, 0.001]\nradius = 0.005\nmaterial = \"m\"\n",
        material("m", 1e7, 0.3, 1000.0, 0.5, 0.3)
    );
    let sc = vibrobowl::scene::Scene::from_toml(&text, "drift", std::path::Path::new("."), &[]).unwrap();
    let mut s = vibrobowl::gpu::GpuEngine::new(&sc, build_world(&sc).unwrap()).unwrap();
    s.step_n(1000).unwrap();
    let moved = s.world().particles.pos[0].z - 0.3;
    assert!(rel(moved, 1e-5) < 1e-6, "moved {moved:e} m, expected 1e-5 m");
}

/// The same scene twice on one adapter gives the same state bit for bit (the cells' slots are sorted, and
/// every sum runs in a fixed order).
#[test]
fn the_gpu_repeats_itself() {
    if !have_gpu() {
        return;
    }
    // the bench's box bed with plane walls, 400 spheres falling as a
    // lattice into the box
    let sc = vibrobowl::runner::bench::box_bed_planes(400).unwrap();
    let run = || {
        let mut s = vibrobowl::gpu::GpuEngine::new(&sc, build_world(&sc).unwrap()).unwrap();
        s.step_n(3000).unwrap();
        s.world().particles.pos.clone()
    };
    let (a, b) = (run(), run());
    assert!(a.iter().zip(&b).all(|(x, y)| x == y), "two runs differ");
    // and the spheres did fall and touch (the run was not trivial)
    let s0 = build_world(&sc).unwrap();
    assert!(a.iter().zip(&s0.particles.pos).any(|(x, y)| (*x - *y).length() > 1e-3));
}

/// Re-sorting the spheres by cell on the device (every 50 steps here; `SORT_EVERY` in a run) moves them
/// in memory and changes no sphere's path: a sphere sums its contacts in its neighbours' world order
/// whatever their slots, so on fixed walls the run is the never-sorted one bit for bit. The bed starts
/// shuffled (slot order unrelated to place, as after long mixing); after the sorts, half the spheres in
/// consecutive slots lie within two diameters of each other (in one cell of a diameter or the next along
/// x; bound: the median distance at most two diameters), where the shuffle's lie a good part of the box
/// apart.
#[test]
fn re_sorting_the_spheres_by_cell_moves_them_in_memory_and_changes_no_path() {
    if !have_gpu() {
        return;
    }
    let sc = vibrobowl::runner::bench::box_bed_planes(400).unwrap();
    let mut world = build_world(&sc).unwrap();
    let n = world.particles.len();
    // k -> 7919 k mod n, a permutation (7919 is a prime not dividing n)
    let shuffle: Vec<u32> = (0..n as u64).map(|k| (k * 7919 % n as u64) as u32).collect();
    world.particles.permute(&shuffle, &mut Default::default(), None);
    let run = |every| {
        let mut s = vibrobowl::gpu::GpuEngine::new(&sc, world.clone()).unwrap();
        s.sort_spheres_every(every);
        s.step_n(1500).unwrap();
        s
    };
    let (sorted, never) = (run(50), run(0));
    let (a, b) = (&sorted.world().particles, &never.world().particles);
    assert!(a.pos == b.pos && a.vel == b.vel && a.omega == b.omega, "re-sorting changed the spheres' paths");
    assert!(a.pos.iter().zip(&world.particles.pos).any(|(x, y)| (*x - *y).length() > 1e-3), "the bed did not move");
    let median_spacing = |slots: &[u32]| {
        let mut d: Vec<f64> = slots.windows(2).map(|w| (a.pos[w[1] as usize] - a.pos[w[0] as usize]).length()).collect();
        d.sort_by(f64::total_cmp);
        d[d.len() / 2]
    };
    let identity: Vec<u32> = (0..n as u32).collect();
    assert_eq!(never.slot_spheres(), &identity[..], "the unsorted engine kept its slots");
    // the last step (1500) was a sort's: the slots are in the grid's order for the final centres
    let (shuffled, by_cell) = (median_spacing(&identity), median_spacing(sorted.slot_spheres()));
    let diameter = 2.0 * a.radius.iter().cloned().fold(0.0, f64::max);
    eprintln!("median distance between spheres in consecutive slots: shuffled {shuffled:.4e} m, sorted {by_cell:.4e} m (diameter {diameter:.4e} m)");
    assert!(by_cell <= 2.0 * diameter && shuffled > 2.0 * diameter, "sorted {by_cell} m, shuffled {shuffled} m");
}

/// A checkpoint of the GPU engine (state, loads, both histories and the spheres' slots after re-sorts)
/// continues bit for bit: a second engine loaded from it and the first one, stepped on, stay identical.
#[test]
fn a_gpu_checkpoint_continues_bit_for_bit() {
    if !have_gpu() {
        return;
    }
    let sc = vibrobowl::runner::bench::box_bed_planes(300).unwrap();
    let engine = || {
        let mut e = vibrobowl::gpu::GpuEngine::new(&sc, build_world(&sc).unwrap()).unwrap();
        // re-sorted before and after the checkpoint (at 2500 steps), so its slots' order is carried over
        e.sort_spheres_every(300);
        e
    };
    let mut a = engine();
    a.step_n(2500).unwrap();
    assert!(a.stats().contacts > 0, "the bed has contacts to carry over");
    assert!(a.slot_spheres().windows(2).any(|w| w[1] < w[0]), "the spheres were re-sorted");
    let bytes = a.save_state();
    let mut b = engine();
    b.load_state(&bytes).unwrap();
    a.step_n(500).unwrap();
    b.step_n(500).unwrap();
    let (pa, pb) = (&a.world().particles, &b.world().particles);
    assert!(pa.pos.iter().zip(&pb.pos).all(|(x, y)| x == y) && pa.omega.iter().zip(&pb.omega).all(|(x, y)| x == y), "the restored run differs");
    // a CPU checkpoint is refused by the GPU engine, naming the law
    let cpu = vibrobowl::runner::build_stepper(&sc, build_world(&sc).unwrap(), 1);
    let err = b.load_state(&cpu.save_state()).unwrap_err().to_string();
    assert!(err.contains("gpu:"), "{err}");
}

/// A scene the backend cannot run (rolling resistance) is refused with the reason, and a run asked for on
/// the GPU then runs on the CPU and says so in its summary.
#[test]
fn a_scene_with_rolling_resistance_falls_back_to_the_cpu_with_the_reason() {
    let text = vibrobowl::runner::bench::box_bed_toml(200);
    let sc = vibrobowl::scene::Scene::from_toml(&text, "bench", std::path::Path::new("."), &["contact.rolling=\"cdt\"".to_string()]).unwrap();
    let why = vibrobowl::gpu::GpuEngine::check_scene(&sc, &build_world(&sc).unwrap()).unwrap_err();
    assert!(matches!(&why, vibrobowl::gpu::GpuError::Unsupported(m) if m.contains("rolling")), "{why}");
    let (s, fallback) = vibrobowl::runner::build_stepper_on(&sc, build_world(&sc).unwrap(), 1, Backend::Gpu);
    assert_eq!(s.backend(), "cpu");
    assert!(fallback.unwrap().contains("running on the CPU backend"));
}

/// Runs the small bowl from `start` (or its own fill) for `spin` s: (engine, x amplitude, circulation, out).
fn small_bowl_run(sc: &vibrobowl::scene::Scene, out: std::path::PathBuf, spin: f64, backend: Backend, start: Option<std::path::PathBuf>) -> BowlRun {
    let mut o = RunOptions::new(&out);
    o.duration = Some(spin);
    o.backend = backend;
    o.start_from = start;
    let sum = run_headless(sc, &o).unwrap_or_else(|e| panic!("{e}"));
    let m = sum.machine.expect("a moving bowl");
    (sum.backend, m.amplitude[0], m.circulation, out)
}

/// Whether `got` lies within the mean of `values` plus or minus twice their range and a floor.
fn within_spread(name: &str, got: f64, values: &[f64], floor: f64) {
    let mean = values.iter().sum::<f64>() / values.len() as f64;
    let range = values.iter().cloned().fold(f64::MIN, f64::max) - values.iter().cloned().fold(f64::MAX, f64::min);
    let tol = 2.0 * range + floor;
    eprintln!("{name}: gpu {got:.5e}, cpu {values:?} (mean {mean:.5e}, range {range:.3e}), tolerance {tol:.3e}");
    assert!((got - mean).abs() <= tol, "{name}: gpu {got} vs cpu mean {mean} +- {tol}");
}

type BowlRun = (String, f64, f64, std::path::PathBuf);

/// The GPU run's sway and circulation within the CPU runs' spread (0.1 % of the amplitude and 1 mm/s of
/// circulation as floors, for seeds that happen to agree).
fn sway_and_flow_within_spread(what: &str, gpu: &BowlRun, cpu: &[BowlRun]) {
    assert!(gpu.0.starts_with("gpu"), "ran on {}", gpu.0);
    let amps: Vec<f64> = cpu.iter().map(|c| c.1).collect();
    let circs: Vec<f64> = cpu.iter().map(|c| c.2).collect();
    within_spread(&format!("{what}x amplitude [m]"), gpu.1, &amps, 1e-3 * amps[0].abs());
    within_spread(&format!("{what}circulation [m/s]"), gpu.2, &circs, 1e-3);
}

fn small_bowl(seed: u64) -> vibrobowl::scene::Scene {
    vibrobowl::scene::Scene::load(std::path::Path::new("presets/bowl-small.toml"), &[format!("seed={seed}")]).unwrap()
}

/// The small bowl on the GPU against the CPU engine: the container's amplitude (x sway) and the media's
/// period-averaged circulation speed, each spun from the same settled bed, the container integrated on
/// the device. The GPU's single precision
/// makes its granular trajectories part from the CPU's within a few periods, as another seed's would, so
/// its values are compared with the spread of the CPU engine over three seeds: within the seeds' mean
/// plus or minus twice their range (plus a floor of 0.1 % of the amplitude and 1 mm/s of circulation, for
/// seeds that happen to agree). The shaft's ramp ends at 0.3 s; 0.45 s of spin averages the last periods.
#[test]
fn the_small_bowl_on_the_gpu_moves_as_on_the_cpu() {
    if !have_gpu() {
        return;
    }
    let root = std::env::temp_dir().join(format!("vibrobowl-gpu-bowl-{}", std::process::id()));
    let spin = 0.45;
    let cpu: Vec<_> = (1..=3).map(|seed| small_bowl_run(&small_bowl(seed), root.join(format!("cpu-{seed}")), spin, Backend::Cpu, None)).collect();
    let settled = cpu[0].3.join("settled.json");
    let cpu_from_settled = small_bowl_run(&small_bowl(1), root.join("cpu-1-from-settled"), spin, Backend::Cpu, Some(settled.clone()));
    let gpu = small_bowl_run(&small_bowl(1), root.join("gpu-1-from-settled"), spin, Backend::Gpu, Some(settled));
    sway_and_flow_within_spread("", &gpu, &[cpu, vec![cpu_from_settled]].concat());
    let _ = std::fs::remove_dir_all(&root);
}

/// The small bowl's trough as a triangle mesh (an STL of 66 000 triangles from `vibrobowl part bowl`'s
/// generator, vertices on the analytic surface, chords' sagitta ~1e-5 m) on the GPU against the CPU
/// engine, both spinning the meshed bowl from beds the analytic bowl settled: sway and circulation within
/// the CPU seeds' spread, as for the analytic bowl. Every contact goes through the mesh kernels (faces,
/// edges and vertices counted once, each with its history).
#[test]
fn the_meshed_small_bowl_on_the_gpu_moves_as_on_the_cpu() {
    if !have_gpu() {
        return;
    }
    let root = std::env::temp_dir().join(format!("vibrobowl-gpu-meshed-bowl-{}", std::process::id()));
    std::fs::create_dir_all(&root).unwrap();
    vibrobowl::geometry::parts::write_stl(&root.join("bowl.stl"), &vibrobowl::geometry::parts::bowl_trough(0.10, 0.30, 0.0, 360)).unwrap();
    // the preset with its bowl as that mesh and no fill (the beds come from the analytic bowl's fills)
    let text = std::fs::read_to_string("presets/bowl-small.toml").unwrap();
    let (head, rest) = text.split_once("[[walls]]").unwrap();
    let rest = &rest[rest.find("[container]").unwrap()..];
    let (middle, tail) = rest.split_once("[fill]").unwrap();
    let tail = &tail[tail.find("[output]").unwrap()..];
    let wall = "[[walls]]\ntype = \"mesh\"\nfile = \"bowl.stl\"\nmaterial = \"bowl\"\non_container = true\n\n";
    let meshed = vibrobowl::scene::Scene::from_toml(&format!("{head}{wall}{middle}{tail}"), "meshed small bowl", &root, &[]).unwrap();
    let spin = 0.45;
    let mut cpu = Vec::new();
    let mut beds = Vec::new();
    for seed in 1..=3 {
        // a fill of the analytic bowl (a short run: only its settled.json is used)
        let fill = small_bowl_run(&small_bowl(seed), root.join(format!("fill-{seed}")), 1e-3, Backend::Cpu, None);
        beds.push(fill.3.join("settled.json"));
        cpu.push(small_bowl_run(&meshed, root.join(format!("cpu-{seed}")), spin, Backend::Cpu, Some(beds[seed as usize - 1].clone())));
    }
    let gpu = small_bowl_run(&meshed, root.join("gpu-1"), spin, Backend::Gpu, Some(beds[0].clone()));
    sway_and_flow_within_spread("meshed bowl: ", &gpu, &cpu);
    let _ = std::fs::remove_dir_all(&root);
}

/// A sphere pressed 10 um into a meshed floor (squares of two triangles) on a face, on a square's side,
/// on a diagonal and on a vertex where six triangles meet: the GPU engine's force on it and the floor's
/// reaction are the CPU engine's (within 1e-3: single precision of the 1e-5 m overlap, whose f32 rounding
/// against the 5e-3 m radius is ~1e-4 of it) and Hertz's 4/3 E* sqrt(R) d^1.5 (within 1e-2: the step's
/// motion) once: a shared feature pushing once per triangle would double or sextuple it.
#[test]
fn a_sphere_on_a_mesh_feature_is_pushed_once_as_on_the_cpu() {
    if !have_gpu() {
        return;
    }
    let (r, d, e, nu): (f64, f64, f64, f64) = (0.005, 1e-5, 1e8, 0.3);
    for (x, y, what) in [(0.013, 0.004, "face"), (0.01, 0.0, "side"), (0.01, 0.01, "diagonal"), (0.0, 0.0, "vertex")] {
        let text = format!(
            "format_version = 1\nduration = 1.0\ngravity = [0, 0, 0]\n[time_step]\ndt = 1e-7\n{}\n{}\n\
             [[walls]]\ntype = \"box_mesh\"\nmin = [-0.1, -0.1, 0.0]\nmax = [0.1, 0.1, 0.1]\ncell = 0.02\nmaterial = \"rigid\"\n\
             [[particles]]\nposition = [{x}, {y}, {z}]\nvelocity = [0, 0, 0]\nradius = {r}\nmaterial = \"m\"\n\
             [[material_pairs]]\na = \"m\"\nb = \"rigid\"\nrestitution = 0.5\n",
            material("m", e, nu, 2500.0, 0.5, 0.35),
            material("rigid", 1e30, 0.3, 1.0, 1.0, 0.35),
            z = r - d
        );
        let sc = vibrobowl::scene::Scene::from_toml(&text, what, std::path::Path::new("."), &[]).unwrap();
        let mut gpu = vibrobowl::gpu::GpuEngine::new(&sc, build_world(&sc).unwrap()).unwrap();
        let mut cpu = vibrobowl::runner::build_stepper(&sc, build_world(&sc).unwrap(), 1);
        gpu.step_n(1).unwrap();
        cpu.step_n(1).unwrap();
        let (fg, fc) = (force(&gpu, 0), force(cpu.as_ref(), 0));
        let hertz = 4.0 / 3.0 * e / (1.0 - nu * nu) * r.sqrt() * d.powf(1.5);
        eprintln!("{what}: gpu {fg:?}, cpu {fc:?}, hertz {hertz:.6e} N, wall contacts {}", gpu.stats().wall_contacts);
        assert_eq!(gpu.stats().wall_contacts, 1, "{what}: one contact");
        assert!(rel(fg.z, fc.z) < 1e-3 && fg.truncate().length() < 1e-3 * fg.z, "{what}: gpu {fg} vs cpu {fc}");
        assert!(rel(fg.z, hertz) < 1e-2, "{what}: gpu {} vs Hertz {hertz}", fg.z);
        let reaction = gpu.world().walls[0].state.reaction_force;
        assert!(rel(-reaction.z, fg.z) < 1e-6, "{what}: the floor's reaction {reaction} against {fg}");
    }
}

/// `--backend auto` takes the GPU engine only on a hardware adapter: on a software rasteriser (lavapipe,
/// CI's adapter) it runs the CPU engine and says why; on a hardware GPU the summary names the GPU engine.
#[test]
fn backend_auto_takes_the_gpu_engine_only_on_a_hardware_adapter() {
    if !have_gpu() {
        return;
    }
    let (_, _, info) = vibrobowl::gpu::open_device().unwrap();
    let out = tempfile::tempdir().unwrap();
    let small = format!("{}/presets/bowl-small.toml", env!("CARGO_MANIFEST_DIR"));
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_vibrobowl"))
        .args([
            "run",
            &small,
            "--headless",
            "--quiet",
            "--backend",
            "auto",
            "--duration",
            "0.002",
            "--set",
            "fill.count=50",
            "--set",
            "fill.settle_time=0.02",
            "--out",
        ])
        .arg(out.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.path().join("summary.json")).unwrap()).unwrap();
    let engine = s["backend"].as_str().unwrap();
    if info.device_type == wgpu::DeviceType::Cpu {
        assert_eq!(engine, "cpu");
        assert!(String::from_utf8_lossy(&o.stderr).contains("software rasteriser"), "{}", String::from_utf8_lossy(&o.stderr));
    } else {
        assert!(engine.starts_with("gpu"), "{engine} on the hardware adapter {}", info.name);
    }
}

/// The steady amplitude and phase of the container's six coordinates (tests/machine.rs's fit of
/// a + b cos wt + c sin wt over the last 2 s), started on the linear steady solution and run 4 s.
fn empty_container_response(mut s: Box<dyn Stepper>) -> Vec<nalgebra::Complex<f64>> {
    use vibrobowl::machine::linear;
    let c0 = s.world().machine.container().unwrap().clone();
    let w = c0.drive.as_ref().unwrap().omega;
    let q = linear::steady_response(&c0, 9.81).unwrap();
    linear::start_on(s.machine_mut().container_mut().unwrap(), &q);
    s.machine_mut().start_spin(0.0);
    // ten samples a period, each a batch of steps on the device
    let per = ((std::f64::consts::TAU / w / s.dt()) / 10.0).round() as u64;
    let samples = (4.0 * w / std::f64::consts::TAU * 10.0) as u64;
    let mut ata = nalgebra::Matrix3::<f64>::zeros();
    let mut atb = [nalgebra::Vector3::<f64>::zeros(); 6];
    for n in 0..samples {
        s.step_n(per).unwrap();
        if n >= samples / 2 {
            let t = s.world().time;
            let row = nalgebra::Vector3::new(1.0, (w * t).cos(), (w * t).sin());
            ata += row * row.transpose();
            let qk = linear::coords(s.world().machine.container().unwrap(), 9.81);
            for k in 0..6 {
                atb[k] += row * qk[k];
            }
        }
    }
    let lu = ata.lu();
    (0..6).map(|k| lu.solve(&atb[k]).unwrap()).map(|x| nalgebra::Complex::new(x[1], -x[2])).collect()
}

/// The empty container integrated on the device (shaders/dem_machine.wgsl, single precision) against
/// the CPU engine's f64 integration of the same machine: every coordinate the drive moves within 0.5 % in
/// amplitude and phase (the tolerance, the CPU engine's own against linear theory); the ones it
/// barely moves (vertical, twist) within 2 % of the largest. Nothing is read back inside a batch, so the
/// container's whole motion is the device's.
#[test]
fn the_empty_container_on_the_device_moves_as_on_the_cpu() {
    if !have_gpu() {
        return;
    }
    let sc = empty_machine(&["drive.ramp_time=0.0"]);
    let gpu = vibrobowl::gpu::GpuEngine::new(&sc, build_world(&sc).unwrap()).unwrap();
    let cpu = vibrobowl::runner::build_stepper(&sc, build_world(&sc).unwrap(), 1);
    let (g, c) = (empty_container_response(Box::new(gpu)), empty_container_response(cpu));
    let scale_t = (0..3).map(|k| c[k].norm()).fold(0.0, f64::max);
    let scale_r = (3..6).map(|k| c[k].norm()).fold(0.0, f64::max);
    for k in 0..6 {
        let scale = if k < 3 { scale_t } else { scale_r };
        let err = (g[k] - c[k]).norm();
        eprintln!("coordinate {k}: gpu {:.6e}, cpu {:.6e}, difference {err:.3e}", g[k], c[k]);
        if c[k].norm() < 1e-2 * scale {
            assert!(err < 2e-2 * scale, "coordinate {k}: gpu {} cpu {}", g[k], c[k]);
        } else {
            assert!(err / c[k].norm() < 5e-3, "coordinate {k}: gpu {} cpu {}, relative {:.2e}", g[k], c[k], err / c[k].norm());
        }
    }
}

/// A dynamic container's batch is one submission and one wait, however many steps it holds (the
/// container, the drive and the walls it carries are integrated on the device), and batching changes
/// nothing: 200 steps as one batch and as 200 batches of one give the same state bit for bit.
#[test]
fn a_batch_of_steps_waits_for_the_device_once() {
    if !have_gpu() {
        return;
    }
    let sc = vibrobowl::scene::Scene::load(std::path::Path::new("presets/bowl-small.toml"), &["fill.count=60".to_string()]).unwrap();
    let mut world = build_world(&sc).unwrap();
    world.machine.start_spin(0.0);
    let engine = || {
        let mut e = vibrobowl::gpu::GpuEngine::new(&sc, world.clone()).unwrap();
        // re-sorted at the same steps however the steps are batched
        e.sort_spheres_every(30);
        e
    };
    let mut one = engine();
    let before = one.host_waits();
    one.step_n(200).unwrap();
    assert_eq!(one.host_waits() - before, 1, "waits in a batch of 200 steps");
    let before = one.host_waits();
    one.step_n(2500).unwrap();
    assert_eq!(one.host_waits() - before, 3, "2500 steps: three batches of at most 1000");
    let mut many = engine();
    let mut other = engine();
    many.step_n(200).unwrap();
    for _ in 0..200 {
        other.step_n(1).unwrap();
    }
    let (a, b) = (many.world(), other.world());
    let (ca, cb) = (a.machine.container().unwrap(), b.machine.container().unwrap());
    assert!(ca.position == cb.position && ca.velocity == cb.velocity && ca.rotation == cb.rotation, "the container differs");
    assert!(a.particles.pos == b.particles.pos && a.particles.vel == b.particles.vel, "the spheres differ");
    // and the container did move on the device (the drive turns from t = 0)
    assert!((ca.position - world.machine.container().unwrap().position).length() > 1e-6);
}

/// A million spheres run on the adapter (lavapipe binds at most 128 MiB a buffer: the pair history is
/// kept in halves, the grid is one slot a sphere), at most 300 bytes a sphere beside the contact history
/// (the bound; measured 272 on lavapipe: state 104, grid 65, scratch and staging 103).
#[test]
fn a_million_spheres_run_on_the_gpu() {
    if !have_gpu() {
        return;
    }
    let opts = vibrobowl::runner::bench::BenchOptions {
        particles: vec![1_000_000],
        threads: vec![1],
        settle_steps: 1,
        warm_steps: 1,
        timed_steps: 1,
        frictionless: false,
        repeats: 1,
        pair_ceiling: false,
        scene: None,
        backend: Backend::Gpu,
        gpu_sort_every: None,
        gpu_shuffle: false,
    };
    let (r, backend) = vibrobowl::runner::bench::measure_gpu(1_000_000, &opts).unwrap_or_else(|e| panic!("{e}"));
    eprintln!("{backend}: {:.0} bytes a sphere ({:?})", r.bytes_per_particle, r.memory);
    assert_eq!(r.particles, 1_000_000);
    let m = r.memory;
    let beside_history = (m.particle_state + m.neighbour_list + m.scratch) as f64 / r.particles as f64;
    assert!(beside_history <= 300.0, "{beside_history} bytes a sphere beside the history");
    assert!(r.particle_steps_per_second > 0.0);
}

/// One oblique impact with spin on a fixtured plate of 200 triangles (tests/surfaces.rs's scene), its
/// surface totals accounted on the device against the CPU engine's: the impact counted once, and impact
/// energy, normal impulse, dissipated normal work, sliding and tangential work, Archard's load x distance
/// and the largest force within 1 % (the bound; single precision and the fixed-point sums cost
/// ~1e-6), the cell that took it the same; two media colliding above it give the media contact work;
/// and a second GPU run gives the same totals bit for bit.
#[test]
fn a_single_impact_s_surface_totals_on_the_gpu_are_the_cpu_s() {
    if !have_gpu() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let r: f64 = 0.005;
    vibrobowl::geometry::parts::write_stl(&dir.path().join("plate.stl"), &vibrobowl::geometry::parts::plate(0.1, 0.1, 10, 10)).unwrap();
    let text = format!(
        "format_version = 1\nname = \"plate\"\nduration = 0.01\ngravity = [0.0, 0.0, 0.0]\n[time_step]\ndt = 2e-7\n{}{}\
         [[particles]]\nposition = [0.0131, -0.0217, {}]\nvelocity = [0.6, 0.2, -1.0]\nangular_velocity = [30.0, 0.0, 0.0]\nradius = {r}\nmaterial = \"media\"\n\
         [[particles]]\nposition = [-0.00505, 0.0, 0.05]\nvelocity = [1.0, 0.0, 0.0]\nradius = {r}\nmaterial = \"media\"\n\
         [[particles]]\nposition = [0.00505, 0.0, 0.05]\nvelocity = [-1.0, 0.0, 0.0]\nradius = {r}\nmaterial = \"media\"\n\
         [[workpieces]]\nname = \"plate\"\nfile = \"plate.stl\"\nposition = [-0.05, -0.05, 0.0]\nmaterial = \"steel\"\nmode = \"fixtured\"\n",
        material("media", 1e8, 0.25, 2500.0, 0.5, 0.3),
        material("steel", 2e11, 0.3, 7800.0, 0.5, 0.3),
        r + 1e-4
    );
    let sc = vibrobowl::scene::Scene::from_toml(&text, "plate", dir.path(), &[]).unwrap();
    assert!(sc.output.surfaces, "a workpiece turns the accounting on");
    let totals = |s: &mut dyn Stepper| {
        s.record_surfaces(true);
        s.step_n(2500).unwrap();
        let acc = s.surfaces().unwrap();
        let hit: Vec<usize> = (0..acc.walls[0].len()).filter(|&c| acc.walls[0][c].impacts > 0).collect();
        (acc.wall_total(0), hit, acc.seconds, acc.media_contact_work)
    };
    let mut gpu = vibrobowl::gpu::GpuEngine::new(&sc, build_world(&sc).unwrap()).unwrap();
    let (g, g_cells, g_seconds, g_media) = totals(&mut gpu);
    let mut cpu = vibrobowl::runner::build_stepper(&sc, build_world(&sc).unwrap(), 1);
    let (c, c_cells, c_seconds, c_media) = totals(cpu.as_mut());
    eprintln!("gpu {g:?}\ncpu {c:?}");
    assert_eq!((g.impacts, c.impacts), (1, 1));
    assert_eq!(g_cells, c_cells, "the cell that took the impact");
    assert!(c.sliding_work > 0.0, "the impact slides (the check is not trivial)");
    for (name, a, b) in [
        ("impact energy", g.impact_energy, c.impact_energy),
        ("normal impulse", g.normal_impulse, c.normal_impulse),
        ("dissipated normal work", g.dissipated_normal_work, c.dissipated_normal_work),
        ("sliding work", g.sliding_work, c.sliding_work),
        ("tangential work", g.tangential_work, c.tangential_work),
        ("load x sliding distance", g.load_sliding_distance, c.load_sliding_distance),
        ("largest normal force", g.max_normal_force, c.max_normal_force),
    ] {
        assert!(rel(a, b) < 0.01, "{name}: gpu {a:e} cpu {b:e}");
    }
    assert!((g_seconds - c_seconds).abs() < 1e-12, "accounted {g_seconds} s against {c_seconds} s");
    // the two media's head-on impact dissipates 1/2 (m/2) (2 v)^2 (1 - e^2) in their contact (within 1 %:
    // the rectangle rule, as tests/surfaces.rs), the same on both engines
    let m = 2500.0 * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    assert!(rel(c_media, 0.75 * m) < 0.01 && rel(g_media, c_media) < 0.01, "media contact work: gpu {g_media:e} cpu {c_media:e}, 0.75 m = {:e}", 0.75 * m);
    let mut again = vibrobowl::gpu::GpuEngine::new(&sc, build_world(&sc).unwrap()).unwrap();
    assert_eq!(totals(&mut again).0, g, "a second GPU run's totals");
}

/// The prescribed bowl on the GPU (its poses computed on the host in f64 for every step of a batch and
/// copied into place on the device): a sphere on the trough's floor, held there by a gravity of 100 m/s^2
/// (above the bowl's 43 m/s^2 of circular acceleration, so it never lifts off and bounces, which would
/// make its path chaotic), carried by the circle and the tilt through the ramp and beyond (0.2 s,
/// 1000-step batches): it follows the CPU engine's trajectory within 1e-3 of the distance it moves.
#[test]
fn a_sphere_in_the_prescribed_bowl_on_the_gpu_moves_as_on_the_cpu() {
    if !have_gpu() {
        return;
    }
    let text = std::fs::read_to_string("presets/bowl-small-prescribed.toml").unwrap();
    let (head, tail) = text.split_once("[fill]").unwrap();
    let tail = &tail[tail.find("[output]").unwrap()..];
    let sphere = "[[particles]]\nposition = [0.2, 0.0, 0.005]\nvelocity = [0.0, 0.0, 0.0]\nradius = 0.005\nmaterial = \"media\"\n\n";
    let sc = vibrobowl::scene::Scene::from_toml(
        &format!("{head}{sphere}{tail}"),
        "prescribed",
        std::path::Path::new("."),
        &["gravity=[0.0, 0.0, -100.0]".to_string()],
    )
    .unwrap();
    let mut world = build_world(&sc).unwrap();
    world.machine.start_spin(0.0);
    let mut gpu = vibrobowl::gpu::GpuEngine::new(&sc, world.clone()).unwrap();
    let mut cpu = vibrobowl::runner::build_stepper(&sc, world.clone(), 1);
    let steps = (0.2 / sc.time_step.dt).round() as u64;
    gpu.step_n(steps).unwrap();
    cpu.step_n(steps).unwrap();
    let (g, c) = (pos(&gpu, 0), pos(cpu.as_ref(), 0));
    let moved = (c - world.particles.pos[0]).length();
    eprintln!("after {steps} steps: gpu {g:?}, cpu {c:?}, moved {moved:.3e} m, apart {:.3e} m", (g - c).length());
    assert!(moved > 1e-3, "the bowl dragged the sphere ({moved} m)");
    assert!((g - c).length() < 1e-3 * moved, "gpu {g} cpu {c}");
}
