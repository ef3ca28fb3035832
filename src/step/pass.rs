//! One force evaluation: the pair loop and the per-particle pass, scheduled by domains or colours.

use super::*;

impl<N: NormalModel, T: TangentialModel, R: RollingModel> Engine<N, T, R> {
    /// Contact forces and torques on every particle, and the walls' reactions; then, with `kick`, the
    /// particles' closing half kick. `moved`: whether the drift took a particle past half the skin
    /// (`None`: find out).
    /// `account`: the step's own evaluation, whose contacts the surface accounts count (not a priming one).
    pub(super) fn compute_forces(&mut self, moved: Option<bool>, kick: Option<f64>, then_drift: bool, account: bool) {
        let moved = moved.unwrap_or_else(|| self.nlist.needs_rebuild(&self.world.particles.pos));
        if moved || self.nlist.build_positions().len() != self.world.particles.len() {
            self.rebuild();
        }
        let t0 = Instant::now();
        let account = account && self.record_surfaces && !self.world.walls.is_empty();
        let (pair_stats, wall_stats) = self.force_pass(kick, then_drift, account);
        if account {
            // the chunks' events in chunk order: the same sums whatever the thread count
            if let Some(s) = self.surfaces.as_mut() {
                for c in &self.surface_events {
                    s.add_events(&c.events, self.dt);
                    for (w, t) in c.whole.iter().enumerate() {
                        s.walls[w][0].merge(&t.0);
                    }
                }
                s.seconds += self.dt;
                s.media_contact_work += pair_stats.contact_work;
            }
            self.onsets_unknown = false;
        }
        // the pair loop and the particle pass are interleaved: their wall time is split in proportion
        // to the time the tasks spent in each
        let elapsed = t0.elapsed().as_secs_f64();
        let busy = pair_stats.seconds + wall_stats.seconds;
        let wall_share = if busy > 0.0 { wall_stats.seconds / busy } else { 0.0 };
        if then_drift {
            self.drifted = Some(wall_stats.moved);
            self.forces_zeroed = true;
        }
        self.times.pair_forces += elapsed * (1.0 - wall_share);
        self.times.walls_and_kick += elapsed * wall_share;
        self.stats = StepStats {
            contacts: pair_stats.contacts,
            wall_contacts: wall_stats.contacts,
            max_overlap_ratio: pair_stats.max_overlap_ratio.max(wall_stats.max_overlap_ratio),
            dropped_wall_contacts: wall_stats.dropped,
        };
        self.max_overlap_since_check = self.max_overlap_since_check.max(self.stats.max_overlap_ratio);
        if !self.world.bodies.is_empty() {
            // the free parts' loads: the media's reaction on their walls (just summed) and their corners'
            // contacts with the other walls, which load those walls (before the container reads them)
            let w = &mut self.world;
            crate::world::body::evaluate(&mut w.bodies, &mut w.walls, w.gravity, &self.pairs);
        }
        if self.record_impacts {
            // over the chunks in order, then into the total, the same sums whatever the thread count
            let step = self.impact_partials.iter().fold(ImpactHistogram::default(), |mut a, b| {
                a.merge(b);
                a
            });
            self.impacts.merge(&step);
        }
        self.forces_current = true;
    }

