//! The engine as a [`Stepper`]: batches of steps, the state saved and restored, the diagnostics.

use super::*;

/// The key of an empty slot in a checkpoint's dense table of wall-contact histories.
pub(super) const EMPTY: u32 = u32::MAX;

impl<N: NormalModel, T: TangentialModel, R: RollingModel> Stepper for Engine<N, T, R> {
    fn step_n(&mut self, n: u64) -> Result<()> {
        // the workers spin through the batch, so a parallel loop costs no wake-up
        if let Some(t) = &self.team {
            t.spin(true);
        }
        let mut r = Ok(());
        for k in 0..n {
            // fused drifts only inside the batch, and never into a guard check, so that the state a caller
            // or a check sees is always a whole step's
            let fuse = k + 1 < n && !(self.world.step + 1).is_multiple_of(self.guard.check_every);
            self.step_inner(fuse);
            if self.world.step.is_multiple_of(self.guard.check_every) {
                r = self.check_guards();
                if r.is_err() {
                    break;
                }
            }
        }
        if let Some(t) = &self.team {
            t.spin(false);
        }
        r
    }
    fn world(&self) -> &World {
        &self.world
    }
    fn stats(&self) -> StepStats {
        self.stats
    }
    fn law_name(&self) -> String {
        self.law.name()
    }
    fn dt(&self) -> f64 {
        self.dt
    }
    fn neighbour_builds(&self) -> u64 {
        self.nlist.builds
    }
    fn neighbour_pairs(&self) -> usize {
        self.nlist.pair_count()
    }
    fn stage_times(&self) -> StageTimes {
        self.times
    }
    fn record_impacts(&mut self, on: bool) -> ImpactHistogram {
        self.record_impacts = on;
        self.impacts
    }
    fn record_surfaces(&mut self, on: bool) {
        self.record_surfaces = on;
        if on && self.surfaces.is_none() {
            self.surfaces = Some(SurfaceAccounts::new(self.world.walls.iter().map(|w| w.accounted_cells())));
        }
        if on && self.wall_memory.is_empty() && !self.world.walls.is_empty() {
            // a law without history keeps no wall memory of its own: the contacts alone, for the onsets
            let n = self.world.particles.len();
            self.wall_memory.resize_with(n.div_ceil(particle_chunk(n)), Default::default);
            self.onsets_unknown = true;
        }
    }
    fn surfaces(&self) -> Option<&SurfaceAccounts> {
        self.surfaces.as_ref()
    }
    fn reset_surfaces(&mut self) {
        if let Some(s) = self.surfaces.as_mut() {
            s.reset();
        }
    }
    fn save_state(&self) -> Vec<u8> {
        // the wall-contact histories as a dense table of n x walls x MAX_CONTACTS_PER_WALL slots (the
        // checkpoint format from before they were kept sparse)
        let (nw, n) = (self.world.walls.len(), self.world.particles.len());
        let mut slots: Vec<(u32, History<T, R>)> =
            if self.wall_memory.is_empty() { Vec::new() } else { vec![(EMPTY, Default::default()); n * nw * MAX_CONTACTS_PER_WALL] };
        for m in self.wall_memory.iter().flat_map(|c| &c.last) {
            slots[(m.sphere as usize * nw + m.wall as usize) * MAX_CONTACTS_PER_WALL + m.slot as usize] = (m.key, m.history);
        }
        let histories = postcard::to_allocvec(&(&self.pair_history, &slots)).expect("histories serialise");
        let w = &self.world;
        let state = EngineState {
            law: self.law.name(),
            particles: w.particles.clone(),
            walls: w.walls.iter().map(|x| x.state).collect(),
            machine: w.machine.clone(),
            time: w.time,
            step: w.step,
            time_origin: self.time_origin,
            step_origin: self.step_origin,
            dt: self.dt,
            build_positions: self.nlist.build_positions().to_vec(),
            histories,
            forces_current: self.forces_current,
            max_overlap_since_check: self.max_overlap_since_check,
            record_impacts: self.record_impacts,
            impacts: self.impacts.to_parts(),
            stats: self.stats,
            surfaces: self.surfaces.clone(),
            record_surfaces: self.record_surfaces,
            bodies: w.bodies.clone(),
        };
        postcard::to_allocvec(&state).expect("engine state serialises")
    }
    fn load_state(&mut self, bytes: &[u8]) -> Result<()> {
        let bad = |problem: String| {
            Error::invalid("--resume", "checkpoint", problem, "resume with the scene (and --set values) of the run that wrote the checkpoint")
        };
        let mut st: EngineState = postcard::from_bytes(bytes).map_err(|e| bad(format!("the engine state does not decode: {e}")))?;
        if st.law != self.law.name() {
            return Err(bad(format!("written with contact law `{}`, this scene uses `{}`", st.law, self.law.name())));
        }
        if st.dt != self.dt {
            return Err(bad(format!("written with dt = {:e} s, this scene's dt is {:e} s", st.dt, self.dt)));
        }
        type Slots<T, R> = Vec<(u32, History<T, R>)>;
        let (pair_history, slots): (Vec<History<T, R>>, Slots<T, R>) =
            postcard::from_bytes(&st.histories).map_err(|e| bad(format!("the contact histories do not decode: {e}")))?;
        if st.build_positions.iter().any(|p| p.is_nan() || p.abs().max_element() > crate::geometry::MAX_COORDINATE) {
            return Err(bad("its neighbour list was built at absurd positions".into()));
        }
        st.restore_world(&mut self.world, self.pairs.material_count(), &bad)?;
        let n = self.world.particles.len();
        self.time_origin = st.time_origin;
        self.step_origin = st.step_origin;
        self.max_radius = self.world.particles.radius.iter().cloned().fold(0.0, f64::max);
        // the neighbour list as it was built: same positions in cell order give the same list
        self.nlist = NeighbourList::new(self.nlist.skin);
        self.wall_skip.clear();
        if st.build_positions.len() == n && n > 0 {
            let order = self.nlist.cell_order(&st.build_positions, self.max_radius);
            if order.iter().enumerate().any(|(k, &o)| o as usize != k) {
                return Err(bad("its particles are not in the cell order of their neighbour list".into()));
            }
            self.nlist.build_sorted(&st.build_positions, &self.world.particles.radius, particle_chunk(n), self.team.as_ref());
            if pair_history.len() != self.nlist.pair_count() {
                return Err(bad("its contact histories do not match its neighbour list".into()));
            }
            self.pair_history = pair_history;
        }
        let nw = self.world.walls.len();
        if (Self::KEEPS_HISTORY && nw > 0) || !slots.is_empty() {
            if slots.len() != n * nw * MAX_CONTACTS_PER_WALL {
                return Err(bad("its wall-contact histories do not match the particles and walls".into()));
            }
            self.wall_memory.clear();
            let chunk = particle_chunk(n);
            self.wall_memory.resize_with(n.div_ceil(chunk), Default::default);
            // in index order, which is sphere, wall, slot order
            for (at, &(key, history)) in slots.iter().enumerate().filter(|(_, s)| s.0 != EMPTY) {
                let (sphere, wall, slot) = (at / (nw * MAX_CONTACTS_PER_WALL), at / MAX_CONTACTS_PER_WALL % nw, at % MAX_CONTACTS_PER_WALL);
                let m = WallMemory { sphere: sphere as u32, wall: wall as u32, slot: slot as u32, key, history };
                self.wall_memory[sphere / chunk].last.push(m);
            }
        }
        self.forces_current = st.forces_current;
        self.max_overlap_since_check = st.max_overlap_since_check;
        self.record_impacts = st.record_impacts;
        self.impacts = ImpactHistogram::from_parts(&st.impacts).ok_or_else(|| bad("its impact statistics do not decode".into()))?;
        self.stats = st.stats;
        if let Some(s) = &st.surfaces {
            let fits = s.walls.len() == nw
                && s.walls.iter().zip(&self.world.walls).all(|(c, w)| {
                    c.len()
                        == match &w.shape {
                            crate::geometry::WallShape::Mesh(m) => m.triangles.len(),
                            _ => 1,
                        }
                });
            if !fits {
                return Err(bad("its surface accounts do not match this scene's walls".into()));
            }
        }
        if st.bodies.len() != self.world.bodies.len() || st.bodies.iter().zip(&self.world.bodies).any(|(a, b)| a.wall != b.wall) {
            return Err(bad("its free parts do not match this scene's".into()));
        }
        self.world.bodies = st.bodies;
        self.surfaces = st.surfaces;
        self.record_surfaces = st.record_surfaces;
        self.onsets_unknown = false;
        Ok(())
    }
    fn retune(&mut self, pairs: PairTable, dt: f64) {
        retune_time(&mut self.pairs, &mut self.dt, (&mut self.time_origin, &mut self.step_origin), &self.world, pairs, dt);
        self.forces_current = false;
    }
    fn contact_forces(&self, min_force: f64, out: &mut Vec<ContactForce>) {
        contact_network(&self.world, &self.pairs, self.nlist.pairs(), |pair, overlap, r_eff| self.law.normal.elastic(pair, overlap, r_eff).0, min_force, out);
    }
    fn machine_mut(&mut self) -> &mut crate::machine::Machine {
        self.forces_current = false;
        &mut self.world.machine
    }
    fn contact_elastic_energy(&self) -> f64 {
        let mut e = 0.0;
        self.for_each_contact(|_, _, pair, overlap, r_eff, _| e += self.law.normal.potential(pair, overlap, r_eff));
        e
    }
    fn memory(&self) -> MemoryUse {
        use std::mem::size_of;
        let p = &self.world.particles;
        let v3 = size_of::<DVec3>();
        let particle_state = (p.pos.capacity() + p.vel.capacity() + p.omega.capacity() + p.force.capacity() + p.torque.capacity()) * v3
            + (p.radius.capacity() + p.inv_mass.capacity() + p.inv_inertia.capacity()) * 8
            + p.id.capacity() * 4
            + p.material.capacity() * 2;
        let neighbour_list = self.nlist.memory() + (self.order.capacity() + self.inverse.capacity()) * 4 + self.permute_scratch.memory();
        let scratch = self.wall_skip.capacity() * size_of::<WallSkip>()
            + self.wall_partials.capacity() * size_of::<WallPartial>()
            + (self.pair_stats.capacity() + self.particle_stats.capacity()) * size_of::<ChunkStats>()
            + self.impact_partials.capacity() * size_of::<ImpactHistogram>()
            + self.surface_events.iter().map(|c| c.events.capacity() * size_of::<SurfaceEvent>() + c.whole.capacity() * size_of::<WholeWall>()).sum::<usize>()
            + self.surfaces.as_ref().map_or(0, |s| s.walls.iter().map(Vec::capacity).sum::<usize>() * size_of::<crate::surface::CellTotals>())
            + (self.crossings.start.capacity() + self.crossings.made.capacity()) * size_of::<usize>()
            + self.crossings.sphere.capacity() * 4;
        let contact_history = self.pair_history.capacity() * size_of::<History<T, R>>()
            + (self.wall_memory.iter().map(|c| c.last.capacity() + c.next.capacity()).sum::<usize>() + self.wall_carry.capacity())
                * size_of::<WallMemory<History<T, R>>>()
            + self.wall_memory.capacity() * size_of::<ChunkWallMemory<History<T, R>>>()
            + self.carry.iter().map(Vec::capacity).sum::<usize>() * size_of::<CarriedPair<T, R>>();
        MemoryUse { particle_state, neighbour_list, scratch, contact_history }
    }
}
