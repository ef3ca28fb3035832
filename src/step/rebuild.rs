//! The neighbour rebuild: spheres re-sorted into cell order, the list rebuilt, contact histories carried over.

use super::*;

/// Rows of the old neighbour list per task when contact histories are carried over a rebuild.
pub(super) const CARRY_BLOCK: usize = 1024;

impl<N: NormalModel, T: TangentialModel, R: RollingModel> Engine<N, T, R> {
    pub(super) fn rebuild(&mut self) {
        let t0 = Instant::now();
        let n = self.world.particles.len();
        let order = self.nlist.cell_order(&self.world.particles.pos, self.max_radius);
        self.order.clear();
        self.order.extend_from_slice(order);
        self.inverse.clear();
        self.inverse.resize(n, 0);
        for (new, &old) in self.order.iter().enumerate() {
            self.inverse[old as usize] = new as u32;
        }
        // carry the history of pairs in contact over to the new indices, each block of old rows into its
        // own list (in parallel); which block a pair is in decides nothing but where it waits
        let rows = self.nlist.row_start.len().saturating_sub(1);
        let blocks = if Self::KEEPS_HISTORY { rows.div_ceil(CARRY_BLOCK) } else { 0 };
        if self.carry.len() < blocks {
            self.carry.resize_with(blocks, Vec::new);
        }
        if Self::KEEPS_HISTORY {
            let (nl, history, inverse) = (&self.nlist, &self.pair_history, &self.inverse);
            let lists = DisjointMut::new(&mut self.carry[..blocks]);
            for_each_task(self.team.as_ref(), blocks, &|b| {
                // SAFETY: one list per task
                let list = unsafe { &mut lists.range(b, b + 1)[0] };
                // filled as a local and put back (the lists' headers share cache lines between tasks)
                let mut out = std::mem::take(list);
                out.clear();
                let zero = History::<T, R>::default();
                for i in b * CARRY_BLOCK..((b + 1) * CARRY_BLOCK).min(rows) {
                    for p in nl.row_start[i] as usize..nl.row_start[i + 1] as usize {
                        let h = history[p];
                        if h != zero {
                            let (a, b) = (inverse[i], inverse[nl.pair_j[p] as usize]);
                            out.push((a.min(b), a.max(b), h));
                        }
                    }
                }
                *list = out;
            });
        }
        if !self.wall_memory.is_empty() {
            // wall-contact histories follow their spheres (few: those touching a wall), sorted back
            // into sphere, wall, slot order, which is unique (no allocation: an unstable sort)
            self.wall_carry.clear();
            for m in self.wall_memory.iter_mut().flat_map(|c| c.last.drain(..)) {
                self.wall_carry.push(WallMemory { sphere: self.inverse[m.sphere as usize], ..m });
            }
            self.wall_carry.sort_unstable_by_key(|m| (m.sphere, m.wall, m.slot));
            let chunk = particle_chunk(n);
            for m in &self.wall_carry {
                self.wall_memory[m.sphere as usize / chunk].last.push(*m);
            }
        }
        self.world.particles.permute(&self.order, &mut self.permute_scratch, self.team.as_ref());
        // the spheres are reordered: every clearance is forgotten (the wall pass sizes the array afresh)
        self.wall_skip.clear();
        self.nlist.build_sorted(&self.world.particles.pos, &self.world.particles.radius, particle_chunk(n), self.team.as_ref());
        let pairs = self.nlist.pair_count();
        crate::neighbour::reserve_with_headroom(&mut self.pair_history, pairs);
        self.pair_history.resize(pairs, Default::default());
        let history = DisjointMut::new(&mut self.pair_history);
        // every listed pair starts with no history (in parallel: a serial fill is Amdahl's share)
        const FILL_BLOCK: usize = 4096;
        for_each_task(self.team.as_ref(), pairs.div_ceil(FILL_BLOCK), &|b| {
            let (lo, hi) = (b * FILL_BLOCK, ((b + 1) * FILL_BLOCK).min(pairs));
            // SAFETY: each task its own range
            unsafe { history.range(lo, hi).fill(Default::default()) };
        });
        let (nl, carry) = (&self.nlist, &self.carry[..blocks]);
        for_each_task(self.team.as_ref(), blocks, &|b| {
            for &(a, b, h) in &carry[b] {
                // a pair that left the list is farther apart than the skin: not in contact
                if let Some(p) = nl.find(a, b) {
                    // SAFETY: a pair is listed once, so no two tasks write the same entry
                    unsafe { history.range(p, p + 1)[0] = h };
                }
            }
        });
        self.times.neighbours += t0.elapsed().as_secs_f64();
    }
}