    /// The pair loop and the per-particle pass; returns the stats of each.
    ///
    /// The pair loop runs over the neighbour list's chunks of rows, by fixed domains or, for a short
    /// list, colour by colour. The per-particle pass runs in chunks of `particle_chunk(n)` particles: each
    /// particle's wall contacts; then, with `kick`, the closing half kick of velocity Verlet, and with
    /// `then_drift` the next step's opening half kick and drift. With domains, a particle chunk runs in
    /// the same task as the last pair chunk that writes it, right after it (while its particles are in
    /// cache, and with no loop of its own). Either way each particle's sums, and each particle chunk's
    /// wall reactions, are made in one fixed order, so the results are the same for any thread count.
    pub(super) fn force_pass(&mut self, kick: Option<f64>, then_drift: bool, account: bool) -> (ChunkStats, ChunkStats) {
        let n = self.world.particles.len();
        let (part_chunks, pair_chunks) = self.prepare_pass(account);
        let zero_first = !std::mem::take(&mut self.forces_zeroed);
        #[cfg(not(test))]
        let fused = true;
        #[cfg(test)]
        let fused = !self.unfused;
        let team = self.team.as_ref();
        let nw = self.world.walls.len();
        // wall-contact memory: the law's history, or the contacts alone for surface accounting's onsets
        let keeps = !self.wall_memory.is_empty() && nw > 0;
        let nl = &self.nlist;
        let Particles { pos, vel, omega, force, torque, radius, inv_mass, inv_inertia, material, .. } = &mut self.world.particles;
        let pass = Pass {
            law: &self.law,
            table: &self.pairs,
            dt: self.dt,
            nl,
            walls: &self.world.walls,
            frames: &self.wall_frames,
            n,
            nw,
            stride: nw.max(1),
            chunk: particle_chunk(n),
            keeps,
            record: self.record_impacts && Self::KEEPS_HISTORY && keeps,
            account,
            onsets_known: !self.onsets_unknown,
            kick,
            then_drift,
            gravity: self.world.gravity,
            reference: nl.build_positions(),
            lim2: 0.25 * nl.skin * nl.skin,
            radius,
            material,
            inv_mass,
            inv_inertia,
            xs: DisjointMut::new(pos),
            vs: DisjointMut::new(vel),
            ws: DisjointMut::new(omega),
            fs: DisjointMut::new(force),
            ts: DisjointMut::new(torque),
            hist: DisjointMut::new(&mut self.pair_history),
            mems: DisjointMut::new(&mut self.wall_memory),
            sks: DisjointMut::new(&mut self.wall_skip),
            pas: DisjointMut::new(&mut self.wall_partials),
            pair_out: DisjointMut::new(&mut self.pair_stats),
            part_out: DisjointMut::new(&mut self.particle_stats),
            impact_out: DisjointMut::new(&mut self.impact_partials),
            event_out: DisjointMut::new(&mut self.surface_events),
        };
        // Every `range` of the pass's handles is of what one task alone touches while the loop runs
        // (SAFETY): a particle chunk's own particles; the forces and torques of a pair chunk's window up
        // to its domain's end (chunks running together write disjoint ones) and its own pairs'
        // histories; one stats slot and one wall memory per chunk, each run once; a domain's crossing
        // shares. Every `read` is of positions and velocities no task writes while the loop runs: a
        // particle chunk runs only when no pair chunk still to run reads or writes it (see the domains in
        // `run_domains`). All the slices outlive the pass.
        if zero_first {
            for_each_task(team, part_chunks, &|c| pass.zero_forces(c));
        }
        let k = nl.colours.max(1); // 0 before the first build (no particles)
        let domains = pair_domains(nl);
        if domains >= 2 {
            let vectors = self.permute_scratch.vectors();
            run_domains(&pass, team, domains, k, fused, &mut self.crossings, vectors);
            if !fused {
                for_each_task(team, part_chunks, &|c| pass.particle_chunk(c));
            }
        } else {
            // too few chunks for domains: colour by colour, then the particles
            for colour in 0..k.min(pair_chunks) {
                for_each_task(team, (pair_chunks - colour).div_ceil(k), &|t| pass.pair_chunk(colour + t * k, None));
            }
            for_each_task(team, part_chunks, &|c| pass.particle_chunk(c));
        }
        self.sum_reactions(part_chunks)
    }

    /// Sizes the pass's per-chunk arrays and makes the walls' frames; returns the numbers of particle
    /// chunks and of pair chunks.
    fn prepare_pass(&mut self, account: bool) -> (usize, usize) {
        let n = self.world.particles.len();
        let nw = self.world.walls.len();
        let stride = nw.max(1);
        let part_chunks = n.div_ceil(particle_chunk(n));
        let pair_chunks = self.nlist.chunk_start.len().saturating_sub(1);
        self.wall_partials.clear();
        self.wall_partials.resize(part_chunks * stride, WallPartial::default());
        if self.wall_skip.len() != n * stride {
            // emptied by a neighbour rebuild or a restored state: every sphere queries its walls once
            self.wall_skip.clear();
            self.wall_skip.resize(n * stride, WallSkip::QUERY);
        }
        self.wall_frames.clear();
        self.wall_frames.extend(self.world.walls.iter().map(|w| {
            let to_world = glam::DMat3::from_quat(w.state.rotation);
            WallFrame { to_world, to_local: to_world.transpose(), turned: w.state.rotation != glam::DQuat::IDENTITY }
        }));
        // one slot per chunk, each written by its chunk (no reset needed)
        self.pair_stats.resize(pair_chunks, ChunkStats::default());
        self.particle_stats.resize(part_chunks, ChunkStats::default());
        if account {
            self.surface_events.resize_with(part_chunks, Default::default);
            for c in &mut self.surface_events {
                c.events.clear();
                c.whole.clear();
                c.whole.resize(nw, Default::default());
            }
        }
        self.impact_partials.clear();
        if self.record_impacts && Self::KEEPS_HISTORY && !self.wall_memory.is_empty() && nw > 0 {
            self.impact_partials.resize(part_chunks, ImpactHistogram::default());
        }
        (part_chunks, pair_chunks)
    }

