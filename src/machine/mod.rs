//! The vibratory finishing machine: the container (a 6-DOF rigid body carrying the bowl wall) on linear
//! spring-damper supports, shaken by an eccentric-weight drive, and loaded by the media (two-way coupling:
//! the media-wall contact forces and their moments about the centre of gravity act on the container).
//!
//! Three modes, each doing only its own work: `Fixed` (no container code in the step at all),
//! `Prescribed` (the bowl's pose is a function of time: a horizontal circle of amplitude A at omega plus a
//! small tilt whose axis turns at omega with a phase lag; for comparison with codes that can only move
//! walls), and `Dynamic` (the container is integrated with the media, in the same loop and with the same
//! integrator).
//!
//! Frames: the container's body frame is the bowl wall's frame (z along the shaft). `cg` is the centre of
//! gravity in that frame. The state is the CG's world position, the orientation (unit quaternion,
//! world from body), the CG velocity and the angular velocity (world frame). Euler's equations
//! `I_w dw/dt = T - w x I_w w` use the full inertia tensor turned into the world, `I_w = R I R^T`.
//!
//! Phase angle convention: the shaft turns counter-clockwise seen from above (+z, right hand); the bottom
//! weight leads the top weight by `phase` in the direction of rotation. At phase 0 the two weights are on
//! the same side. The paper (Table 1) gives only the magnitude, 67 deg; we take "lead" because
//! finishing-machine makers quote the lead angle of the bottom weight, and say so in every preset.

mod drive;
mod support;

pub use drive::{EccentricDrive, EccentricWeight};
pub mod linear;
pub use support::Support;

use crate::geometry::Wall;
use glam::{DMat3, DQuat, DVec3};

/// Prescribed bowl motion (a wall-moving code's view of the machine).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PrescribedMotion {
    /// Radius of the horizontal circle the bowl frame's origin moves on [m].
    pub amplitude: f64,
    /// [rad/s]
    pub omega: f64,
    /// Tilt angle [rad] (small).
    pub tilt: f64,
    /// How far the tilt lags the translation [rad].
    pub tilt_lag: f64,
    /// Height of the tilt's pivot on the axis, bowl frame [m].
    pub pivot_z: f64,
    /// Time from which the motion runs (the spin stage) [s].
    pub start_time: f64,
    /// Time over which the circle's radius and the tilt grow from 0 to full [s] (0: at once). A bed
    /// settled at rest would otherwise meet walls displaced by the whole radius and tilt in one step.
    pub ramp_time: f64,
}

/// The ramp's envelope `e(u) = u - sin(2 pi u) / (2 pi)` on `u = tau / T` in [0, 1] (1 after), and its
/// rate `de/dtau = (1 - cos(2 pi u)) / T`: zero at both ends, so the walls start and reach full motion
/// without a jump in position or velocity.
fn ramp(tau: f64, ramp_time: f64) -> (f64, f64) {
    if ramp_time <= 0.0 || tau >= ramp_time {
        return (1.0, 0.0);
    }
    let u = tau / ramp_time;
    let a = std::f64::consts::TAU * u;
    (u - a.sin() / std::f64::consts::TAU, (1.0 - a.cos()) / ramp_time)
}

impl PrescribedMotion {
    /// Rotation, translation of the bowl frame origin, its velocity and the angular velocity at time t.
    /// The rim dips in the horizontal direction psi = omega t - lag (rotation by `tilt` about
    /// h = z x e_psi, which lowers e_psi); the angular velocity is that of the turning axis to first order
    /// in the tilt (the O(tilt^2) spin about z is left out).
    /// During the ramp the radius and the tilt are scaled by its envelope e, and the velocities take the
    /// envelope's rate e' too (A e' along the radius; tilt e' about the tilt axis).
    pub fn pose(&self, t: f64) -> (DQuat, DVec3, DVec3, DVec3) {
        let t = (t - self.start_time).max(0.0);
        let w = self.omega;
        let (e, de) = ramp(t, self.ramp_time);
        let (amplitude, tilt) = (self.amplitude * e, self.tilt * e);
        let (s, c) = (w * t).sin_cos();
        let centre = DVec3::new(amplitude * c, amplitude * s, 0.0);
        let v_centre = DVec3::new(-amplitude * w * s, amplitude * w * c, 0.0) + DVec3::new(c, s, 0.0) * (self.amplitude * de);
        let psi = w * t - self.tilt_lag;
        let (sp, cp) = psi.sin_cos();
        let h = DVec3::new(-sp, cp, 0.0);
        // a rotation by +tilt about h lowers e_psi (Rodrigues: h x e_psi = -z)
        let rot = DQuat::from_axis_angle(h, tilt);
        let omega = DVec3::new(-cp, -sp, 0.0) * (tilt * w) + h * (self.tilt * de);
        let pivot = DVec3::new(0.0, 0.0, self.pivot_z);
        // x_world = centre + pivot + R (x_body - pivot)
        let translation = centre + pivot - rot * pivot;
        let velocity = v_centre + omega.cross(translation - (centre + pivot));
        (rot, translation, velocity, omega)
    }
}

