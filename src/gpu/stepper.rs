//! The GPU engine as a [`Stepper`] and an [`OnDevice`] engine.

use super::*;

impl Stepper for GpuEngine {
    /// The steps in batches of at most `MAX_BATCH`, one submission and one wait each; the guards are
    /// checked after every batch (guard.check_every is the CPU engine's interval).
    fn step_n(&mut self, n: u64) -> Result<()> {
        let mut left = n;
        while left > 0 {
            let k = left.min(MAX_BATCH);
            self.run_batch(k)?;
            left -= k;
        }
        Ok(())
    }
    fn world(&self) -> &World {
        &self.world
    }
    fn stats(&self) -> StepStats {
        self.stats
    }
    fn law_name(&self) -> String {
        self.law()
    }
    fn dt(&self) -> f64 {
        self.dt
    }
    /// The grid is binned afresh every step (no neighbour list is kept).
    fn neighbour_builds(&self) -> u64 {
        self.steps_run
    }
    /// Contacts now (the GPU keeps no list of near pairs).
    fn neighbour_pairs(&self) -> usize {
        self.stats.contacts
    }
    /// On this backend `pair_forces` is the whole GPU step as the host waits for it (binning, contacts,
    /// integration), `integration` the copies back to the mirror, `container` the CPU's container work.
    fn stage_times(&self) -> StageTimes {
        self.times
    }
    /// GPU buffers by what they hold; scratch is the per-workgroup partial sums and the staging buffers the
    /// mirror is copied through.
    fn memory(&self) -> MemoryUse {
        let (n, k) = (self.n, self.spec.history_slots as usize);
        MemoryUse {
            // centres and velocities, loads, material, each slot's sphere
            particle_state: n * (64 + 32 + 4 + 4),
            // the spheres' grid and the mesh walls' (their triangles and contact grids)
            neighbour_list: grid_bytes(self.cells, n) + self.buffers.meshes.size() as usize,
            scratch: self.groups() as usize * MAX_WALLS * 32 + n * (64 + 32 + 4),
            contact_history: 2 * n * k * 16 + n * self.world.walls.len().max(1) * self.spec.wall_slots() as usize * 16,
        }
    }
    fn machine_mut(&mut self) -> &mut Machine {
        self.forces_current = false;
        &mut self.world.machine
    }
    fn contact_elastic_energy(&self) -> f64 {
        let mut e = 0.0;
        self.for_each_contact(|_, _, pair, overlap, r_eff, _| e += self.normal.potential(pair, overlap, r_eff));
        e
    }
    /// Impact statistics need the CPU engine's per-contact onset; this backend gathers none.
    fn record_impacts(&mut self, _on: bool) -> ImpactHistogram {
        ImpactHistogram::default()
    }
    /// On the device (shaders/dem_surfaces.wgsl) when the scene asked for it (output.surfaces: the
    /// kernels were built with the accounting); otherwise nothing is gathered and `surfaces` stays `None`.
    fn record_surfaces(&mut self, on: bool) {
        if !self.spec.surfaces {
            return;
        }
        self.record_surfaces = on;
        if on && self.surfaces.is_none() {
            self.surfaces = Some(crate::surface::SurfaceAccounts::new(self.world.walls.iter().map(|w| w.accounted_cells())));
        }
    }
    fn surfaces(&self) -> Option<&crate::surface::SurfaceAccounts> {
        self.surfaces.as_ref()
    }
    fn reset_surfaces(&mut self) {
        if let Some(s) = self.surfaces.as_mut() {
            s.reset();
        }
    }
    fn save_state(&self) -> Vec<u8> {
        let (pairs, walls, order) = self.read_histories();
        // the mirror is current (a deferring viewer syncs it first), so the slots are the host's too
        debug_assert!(order[..self.n * 4] == *bytemuck::cast_slice::<u32, u8>(&self.order));
        let w = &self.world;
        let state = EngineState {
            law: self.checkpoint_law(),
            particles: w.particles.clone(),
            walls: w.walls.iter().map(|x| x.state).collect(),
            machine: w.machine.clone(),
            time: w.time,
            step: w.step,
            time_origin: self.time_origin,
            step_origin: self.step_origin,
            dt: self.dt,
            build_positions: Vec::new(),
            histories: postcard::to_allocvec(&(pairs, walls, &order[..self.n * 4])).expect("histories serialise"),
            // step_n ends with the closing kick made, so the mirror's forces are the GPU's
            forces_current: self.forces_current && !self.pending_close,
            max_overlap_since_check: 0.0,
            record_impacts: false,
            impacts: ImpactHistogram::default().to_parts(),
            stats: self.stats,
            surfaces: self.surfaces.clone(),
            record_surfaces: self.record_surfaces,
            bodies: Vec::new(),
        };
        postcard::to_allocvec(&state).expect("engine state serialises")
    }
    fn load_state(&mut self, bytes: &[u8]) -> Result<()> {
        let bad = |problem: String| {
            Error::invalid("--resume", "checkpoint", problem, "resume with the scene (and --set values and --backend) of the run that wrote the checkpoint")
        };
        let mut st: EngineState = postcard::from_bytes(bytes).map_err(|e| bad(format!("the engine state does not decode: {e}")))?;
        if st.law != self.checkpoint_law() {
            return Err(bad(format!("written with contact law `{}`, this run uses `{}`", st.law, self.checkpoint_law())));
        }
        if st.particles.len() != self.n || st.walls.len() != self.world.walls.len() || st.dt != self.dt {
            return Err(bad("written for another number of spheres or walls, or another dt".into()));
        }
        let (pairs, walls, order): (Vec<u8>, Vec<u8>, Vec<u8>) =
            postcard::from_bytes(&st.histories).map_err(|e| bad(format!("the contact histories do not decode: {e}")))?;
        let half = self.buffers.history[0][0].size();
        if pairs.len() as u64 != 2 * half || walls.len() as u64 != self.buffers.wall_history.size() {
            return Err(bad("its contact histories do not match this scene's GPU buffers".into()));
        }
        let order = slot_order(&order, self.n).ok_or_else(|| bad("its spheres' order on the device is not one of this scene's spheres each".into()))?;
        st.restore_world(&mut self.world, self.pairs.material_count(), &bad)?;
        self.time_origin = st.time_origin;
        self.step_origin = st.step_origin;
        self.order = order;
        self.upload_particles();
        let (a, b) = pairs.split_at(half as usize);
        self.queue.write_buffer(&self.buffers.history[self.parity][0], 0, a);
        self.queue.write_buffer(&self.buffers.history[self.parity][1], 0, b);
        self.queue.write_buffer(&self.buffers.wall_history, 0, &walls);
        self.world.place_walls();
        self.write_walls();
        self.write_machine();
        self.pending_close = false;
        // the loads went up with the particles: a saved engine with current forces goes on without
        // evaluating them again (which would also advance the tangential histories)
        self.forces_current = st.forces_current;
        self.stats = st.stats;
        if self.spec.surfaces {
            self.surfaces = st.surfaces;
            self.record_surfaces = st.record_surfaces;
        }
        Ok(())
    }
    fn retune(&mut self, pairs: PairTable, dt: f64) {
        crate::step::retune_time(&mut self.pairs, &mut self.dt, (&mut self.time_origin, &mut self.step_origin), &self.world, pairs, dt);
        self.upload_pairs();
        self.forces_current = false;
    }
    fn backend(&self) -> String {
        format!("gpu ({}, {:?})", self.adapter.name, self.adapter.backend)
    }
    fn on_device(&mut self) -> Option<&mut dyn OnDevice> {
        Some(self)
    }
    fn contact_forces(&self, min_force: f64, out: &mut Vec<ContactForce>) {
        crate::step::contact_network(
            &self.world,
            &self.pairs,
            self.contact_candidates(),
            |pair, overlap, r_eff| self.normal.elastic(pair, overlap, r_eff).0,
            min_force,
            out,
        );
    }
}

impl OnDevice for GpuEngine {
    fn device_particles(&self) -> std::sync::Arc<dyn std::any::Any + Send + Sync> {
        std::sync::Arc::new(DeviceParticles { buffer: self.buffers.particles.clone(), count: self.n as u32 })
    }
    fn defer_world(&mut self, on: bool) {
        self.deferred = on;
    }
    fn sync_world(&mut self) {
        // step_n always ends with the closing half kick made
        self.download();
    }
}
