//! What a viewer shows of one moment of a run: [`Snapshot`] (particles, contact-force network, walls,
//! container, surfaces), built from the engine by [`fill_snapshot`]. The live thread publishes them to
//! the app; a Rerun stream logs them. Nothing here knows of windows.

use super::run::Stage;
use crate::error::{Error, Result};
use crate::machine::Machine;
use crate::scene::{OperatingPoint, Scene};
use crate::step::{ContactForce, Stepper};
use crate::world::World;
use glam::{DQuat, DVec3};
use std::sync::Arc;

/// Which contacts a frame's force network carries.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum NetworkThreshold {
    /// The strong network: contacts at or above the frame's mean contact force, the part of the contacts
    /// that carries most of the load (Radjai et al., Phys. Rev. Lett. 80, 61, 1998). It follows the bed
    /// as it is filled, shaken or stiffened, so the network shows at any scale.
    #[default]
    StrongNetwork,
    /// Contacts at or above this force [N].
    Newtons(f64),
}

impl NetworkThreshold {
    /// The threshold in newtons for these contacts.
    pub fn resolve(self, forces: &[ContactForce]) -> f64 {
        match self {
            NetworkThreshold::Newtons(f) => f.max(0.0),
            NetworkThreshold::StrongNetwork if forces.is_empty() => 0.0,
            NetworkThreshold::StrongNetwork => forces.iter().map(|c| c.force).sum::<f64>() / forces.len() as f64,
        }
    }
}

impl std::str::FromStr for NetworkThreshold {
    type Err = Error;
    /// `mean` (the strong network) or a force in newtons.
    fn from_str(s: &str) -> Result<Self> {
        if s == "mean" {
            return Ok(NetworkThreshold::StrongNetwork);
        }
        match s.parse::<f64>() {
            Ok(f) if f.is_finite() && f >= 0.0 => Ok(NetworkThreshold::Newtons(f)),
            _ => Err(Error::invalid("--rerun-contacts", s, "not a contact threshold", "give `mean` (the strong network) or a force in newtons, e.g. 0.02")),
        }
    }
}

/// The most contact lines a frame carries: a bed of 1e5 media has ~3e5 contacts, and a frame of them all
/// costs the viewer more than it shows; the strongest are kept.
pub const MAX_NETWORK_LINES: usize = 50_000;

/// The contacts at or above `threshold` [N], the strongest [`MAX_NETWORK_LINES`] where there are more.
fn force_network(forces: &[ContactForce], threshold: f64, out: &mut Vec<ContactLine>) {
    out.clear();
    out.extend(forces.iter().filter(|c| c.force >= threshold).map(|c| ContactLine {
        a: c.a.as_vec3().to_array(),
        b: c.b.as_vec3().to_array(),
        force: c.force as f32,
        wall: c.j.is_none(),
    }));
    if out.len() > MAX_NETWORK_LINES {
        out.select_nth_unstable_by(MAX_NETWORK_LINES, |x, y| y.force.total_cmp(&x.force));
        out.truncate(MAX_NETWORK_LINES);
    }
}

/// Turns of a drawn support spring.
pub const SPRING_TURNS: usize = 7;
/// The radius of a drawn support spring's coil [m] (the paper machine's springs are a few cm across).
pub const SPRING_COIL_RADIUS: f32 = 0.015;

/// A support spring drawn as a coil from `a` to `b` [m]: straight leads (a tenth of the length each),
/// then [`SPRING_TURNS`] turns of a helix of radius [`SPRING_COIL_RADIUS`] about the axis, 12 points a
/// turn.
pub fn spring_coil(a: [f32; 3], b: [f32; 3]) -> Vec<[f32; 3]> {
    let (turns, coil_radius) = (SPRING_TURNS, SPRING_COIL_RADIUS);
    let (a, b) = (glam::Vec3::from_array(a), glam::Vec3::from_array(b));
    let axis = b - a;
    let Some(dir) = axis.try_normalize() else { return vec![a.to_array(), b.to_array()] };
    let (u, v) = dir.any_orthonormal_pair();
    let (start, end) = (a + 0.1 * axis, a + 0.9 * axis);
    let n = 12 * turns;
    let mut out = Vec::with_capacity(n + 3);
    out.push(a.to_array());
    for k in 0..=n {
        let f = k as f32 / n as f32;
        let phi = std::f32::consts::TAU * turns as f32 * f;
        // the radius grows over the first half turn and shrinks over the last, so the coil meets its leads
        let fade = (2.0 * turns as f32 * f.min(1.0 - f)).min(1.0);
        out.push((start.lerp(end, f) + coil_radius * fade * (phi.cos() * u + phi.sin() * v)).to_array());
    }
    out.push(b.to_array());
    out
}