/// The dynamic container and what it carries.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Container {
    /// Mass with the exciter [kg].
    pub mass: f64,
    /// Inertia tensor about the CG in body axes [kg m^2].
    pub inertia: DMat3,
    /// Centre of gravity in the body (bowl) frame [m].
    pub cg: DVec3,
    /// CG position [m], orientation (world from body), CG velocity [m/s], angular velocity [rad/s].
    pub position: DVec3,
    pub rotation: DQuat,
    pub velocity: DVec3,
    pub angular_velocity: DVec3,
    /// Reference pose of the CG (springs unloaded: the supports' rest points are taken here).
    pub reference_position: DVec3,
    pub supports: Vec<Support>,
    pub drive: Option<EccentricDrive>,
    /// Whether the drive turns (off during the fill).
    pub drive_on: bool,
    /// Total force on the container and moment about the CG at the last evaluation [N], [N m].
    pub force: DVec3,
    pub torque: DVec3,
    /// Work done on the container by the drive so far, and by the support dampers (<= 0) [J].
    pub drive_work: f64,
    pub damper_work: f64,
    /// Drive and damper load of the previous evaluation, for the trapezoidal work sum.
    #[serde(default)]
    pub last_loads: [DVec3; 3],
}

impl Container {
    /// Position of a body-frame point in the world.
    pub fn world_point(&self, body: DVec3) -> DVec3 {
        self.position + self.rotation * (body - self.cg)
    }

    /// Velocity of a body-frame point.
    pub fn point_velocity(&self, body: DVec3) -> DVec3 {
        self.velocity + self.angular_velocity.cross(self.rotation * (body - self.cg))
    }

    /// World pose of the bowl frame: rotation and origin.
    pub fn frame(&self) -> (DQuat, DVec3) {
        (self.rotation, self.world_point(DVec3::ZERO))
    }

    fn inertia_world(&self) -> DMat3 {
        crate::integrate::rigid::inertia_world(self.inertia, self.rotation)
    }

    /// Forces and moments at the current state: gravity, supports, drive (at time t, with angular
    /// acceleration `alpha`), and the media's reaction on the carried walls.
    pub fn evaluate(&mut self, gravity: DVec3, t: f64, walls: &[Wall], carried: &[usize], dt: f64) {
        let mut f = gravity * self.mass;
        let mut m = DVec3::ZERO;
        let mut damper_power = 0.0;
        for s in &self.supports {
            let p = self.world_point(s.point);
            let v = self.point_velocity(s.point);
            let stretch = (p - s.rest_world).dot(s.direction);
            let rate = v.dot(s.direction);
            let fs = s.direction * (-s.stiffness * stretch - s.damping * rate);
            damper_power -= s.damping * rate * rate;
            f += fs;
            m += (p - self.position).cross(fs);
        }
        let (mut fd, mut md) = (DVec3::ZERO, DVec3::ZERO);
        if let (Some(d), true) = (&self.drive, self.drive_on) {
            (fd, md) = d.load(t, self.rotation);
            f += fd;
            m += md;
        }
        // Work over the step just taken: the mean of the loads at its two ends times the displacement
        // (v and w are the half-step velocities that moved the container), the sum that matches velocity
        // Verlet's discrete energy to O(dt^3) per step.
        let [f_prev, m_prev, _] = self.last_loads;
        let drive_power = 0.5 * ((f_prev + fd).dot(self.velocity) + (m_prev + md).dot(self.angular_velocity));
        self.last_loads = [fd, md, DVec3::ZERO];
        for &w in carried {
            let wall = &walls[w];
            f += wall.state.reaction_force;
            m += wall.state.reaction_torque + (wall.state.translation - self.position).cross(wall.state.reaction_force);
        }
        self.force = f;
        self.torque = m;
        // powers with the (half-step) velocities of this evaluation; summed over dt
        self.drive_work += drive_power * dt;
        self.damper_work += damper_power * dt;
    }

