//! The pair loop: sphere-sphere contacts over the neighbour list's chunks.

use super::*;

/// Rows ahead whose farthest partner the pair loop prefetches.
pub(super) const PREFETCH_ROWS: usize = 8;

/// The list's reach (largest j - i, about a slab of cells) from which the pair loop prefetches partners.
/// Measured on the box bed, one thread, prefetch on against off in one process: at 1e4 particles (reach
/// ~540) it costs 2-3 %, at 2e4 (~780) it is within the noise (-5 to +5 %), at 5e4 (~1210) 0 to +2 %, at
/// 2e5 (~1780) +7 %: a partner a slab ahead is then farther than the core's cache holds (docs/performance.md).
pub(super) const PREFETCH_REACH: usize = 1000;

/// Most domains of the pair loop (see `run_domains` in pass.rs): enough tasks for a few threads to share evenly.
pub(super) const PAIR_DOMAINS: usize = 16;

/// The pair loop's shares for the spheres of the next domain's head (see `run_domains` in pass.rs): made by the
/// domain whose rows they are, added by the spheres' own domain in the second loop, so that each sphere's
/// force is only ever written by one thread. Per domain a range of entries (its room, counted once per
/// neighbour list), each a sphere, and its force and torque shares: those in the rebuild's buffer of
/// vectors ([`PermuteScratch::vectors`], idle between rebuilds), two per entry, so that they take no
/// memory of their own.
#[derive(Debug, Default)]
pub(super) struct Crossings {
    /// Per domain its first entry, and the total at the end.
    pub(super) start: Vec<usize>,
    /// Per domain, the entries it made this step.
    pub(super) made: Vec<usize>,
    /// Per entry, the sphere (of the next domain).
    pub(super) sphere: Vec<u32>,
    /// The neighbour list build the room was counted for.
    pub(super) sized_for: u64,
}

/// One domain's room for its crossing shares, filled in order (rows, then partners, ascending).
pub(super) struct CrossingSink<'a> {
    pub(super) sphere: &'a mut [u32],
    pub(super) shares: &'a mut [DVec3],
    pub(super) made: usize,
}

impl CrossingSink<'_> {
    #[inline]
    pub(super) fn push(&mut self, j: u32, force: DVec3, torque: DVec3) {
        let k = self.made;
        self.sphere[k] = j;
        self.shares[2 * k] = force;
        self.shares[2 * k + 1] = torque;
        self.made = k + 1;
    }
}

#[derive(Debug, Clone, Copy, Default)]
pub(super) struct PairOut {
    pub(super) force: DVec3,
    pub(super) torque_i: DVec3,
    pub(super) torque_j: DVec3,
}

/// Read-only particle state the pair kernel needs.
#[derive(Clone, Copy)]
pub(super) struct ParticleView<'a> {
    pub(super) pos: &'a [DVec3],
    pub(super) vel: &'a [DVec3],
    pub(super) omega: &'a [DVec3],
    pub(super) radius: &'a [f64],
    pub(super) inv_mass: &'a [f64],
    pub(super) material: &'a [u16],
}

/// How many fixed domains the pair loop runs in (see `run_domains` in pass.rs; 0: too few chunks, colour by
/// colour): at least 2k chunks each (k the list's colours), at most [`PAIR_DOMAINS`], and a power of two,
/// so that 2, 4, 8 ... threads share them evenly (9 domains on 2 threads left one thread idle for a ninth
/// of the loop). A function of the list only, never of the threads.
pub(super) fn pair_domains(nl: &NeighbourList) -> usize {
    let chunks = nl.chunk_start.len().saturating_sub(1);
    match (chunks / (2 * nl.colours.max(1))).min(PAIR_DOMAINS) {
        0 => 0,
        d => 1 << d.ilog2(),
    }
}