/// One contact of the force network, in single precision for drawing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactLine {
    pub a: [f32; 3],
    pub b: [f32; 3],
    /// Elastic normal force [N].
    pub force: f32,
    pub wall: bool,
}

impl Snapshot {
    /// The range of the contact forces in the frame's force network [N] (`None` without contacts): the
    /// ends of its width and colour scales, in the app and in Rerun.
    pub fn network_range(&self) -> Option<(f32, f32)> {
        let (lo, hi) = self.contacts.iter().fold((f32::MAX, f32::MIN), |(lo, hi), c| (lo.min(c.force), hi.max(c.force)));
        (lo <= hi).then_some((lo, hi))
    }
}

/// A wall as drawn: its shape and pose now, and its rest pose (for the magnified displacement).
#[derive(Debug, Clone)]
pub struct WallView {
    pub shape: crate::geometry::WallShape,
    pub rotation: DQuat,
    pub translation: DVec3,
    pub rest_translation: DVec3,
    pub on_container: bool,
}

/// The container's motion (present only for a dynamic or prescribed machine).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContainerView {
    /// Displacement of the container's reference point from rest [m].
    pub displacement: DVec3,
    /// Rotation vector from rest [rad] (tilt about x and y, yaw about z).
    pub tilt: DVec3,
    /// Shaft angle [rad] (0 before the spin).
    pub shaft_angle: f64,
}

/// The engine's spheres on a device (the GPU backend's buffer, type-erased: the engine names no GPU
/// crate; the app downcasts it to `gpu::DeviceParticles`). Shared, not copied.
#[derive(Clone)]
pub struct DeviceParticles(pub Arc<dyn std::any::Any + Send + Sync>);

impl std::fmt::Debug for DeviceParticles {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("DeviceParticles")
    }
}

/// Everything a viewer shows of one moment; published whole, never mutated after.
#[derive(Debug, Clone)]
pub struct Snapshot {
    /// Where the spheres are now, on the viewer's device, when the engine runs there (the GPU backend on
    /// a device shared with the app): draw them from it, with no copy back.
    pub device_particles: Option<DeviceParticles>,
    /// Counts publications (a viewer sees whether it is new).
    pub seq: u64,
    pub scene_name: String,
    pub running: bool,
    pub stage: Stage,
    pub time: f64,
    pub step: u64,
    pub dt: f64,
    /// The stability limit of the scene at this operating point [s].
    pub dt_limit: f64,
    /// Centres [m], radii [m] and speeds [m/s], in the engine's order. With `device_particles`, these
    /// (and the contacts and flow figures) are refreshed only a few times a second.
    pub positions: Vec<[f32; 3]>,
    pub radii: Vec<f32>,
    pub speeds: Vec<f32>,
    /// Each sphere's id, in the same order (a viewer that follows spheres shows them in id order).
    pub ids: Vec<u32>,
    /// Sum of the normal contact forces on each sphere [N] (colour by contact force).
    pub contact_load: Vec<f32>,
    /// Contacts above the threshold.
    pub contacts: Vec<ContactLine>,
    /// Contacts in all (above any threshold).
    pub contact_count: usize,
    pub walls: Vec<WallView>,
    pub container: Option<ContainerView>,
    pub kinetic_energy: f64,
    /// Period-free instantaneous mean circulation and roll-over speed in the bowl [m/s].
    pub circulation: f64,
    pub rollover: f64,
    pub steps_per_second: f64,
    pub particle_steps_per_second: f64,
    /// Simulated seconds per wall second.
    pub real_time_factor: f64,
    /// The operating point in effect, read back from the engine (the phase from the drive's weights).
    pub operating_point: Option<OperatingPoint>,
    /// A blow-up or a refused change, with its cause and fix; the app shows it and stays up.
    pub error: Option<String>,
    /// The last notice (e.g. a re-derived dt).
    pub notice: Option<String>,
    /// The engine that runs the step (`cpu`, `gpu (ADAPTER)`), and why where it is not the one asked for.
    pub engine: String,
    /// Smallest contact force in `contacts` [N] (the threshold resolved for this frame).
    pub contact_threshold: f64,
    /// Each support spring: its attachment on the container and its seat on the ground [m].
    pub springs: Vec<[[f32; 3]; 2]>,
    /// What the media have done to each wall and workpiece so far (empty without surface accounting).
    pub surfaces: Vec<SurfaceView>,
}

