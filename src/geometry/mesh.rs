//! Triangle-mesh walls (from STL via `stl_io`), with face, edge and vertex contacts counted once.
//!
//! For each nearby triangle the closest point is found and classified as face, edge or vertex (Ericson,
//! Real-Time Collision Detection, sec. 5.1.5). Features are shared between triangles, so a sphere over a
//! shared edge would be pushed twice. The rule (as in LIGGGHTS' mesh walls and Kremmer & Favier 2001): keep
//! every face contact; keep an edge contact only if no face contact is on a triangle next to that edge and
//! the edge is not yet counted; keep a vertex contact only if no kept face or edge touches the vertex and the
//! vertex is not yet counted. Keys: face `t`, edge `T + e`, vertex `T + E + v`.
//!
//! Triangles are binned into a uniform grid (cells inflated by the largest sphere radius), so a query looks
//! at one cell's list only.

use super::{ContactBuf, MAX_CONTACTS_PER_WALL, WallContact};
use glam::DVec3;
use std::collections::HashMap;

mod props;
pub use props::MassProperties;

#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    #[error("the mesh has no triangles")]
    Empty,
    #[error("triangle {index} is degenerate (zero area, or repeated vertices)")]
    Degenerate { index: usize },
    #[error("a coordinate is not finite (NaN or infinity) in triangle {index}")]
    NotFinite { index: usize },
    #[error("edge shared by more than two triangles (non-manifold) at triangle {index}")]
    NonManifold { index: usize },
    #[error("the mesh is too large for the contact grid ({cells} cells)")]
    TooLarge { cells: usize },
    #[error("cannot open: {0}")]
    Open(std::io::Error),
    #[error("{size} bytes: over the {limit}-byte limit of a mesh file (about 2e7 triangles); decimate the mesh")]
    FileTooLarge { size: u64, limit: u64 },
    #[error("not a readable STL file: {0}")]
    NotStl(std::io::Error),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Feature {
    Face,
    /// local edge 0 = ab, 1 = bc, 2 = ca
    Edge(u8),
    /// local vertex 0 = a, 1 = b, 2 = c
    Vertex(u8),
}

/// The largest STL file read [bytes]: 2e7 triangles in binary STL (84 + 50 bytes a triangle), far more
/// than a bowl or a part needs at the media's scale.
pub const MAX_STL_BYTES: u64 = 84 + 50 * 20_000_000;

/// A mesh's topology and contact grid, read-only ([`TriangleMesh::arrays`]).
#[derive(Debug, Clone, Copy)]
pub struct MeshArrays<'a> {
    /// Global edge id of each triangle's edges ab, bc, ca.
    pub tri_edges: &'a [[u32; 3]],
    /// The (up to two) triangles at each edge; u32::MAX where there is none.
    pub edge_tris: &'a [[u32; 2]],
    pub edge_verts: &'a [[u32; 2]],
    /// The grid's low corner [m], cell size [m] and cells along x, y, z.
    pub grid_origin: DVec3,
    pub grid_cell: f64,
    pub grid_dims: [usize; 3],
    /// Where each cell's triangles begin in `cell_tris` (one entry more than the cells).
    pub cell_start: &'a [u32],
    pub cell_tris: &'a [u32],
    /// The lowest-index triangle at each vertex (where a vertex contact is accounted).
    pub vertex_tri: &'a [u32],
}

