//! The per-particle pass: each sphere's wall contacts, then its kick (and drift).

use super::*;

/// Where a sphere's centre was (wall frame, f32) when its clearance from a wall was last known, and how
/// far it may move from there without touching the wall (`slack`, negative: query every step) [m].
#[derive(Debug, Clone, Copy)]
pub(super) struct WallSkip {
    pub(super) at: [f32; 3],
    pub(super) slack: f32,
}

impl WallSkip {
    pub(super) const QUERY: WallSkip = WallSkip { at: [0.0; 3], slack: -1.0 };

    /// From a clearance bound (see [`crate::geometry::WallShape::contacts`]). The f32 position is off by at
    /// most 2^-24 |x| per axis, and the slack by as much again: taking 1e-9 m + 4e-7 |x| off covers both.
    #[inline]
    pub(super) fn new(local: DVec3, clearance: f64, r: f64) -> WallSkip {
        let at = local.as_vec3();
        let slack = clearance - r - 1e-9 - 4e-7 * local.abs().max_element();
        WallSkip { at: at.to_array(), slack: slack as f32 }
    }

    /// Whether the centre, now at `local`, is still too far from the wall to touch it.
    #[inline]
    pub(super) fn clear(&self, local: DVec3) -> bool {
        self.slack > 0.0 && {
            let d = local - glam::DVec3::new(self.at[0] as f64, self.at[1] as f64, self.at[2] as f64);
            d.length_squared() < (self.slack as f64) * (self.slack as f64)
        }
    }
}

/// The history of one (sphere, wall) contact, kept from step to step. Only spheres touching a wall have
/// any, so they are kept sparse: per particle chunk, in sphere, wall, slot order (the wall pass's order).
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct WallMemory<H> {
    /// The sphere's index (in the current particle order).
    pub(super) sphere: u32,
    pub(super) wall: u32,
    /// The contact's place among the sphere's contacts with this wall (< [`MAX_CONTACTS_PER_WALL`]).
    pub(super) slot: u32,
    /// The wall's name for the contact's feature ([`crate::geometry::WallContact::key`]).
    pub(super) key: u32,
    pub(super) history: H,
}

/// One particle chunk's wall-contact histories: those of the last step, read by this step's wall pass,
/// which writes the next; swapped after the pass. A cache line of its own (tasks of neighbouring chunks
/// would otherwise fight over the headers' line).
#[derive(Debug, Clone, Default)]
#[repr(align(64))]
pub(super) struct ChunkWallMemory<H> {
    pub(super) last: Vec<WallMemory<H>>,
    pub(super) next: Vec<WallMemory<H>>,
}

/// One particle chunk's surface accounting in a wall pass: the events on mesh triangles (added to the
/// totals in order after the pass), and per wall the sum on an analytic wall (one cell). A cache line of
/// its own, and each wall's sum too: tasks of neighbouring chunks write them at once (sharing lines, the
/// accounting cost 8 % of a two-thread step instead of 3).
#[derive(Debug, Clone, Default)]
#[repr(align(64))]
pub(super) struct ChunkSurfaces {
    pub(super) events: Vec<SurfaceEvent>,
    pub(super) whole: Vec<WholeWall>,
}

/// An analytic wall's sum in one chunk, on a cache line of its own.
#[derive(Debug, Clone, Copy, Default)]
#[repr(align(64))]
pub(super) struct WholeWall(pub(super) crate::surface::CellTotals);

/// (Sphere, wall) pairs gathered per batch of the wall pass before their contacts are made.
pub(super) const NEAR_BATCH: usize = 64;

/// One chunk's reaction on one wall: force and moment about the wall's origin. A cache line each, so that
/// threads summing neighbouring chunks do not share one (false sharing, measured as poor 2-thread scaling
/// of the wall pass).
#[derive(Debug, Clone, Copy, Default)]
#[repr(align(64))]
pub(super) struct WallPartial {
    pub(super) force: DVec3,
    pub(super) moment: DVec3,
}

/// A wall's rotation as matrices, made once a step (cheaper per sphere than turning by the quaternion).
pub(super) struct WallFrame {
    pub(super) to_world: glam::DMat3,
    pub(super) to_local: glam::DMat3,
    /// Whether the rotation is other than the identity (else positions are only shifted).
    pub(super) turned: bool,
}

