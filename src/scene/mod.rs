//! Scenes: the TOML preset schema ([`raw`]), `--set` overrides, and validation into a [`Scene`] whose
//! values are all checked, in SI units, with the derived time step.
//!
//! Every error names the key path (`materials[0].poisson_ratio`), the value, the problem and the fix.

mod build;
mod fill;
mod fill_spec;
mod machine_spec;
mod materials;
mod operating;
mod overrides;
pub mod raw;
pub mod reference;
mod resolved;
mod time_step;
mod walls;
use fill_spec::fill_spec;
use materials::{contact_spec, materials_and_pairs};
pub use overrides::apply_override;
use time_step::time_step;
mod workpiece;
pub use build::build_world;
pub use operating::OperatingPoint;
pub use resolved::differences;

use crate::contact::material::{Material, PairOverride, PairTable};
use crate::diagnostics;
use crate::error::{Error, Result};
use crate::geometry::{MAX_COORDINATE, Wall, WallShape};
use crate::machine::Machine;
use crate::world::ParticleInit;
use glam::DVec3;
use raw::*;
use std::path::Path;
use std::sync::Arc;

/// The preset format this build reads.
pub const FORMAT_VERSION: u32 = 1;

/// The most triangles a `box_mesh` wall may be cut into (about 200 MB of mesh, grid and accounts).
pub const MAX_BOX_TRIANGLES: f64 = 2e6;

