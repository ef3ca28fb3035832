//! What a mesh is as a surface and as a solid: triangle areas, where a contact's feature is accounted,
//! open edges, inside or outside, and the mass properties of the solid it bounds.
//!
//! Mass properties by the divergence theorem over the signed tetrahedra of the surface (Mirtich, J. Graphics
//! Tools 1 (1996); Eberly, "Polyhedral Mass Properties (Revisited)", 2002): each triangle's integrals of 1,
//! x, y, z, x^2, y^2, z^2, xy, yz, zx over the tetrahedron it spans with the origin, in closed form. Inside
//! or outside by the generalised winding number, the sum of the triangles' solid angles over 4 pi (Van
//! Oosterom & Strackee, IEEE Trans. Biomed. Eng. 30 (1983) 125 for the solid angle).

use super::TriangleMesh;
use glam::{DMat3, DVec3};

/// The solid a closed mesh bounds, at a density.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassProperties {
    /// [m^3], > 0.
    pub volume: f64,
    /// [kg]
    pub mass: f64,
    /// Centre of mass, mesh frame [m].
    pub centre: DVec3,
    /// Inertia tensor about the centre of mass, mesh axes [kg m^2].
    pub inertia: DMat3,
}

/// Eberly's subexpressions of one coordinate of a triangle's corners.
fn subexpressions(w0: f64, w1: f64, w2: f64) -> (f64, f64, f64, [f64; 3]) {
    let t0 = w0 + w1;
    let f1 = t0 + w2;
    let t1 = w0 * w0;
    let t2 = t1 + w1 * t0;
    let f2 = t2 + w2 * f1;
    let f3 = w0 * t1 + w1 * t2 + w2 * f2;
    let g = [f2 + w0 * (f1 + w0), f2 + w1 * (f1 + w1), f2 + w2 * (f1 + w2)];
    (f1, f2, f3, g)
}

impl TriangleMesh {
    /// Area of triangle `t` [m^2].
    pub fn triangle_area(&self, t: usize) -> f64 {
        let [a, b, c] = self.corners(t as u32);
        0.5 * (b - a).cross(c - a).length()
    }

    /// The triangle a contact's feature key is accounted to: a face its own, an edge or a vertex the
    /// lowest-index triangle that holds it (fixed by index, so that the sums repeat bit for bit).
    #[inline]
    pub fn triangle_of_key(&self, key: u32) -> u32 {
        let t = self.triangles.len() as u32;
        let e = self.edge_tris.len() as u32;
        if key < t {
            key
        } else if key < t + e {
            let [a, b] = self.edge_tris[(key - t) as usize];
            a.min(b)
        } else {
            self.vertex_tri[(key - t - e) as usize]
        }
    }

    /// Edges held by one triangle only (0 for a closed surface).
    pub fn open_edges(&self) -> usize {
        self.edge_tris.iter().filter(|t| t[1] == u32::MAX).count()
    }

    /// The generalised winding number of the surface about `p`: 1 (or -1, for inward-facing triangles)
    /// inside a closed surface, 0 outside.
    pub fn winding_number(&self, p: DVec3) -> f64 {
        let mut sum = 0.0;
        for t in 0..self.triangles.len() {
            let [a, b, c] = self.corners(t as u32).map(|v| v - p);
            let (la, lb, lc) = (a.length(), b.length(), c.length());
            let num = a.dot(b.cross(c));
            let den = la * lb * lc + a.dot(b) * lc + a.dot(c) * lb + b.dot(c) * la;
            sum += 2.0 * num.atan2(den);
        }
        sum / (4.0 * std::f64::consts::PI)
    }

    /// Whether `p` lies inside the closed surface.
    pub fn contains(&self, p: DVec3) -> bool {
        self.winding_number(p).abs() > 0.5
    }