    /// The stats, and the walls' reactions, summed over the chunks in order.
    fn sum_reactions(&mut self, part_chunks: usize) -> (ChunkStats, ChunkStats) {
        let stride = self.world.walls.len().max(1);
        let sum = |stats: &[ChunkStats]| stats.iter().fold(ChunkStats::default(), |a, b| a.merge(*b));
        let (pair_stats, particle_stats) = (sum(&self.pair_stats), sum(&self.particle_stats));
        for (w, wall) in self.world.walls.iter_mut().enumerate() {
            let mut f = DVec3::ZERO;
            let mut t = DVec3::ZERO;
            for c in 0..part_chunks {
                f += self.wall_partials[c * stride + w].force;
                t += self.wall_partials[c * stride + w].moment;
            }
            wall.state.reaction_force = f;
            wall.state.reaction_torque = t;
        }
        (pair_stats, particle_stats)
    }
}

/// What the tasks of one force pass share: the step's constants, read-only particle data, and handles on
/// the arrays the tasks write in disjoint ranges (their contract in `Engine::force_pass`).
pub(super) struct Pass<'a, N: NormalModel, T: TangentialModel, R: RollingModel> {
    pub(super) law: &'a ContactLaw<N, T, R>,
    pub(super) table: &'a PairTable,
    pub(super) dt: f64,
    pub(super) nl: &'a NeighbourList,
    pub(super) walls: &'a [Wall],
    pub(super) frames: &'a [WallFrame],
    pub(super) n: usize,
    pub(super) nw: usize,
    /// Walls per sphere in the per-sphere wall arrays (at least 1).
    pub(super) stride: usize,
    /// Spheres per particle chunk.
    pub(super) chunk: usize,
    /// Wall-contact memory is kept (the law's history, or the contacts alone for the accounts' onsets).
    pub(super) keeps: bool,
    /// Wall impacts are recorded.
    pub(super) record: bool,
    /// The surface accounts count this pass's contacts.
    pub(super) account: bool,
    pub(super) onsets_known: bool,
    pub(super) kick: Option<f64>,
    pub(super) then_drift: bool,
    pub(super) gravity: DVec3,
    /// Where the neighbour list was built, and the squared half skin a drift may not pass.
    pub(super) reference: &'a [DVec3],
    pub(super) lim2: f64,
    pub(super) radius: &'a [f64],
    pub(super) material: &'a [u16],
    pub(super) inv_mass: &'a [f64],
    pub(super) inv_inertia: &'a [f64],
    pub(super) xs: DisjointMut<DVec3>,
    pub(super) vs: DisjointMut<DVec3>,
    pub(super) ws: DisjointMut<DVec3>,
    pub(super) fs: DisjointMut<DVec3>,
    pub(super) ts: DisjointMut<DVec3>,
    pub(super) hist: DisjointMut<History<T, R>>,
    pub(super) mems: DisjointMut<ChunkWallMemory<History<T, R>>>,
    pub(super) sks: DisjointMut<WallSkip>,
    pub(super) pas: DisjointMut<WallPartial>,
    pub(super) pair_out: DisjointMut<ChunkStats>,
    pub(super) part_out: DisjointMut<ChunkStats>,
    pub(super) impact_out: DisjointMut<ImpactHistogram>,
    pub(super) event_out: DisjointMut<ChunkSurfaces>,
}

impl<N: NormalModel, T: TangentialModel, R: RollingModel> Pass<'_, N, T, R> {
    /// The spheres of particle chunk `c`.
    #[inline]
    pub(super) fn particles_of_chunk(&self, c: usize) -> (usize, usize) {
        (c * self.chunk, ((c + 1) * self.chunk).min(self.n))
    }

    /// Zeroes particle chunk `c`'s forces and torques.
    fn zero_forces(&self, c: usize) {
        let (lo, hi) = self.particles_of_chunk(c);
        // SAFETY: a particle chunk's own particles (the pass's contract)
        unsafe {
            self.fs.range(lo, hi).fill(DVec3::ZERO);
            self.ts.range(lo, hi).fill(DVec3::ZERO);
        }
    }
}