/// Normal contact law as chosen by the scene.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub enum NormalSpec {
    Hertz,
    Linear { stiffness: f64 },
    Tabular { points: Vec<[f64; 2]> },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum TangentialKind {
    Off,
    /// LIGGGHTS' `tangential_model_history`: the spring alone capped at mu |F_n|.
    History,
    /// The spring and the dashpot together capped at mu max(F_n, 0) ([`crate::contact::CoulombCapped`]).
    Coulomb {
        damped: bool,
    },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum RollingKind {
    Off,
    Cdt,
    Epsd,
}

#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ContactSpec {
    pub normal: NormalSpec,
    pub tangential: TangentialKind,
    pub rolling: RollingKind,
    /// See [`crate::contact::ContactLaw::attractive`]. Default true.
    pub attractive: bool,
    /// EPSD rolling damping ratio (Ai et al. 2011), default 0.3.
    pub rolling_damping: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum Integrator {
    /// Velocity Verlet (LIGGGHTS nve/sphere): second order, symplectic for conservative forces.
    VelocityVerlet,
    /// Symplectic (semi-implicit) Euler: first order, one force evaluation per step like Verlet.
    SymplecticEuler,
}

/// The time step and the times it was derived from.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct TimeStep {
    pub dt: f64,
    pub auto: bool,
    pub integrator: Integrator,
    /// Smallest Rayleigh time of the particles [s].
    pub rayleigh_time: f64,
    /// Shortest contact duration at the expected impact speed [s].
    pub contact_time: f64,
    pub impact_speed: f64,
    pub rayleigh_fraction: f64,
    pub hertz_fraction: f64,
    /// The largest dt accepted without `allow_unstable`: min(0.2 t_R, t_c / 10).
    pub limit: f64,
    pub allow_unstable: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub enum FillRegion {
    Box { min: DVec3, max: DVec3 },
    Bowl { wall: usize, z_max: f64 },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum Arrangement {
    /// Random sequential insertion without overlap (loose, ~30 % solid fraction at most).
    Random,
    /// Jittered simple-cubic lattice (dense start, as the LIGGGHTS bench does).
    Lattice,
}

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct FillSpec {
    pub count: usize,
    pub material: u16,
    pub radius_min: f64,
    pub radius_max: f64,
    pub region: FillRegion,
    pub arrangement: Arrangement,
    pub lattice_spacing: f64,
    pub lattice_jitter: f64,
    /// Longest settling time [s]; 0: none.
    pub settle_time: f64,
    pub settle_rms_speed: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct OutputSpec {
    pub particles_every: Option<f64>,
    pub timeseries_every: f64,
    /// Surface accounting ([`crate::surface`]) during the spin.
    pub surfaces: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct GuardSpec {
    /// Largest overlap / radius before the run is stopped as blown up.
    pub max_overlap_ratio: f64,
    /// Largest particle speed [m/s] (a bound on each particle's kinetic energy).
    pub max_speed: f64,
    /// Steps between checks (a blow-up is caught within this many steps).
    pub check_every: u64,
}

/// Where a scene was read from: the preset and the `--set` assignments applied to it, in order.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct SceneOrigin {
    pub preset: String,
    pub set: Vec<String>,
}

/// A validated scene.
#[derive(Debug, Clone)]
pub struct Scene {
    pub name: String,
    pub seed: u64,
    pub gravity: DVec3,
    pub duration: f64,
    pub materials: Vec<Material>,
    pub pairs: PairTable,
    pub contact: ContactSpec,
    pub time_step: TimeStep,
    pub walls: Vec<Wall>,
    pub particles: Vec<ParticleInit>,
    pub fill: Option<FillSpec>,
    pub skin: f64,
    pub output: OutputSpec,
    pub guard: GuardSpec,
    /// How the bowl moves (its container, supports and drive).
    pub machine: Machine,
    /// Free parts at their placed pose, at rest.
    pub bodies: Vec<crate::world::body::FreeBody>,
    pub origin: SceneOrigin,
    /// The schema values it was validated from, for typed edits ([`Scene::edited`]).
    preset: Arc<Preset>,
}

/// A scene's schema values (after `--set`) and the folder its relative paths start from.
#[derive(Debug)]
struct Preset {
    raw: RawScene,
    /// The folder relative paths start from, and the mesh files read from it.
    files: Arc<walls::MeshFiles>,
}

impl Scene {
    /// Reads and validates a preset file, applying `--set key.path=value` overrides first.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Scene> {
        let text = crate::io::read_text(path)?;
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Scene::from_toml(&text, &path.display().to_string(), &dir, overrides)
    }

    /// Parses and validates preset text; `base_dir` resolves relative mesh paths.
    pub fn from_toml(text: &str, origin: &str, base_dir: &Path, overrides: &[String]) -> Result<Scene> {
        Scene::from_toml_edited(text, origin, base_dir, overrides, |_| Ok(()))
    }

    /// [`Scene::from_toml`] with typed edits of the schema values before the one validation (a preset
    /// at another operating point, read and checked once).
    pub fn from_toml_edited(text: &str, origin: &str, base_dir: &Path, overrides: &[String], edit: impl FnOnce(&mut RawScene) -> Result<()>) -> Result<Scene> {
        let mut table: toml::Table = toml::from_str(text).map_err(|e| Error::Toml { origin: origin.to_string(), message: e.to_string() })?;
        for o in overrides {
            apply_override(&mut table, o)?;
        }
        let mut raw: RawScene = serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
            let key = match e.path().to_string() {
                p if p == "." || p.is_empty() => "(top level)".to_string(),
                p => p,
            };
            let inner = e.into_inner();
            Error::invalid(key, "(as written)", inner.to_string(), "use the keys and value types of docs/scene-reference.md (presets/ has examples)")
        })?;

        edit(&mut raw)?;
        let mut scene = Scene::from_raw(raw, base_dir)?;
        scene.origin = SceneOrigin { preset: origin.to_string(), set: overrides.to_vec() };
        Ok(scene)
    }

    /// The scene with typed edits of its schema values, validated afresh (every check and derived value,
    /// the time step included, as for a preset); the provenance stays this scene's. The program's way to
    /// change a scene (sliders, studies, benches); `--set` is the command line's.
    pub fn edited(&self, edit: impl FnOnce(&mut RawScene) -> Result<()>) -> Result<Scene> {
        let mut raw = self.preset.raw.clone();
        edit(&mut raw)?;
        let mut scene = Scene::validate(raw, self.preset.files.clone())?;
        scene.origin = self.origin.clone();
        Ok(scene)
    }

    /// The scene at another operating point (see [`OperatingPoint::apply`]).
    pub fn with_operating_point(&self, op: &OperatingPoint) -> Result<Scene> {
        self.edited(|raw| op.apply(raw))
    }

    /// Validates the raw schema.
    pub fn from_raw(raw: RawScene, base_dir: &Path) -> Result<Scene> {
        Scene::validate(raw, Arc::new(walls::MeshFiles::new(base_dir)))
    }

    /// How many mesh files this scene and the scenes it was edited from have read from disk.
    pub fn mesh_file_reads(&self) -> usize {
        self.preset.files.reads()
    }

    fn validate(raw: RawScene, files: Arc<walls::MeshFiles>) -> Result<Scene> {
        let preset = Arc::new(Preset { raw: raw.clone(), files: files.clone() });
        if raw.format_version != FORMAT_VERSION {
            return Err(Error::invalid(
                "format_version",
                raw.format_version,
                format!("this build reads format version {FORMAT_VERSION}"),
                format!("set format_version = {FORMAT_VERSION} and check the preset against presets/"),
            ));
        }
        let gravity = match raw.gravity {
            Some(g) => vec3("gravity", g)?,
            None => DVec3::new(0.0, 0.0, -9.81),
        };
        let duration = positive("duration", raw.duration, "a simulated time in seconds, e.g. 0.5")?;

        let (materials, pairs) = materials_and_pairs(&raw)?;
        let material_id = |key: &str, name: &str| material_id(&materials, key, name);

        let contact = contact_spec(&raw.contact)?;

        // explicit particles
        let mut particles = Vec::new();
        for (k, p) in raw.particles.iter().enumerate() {
            let key = |f: &str| format!("particles[{k}].{f}");
            let material = material_id(&key("material"), &p.material)?;
            // a finite but absurd position would size the neighbour grid to nothing useful (and hang it)
            if p.position.iter().any(|x| x.abs() > MAX_COORDINATE) {
                return Err(Error::invalid(
                    key("position"),
                    format!("{:?}", p.position),
                    format!("a coordinate is beyond {MAX_COORDINATE:e} m of the origin"),
                    "give positions in metres near the machine (a bowl is well under 10 m across)",
                ));
            }
            particles.push(ParticleInit {
                pos: vec3(&key("position"), p.position)?,
                vel: vec3(&key("velocity"), p.velocity)?,
                omega: vec3(&key("angular_velocity"), p.angular_velocity)?,
                radius: positive(&key("radius"), p.radius, "a radius in m, e.g. 0.005")?,
                density: materials[material as usize].density,
                material,
            });
        }
        if let Some((a, b)) = first_overlap(&particles) {
            let (p, q) = (&particles[a], &particles[b]);
            return Err(Error::invalid(
                format!("particles[{b}].position"),
                format!("{:?}", q.pos.to_array()),
                format!("overlaps particles[{a}] (centres {:.4e} m apart, radii sum {:.4e} m)", (p.pos - q.pos).length(), p.radius + q.radius),
                "move the particles apart so that no two overlap at the start",
            ));
        }

        let fill = fill_spec(&raw, &materials)?;
        let r_min = particles.iter().map(|p| p.radius).chain(fill.iter().map(|f| f.radius_min)).fold(f64::INFINITY, f64::min);
        let r_max = particles.iter().map(|p| p.radius).chain(fill.iter().map(|f| f.radius_max)).fold(0.0, f64::max);
        let r_min = if r_min.is_finite() { r_min } else { 0.005 };
        let r_max = if r_max > 0.0 { r_max } else { 0.005 };

        let (mut walls, mut carried) = walls::container_walls(&raw, &files, r_max, &materials)?;

        // fixtured parts ride on the container with the walls it carries (or stand still with a fixed bowl)
        let mut bodies = Vec::new();
        let density = |m: u16| materials[m as usize].density;
        for part in workpiece::build(&raw.workpieces, &files, r_max, &walls, &material_id, &density)? {
            match part.body {
                Some(_) if bodies.len() == crate::world::body::MAX_FREE_PARTS => {
                    let most = crate::world::body::MAX_FREE_PARTS;
                    return Err(Error::invalid(
                        "workpieces",
                        raw.workpieces.len(),
                        format!("more than {most} free parts"),
                        format!("use at most {most} free parts (fixture the others)"),
                    ));
                }
                Some(mut b) => {
                    b.wall = walls.len();
                    bodies.push(b);
                }
                None if !carried.is_empty() => carried.push(walls.len()),
                None => {}
            }
            walls.push(part.wall);
        }

        let machine = machine_spec::build(raw.container.as_ref(), raw.drive.as_ref(), carried, gravity)?;
        check_fit(&particles, fill.as_ref(), &walls)?;
        let empty_machine_ok = matches!(machine, Machine::Dynamic { .. });
        if particles.is_empty() && fill.is_none() && !empty_machine_ok {
            return Err(Error::invalid("particles", "[]", "the scene has no particles", "add [[particles]] entries or a [fill] table"));
        }

        let time_step = time_step(&raw.time_step, &materials, &pairs, &contact, &particles, fill.as_ref(), &walls, &machine, r_min)?;
        let dt = time_step.dt;

        let skin = match raw.neighbour.skin {
            Some(s) => positive("neighbour.skin", s, "a skin distance in m, e.g. 0.1 x the sphere diameter")?,
            None => 0.2 * r_max,
        };
        let output = OutputSpec {
            particles_every: raw.output.particles_every.map(|x| positive("output.particles_every", x, "an interval in s")).transpose()?,
            // default: 200 rows a run, and at least 20 a shaft period so that period averages and the
            // harmonic fit of the container's motion have samples to work with
            timeseries_every: positive(
                "output.timeseries_every",
                raw.output.timeseries_every.unwrap_or_else(|| {
                    let base = duration / 200.0;
                    machine.omega().map(|w| base.min(std::f64::consts::TAU / w.abs() / 20.0)).unwrap_or(base)
                }),
                "an interval in s",
            )?,
            surfaces: raw.output.surfaces.unwrap_or(!raw.workpieces.is_empty()),
        };
        let g = &raw.guard;
        let guard = GuardSpec {
            // 0.5: half the radius is far past Hertz theory (valid to a few %), yet very soft media under
            // load reach it honestly (the stability study: E = 1e5 Pa in a 400-sphere bed reached 0.31 R,
            // which tripped the former 0.3); a blow-up trips the speed guard first (dt at 20x and 50x the
            // limit in the study)
            max_overlap_ratio: positive("guard.max_overlap_ratio", g.max_overlap_ratio.unwrap_or(0.5), "a fraction of the radius, e.g. 0.5")?,
            max_speed: positive("guard.max_speed", g.max_speed.unwrap_or(100.0), "a speed in m/s")?,
            check_every: g.check_every.unwrap_or(10).max(1),
        };
        let steps = duration / dt;
        if steps > 1e12 {
            return Err(Error::invalid(
                "duration",
                duration,
                format!("would take {steps:.2e} steps of {dt:.2e} s"),
                "shorten duration or enlarge the time step",
            ));
        }
        let scene = Scene {
            name: raw.name.unwrap_or_else(|| "unnamed".into()),
            seed: raw.seed,
            gravity,
            duration,
            materials,
            pairs,
            contact,
            time_step,
            walls,
            particles,
            fill,
            skin,
            output,
            guard,
            machine,
            bodies,
            origin: SceneOrigin::default(),
            preset,
        };
        const MEMORY_LIMIT: usize = 16 << 30;
        if scene.memory_estimate() > MEMORY_LIMIT {
            return Err(Error::invalid(
                "fill.count",
                scene.particle_count(),
                format!(
                    "the run would need about {:.0} GiB of memory (limit {} GiB)",
                    scene.memory_estimate() as f64 / (1u64 << 30) as f64,
                    MEMORY_LIMIT >> 30
                ),
                "use fewer particles",
            ));
        }
        Ok(scene)
    }

    /// What each wall is for the surface accounts: name, kind, triangle areas (none for an unbounded
    /// analytic wall) and its material's wear constants.
    pub fn surface_infos(&self) -> Vec<crate::surface::SurfaceInfo> {
        self.walls
            .iter()
            .map(|w| crate::surface::SurfaceInfo {
                name: w.name.clone(),
                kind: w.kind.to_string(),
                cell_areas: match &w.shape {
                    WallShape::Mesh(m) => Some((0..m.triangles.len()).map(|t| m.triangle_area(t)).collect()),
                    _ => None,
                },
                wear: self.materials[w.material as usize].wear,
            })
            .collect()
    }

    /// Largest number of particles the scene will have.
    pub fn particle_count(&self) -> usize {
        self.particles.len() + self.fill.map(|f| f.count).unwrap_or(0)
    }

    /// Memory the engine will take, roughly [bytes]: per-particle arrays plus ~8 listed pairs a particle.
    pub fn memory_estimate(&self) -> usize {
        // a contact's history [bytes]: the tangential spring (24), EPSD's rolling and twisting torques (32)
        let history = match (self.contact.tangential, self.contact.rolling) {
            (TangentialKind::Off, _) => 0,
            (_, RollingKind::Epsd) => 56,
            _ => 24,
        };
        // wall-contact histories (two lists) are kept only for spheres touching a wall: about one each at most
        let per_particle = 11 * 8 * 3 + 8 * 8 + 2 + if self.walls.is_empty() || history == 0 { 0 } else { 2 * (16 + history) };
        let per_pair = 4 + 4 + 4 + history + 72;
        self.particle_count() * (per_particle + 8 * per_pair)
    }

    /// What `vibrobowl check` prints.
    pub fn report(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let t = &self.time_step;
        let _ = writeln!(s, "scene: {}", self.name);
        let _ = writeln!(
            s,
            "particles: {} ({} explicit{})",
            self.particle_count(),
            self.particles.len(),
            self.fill.map(|f| format!(", {} filled, radius {:.4e}..{:.4e} m", f.count, f.radius_min, f.radius_max)).unwrap_or_default()
        );
        let _ = writeln!(s, "walls: {}", self.walls.iter().map(|w| w.shape.kind()).collect::<Vec<_>>().join(", "));
        let _ = writeln!(
            s,
            "contact law: normal {:?}, tangential {:?}, rolling {:?}, attractive normal force {}",
            self.contact.normal, self.contact.tangential, self.contact.rolling, self.contact.attractive
        );
        let _ = writeln!(s, "material pairs:");
        for a in 0..self.materials.len() {
            for b in a..self.materials.len() {
                let p = self.pairs.get(a as u16, b as u16);
                let _ = writeln!(
                    s,
                    "  {} / {}: E* = {:.4e} Pa, G* = {:.4e} Pa, e = {}, beta = {:.5}, mu = {}, mu_r = {}",
                    self.materials[a].name, self.materials[b].name, p.e_star, p.g_star, p.restitution, p.beta, p.friction, p.rolling_friction
                );
            }
        }
        let _ = writeln!(s, "Rayleigh time: {:.4e} s", t.rayleigh_time);
        let _ = writeln!(s, "contact time at {} m/s: {:.4e} s", t.impact_speed, t.contact_time);
        let _ = writeln!(s, "stability limit: {:.4e} s = min(0.2 t_R, 0.1 t_c, machine period / 20)", t.limit);
        let _ = writeln!(
            s,
            "machine: {}",
            match &self.machine {
                Machine::Fixed => "fixed bowl".to_string(),
                Machine::Prescribed { motion, .. } => format!(
                    "prescribed: circle {:.3e} m at {} rad/s, tilt {:.3} deg lagging {:.1} deg",
                    motion.amplitude,
                    motion.omega,
                    motion.tilt.to_degrees(),
                    motion.tilt_lag.to_degrees()
                ),
                Machine::Dynamic { container, .. } => format!(
                    "dynamic container {} kg on {} springs (vertical stiffness {:.4e} N/m){}",
                    container.mass,
                    container.supports.len(),
                    container.vertical_stiffness(),
                    container
                        .drive
                        .as_ref()
                        .map(|d| format!(", drive {} rad/s, ramp {} s, phase {:.1} deg", d.omega, d.ramp_time, d.weights[1].angle_offset.to_degrees()))
                        .unwrap_or_default()
                ),
            }
        );
        let _ = writeln!(
            s,
            "dt: {:.4e} s ({}; {:.3} t_R, t_c/{:.1}), integrator {:?}",
            t.dt,
            if t.auto { format!("auto = min({} t_R, {} t_c)", t.rayleigh_fraction, t.hertz_fraction) } else { "explicit".into() },
            t.dt / t.rayleigh_time,
            t.contact_time / t.dt,
            t.integrator
        );
        let _ = writeln!(s, "duration: {} s = {:.0} steps", self.duration, (self.duration / t.dt).ceil());
        let _ = writeln!(s, "neighbour skin: {:.4e} m", self.skin);
        let _ = writeln!(s, "memory estimate: {:.1} MiB", self.memory_estimate() as f64 / (1024.0 * 1024.0));
        s
    }
}