    /// `v += h F/M`, `w += h I_w^-1 (T - w x I_w w)`.
    pub fn kick(&mut self, h: f64) {
        crate::integrate::rigid::kick(&mut self.velocity, &mut self.angular_velocity, self.force, self.torque, self.mass, self.inertia, self.rotation, h);
    }

    /// `x += dt v`, `q = exp(w dt) q`.
    pub fn drift(&mut self, dt: f64) {
        crate::integrate::rigid::drift(&mut self.position, &mut self.rotation, self.velocity, self.angular_velocity, dt);
    }

    pub fn kinetic_energy(&self) -> f64 {
        0.5 * self.mass * self.velocity.length_squared() + 0.5 * self.angular_velocity.dot(self.inertia_world() * self.angular_velocity)
    }

    /// Elastic energy of the supports (from their unloaded length) [J].
    pub fn spring_energy(&self) -> f64 {
        self.supports
            .iter()
            .map(|s| {
                let stretch = (self.world_point(s.point) - s.rest_world).dot(s.direction);
                0.5 * s.stiffness * stretch * stretch
            })
            .sum()
    }

    /// Displacement of the CG from its reference and rotation vector from the reference orientation.
    pub fn displacement(&self) -> (DVec3, DVec3) {
        (self.position - self.reference_position, self.rotation.to_scaled_axis())
    }

    /// Total vertical stiffness of the supports [N/m].
    pub fn vertical_stiffness(&self) -> f64 {
        self.supports.iter().map(|s| s.stiffness * s.direction.z * s.direction.z).sum()
    }

    /// Moves the container to its static equilibrium under its own weight plus `extra_mass` (placed at the
    /// CG), so that a run does not start with a drop: a vertical offset `-(M + m) g / k_z`.
    pub fn settle_statically(&mut self, gravity: DVec3, extra_mass: f64) {
        let kz = self.vertical_stiffness();
        if kz > 0.0 {
            self.position = self.reference_position + DVec3::new(0.0, 0.0, (self.mass + extra_mass) * gravity.z / kz);
        }
    }
}

/// How the bowl moves.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub enum Machine {
    /// The bowl does not move (no container work in the step).
    #[default]
    Fixed,
    Prescribed {
        motion: PrescribedMotion,
        /// Walls carried (their body-frame pose is their rest pose).
        carried: Vec<usize>,
        /// Rest pose of each carried wall.
        rest: Vec<(DQuat, DVec3)>,
        running: bool,
    },
    Dynamic {
        container: Box<Container>,
        carried: Vec<usize>,
    },
}

/// How a machine read from a file differs from the scene's ([`Machine::check_like`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum MachineMismatch {
    #[error("its machine (mode, carried walls, supports or drive) is not this scene's")]
    Build,
    #[error("its container state is not finite")]
    NotFinite,
}

impl Machine {
    /// Moves the carried walls to the machine's pose at time t.
    pub fn place_walls(&self, walls: &mut [Wall], t: f64) {
        match self {
            Machine::Fixed => {}
            Machine::Prescribed { motion, carried, rest, running } => {
                let (r, tr, v, w) = if *running { motion.pose(t) } else { (DQuat::IDENTITY, DVec3::ZERO, DVec3::ZERO, DVec3::ZERO) };
                for (k, &i) in carried.iter().enumerate() {
                    let (r0, t0) = rest[k];
                    let wall = &mut walls[i];
                    wall.state.rotation = r * r0;
                    wall.state.translation = tr + r * t0;
                    wall.state.velocity = v + w.cross(wall.state.translation - tr);
                    wall.state.angular_velocity = w;
                }
            }
            Machine::Dynamic { container, carried } => {
                let (r, origin) = container.frame();
                let v0 = container.point_velocity(DVec3::ZERO);
                for &i in carried {
                    let wall = &mut walls[i];
                    wall.state.rotation = r;
                    wall.state.translation = origin;
                    wall.state.velocity = v0;
                    wall.state.angular_velocity = container.angular_velocity;
                }
            }
        }
    }

