//! What comes back from the device: the staging copies, the one wait a batch, the mirror of the
//! spheres, the surface accounts' fixed-point words and the histories of a checkpoint.

use super::*;

impl GpuEngine {
    /// Copies what the host reads after a batch into the staging buffers.
    /// The accounts only after a batch that accounted (56 B a triangle: 3.7 MB for a 66 000-triangle
    /// bowl, not to be read during the fill and the ramp).
    pub(super) fn copy_for_host(&self, enc: &mut wgpu::CommandEncoder, with_particles: bool, with_accounts: bool) {
        let b = &self.buffers;
        enc.copy_buffer_to_buffer(&b.stats, 0, &b.read_stats, 0, None);
        enc.copy_buffer_to_buffer(&b.reaction, 0, &b.read_reaction, 0, None);
        enc.copy_buffer_to_buffer(&b.machine, 0, &b.read_machine, 0, None);
        if with_accounts {
            enc.copy_buffer_to_buffer(&b.accounts, 0, &b.read_accounts, 0, None);
        }
        if with_particles {
            enc.copy_buffer_to_buffer(&b.order, 0, &b.read_order, 0, None);
            enc.copy_buffer_to_buffer(&b.particles, 0, &b.read_particles, 0, None);
            enc.copy_buffer_to_buffer(&b.loads, 0, &b.read_loads, 0, None);
        }
    }

    /// One wait: the statistics, the walls' reactions, the container (and the spheres) into the mirror.
    /// `steps`: the batch just run (its surface accounts are added if it accounted), 0 for a copy of the
    /// mirror alone.
    pub(super) fn take_from_device(&mut self, with_particles: bool, steps: u64) -> ([u32; STATS], Instant) {
        let with_accounts = steps > 0 && self.accounted();
        let mut done = None;
        let mut stats = [0u32; STATS];
        let mut reaction = [[0f32; 4]; 2 * MAX_WALLS];
        let mut machine = machine::MachineGpu::default();
        let n = self.n;
        let b = &self.buffers;
        let mut accounts = Vec::new();
        let mut bufs = vec![&b.read_stats, &b.read_reaction, &b.read_machine];
        if with_particles {
            bufs.extend([&b.read_order, &b.read_particles, &b.read_loads]);
        }
        // (past the spheres' buffers: their numbers stay 3, 4 and 5)
        let accounts_at = with_accounts.then_some(bufs.len());
        if with_accounts {
            bufs.push(&b.read_accounts);
        }
        let p = &mut self.world.particles;
        let order = &mut self.order;
        let v = |a: &[f32; 4]| DVec3::new(a[0] as f64, a[1] as f64, a[2] as f64);
        read_back(&self.device, &self.host_waits, &bufs, |k, bytes| match k {
            0 => {
                done = Some(Instant::now());
                stats.copy_from_slice(bytemuck::cast_slice(bytes))
            }
            1 => reaction.copy_from_slice(bytemuck::cast_slice(bytes)),
            2 => machine = bytemuck::pod_read_unaligned(bytes),
            _ if Some(k) == accounts_at => accounts.extend_from_slice(bytemuck::cast_slice::<u8, u32>(bytes)),
            // the slots' spheres first: the spheres and loads are read through them
            3 => order.copy_from_slice(bytemuck::cast_slice(&bytes[..n * 4])),
            4 => {
                let g: &[ParticleGpu] = bytemuck::cast_slice(&bytes[..n * 64]);
                for (q, &i) in g.iter().zip(order.iter()) {
                    let i = i as usize;
                    p.pos[i] = v(&q.hi) + v(&q.lo);
                    p.vel[i] = v(&q.vel);
                    p.omega[i] = v(&q.omega);
                }
            }
            _ => {
                let l: &[[f32; 4]] = bytemuck::cast_slice(&bytes[..n * 32]);
                for (k, &i) in order.iter().enumerate() {
                    let i = i as usize;
                    p.force[i] = v(&l[2 * k]);
                    p.torque[i] = v(&l[2 * k + 1]);
                }
            }
        });
        for (w, wall) in self.world.walls.iter_mut().enumerate() {
            wall.state.reaction_force = v(&reaction[2 * w]);
            wall.state.reaction_torque = v(&reaction[2 * w + 1]);
        }
        if let Some(c) = self.world.machine.container_mut() {
            machine.store_into(c);
            // the work was added to the host's sums: the device's start again from zero
            self.queue.write_buffer(&self.buffers.machine, machine::WORK_OFFSET, &[0u8; 16]);
        }
        self.world.place_walls();
        if with_accounts && let Some(s) = self.surfaces.as_mut() {
            add_accounts(s, &accounts, &self.cell_base);
            s.seconds += steps as f64 * self.dt;
        }
        self.stats = StepStats {
            contacts: stats[STAT_PAIRS] as usize / 2,
            wall_contacts: stats[STAT_WALLS] as usize,
            max_overlap_ratio: f32::from_bits(stats[STAT_OVERLAP]) as f64,
            dropped_wall_contacts: stats[STAT_WALL_DROPPED] as usize,
        };
        let done = done.unwrap_or_else(Instant::now);
        self.times.integration += done.elapsed().as_secs_f64();
        (stats, done)
    }