/// The pair loop by fixed domains, with each particle chunk run right after the last pair chunk that
/// writes it (`fused`; else the caller runs them after).
///
/// Fixed domains of at least 2k chunks (their number depends on the list, not on the threads), in two
/// loops a step whatever k is. First each domain's pair chunks, in order: a chunk's window reaches the
/// next k - 1 chunks, so the rows of a domain's last k - 1 chunks reach into the next domain's first k - 1
/// (its head). Those rows' shares for the head's spheres are kept in the domain's room of `Crossings`
/// instead: each sphere's force is written by its own domain's task alone, and the spheres read across a
/// boundary are only read while the loop runs. The second loop adds each domain's head its previous
/// domain's shares, in the order they were made, and finishes the head's particle chunks (kicks them), on
/// the thread that owns them. (Written straight into the head by the other thread, its spheres' forces
/// went to and fro between the cores every step: 1.8 % slower at 10^4 on two threads,
/// docs/performance.md.)
///
/// Pair chunk c is written (and read) by chunks c - k + 1 ..= c, so its particles are final once chunk c
/// has run, if chunks c - k + 1 .. c ran before it in the same task: in the first loop from a domain's
/// chunk k - 1 on; the head's after the second loop's shares. Each particle's sum runs over its chunks in
/// one fixed order (a head's previous domain's shares after its own domain's). Domain 0, which has no
/// previous domain, also finishes its head in the second loop, so that both loops have one task per
/// domain of about the same work. Pair chunks are whole particle chunks (`cut_chunks`).
fn run_domains<N: NormalModel, T: TangentialModel, R: RollingModel>(
    pass: &Pass<N, T, R>,
    team: Option<&Team>,
    domains: usize,
    k: usize,
    fused: bool,
    cr: &mut Crossings,
    vectors: &mut Vec<DVec3>,
) {
    let (nl, chunk) = (pass.nl, pass.chunk);
    let pair_chunks = nl.chunk_start.len() - 1;
    debug_assert!(nl.chunk_start[..pair_chunks].iter().all(|&s| (s as usize).is_multiple_of(chunk)));
    let bound = |d: usize| d * pair_chunks / domains;
    let particles_of = |c: usize| {
        if fused { nl.chunk_start[c] as usize / chunk..(nl.chunk_start[c + 1] as usize).div_ceil(chunk) } else { 0..0 }
    };
    cr.size_for(nl, domains, k, bound);
    let total = cr.start[domains];
    if vectors.len() < 2 * total {
        vectors.resize(2 * total, DVec3::ZERO);
    }
    let (start, spheres, shares, made) = (&cr.start, DisjointMut::new(&mut cr.sphere), DisjointMut::new(vectors), DisjointMut::new(&mut cr.made));
    for_each_task(team, domains, &|d| {
        let next = (d + 1 < domains).then(|| nl.chunk_start[bound(d + 1)] as usize);
        let (a, b) = (start[d], start[d + 1]);
        // SAFETY: a domain's room is written by its own task of this loop alone
        let mut sink = next.map(|_| unsafe { CrossingSink { sphere: spheres.range(a, b), shares: shares.range(2 * a, 2 * b), made: 0 } });
        for c in bound(d)..bound(d + 1) {
            let cross = match (next, sink.as_mut()) {
                (Some(limit), Some(s)) if c + k > bound(d + 1) => Some((limit, s)),
                _ => None,
            };
            pass.pair_chunk(c, cross);
            if c >= bound(d) + k - 1 {
                particles_of(c).for_each(|p| pass.particle_chunk(p));
            }
        }
        // SAFETY: as above
        unsafe { made.range(d, d + 1)[0] = sink.map_or(0, |s| s.made) };
    });
    for_each_task(team, domains, &|d| {
        let head = bound(d)..bound(d) + k - 1;
        if d > 0 {
            let (lo, hi) = (nl.chunk_start[head.start] as usize, nl.chunk_start[head.end] as usize);
            // SAFETY: the previous domain's count, written in the first loop
            let (a, m) = (start[d - 1], unsafe { made.read(d - 1, d)[0] });
            // SAFETY: the previous domain's room, written in the first loop; the head's spheres are this
            // task's alone
            let (sphere, share, f, t) = unsafe { (spheres.read(a, a + m), shares.read(2 * a, 2 * (a + m)), pass.fs.range(lo, hi), pass.ts.range(lo, hi)) };
            for (&j, s) in sphere.iter().zip(share.chunks_exact(2)) {
                let l = j as usize - lo;
                f[l] -= s[0];
                if T::ENABLED || R::ENABLED {
                    t[l] += s[1];
                }
            }
        }
        head.for_each(|c| particles_of(c).for_each(|p| pass.particle_chunk(p)));
    });
}
