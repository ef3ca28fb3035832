//! Neighbour search: a cell grid with a Verlet skin (Verlet 1967; LIGGGHTS `neighbor ... bin`).
//!
//! A pair (i, j), i < j, is listed when `|x_i - x_j| < r_i + r_j + skin`. The list stays valid until some
//! particle has moved more than `skin / 2` since the build (two particles approaching each other then close
//! the skin between them), which [`NeighbourList::needs_rebuild`] checks.
//!
//! The list is half (each pair once) and in rows: row i holds i's partners j > i in ascending order, so
//! pair p lies in row `pair_i[p]` and rows are contiguous. The engine works on fixed chunks of particles;
//! a pair whose two bodies lie in the same chunk is summed into both directly, and a pair that crosses
//! into a later chunk leaves its second body's share in a buffer. The cross index (`cross_*`) lists, for
//! each particle, the crossing pairs where it is the second body, in ascending pair order, so that every
//! particle's force is summed in one fixed order whatever the thread count.
//!
//! Cell order is also the particle order: the engine sorts particles by cell at each rebuild
//! ([`CellGrid::sort_order`]) so that neighbours lie close in memory.

pub mod brute;

use glam::DVec3;

/// A uniform grid over the particles' bounding box. Buffers are kept between rebuilds.
#[derive(Debug, Default, Clone)]
pub struct CellGrid {
    origin: DVec3,
    cell: f64,
    dims: [usize; 3],
    cell_of: Vec<u32>,
    /// Start of each cell's particles in sorted order (len = cells + 1).
    cell_start: Vec<u32>,
    order: Vec<u32>,
}

/// The grid never has more than this many cells per particle (a particle far away then only makes the
/// cells bigger, never the memory larger).
const MAX_CELLS_PER_PARTICLE: f64 = 4.0;

/// The smallest cell of at least `min_cell` for which a grid over `extent` has at most `budget` cells
/// (cells grow by 2^(1/3) at a time), and the grid's dimensions.
pub fn fit_grid(extent: DVec3, min_cell: f64, budget: f64) -> (f64, [usize; 3]) {
    let mut cell = min_cell.max(1e-12);
    loop {
        let d = (extent / cell).floor() + DVec3::ONE;
        if d.x * d.y * d.z <= budget {
            return (cell, [d.x as usize, d.y as usize, d.z as usize]);
        }
        cell *= 1.26;
    }
}

