//! The preset file's schema as written (TOML, SI units unless a key names its unit). Unknown keys are
//! refused everywhere. [`super::Scene::from_raw`] validates it.

use serde::Deserialize;

fn default_seed() -> u64 {
    1
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawScene {
    /// The preset format; this build reads 1.
    pub format_version: u32,
    /// Names the scene in summaries and recordings; default "unnamed".
    #[serde(default)]
    pub name: Option<String>,
    /// Seeds the fill's random placement; default 1. The same scene and seed give bit-identical results.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// [m/s^2]; default (0, 0, -9.81).
    #[serde(default)]
    pub gravity: Option<[f64; 3]>,
    /// Simulated time of the run stage [s] (after any fill and settle).
    pub duration: f64,
    /// The time step and integrator (`[time_step]`).
    #[serde(default)]
    pub time_step: RawTimeStep,
    /// The contact law's parts (`[contact]`).
    #[serde(default)]
    pub contact: RawContact,
    /// At least one material (`[[materials]]`); walls and spheres name them.
    pub materials: Vec<RawMaterial>,
    /// Values for a pair of materials in place of the mixing rules (`[[material_pairs]]`).
    #[serde(default)]
    pub material_pairs: Vec<RawPair>,
    /// The walls (`[[walls]]`, each with a `type`).
    #[serde(default)]
    pub walls: Vec<RawWall>,
    /// Spheres placed one by one (`[[particles]]`).
    #[serde(default)]
    pub particles: Vec<RawParticle>,
    /// Spheres placed in a region and settled under gravity (`[fill]`).
    #[serde(default)]
    pub fill: Option<RawFill>,
    /// The neighbour list (`[neighbour]`).
    #[serde(default)]
    pub neighbour: RawNeighbour,
    /// What a headless run writes (`[output]`).
    #[serde(default)]
    pub output: RawOutput,
    /// The blow-up guards (`[guard]`).
    #[serde(default)]
    pub guard: RawGuard,
    /// The bowl's container and how it moves (`[container]`); default: walls fixed.
    #[serde(default)]
    pub container: Option<RawContainer>,
    /// The eccentric drive of a dynamic container (`[drive]`, paper Table 1).
    #[serde(default)]
    pub drive: Option<RawDrive>,
    /// Parts in the media, whose surfaces are accounted (docs/finishing-study.md).
    #[serde(default)]
    pub workpieces: Vec<RawWorkpiece>,
}

/// A part in the media: an STL surface placed in the bowl frame.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawWorkpiece {
    /// Letters, digits, `_` and `-` (it names the part's outputs, e.g. `surfaces/NAME.vtp`).
    pub name: String,
    /// STL path, relative to the scene file.
    pub file: String,
    /// Length unit of the file in m (0.001 for a file in mm); default 1.
    #[serde(default)]
    pub scale: Option<f64>,
    /// Where the file's origin goes, bowl frame [m].
    #[serde(default)]
    pub position: Option<[f64; 3]>,
    /// Rotation of the part about the bowl frame's x, then y, then z axis [deg].
    #[serde(default)]
    pub orientation_deg: Option<[f64; 3]>,
    /// A material's name.
    pub material: String,
    /// "fixtured": held by a fixture on the container, moving with it (its reactions act on the
    /// container as the walls' do); "free": a rigid body of its own in the media.
    pub mode: String,
    /// "before_fill" (the default: the part is in place before the media are filled round it).
    #[serde(default)]
    pub placement: Option<String>,
    /// A free part's corner rounding where it touches a wall [m] (default 5e-4).
    #[serde(default)]
    pub corner_radius: Option<f64>,
}

/// The machine's container (Table 1 of the paper, in SI; see presets/paper-table1.toml).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawContainer {
    /// "dynamic" (6-DOF on its supports), "prescribed" (moved as a function of time) or "fixed".
    pub mode: String,
    /// Mass of the container with its walls [kg] (dynamic mode).
    #[serde(default)]
    pub mass: Option<f64>,
    /// Inertia about the CG in body axes [kg m^2]: principal values...
    #[serde(default)]
    pub inertia_diagonal: Option<[f64; 3]>,
    /// ...or the full tensor.
    #[serde(default)]
    pub inertia: Option<[[f64; 3]; 3]>,
    /// Centre of gravity in the bowl frame [m].
    #[serde(default)]
    pub centre_of_gravity: Option<[f64; 3]>,
    /// Springs one by one (`[[container.supports]]`).
    #[serde(default)]
    pub supports: Vec<RawSupport>,
    /// Springs on circles (`[[container.support_rings]]`, paper: 4 vertical and 4 horizontal).
    #[serde(default)]
    pub support_rings: Vec<RawSupportRing>,
    /// The motion of a prescribed container (`[container.prescribed]`).
    #[serde(default)]
    pub prescribed: Option<RawPrescribed>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSupport {
    /// Attachment point, bowl frame [m].
    pub point: [f64; 3],
    /// The spring's axis (any length; normalised).
    pub direction: [f64; 3],
    /// Spring stiffness along the axis [N/m].
    pub stiffness: f64,
    /// Damper coefficient along the axis [N s/m].
    pub damping: f64,
}

