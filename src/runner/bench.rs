//! `vibrobowl bench`: the LIGGGHTS reference scene (benches/liggghts-bench), a dense bed in an open
//! box shaken vertically, z = A sin(omega t), timed after a settle and a warm-up, in particle-steps per
//! second.
//!
//! The scene matches the peer's: R = 5 mm, rho = 2500, E = 5e7 Pa, nu = 0.3, e = 0.5, mu = 0.35 (spheres and
//! wall), Hertz + tangential history, attractive damping allowed (LIGGGHTS without `limitForce`); an open
//! square box of inner width nx * 12 mm (nx = ceil(sqrt(N/16))), 0.25 m high, faces split into 30 mm squares
//! as `make_box_stl.py` does; a jittered simple-cubic lattice (12 mm, +-0.9 mm); settled for 16000 steps;
//! shaken with A = 1.5 mm, omega = 146.9 rad/s, dt = (2 pi/omega)/2000; 2000 untimed then 4000 timed steps;
//! skin 1 mm, checked every step. Our lattice uses our own seeded generator, not Python's, so the beds are
//! statistically, not bitwise, the same.

use super::{build_stepper, build_world};
use crate::error::Result;
use crate::geometry::WallMotion;
use crate::scene::raw::RawWall;
use crate::scene::{Scene, TangentialKind};
use glam::DVec3;
use std::time::Instant;

#[derive(Debug, Clone)]
pub struct BenchOptions {
    pub particles: Vec<usize>,
    pub threads: Vec<usize>,
    pub settle_steps: u64,
    pub warm_steps: u64,
    pub timed_steps: u64,
    pub frictionless: bool,
    /// Timed runs of each variant, interleaved; the median is reported.
    pub repeats: usize,
    /// Also time two independent one-thread engines at once (see [`time_pair_ceiling`]).
    pub pair_ceiling: bool,
    /// A bowl preset to time instead of the box bed (see [`bowl_scene`]).
    pub scene: Option<std::path::PathBuf>,
    /// The engine timed (see [`measure_gpu`] for the GPU's).
    pub backend: super::Backend,
    /// The GPU engine's steps between re-sorts of the spheres by cell (0: never; `None`: its default).
    pub gpu_sort_every: Option<u64>,
    /// The GPU engine's timed bed starts with its spheres in shuffled slots.
    pub gpu_shuffle: bool,
}

/// What a timed variant runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum Variant {
    /// Hertz + tangential history, mu = 0.35 (the peer's scene).
    Friction,
    /// Hertz + tangential history with mu = 0: frictionless physics through the full frictional code.
    HistoryMuZero,
    /// Hertz with the tangential part off: the same trajectories as `HistoryMuZero` (a Coulomb cap of 0
    /// leaves no tangential force), without the tangential code or its history.
    TangentialOff,
    /// The scene's law with surface accounting on (a scene with workpieces; the same trajectories as
    /// `Friction` with it off).
    Surfaces,
}

impl Variant {
    fn name(self) -> &'static str {
        match self {
            Variant::Friction => "hertz+history mu=0.35",
            Variant::HistoryMuZero => "hertz+history mu=0",
            Variant::TangentialOff => "hertz, tangential off",
            Variant::Surfaces => "hertz+history mu=0.35, surface accounting",
        }
    }
}

pub const OMEGA: f64 = 146.9;
pub const AMPLITUDE: f64 = 0.0015;

/// The box-bed scene as preset text (so it goes through the same validation as any preset).
pub fn box_bed_toml(n: usize) -> String {
    let nx = ((n as f64) / 16.0).sqrt().ceil();
    let w = nx * 0.012;
    let dt = 2.0 * std::f64::consts::PI / OMEGA / 2000.0;
    format!(
        r#"format_version = 1
name = "bench box bed N={n}"
seed = 12345
duration = 1.0
[time_step]
dt = {dt:e}
[contact]
normal = "hertz"
tangential = "history"
[[materials]]
name = "media"
young_modulus = 5e7
poisson_ratio = 0.3
density = 2500.0
restitution = 0.5
friction = 0.35
[[walls]]
type = "box_mesh"
min = [{lo}, {lo}, 0.0]
max = [{hi}, {hi}, 0.25]
cell = 0.03
material = "media"
[fill]
count = {n}
material = "media"
radius = 0.005
region = {{ type = "box", min = [{lo}, {lo}, 0.0], max = [{hi}, {hi}, 0.25] }}
arrangement = "lattice"
lattice_spacing = 0.012
lattice_jitter = 0.0009
[neighbour]
skin = 0.001
[guard]
check_every = 1000
"#,
        lo = -w / 2.0,
        hi = w / 2.0
    )
}

