//! Scenes: the TOML preset schema ([`raw`]), `--set` overrides, and validation into a [`Scene`] whose
//! values are all checked, in SI units, with the derived time step.
//!
//! Every error names the key path (`materials[0].poisson_ratio`), the value, the problem and the fix.

mod build;
mod fill;
mod machine_spec;
mod operating;
pub mod raw;
pub mod reference;
mod resolved;
mod workpiece;
pub use build::build_world;
pub use operating::OperatingPoint;
pub use resolved::differences;

use crate::contact::material::{Material, PairOverride, PairTable};
use crate::diagnostics;
use crate::error::{Error, Result};
use crate::geometry::{AnnularBowl, MAX_COORDINATE, Plane, TriangleMesh, Wall, WallMotion, WallShape};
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
    base_dir: std::path::PathBuf,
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
        let mut scene = Scene::from_raw(raw, &self.preset.base_dir)?;
        scene.origin = self.origin.clone();
        Ok(scene)
    }

    /// The scene at another operating point (see [`OperatingPoint::apply`]).
    pub fn with_operating_point(&self, op: &OperatingPoint) -> Result<Scene> {
        self.edited(|raw| op.apply(raw))
    }

    /// Validates the raw schema.
    pub fn from_raw(raw: RawScene, base_dir: &Path) -> Result<Scene> {
        let preset = Arc::new(Preset { raw: raw.clone(), base_dir: base_dir.to_path_buf() });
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

        let (mut walls, mut carried) = container_walls(&raw, base_dir, r_max, &materials)?;

        // fixtured parts ride on the container with the walls it carries (or stand still with a fixed bowl)
        let mut bodies = Vec::new();
        let density = |m: u16| materials[m as usize].density;
        for part in workpiece::build(&raw.workpieces, base_dir, r_max, &walls, &material_id, &density)? {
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

/// The materials (`[[materials]]`) and the pair table their mixing rules and `[[material_pairs]]` give.
fn materials_and_pairs(raw: &RawScene) -> Result<(Vec<Material>, PairTable)> {
    if raw.materials.is_empty() {
        return Err(Error::invalid(
            "materials",
            "[]",
            "no material is defined",
            "add a [[materials]] table with name, young_modulus, poisson_ratio, density, restitution, friction",
        ));
    }
    if raw.materials.len() > u16::MAX as usize {
        return Err(Error::invalid("materials", raw.materials.len(), "too many materials", "use at most 65535"));
    }
    let mut materials = Vec::new();
    for (k, m) in raw.materials.iter().enumerate() {
        let key = |f: &str| format!("materials[{k}].{f}");
        if materials.iter().any(|x: &Material| x.name == m.name) {
            return Err(Error::invalid(key("name"), &m.name, "two materials have this name", "give each material its own name"));
        }
        materials.push(Material {
            name: m.name.clone(),
            young_modulus: positive(&key("young_modulus"), m.young_modulus, "Young's modulus in Pa, e.g. 5e7")?,
            poisson_ratio: {
                let nu = finite(&key("poisson_ratio"), m.poisson_ratio)?;
                if !(nu > -1.0 && nu < 0.5) {
                    return Err(Error::invalid(
                        key("poisson_ratio"),
                        nu,
                        "the Poisson ratio of an elastic solid lies in (-1, 0.5)",
                        "use a value such as 0.25 (ceramics 0.2-0.3, steel 0.3)",
                    ));
                }
                nu
            },
            density: positive(&key("density"), m.density, "density in kg/m^3, e.g. 2500")?,
            restitution: unit_interval(&key("restitution"), m.restitution)?,
            friction: non_negative(&key("friction"), m.friction, "a friction coefficient >= 0, e.g. 0.35")?,
            rolling_friction: non_negative(&key("rolling_friction"), m.rolling_friction, "a rolling friction coefficient >= 0, e.g. 0.01")?,
            wear: match (m.wear_coefficient, m.hardness) {
                (None, None) => None,
                (Some(k), Some(h)) => Some((
                    non_negative(&key("wear_coefficient"), k, "Archard's dimensionless wear coefficient, e.g. 1e-4")?,
                    positive(&key("hardness"), h, "a hardness in Pa, e.g. 2e9 (HV 200)")?,
                )),
                _ => {
                    return Err(Error::invalid(
                        key("wear_coefficient"),
                        format!("{:?} / hardness {:?}", m.wear_coefficient, m.hardness),
                        "Archard wear needs both the wear coefficient and the hardness",
                        "give both wear_coefficient and hardness, or neither",
                    ));
                }
            },
        });
    }
    let material_id = |key: &str, name: &str| material_id(&materials, key, name);
    let mut overrides = Vec::new();
    for (k, p) in raw.material_pairs.iter().enumerate() {
        let key = |f: &str| format!("material_pairs[{k}].{f}");
        let a = material_id(&key("a"), &p.a)?;
        let b = material_id(&key("b"), &p.b)?;
        let o = PairOverride {
            restitution: p.restitution.map(|e| unit_interval(&key("restitution"), e)).transpose()?,
            friction: p.friction.map(|f| non_negative(&key("friction"), f, "a friction coefficient >= 0")).transpose()?,
            rolling_friction: p.rolling_friction.map(|f| non_negative(&key("rolling_friction"), f, "a rolling friction coefficient >= 0")).transpose()?,
        };
        overrides.push((a as usize, b as usize, o));
    }
    let pairs = PairTable::new(&materials, &overrides);
    Ok((materials, pairs))
}

/// The contact law's parts (`[contact]`).
fn contact_spec(c: &RawContact) -> Result<ContactSpec> {
    let normal = match c.normal.as_deref().unwrap_or("hertz") {
        "hertz" => NormalSpec::Hertz,
        "linear" => {
            let k = c.linear_stiffness.ok_or_else(|| {
                Error::invalid(
                    "contact.linear_stiffness",
                    "(missing)",
                    "normal = \"linear\" needs a spring stiffness",
                    "set contact.linear_stiffness in N/m, e.g. 1e5",
                )
            })?;
            NormalSpec::Linear { stiffness: positive("contact.linear_stiffness", k, "a stiffness in N/m, e.g. 1e5")? }
        }
        "tabular" => {
            let t = c.table.clone().ok_or_else(|| {
                Error::invalid(
                    "contact.table",
                    "(missing)",
                    "normal = \"tabular\" needs a force-overlap table",
                    "set contact.table = [[overlap_m, force_N], ...], increasing",
                )
            })?;
            validate_table(&t)?;
            NormalSpec::Tabular { points: t }
        }
        other => return Err(Error::invalid("contact.normal", format!("\"{other}\""), "unknown normal model", "use \"hertz\", \"linear\" or \"tabular\"")),
    };
    if let (Some(k), false) = (c.linear_stiffness, matches!(normal, NormalSpec::Linear { .. })) {
        return Err(Error::invalid(
            "contact.linear_stiffness",
            k,
            "set, but the normal model is not \"linear\"",
            "remove it, or set contact.normal = \"linear\"",
        ));
    }
    if c.table.is_some() && !matches!(normal, NormalSpec::Tabular { .. }) {
        return Err(Error::invalid("contact.table", "[...]", "set, but the normal model is not \"tabular\"", "remove it, or set contact.normal = \"tabular\""));
    }
    let tangential = match c.tangential.as_deref().unwrap_or("history") {
        "history" => TangentialKind::History,
        "coulomb" => TangentialKind::Coulomb { damped: c.tangential_damping.unwrap_or(true) },
        "off" => TangentialKind::Off,
        other => {
            return Err(Error::invalid("contact.tangential", format!("\"{other}\""), "unknown tangential model", "use \"history\", \"coulomb\" or \"off\""));
        }
    };
    if let (Some(d), false) = (c.tangential_damping, matches!(tangential, TangentialKind::Coulomb { .. })) {
        return Err(Error::invalid(
            "contact.tangential_damping",
            d,
            "set, but only the \"coulomb\" tangential law has a choice of damping (\"history\" is LIGGGHTS' and always damped)",
            "remove it, or set contact.tangential = \"coulomb\"",
        ));
    }
    let rolling = match c.rolling.as_deref().unwrap_or("off") {
        "off" => RollingKind::Off,
        "cdt" => RollingKind::Cdt,
        "epsd" => RollingKind::Epsd,
        other => return Err(Error::invalid("contact.rolling", format!("\"{other}\""), "unknown rolling model", "use \"off\", \"cdt\" or \"epsd\"")),
    };
    if rolling != RollingKind::Off && tangential == TangentialKind::Off {
        return Err(Error::invalid(
            "contact.rolling",
            format!("{rolling:?}").to_lowercase(),
            "rolling resistance without sliding friction is not a supported combination (a sphere could not roll)",
            "set contact.tangential = \"history\", or contact.rolling = \"off\"",
        ));
    }
    let rolling_damping = non_negative("contact.rolling_damping", c.rolling_damping.unwrap_or(0.3), "a damping ratio >= 0, e.g. 0.3")?;
    Ok(ContactSpec { normal, tangential, rolling, attractive: c.attractive.unwrap_or(true), rolling_damping })
}

/// The fill (`[fill]`): counts, sizes, region and arrangement checked.
fn fill_spec(raw: &RawScene, materials: &[Material]) -> Result<Option<FillSpec>> {
    let material_id = |key: &str, name: &str| material_id(materials, key, name);
    const MAX_PARTICLES: usize = 50_000_000;
    let fill = match raw.fill.as_ref() {
        None => None,
        Some(f) => {
            if f.count == 0 || f.count > MAX_PARTICLES {
                return Err(Error::invalid(
                    "fill.count",
                    f.count,
                    format!("the count must be between 1 and {MAX_PARTICLES} (memory)"),
                    "use a count such as 2000",
                ));
            }
            let material = material_id("fill.material", &f.material)?;
            let (rmin, rmax) = match (f.radius, f.radius_min, f.radius_max) {
                (Some(r), None, None) => {
                    let r = positive("fill.radius", r, "a radius in m, e.g. 0.005")?;
                    (r, r)
                }
                (None, Some(a), Some(b)) => {
                    let a = positive("fill.radius_min", a, "a radius in m")?;
                    let b = positive("fill.radius_max", b, "a radius in m")?;
                    if b < a {
                        return Err(Error::invalid("fill.radius_max", b, "smaller than fill.radius_min", "swap them"));
                    }
                    (a, b)
                }
                _ => {
                    return Err(Error::invalid(
                        "fill.radius",
                        "(radius, radius_min, radius_max)",
                        "give either radius (one size) or both radius_min and radius_max (uniform distribution)",
                        "set fill.radius = 0.005, or fill.radius_min and fill.radius_max",
                    ));
                }
            };
            let region = match &f.region {
                RawRegion::Box { min, max } => {
                    let (lo, hi) = (vec3("fill.region.min", *min)?, vec3("fill.region.max", *max)?);
                    if !(hi - lo).cmpgt(DVec3::splat(2.0 * rmax)).all() {
                        return Err(Error::invalid(
                            "fill.region.max",
                            format!("{max:?}"),
                            "the box is not larger than one sphere diameter in every direction",
                            "make fill.region.max exceed fill.region.min by more than 2 x radius on each axis",
                        ));
                    }
                    FillRegion::Box { min: lo, max: hi }
                }
                RawRegion::Bowl { z_max } => {
                    let wall = raw.walls.iter().position(|w| matches!(w, RawWall::Bowl { .. })).ok_or_else(|| {
                        Error::invalid(
                            "fill.region.type",
                            "\"bowl\"",
                            "the scene has no bowl wall to fill",
                            "add a [[walls]] of type = \"bowl\", or fill a box region",
                        )
                    })?;
                    FillRegion::Bowl { wall, z_max: finite("fill.region.z_max", *z_max)? }
                }
            };
            let arrangement = match f.arrangement.as_deref().unwrap_or("random") {
                "random" => Arrangement::Random,
                "lattice" => Arrangement::Lattice,
                other => return Err(Error::invalid("fill.arrangement", format!("\"{other}\""), "unknown arrangement", "use \"random\" or \"lattice\"")),
            };
            let lattice_spacing = positive("fill.lattice_spacing", f.lattice_spacing.unwrap_or(2.2 * rmax), "a spacing in m larger than the sphere diameter")?;
            if lattice_spacing < 2.0 * rmax {
                return Err(Error::invalid(
                    "fill.lattice_spacing",
                    lattice_spacing,
                    "smaller than a sphere diameter: lattice neighbours would overlap",
                    format!("use a spacing >= {:.4e} m", 2.0 * rmax),
                ));
            }
            let lattice_jitter = non_negative("fill.lattice_jitter", f.lattice_jitter.unwrap_or(0.45 * (lattice_spacing - 2.0 * rmax)), "a distance in m")?;
            if 2.0 * lattice_jitter > lattice_spacing - 2.0 * rmax {
                return Err(Error::invalid(
                    "fill.lattice_jitter",
                    lattice_jitter,
                    "large enough for lattice neighbours to overlap",
                    format!("use at most {:.4e} m (half the gap between spheres)", 0.5 * (lattice_spacing - 2.0 * rmax)),
                ));
            }
            Some(FillSpec {
                count: f.count,
                material,
                radius_min: rmin,
                radius_max: rmax,
                region,
                arrangement,
                lattice_spacing,
                lattice_jitter,
                settle_time: non_negative("fill.settle_time", f.settle_time.unwrap_or(0.0), "a time in s")?,
                settle_rms_speed: positive("fill.settle_rms_speed", f.settle_rms_speed.unwrap_or(0.005), "a speed in m/s, e.g. 0.005")?,
            })
        }
    };
    Ok(fill)
}

/// The scene's own walls (`[[walls]]`, meshes read relative to `base_dir`, grids sized for spheres up to
/// `r_max`) and the indices of those the container carries.
fn container_walls(raw: &RawScene, base_dir: &Path, r_max: f64, materials: &[Material]) -> Result<(Vec<Wall>, Vec<usize>)> {
    let material_id = |key: &str, name: &str| material_id(materials, key, name);
    let mut walls = Vec::new();
    let mut carried = Vec::new();
    for (k, w) in raw.walls.iter().enumerate() {
        let key = |f: &str| format!("walls[{k}].{f}");
        let (shape, material, motion, on_container) = match w {
            RawWall::Plane { point, normal, material, motion, on_container } => {
                let n = vec3(&key("normal"), *normal)?;
                if n.length() < 1e-12 {
                    return Err(Error::invalid(key("normal"), format!("{normal:?}"), "the normal has zero length", "give the plane's normal, e.g. [0, 0, 1]"));
                }
                (WallShape::Plane(Plane { point: vec3(&key("point"), *point)?, normal: n.normalize() }), material, motion, on_container)
            }
            RawWall::Bowl { inner_radius, outer_radius, floor_z, material, motion, on_container } => {
                let ri = positive(&key("inner_radius"), *inner_radius, "the central column's radius in m")?;
                let ro = positive(&key("outer_radius"), *outer_radius, "the outer wall's radius in m")?;
                if ro - ri <= 2.0 * r_max {
                    return Err(Error::invalid(
                        key("outer_radius"),
                        ro,
                        format!("the trough ({:.4} m wide) is not wider than the largest sphere's diameter ({:.4} m)", ro - ri, 2.0 * r_max),
                        "make outer_radius - inner_radius larger than a sphere diameter (several diameters for a real bowl)",
                    ));
                }
                (
                    WallShape::Bowl(AnnularBowl { inner_radius: ri, outer_radius: ro, floor_z: finite(&key("floor_z"), *floor_z)? }),
                    material,
                    motion,
                    on_container,
                )
            }
            RawWall::Mesh { file, scale, offset, material, motion, on_container } => {
                let scale = positive(&key("scale"), scale.unwrap_or(1.0), "the file's length unit in m (0.001 for mm)")?;
                let path = base_dir.join(file);
                let mut mesh = TriangleMesh::from_stl(&path, scale, r_max).map_err(|e| {
                    Error::invalid(
                        key("file"),
                        format!("\"{}\"", path.display()),
                        e.to_string(),
                        "give the path (relative to the scene file) of a valid STL file without degenerate triangles",
                    )
                })?;
                if let Some(o) = offset {
                    let o = vec3(&key("offset"), *o)?;
                    mesh = TriangleMesh::new(mesh.vertices.iter().map(|v| *v + o).collect(), mesh.triangles.clone(), r_max)
                        .map_err(|e| Error::invalid(key("offset"), format!("{o}"), e.to_string(), "check the mesh"))?;
                }
                (WallShape::Mesh(Arc::new(mesh)), material, motion, on_container)
            }
            RawWall::BoxMesh { min, max, cell, material, motion, on_container } => {
                let (lo, hi) = (vec3(&key("min"), *min)?, vec3(&key("max"), *max)?);
                let cell = cell.map(|c| positive(&key("cell"), c, "a cell size in m, e.g. 0.03")).transpose()?;
                if let Some(c) = cell {
                    // the triangles it would make (floor and four sides, two a square), counted
                    // before any is: its grid and its per-triangle accounts grow with them
                    let n = ((hi - lo) / c).ceil().max(DVec3::ONE);
                    let triangles = 2.0 * (n.x * n.y + 2.0 * n.z * (n.x + n.y));
                    if triangles.is_nan() || triangles > MAX_BOX_TRIANGLES {
                        return Err(Error::invalid(
                            key("cell"),
                            c,
                            format!("would split the box into {triangles:.3e} triangles (at most {MAX_BOX_TRIANGLES:e})"),
                            "use a cell of a few sphere diameters",
                        ));
                    }
                }
                let mesh = TriangleMesh::open_box(lo, hi, cell, r_max)
                    .map_err(|e| Error::invalid(key("max"), format!("{max:?}"), e.to_string(), "give max > min on every axis"))?;
                (WallShape::Mesh(Arc::new(mesh)), material, motion, on_container)
            }
        };
        if *on_container {
            if motion.is_some() {
                return Err(Error::invalid(
                    key("motion"),
                    "{...}",
                    "a wall on the container moves with it and cannot have a motion of its own",
                    "remove the motion, or on_container",
                ));
            }
            carried.push(k);
        }
        let mut wall = Wall::new(shape, material_id(&key("material"), material)?);
        wall.name = format!("wall_{k}");
        if matches!(w, RawWall::BoxMesh { .. }) {
            wall.kind = "box_mesh";
        }
        if let Some(RawMotion::Sine { amplitude, omega, phase_deg }) = motion {
            wall.state.motion = WallMotion::Sine {
                amplitude: vec3(&key("motion.amplitude"), *amplitude)?,
                omega: finite(&key("motion.omega"), *omega)?,
                phase: finite(&key("motion.phase_deg"), *phase_deg)?.to_radians(),
            };
        }
        walls.push(wall);
    }
    Ok((walls, carried))
}

/// The time step (`[time_step]`): the Rayleigh and Hertz times of every pair in the scene, the machine's
/// own time scale, the stability limit, and the automatic or given dt checked against it.
#[allow(clippy::too_many_arguments)]
fn time_step(
    ts: &RawTimeStep,
    materials: &[Material],
    pairs: &PairTable,
    contact: &ContactSpec,
    particles: &[ParticleInit],
    fill: Option<&FillSpec>,
    walls: &[Wall],
    machine: &Machine,
    r_min: f64,
) -> Result<TimeStep> {
    let impact_speed = positive("time_step.impact_speed", ts.impact_speed.unwrap_or(1.0), "the expected impact speed in m/s, e.g. 1")?;
    let rayleigh_fraction = positive("time_step.rayleigh_fraction", ts.rayleigh_fraction.unwrap_or(0.1), "a fraction such as 0.1")?;
    let hertz_fraction = positive("time_step.hertz_fraction", ts.hertz_fraction.unwrap_or(0.05), "a fraction such as 0.05")?;
    let integrator = match ts.integrator.as_deref().unwrap_or("velocity_verlet") {
        "velocity_verlet" => Integrator::VelocityVerlet,
        "symplectic_euler" => Integrator::SymplecticEuler,
        other => {
            return Err(Error::invalid(
                "time_step.integrator",
                format!("\"{other}\""),
                "unknown integrator",
                "use \"velocity_verlet\" or \"symplectic_euler\"",
            ));
        }
    };
    let used: Vec<u16> = particles.iter().map(|p| p.material).chain(fill.iter().map(|f| f.material)).collect();
    let mut rayleigh_time = f64::INFINITY;
    let mut contact_time = f64::INFINITY;
    let partners: Vec<u16> = used.iter().copied().chain(walls.iter().map(|w| w.material)).collect();
    // the material (pair) that sets each time, for a message when the time step comes out absurd
    let (mut rayleigh_of, mut contact_of) = (0u16, (0u16, 0u16));
    for &a in &used {
        let ma = &materials[a as usize];
        let t_r = diagnostics::rayleigh_time(r_min, ma.density, ma.shear_modulus(), ma.poisson_ratio);
        // (a NaN time is kept: the time step then comes out NaN and is refused naming this material)
        if t_r.is_nan() || t_r < rayleigh_time {
            (rayleigh_time, rayleigh_of) = (t_r, a);
        }
        let m_a = ma.density * 4.0 / 3.0 * std::f64::consts::PI * r_min.powi(3);
        for &b in &partners {
            let is_wall = !used.contains(&b) || walls.iter().any(|w| w.material == b);
            let mb = &materials[b as usize];
            let m_b = mb.density * 4.0 / 3.0 * std::f64::consts::PI * r_min.powi(3);
            // the lightest, smallest pair: two r_min spheres (or one on a wall: m* = m, R* = r)
            let mut cases = vec![(m_a * m_b / (m_a + m_b), 0.5 * r_min)];
            if is_wall {
                cases.push((m_a, r_min));
            }
            for (m_eff, r_eff) in cases {
                let t = match &contact.normal {
                    NormalSpec::Hertz => diagnostics::hertz_contact_time(m_eff, r_eff, pairs.get(a, b).e_star, impact_speed),
                    NormalSpec::Linear { stiffness } => diagnostics::linear_contact_time(m_eff, *stiffness),
                    NormalSpec::Tabular { points } => {
                        let k = crate::contact::TabularCurve::new(points);
                        diagnostics::linear_contact_time(m_eff, crate::contact::NormalModel::linear_stiffness_bound(&k).unwrap_or(f64::INFINITY))
                    }
                };
                if t.is_nan() || t < contact_time {
                    (contact_time, contact_of) = (t, (a, b));
                }
            }
        }
    }
    // the machine's own time scale: the shaft period and the stiffest support mode (2 pi sqrt(M/K))
    let machine_period = match &machine {
        Machine::Dynamic { container, .. } => {
            let k: f64 = container.supports.iter().map(|s| s.stiffness).sum();
            let mut t = std::f64::consts::TAU * (container.mass / k.max(1e-30)).sqrt();
            if let Some(d) = &container.drive {
                t = t.min(std::f64::consts::TAU / d.omega);
            }
            t
        }
        Machine::Prescribed { motion, .. } if motion.omega != 0.0 => std::f64::consts::TAU / motion.omega.abs(),
        _ => f64::INFINITY,
    };
    let limit = (0.2 * rayleigh_time).min(0.1 * contact_time).min(machine_period / 20.0);
    let auto_dt = (rayleigh_fraction * rayleigh_time).min(hertz_fraction * contact_time).min(machine_period / 400.0);
    let (dt, auto) = match &ts.dt {
        None => (auto_dt, true),
        Some(toml::Value::String(s)) if s == "auto" => (auto_dt, true),
        Some(toml::Value::Float(x)) => (*x, false),
        Some(toml::Value::Integer(x)) => (*x as f64, false),
        Some(other) => {
            return Err(Error::invalid("time_step.dt", other, "not a time step", "set time_step.dt = \"auto\" or a number of seconds, e.g. 1e-6"));
        }
    };
    if auto && (auto_dt.is_nan() || auto_dt < MIN_AUTO_DT) {
        let (by_contact, by_rayleigh) = (hertz_fraction * contact_time, rayleigh_fraction * rayleigh_time);
        let by_rayleigh = by_contact.is_nan() || by_rayleigh.is_nan() || by_contact >= by_rayleigh;
        return Err(absurd_time_step(auto_dt, (rayleigh_time, rayleigh_of), (contact_time, contact_of), by_rayleigh, materials, r_min));
    }
    let dt = positive("time_step.dt", dt, "a time step in s, or \"auto\"")?;
    if dt > limit && !ts.allow_unstable {
        return Err(Error::invalid(
            "time_step.dt",
            dt,
            format!(
                "above the stability limit {limit:.3e} s = min(0.2 x Rayleigh time {rayleigh_time:.3e} s, 0.1 x contact time {contact_time:.3e} s at impact speed {impact_speed} m/s)"
            ),
            format!("use time_step.dt = \"auto\" ({auto_dt:.3e} s) or a value <= {limit:.3e} s; or set time_step.allow_unstable = true to run anyway"),
        ));
    }
    Ok(TimeStep {
        dt,
        auto,
        integrator,
        rayleigh_time,
        contact_time,
        impact_speed,
        rayleigh_fraction,
        hertz_fraction,
        limit,
        allow_unstable: ts.allow_unstable,
    })
}

/// The index of the material `name`, or an error at `key` listing the names there are.
fn material_id(materials: &[Material], key: &str, name: &str) -> Result<u16> {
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

/// Names the material behind a derived time step too short to run (or zero, or not a number): its
/// Young's modulus and density, and the times they give.
fn absurd_time_step(
    dt: f64,
    (t_r, rayleigh_of): (f64, u16),
    (t_c, contact_of): (f64, (u16, u16)),
    by_rayleigh: bool,
    materials: &[Material],
    r_min: f64,
) -> Error {
    let (k, why) = if by_rayleigh {
        (rayleigh_of, format!("its Rayleigh time at radius {r_min:.3e} m is {t_r:.3e} s"))
    } else {
        let (a, b) = contact_of;
        (a, format!("the contact time of `{}` on `{}` is {t_c:.3e} s", materials[a as usize].name, materials[b as usize].name))
    };
    let m = &materials[k as usize];
    Error::invalid(
        format!("materials[{k}]"),
        format!("`{}` (young_modulus = {:e} Pa, density = {:e} kg/m^3)", m.name, m.young_modulus, m.density),
        format!("{why}, which makes the derived time step {dt:.3e} s (at least {MIN_AUTO_DT:e} s is needed to run)"),
        "give the material a real solid's values: Young's modulus 1e6-1e12 Pa (rubber to diamond), density 100-20000 kg/m^3",
    )
}

fn validate_table(t: &[[f64; 2]]) -> Result<()> {
    if t.is_empty() {
        return Err(Error::invalid("contact.table", "[]", "the table is empty", "give at least one [overlap_m, force_N] point after the origin"));
    }
    let (mut x0, mut f0) = (0.0, 0.0);
    for (k, p) in t.iter().enumerate() {
        let key = format!("contact.table[{k}]");
        if !(p[0].is_finite() && p[1].is_finite()) {
            return Err(Error::invalid(key, format!("{p:?}"), "not a finite number", "use finite overlaps and forces"));
        }
        if p[0] <= x0 {
            return Err(Error::invalid(key, format!("{p:?}"), "overlaps must increase strictly from 0", "sort the points by overlap; (0, 0) is implied"));
        }
        if p[1] < f0 {
            return Err(Error::invalid(
                key,
                format!("{p:?}"),
                "forces must not decrease with overlap (the stiffness would be negative)",
                "give a non-decreasing force curve",
            ));
        }
        x0 = p[0];
        f0 = p[1];
    }
    if f0 <= 0.0 {
        return Err(Error::invalid("contact.table", format!("{t:?}"), "the curve carries no force", "give positive forces"));
    }
    Ok(())
}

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

/// Applies `a.b[2].c=value` to the parsed preset. The value is read as TOML (`0.3`, `"lattice"`,
/// `[0, 0, 1]`, `true`); a bare word that is not TOML is taken as a string.
pub fn apply_override(table: &mut toml::Table, assignment: &str) -> Result<()> {
    let bad = |problem: String, fix: &str| Error::Override { assignment: assignment.to_string(), problem, fix: fix.to_string() };
    let (path, value_text) =
        assignment.split_once('=').ok_or_else(|| bad("no `=` in the assignment".into(), "write --set key.path=value, e.g. --set materials[0].friction=0.5"))?;
    let value: toml::Value = match toml::from_str::<toml::Table>(&format!("v = {value_text}")) {
        Ok(mut t) => t.remove("v").unwrap_or_else(|| toml::Value::String(value_text.trim().to_string())),
        Err(_) => toml::Value::String(value_text.trim().to_string()),
    };
    // split "a.b[2].c" into segments
    let mut segs: Vec<Seg> = Vec::new();
    for part in path.trim().split('.') {
        let (name, rest) = match part.find('[') {
            Some(k) => (&part[..k], &part[k..]),
            None => (part, ""),
        };
        if name.is_empty() && rest.is_empty() {
            return Err(bad("empty key segment".into(), "write keys like time_step.dt or walls[0].material"));
        }
        if !name.is_empty() {
            match name.parse::<usize>() {
                Ok(i) => segs.push(Seg::Index(i)),
                Err(_) => segs.push(Seg::Key(name.to_string())),
            }
        }
        let mut r = rest;
        while let Some(stripped) = r.strip_prefix('[') {
            let end = stripped.find(']').ok_or_else(|| bad("unclosed `[`".into(), "write an index as name[2]"))?;
            let i = stripped[..end].parse::<usize>().map_err(|_| bad(format!("`{}` is not an index", &stripped[..end]), "write an index as name[2]"))?;
            segs.push(Seg::Index(i));
            r = &stripped[end + 1..];
        }
    }
    let (last, init) = segs.split_last().ok_or_else(|| bad("no key".into(), "write --set key.path=value"))?;
    // walk from the root table
    let mut root_holder = toml::Value::Table(std::mem::take(table));
    {
        let mut node = &mut root_holder;
        for s in init {
            node = match s {
                Seg::Key(k) => {
                    let t = node
                        .as_table_mut()
                        .ok_or_else(|| bad(format!("`{k}` is under a value that is not a table"), "check the key path against the preset"))?;
                    t.entry(k.clone()).or_insert_with(|| toml::Value::Table(toml::Table::new()))
                }
                Seg::Index(i) => {
                    let a =
                        node.as_array_mut().ok_or_else(|| bad(format!("[{i}] indexes a value that is not a list"), "check the key path against the preset"))?;
                    let len = a.len();
                    a.get_mut(*i).ok_or_else(|| bad(format!("index {i} is past the end of a list of {len}"), "use an index that exists in the preset"))?
                }
            };
        }
        match last {
            Seg::Key(k) => {
                let t =
                    node.as_table_mut().ok_or_else(|| bad(format!("`{k}` is under a value that is not a table"), "check the key path against the preset"))?;
                t.insert(k.clone(), value);
            }
            Seg::Index(i) => {
                let a = node.as_array_mut().ok_or_else(|| bad(format!("[{i}] indexes a value that is not a list"), "check the key path"))?;
                let len = a.len();
                *a.get_mut(*i).ok_or_else(|| bad(format!("index {i} is past the end of a list of {len}"), "use an index that exists"))? = value;
            }
        }
    }
    if let toml::Value::Table(t) = root_holder {
        *table = t;
    }
    Ok(())
}

enum Seg {
    Key(String),
    Index(usize),
}
