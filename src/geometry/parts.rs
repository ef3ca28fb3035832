//! Workpiece meshes made in the project (the parts of the presets and tests, written to STL by `vibrobowl
//! part`): a flat plate, a closed box (a blade-like bar), a regular prism (a cylinder) and a ring (a
//! washer: a classic of vibratory finishing). Closed parts have outward-facing triangles and every edge
//! shared by two of them.

use glam::DVec3;

/// Vertices and triangles of a surface [m].
pub type Surface = (Vec<DVec3>, Vec<[u32; 3]>);

/// A flat square-cut plate at z = 0 over [0, lx] x [0, ly], one-sided (an open surface), each side cut
/// in `nx` x `ny` squares of two triangles.
pub fn plate(lx: f64, ly: f64, nx: usize, ny: usize) -> Surface {
    let (nx, ny) = (nx.max(1), ny.max(1));
    let mut v = Vec::with_capacity((nx + 1) * (ny + 1));
    for j in 0..=ny {
        for i in 0..=nx {
            v.push(DVec3::new(lx * i as f64 / nx as f64, ly * j as f64 / ny as f64, 0.0));
        }
    }
    let id = |i: usize, j: usize| (i + (nx + 1) * j) as u32;
    let mut t = Vec::with_capacity(2 * nx * ny);
    for j in 0..ny {
        for i in 0..nx {
            t.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            t.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    (v, t)
}

/// A closed box between corners `lo` and `hi`, two triangles a face.
pub fn closed_box(lo: DVec3, hi: DVec3) -> Surface {
    let corner = |k: usize| DVec3::new(if k & 1 == 0 { lo.x } else { hi.x }, if k & 2 == 0 { lo.y } else { hi.y }, if k & 4 == 0 { lo.z } else { hi.z });
    // outward faces (corner bits: x = 1, y = 2, z = 4)
    let quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
    let t = quads.iter().flat_map(|q: &[u32; 4]| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect();
    ((0..8).map(corner).collect(), t)
}

/// The analytic bowl's trough as a triangle mesh (src/geometry/bowl.rs: a U profile in (r, z), the
/// central column and the outer wall standing on a half circle, floor at `floor_z`), walls drawn up to one
/// trough width above the bend: `segments` round the axis, a quarter as many round the half circle (so
/// that both chords' sagittas are alike, ~1.1e-5 m at 360 segments for the small bowl's 0.3 m rim). An
/// open surface; its vertices lie on the analytic one. For running a bowl as a mesh wall (the GPU
/// backend's meshed-bowl check, or an STL bowl's starting point).
pub fn bowl_trough(inner_radius: f64, outer_radius: f64, floor_z: f64, segments: usize) -> Surface {
    let b = crate::geometry::AnnularBowl { inner_radius, outer_radius, floor_z };
    let (a, rc, zb) = (b.half_width(), b.centre_radius(), floor_z + b.half_width());
    let arc = (segments / 4).max(4);
    let mut profile = vec![(inner_radius, zb + 2.0 * a)];
    profile.extend((0..=arc).map(|k| {
        let th = std::f64::consts::PI * (1.0 + k as f64 / arc as f64);
        (rc + a * th.cos(), zb + a * th.sin())
    }));
    profile.push((outer_radius, zb + 2.0 * a));
    let np = profile.len();
    let mut v = Vec::with_capacity(segments * np);
    for k in 0..segments {
        let (s, c) = (std::f64::consts::TAU * k as f64 / segments as f64).sin_cos();
        v.extend(profile.iter().map(|&(r, z)| DVec3::new(r * c, r * s, z)));
    }
    let mut t = Vec::with_capacity(2 * segments * (np - 1));
    for k in 0..segments {
        let (c0, c1) = ((k * np) as u32, (((k + 1) % segments) * np) as u32);
        for j in 0..np as u32 - 1 {
            t.push([c0 + j, c1 + j, c1 + j + 1]);
            t.push([c0 + j, c1 + j + 1, c0 + j + 1]);
        }
    }
    (v, t)
}

/// A regular `segments`-gon prism of circumradius `radius` about z from 0 to `height` (a cylinder).
pub fn prism(radius: f64, height: f64, segments: usize) -> Surface {
    let n = segments.max(3);
    let mut v: Vec<DVec3> = (0..2 * n)
        .map(|k| {
            let a = std::f64::consts::TAU * (k % n) as f64 / n as f64;
            DVec3::new(radius * a.cos(), radius * a.sin(), if k < n { 0.0 } else { height })
        })
        .collect();
    v.push(DVec3::ZERO);
    v.push(DVec3::new(0.0, 0.0, height));
    let (n32, bottom, top) = (n as u32, 2 * n as u32, 2 * n as u32 + 1);
    let mut t = Vec::with_capacity(4 * n);
    for k in 0..n32 {
        let k1 = (k + 1) % n32;
        t.push([bottom, k1, k]);
        t.push([top, n32 + k, n32 + k1]);
        t.push([k, k1, n32 + k1]);
        t.push([k, n32 + k1, n32 + k]);
    }
    (v, t)
}

/// A ring (washer) about z: inner and outer radius, from z = 0 to `height`, `segments` round.
pub fn ring(inner: f64, outer: f64, height: f64, segments: usize) -> Surface {
    let n = segments.max(3) as u32;
    // per angle k: inner bottom, outer bottom, outer top, inner top
    let mut v = Vec::with_capacity(4 * n as usize);
    for k in 0..n {
        let a = std::f64::consts::TAU * k as f64 / n as f64;
        let (c, s) = (a.cos(), a.sin());
        for (r, z) in [(inner, 0.0), (outer, 0.0), (outer, height), (inner, height)] {
            v.push(DVec3::new(r * c, r * s, z));
        }
    }
    let at = |k: u32, j: u32| 4 * (k % n) + j;
    let mut t = Vec::with_capacity(8 * n as usize);
    for k in 0..n {
        let q = |j0: u32, j1: u32, t: &mut Vec<[u32; 3]>| {
            // the quad between profile points j0 -> j1 at angles k and k + 1
            let (a, b, c, d) = (at(k, j0), at(k + 1, j0), at(k + 1, j1), at(k, j1));
            t.push([a, b, c]);
            t.push([a, c, d]);
        };
        // bottom (inner -> outer, facing -z), outer side, top, inner side
        q(1, 0, &mut t);
        q(1, 2, &mut t);
        q(2, 3, &mut t);
        q(3, 0, &mut t);
    }
    // the quads above wind as seen from their outer side only where the profile runs counter-clockwise;
    // orient every triangle outwards from the ring's centre line (r = (inner + outer)/2, z = h/2)
    let mid_r = 0.5 * (inner + outer);
    for tri in &mut t {
        let [a, b, c] = tri.map(|k| v[k as usize]);
        let centre = (a + b + c) / 3.0;
        let radial = DVec3::new(centre.x, centre.y, 0.0).normalize_or_zero();
        let axis_point = radial * mid_r + DVec3::new(0.0, 0.0, 0.5 * height);
        if (b - a).cross(c - a).dot(centre - axis_point) < 0.0 {
            tri.swap(1, 2);
        }
    }
    (v, t)
}

/// Writes a surface as binary STL.
pub fn write_stl(path: &std::path::Path, (v, t): &Surface) -> std::io::Result<()> {
    let tris: Vec<stl_io::Triangle> = t
        .iter()
        .map(|tri| {
            let [a, b, c] = tri.map(|k| v[k as usize]);
            let n = (b - a).cross(c - a).normalize_or_zero().as_vec3();
            stl_io::Triangle { normal: stl_io::Normal::new(n.to_array()), vertices: [a, b, c].map(|p| stl_io::Vertex::new(p.as_vec3().to_array())) }
        })
        .collect();
    let mut file = std::io::BufWriter::new(std::fs::File::create(path)?);
    stl_io::write_stl(&mut file, tris.iter())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::TriangleMesh;

    fn mesh((v, t): Surface) -> TriangleMesh {
        TriangleMesh::new(v, t, 0.01).unwrap()
    }

    /// A regular N-gon prism of circumradius R, height h, density rho, against its closed forms (area
    /// N/2 R^2 sin(2 pi/N); polar moment of the N-gon J = N R^4 sin(th)(2 + cos(th))/12, th = 2 pi/N, so
    /// I_zz = rho h J and I_xx = rho (h J/2 + A h^3/12)): 1e-9 relative, round-off only.
    #[test]
    fn a_prism_has_the_mass_properties_of_a_prism() {
        let (r, h, n, rho) = (0.03, 0.05, 24usize, 2700.0);
        let m = mesh(prism(r, h, n));
        assert_eq!(m.open_edges(), 0);
        let p = m.mass_properties(rho).unwrap();
        let th = std::f64::consts::TAU / n as f64;
        let area = 0.5 * n as f64 * r * r * th.sin();
        let j = n as f64 * r.powi(4) * th.sin() * (2.0 + th.cos()) / 12.0;
        let mass = rho * area * h;
        let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
        assert!(rel(p.mass, mass) < 1e-9, "{} against {mass}", p.mass);
        assert!((p.centre - DVec3::new(0.0, 0.0, h / 2.0)).length() < 1e-12);
        assert!(rel(p.inertia.z_axis.z, rho * h * j) < 1e-9);
        let ixx = rho * (h * j / 2.0 + area * h.powi(3) / 12.0);
        assert!(rel(p.inertia.x_axis.x, ixx) < 1e-9 && rel(p.inertia.y_axis.y, ixx) < 1e-9);
    }

    /// The ring is closed and faces out: positive volume pi (R^2 - r^2) h for many segments (to the
    /// polygon's area ratio sin(th)/th), the centre line outside the solid and the ring's body inside.
    #[test]
    fn the_ring_is_a_closed_outward_solid() {
        let (ri, ro, h, n) = (0.02, 0.035, 0.01, 64);
        let m = mesh(ring(ri, ro, h, n));
        assert_eq!(m.open_edges(), 0);
        let th = std::f64::consts::TAU / n as f64;
        let want = 0.5 * n as f64 * th.sin() * (ro * ro - ri * ri) * h;
        let p = m.mass_properties(1.0).unwrap();
        assert!((p.volume / want - 1.0).abs() < 1e-9, "{} against {want}", p.volume);
        assert!(!m.contains(DVec3::new(0.0, 0.0, h / 2.0)));
        assert!(m.contains(DVec3::new(0.5 * (ri + ro), 0.0, h / 2.0)));
        // every triangle faces away from the ring's body
        assert!(m.winding_number(DVec3::new(0.5 * (ri + ro), 0.0, h / 2.0)) > 0.99);
    }
}
