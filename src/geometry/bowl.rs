//! An analytic annular bowl: a U-shaped trough of revolution about the wall frame's z axis, between a
//! central column of radius `inner_radius` and an outer wall of radius `outer_radius`. The cross-section (in
//! the r-z half-plane) is two vertical lines joined at the bottom by a half circle of radius
//! `a = (outer - inner)/2` centred at `r_c = (outer + inner)/2`, `z_b = floor_z + a`. The walls go up without
//! limit (an open bowl that never spills).
//!
//! The nearest point of a surface of revolution to a point lies in the point's meridian plane, so the
//! contact reduces to the nearest point of the U curve in the r-z plane. The region inside the U is convex
//! and its boundary smooth, so there is one nearest point (key 0) as long as the trough is wider than a
//! sphere (checked when the scene is read). The wall is treated as flat at the contact (R* = R of the sphere).

use super::{ContactBuf, WallContact};
use glam::DVec3;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AnnularBowl {
    pub inner_radius: f64,
    pub outer_radius: f64,
    /// Height of the trough's lowest point [m].
    pub floor_z: f64,
}

impl AnnularBowl {
    pub fn half_width(&self) -> f64 {
        0.5 * (self.outer_radius - self.inner_radius)
    }
    pub fn centre_radius(&self) -> f64 {
        0.5 * (self.outer_radius + self.inner_radius)
    }
    /// The U cross-section in the r-z half-plane for drawing: down the inner wall from `z_top`, round the
    /// half circle in `segments` pieces, up the outer wall to `z_top` (at least a half-width above the bend).
    pub fn profile(&self, segments: usize, z_top: f64) -> Vec<(f64, f64)> {
        let (a, rc, zb) = (self.half_width(), self.centre_radius(), self.bend_z());
        let top = z_top.max(zb + a);
        let mut profile = vec![(self.inner_radius, top), (self.inner_radius, zb)];
        for k in 1..segments {
            let th = std::f64::consts::PI * k as f64 / segments as f64;
            profile.push((rc - a * th.cos(), zb - a * th.sin()));
        }
        profile.push((self.outer_radius, zb));
        profile.push((self.outer_radius, top));
        profile
    }

    /// z of the centre of the bottom half circle.
    pub fn bend_z(&self) -> f64 {
        self.floor_z + self.half_width()
    }

    /// Signed distance from the U surface, positive inside the trough, and the unit normal into the trough
    /// in the r-z plane expressed in 3D.
    #[inline]
    pub fn signed_distance(&self, p: DVec3) -> (f64, DVec3) {
        let r = (p.x * p.x + p.y * p.y).sqrt();
        let e_r = if r > 0.0 { DVec3::new(p.x / r, p.y / r, 0.0) } else { DVec3::X };
        let zb = self.bend_z();
        if p.z >= zb {
            let d_inner = r - self.inner_radius;
            let d_outer = self.outer_radius - r;
            if d_inner <= d_outer { (d_inner, e_r) } else { (d_outer, -e_r) }
        } else {
            let dr = r - self.centre_radius();
            let dz = p.z - zb;
            let d = (dr * dr + dz * dz).sqrt();
            let a = self.half_width();
            if d > 0.0 {
                // normal points from the curve towards the centre of the half circle
                (a - d, (e_r * dr + DVec3::Z * dz) * (-1.0 / d))
            } else {
                (a, DVec3::Z)
            }
        }
    }

    #[inline]
    pub fn contacts(&self, p: DVec3, r: f64, out: &mut ContactBuf) -> f64 {
        let (s, n) = self.signed_distance(p);
        if s < r {
            out.push(WallContact { key: 0, normal: n, overlap: r - s, point: p - n * s });
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distances_on_each_part_of_the_u() {
        let b = AnnularBowl { inner_radius: 0.1, outer_radius: 0.3, floor_z: 0.0 };
        // above the bend, near the outer wall
        let (s, n) = b.signed_distance(DVec3::new(0.0, 0.28, 0.5));
        assert!((s - 0.02).abs() < 1e-12 && (n - DVec3::new(0.0, -1.0, 0.0)).length() < 1e-12);
        // bottom of the trough
        let (s, n) = b.signed_distance(DVec3::new(0.2, 0.0, 0.01));
        assert!((s - 0.01).abs() < 1e-12 && (n - DVec3::Z).length() < 1e-12);
        // near the column
        let (s, _) = b.signed_distance(DVec3::new(-0.105, 0.0, 0.2));
        assert!((s - 0.005).abs() < 1e-12);
    }
}