impl CellGrid {
    /// Bins `pos` into cells of at least `min_cell`; afterwards `order()` lists particle indices by cell.
    pub fn build(&mut self, pos: &[DVec3], min_cell: f64) {
        let n = pos.len();
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        for p in pos {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        if n == 0 {
            lo = DVec3::ZERO;
            hi = DVec3::ZERO;
        }
        let extent = (hi - lo).max(DVec3::splat(0.0));
        let budget = (MAX_CELLS_PER_PARTICLE * n as f64).max(64.0);
        let (cell, dims) = fit_grid(extent, min_cell, budget);
        self.dims = dims;
        self.origin = lo;
        self.cell = cell;
        let [nx, ny, _] = self.dims;
        let ncell = self.dims.iter().product::<usize>();
        let mut cell_of = std::mem::take(&mut self.cell_of);
        cell_of.clear();
        cell_of.extend(pos.iter().map(|p| {
            let c = self.coords(*p);
            (c[0] + nx * (c[1] + ny * c[2])) as u32
        }));
        self.cell_of = cell_of;
        self.cell_start.clear();
        self.cell_start.resize(ncell + 1, 0);
        for &c in &self.cell_of {
            self.cell_start[c as usize + 1] += 1;
        }
        for c in 0..ncell {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        // counting sort, stable: equal cells keep index order (determinism)
        self.order.clear();
        self.order.resize(n, 0);
        let mut fill = std::mem::take(&mut self.cell_of);
        {
            let mut next: Vec<u32> = self.cell_start[..ncell].to_vec();
            for (i, c) in fill.iter().enumerate() {
                let slot = &mut next[*c as usize];
                self.order[*slot as usize] = i as u32;
                *slot += 1;
            }
        }
        // cell_of is now indexed by original particle; re-index by sorted position
        let mut by_sorted = vec![0u32; n];
        for (k, &i) in self.order.iter().enumerate() {
            by_sorted[k] = fill[i as usize];
        }
        fill.clear();
        self.cell_of = by_sorted;
    }

    #[inline]
    fn coords(&self, p: DVec3) -> [usize; 3] {
        let r = ((p - self.origin) / self.cell).max(DVec3::ZERO);
        [
            (r.x as usize).min(self.dims[0] - 1),
            (r.y as usize).min(self.dims[1] - 1),
            (r.z as usize).min(self.dims[2] - 1),
        ]
    }

    /// Particle indices (as given to `build`) in cell order.
    pub fn sort_order(&self) -> &[u32] {
        &self.order
    }
}

/// The Verlet pair list.
#[derive(Debug, Default, Clone)]
pub struct NeighbourList {
    pub skin: f64,
    pub pair_i: Vec<u32>,
    pub pair_j: Vec<u32>,
    /// Row starts, len n + 1.
    pub row_start: Vec<u32>,
    /// Where each row's pairs into later chunks begin (rows are sorted by j, so they are its tail).
    pub row_split: Vec<u32>,
    /// Number of crossing pairs in the rows of chunks before each chunk (len chunks + 1).
    pub cross_chunk_start: Vec<u32>,
    /// Starts, len n + 1, into `cross_slots`.
    pub cross_start: Vec<u32>,
    /// For each particle, its crossing pairs as second body in ascending pair order, each as (chunk of the
    /// first body, index among that chunk's crossing pairs).
    pub cross_slots: Vec<(u32, u32)>,
    /// Particles per chunk for `cross_*`.
    pub chunk: usize,
    /// Positions at the last build.
    pos_at_build: Vec<DVec3>,
    pub builds: u64,
    grid: CellGrid,
}

impl NeighbourList {
    pub fn new(skin: f64) -> Self {
        NeighbourList {
            skin,
            ..Default::default()
        }
    }

    pub fn pair_count(&self) -> usize {
        self.pair_i.len()
    }

    /// Positions at the last build (empty before the first).
    pub fn build_positions(&self) -> &[DVec3] {
        &self.pos_at_build
    }

    /// Whether a particle has moved more than skin/2 since the last build.
    pub fn needs_rebuild(&self, pos: &[DVec3]) -> bool {
        if self.pos_at_build.len() != pos.len() {
            return true;
        }
        let lim2 = 0.25 * self.skin * self.skin;
        pos.iter()
            .zip(&self.pos_at_build)
            .any(|(p, q)| (*p - *q).length_squared() > lim2)
    }

    /// Bins particles and returns the cell order (a permutation `new -> old`) for the caller to apply to
    /// its arrays before calling [`NeighbourList::build_sorted`].
    pub fn cell_order(&mut self, pos: &[DVec3], max_radius: f64) -> &[u32] {
        self.grid.build(pos, 2.0 * max_radius + self.skin);
        self.grid.sort_order()
    }

    /// Builds the list for particles already in cell order (as from `cell_order` on these positions);
    /// `chunk` is the engine's particles per chunk (for the cross index).
    pub fn build_sorted(&mut self, pos: &[DVec3], radius: &[f64], chunk: usize) {
        self.chunk = chunk.max(1);
        let n = pos.len();
        let g = &self.grid;
        debug_assert_eq!(g.cell_of.len(), n);
        let [nx, ny, nz] = g.dims;
        self.pair_i.clear();
        self.pair_j.clear();
        self.row_start.clear();
        self.row_start.reserve(n + 1);
        let skin = self.skin;
        let mut row: Vec<u32> = Vec::with_capacity(64);
        for i in 0..n {
            self.row_start.push(self.pair_i.len() as u32);
            let c = g.cell_of[i] as usize;
            let (cx, cy, cz) = (c % nx, (c / nx) % ny, c / (nx * ny));
            row.clear();
            let (pi, ri) = (pos[i], radius[i]);
            for z in cz.saturating_sub(1)..=(cz + 1).min(nz - 1) {
                for y in cy.saturating_sub(1)..=(cy + 1).min(ny - 1) {
                    let base = nx * (y + ny * z);
                    let x0 = cx.saturating_sub(1);
                    let x1 = (cx + 1).min(nx - 1);
                    // cells x0..=x1 in this row of the grid are contiguous in sorted order
                    let s = g.cell_start[base + x0] as usize;
                    let e = g.cell_start[base + x1 + 1] as usize;
                    for j in s.max(i + 1)..e {
                        let cut = ri + radius[j] + skin;
                        if (pi - pos[j]).length_squared() < cut * cut {
                            row.push(j as u32);
                        }
                    }
                }
            }
            row.sort_unstable();
            for &j in &row {
                self.pair_i.push(i as u32);
                self.pair_j.push(j);
            }
        }
        self.row_start.push(self.pair_i.len() as u32);
        // crossing pairs: the tail of each row whose j lies in a later chunk; numbered per chunk in pair
        // order; indexed by j (counting sort, stable: ascending pair order for each j)
        let c = self.chunk;
        let chunks = n.div_ceil(c);
        self.row_split.clear();
        self.cross_chunk_start.clear();
        self.cross_chunk_start.push(0);
        self.cross_start.clear();
        self.cross_start.resize(n + 1, 0);
        let mut total = 0u32;
        for ch in 0..chunks {
            let hi = ((ch + 1) * c).min(n) as u32;
            for i in ch * c..((ch + 1) * c).min(n) {
                let (s0, s1) = (self.row_start[i] as usize, self.row_start[i + 1] as usize);
                let split = s0 + self.pair_j[s0..s1].partition_point(|&j| j < hi);
                self.row_split.push(split as u32);
                for &j in &self.pair_j[split..s1] {
                    self.cross_start[j as usize + 1] += 1;
                }
                total += (s1 - split) as u32;
            }
            self.cross_chunk_start.push(total);
        }
        for k in 0..n {
            self.cross_start[k + 1] += self.cross_start[k];
        }
        let mut slots = std::mem::take(&mut self.cross_slots);
        slots.clear();
        slots.resize(total as usize, (0, 0));
        let mut next = self.cross_start[..n].to_vec();
        for ch in 0..chunks {
            let mut local = 0u32;
            for i in ch * c..((ch + 1) * c).min(n) {
                for &j in &self.pair_j[self.row_split[i] as usize..self.row_start[i + 1] as usize] {
                    slots[next[j as usize] as usize] = (ch as u32, local);
                    next[j as usize] += 1;
                    local += 1;
                }
            }
        }
        self.cross_slots = slots;
        self.pos_at_build.clear();
        self.pos_at_build.extend_from_slice(pos);
        self.builds += 1;
    }

    /// Index of pair (i, j), i < j, if listed.
    #[inline]
    pub fn find(&self, i: u32, j: u32) -> Option<usize> {
        let s = self.row_start[i as usize] as usize;
        let e = self.row_start[i as usize + 1] as usize;
        self.pair_j[s..e].binary_search(&j).ok().map(|k| s + k)
    }
}