    /// Volume, mass, centre and inertia of the solid the (closed) surface bounds, at `density` [kg/m^3].
    /// Either orientation of the triangles is taken (inward-facing ones give a negative signed volume,
    /// turned round). `None` when the surface encloses no volume.
    pub fn mass_properties(&self, density: f64) -> Option<MassProperties> {
        // integrals of 1, x, y, z, x^2, y^2, z^2, xy, yz, zx over the solid
        let mut s = [0.0f64; 10];
        for t in 0..self.triangles.len() {
            let [p0, p1, p2] = self.corners(t as u32);
            let d = (p1 - p0).cross(p2 - p0);
            let (f1x, f2x, f3x, gx) = subexpressions(p0.x, p1.x, p2.x);
            let (_, f2y, f3y, gy) = subexpressions(p0.y, p1.y, p2.y);
            let (_, f2z, f3z, gz) = subexpressions(p0.z, p1.z, p2.z);
            s[0] += d.x * f1x;
            s[1] += d.x * f2x;
            s[2] += d.y * f2y;
            s[3] += d.z * f2z;
            s[4] += d.x * f3x;
            s[5] += d.y * f3y;
            s[6] += d.z * f3z;
            s[7] += d.x * (p0.y * gx[0] + p1.y * gx[1] + p2.y * gx[2]);
            s[8] += d.y * (p0.z * gy[0] + p1.z * gy[1] + p2.z * gy[2]);
            s[9] += d.z * (p0.x * gz[0] + p1.x * gz[1] + p2.x * gz[2]);
        }
        let mult = [1.0 / 6.0, 1.0 / 24.0, 1.0 / 24.0, 1.0 / 24.0, 1.0 / 60.0, 1.0 / 60.0, 1.0 / 60.0, 1.0 / 120.0, 1.0 / 120.0, 1.0 / 120.0];
        for (v, m) in s.iter_mut().zip(mult) {
            *v *= m;
        }
        let (lo, hi) = self.bounds();
        let scale = (hi - lo).max_element();
        if s[0].is_nan() || s[0].abs() <= 1e-12 * scale * scale * scale {
            return None;
        }
        let sign = s[0].signum();
        let s = s.map(|v| v * sign * density);
        let mass = s[0];
        let c = DVec3::new(s[1], s[2], s[3]) / mass;
        let xx = s[5] + s[6] - mass * (c.y * c.y + c.z * c.z);
        let yy = s[4] + s[6] - mass * (c.z * c.z + c.x * c.x);
        let zz = s[4] + s[5] - mass * (c.x * c.x + c.y * c.y);
        let xy = -(s[7] - mass * c.x * c.y);
        let yz = -(s[8] - mass * c.y * c.z);
        let zx = -(s[9] - mass * c.z * c.x);
        let inertia = DMat3::from_cols(DVec3::new(xx, xy, zx), DVec3::new(xy, yy, yz), DVec3::new(zx, yz, zz));
        Some(MassProperties { volume: mass / density, mass, centre: c, inertia })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn closed_box(lo: DVec3, hi: DVec3) -> TriangleMesh {
        let (v, t) = crate::geometry::parts::closed_box(lo, hi);
        TriangleMesh::new(v, t, 0.01).unwrap()
    }

    /// Box a x b x c of density rho: m = rho a b c, I_xx = m (b^2 + c^2) / 12 (and so on), centre at the
    /// middle; 1e-9 relative (the closed forms are exact; round-off only).
    #[test]
    fn a_box_has_the_mass_properties_of_a_box() {
        let (lo, hi) = (DVec3::new(0.1, -0.2, 0.3), DVec3::new(0.4, 0.3, 0.5));
        let m = closed_box(lo, hi);
        assert_eq!(m.open_edges(), 0);
        let p = m.mass_properties(7800.0).unwrap();
        let d = hi - lo;
        let mass = 7800.0 * d.x * d.y * d.z;
        assert!((p.mass / mass - 1.0).abs() < 1e-9);
        assert!((p.centre - (lo + hi) * 0.5).length() < 1e-12);
        let want = DVec3::new(d.y * d.y + d.z * d.z, d.z * d.z + d.x * d.x, d.x * d.x + d.y * d.y) * (mass / 12.0);
        let got = DVec3::new(p.inertia.x_axis.x, p.inertia.y_axis.y, p.inertia.z_axis.z);
        assert!(((got - want) / want).abs().max_element() < 1e-9, "{got} against {want}");
        assert!(p.inertia.x_axis.y.abs() < 1e-12 * want.x && p.inertia.y_axis.z.abs() < 1e-12 * want.x);
        assert!(m.contains((lo + hi) * 0.5) && !m.contains(hi + DVec3::splat(0.01)));
        // outward triangles: winding number +1 inside
        assert!((m.winding_number((lo + hi) * 0.5) - 1.0).abs() < 1e-12);
    }
}
