//! Neighbour search: a cell grid with a Verlet skin (Verlet 1967; LIGGGHTS `neighbor ... bin`).
//!
//! A pair (i, j), i < j, is listed when `|x_i - x_j| < r_i + r_j + skin`. The list stays valid until some
//! particle has moved more than `skin / 2` since the build (two particles approaching each other then close
//! the skin between them), which [`NeighbourList::needs_rebuild`] checks.
//!
//! The list is half (each pair once) and in rows: row i holds i's partners j > i in ascending order, so
//! the pairs of row i are `row_start[i]..row_start[i + 1]` (no per-pair first index is stored). For the
//! pair loop the rows are cut into chunks (`chunk_start`) and the chunks given `colours`: a chunk's rows
//! only reach particles in itself and the next `colours - 1` chunks (its window), so chunks whose windows
//! do not overlap (one colour c, c + colours, ..., or the engine's domains) write disjoint ranges of the
//! force arrays and run in parallel. Each pair is evaluated once and both shares are added straight away;
//! every particle's force is summed in one fixed order, whatever the thread count. Chunks and colours
//! depend on the list alone.
//!
//! Cell order is also the particle order: the engine sorts particles by cell at each rebuild
//! ([`CellGrid::sort_order`]) so that neighbours lie close in memory.

pub mod brute;

use crate::integrate::team::{DisjointMut, Team, for_each_task};
use glam::DVec3;

/// A uniform grid over the particles' bounding box. Buffers are kept between rebuilds.
#[derive(Debug, Default, Clone)]
pub struct CellGrid {
    origin: DVec3,
    cell: f64,
    /// Grid axis k is world axis `axes[k]`: the widest extent varies slowest, so that the particles of one
    /// slab of cells (the farthest any neighbour lies in cell order) are as few as can be.
    axes: [usize; 3],
    /// Cells along the grid axes.
    dims: [usize; 3],
    cell_of: Vec<u32>,
    /// Start of each cell's particles in sorted order (len = cells + 1).
    cell_start: Vec<u32>,
    order: Vec<u32>,
}

/// Farthest from the origin a sphere counts for the grid's extent [m] (ten times the farthest start a
/// scene may give, [`crate::geometry::MAX_COORDINATE`]).
const FAR: f64 = 10.0 * crate::geometry::MAX_COORDINATE;

/// The grid never has more than this many cells per particle (a particle far away then only makes the
/// cells bigger, never the memory larger).
const MAX_CELLS_PER_PARTICLE: f64 = 4.0;

