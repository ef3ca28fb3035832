//! Wall geometry: where a sphere touches a wall, in the wall's own frame.
//!
//! Each wall kind answers one question: for a sphere of centre `p` and radius `r` (wall frame), which
//! contacts are there, each with a unit normal pointing from the wall into the sphere, the overlap, the
//! contact point on the wall and a key that stays the same while the sphere touches the same feature (the
//! key indexes the contact's tangential history).

mod bowl;
mod mesh;
pub mod parts;
mod plane;
mod wall;

pub use bowl::AnnularBowl;
pub use mesh::{MassProperties, MeshArrays, MeshError, TriangleMesh};
pub use plane::Plane;
pub use wall::{Wall, WallMotion, WallState};

use glam::DVec3;

/// One sphere-wall contact in the wall frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallContact {
    /// Feature key (face, edge or vertex of a mesh; 0 for analytic walls).
    pub key: u32,
    /// Unit normal from the wall into the sphere.
    pub normal: DVec3,
    /// Overlap [m], > 0.
    pub overlap: f64,
    /// Contact point on the wall surface [m].
    pub point: DVec3,
}

/// The most contacts one sphere may have with one wall (a sphere in a mesh's concave corner touches three
/// faces; more are dropped and counted in the step statistics).
/// The farthest a particle may be from the origin [m] (a scene's start, a checkpoint's state).
pub const MAX_COORDINATE: f64 = 1e3;

/// The smallest cell of at least `min_cell` for which a grid over `extent` has at most `budget` cells
/// (cells grow by 2^(1/3) at a time), and the grid's dimensions.
pub fn fit_grid(extent: DVec3, min_cell: f64, budget: f64) -> (f64, [usize; 3]) {
    let mut cell = min_cell.max(1e-12);
    // a NaN or infinite size would never fit: one cell (and the caller's checks stop the run)
    if !(extent.is_finite() && cell.is_finite()) {
        return (f64::MAX, [1, 1, 1]);
    }
    loop {
        let d = (extent / cell).floor() + DVec3::ONE;
        if d.x * d.y * d.z <= budget {
            return (cell, [d.x as usize, d.y as usize, d.z as usize]);
        }
        cell *= 1.26;
    }
}

pub const MAX_CONTACTS_PER_WALL: usize = 4;

/// A small fixed-capacity list, so that contact detection allocates nothing.
#[derive(Debug, Clone, Copy)]
pub struct ContactBuf {
    len: usize,
    items: [WallContact; MAX_CONTACTS_PER_WALL],
    /// Contacts that did not fit.
    pub dropped: usize,
}

impl Default for ContactBuf {
    fn default() -> Self {
        ContactBuf { len: 0, items: [WallContact { key: 0, normal: DVec3::ZERO, overlap: 0.0, point: DVec3::ZERO }; MAX_CONTACTS_PER_WALL], dropped: 0 }
    }
}

impl ContactBuf {
    #[inline]
    pub fn push(&mut self, c: WallContact) {
        if self.len < MAX_CONTACTS_PER_WALL {
            self.items[self.len] = c;
            self.len += 1;
        } else {
            self.dropped += 1;
        }
    }
    #[inline]
    pub fn clear(&mut self) {
        self.len = 0;
        self.dropped = 0;
    }
    #[inline]
    pub fn as_slice(&self) -> &[WallContact] {
        &self.items[..self.len]
    }
    #[inline]
    pub fn len(&self) -> usize {
        self.len
    }
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// FNV-1a, 64 bit, over a stream of 64-bit words (each as its 8 little-endian bytes), in hex: a record of
/// exact bits (a mesh's, a scene's particles') that a changed bit changes.
pub fn fnv1a_words(words: impl Iterator<Item = u64>) -> String {
    let h = words.fold(0xcbf2_9ce4_8422_2325u64, |h, w| w.to_le_bytes().iter().fold(h, |h, &b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)));
    format!("{h:016x}")
}

/// The shape of a wall. What each shape is to the CPU engine and the views (its contacts, its meshes
/// for display, its outline, its description) is dispatched here alone; a new shape extends these
/// methods (and the GPU backend's kernels, `gpu::upload`).
#[derive(Debug, Clone)]
pub enum WallShape {
    Plane(Plane),
    Bowl(AnnularBowl),
    Mesh(std::sync::Arc<TriangleMesh>),
}

impl WallShape {
    /// Contacts of a sphere (wall frame) with this wall, appended to `out`. Returns the sphere centre's
    /// clearance: a lower bound on its distance from the wall surface [m] (the exact distance for the
    /// analytic walls). Distance to a surface is 1-Lipschitz in the point, so a sphere of radius `r` whose
    /// centre has moved less than `clearance - r` (in the wall frame) since cannot touch the wall: the
    /// engine skips the query until then.
    #[inline]
    pub fn contacts(&self, p: DVec3, r: f64, out: &mut ContactBuf) -> f64 {
        match self {
            WallShape::Plane(w) => w.contacts(p, r, out),
            WallShape::Bowl(w) => w.contacts(p, r, out),
            WallShape::Mesh(w) => w.contacts(p, r, out),
        }
    }