/// One contact step of a sphere on wall `w` for the surface accounts (see [`crate::surface`] for the
/// definitions): the triangle that holds the contact's feature, and this step's impact energy (when the
/// contact `begins`), normal force, dissipated normal work, sliding work and Archard load-distance.
#[inline]
pub(super) fn surface_event(
    w: usize,
    shape: &crate::geometry::WallShape,
    key: u32,
    begins: bool,
    kin: &ContactKinematics,
    resp: &crate::contact::ContactResponse,
    dt: f64,
) -> SurfaceEvent {
    let v_n = kin.v_rel.dot(kin.n);
    let slip = kin.v_rel - kin.n * v_n;
    let cell = match shape {
        crate::geometry::WallShape::Mesh(m) => m.triangle_of_key(key),
        _ => 0,
    };
    SurfaceEvent {
        wall: w as u32,
        cell,
        onset: begins,
        // the approach speed (v_n < 0 approaching; a contact found already separating brings none)
        impact_energy: if begins { 0.5 * kin.m_eff * v_n.min(0.0).powi(2) } else { 0.0 },
        normal_force: resp.normal_force,
        dissipated: -(resp.normal_force - resp.normal_elastic) * v_n * dt,
        sliding: if resp.sliding { resp.tangential.dot(slip).abs() * dt } else { 0.0 },
        tangential: -resp.tangential.dot(slip) * dt,
        load_slide: resp.normal_force.max(0.0) * slip.length() * dt,
    }
}

/// One particle chunk's spheres, slices of the chunk alone (`lo` its first sphere).
struct ChunkSpheres<'b> {
    lo: usize,
    pos: &'b mut [DVec3],
    vel: &'b mut [DVec3],
    omega: &'b mut [DVec3],
    force: &'b mut [DVec3],
    torque: &'b mut [DVec3],
    /// Per sphere and wall, when it next needs to look for contacts.
    skips: &'b mut [WallSkip],
    /// Per wall, the chunk's reaction on it.
    partial: &'b mut [WallPartial],
}

/// What one particle chunk's wall contacts make, besides forces: its stats, impacts, wall-contact memory
/// and surface events.
struct ChunkWalls<'b, H> {
    stats: ChunkStats,
    impacts: Option<&'b mut ImpactHistogram>,
    memory: Option<&'b mut ChunkWallMemory<H>>,
    events: Option<&'b mut ChunkSurfaces>,
    /// Where the next (sphere, wall) pair's histories start in last step's list.
    cursor: usize,
}

impl<H: Copy> ChunkWalls<'_, H> {
    /// The (sphere `g`, wall `w`) pair's histories of last step: the run at the cursor; those before it
    /// go on to the next list as they are. A pair with histories is queried every step (it stores no
    /// positive slack), so nothing is passed over; if something were, it is kept as it is.
    fn histories_of(&mut self, g: usize, w: usize) -> &[WallMemory<H>] {
        let Some(m) = self.memory.as_deref_mut() else { return &[] };
        let at = (g as u32, w as u32);
        while m.last.get(self.cursor).is_some_and(|e| (e.sphere, e.wall) < at) {
            m.next.push(m.last[self.cursor]);
            self.cursor += 1;
        }
        let start = self.cursor;
        while m.last.get(self.cursor).is_some_and(|e| (e.sphere, e.wall) == at) {
            self.cursor += 1;
        }
        &m.last[start..self.cursor]
    }
}