/// The index of the material `name`, or an error at `key` listing the names there are.
pub(super) fn material_id(materials: &[Material], key: &str, name: &str) -> Result<u16> {
    materials.iter().position(|m| m.name == name).map(|i| i as u16).ok_or_else(|| {
        Error::invalid(
            key,
            format!("\"{name}\""),
            "no material has this name",
            format!("use one of: {}", materials.iter().map(|m| m.name.as_str()).collect::<Vec<_>>().join(", ")),
        )
    })
}

/// The first overlapping pair of explicit particles (`b` the lowest index overlapping an earlier one, `a`
/// the lowest such earlier one), found through a hash grid of cells two largest radii wide: each sphere is
/// compared with those in the 27 cells round it, not with all (a list of 10^5 spheres compared pair by pair
/// took minutes).
fn first_overlap(particles: &[ParticleInit]) -> Option<(usize, usize)> {
    let cell = 2.0 * particles.iter().map(|p| p.radius).fold(0.0, f64::max);
    if cell.is_nan() || cell <= 0.0 {
        return None;
    }
    let key = |x: DVec3| {
        let q = (x / cell).floor();
        (q.x as i64, q.y as i64, q.z as i64)
    };
    let mut grid: std::collections::HashMap<(i64, i64, i64), Vec<usize>> = std::collections::HashMap::new();
    for (b, q) in particles.iter().enumerate() {
        let (cx, cy, cz) = key(q.pos);
        let mut first = None;
        for (dx, dy, dz) in (-1..=1).flat_map(|x| (-1..=1).flat_map(move |y| (-1..=1).map(move |z| (x, y, z)))) {
            for &a in grid.get(&(cx + dx, cy + dy, cz + dz)).into_iter().flatten() {
                let p = &particles[a];
                if (p.pos - q.pos).length() < p.radius + q.radius && first.is_none_or(|f| a < f) {
                    first = Some(a);
                }
            }
        }
        if let Some(a) = first {
            return Some((a, b));
        }
        grid.entry((cx, cy, cz)).or_default().push(b);
    }
    None
}