#[derive(Debug, Clone)]
pub struct TriangleMesh {
    pub vertices: Vec<DVec3>,
    pub triangles: Vec<[u32; 3]>,
    /// Global edge id of each triangle's edges ab, bc, ca.
    tri_edges: Vec<[u32; 3]>,
    /// The (up to two) triangles at each edge; u32::MAX where there is none.
    edge_tris: Vec<[u32; 2]>,
    edge_verts: Vec<[u32; 2]>,
    /// Unit normal and offset (n . x = offset) of each triangle's plane.
    tri_planes: Vec<(DVec3, f64)>,
    /// Each triangle's bounding box (low and high corners) [m]: a sphere farther from it than its radius
    /// cannot touch the triangle, which spares the closest-point test for the coplanar neighbours of the
    /// triangle under a sphere (a flat floor lists several per grid cell).
    tri_boxes: Vec<[DVec3; 2]>,
    /// Each triangle's edges ab, bc, ca as planes through the edge along the triangle's normal: outward
    /// unit normal m and offset (m . x = offset). The triangle lies behind all three, so a point more than
    /// r in front of one is farther than r from the triangle; this spares the closest-point test for the
    /// triangle that shares a square of a subdivided flat face with the one under a sphere (the two have
    /// the same bounding box), and for the one under it (a point behind all three projects into it).
    tri_edge_planes: Vec<[(DVec3, f64); 3]>,
    grid_origin: DVec3,
    grid_cell: f64,
    grid_dims: [usize; 3],
    cell_start: Vec<u32>,
    cell_tris: Vec<u32>,
    /// Per cell without triangles: a lower bound on the distance from any point of the cell to the mesh
    /// [m] (0 for cells with triangles); see [`TriangleMesh::contacts`].
    cell_clearance: Vec<f32>,
    /// The margin the grid was built with (the largest sphere radius) [m].
    grid_margin: f64,
    /// The lowest-index triangle at each vertex: where a vertex contact is accounted.
    vertex_tri: Vec<u32>,
}

