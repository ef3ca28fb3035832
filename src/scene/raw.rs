//! The preset file's schema as written (TOML, SI units unless a key names its unit). Unknown keys are
//! refused everywhere. [`super::Scene::from_raw`] validates it.

use serde::Deserialize;

fn default_seed() -> u64 {
    1
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawScene {
    pub format_version: u32,
    #[serde(default)]
    pub name: Option<String>,
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// [m/s^2]; default (0, 0, -9.81).
    #[serde(default)]
    pub gravity: Option<[f64; 3]>,
    /// Simulated time of the run stage [s] (after any fill and settle).
    pub duration: f64,
    #[serde(default)]
    pub time_step: RawTimeStep,
    #[serde(default)]
    pub contact: RawContact,
    pub materials: Vec<RawMaterial>,
    #[serde(default)]
    pub material_pairs: Vec<RawPair>,
    #[serde(default)]
    pub walls: Vec<RawWall>,
    #[serde(default)]
    pub particles: Vec<RawParticle>,
    #[serde(default)]
    pub fill: Option<RawFill>,
    #[serde(default)]
    pub neighbour: RawNeighbour,
    #[serde(default)]
    pub output: RawOutput,
    #[serde(default)]
    pub guard: RawGuard,
    #[serde(default)]
    pub container: Option<RawContainer>,
    #[serde(default)]
    pub drive: Option<RawDrive>,
    /// Parts in the media, whose surfaces are accounted (see `crate::surface`).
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
    /// Length unit of the file in m (0.001 for a file in mm).
    #[serde(default)]
    pub scale: Option<f64>,
    /// Where the file's origin goes, bowl frame [m].
    #[serde(default)]
    pub position: Option<[f64; 3]>,
    /// Rotation of the part about the bowl frame's x, then y, then z axis [deg].
    #[serde(default)]
    pub orientation_deg: Option<[f64; 3]>,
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
    #[serde(default)]
    pub supports: Vec<RawSupport>,
    #[serde(default)]
    pub support_rings: Vec<RawSupportRing>,
    #[serde(default)]
    pub prescribed: Option<RawPrescribed>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSupport {
    /// Attachment point, bowl frame [m].
    pub point: [f64; 3],
    pub direction: [f64; 3],
    pub stiffness: f64,
    pub damping: f64,
}

/// `count` equi-spaced supports on a circle about the axis. "vertical": one spring along z each;
/// "horizontal": a mount stiff in every horizontal direction (a radial and a tangential spring, each with
/// the given stiffness and damping).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSupportRing {
    pub kind: String,
    pub count: usize,
    pub radius: f64,
    /// Height of the attachments, bowl frame [m].
    pub z: f64,
    pub stiffness: f64,
    pub damping: f64,
    #[serde(default)]
    pub angle_deg: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawPrescribed {
    pub amplitude: f64,
    pub omega: f64,
    #[serde(default)]
    pub tilt_deg: f64,
    #[serde(default)]
    pub tilt_lag_deg: f64,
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
    #[serde(default)]
    pub ramp_time: f64,
    /// Bottom weight's lead over the top weight in the direction of rotation [deg].
    pub phase_deg: f64,
    pub arm_radius: f64,
    pub top_mass: f64,
    /// Above the CG [m].
    pub top_height: f64,
    pub bottom_mass: f64,
    /// Above the CG [m] (negative: below).
    pub bottom_height: f64,
}

#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct RawTimeStep {
    /// "auto" or seconds.
    #[serde(default)]
    pub dt: Option<toml::Value>,
    #[serde(default)]
    pub rayleigh_fraction: Option<f64>,
    #[serde(default)]
    pub hertz_fraction: Option<f64>,
    /// Expected impact speed for the Hertz contact time [m/s].
    #[serde(default)]
    pub impact_speed: Option<f64>,
    #[serde(default)]
    pub allow_unstable: bool,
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
    #[serde(default)]
    pub normal: Option<String>,
    #[serde(default)]
    pub tangential: Option<String>,
    #[serde(default)]
    pub rolling: Option<String>,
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
    pub name: String,
    pub young_modulus: f64,
    pub poisson_ratio: f64,
    pub density: f64,
    pub restitution: f64,
    pub friction: f64,
    #[serde(default)]
    pub rolling_friction: f64,
    /// Archard wear coefficient k of a surface of this material [-] (with `hardness`: wear volumes).
    #[serde(default)]
    pub wear_coefficient: Option<f64>,
    /// Hardness H [Pa] (Vickers, in Pa: HV x 9.807e6).
    #[serde(default)]
    pub hardness: Option<f64>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawPair {
    pub a: String,
    pub b: String,
    #[serde(default)]
    pub restitution: Option<f64>,
    #[serde(default)]
    pub friction: Option<f64>,
    #[serde(default)]
    pub rolling_friction: Option<f64>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum RawWall {
    Plane {
        point: [f64; 3],
        normal: [f64; 3],
        material: String,
        #[serde(default)]
        motion: Option<RawMotion>,
        /// Carried by the container (moves with the machine).
        #[serde(default)]
        on_container: bool,
    },
    Bowl {
        inner_radius: f64,
        outer_radius: f64,
        floor_z: f64,
        material: String,
        #[serde(default)]
        motion: Option<RawMotion>,
        /// Carried by the container (moves with the machine).
        #[serde(default)]
        on_container: bool,
    },
    Mesh {
        /// STL path, relative to the scene file.
        file: String,
        /// Length unit of the file in m (0.001 for a file in mm).
        #[serde(default)]
        scale: Option<f64>,
        #[serde(default)]
        offset: Option<[f64; 3]>,
        material: String,
        #[serde(default)]
        motion: Option<RawMotion>,
        /// Carried by the container (moves with the machine).
        #[serde(default)]
        on_container: bool,
    },
    /// An open box (floor and four sides) as a triangle mesh, built in memory.
    BoxMesh {
        min: [f64; 3],
        max: [f64; 3],
        /// Faces are split into squares of at most this side [m]; default: two triangles a face.
        #[serde(default)]
        cell: Option<f64>,
        material: String,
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
        amplitude: [f64; 3],
        omega: f64,
        #[serde(default)]
        phase_deg: f64,
    },
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawParticle {
    pub position: [f64; 3],
    #[serde(default)]
    pub velocity: [f64; 3],
    #[serde(default)]
    pub angular_velocity: [f64; 3],
    pub radius: f64,
    pub material: String,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFill {
    pub count: usize,
    pub material: String,
    #[serde(default)]
    pub radius: Option<f64>,
    #[serde(default)]
    pub radius_min: Option<f64>,
    #[serde(default)]
    pub radius_max: Option<f64>,
    pub region: RawRegion,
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
        min: [f64; 3],
        max: [f64; 3],
    },
    /// Inside the first bowl wall, from its floor up to `z_max` (wall frame).
    Bowl {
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
    /// Interval of timeseries.csv rows [s]; default duration / 200.
    #[serde(default)]
    pub timeseries_every: Option<f64>,
    /// Surface accounting on every wall and workpiece (default: on when the scene has workpieces).
    #[serde(default)]
    pub surfaces: Option<bool>,
}

#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct RawGuard {
    #[serde(default)]
    pub max_overlap_ratio: Option<f64>,
    #[serde(default)]
    pub max_speed: Option<f64>,
    #[serde(default)]
    pub check_every: Option<u64>,
}
