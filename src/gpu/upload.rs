//! What goes up to the device: the spheres, the pair table, the walls, the machine and the walls'
//! time schedule of a batch.

use super::*;

impl GpuEngine {
    /// The mirror's spheres into the device's slots, in the device's order (`order`).
    pub(super) fn upload_particles(&mut self) {
        let p = &self.world.particles;
        let data: Vec<ParticleGpu> = self
            .order
            .iter()
            .map(|&k| {
                let k = k as usize;
                let x = p.pos[k];
                let (hi, lo) = split(x);
                ParticleGpu {
                    hi: [hi.x, hi.y, hi.z, p.radius[k] as f32],
                    lo: [lo.x, lo.y, lo.z, 0.0],
                    vel: [p.vel[k].x as f32, p.vel[k].y as f32, p.vel[k].z as f32, p.inv_mass[k] as f32],
                    omega: [p.omega[k].x as f32, p.omega[k].y as f32, p.omega[k].z as f32, p.inv_inertia[k] as f32],
                }
            })
            .collect();
        self.queue.write_buffer(&self.buffers.particles, 0, bytemuck::cast_slice(&data));
        let loads: Vec<[f32; 4]> =
            self.order.iter().flat_map(|&k| [p.force[k as usize], p.torque[k as usize]]).map(|v| [v.x as f32, v.y as f32, v.z as f32, 0.0]).collect();
        self.queue.write_buffer(&self.buffers.loads, 0, bytemuck::cast_slice(&loads));
        let material: Vec<u32> = self.order.iter().map(|&k| p.material[k as usize] as u32).collect();
        self.queue.write_buffer(&self.buffers.material, 0, bytemuck::cast_slice(&material));
        self.queue.write_buffer(&self.buffers.order, 0, bytemuck::cast_slice(&self.order));
    }

    pub(super) fn upload_pairs(&mut self) {
        let m = self.pairs.material_count();
        let stiffness = match self.normal {
            Normal::Linear(k) => k,
            Normal::Hertz => 0.0,
        };
        let c = self.normal.damping_factor();
        let data: Vec<PairGpu> = (0..m * m)
            .map(|ab| {
                let p = self.pairs.get((ab / m) as u16, (ab % m) as u16);
                PairGpu {
                    a: [p.e_star as f32, (-c * p.beta) as f32, p.friction as f32, p.kt_over_kn as f32],
                    b: [p.sqrt_kt_over_kn as f32, stiffness as f32, 0.0, 0.0],
                }
            })
            .collect();
        self.queue.write_buffer(&self.buffers.pairs, 0, bytemuck::cast_slice(&data));
        let mut params = self.params;
        params.gravity[3] = self.dt as f32;
        self.params = params;
        self.queue.write_buffer(&self.buffers.params, 0, bytemuck::bytes_of(&params));
    }

    pub(super) fn clear_histories(&mut self) {
        // every pair slot EMPTY (all bits set), every wall slot out of contact
        let slots = self.n * self.spec.history_slots as usize / 2;
        let empty = vec![u32::MAX; slots * 4];
        for h in self.buffers.history.iter().flatten() {
            self.queue.write_buffer(h, 0, bytemuck::cast_slice(&empty));
        }
        let mut enc = self.device.create_command_encoder(&Default::default());
        enc.clear_buffer(&self.buffers.wall_history, 0, None);
        enc.clear_buffer(&self.buffers.stats, 0, None);
        self.queue.submit([enc.finish()]);
    }

    /// The walls' present poses into the device's walls (the host's, in f64, rounded).
    pub(super) fn write_walls(&self) {
        let mut d = WallsGpu::default();
        for (w, wall) in self.world.walls.iter().enumerate() {
            d[w] = wall_gpu(wall, self.buffers.mesh_headers[w], self.cell_base[w]);
        }
        self.queue.write_buffer(&self.buffers.walls, 0, bytemuck::bytes_of(&d));
    }

    /// The dynamic container's state into the device's (the host's mirror is current at every batch's end).
    pub(super) fn write_machine(&self) {
        if let Machine::Dynamic { container, carried } = &self.world.machine {
            let m = machine::MachineGpu::new(container, carried, self.world.gravity, self.world.time);
            self.queue.write_buffer(&self.buffers.machine, 0, bytemuck::bytes_of(&m));
        }
    }