/// One pair's contact; with `account`, its damping and tangential work against the relative motion is
/// added to `stats.contact_work` (the media-media share of the surface accounts' energy balance).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn pair_kernel<N: NormalModel, T: TangentialModel, R: RollingModel>(
    law: &ContactLaw<N, T, R>,
    table: &PairTable,
    p: ParticleView,
    i: usize,
    j: usize,
    history: &mut History<T, R>,
    dt: f64,
    account: bool,
    stats: &mut ChunkStats,
) -> Option<PairOut> {
    let d = p.pos[i] - p.pos[j];
    let dist2 = d.length_squared();
    let (ri, rj) = (p.radius[i], p.radius[j]);
    let rs = ri + rj;
    if dist2 >= rs * rs {
        *history = Default::default();
        return None;
    }
    let dist = dist2.sqrt();
    // 1/rs and 1/(1/m_i + 1/m_j) from one division (Montgomery's simultaneous inversion: q = 1/(x y)
    // gives 1/x = q y), which needs no distance: it runs beside the square root, and the effective
    // radius and mass are ready when the overlap is. The kernel waits on its chain of square roots
    // and divisions (distance, Hertz stiffness, damping, Coulomb cap); 1/dist, off that chain, is
    // a division of its own.
    let inv_mass_sum = p.inv_mass[i] + p.inv_mass[j];
    let q = 1.0 / (rs * inv_mass_sum);
    let n = d * (1.0 / dist);
    let overlap = rs - dist;
    stats.contacts += 1;
    // the ratio's division only when it may be a new largest (rarely)
    let r_min = ri.min(rj);
    if overlap > stats.max_overlap_ratio * r_min {
        stats.max_overlap_ratio = overlap / r_min;
    }
    let (ai, aj) = (ri - 0.5 * overlap, rj - 0.5 * overlap);
    let (wi, wj) = (p.omega[i], p.omega[j]);
    let k = ContactKinematics {
        n,
        overlap,
        r_eff: ri * rj * (q * inv_mass_sum),
        m_eff: q * rs,
        v_rel: p.vel[i] - p.vel[j] - (wi * ai + wj * aj).cross(n),
        w_rel: wi - wj,
        rolling_inertia: if R::ENABLED {
            // I + m R^2 = 7/5 m R^2 for a solid sphere
            let (ii, ij) = (1.4 * ri * ri / p.inv_mass[i], 1.4 * rj * rj / p.inv_mass[j]);
            ii * ij / (ii + ij)
        } else {
            0.0
        },
    };
    let resp = law.respond(history, table.get(p.material[i], p.material[j]), &k, dt);
    if account {
        let v_n = k.v_rel.dot(n);
        stats.contact_work -= ((resp.normal_force - resp.normal_elastic) * v_n + resp.tangential.dot(k.v_rel - n * v_n)) * dt;
    }
    let mut out = PairOut { force: resp.force, ..Default::default() };
    if T::ENABLED {
        let c = n.cross(resp.tangential);
        out.torque_i = c * -ai;
        out.torque_j = c * -aj;
    }
    if R::ENABLED {
        out.torque_i += resp.rolling_torque;
        out.torque_j -= resp.rolling_torque;
    }
    Some(out)
}

impl Crossings {
    /// Room for every listed pair that crosses (nothing to allocate inside the loop), counted once per
    /// list: a row's partners are ascending, so its crossing ones are its last.
    pub(super) fn size_for(&mut self, nl: &NeighbourList, domains: usize, k: usize, bound: impl Fn(usize) -> usize) {
        if self.made.len() == domains && self.sized_for == nl.builds {
            return;
        }
        self.start.clear();
        self.start.push(0);
        for d in 0..domains {
            let crossing: usize = if d + 1 < domains {
                let limit = nl.chunk_start[bound(d + 1)] as usize;
                (nl.chunk_start[bound(d + 1) + 1 - k] as usize..limit)
                    .map(|i| {
                        let row = &nl.pair_j[nl.row_start[i] as usize..nl.row_start[i + 1] as usize];
                        row.iter().rev().take_while(|&&j| j as usize >= limit).count()
                    })
                    .sum()
            } else {
                0
            };
            self.start.push(self.start[d] + crossing);
        }
        self.made.resize(domains, 0);
        self.sphere.resize(self.start[domains], 0);
        self.sized_for = nl.builds;
    }
}