/// One accounted surface for a viewer: per triangle (meshes only) its intensity fields, and its rates.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SurfaceView {
    /// The wall it is (index into `walls`).
    pub wall: usize,
    pub name: String,
    /// Per triangle, each of [`crate::surface::Intensity::ALL`] (empty for an analytic wall).
    pub fields: [Vec<f32>; 3],
    /// Impact energy and sliding work per second of accounted time [W].
    pub impact_power: f64,
    pub sliding_power: f64,
    /// Accounted time [s].
    pub seconds: f64,
}

impl Snapshot {
    pub fn empty(scene_name: String) -> Self {
        Snapshot {
            device_particles: None,
            seq: 0,
            scene_name,
            running: false,
            stage: Stage::Filling,
            time: 0.0,
            step: 0,
            dt: 0.0,
            dt_limit: 0.0,
            positions: Vec::new(),
            radii: Vec::new(),
            speeds: Vec::new(),
            ids: Vec::new(),
            contact_load: Vec::new(),
            contacts: Vec::new(),
            contact_count: 0,
            walls: Vec::new(),
            container: None,
            kinetic_energy: 0.0,
            circulation: 0.0,
            rollover: 0.0,
            steps_per_second: 0.0,
            particle_steps_per_second: 0.0,
            real_time_factor: 0.0,
            operating_point: None,
            error: None,
            notice: None,
            engine: String::new(),
            contact_threshold: 0.0,
            springs: Vec::new(),
            surfaces: Vec::new(),
        }
    }
}

/// Fills a snapshot's state from the engine (everything but the live thread's own fields: seq, running,
/// rates, notices). `forces` is scratch. Used by the live thread and by the headless frame sinks.
pub fn fill_snapshot(s: &mut Snapshot, stepper: &dyn Stepper, scene: &Scene, network: NetworkThreshold, forces: &mut Vec<ContactForce>) {
    let w: &World = stepper.world();
    let p = &w.particles;
    s.scene_name = scene.name.clone();
    s.time = w.time;
    s.step = w.step;
    s.dt = stepper.dt();
    s.dt_limit = scene.time_step.limit;
    s.positions = p.pos.iter().map(|x| x.as_vec3().to_array()).collect();
    s.radii = p.radius.iter().map(|&r| r as f32).collect();
    s.speeds = p.vel.iter().map(|v| v.length() as f32).collect();
    s.ids.clone_from(&p.id);
    forces.clear();
    stepper.contact_forces(0.0, forces);
    s.contact_count = forces.len();
    let mut load = vec![0.0f32; p.len()];
    for c in forces.iter() {
        load[c.i as usize] += c.force as f32;
        if let Some(j) = c.j {
            load[j as usize] += c.force as f32;
        }
    }
    s.contact_load = load;
    s.contact_threshold = network.resolve(forces);
    force_network(forces, s.contact_threshold, &mut s.contacts);
    let carried: Vec<usize> = match &w.machine {
        Machine::Dynamic { carried, .. } | Machine::Prescribed { carried, .. } => carried.clone(),
        Machine::Fixed => Vec::new(),
    };
    s.walls = w
        .walls
        .iter()
        .enumerate()
        .map(|(k, wall)| WallView {
            shape: wall.shape.clone(),
            rotation: wall.state.rotation,
            translation: wall.state.translation,
            rest_translation: wall.state.rest_translation,
            on_container: carried.contains(&k),
        })
        .collect();
    let m = super::run::machine_sample(stepper, w.walls.iter().position(|x| matches!(x.shape, crate::geometry::WallShape::Bowl(_))));
    s.container = None;
    s.springs.clear();
    if !matches!(w.machine, Machine::Fixed) {
        s.container = Some(ContainerView {
            displacement: DVec3::new(m.coords[0], m.coords[1], m.coords[2]),
            tilt: DVec3::new(m.coords[3], m.coords[4], m.coords[5]),
            shaft_angle: m.shaft,
        });
    }
    if let Some(c) = w.machine.container() {
        for sp in &c.supports {
            // drawn from the attachment to a seat 80 mm back along the spring's axis from its rest position
            s.springs.push([c.world_point(sp.point).as_vec3().to_array(), (sp.rest_world - sp.direction * 0.08).as_vec3().to_array()]);
        }
    }
    s.circulation = m.flow.circulation;
    s.rollover = m.flow.rollover;
    let (t, r) = p.kinetic_energy();
    s.kinetic_energy = t + r;
    fill_surfaces(&mut s.surfaces, w, stepper.surfaces());
}