    /// The time after the step numbered `step` [s].
    pub(super) fn time_at(&self, step: u64) -> f64 {
        self.time_origin + (step - self.step_origin) as f64 * self.dt
    }

    /// What the next `steps` steps read by time, computed in f64 and written before the batch: the
    /// shaft's angle for a dynamic container, every wall's pose for a prescribed motion.
    pub(super) fn write_schedule(&self, steps: u64) {
        let times = (1..=steps).map(|k| self.time_at(self.world.step + k));
        match (Schedule::of(&self.world), &self.world.machine) {
            (Schedule::Shaft, Machine::Dynamic { container, .. }) => {
                let data: Vec<[f32; 4]> = times.map(|t| machine::shaft(container, t)).collect();
                self.queue.write_buffer(&self.buffers.schedule, 0, bytemuck::cast_slice(&data));
            }
            (Schedule::Walls, _) => {
                let mut walls = self.world.walls.clone();
                let data: Vec<WallsGpu> = times
                    .map(|t| {
                        // as World::place_walls (the GPU engine has no free bodies)
                        for w in &mut walls {
                            w.apply_motion(t);
                        }
                        self.world.machine.place_walls(&mut walls, t);
                        let mut d = WallsGpu::default();
                        for (w, wall) in walls.iter().enumerate() {
                            d[w] = wall_gpu(wall, self.buffers.mesh_headers[w], self.cell_base[w]);
                        }
                        d
                    })
                    .collect();
                self.queue.write_buffer(&self.buffers.schedule, 0, bytemuck::cast_slice(&data));
            }
            _ => {}
        }
    }
}

/// What a batch's steps read by time, written by the host before it (functions of time alone).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Schedule {
    /// Nothing moves: the walls went up once.
    None,
    /// Every wall's pose a step (a prescribed machine, or walls with a motion of their own).
    Walls,
    /// The shaft's angle a step (a dynamic container; its walls are placed on the device).
    Shaft,
}

impl Schedule {
    pub(super) fn of(world: &World) -> Schedule {
        match world.machine {
            Machine::Dynamic { .. } => Schedule::Shaft,
            Machine::Prescribed { .. } => Schedule::Walls,
            Machine::Fixed if world.walls.iter().any(|w| w.state.motion != crate::geometry::WallMotion::Fixed) => Schedule::Walls,
            Machine::Fixed => Schedule::None,
        }
    }
}

/// A wall as the kernels read it (`mesh_header`: where a mesh wall's words begin; `cell_base`: its first
/// accounted cell).
pub(super) fn wall_gpu(wall: &crate::geometry::Wall, mesh_header: u32, cell_base: u32) -> WallGpu {
    let r = DMat3::from_quat(wall.state.rotation);
    let col = |v: DVec3| [v.x as f32, v.y as f32, v.z as f32, 0.0];
    let (t_hi, t_lo) = split(wall.state.translation);
    let (shape, kind) = match &wall.shape {
        WallShape::Plane(p) => {
            let nrm = p.normal.normalize();
            ([nrm.x as f32, nrm.y as f32, nrm.z as f32, nrm.dot(p.point) as f32], 0)
        }
        WallShape::Bowl(b) => ([b.inner_radius as f32, b.outer_radius as f32, b.floor_z as f32, 0.0], 1),
        // the contact grid's origin and cell size (shaders/dem_mesh.wgsl)
        WallShape::Mesh(m) => {
            let a = m.arrays();
            ([a.grid_origin.x as f32, a.grid_origin.y as f32, a.grid_origin.z as f32, a.grid_cell as f32], 2)
        }
    };
    WallGpu {
        c0: col(r.x_axis),
        c1: col(r.y_axis),
        c2: col(r.z_axis),
        t_hi: [t_hi.x, t_hi.y, t_hi.z, 0.0],
        t_lo: [t_lo.x, t_lo.y, t_lo.z, 0.0],
        vel: col(wall.state.velocity),
        omega: col(wall.state.angular_velocity),
        shape,
        info: [kind, wall.material as u32, mesh_header, cell_base],
    }
}