#[inline]
fn closest_point(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> (DVec3, Feature) {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(ap);
    let d2 = ac.dot(ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return (a, Feature::Vertex(0));
    }
    let bp = p - b;
    let d3 = ab.dot(bp);
    let d4 = ac.dot(bp);
    if d3 >= 0.0 && d4 <= d3 {
        return (b, Feature::Vertex(1));
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (a + ab * v, Feature::Edge(0));
    }
    let cp = p - c;
    let d5 = ab.dot(cp);
    let d6 = ac.dot(cp);
    if d6 >= 0.0 && d5 <= d6 {
        return (c, Feature::Vertex(2));
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (a + ac * w, Feature::Edge(2));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (b + (c - b) * w, Feature::Edge(1));
    }
    let denom = 1.0 / (va + vb + vc);
    let v = vb * denom;
    let w = vc * denom;
    (a + ab * v + ac * w, Feature::Face)
}

impl TriangleMesh {
    /// Builds the mesh, its edge topology and its contact grid. `margin` is the largest sphere radius that
    /// will be queried (grid cells are inflated by it).
    pub fn new(vertices: Vec<DVec3>, triangles: Vec<[u32; 3]>, margin: f64) -> Result<Self, MeshError> {
        if triangles.is_empty() {
            return Err(MeshError::Empty);
        }
        for (index, t) in triangles.iter().enumerate() {
            let [a, b, c] = t.map(|k| vertices[k as usize]);
            if !(a.is_finite() && b.is_finite() && c.is_finite()) {
                return Err(MeshError::NotFinite { index });
            }
            let area2 = (b - a).cross(c - a).length();
            let scale = (b - a).length().max((c - a).length()).max((c - b).length());
            if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] || area2 <= 1e-12 * scale * scale {
                return Err(MeshError::Degenerate { index });
            }
        }
        let mut edge_ids: HashMap<(u32, u32), u32> = HashMap::new();
        let mut tri_edges = Vec::with_capacity(triangles.len());
        let mut edge_tris: Vec<[u32; 2]> = Vec::new();
        let mut edge_verts: Vec<[u32; 2]> = Vec::new();
        for (ti, t) in triangles.iter().enumerate() {
            let mut ids = [0u32; 3];
            for (k, id) in ids.iter_mut().enumerate() {
                let (u, v) = (t[k], t[(k + 1) % 3]);
                let key = (u.min(v), u.max(v));
                let e = *edge_ids.entry(key).or_insert_with(|| {
                    edge_tris.push([u32::MAX; 2]);
                    edge_verts.push([key.0, key.1]);
                    (edge_tris.len() - 1) as u32
                });
                let slot = &mut edge_tris[e as usize];
                if slot[0] == u32::MAX {
                    slot[0] = ti as u32;
                } else if slot[1] == u32::MAX {
                    slot[1] = ti as u32;
                } else {
                    return Err(MeshError::NonManifold { index: ti });
                }
                *id = e;
            }
            tri_edges.push(ids);
        }
        let tri_planes: Vec<(DVec3, f64)> = triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|k| vertices[k as usize]);
                let n = (b - a).cross(c - a).normalize();
                (n, n.dot(a))
            })
            .collect();
        let tri_boxes = triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|k| vertices[k as usize]);
                [a.min(b).min(c), a.max(b).max(c)]
            })
            .collect();
        let tri_edge_planes = triangles
            .iter()
            .zip(&tri_planes)
            .map(|(t, &(n, _)): (&[u32; 3], &(DVec3, f64))| {
                let v = t.map(|k| vertices[k as usize]);
                std::array::from_fn(|k| {
                    // (b - a) x n points away from c for a triangle whose normal is (b - a) x (c - a)
                    let m = (v[(k + 1) % 3] - v[k]).cross(n).normalize();
                    (m, m.dot(v[k]))
                })
            })
            .collect();
        let mut mesh = TriangleMesh {
            tri_planes,
            tri_boxes,
            tri_edge_planes,
            vertices,
            triangles,
            tri_edges,
            edge_tris,
            edge_verts,
            grid_origin: DVec3::ZERO,
            grid_cell: 1.0,
            grid_dims: [1, 1, 1],
            cell_start: Vec::new(),
            cell_tris: Vec::new(),
            cell_clearance: Vec::new(),
            grid_margin: margin,
            vertex_tri: Vec::new(),
        };
        mesh.vertex_tri = vec![u32::MAX; mesh.vertices.len()];
        for (ti, t) in mesh.triangles.iter().enumerate() {
            for &v in t {
                let slot = &mut mesh.vertex_tri[v as usize];
                *slot = (*slot).min(ti as u32);
            }
        }
        mesh.build_grid(margin)?;
        Ok(mesh)
    }

    fn build_grid(&mut self, margin: f64) -> Result<(), MeshError> {
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        for v in &self.vertices {
            lo = lo.min(*v);
            hi = hi.max(*v);
        }
        lo -= DVec3::splat(margin);
        hi += DVec3::splat(margin);
        let extent = hi - lo;
        // Cells of about a sphere diameter and a quarter, but no more than ~2^21 in all.
        let (cell, dims) = super::fit_grid(extent, (2.5 * margin).max(extent.max_element() / 256.0).max(1e-9), (1u64 << 21) as f64);
        self.grid_dims = dims;
        self.grid_origin = lo;
        self.grid_cell = cell;
        let [nx, ny, nz] = self.grid_dims;
        let ncell = nx * ny * nz;
        let mut counts = vec![0u32; ncell + 1];
        let cells_of = |t: &[u32; 3]| {
            let [a, b, c] = t.map(|k| self.vertices[k as usize]);
            let tlo = a.min(b).min(c) - DVec3::splat(margin) - lo;
            let thi = a.max(b).max(c) + DVec3::splat(margin) - lo;
            let i0 = (tlo / cell).floor().max(DVec3::ZERO);
            let i1 = (thi / cell).floor();
            let cl = |x: f64, n: usize| (x as usize).min(n - 1);
            ([cl(i0.x, nx), cl(i0.y, ny), cl(i0.z, nz)], [cl(i1.x, nx), cl(i1.y, ny), cl(i1.z, nz)])
        };
        let mut total = 0usize;
        for t in &self.triangles {
            let (a, b) = cells_of(t);
            for z in a[2]..=b[2] {
                for y in a[1]..=b[1] {
                    for x in a[0]..=b[0] {
                        counts[x + nx * (y + ny * z)] += 1;
                        total += 1;
                    }
                }
            }
            if total > 1 << 26 {
                return Err(MeshError::TooLarge { cells: total });
            }
        }
        let mut start = vec![0u32; ncell + 1];
        for c in 0..ncell {
            start[c + 1] = start[c] + counts[c];
        }
        let mut fill = start.clone();
        let mut tris = vec![0u32; total];
        for (ti, t) in self.triangles.iter().enumerate() {
            let (a, b) = cells_of(t);
            for z in a[2]..=b[2] {
                for y in a[1]..=b[1] {
                    for x in a[0]..=b[0] {
                        let c = x + nx * (y + ny * z);
                        tris[fill[c] as usize] = ti as u32;
                        fill[c] += 1;
                    }
                }
            }
        }
        self.cell_start = start;
        self.cell_tris = tris;
        self.cell_clearance = self.clearance_field(margin);
        Ok(())
    }

    /// Chebyshev distance (in cells) from every cell to the nearest cell holding a triangle, by a
    /// breadth-first sweep over the 26 neighbours, turned into a clearance. Why it bounds the distance: a
    /// triangle is listed in every cell its bounding box inflated by `margin` touches, so from a cell k
    /// cells (Chebyshev) away from every listed cell, some axis separates the point from that inflated box
    /// by at least (k - 1) cells, and from the triangle by (k - 1) cells + margin.
    fn clearance_field(&self, margin: f64) -> Vec<f32> {
        let [nx, ny, nz] = self.grid_dims;
        let ncell = nx * ny * nz;
        let mut steps = vec![u32::MAX; ncell];
        let mut queue = std::collections::VecDeque::new();
        for (c, k) in steps.iter_mut().enumerate() {
            if self.cell_start[c + 1] > self.cell_start[c] {
                *k = 0;
                queue.push_back(c);
            }
        }
        while let Some(c) = queue.pop_front() {
            let (x, y, z) = (c % nx, (c / nx) % ny, c / (nx * ny));
            let next = steps[c] + 1;
            for dz in -1i64..=1 {
                for dy in -1i64..=1 {
                    for dx in -1i64..=1 {
                        let (a, b, e) = (x as i64 + dx, y as i64 + dy, z as i64 + dz);
                        if a < 0 || b < 0 || e < 0 || a >= nx as i64 || b >= ny as i64 || e >= nz as i64 {
                            continue;
                        }
                        let d = a as usize + nx * (b as usize + ny * e as usize);
                        if steps[d] == u32::MAX {
                            steps[d] = next;
                            queue.push_back(d);
                        }
                    }
                }
            }
        }
        steps
            .iter()
            .map(|&k| {
                let bound = if k == 0 { 0.0 } else { margin + (k - 1) as f64 * self.grid_cell };
                // rounded down, so that the f32 stays a lower bound
                let f = bound as f32;
                if f as f64 > bound { f.next_down() } else { f }
            })
            .collect()
    }

    /// How far `p` lies in front of each of triangle `t`'s edge planes (negative: behind). The triangle is
    /// behind all three, so `p` is at least the largest of them from it.
    #[inline]
    fn edge_distances(&self, t: u32, p: DVec3) -> [f64; 3] {
        let [(m0, o0), (m1, o1), (m2, o2)] = self.tri_edge_planes[t as usize];
        [m0.dot(p) - o0, m1.dot(p) - o1, m2.dot(p) - o2]
    }

    /// Triangle `t`'s corners. Indexed one by one: `[u32; 3]::map` here was not inlined in the query,
    /// and returning its array through the stack stalled on store forwarding (0.9 % of a step at 1e4).
    #[inline]
    fn corners(&self, t: u32) -> [DVec3; 3] {
        let [a, b, c] = self.triangles[t as usize];
        [self.vertices[a as usize], self.vertices[b as usize], self.vertices[c as usize]]
    }

    /// The mesh's topology and contact grid as arrays (what the GPU backend copies to the device).
    pub fn arrays(&self) -> MeshArrays<'_> {
        MeshArrays {
            tri_edges: &self.tri_edges,
            edge_tris: &self.edge_tris,
            edge_verts: &self.edge_verts,
            grid_origin: self.grid_origin,
            grid_cell: self.grid_cell,
            grid_dims: self.grid_dims,
            cell_start: &self.cell_start,
            cell_tris: &self.cell_tris,
            vertex_tri: &self.vertex_tri,
        }
    }

    /// The largest sphere radius the contact grid was built for [m].
    pub fn grid_margin(&self) -> f64 {
        self.grid_margin
    }

    pub fn edge_count(&self) -> usize {
        self.edge_tris.len()
    }

    /// Axis-aligned bounds of the vertices.
    pub fn bounds(&self) -> (DVec3, DVec3) {
        self.vertices.iter().fold((DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)), |(lo, hi), v| (lo.min(*v), hi.max(*v)))
    }

    /// Contacts of a sphere with the mesh (see the module notes), and the centre's clearance: a lower bound
    /// on its distance from the mesh [m]. The bound is the smallest of: the distance to the plane of each
    /// triangle listed in the centre's cell (a triangle is never closer than its plane), and, for every
    /// triangle not listed there, the cell's clearance plus the centre's distance to the cell's faces
    /// (unlisted triangles are more than `margin` from the cell, see `clearance_field`). Outside the grid,
    /// `margin` plus the distance to the grid's box.
    #[inline]
    pub fn contacts(&self, p: DVec3, r: f64, out: &mut ContactBuf) -> f64 {
        let rel = (p - self.grid_origin) / self.grid_cell;
        let [nx, ny, nz] = self.grid_dims;
        let dims = DVec3::new(nx as f64, ny as f64, nz as f64);
        if rel.x < 0.0 || rel.y < 0.0 || rel.z < 0.0 || rel.x >= dims.x || rel.y >= dims.y || rel.z >= dims.z {
            let outside = (-rel).max(rel - dims).max(DVec3::ZERO) * self.grid_cell;
            return self.grid_margin + outside.length();
        }
        let (x, y, z) = (rel.x as usize, rel.y as usize, rel.z as usize);
        let c = x + nx * (y + ny * z);
        // distance from the centre to the nearest face of its cell
        // rel >= 0 here, so truncation is the floor (and no libm call on baseline x86-64)
        let frac = rel - DVec3::new(x as f64, y as f64, z as f64);
        let to_face = frac.min(DVec3::ONE - frac).min_element() * self.grid_cell;
        let list = &self.cell_tris[self.cell_start[c] as usize..self.cell_start[c + 1] as usize];
        if list.is_empty() {
            return self.cell_clearance[c] as f64 + to_face;
        }
        let mut clearance = self.grid_margin + to_face;

        // Candidates of this sphere, classified; a handful at most.
        const CAP: usize = 2 * MAX_CONTACTS_PER_WALL;
        let mut cand: [(u32, Feature, DVec3, f64); CAP] = [(0, Feature::Face, DVec3::ZERO, 0.0); CAP];
        let mut nc = 0;
        let r2 = r * r;
        // r and a margin far above the round-off of an edge plane's distance (~1e-16 of the coordinates)
        let edge_reach = r + 1e-9 * (r + p.abs().max_element());
        for &t in list {
            // cheap reject: farther from the triangle's plane than the radius
            let (pn, off) = self.tri_planes[t as usize];
            let signed = pn.dot(p) - off;
            let plane_distance = signed.abs();
            clearance = clearance.min(plane_distance);
            if plane_distance >= r {
                continue;
            }
            // outside the box grown by r (and a margin far above round-off, so that no touching triangle
            // is ever skipped): farther than r from the triangle
            let [lo, hi] = self.tri_boxes[t as usize];
            let grow = DVec3::splat(r * (1.0 + 1e-9));
            if p.cmplt(lo - grow).any() || p.cmpgt(hi + grow).any() {
                continue;
            }
            // by the edge planes: more than r in front of one, out of reach; behind all three, the centre
            // projects into the triangle, whose closest point is then that projection (a face contact,
            // the common case under a sphere resting on a wall, without the closest-point test)
            let beyond = self.edge_distances(t, p);
            if beyond.iter().any(|&e| e > edge_reach) {
                continue;
            }
            if beyond.iter().all(|&e| e < 0.0) {
                if nc < CAP {
                    cand[nc] = (t, Feature::Face, p - pn * signed, plane_distance);
                    nc += 1;
                }
                continue;
            }
            let [a, b, cc] = self.corners(t);
            let (q, f) = closest_point(p, a, b, cc);
            let d2 = (p - q).length_squared();
            if d2 < r2 && nc < CAP {
                cand[nc] = (t, f, q, d2.sqrt());
                nc += 1;
            }
        }
        if nc == 0 {
            return clearance;
        }
        let cand = &cand[..nc];
        let tcount = self.triangles.len() as u32;
        let ecount = self.edge_tris.len() as u32;
        let face_on = |tri: u32| cand.iter().any(|c| c.1 == Feature::Face && c.0 == tri);
        let mut used_edges: [u32; CAP] = [u32::MAX; CAP];
        let mut n_edges = 0;
        let mut used_verts: [u32; CAP] = [u32::MAX; CAP];
        let mut n_verts = 0;
        let emit = |t: u32, key: u32, q: DVec3, dist: f64, out: &mut ContactBuf| {
            let normal = if dist > 1e-12 * r {
                (p - q) * (1.0 / dist)
            } else {
                let [a, b, c] = self.corners(t);
                (b - a).cross(c - a).normalize()
            };
            out.push(WallContact { key, normal, overlap: r - dist, point: q });
        };
        // faces
        for &(t, f, q, d) in cand {
            if f == Feature::Face {
                emit(t, t, q, d, out);
            }
        }
        // edges
        for &(t, f, q, d) in cand {
            if let Feature::Edge(k) = f {
                let e = self.tri_edges[t as usize][k as usize];
                let [t0, t1] = self.edge_tris[e as usize];
                if face_on(t0) || (t1 != u32::MAX && face_on(t1)) {
                    continue;
                }
                if used_edges[..n_edges].contains(&e) {
                    continue;
                }
                used_edges[n_edges] = e;
                n_edges += 1;
                emit(t, tcount + e, q, d, out);
            }
        }
        // vertices
        for &(t, f, q, d) in cand {
            if let Feature::Vertex(k) = f {
                let v = self.triangles[t as usize][k as usize];
                let touches_face = cand.iter().any(|c| c.1 == Feature::Face && self.triangles[c.0 as usize].contains(&v));
                let touches_edge = used_edges[..n_edges].iter().any(|&e| self.edge_verts[e as usize].contains(&v));
                if touches_face || touches_edge || used_verts[..n_verts].contains(&v) {
                    continue;
                }
                used_verts[n_verts] = v;
                n_verts += 1;
                emit(t, tcount + ecount + v, q, d, out);
            }
        }
        clearance
    }

    /// Reads an STL file (ASCII or binary); `scale` converts its length unit to m (0.001 for mm).
    pub fn from_stl(path: &std::path::Path, scale: f64, margin: f64) -> Result<Self, MeshError> {
        let mut file = std::fs::File::open(path).map_err(MeshError::Open)?;
        // the mesh, its grid and its accounts grow with the file: refused above the bound before reading
        let size = file.metadata().map_err(MeshError::Open)?.len();
        if size > MAX_STL_BYTES {
            return Err(MeshError::FileTooLarge { size, limit: MAX_STL_BYTES });
        }
        let mesh = stl_io::read_stl(&mut file).map_err(MeshError::NotStl)?;
        let vertices = mesh.vertices.iter().map(|v| DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64) * scale).collect();
        let triangles = mesh.faces.iter().map(|f| f.vertices.map(|k| k as u32)).collect();
        TriangleMesh::new(vertices, triangles, margin)
    }

    /// An open box (floor and four side walls), normals facing inwards, between corners `lo` and `hi`.
    /// Each face is split into squares of side at most `cell` (two triangles each), as the LIGGGHTS bench's
    /// `make_box_stl.py` does; `cell = None` gives two triangles a face.
    pub fn open_box(lo: DVec3, hi: DVec3, cell: Option<f64>, margin: f64) -> Result<Self, MeshError> {
        let mut vertices: Vec<DVec3> = Vec::new();
        let mut index: HashMap<[u64; 3], u32> = HashMap::new();
        let mut triangles = Vec::new();
        let mut vid = |p: DVec3, vertices: &mut Vec<DVec3>| {
            *index.entry(p.to_array().map(f64::to_bits)).or_insert_with(|| {
                vertices.push(p);
                (vertices.len() - 1) as u32
            })
        };
        let d = hi - lo;
        // (origin, u, v): floor and four sides, u x v pointing into the box
        let faces = [
            (lo, DVec3::new(d.x, 0.0, 0.0), DVec3::new(0.0, d.y, 0.0)),
            (lo, DVec3::new(0.0, 0.0, d.z), DVec3::new(d.x, 0.0, 0.0)),
            (DVec3::new(hi.x, lo.y, lo.z), DVec3::new(0.0, 0.0, d.z), DVec3::new(0.0, d.y, 0.0)),
            (DVec3::new(lo.x, hi.y, lo.z), DVec3::new(d.x, 0.0, 0.0), DVec3::new(0.0, 0.0, d.z)),
            (lo, DVec3::new(0.0, d.y, 0.0), DVec3::new(0.0, 0.0, d.z)),
        ];
        for (p0, u, v) in faces {
            let split = |len: f64| cell.map(|c| (len / c).ceil().max(1.0) as usize).unwrap_or(1);
            let (nu, nv) = (split(u.length()), split(v.length()));
            for i in 0..nu {
                for j in 0..nv {
                    let at = |a: usize, b: usize| {
                        // exact at the face's far edges, so that shared corners weld
                        let s = if a == nu { u } else { u * (a as f64 / nu as f64) };
                        let t = if b == nv { v } else { v * (b as f64 / nv as f64) };
                        p0 + s + t
                    };
                    let a = vid(at(i, j), &mut vertices);
                    let b = vid(at(i + 1, j), &mut vertices);
                    let c = vid(at(i + 1, j + 1), &mut vertices);
                    let e = vid(at(i, j + 1), &mut vertices);
                    triangles.push([a, b, c]);
                    triangles.push([a, c, e]);
                }
            }
        }
        TriangleMesh::new(vertices, triangles, margin)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> TriangleMesh {
        // unit square in z = 0 made of two triangles sharing the diagonal (0,0)-(1,1)
        let v = vec![DVec3::new(0.0, 0.0, 0.0), DVec3::new(1.0, 0.0, 0.0), DVec3::new(1.0, 1.0, 0.0), DVec3::new(0.0, 1.0, 0.0)];
        TriangleMesh::new(v, vec![[0, 1, 2], [0, 2, 3]], 0.1).unwrap()
    }

    #[test]
    fn a_sphere_over_the_shared_edge_or_vertex_touches_once() {
        let m = square();
        for p in [
            DVec3::new(0.5, 0.5, 0.05),  // on the shared diagonal
            DVec3::new(0.0, 0.0, 0.05),  // on a shared vertex
            DVec3::new(0.3, 0.31, 0.05), // face of one triangle next to the diagonal
        ] {
            let mut out = ContactBuf::default();
            m.contacts(p, 0.1, &mut out);
            assert_eq!(out.len(), 1, "at {p}: {:?}", out.as_slice());
            let c = out.as_slice()[0];
            assert!((c.overlap - 0.05).abs() < 1e-12);
            assert!((c.normal - DVec3::Z).length() < 1e-12);
        }
    }

    #[test]
    fn the_outer_edge_of_a_box_is_one_edge_contact() {
        let m = TriangleMesh::open_box(DVec3::ZERO, DVec3::ONE, None, 0.1).unwrap();
        // sphere outside the box past the edge between floor (z=0) and wall y=0, diagonally below
        let p = DVec3::new(0.5, -0.05, -0.05);
        let mut out = ContactBuf::default();
        m.contacts(p, 0.1, &mut out);
        assert_eq!(out.len(), 1);
        let d = 0.05f64 * 2f64.sqrt();
        assert!((out.as_slice()[0].overlap - (0.1 - d)).abs() < 1e-12);
        // inside the box in the floor-wall corner: two faces
        let mut out = ContactBuf::default();
        m.contacts(DVec3::new(0.5, 0.05, 0.05), 0.1, &mut out);
        assert_eq!(out.len(), 2);
    }

    /// The clearance `contacts` returns never exceeds the true distance to the mesh (brute force over every
    /// triangle), inside the grid and outside it, on an open box split into squares and on a tilted,
    /// non-axis-aligned mesh (an octahedron), and is never far below it next to a face. The engine skips a
    /// sphere's wall query on this bound, so a bound above the distance would miss contacts.
    #[test]
    fn the_clearance_is_a_lower_bound_on_the_distance() {
        use rand::{RngExt, SeedableRng};
        let octa = {
            let v: Vec<DVec3> = [DVec3::X, -DVec3::X, DVec3::Y, -DVec3::Y, DVec3::Z, -DVec3::Z]
                .iter()
                .map(|&p| glam::DQuat::from_euler(glam::EulerRot::XYZ, 0.3, 0.5, 0.7) * (p * 0.1))
                .collect();
            let t = vec![[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]];
            TriangleMesh::new(v, t, 0.005).unwrap()
        };
        let boxed = TriangleMesh::open_box(DVec3::splat(-0.1), DVec3::splat(0.1), Some(0.03), 0.005).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for mesh in [&boxed, &octa] {
            let truth = |p: DVec3| {
                mesh.triangles
                    .iter()
                    .map(|t| {
                        let [a, b, c] = t.map(|k| mesh.vertices[k as usize]);
                        (p - closest_point(p, a, b, c).0).length()
                    })
                    .fold(f64::INFINITY, f64::min)
            };
            let (mut near, mut ratio_sum) = (0, 0.0);
            for _ in 0..20000 {
                let p = DVec3::new(rng.random_range(-0.16..0.16), rng.random_range(-0.16..0.16), rng.random_range(-0.16..0.16));
                let mut out = ContactBuf::default();
                let clearance = mesh.contacts(p, 0.005, &mut out);
                let d = truth(p);
                // 1e-12 m: round-off of the plane distances
                assert!(clearance <= d + 1e-12, "clearance {clearance} above the distance {d} at {p}");
                if d < 0.02 {
                    near += 1;
                    ratio_sum += clearance.max(0.0) / d;
                }
            }
            assert!(near > 500, "too few points near the surface: {near}");
            // useful, not only safe: near the surface the bound is on average a fair part of the distance
            // (a plane through a listed triangle may pass close to a point the triangle itself is far from)
            let mean = ratio_sum / near as f64;
            assert!(mean > 0.5, "the clearance is {mean:.3} of the distance on average");
        }
    }

    /// The edge-plane test rejects only triangles out of reach (the closest point farther than the reach,
    /// brute force), and a point behind all three edge planes has the closest point `closest_point`
    /// finds, its projection (a face); and the test is of use: on a floor split into squares it rejects
    /// about a third of the triangles the bounding boxes let through.
    #[test]
    fn the_edge_planes_reject_only_triangles_out_of_reach() {
        use rand::{RngExt, SeedableRng};
        let boxed = TriangleMesh::open_box(DVec3::splat(-0.1), DVec3::splat(0.1), Some(0.03), 0.005).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let r = 0.005;
        let (mut in_box, mut rejected, mut inside) = (0, 0, 0);
        for _ in 0..20000 {
            // over the floor, within a radius of it
            let p = DVec3::new(rng.random_range(-0.1..0.1), rng.random_range(-0.1..0.1), rng.random_range(0.0..r));
            for t in 0..boxed.triangles.len() {
                let [a, b, c] = boxed.corners(t as u32);
                let e = boxed.edge_distances(t as u32, p);
                let beyond = e.iter().any(|&x| x > r);
                let (q, feature) = closest_point(p, a, b, c);
                if beyond {
                    let d = (p - q).length();
                    assert!(d > r, "triangle {t} rejected at {p} but {d} from it");
                }
                // behind every edge plane: the closest point is the projection onto the plane (to round-off:
                // 1e-15 m is some 50 ulp of these 0.1 m coordinates)
                if e.iter().all(|&x| x < 0.0) {
                    inside += 1;
                    let (n, off) = boxed.tri_planes[t];
                    let projection = p - n * (n.dot(p) - off);
                    assert!((q - projection).length() < 1e-15, "triangle {t} at {p}: {q} against {projection}");
                    assert!(feature == Feature::Face || e.iter().any(|&x| x > -1e-12), "{feature:?} inside triangle {t} at {p}");
                }
                let [lo, hi] = boxed.tri_boxes[t];
                if (p - lo).min_element() > -r && (hi - p).min_element() > -r {
                    in_box += 1;
                    rejected += beyond as usize;
                }
            }
        }
        // of the triangles whose grown box holds the point (none of which the box test rejects), the
        // half-square under the point is kept and its partner mostly not; near a square's border the
        // neighbours' triangles join, most of them in reach: about a third are rejected (32 % at this seed)
        assert!(rejected * 4 > in_box, "{rejected} of {in_box} rejected");
        // every point over the floor is inside one of the floor's triangles (or on an edge)
        assert!(inside > 19_000, "only {inside} of 20000 points inside a triangle");
    }

    #[test]
    fn degenerate_triangles_are_refused() {
        let v = vec![DVec3::ZERO, DVec3::X, DVec3::X * 2.0];
        assert!(matches!(TriangleMesh::new(v, vec![[0, 1, 2]], 0.1), Err(MeshError::Degenerate { index: 0 })));
    }
}