/// Every sphere fits the walls that hold the media: an explicit particle's centre is inside each of
/// them ([`Wall::container_depth`]) and no sphere is wider than one of them.
fn check_fit(particles: &[ParticleInit], fill: Option<&FillSpec>, walls: &[Wall]) -> Result<()> {
    let name = |j: usize, w: &Wall| format!("walls[{j}] ({})", w.kind);
    for (j, w) in walls.iter().enumerate() {
        if let Some(h) = w.container_half_width()
            && let Some(f) = fill.filter(|f| f.radius_max >= h)
        {
            return Err(Error::invalid(
                "fill.radius_max",
                f.radius_max,
                format!("a sphere {:.4e} m across does not fit {} ({:.4e} m wide)", 2.0 * f.radius_max, name(j, w), 2.0 * h),
                "use spheres smaller than the container, or a larger container",
            ));
        }
        for (k, p) in particles.iter().enumerate() {
            let too_wide = w.container_half_width().is_some_and(|h| p.radius >= h);
            let depth = w.container_depth(p.pos);
            if too_wide || depth.is_some_and(|d| d < 0.0) {
                return Err(Error::invalid(
                    format!("particles[{k}]"),
                    format!("position {:?}, radius {:e}", p.pos.to_array(), p.radius),
                    match too_wide {
                        true => format!("the sphere is wider than {}", name(j, w)),
                        false => format!("its centre lies {:.4e} m outside {}", -depth.unwrap_or(0.0), name(j, w)),
                    },
                    "place the particle inside the container, and smaller than it",
                ));
            }
        }
    }
    Ok(())
}