/// The snapshot's surface views from the engine's accounts.
fn fill_surfaces(out: &mut Vec<SurfaceView>, w: &World, accounts: Option<&crate::surface::SurfaceAccounts>) {
    use crate::surface::Intensity;
    out.clear();
    let Some(acc) = accounts else { return };
    for (k, (wall, cells)) in w.walls.iter().zip(&acc.walls).enumerate() {
        let fields = match &wall.shape {
            crate::geometry::WallShape::Mesh(m) => {
                Intensity::ALL.map(|i| cells.iter().enumerate().map(|(t, c)| i.of(c, m.triangle_area(t), acc.seconds) as f32).collect())
            }
            _ => Default::default(),
        };
        let total = acc.wall_total(k);
        let rate = |x: f64| if acc.seconds > 0.0 { x / acc.seconds } else { 0.0 };
        out.push(SurfaceView {
            wall: k,
            name: wall.name.clone(),
            fields,
            impact_power: rate(total.impact_energy),
            sliding_power: rate(total.sliding_work),
            seconds: acc.seconds,
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn contact(force: f64) -> ContactForce {
        ContactForce { a: DVec3::ZERO, b: DVec3::X, i: 0, j: Some(1), force }
    }

    /// The strong network is every contact at or above the mean force; a threshold in newtons is that
    /// force; the text forms parse and bad ones are refused by name.
    #[test]
    fn the_network_threshold_resolves_and_parses() {
        let forces: Vec<ContactForce> = [1.0, 2.0, 3.0, 10.0].map(contact).to_vec();
        assert_eq!(NetworkThreshold::StrongNetwork.resolve(&forces), 4.0);
        assert_eq!(NetworkThreshold::StrongNetwork.resolve(&[]), 0.0);
        assert_eq!(NetworkThreshold::Newtons(0.5).resolve(&forces), 0.5);
        let mut lines = Vec::new();
        force_network(&forces, 4.0, &mut lines);
        assert_eq!(lines.iter().map(|l| l.force).collect::<Vec<_>>(), vec![10.0]);
        assert_eq!("mean".parse::<NetworkThreshold>().ok(), Some(NetworkThreshold::StrongNetwork));
        assert_eq!("0.02".parse::<NetworkThreshold>().ok(), Some(NetworkThreshold::Newtons(0.02)));
        for bad in ["-1", "NaN", "inf", "strong"] {
            let e = bad.parse::<NetworkThreshold>().unwrap_err().to_string();
            assert!(e.contains("--rerun-contacts") && e.contains("mean"), "{bad}: {e}");
        }
    }

    /// A drawn spring starts and ends at its two points, its coil stays within its radius of the axis
    /// and reaches it, and it turns SPRING_TURNS times about the axis.
    #[test]
    fn a_spring_coil_joins_its_ends_and_turns_about_its_axis() {
        let (a, b) = ([0.1, 0.0, 0.0], [0.1, 0.0, -0.08]);
        let coil = spring_coil(a, b);
        assert_eq!((coil[0], coil[coil.len() - 1]), (a, b));
        let off_axis: Vec<glam::Vec2> = coil.iter().map(|p| glam::Vec2::new(p[0] - 0.1, p[1])).collect();
        let widest = off_axis.iter().map(|v| v.length()).fold(0.0f32, f32::max);
        assert!((widest - SPRING_COIL_RADIUS).abs() < 1e-6, "{widest}");
        // the winding number about the axis: the sum of the angle steps where the coil is off the axis
        // (the first and the last step start or end on it: 2 of the 12 steps a turn are not counted)
        let turned: f32 = off_axis.windows(2).filter(|w| w[0].length() > 1e-4 && w[1].length() > 1e-4).map(|w| w[0].angle_to(w[1])).sum();
        let turns = (turned / std::f32::consts::TAU).abs();
        assert!((turns - (SPRING_TURNS as f32 - 2.0 / 12.0)).abs() < 1e-3, "{turns} turns");
    }
}