/// `count` equi-spaced supports on a circle about the axis. "vertical": one spring along z each;
/// "horizontal": a mount stiff in every horizontal direction (a radial and a tangential spring, each with
/// the given stiffness and damping).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSupportRing {
    /// "vertical" or "horizontal".
    pub kind: String,
    /// Supports on the circle.
    pub count: usize,
    /// Radius of the circle [m].
    pub radius: f64,
    /// Height of the attachments, bowl frame [m].
    pub z: f64,
    /// Stiffness of each spring [N/m].
    pub stiffness: f64,
    /// Damper coefficient of each spring [N s/m].
    pub damping: f64,
    /// Angle of the first support from the x axis [deg]; default 0.
    #[serde(default)]
    pub angle_deg: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawPrescribed {
    /// Radius of the circle the bowl frame's origin moves on [m].
    pub amplitude: f64,
    /// Angular frequency of the circle [rad/s] (the shaft speed).
    pub omega: f64,
    /// Tilt of the bowl's axis, gyrating with the circle [deg] (a few degrees at most); default 0.
    #[serde(default)]
    pub tilt_deg: f64,
    /// Lag of the tilt's direction behind the circle's [deg]; default 0.
    #[serde(default)]
    pub tilt_lag_deg: f64,
    /// Height of the tilt's pivot in the bowl frame [m]; default 0.
    #[serde(default)]
    pub pivot_z: f64,
    /// Seconds over which the circle and the tilt grow from 0 (default: 3 shaft periods; 0: at once).
    pub ramp_time: Option<f64>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawDrive {
    /// Shaft speed [rad/s].
    pub omega: f64,
    /// Seconds over which the shaft comes up to speed after the fill settles; default 0 (at once).
    #[serde(default)]
    pub ramp_time: f64,
    /// Bottom weight's lead over the top weight in the direction of rotation [deg].
    pub phase_deg: f64,
    /// Radius of both eccentric weights' arm [m] (Table 1: 0.050).
    pub arm_radius: f64,
    /// Top eccentric weight [kg].
    pub top_mass: f64,
    /// Above the CG [m].
    pub top_height: f64,
    /// Bottom eccentric weight [kg].
    pub bottom_mass: f64,
    /// Above the CG [m] (negative: below).
    pub bottom_height: f64,
}

#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct RawTimeStep {
    /// "auto" (the default: the smallest of the Rayleigh and Hertz fractions below and 1/400 of a shaft
    /// period) or a step [s].
    #[serde(default)]
    pub dt: Option<toml::Value>,
    /// With dt = "auto": the fraction of the Rayleigh time taken; default 0.1.
    #[serde(default)]
    pub rayleigh_fraction: Option<f64>,
    /// With dt = "auto": the fraction of the Hertz contact time at `impact_speed` taken; default 0.05.
    #[serde(default)]
    pub hertz_fraction: Option<f64>,
    /// Expected impact speed for the Hertz contact time [m/s]; default 1.
    #[serde(default)]
    pub impact_speed: Option<f64>,
    /// Run a dt above the stability limit instead of refusing it (studies); default false.
    #[serde(default)]
    pub allow_unstable: bool,
    /// "velocity_verlet" (default) or "symplectic_euler".
    #[serde(default)]
    pub integrator: Option<String>,
}

impl RawTimeStep {
    /// A fixed time step `dt` [s], taken even above the stability limit (a study's ladder of steps).
    pub fn fix_dt(&mut self, dt: f64) {
        self.dt = Some(toml::Value::Float(dt));
        self.allow_unstable = true;
    }
}

