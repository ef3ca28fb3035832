//! The machine on the device: the dynamic container's state and constants as `shaders/dem_machine.wgsl`
//! holds them, and the per-step schedule the host writes before a batch (the shaft's angle for a dynamic
//! container, the walls' poses for a prescribed motion: both functions of time alone, computed in f64).

use crate::machine::{Container, Machine};
use glam::{DMat3, DQuat, DVec3};

/// The most supports and drive weights the device's container takes.
pub const MAX_SUPPORTS: usize = 16;
pub const MAX_WEIGHTS: usize = 4;

#[repr(C)]
#[derive(Debug, Clone, Copy, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct SupportGpu {
    arm: [f32; 4],
    dir: [f32; 4],
    offset: [f32; 4],
}

/// `MachineState` of shaders/dem_machine.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub struct MachineGpu {
    disp: [f32; 4],
    q: [f32; 4],
    vel: [f32; 4],
    omega: [f32; 4],
    force: [f32; 4],
    torque: [f32; 4],
    last_drive_f: [f32; 4],
    last_drive_m: [f32; 4],
    pub work: [f32; 4],
    pub shaft: [f32; 4],
    info: [u32; 4],
    mass_gravity: [f32; 4],
    inertia: [[f32; 4]; 3],
    inv_inertia: [[f32; 4]; 3],
    origin_arm: [f32; 4],
    origin_hi: [f32; 4],
    origin_lo: [f32; 4],
    supports: [SupportGpu; MAX_SUPPORTS],
    weights: [[f32; 4]; MAX_WEIGHTS],
}

impl Default for MachineGpu {
    fn default() -> Self {
        bytemuck::Zeroable::zeroed()
    }
}

fn v4(v: DVec3) -> [f32; 4] {
    [v.x as f32, v.y as f32, v.z as f32, 0.0]
}

fn d3(a: [f32; 4]) -> DVec3 {
    DVec3::new(a[0] as f64, a[1] as f64, a[2] as f64)
}

fn columns(m: DMat3) -> [[f32; 4]; 3] {
    [v4(m.x_axis), v4(m.y_axis), v4(m.z_axis)]
}

/// Byte offsets of the fields the host writes during a run.
pub const SHAFT_OFFSET: u64 = std::mem::offset_of!(MachineGpu, shaft) as u64;
pub const WORK_OFFSET: u64 = std::mem::offset_of!(MachineGpu, work) as u64;

impl MachineGpu {
    /// The device's form of `c` at time `t`, carrying the walls of `carried`.
    pub fn new(c: &Container, carried: &[usize], gravity: DVec3, t: f64) -> MachineGpu {
        // the scalar part is taken >= 0 on the device (q and -q are one rotation)
        let q = if c.rotation.w < 0.0 { -c.rotation } else { c.rotation };
        let mut m = MachineGpu {
            disp: v4(c.position - c.reference_position),
            q: [q.x as f32, q.y as f32, q.z as f32, 0.0],
            vel: v4(c.velocity),
            omega: v4(c.angular_velocity),
            force: v4(c.force),
            torque: v4(c.torque),
            last_drive_f: v4(c.last_loads[0]),
            last_drive_m: v4(c.last_loads[1]),
            work: [0.0; 4],
            shaft: shaft(c, t),
            info: [carried.iter().fold(0, |m, &w| m | (1u32 << w)), c.supports.len() as u32, c.drive.as_ref().map_or(0, |d| d.weights.len() as u32), 0],
            mass_gravity: [c.mass as f32, gravity.x as f32, gravity.y as f32, gravity.z as f32],
            inertia: columns(c.inertia),
            inv_inertia: columns(c.inertia.inverse()),
            origin_arm: v4(-c.cg),
            ..Default::default()
        };
        let (hi, lo) = super::split(c.reference_position - c.cg);
        m.origin_hi = [hi.x, hi.y, hi.z, 0.0];
        m.origin_lo = [lo.x, lo.y, lo.z, 0.0];
        for (k, s) in c.supports.iter().enumerate() {
            let arm = s.point - c.cg;
            m.supports[k] = SupportGpu {
                arm: [arm.x as f32, arm.y as f32, arm.z as f32, s.stiffness as f32],
                dir: [s.direction.x as f32, s.direction.y as f32, s.direction.z as f32, s.damping as f32],
                offset: v4(c.reference_position + arm - s.rest_world),
            };
        }
        for (k, w) in c.drive.iter().flat_map(|d| &d.weights).enumerate() {
            m.weights[k] = [(w.mass * w.arm_radius) as f32, w.arm_radius as f32, w.height as f32, w.angle_offset as f32];
        }
        m
    }

    /// Brings the host's container up to the device's state; the work done since the last read is added.
    pub fn store_into(&self, c: &mut Container) {
        c.position = c.reference_position + d3(self.disp);
        let v = d3(self.q);
        c.rotation = DQuat::from_xyzw(v.x, v.y, v.z, (1.0 - v.length_squared()).max(0.0).sqrt());
        c.velocity = d3(self.vel);
        c.angular_velocity = d3(self.omega);
        c.force = d3(self.force);
        c.torque = d3(self.torque);
        c.last_loads = [d3(self.last_drive_f), d3(self.last_drive_m), DVec3::ZERO];
        c.drive_work += self.work[0] as f64;
        c.damper_work += self.work[1] as f64;
    }
}

/// The shaft at time t as the device reads it: angle mod 2 pi, speed, angular acceleration, 1 if it turns.
pub fn shaft(c: &Container, t: f64) -> [f32; 4] {
    match (&c.drive, c.drive_on) {
        (Some(d), true) => {
            let (psi, w, alpha) = d.shaft(t);
            [psi.rem_euclid(std::f64::consts::TAU) as f32, w as f32, alpha as f32, 1.0]
        }
        _ => [0.0; 4],
    }
}

/// What the device's container cannot take, named.
pub fn check(machine: &Machine, walls: usize) -> Result<(), String> {
    if let Machine::Dynamic { container, carried } = machine {
        if container.supports.len() > MAX_SUPPORTS {
            return Err(format!("the GPU backend's container takes at most {MAX_SUPPORTS} supports; this one has {}", container.supports.len()));
        }
        let weights = container.drive.as_ref().map_or(0, |d| d.weights.len());
        if weights > MAX_WEIGHTS {
            return Err(format!("the GPU backend's drive takes at most {MAX_WEIGHTS} weights; this one has {weights}"));
        }
        if carried.iter().any(|&w| w >= walls) {
            return Err("the container carries a wall the scene does not have".into());
        }
    }
    Ok(())
}