impl<N: NormalModel, T: TangentialModel, R: RollingModel> Pass<'_, N, T, R> {
    /// Pair chunk c; with `cross`, rows' partners from `limit` on belong to the next domain, whose task
    /// may be reading them: their shares go to the sink instead of their spheres (see `run_domains`).
    #[inline]
    pub(super) fn pair_chunk(&self, c: usize, cross: Option<(usize, &mut CrossingSink)>) {
        let started = Instant::now();
        let mut s = ChunkStats::default();
        let nl = self.nl;
        let (law, table, dt, account) = (self.law, self.table, self.dt, self.account);
        let (lo, hi) = (nl.chunk_start[c] as usize, nl.chunk_start[c + 1] as usize);
        let (w0, w1) = nl.chunk_window(c);
        let (limit, mut buf) = match cross {
            Some((limit, buf)) => (limit.clamp(hi, w1), Some(buf)),
            None => (w1, None),
        };
        let (p0, p1) = (nl.row_start[lo] as usize, nl.row_start[hi] as usize);
        // SAFETY: a pair chunk's window up to its domain's end, and its own pairs' histories (the pass's
        // contract)
        let (x, v, w, f, t, hist) = unsafe {
            (self.xs.read(w0, w1), self.vs.read(w0, w1), self.ws.read(w0, w1), self.fs.range(w0, limit), self.ts.range(w0, limit), self.hist.range(p0, p1))
        };
        let (radius, inv_mass) = (&self.radius[w0..w1], &self.inv_mass[w0..w1]);
        let view = ParticleView { pos: x, vel: v, omega: w, radius, inv_mass, material: &self.material[w0..w1] };
        #[cfg(target_arch = "x86_64")]
        let prefetch = nl.reach >= PREFETCH_REACH;
        for i in lo..hi {
            let li = i - w0;
            #[cfg(target_arch = "x86_64")]
            if prefetch && i + PREFETCH_ROWS < hi {
                prefetch_partner(nl, i + PREFETCH_ROWS, w0, [x.as_ptr(), v.as_ptr(), w.as_ptr(), f.as_ptr(), t.as_ptr()], [radius.as_ptr(), inv_mass.as_ptr()]);
            }
            let (a, mut b) = (nl.row_start[i] as usize, nl.row_start[i + 1] as usize);
            let end = b;
            if buf.is_some() {
                // the row's partners are ascending: those of the next domain are its tail
                while b > a && nl.pair_j[b - 1] as usize >= limit {
                    b -= 1;
                }
            }
            // i's sums stay in registers over its row (j > i never aliases i)
            let (mut fi, mut ti) = (f[li], t[li]);
            for p in a..b {
                let lj = nl.pair_j[p] as usize - w0;
                if let Some(o) = pair_kernel(law, table, view, li, lj, &mut hist[p - p0], dt, account, &mut s) {
                    fi += o.force;
                    f[lj] -= o.force;
                    if T::ENABLED || R::ENABLED {
                        ti += o.torque_i;
                        t[lj] += o.torque_j;
                    }
                }
            }
            if let Some(buf) = buf.as_deref_mut() {
                for p in b..end {
                    let j = nl.pair_j[p];
                    if let Some(o) = pair_kernel(law, table, view, li, j as usize - w0, &mut hist[p - p0], dt, account, &mut s) {
                        fi += o.force;
                        if T::ENABLED || R::ENABLED {
                            ti += o.torque_i;
                        }
                        buf.push(j, o.force, o.torque_j);
                    }
                }
            }
            f[li] = fi;
            t[li] = ti;
        }
        s.seconds = started.elapsed().as_secs_f64();
        // SAFETY: the chunk's own stats slot
        unsafe { self.pair_out.range(c, c + 1)[0] = s };
    }
}

/// Prefetches the partner farthest ahead in row `r` (window from `w0`): its particle, read for the first
/// time this step, is not in cache when the list reaches far (see `PREFETCH_REACH`). Addresses only,
/// never read through: the partner may lie past the chunk's writable range.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn prefetch_partner(nl: &NeighbourList, r: usize, w0: usize, vectors: [*const DVec3; 5], scalars: [*const f64; 2]) {
    let (a, b) = (nl.row_start[r] as usize, nl.row_start[r + 1] as usize);
    if b > a {
        let lj = nl.pair_j[b - 1] as usize - w0;
        let line = |ptr: *const u8| {
            // SAFETY: a prefetch is only a hint; it never faults, whatever the address
            unsafe { std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(ptr as *const i8) }
        };
        for p in vectors {
            line(p.wrapping_add(lj) as *const u8);
        }
        for p in scalars {
            line(p.wrapping_add(lj) as *const u8);
        }
    }
}