/// The box-bed scene at `n` spheres.
pub fn box_bed(n: usize) -> Result<Scene> {
    Scene::from_toml(&box_bed_toml(n), "bench", std::path::Path::new("."), &[])
}

/// The box bed with five plane walls (floor and four sides, an open top) instead of the meshed box: the
/// scene of the GPU bench (kept from before the GPU engine had mesh walls, so that its figures compare).
/// The spheres cannot tell the two boxes apart except at the mesh's edges and corners.
pub fn box_bed_planes(n: usize) -> Result<Scene> {
    let nx = ((n as f64) / 16.0).sqrt().ceil();
    let h = nx * 0.012 / 2.0;
    box_bed(n)?.edited(|raw| {
        raw.walls = [
            ([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
            ([-h, 0.0, 0.0], [1.0, 0.0, 0.0]),
            ([h, 0.0, 0.0], [-1.0, 0.0, 0.0]),
            ([0.0, -h, 0.0], [0.0, 1.0, 0.0]),
            ([0.0, h, 0.0], [0.0, -1.0, 0.0]),
        ]
        .map(|(point, normal)| RawWall::Plane { point, normal, material: "media".into(), motion: None, on_container: false })
        .into();
        Ok(())
    })
}

/// Times the GPU engine on the plane-walled box bed at `n` spheres: settle, shake, warm-up, timed steps
/// (one result; `threads` is the adapter's business). The adapter is named in the law.
pub fn measure_gpu(n: usize, opts: &BenchOptions) -> Result<(BenchResult, String)> {
    let scene = box_bed_planes(n)?;
    let world = build_world(&scene)?;
    let gpu = |world: crate::world::World| -> Result<Box<dyn crate::step::Stepper>> {
        let bad = |why: String| {
            crate::error::Error::invalid(
                "bench --backend",
                "gpu",
                why,
                "run it where wgpu finds an adapter (Mesa's software one: apt-get install mesa-vulkan-drivers), or with fewer --particles",
            )
        };
        #[cfg(feature = "gpu")]
        return crate::gpu::GpuEngine::new(&scene, world)
            .map(|mut e| {
                if let Some(every) = opts.gpu_sort_every {
                    e.sort_spheres_every(every);
                }
                Box::new(e) as Box<dyn crate::step::Stepper>
            })
            .map_err(|e| bad(e.to_string()));
        #[cfg(not(feature = "gpu"))]
        {
            let _ = world;
            Err(bad("this build has no GPU backend (build with `--features gpu`)".into()))
        }
    };
    let mut s = gpu(world)?;
    s.step_n(opts.settle_steps)?;
    let mut settled = s.world().clone();
    let t0 = settled.time;
    for w in &mut settled.walls {
        w.state.rest_translation = w.state.translation;
        w.state.motion = WallMotion::Sine { amplitude: DVec3::new(0.0, 0.0, AMPLITUDE), omega: OMEGA, phase: -OMEGA * t0 };
    }
    drop(s);
    if opts.gpu_shuffle {
        shuffle_slots(&mut settled, scene.seed);
    }
    let mut s = gpu(settled)?;
    s.step_n(opts.warm_steps)?;
    let before = s.stage_times();
    let start = Instant::now();
    s.step_n(opts.timed_steps)?;
    let wall = start.elapsed().as_secs_f64();
    let after = s.stage_times();
    let stages = [0.0, after.pair_forces - before.pair_forces, 0.0, after.integration - before.integration, after.container - before.container];
    let total: f64 = stages.iter().sum::<f64>().max(1e-12);
    let np = s.world().particles.len();
    Ok((
        BenchResult {
            particles: np,
            threads: 1,
            engines: 1,
            variant: Variant::Friction,
            steps: opts.timed_steps,
            wall_seconds: wall,
            particle_steps_per_second: np as f64 * opts.timed_steps as f64 / wall,
            neighbour_builds: opts.timed_steps,
            pairs_per_particle: s.stats().contacts as f64 / np as f64,
            bytes_per_particle: s.memory().total() as f64 / np as f64,
            memory: s.memory(),
            stage_share: stages.map(|x| x / total),
            host_steal_seconds: None,
            core_round_trip_seconds: None,
        },
        s.backend(),
    ))
}

/// The world's spheres in a seeded random order (Fisher-Yates): their order in memory unrelated to their
/// places, as after long mixing.
fn shuffle_slots(world: &mut crate::world::World, seed: u64) {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut order: Vec<u32> = (0..world.particles.len() as u32).collect();
    for i in (1..order.len()).rev() {
        order.swap(i, rng.random_range(0..=i));
    }
    world.particles.permute(&order, &mut Default::default(), None);
}

/// One timed measurement.
#[derive(Debug, Clone, serde::Serialize)]
pub struct BenchResult {
    pub particles: usize,
    pub threads: usize,
    /// Engines timed at once: 1, or 2 for the pair ceiling (two independent one-thread engines, each on its
    /// own copy of the bed); `particle_steps_per_second` is then the two engines' sum.
    pub engines: usize,
    pub variant: Variant,
    pub steps: u64,
    pub wall_seconds: f64,
    pub particle_steps_per_second: f64,
    pub neighbour_builds: u64,
    pub pairs_per_particle: f64,
    pub bytes_per_particle: f64,
    pub memory: crate::step::MemoryUse,
    /// neighbours, pair contacts, wall contacts + closing kick, integration, container.
    pub stage_share: [f64; 5],
    /// CPU time the host took from this virtual machine during the timed steps, summed over its CPUs [s]
    /// (see [`host_steal_seconds`]; `None` where the system does not say).
    pub host_steal_seconds: Option<f64>,
    /// The machine's core-to-core round trip beside the timed steps [s] (see [`core_round_trip`]): the
    /// mean of one measured just before and one just after them; `None` for one thread or one CPU.
    pub core_round_trip_seconds: Option<f64>,
}

/// The time for one cache line to go from one core to another and back: two threads pass a counter to
/// each other through one atomic word, `ROUND_TRIPS` times (the first, which waits for the second thread to
/// start, not timed), and the mean is returned [s]; `None` on a machine of one CPU. The engine's threads pay
/// about this much for every line of the other thread's spheres they read, and for every barrier, so it
/// sets the cost of a step's boundary exchange; on a shared host it is not fixed (the host may put a
/// machine's two virtual cores on one core complex, or far apart), and it is printed beside each run of
/// more than one thread.
pub fn core_round_trip() -> Option<f64> {
    use std::sync::atomic::{AtomicU64, Ordering};
    const ROUND_TRIPS: u64 = 20_000;
    if std::thread::available_parallelism().map_or(1, |c| c.get()) < 2 {
        return None;
    }
    // a line of its own (128 B: the adjacent-line prefetcher fetches lines in pairs)
    #[repr(align(128))]
    struct Line(AtomicU64);
    let line = Line(AtomicU64::new(0));
    let wait_for = |value: u64| {
        let mut spins = 0u32;
        while line.0.load(Ordering::Acquire) != value {
            // spinning, then yielding: should the scheduler put both threads on one core, each pass
            // would otherwise wait out the other's whole time slice
            if spins < 1 << 12 {
                spins += 1;
                std::hint::spin_loop();
            } else {
                std::thread::yield_now();
            }
        }
    };
    std::thread::scope(|scope| {
        // the other thread answers each odd count with the next even one
        scope.spawn(|| {
            for k in 0..=ROUND_TRIPS {
                wait_for(2 * k + 1);
                line.0.store(2 * k + 2, Ordering::Release);
            }
        });
        let mut start = Instant::now();
        for k in 0..=ROUND_TRIPS {
            if k == 1 {
                start = Instant::now();
            }
            line.0.store(2 * k + 1, Ordering::Release);
            wait_for(2 * k + 2);
        }
        Some(start.elapsed().as_secs_f64() / ROUND_TRIPS as f64)
    })
}

/// The CPU time the hypervisor has given other guests while this machine's virtual CPUs were ready to run
/// ("steal", the eighth figure of the `cpu` line of Linux's /proc/stat), summed over the CPUs, in seconds
/// since boot; `None` off Linux or where the line has no such figure. Its unit is USER_HZ, 100 per second
/// in Linux's ABI on x86 and ARM whatever the kernel's own tick (proc(5)). A timed run of two threads that
/// meet at barriers every step waits for whichever of its CPUs the host took, so the steal over a run is
/// printed beside its rate: on a shared host it tells a slow run of the engine from a run the host slowed.
pub fn host_steal_seconds() -> Option<f64> {
    const USER_HZ: f64 = 100.0;
    let stat = std::fs::read_to_string("/proc/stat").ok()?;
    let line = stat.lines().next()?;
    let mut fields = line.split_whitespace();
    (fields.next()? == "cpu").then_some(())?;
    fields.nth(7)?.parse::<f64>().ok().map(|ticks| ticks / USER_HZ)
}

/// The machine's CPUs as /proc/stat counts them (its `cpuN` lines): those the steal is summed over, which
/// a process pinned to fewer (`taskset`) does not see in `available_parallelism`.
fn machine_cpus() -> Option<usize> {
    let stat = std::fs::read_to_string("/proc/stat").ok()?;
    let n = stat.lines().filter(|l| l.strip_prefix("cpu").is_some_and(|r| r.starts_with(|c: char| c.is_ascii_digit()))).count();
    (n > 0).then_some(n)
}

/// A preset with its media count set to `n`, filled as a dense jittered lattice (spacing 2.2 r) from the
/// bowl's floor up to the height that holds them, so that a bench starts from a packed bed whatever `n`.
pub fn bowl_scene(path: &std::path::Path, n: usize) -> Result<Scene> {
    let base = Scene::load(path, &[])?;
    let fill = base.fill.ok_or_else(|| {
        crate::error::Error::invalid(
            "bench --scene",
            path.display(),
            "the scene has no [fill]",
            "time a preset with a [fill] (presets/bowl-small.toml, presets/paper-table1.toml)",
        )
    })?;
    let crate::scene::FillRegion::Bowl { wall, .. } = fill.region else {
        return Err(crate::error::Error::invalid(
            "bench --scene",
            path.display(),
            "its fill region is not a bowl",
            "time a bowl preset (fill.region.type = \"bowl\")",
        ));
    };
    let Some(crate::geometry::WallShape::Bowl(b)) = base.walls.get(wall).map(|w| &w.shape) else {
        return Err(crate::error::Error::invalid("bench --scene", path.display(), "its fill wall is not an analytic bowl", "time a bowl preset"));
    };
    let a = 2.2 * fill.radius_max;
    // sites per layer: the annulus between the walls, less a sphere radius at each side
    let per_layer = std::f64::consts::PI * ((b.outer_radius - fill.radius_max).powi(2) - (b.inner_radius + fill.radius_max).powi(2)) / (a * a);
    let layers = (n as f64 / per_layer.max(1.0)).ceil() + 3.0;
    let z_max = b.floor_z + layers * a;
    let set =
        [format!("fill.count={n}"), "fill.arrangement=\"lattice\"".to_string(), format!("fill.lattice_spacing={a}"), format!("fill.region.z_max={z_max}")];
    Scene::load(path, &set)
}

/// Times a bowl preset at `n` media: fill, settle for `settle_steps` (drive off), start the drive, then
/// as [`measure`] for each thread count.
pub fn measure_scene(path: &std::path::Path, n: usize, opts: &BenchOptions) -> Result<Vec<BenchResult>> {
    let scene = bowl_scene(path, n)?;
    let world = build_world(&scene)?;
    let mut s = build_stepper(&scene, world, *opts.threads.iter().max().unwrap_or(&1));
    s.step_n(opts.settle_steps)?;
    let t = s.world().time;
    s.machine_mut().start_spin(t);
    let settled = s.world().clone();
    // the settling engine's idle workers would wake beside the timed runs
    drop(s);
    // a scene with accounted surfaces is timed with the accounting off and on (the same trajectories)
    let mut unaccounted = scene.clone();
    unaccounted.output.surfaces = false;
    let mut variants = vec![(Variant::Friction, unaccounted)];
    if scene.output.surfaces {
        variants.push((Variant::Surfaces, scene));
    }
    time_variants(&variants, settled, opts)
}

/// Settles the bed, then times the shaken bed for every variant and thread count, from the same settled
/// state.
pub fn measure(n: usize, opts: &BenchOptions) -> Result<Vec<BenchResult>> {
    let scene = box_bed(n)?;
    let world = build_world(&scene)?;
    let settle_threads = *opts.threads.iter().max().unwrap_or(&1);
    let mut s = build_stepper(&scene, world, settle_threads);
    s.step_n(opts.settle_steps)?;
    let mut settled = s.world().clone();
    // the settling engine's idle workers would wake beside the timed runs
    drop(s);
    let t0 = settled.time;
    for w in &mut settled.walls {
        w.state.rest_translation = w.state.translation;
        w.state.motion = WallMotion::Sine { amplitude: DVec3::new(0.0, 0.0, AMPLITUDE), omega: OMEGA, phase: -OMEGA * t0 };
    }
    let mut variants = vec![(Variant::Friction, scene.clone())];
    if opts.frictionless {
        let mu0 = scene.edited(|raw| {
            raw.materials[0].friction = 0.0;
            Ok(())
        })?;
        variants.push((Variant::HistoryMuZero, mu0));
        let mut off = scene.clone();
        off.contact.tangential = TangentialKind::Off;
        variants.push((Variant::TangentialOff, off));
    }
    time_variants(&variants, settled, opts)
}

/// Times every (variant, threads) from the same state.
fn time_variants(variants: &[(Variant, Scene)], settled: crate::world::World, opts: &BenchOptions) -> Result<Vec<BenchResult>> {
    // every (variant, threads) timed `repeats` times, interleaved so that a slow spell of a shared machine
    // hits all of them alike; the median run is kept
    let mut runs: Vec<Vec<BenchResult>> = vec![Vec::new(); variants.len() * opts.threads.len() + usize::from(opts.pair_ceiling)];
    for _ in 0..opts.repeats.max(1) {
        if opts.pair_ceiling {
            let (variant, sc) = &variants[0];
            let r = time_pair_ceiling(sc, &settled, *variant, opts)?;
            runs.last_mut().expect("a slot for the pair ceiling").push(r);
        }
        for (v, (variant, sc)) in variants.iter().enumerate() {
            for (t, &threads) in opts.threads.iter().enumerate() {
                runs[v * opts.threads.len() + t].push(timed_run(sc, &settled, *variant, threads, opts, None)?);
            }
        }
    }
    let out = runs
        .into_iter()
        .map(|mut r| {
            r.sort_by(|a, b| a.wall_seconds.total_cmp(&b.wall_seconds));
            r.swap_remove(r.len() / 2)
        })
        .collect();
    Ok(out)
}

/// One engine on `threads` from the settled bed: `warm_steps` untimed, then `timed_steps` timed; with
/// `start_line`, the timed steps start when every engine sharing it has warmed up.
fn timed_run(
    sc: &Scene,
    settled: &crate::world::World,
    variant: Variant,
    threads: usize,
    opts: &BenchOptions,
    start_line: Option<&std::sync::Barrier>,
) -> Result<BenchResult> {
    let mut s = build_stepper(sc, settled.clone(), threads);
    s.record_surfaces(sc.output.surfaces);
    let warm = s.step_n(opts.warm_steps);
    if let Some(b) = start_line {
        // at the barrier even after an error, so that no other engine is left waiting there
        b.wait();
    }
    warm?;
    let before = s.stage_times();
    let builds = s.neighbour_builds();
    let round_trip = |threads: usize| if threads > 1 { core_round_trip() } else { None };
    let trip = round_trip(threads);
    let steal = host_steal_seconds();
    let start = Instant::now();
    s.step_n(opts.timed_steps)?;
    let wall = start.elapsed().as_secs_f64();
    let steal = steal.zip(host_steal_seconds()).map(|(a, b)| b - a);
    let trip = trip.zip(round_trip(threads)).map(|(a, b)| 0.5 * (a + b));
    let after = s.stage_times();
    let stages = [
        after.neighbours - before.neighbours,
        after.pair_forces - before.pair_forces,
        after.walls_and_kick - before.walls_and_kick,
        after.integration - before.integration,
        after.container - before.container,
    ];
    let total: f64 = stages.iter().sum::<f64>().max(1e-12);
    let np = s.world().particles.len();
    Ok(BenchResult {
        particles: np,
        threads,
        engines: 1,
        variant,
        steps: opts.timed_steps,
        wall_seconds: wall,
        particle_steps_per_second: np as f64 * opts.timed_steps as f64 / wall,
        neighbour_builds: s.neighbour_builds() - builds,
        pairs_per_particle: s.neighbour_pairs() as f64 / np as f64,
        bytes_per_particle: s.memory().total() as f64 / np as f64,
        memory: s.memory(),
        stage_share: stages.map(|x| x / total),
        host_steal_seconds: steal,
        core_round_trip_seconds: trip,
    })
}

/// The pair ceiling: two one-thread engines, each stepping its own copy of the settled bed, timed over the
/// same steps at once (started together at a barrier). Nothing is shared between them, so the ratio of
/// their summed throughput to one engine alone is what this machine gives two threads that never
/// synchronise or exchange data: on a dedicated two-core machine about 2; lower where the two cores
/// share a power or memory budget. Set beside the 2 / 1 thread ratio, it separates what the engine's
/// two threads lose to each other (the neighbour domains' boundary, the per-step barriers) from what
/// the machine takes from any two threads.
fn time_pair_ceiling(sc: &Scene, settled: &crate::world::World, variant: Variant, opts: &BenchOptions) -> Result<BenchResult> {
    let start_line = std::sync::Barrier::new(2);
    let one = || timed_run(sc, settled, variant, 1, opts, Some(&start_line));
    // before and after, not beside: the ping-pong needs both cores
    let trip = core_round_trip();
    let (a, b) = std::thread::scope(|scope| {
        let other = scope.spawn(one);
        let a = one();
        (a, other.join().expect("the second engine of the pair ceiling panicked"))
    });
    let (a, b) = (a?, b?);
    let trip = trip.zip(core_round_trip()).map(|(a, b)| 0.5 * (a + b));
    Ok(BenchResult {
        engines: 2,
        wall_seconds: a.wall_seconds.max(b.wall_seconds),
        particle_steps_per_second: a.particle_steps_per_second + b.particle_steps_per_second,
        // the machine's steal over the two engines' common steps: each saw the whole machine's
        host_steal_seconds: a.host_steal_seconds.zip(b.host_steal_seconds).map(|(x, y)| x.max(y)),
        core_round_trip_seconds: trip,
        ..a
    })
}

/// What the host did beside a run: ` core_round_trip_ns=X` where measured (more than one thread), and
/// ` host_steal_ms=Y (Z% of the machine's CPU time)` where the system says.
fn host_text(r: &BenchResult) -> String {
    let cpus = machine_cpus().unwrap_or(1) as f64;
    let trip = r.core_round_trip_seconds.map_or(String::new(), |t| format!(" core_round_trip_ns={:.0}", 1e9 * t));
    let steal = r
        .host_steal_seconds
        .map_or(String::new(), |s| format!(" host_steal_ms={:.0} ({:.1}% of the machine's CPU time)", 1e3 * s, 100.0 * s / (r.wall_seconds * cpus)));
    trip + &steal
}

/// Runs the benchmark and prints its figures and the ratios measured in this one run.
pub fn run(opts: &BenchOptions) -> Result<()> {
    if opts.backend == super::Backend::Auto {
        return Err(crate::error::Error::invalid("bench --backend", "auto", "a benchmark times one named engine", "give --backend cpu or --backend gpu"));
    }
    if opts.backend != super::Backend::Gpu && (opts.gpu_sort_every.is_some() || opts.gpu_shuffle) {
        return Err(crate::error::Error::invalid(
            "bench --sort-every / --shuffle",
            "given",
            "they set the GPU engine's order of the spheres in memory; the CPU engine sorts at every neighbour rebuild",
            "add --backend gpu, or leave them out",
        ));
    }
    if opts.backend == super::Backend::Gpu {
        for &n in &opts.particles {
            let (r, adapter) = measure_gpu(n, opts)?;
            let per = |b: usize| b as f64 / r.particles as f64;
            let dt = box_bed_planes(n)?.time_step.dt;
            println!(
                "bench box-bed-planes backend={adapter} N={} law=\"{}\" sort_every={} shuffled={} dt_s={dt:.4e} steps={} wall_s={:.3} particle_steps_per_s={:.3e} contacts_per_particle={:.2} gpu_bytes_per_particle={:.0} (state {:.0}, grid {:.0}, scratch {:.0}, contact history {:.0}) host time: gpu steps {:.0}% copies back {:.0}% container {:.0}%",
                r.particles,
                r.variant.name(),
                opts.gpu_sort_every.map_or("default".to_string(), |k| k.to_string()),
                opts.gpu_shuffle,
                r.steps,
                r.wall_seconds,
                r.particle_steps_per_second,
                r.pairs_per_particle,
                r.bytes_per_particle,
                per(r.memory.particle_state),
                per(r.memory.neighbour_list),
                per(r.memory.scratch),
                per(r.memory.contact_history),
                100.0 * r.stage_share[1],
                100.0 * r.stage_share[3],
                100.0 * r.stage_share[4]
            );
        }
        return Ok(());
    }
    for &n in &opts.particles {
        let (results, what) = match &opts.scene {
            Some(p) => (measure_scene(p, n, opts)?, format!("scene={}", p.display())),
            None => (measure(n, opts)?, "box-bed".to_string()),
        };
        for r in results.iter().filter(|r| r.engines == 1) {
            let per = |b: usize| b as f64 / r.particles as f64;
            println!(
                "bench {what} N={} threads={} law=\"{}\" steps={} wall_s={:.3} particle_steps_per_s={:.3e} per_thread={:.3e}{} neigh_builds={} listed_pairs_per_particle={:.2} bytes_per_particle={:.0} (state {:.0}, neighbours {:.0}, scratch {:.0}, contact history {:.0}) stages: neighbours {:.0}% pair contacts {:.0}% wall contacts+kick {:.0}% integration {:.0}% container {:.0}% output 0% (none written)",
                r.particles,
                r.threads,
                r.variant.name(),
                r.steps,
                r.wall_seconds,
                r.particle_steps_per_second,
                r.particle_steps_per_second / r.threads as f64,
                host_text(r),
                r.neighbour_builds,
                r.pairs_per_particle,
                r.bytes_per_particle,
                per(r.memory.particle_state),
                per(r.memory.neighbour_list),
                per(r.memory.scratch),
                per(r.memory.contact_history),
                100.0 * r.stage_share[0],
                100.0 * r.stage_share[1],
                100.0 * r.stage_share[2],
                100.0 * r.stage_share[3],
                100.0 * r.stage_share[4]
            );
        }
        let find = |v: Variant, t: usize| results.iter().find(|r| r.variant == v && r.threads == t && r.engines == 1);
        let rate = |r: &BenchResult| r.particle_steps_per_second;
        if let (Some(a), Some(b)) = (find(Variant::Friction, 1), find(Variant::Friction, 2)) {
            println!("ratio {what} N={n}: 2 threads / 1 thread (friction) = {:.2}", rate(b) / rate(a));
        }
        if let Some(c) = results.iter().find(|r| r.engines == 2) {
            println!(
                "bench {what} N={} pair-ceiling: two independent 1-thread engines at once, law=\"{}\" steps={} wall_s={:.3} particle_steps_per_s={:.3e} (summed){}",
                c.particles,
                c.variant.name(),
                c.steps,
                c.wall_seconds,
                rate(c),
                host_text(c)
            );
            if let Some(a) = find(c.variant, 1) {
                println!("ratio {what} N={n}: pair ceiling / 1 thread = {:.2} (what this machine gives two threads that share nothing)", rate(c) / rate(a));
            }
            if let Some(b) = find(c.variant, 2) {
                println!("ratio {what} N={n}: 2 threads / pair ceiling = {:.2} (the engine's two-thread efficiency on this machine)", rate(b) / rate(c));
            }
        }
        for t in [1, 2] {
            if let (Some(a), Some(b)) = (find(Variant::HistoryMuZero, t), find(Variant::TangentialOff, t)) {
                println!(
                    "ratio {what} N={n}: tangential off / history with mu=0, same trajectories ({t} thread{}) = {:.2}",
                    if t > 1 { "s" } else { "" },
                    rate(b) / rate(a)
                );
            }
            if let (Some(a), Some(b)) = (find(Variant::Friction, t), find(Variant::TangentialOff, t)) {
                println!(
                    "ratio {what} N={n}: frictionless (tangential off) / friction mu=0.35 ({t} thread{}) = {:.2}",
                    if t > 1 { "s" } else { "" },
                    rate(b) / rate(a)
                );
            }
        }
    }
    Ok(())
}

/// `vibrobowl bench --slider`: a slider's change of operating point in the app, timed both ways, `repeats`
/// times each, interleaved, medians printed: the preset read again (its text read and parsed, its mesh
/// files read: how the app changed it before) and the scene's stored schema edited (how it does now). Both
/// give the same scene (the same time step, checked).
pub fn slider(path: &std::path::Path, repeats: usize) -> Result<()> {
    let scene = Scene::load(path, &[])?;
    let origin = path.display().to_string();
    let dir = path.parent().unwrap_or(std::path::Path::new(""));
    let first = crate::scene::OperatingPoint::of(&scene);
    let (mut reread, mut stored) = (Vec::new(), Vec::new());
    for k in 0..repeats.max(1) {
        let op = crate::scene::OperatingPoint { phase_deg: first.phase_deg.map(|p| p + 1.0 + k as f64), friction_media: first.friction_media + 0.01, ..first };
        let t = Instant::now();
        let text = crate::io::read_text(path)?;
        let a = Scene::from_toml_edited(&text, &origin, dir, &[], |raw| op.apply(raw))?;
        reread.push(t.elapsed().as_secs_f64());
        let t = Instant::now();
        let b = scene.with_operating_point(&op)?;
        stored.push(t.elapsed().as_secs_f64());
        if a.time_step.dt != b.time_step.dt || a.pairs.get(0, 0).friction != b.pairs.get(0, 0).friction {
            return Err(crate::error::Error::invalid("bench --slider", origin, "the two ways gave different scenes", "report this with the scene"));
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (r, s) = (median(&mut reread), median(&mut stored));
    println!(
        "bench slider scene={origin} repeats={} preset_reread_ms={:.3} stored_schema_ms={:.3} ratio={:.1} mesh_file_reads={}",
        reread.len(),
        r * 1e3,
        s * 1e3,
        r / s,
        scene.mesh_file_reads()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Linux's /proc/stat has had the steal figure since 2.6.11 (proc(5)); a count of CPU time since boot
    /// never decreases.
    #[cfg(target_os = "linux")]
    #[test]
    fn host_steal_is_read_and_never_decreases() {
        let a = host_steal_seconds().expect("a steal figure in /proc/stat");
        let b = host_steal_seconds().expect("a steal figure in /proc/stat");
        assert!(a >= 0.0 && b >= a, "{a} then {b}");
    }

    /// A cache line's round trip between two cores is tens to hundreds of nanoseconds on any machine of
    /// this century (here 70-90 ns near, ~450 ns far, docs/performance.md); far below a millisecond even where
    /// the two threads share one core and hand over by yielding.
    #[test]
    fn core_round_trip_is_a_plausible_time() {
        match core_round_trip() {
            Some(t) => assert!(t > 1e-9 && t < 1e-3, "{t} s"),
            None => assert_eq!(std::thread::available_parallelism().map_or(1, |c| c.get()), 1),
        }
    }
}