#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct RawContact {
    /// "hertz" (default), "linear" (with `linear_stiffness`) or "tabular" (with `table`).
    #[serde(default)]
    pub normal: Option<String>,
    /// "history" (Mindlin spring with history, the spring capped at mu |F_n| as in LIGGGHTS; default),
    /// "coulomb" (the spring and the damping together capped at mu max(F_n, 0): Coulomb's law in gross
    /// sliding) or "off".
    #[serde(default)]
    pub tangential: Option<String>,
    /// Whether the "coulomb" law's tangential dashpot acts; default true (only with tangential =
    /// "coulomb").
    #[serde(default)]
    pub tangential_damping: Option<bool>,
    /// "off" (default), "cdt" (constant directional torque) or "epsd" (elastic-plastic spring-dashpot, with
    /// twisting friction about the normal at Lubkin's limit, 3 pi / 16 mu a |F_n|).
    #[serde(default)]
    pub rolling: Option<String>,
    /// Whether the damped normal force may pull (LIGGGHTS' default); default true.
    #[serde(default)]
    pub attractive: Option<bool>,
    /// EPSD rolling damping ratio eta_r; default 0.3.
    #[serde(default)]
    pub rolling_damping: Option<f64>,
    /// [N/m], for normal = "linear".
    #[serde(default)]
    pub linear_stiffness: Option<f64>,
    /// [[overlap m, force N], ...], for normal = "tabular".
    #[serde(default)]
    pub table: Option<Vec<[f64; 2]>>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawMaterial {
    /// Names the material for walls, spheres and pairs.
    pub name: String,
    /// Young's modulus E [Pa] (the presets soften ceramic's ~3e11 to 1e8 for speed).
    pub young_modulus: f64,
    /// Poisson ratio nu [-], in (-1, 0.5).
    pub poisson_ratio: f64,
    /// Density [kg/m^3]; unused for walls.
    pub density: f64,
    /// Coefficient of restitution e in [0, 1].
    pub restitution: f64,
    /// Sliding (Coulomb) friction coefficient mu [-].
    pub friction: f64,
    /// Rolling friction coefficient mu_r [-] (torque mu_r R* |F_n|); default 0.
    #[serde(default)]
    pub rolling_friction: f64,
    /// Archard wear coefficient k of a surface of this material [-] (with `hardness`: wear volumes).
    #[serde(default)]
    pub wear_coefficient: Option<f64>,
    /// Hardness H [Pa] (Vickers, in Pa: HV x 9.807e6).
    #[serde(default)]
    pub hardness: Option<f64>,
    /// Impact wear instead: Bitter's deformation wear factor eps [J/m^3], the impacts' normal energy that
    /// removes a unit volume of a surface of this material (wear volume = impact energy / eps).
    #[serde(default)]
    pub impact_wear_energy: Option<f64>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawPair {
    /// A material's name.
    pub a: String,
    /// The other material's name (may be the same).
    pub b: String,
    /// The pair's restitution; default: the mean of the two materials'.
    #[serde(default)]
    pub restitution: Option<f64>,
    /// The pair's friction; default: the mean of the two materials'.
    #[serde(default)]
    pub friction: Option<f64>,
    /// The pair's rolling friction; default: the mean of the two materials'.
    #[serde(default)]
    pub rolling_friction: Option<f64>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum RawWall {
    Plane {
        /// A point of the plane [m].
        point: [f64; 3],
        /// Pointing into the media's side (any length; normalised).
        normal: [f64; 3],
        /// A material's name.
        material: String,
        /// A prescribed motion `{ type = "sine", amplitude, omega, phase_deg }`; default fixed.
        #[serde(default)]
        motion: Option<RawMotion>,
        /// Carried by the container (moves with the machine).
        #[serde(default)]
        on_container: bool,
    },
    Bowl {
        /// Radius of the trough's inner wall [m].
        inner_radius: f64,
        /// Radius of the trough's outer wall [m].
        outer_radius: f64,
        /// Height of the trough's floor [m].
        floor_z: f64,
        /// A material's name.
        material: String,
        /// A prescribed motion; default fixed.
        #[serde(default)]
        motion: Option<RawMotion>,
        /// Carried by the container (moves with the machine).
        #[serde(default)]
        on_container: bool,
    },
    Mesh {
        /// STL path, relative to the scene file.
        file: String,
        /// Length unit of the file in m (0.001 for a file in mm); default 1.
        #[serde(default)]
        scale: Option<f64>,
        /// Where the file's origin goes [m]; default 0.
        #[serde(default)]
        offset: Option<[f64; 3]>,
        /// A material's name.
        material: String,
        /// A prescribed motion; default fixed.
        #[serde(default)]
        motion: Option<RawMotion>,
        /// Carried by the container (moves with the machine).
        #[serde(default)]
        on_container: bool,
    },
    /// An open box (floor and four sides) as a triangle mesh, built in memory.
    BoxMesh {
        /// Lower corner [m].
        min: [f64; 3],
        /// Upper corner [m] (the box is open at the top).
        max: [f64; 3],
        /// Faces are split into squares of at most this side [m]; default: two triangles a face.
        #[serde(default)]
        cell: Option<f64>,
        /// A material's name.
        material: String,
        /// A prescribed motion; default fixed.
        #[serde(default)]
        motion: Option<RawMotion>,
        /// Carried by the container (moves with the machine).
        #[serde(default)]
        on_container: bool,
    },
}

#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum RawMotion {
    Sine {
        /// Displacement amplitude per axis [m].
        amplitude: [f64; 3],
        /// [rad/s].
        omega: f64,
        /// [deg]; default 0.
        #[serde(default)]
        phase_deg: f64,
    },
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawParticle {
    /// Centre [m].
    pub position: [f64; 3],
    /// [m/s]; default 0.
    #[serde(default)]
    pub velocity: [f64; 3],
    /// [rad/s]; default 0.
    #[serde(default)]
    pub angular_velocity: [f64; 3],
    /// [m].
    pub radius: f64,
    /// A material's name.
    pub material: String,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFill {
    /// Spheres placed.
    pub count: usize,
    /// A material's name.
    pub material: String,
    /// One radius for every sphere [m]; or `radius_min` and `radius_max`.
    #[serde(default)]
    pub radius: Option<f64>,
    /// Smallest radius of a uniform spread [m].
    #[serde(default)]
    pub radius_min: Option<f64>,
    /// Largest radius of a uniform spread [m].
    #[serde(default)]
    pub radius_max: Option<f64>,
    /// Where they are placed: `{ type = "box", min, max }` or `{ type = "bowl", z_max }`.
    pub region: RawRegion,
    /// "random" (default) or "lattice" (sites with a jitter: dense and quick to place).
    #[serde(default)]
    pub arrangement: Option<String>,
    /// Lattice spacing [m]; default 2.2 x radius_max. Sites are at min + spacing (i + 1/2).
    #[serde(default)]
    pub lattice_spacing: Option<f64>,
    /// Largest random offset of a lattice site per axis [m]; default 0.45 x (spacing - 2 radius_max).
    #[serde(default)]
    pub lattice_jitter: Option<f64>,
    /// Settle under gravity for at most this long [s] (0: no settling).
    #[serde(default)]
    pub settle_time: Option<f64>,
    /// Settled when the kinetic energy falls below 1/2 M v^2 with this rms speed [m/s].
    #[serde(default)]
    pub settle_rms_speed: Option<f64>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum RawRegion {
    Box {
        /// Lower corner [m].
        min: [f64; 3],
        /// Upper corner [m].
        max: [f64; 3],
    },
    /// Inside the first bowl wall, from its floor up to `z_max` (wall frame).
    Bowl {
        /// Top of the region, wall frame [m].
        z_max: f64,
    },
}

#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct RawNeighbour {
    /// Verlet skin [m]; default 0.1 x the largest diameter.
    #[serde(default)]
    pub skin: Option<f64>,
}

#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct RawOutput {
    /// Interval of particles.csv frames [s]; none when absent.
    #[serde(default)]
    pub particles_every: Option<f64>,
    /// Interval of timeseries.csv rows [s]; default duration / 200, at most a twentieth of a shaft period.
    #[serde(default)]
    pub timeseries_every: Option<f64>,
    /// Surface accounting on every wall and workpiece (default: on when the scene has workpieces).
    #[serde(default)]
    pub surfaces: Option<bool>,
}

#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct RawGuard {
    /// Stop when an overlap passes this fraction of the radius; default 0.5.
    #[serde(default)]
    pub max_overlap_ratio: Option<f64>,
    /// Stop when a sphere or part moves faster [m/s]; default 100.
    #[serde(default)]
    pub max_speed: Option<f64>,
    /// Steps between guard checks; default 10.
    #[serde(default)]
    pub check_every: Option<u64>,
}
