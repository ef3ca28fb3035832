//! Wall geometry: where a sphere touches a wall, in the wall's own frame.
//!
//! Each wall kind answers one question: for a sphere of centre `p` and radius `r` (wall frame), which
//! contacts are there, each with a unit normal pointing from the wall into the sphere, the overlap, the
//! contact point on the wall and a key that stays the same while the sphere touches the same feature (the
//! key indexes the contact's tangential history).

mod bowl;
mod mesh;
mod plane;

pub use bowl::AnnularBowl;
pub use mesh::{MeshError, TriangleMesh};
pub use plane::Plane;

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
        ContactBuf {
            len: 0,
            items: [WallContact {
                key: 0,
                normal: DVec3::ZERO,
                overlap: 0.0,
                point: DVec3::ZERO,
            }; MAX_CONTACTS_PER_WALL],
            dropped: 0,
        }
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

/// The shape of a wall.
#[derive(Debug, Clone)]
pub enum WallShape {
    Plane(Plane),
    Bowl(AnnularBowl),
    Mesh(std::sync::Arc<TriangleMesh>),
}

impl WallShape {
    /// Contacts of a sphere (wall frame) with this wall, appended to `out`.
    #[inline]
    pub fn contacts(&self, p: DVec3, r: f64, out: &mut ContactBuf) {
        match self {
            WallShape::Plane(w) => w.contacts(p, r, out),
            WallShape::Bowl(w) => w.contacts(p, r, out),
            WallShape::Mesh(w) => w.contacts(p, r, out),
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