    /// A triangle mesh of the wall for display, wall frame: an open bowl is drawn up to `z_top`, a
    /// plane as a 0.6 m square round its point.
    pub fn display_mesh(&self, z_top: f64) -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
        match self {
            WallShape::Mesh(m) => (m.vertices.iter().map(|v| v.as_vec3().to_array()).collect(), m.triangles.clone()),
            WallShape::Plane(p) => {
                let n = p.normal.normalize();
                let u = n.any_orthonormal_vector() * 0.3;
                let v = n.cross(u);
                let c = p.point;
                let verts = [c - u - v, c + u - v, c + u + v, c - u + v].map(|x| x.as_vec3().to_array()).to_vec();
                (verts, vec![[0, 1, 2], [0, 2, 3]])
            }
            WallShape::Bowl(b) => {
                let profile = b.profile(16, z_top);
                let around = 64u32;
                let np = profile.len() as u32;
                let mut verts = Vec::new();
                for k in 0..around {
                    let phi = std::f64::consts::TAU * k as f64 / around as f64;
                    for &(r, z) in &profile {
                        verts.push([(r * phi.cos()) as f32, (r * phi.sin()) as f32, z as f32]);
                    }
                }
                let mut tris = Vec::new();
                for k in 0..around {
                    let (a0, a1) = (k * np, ((k + 1) % around) * np);
                    for j in 0..np - 1 {
                        tris.push([a0 + j, a1 + j, a1 + j + 1]);
                        tris.push([a0 + j, a1 + j + 1, a0 + j + 1]);
                    }
                }
                (verts, tris)
            }
        }
    }

    /// Line segments that outline the wall for a wireframe view, wall frame: a bowl's profile every
    /// 30 deg and its rims, a plane's 0.6 m grid, every edge of a mesh once (a huge mesh thinned to about
    /// 20 000 of them, so that a frame stays cheap). `z_top` bounds an open bowl.
    pub fn wireframe(&self, z_top: f64) -> Vec<(DVec3, DVec3)> {
        let mut out = Vec::new();
        match self {
            WallShape::Bowl(b) => {
                let profile = b.profile(12, z_top);
                let around = 48;
                let at = |(r, z): (f64, f64), k: usize| {
                    let phi = std::f64::consts::TAU * k as f64 / around as f64;
                    DVec3::new(r * phi.cos(), r * phi.sin(), z)
                };
                for k in (0..around).step_by(4) {
                    for w in profile.windows(2) {
                        out.push((at(w[0], k), at(w[1], k)));
                    }
                }
                for &pt in profile.iter().skip(1).step_by(2).chain([profile[0], profile[profile.len() - 1]].iter()) {
                    for k in 0..around {
                        out.push((at(pt, k), at(pt, k + 1)));
                    }
                }
            }
            WallShape::Plane(p) => {
                let n = p.normal.normalize();
                let u = n.any_orthonormal_vector();
                let v = n.cross(u);
                let half = 0.3;
                for k in 0..=6 {
                    let s = -half + 2.0 * half * k as f64 / 6.0;
                    out.push((p.point + u * s - v * half, p.point + u * s + v * half));
                    out.push((p.point + v * s - u * half, p.point + v * s + u * half));
                }
            }
            WallShape::Mesh(m) => {
                let mut edges: Vec<(u32, u32)> =
                    m.triangles.iter().flat_map(|t| [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])]).map(|(a, b)| (a.min(b), a.max(b))).collect();
                edges.sort_unstable();
                edges.dedup();
                let stride = edges.len().div_ceil(20_000).max(1);
                out.extend(edges.iter().step_by(stride).map(|&(a, b)| (m.vertices[a as usize], m.vertices[b as usize])));
            }
        }
        out
    }

    /// The height a view draws an open wall up to by default [m, wall frame]: a bowl's walls one trough
    /// width above its bend (a plane or a mesh has its own extent).
    pub fn default_top(&self) -> f64 {
        match self {
            WallShape::Bowl(b) => b.bend_z() + 2.0 * b.half_width(),
            _ => 0.0,
        }
    }

    /// What the shape is, for a run's resolved scene: an analytic wall's parameters, a mesh's counts and
    /// the FNV-1a hash of its vertices' bits and its triangles (two runs read the same mesh or not).
    pub fn describe(&self) -> serde_json::Value {
        use serde_json::json;
        let value = |v: DVec3| json!(v.to_array());
        match self {
            WallShape::Plane(p) => json!({ "plane": { "point": value(p.point), "normal": value(p.normal) } }),
            WallShape::Bowl(b) => json!({ "bowl": { "inner_radius": b.inner_radius, "outer_radius": b.outer_radius, "floor_z": b.floor_z } }),
            WallShape::Mesh(m) => {
                let verts = m.vertices.iter().flat_map(|v| v.to_array().map(f64::to_bits));
                let tris = m.triangles.iter().flat_map(|t| t.map(u64::from));
                json!({ "mesh": { "vertices": m.vertices.len(), "triangles": m.triangles.len(), "fnv1a": fnv1a_words(verts.chain(tris)) } })
            }
        }
    }

    pub fn kind(&self) -> &'static str {
        match self {
            WallShape::Plane(_) => "plane",
            WallShape::Bowl(_) => "bowl",
            WallShape::Mesh(_) => "mesh",
        }
    }
}