    /// Brings the mirror's spheres up to date (the closing half kick has been made: every batch ends so).
    pub(super) fn download(&mut self) {
        debug_assert!(!self.pending_close);
        let mut enc = self.device.create_command_encoder(&Default::default());
        self.copy_for_host(&mut enc, true, false);
        self.queue.submit([enc.finish()]);
        // the device's work was taken at the batch's end; nothing has accrued since
        self.take_from_device(true, 0);
    }

    /// The last step's pair slots, the wall slots and the slots' spheres (the order the pair slots'
    /// partners are numbered in), as bytes (checkpoints only).
    pub(super) fn read_histories(&self) -> (Vec<u8>, Vec<u8>, Vec<u8>) {
        let copy = |src: &wgpu::Buffer| {
            let dst = self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("checkpoint"),
                size: src.size(),
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            let mut enc = self.device.create_command_encoder(&Default::default());
            enc.copy_buffer_to_buffer(src, 0, &dst, 0, None);
            self.queue.submit([enc.finish()]);
            let mut out = Vec::new();
            read_back(&self.device, &self.host_waits, &[&dst], |_, b| out.extend_from_slice(b));
            out
        };
        let [a, b] = &self.buffers.history[self.parity];
        ([copy(a), copy(b)].concat(), copy(&self.buffers.wall_history), copy(&self.buffers.order))
    }
}

/// The device's slots' spheres from a checkpoint's bytes, if they name each of `n` spheres once.
pub(super) fn slot_order(bytes: &[u8], n: usize) -> Option<Vec<u32>> {
    if bytes.len() != n * 4 {
        return None;
    }
    let order: Vec<u32> = bytemuck::pod_collect_to_vec(bytes);
    let mut seen = vec![false; n];
    for &k in &order {
        let slot = seen.get_mut(k as usize)?;
        if std::mem::replace(slot, true) {
            return None;
        }
    }
    Some(order)
}

/// The position grid of the shaders' hi parts (shaders/dem.wgsl `GRID`), 2^-20 m.
pub(super) const GRID: f64 = 1.0 / (1u32 << 20) as f64;

/// A position as the shaders keep it: hi on the 2^-20 m grid (exact in f32 below 16 m), lo the rest.
pub(super) fn split(x: DVec3) -> (glam::Vec3, glam::Vec3) {
    let hi = (x / GRID).round() * GRID;
    (hi.as_vec3(), (x - hi).as_vec3())
}

/// The words of a fixed-point sum (shaders/dem_surfaces.wgsl) as a value [SI].
pub(super) fn fixed_value(lo: u32, hi: u32) -> f64 {
    ((((hi as u64) << 32) | lo as u64) as i64) as f64 * 1e-18
}

/// A batch's device accounts (14 words a cell, then the media work) added to the host's totals.
pub(super) fn add_accounts(s: &mut crate::surface::SurfaceAccounts, words: &[u32], cell_base: &[u32]) {
    for (w, cells) in s.walls.iter_mut().enumerate() {
        for (c, total) in cells.iter_mut().enumerate() {
            let at = (cell_base[w] as usize + c) * 14;
            let x = &words[at..at + 14];
            let f = |k: usize| fixed_value(x[k], x[k + 1]);
            total.impacts += x[0] as u64;
            total.max_normal_force = total.max_normal_force.max(f32::from_bits(x[1]) as f64);
            total.normal_impulse += f(2);
            total.impact_energy += f(4);
            total.dissipated_normal_work += f(6);
            total.sliding_work += f(8);
            total.tangential_work += f(10);
            total.load_sliding_distance += f(12);
        }
    }
    let at = words.len() - 2;
    s.media_contact_work += fixed_value(words[at], words[at + 1]);
}

/// Maps the staging buffers given, waits (counted in `waits`), and hands their bytes to `f` in order.
pub(super) fn read_back(device: &wgpu::Device, waits: &std::sync::atomic::AtomicU64, bufs: &[&wgpu::Buffer], mut f: impl FnMut(usize, &[u8])) {
    waits.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    for b in bufs {
        b.slice(..).map_async(wgpu::MapMode::Read, |r| r.expect("mapping a staging buffer"));
    }
    device.poll(wgpu::PollType::wait_indefinitely()).expect("the GPU finished its work");
    for (k, b) in bufs.iter().enumerate() {
        {
            let view = b.slice(..).get_mapped_range().expect("mapped");
            f(k, &view);
        }
        b.unmap();
    }
}