/// The shortest derived time step accepted [s]: far below any media's (a 1 mm steel sphere's Rayleigh
/// time is ~1e-7 s), so a smaller one comes from a material value out of any solid's range.
const MIN_AUTO_DT: f64 = 1e-12;

pub(crate) fn finite(key: &str, x: f64) -> Result<f64> {
    if x.is_finite() { Ok(x) } else { Err(Error::invalid(key, x, "not a finite number", "give a finite value (no nan or inf)")) }
}

pub(crate) fn positive(key: &str, x: f64, what: &str) -> Result<f64> {
    let x = finite(key, x)?;
    if x > 0.0 { Ok(x) } else { Err(Error::invalid(key, x, "must be greater than zero", format!("give {what}"))) }
}

pub(crate) fn non_negative(key: &str, x: f64, what: &str) -> Result<f64> {
    let x = finite(key, x)?;
    if x >= 0.0 { Ok(x) } else { Err(Error::invalid(key, x, "must not be negative", format!("give {what}"))) }
}

fn unit_interval(key: &str, x: f64) -> Result<f64> {
    let x = finite(key, x)?;
    if (0.0..=1.0).contains(&x) {
        Ok(x)
    } else {
        Err(Error::invalid(key, x, "a coefficient of restitution lies in [0, 1]", "use a value between 0 (no rebound) and 1 (elastic)"))
    }
}

pub(crate) fn vec3(key: &str, v: [f64; 3]) -> Result<DVec3> {
    for (i, x) in v.iter().enumerate() {
        finite(&format!("{key}[{i}]"), *x)?;
    }
    Ok(DVec3::from_array(v))
}