impl<N: NormalModel, T: TangentialModel, R: RollingModel> Pass<'_, N, T, R> {
    /// Particle chunk `c`: each sphere's wall contacts; then, with `kick`, the closing half kick of
    /// velocity Verlet, and with `then_drift` the next step's opening half kick and drift.
    #[inline]
    pub(super) fn particle_chunk(&self, c: usize) {
        let started = Instant::now();
        let (lo, hi) = self.particles_of_chunk(c);
        let stride = self.stride;
        // SAFETY: the chunk's own particles, its spheres' wall slots and its own partials, stats, impacts,
        // memory and events (the pass's contract)
        let (mut sp, mut out) = unsafe {
            let sp = ChunkSpheres {
                lo,
                pos: self.xs.range(lo, hi),
                vel: self.vs.range(lo, hi),
                omega: self.ws.range(lo, hi),
                force: self.fs.range(lo, hi),
                torque: self.ts.range(lo, hi),
                skips: self.sks.range(lo * stride, hi * stride),
                partial: self.pas.range(c * stride, (c + 1) * stride),
            };
            let out = ChunkWalls {
                stats: ChunkStats::default(),
                impacts: self.record.then(|| &mut self.impact_out.range(c, c + 1)[0]),
                memory: self.keeps.then(|| &mut self.mems.range(c, c + 1)[0]),
                events: self.account.then(|| &mut self.event_out.range(c, c + 1)[0]),
                cursor: 0,
            };
            (sp, out)
        };
        self.wall_contacts(&mut sp, &mut out);
        // the kicks in a loop of their own, after every wall contact of the chunk: a short loop apart
        // from the wall code (3 % faster than inside its loop); each particle's sums are the same
        if let Some(h) = self.kick {
            self.kick_chunk(&mut sp, h, &mut out.stats);
        }
        out.stats.seconds = started.elapsed().as_secs_f64();
        // SAFETY: the chunk's own stats slot
        unsafe { self.part_out.range(c, c + 1)[0] = out.stats };
    }

    /// A sphere's centre in wall `w`'s frame (matrices per wall and step: cheaper per sphere than turning
    /// by the quaternion).
    #[inline]
    fn to_local(&self, x: DVec3, w: usize) -> DVec3 {
        let (frame, wall) = (&self.frames[w], &self.walls[w]);
        if frame.turned { frame.to_local * (x - wall.state.translation) } else { x - wall.state.translation }
    }

    /// The chunk's wall contacts. First the (sphere, wall) pairs that may touch, a batch at a time, in
    /// sphere-then-wall order: a short loop over every sphere (most are clear of every wall), then the
    /// contacts of the batch, in the same order as sphere by sphere.
    #[inline]
    fn wall_contacts(&self, sp: &mut ChunkSpheres, out: &mut ChunkWalls<History<T, R>>) {
        if let Some(m) = out.memory.as_deref_mut() {
            m.next.clear();
        }
        let mut buf = ContactBuf::default();
        let mut near = [(0u32, 0u32); NEAR_BATCH];
        let (count, nw, stride) = (sp.pos.len(), self.nw, self.stride);
        let (mut sk, mut sw) = (0, 0);
        while nw > 0 && sk < count {
            let mut m = 0;
            while sk < count && m < NEAR_BATCH {
                // a positive slack is only ever stored with no contact (and so no history kept)
                if !sp.skips[sk * stride + sw].clear(self.to_local(sp.pos[sk], sw)) {
                    near[m] = (sk as u32, sw as u32);
                    m += 1;
                }
                sw += 1;
                if sw == nw {
                    (sk, sw) = (sk + 1, 0);
                }
            }
            for &(k, w) in &near[..m] {
                self.sphere_wall(sp, out, &mut buf, k as usize, w as usize);
            }
        }
        if let Some(m) = out.memory.as_deref_mut() {
            m.next.extend_from_slice(&m.last[out.cursor..]);
            std::mem::swap(&mut m.last, &mut m.next);
        }
    }

    /// Sphere `k` of the chunk against wall `w`: its contacts found, their histories matched by key, each
    /// contact's force made.
    #[inline]
    fn sphere_wall(&self, sp: &mut ChunkSpheres, out: &mut ChunkWalls<History<T, R>>, buf: &mut ContactBuf, k: usize, w: usize) {
        let g = sp.lo + k;
        let (r, wall) = (self.radius[g], &self.walls[w]);
        let local = self.to_local(sp.pos[k], w);
        buf.clear();
        let clearance = wall.shape.contacts(local, r, buf);
        sp.skips[k * self.stride + w] = WallSkip::new(local, clearance, r);
        let mine = out.histories_of(g, w);
        if buf.is_empty() {
            return;
        }
        // an impact: the sphere touched no feature of this wall the step before
        let begins = mine.is_empty() && self.onsets_known;
        // the histories of the contacts found, by the contact's key (a contact's slot may move when the
        // set changes)
        let known: [Option<History<T, R>>; MAX_CONTACTS_PER_WALL] = std::array::from_fn(|ci| {
            let wc = buf.as_slice().get(ci)?;
            mine.iter().find(|e| e.key == wc.key).map(|e| e.history)
        });
        out.stats.dropped += buf.dropped;
        for (ci, wc) in buf.as_slice().iter().enumerate() {
            self.wall_contact(sp, out, k, w, ci, wc, known[ci], begins && ci == 0);
        }
    }

    /// One contact of sphere `k` with wall `w` (its `slot`-th): the force and torque on the sphere, the
    /// reaction on the wall, the history kept, and with accounting its surface event (`begins`: the
    /// impact's first contact).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn wall_contact(
        &self,
        sp: &mut ChunkSpheres,
        out: &mut ChunkWalls<History<T, R>>,
        k: usize,
        w: usize,
        slot: usize,
        wc: &WallContact,
        known: Option<History<T, R>>,
        begins: bool,
    ) {
        let g = sp.lo + k;
        let (r, wall, to_world) = (self.radius[g], &self.walls[w], &self.frames[w].to_world);
        let onset = known.is_none();
        let mut h = known.unwrap_or_default();
        let nrm = *to_world * wc.normal;
        let point = wall.state.translation + *to_world * wc.point;
        let a = r - wc.overlap;
        let wv = sp.omega[k];
        let kin = ContactKinematics {
            n: nrm,
            overlap: wc.overlap,
            r_eff: r,
            m_eff: 1.0 / self.inv_mass[g],
            v_rel: sp.vel[k] - (wv * a).cross(nrm) - wall.velocity_at(point),
            w_rel: wv - wall.state.angular_velocity,
            rolling_inertia: 1.4 * r * r / self.inv_mass[g],
        };
        out.stats.contacts += 1;
        out.stats.max_overlap_ratio = out.stats.max_overlap_ratio.max(wc.overlap / r);
        let resp = self.law.respond(&mut h, self.table.get(self.material[g], wall.material), &kin, self.dt);
        if let Some(ev) = out.events.as_deref_mut() {
            let e = surface_event(w, &wall.shape, wc.key, begins, &kin, &resp, self.dt);
            // an analytic wall is one cell: summed here, in the chunk's order
            match wall.shape {
                WallShape::Mesh(_) => ev.events.push(e),
                _ => ev.whole[w].0.add(&e, self.dt),
            }
        }
        if let Some(impacts) = out.impacts.as_deref_mut() {
            if onset {
                impacts.add_impact((-kin.v_rel.dot(nrm)).max(0.0));
            }
            impacts.add_force(resp.normal_force.abs());
        }
        sp.force[k] += resp.force;
        let mut tq = DVec3::ZERO;
        if T::ENABLED {
            tq = nrm.cross(resp.tangential) * -a;
        }
        if R::ENABLED {
            tq += resp.rolling_torque;
        }
        sp.torque[k] += tq;
        // reaction on the wall, moment about its origin
        let pw = &mut sp.partial[w];
        pw.force -= resp.force;
        pw.moment -= (point - wall.state.translation).cross(resp.force);
        if R::ENABLED {
            pw.moment -= resp.rolling_torque;
        }
        if let Some(m) = out.memory.as_deref_mut() {
            m.next.push(WallMemory { sphere: g as u32, wall: w as u32, slot: slot as u32, key: wc.key, history: h });
        }
    }

    /// The chunk's closing half kick; with `then_drift`, the next step's opening half kick (the same
    /// forces) and its drift, while the particle is in cache (velocity Verlet, as `kick_drift`).
    #[inline]
    fn kick_chunk(&self, sp: &mut ChunkSpheres, h: f64, stats: &mut ChunkStats) {
        for k in 0..sp.pos.len() {
            let g = sp.lo + k;
            // the same expression as `integrate::kick_drift`, so that a fused step is bit for bit the
            // unfused one
            let (dv, dw) = integrate::half_kick(sp.force[k], sp.torque[k], self.inv_mass[g], self.inv_inertia[g], self.gravity, h);
            sp.vel[k] += dv;
            sp.omega[k] += dw;
            if self.then_drift {
                sp.vel[k] += dv;
                sp.omega[k] += dw;
                sp.pos[k] += sp.vel[k] * self.dt;
                stats.moved |= (sp.pos[k] - self.reference[g]).length_squared() > self.lim2;
                // used for the last time: zeroed here for the next pair pass (one pass less)
                sp.force[k] = DVec3::ZERO;
                sp.torque[k] = DVec3::ZERO;
            }
        }
    }
}