    /// Whether a machine read from a file (a checkpoint) is built as this one: the same mode, carried
    /// walls, supports and drive weights, and a finite state. Returns what differs.
    pub fn check_like(&self, scene: &Machine) -> std::result::Result<(), MachineMismatch> {
        let same = match (self, scene) {
            (Machine::Fixed, Machine::Fixed) => true,
            (Machine::Prescribed { carried: a, rest: ra, .. }, Machine::Prescribed { carried: b, rest: rb, .. }) => a == b && ra.len() == rb.len(),
            (Machine::Dynamic { container: a, carried: ca }, Machine::Dynamic { container: b, carried: cb }) => {
                let weights = |c: &Container| c.drive.as_ref().map(|d| d.weights.len());
                ca == cb && a.supports.len() == b.supports.len() && weights(a) == weights(b)
            }
            _ => false,
        };
        if !same {
            return Err(MachineMismatch::Build);
        }
        if let Some(c) = self.container() {
            let state = [c.position, c.velocity, c.angular_velocity, c.force, c.torque];
            if !(state.iter().all(|v| v.is_finite()) && c.rotation.is_finite() && c.mass > 0.0 && c.mass.is_finite()) {
                return Err(MachineMismatch::NotFinite);
            }
        }
        Ok(())
    }

    pub fn container(&self) -> Option<&Container> {
        match self {
            Machine::Dynamic { container, .. } => Some(container),
            _ => None,
        }
    }

    pub fn container_mut(&mut self) -> Option<&mut Container> {
        match self {
            Machine::Dynamic { container, .. } => Some(container),
            _ => None,
        }
    }

    /// Turns the drive (or the prescribed motion) on from time `t`.
    pub fn start_spin(&mut self, t: f64) {
        match self {
            Machine::Fixed => {}
            Machine::Prescribed { motion, running, .. } => {
                motion.start_time = t;
                *running = true;
            }
            Machine::Dynamic { container, .. } => {
                if let Some(d) = &mut container.drive {
                    d.start_time = t;
                }
                container.drive_on = true;
            }
        }
    }

    /// Takes the shaft speed and phase angle of `other` (the same machine re-read with new operating
    /// conditions) at time t: the shaft angle goes on without a jump (see [`EccentricDrive::set_speed`]).
    /// The container's state (pose, velocity) and everything else are kept.
    pub fn take_operating_point(&mut self, other: &Machine, t: f64) {
        match (self, other) {
            (Machine::Dynamic { container, .. }, Machine::Dynamic { container: new, .. }) => {
                if let (Some(d), Some(n)) = (container.drive.as_mut(), new.drive.as_ref()) {
                    if d.omega != n.omega {
                        if container.drive_on {
                            d.set_speed(t, n.omega);
                        } else {
                            d.omega = n.omega;
                        }
                    }
                    if let Some(phase) = n.phase() {
                        d.set_phase(phase);
                    }
                }
            }
            (Machine::Prescribed { motion, running, .. }, Machine::Prescribed { motion: new, .. }) => {
                if motion.omega != new.omega && *running && new.omega > 0.0 {
                    let psi = (motion.omega * (t - motion.start_time).max(0.0)).rem_euclid(std::f64::consts::TAU);
                    motion.start_time = t - psi / new.omega;
                }
                motion.omega = new.omega;
            }
            _ => {}
        }
    }

    /// Phase angle of the drive [rad], where it has one.
    pub fn phase(&self) -> Option<f64> {
        self.container().and_then(|c| c.drive.as_ref()).and_then(|d| d.phase())
    }

    /// How long the drive takes to reach its speed after the spin starts [s] (0 without a ramp).
    pub fn ramp_time(&self) -> f64 {
        match self {
            Machine::Prescribed { motion, .. } => motion.ramp_time,
            _ => self.container().and_then(|c| c.drive.as_ref()).map_or(0.0, |d| d.ramp_time),
        }
    }

    /// Shaft speed [rad/s] when spinning, for period averages.
    pub fn omega(&self) -> Option<f64> {
        match self {
            Machine::Fixed => None,
            Machine::Prescribed { motion, .. } => Some(motion.omega),
            Machine::Dynamic { container, .. } => container.drive.as_ref().map(|d| d.omega),
        }
    }
}