impl CellGrid {
    /// Bins `pos` into cells of at least `min_cell`; afterwards `order()` lists particle indices by cell.
    pub fn build(&mut self, pos: &[DVec3], min_cell: f64) {
        let n = pos.len();
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        // the grid spans the spheres within FAR of the origin: one flung farther (or to NaN) between two
        // checks of the guard would make every cell huge and the pair search quadratic; it is binned in
        // an edge cell instead (the binning clamps, which keeps near spheres in the same or adjacent cells)
        for p in pos.iter().filter(|p| p.abs().max_element() <= FAR) {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        if n == 0 || lo.x > hi.x {
            lo = DVec3::ZERO;
            hi = DVec3::ZERO;
        }
        let extent = (hi - lo).max(DVec3::splat(0.0));
        let mut axes = [0, 1, 2];
        // stable: equal extents keep x, y, z
        axes.sort_by(|&a, &b| extent[a].total_cmp(&extent[b]));
        self.axes = axes;
        let extent = DVec3::new(extent[axes[0]], extent[axes[1]], extent[axes[2]]);
        let budget = (MAX_CELLS_PER_PARTICLE * n as f64).max(64.0);
        let (cell, dims) = crate::geometry::fit_grid(extent, min_cell, budget);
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
        // counting sort, stable: equal cells keep index order (determinism). Each cell's start serves as
        // its cursor, which leaves it at the cell's end, the next cell's start: shifted back by one, the
        // starts are restored (no buffer of cursors, so a rebuild allocates nothing)
        self.order.clear();
        self.order.resize(n, 0);
        for (i, &c) in self.cell_of.iter().enumerate() {
            let slot = &mut self.cell_start[c as usize];
            self.order[*slot as usize] = i as u32;
            *slot += 1;
        }
        self.cell_start.copy_within(0..ncell, 1);
        self.cell_start[0] = 0;
        // cell_of by sorted position
        for c in 0..ncell {
            let (s, e) = (self.cell_start[c] as usize, self.cell_start[c + 1] as usize);
            self.cell_of[s..e].fill(c as u32);
        }
    }

    #[inline]
    fn coords(&self, p: DVec3) -> [usize; 3] {
        let r = ((p - self.origin) / self.cell).max(DVec3::ZERO);
        let a = self.axes;
        [(r[a[0]] as usize).min(self.dims[0] - 1), (r[a[1]] as usize).min(self.dims[1] - 1), (r[a[2]] as usize).min(self.dims[2] - 1)]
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
    pub pair_j: Vec<u32>,
    /// Row starts, len n + 1.
    pub row_start: Vec<u32>,
    /// First particle (row) of each chunk of the pair loop, len chunks + 1.
    pub chunk_start: Vec<u32>,
    /// Chunks c and c + colours never write the same particle (see the module notes); at least 1.
    pub colours: usize,
    /// The farthest any row reaches ahead: the largest j - i [particles].
    pub reach: usize,
    /// Positions at the last build.
    pos_at_build: Vec<DVec3>,
    pub builds: u64,
    grid: CellGrid,
    /// Per block of rows (built in parallel): the partners and the row lengths, kept between builds.
    blocks: Vec<(Vec<u32>, Vec<u32>)>,
    /// Where each block's pairs start in the joined list.
    block_offsets: Vec<u32>,
}

/// Makes room for `need` items in a `v` holding at most `need`; when it must grow, to `need` plus an eighth (not the
/// doubling of `Vec`'s growth), so that a list that grows slowly (a settling bed) holds little more
/// memory than it uses.
pub fn reserve_with_headroom<T>(v: &mut Vec<T>, need: usize) {
    if v.capacity() < need {
        v.reserve_exact(need + need / 8 - v.len());
    }
}

/// Rows per block of the parallel build.
const BUILD_BLOCK: usize = 512;

impl NeighbourList {
    pub fn new(skin: f64) -> Self {
        NeighbourList { skin, colours: 1, reach: 0, ..Default::default() }
    }

    pub fn pair_count(&self) -> usize {
        self.pair_j.len()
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
        pos.iter().zip(&self.pos_at_build).any(|(p, q)| (*p - *q).length_squared() > lim2)
    }

    /// Bins particles and returns the cell order (a permutation `new -> old`) for the caller to apply to
    /// its arrays before calling [`NeighbourList::build_sorted`].
    pub fn cell_order(&mut self, pos: &[DVec3], max_radius: f64) -> &[u32] {
        self.grid.build(pos, 2.0 * max_radius + self.skin);
        self.grid.sort_order()
    }

    /// Builds the list for particles already in cell order (as from `cell_order` on these positions);
    /// `min_chunk` is the fewest rows per chunk of the pair loop.
    pub fn build_sorted(&mut self, pos: &[DVec3], radius: &[f64], min_chunk: usize, team: Option<&Team>) {
        let n = pos.len();
        let g = &self.grid;
        debug_assert_eq!(g.cell_of.len(), n);
        let [nx, ny, nz] = g.dims;
        let skin = self.skin;
        // rows in blocks, each into its own buffers (in parallel), then joined in order
        let nblocks = n.div_ceil(BUILD_BLOCK);
        self.blocks.resize_with(nblocks.max(self.blocks.len()), Default::default);
        let blocks = DisjointMut::new(&mut self.blocks[..nblocks]);
        for_each_task(team, nblocks, &|b| {
            // SAFETY: one block per task
            let block = unsafe { &mut blocks.range(b, b + 1)[0] };
            // filled as locals and put back: pushing through the block's own Vec headers, which share
            // cache lines with the neighbouring blocks', had the threads fight over those lines
            let (mut js, mut lens) = std::mem::take(block);
            js.clear();
            lens.clear();
            for i in b * BUILD_BLOCK..((b + 1) * BUILD_BLOCK).min(n) {
                let start = js.len();
                let c = g.cell_of[i] as usize;
                let (cx, cy, cz) = (c % nx, (c / nx) % ny, c / (nx * ny));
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
                                js.push(j as u32);
                            }
                        }
                    }
                }
                js[start..].sort_unstable();
                lens.push((js.len() - start) as u32);
            }
            *block = (js, lens);
        });
        // joined in order: each block's pairs and row starts copied to its place (in parallel)
        let mut total = 0u32;
        self.block_offsets.clear();
        for (js, _) in &self.blocks[..nblocks] {
            self.block_offsets.push(total);
            total += js.len() as u32;
        }
        // every entry is written below (no fill but of a grown tail)
        reserve_with_headroom(&mut self.pair_j, total as usize);
        reserve_with_headroom(&mut self.row_start, n + 1);
        self.pair_j.resize(total as usize, 0);
        self.row_start.resize(n + 1, 0);
        self.row_start[n] = total;
        self.pos_at_build.resize(n, DVec3::ZERO);
        let (pj, rs, at) = (DisjointMut::new(&mut self.pair_j), DisjointMut::new(&mut self.row_start), DisjointMut::new(&mut self.pos_at_build));
        let (blocks, offsets) = (&self.blocks, &self.block_offsets);
        for_each_task(team, nblocks, &|b| {
            let (js, lens) = &blocks[b];
            let (lo, hi) = (b * BUILD_BLOCK, ((b + 1) * BUILD_BLOCK).min(n));
            let mut start = offsets[b];
            // SAFETY: block b's pairs, rows and positions are its own ranges
            let (pj, rs, at) = unsafe { (pj.range(start as usize, start as usize + js.len()), rs.range(lo, hi), at.range(lo, hi)) };
            pj.copy_from_slice(js);
            for (r, &len) in rs.iter_mut().zip(lens) {
                *r = start;
                start += len;
            }
            at.copy_from_slice(&pos[lo..hi]);
        });
        self.cut_chunks(min_chunk);
        self.builds += 1;
    }

    /// Cuts the rows into chunks of `min_chunk` rows, or a third of the list's reach (the largest j - i)
    /// rounded up to a multiple of `min_chunk` if that is more, so that a chunk's rows reach at most a few
    /// chunks ahead, and counts the colours. Every chunk but the last is a whole number of `min_chunk`
    /// rows (the engine finishes its particle chunks inside the pair loop's chunks).
    fn cut_chunks(&mut self, min_chunk: usize) {
        let n = self.row_start.len() - 1;
        let reach = (0..n)
            .map(|i| {
                let (s, e) = (self.row_start[i] as usize, self.row_start[i + 1] as usize);
                if e > s { self.pair_j[e - 1] as usize - i } else { 0 }
            })
            .max()
            .unwrap_or(0);
        self.reach = reach;
        let min_chunk = min_chunk.max(1);
        let size = reach.div_ceil(3).div_ceil(min_chunk).max(1) * min_chunk;
        self.chunk_start.clear();
        self.chunk_start.extend((0..n.div_ceil(size)).map(|c| (c * size) as u32));
        self.chunk_start.push(n as u32);
        // colours: 1 + the most chunks any chunk's rows reach past itself
        let chunks = self.chunk_start.len() - 1;
        let mut colours = 1;
        for c in 0..chunks {
            let (lo, hi) = (self.chunk_start[c] as usize, self.chunk_start[c + 1] as usize);
            let far = (lo..hi).filter(|&i| self.row_start[i + 1] > self.row_start[i]).map(|i| self.pair_j[self.row_start[i + 1] as usize - 1] as usize).max();
            if let Some(j) = far {
                colours = colours.max(j / size - c + 1);
            }
        }
        self.colours = colours;
    }

    /// The particles chunk `c` of the pair loop writes: its own and those of the next `colours - 1`
    /// chunks.
    #[inline]
    pub fn chunk_window(&self, c: usize) -> (usize, usize) {
        let chunks = self.chunk_start.len() - 1;
        (self.chunk_start[c] as usize, self.chunk_start[(c + self.colours).min(chunks)] as usize)
    }

    /// Bytes held (capacity): pairs, rows, chunks, the build buffers, build positions and the cell grid.
    pub fn memory(&self) -> usize {
        let g = &self.grid;
        (self.pair_j.capacity() + self.row_start.capacity() + self.chunk_start.capacity()) * 4
            + self.blocks.iter().map(|(a, b)| (a.capacity() + b.capacity()) * 4).sum::<usize>()
            + self.block_offsets.capacity() * 4
            + self.pos_at_build.capacity() * 24
            + (g.cell_of.capacity() + g.cell_start.capacity() + g.order.capacity()) * 4
    }

    /// Every listed pair (i, j), i < j, in pair order.
    pub fn pairs(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        (0..self.row_start.len().saturating_sub(1))
            .flat_map(move |i| self.pair_j[self.row_start[i] as usize..self.row_start[i + 1] as usize].iter().map(move |&j| (i, j as usize)))
    }

    /// Index of pair (i, j), i < j, if listed.
    #[inline]
    pub fn find(&self, i: u32, j: u32) -> Option<usize> {
        let s = self.row_start[i as usize] as usize;
        let e = self.row_start[i as usize + 1] as usize;
        self.pair_j[s..e].binary_search(&j).ok().map(|k| s + k)
    }
}
