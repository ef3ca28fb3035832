//! An infinite plane through `point` with unit `normal` pointing to the side where spheres live.

use super::{ContactBuf, WallContact};
use glam::DVec3;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    pub point: DVec3,
    /// Unit normal.
    pub normal: DVec3,
}

impl Plane {
    #[inline]
    pub fn contacts(&self, p: DVec3, r: f64, out: &mut ContactBuf) -> f64 {
        let s = (p - self.point).dot(self.normal);
        if s < r {
            out.push(WallContact { key: 0, normal: self.normal, overlap: r - s, point: p - self.normal * s });
        }
        s
    }
}
