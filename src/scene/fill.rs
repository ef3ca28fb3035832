//! Filling: N spheres placed without overlap in a region (a box, or the bowl's trough), seeded.
//!
//! `Random` is random sequential insertion (each sphere tried at up to 2000 random places against a hash
//! grid of those already placed); it reaches about 30 % solid fraction at most. `Lattice` is a jittered
//! simple-cubic lattice (spacing 2.2 r_max unless set), layer by layer from the bottom (as the LIGGGHTS bench's
//! `make_lattice_data.py`), dense enough for a settled bed ten layers deep.

use super::{Arrangement, FillRegion, FillSpec};
use super::{ParticleInit, Wall};
use crate::error::{Error, Result};
use crate::geometry::{ContactBuf, WallShape};
use glam::DVec3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;

/// Places the fill's spheres; `existing` (explicit particles) and `walls` (at rest) are avoided.
pub fn place(spec: &FillSpec, density: f64, walls: &[Wall], existing: &[ParticleInit], seed: u64) -> Result<Vec<ParticleInit>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let cell = 2.0 * spec.radius_max;
    let key = |p: DVec3| {
        let q = (p / cell).floor();
        (q.x as i64, q.y as i64, q.z as i64)
    };
    let mut grid: HashMap<(i64, i64, i64), Vec<usize>> = HashMap::new();
    let mut placed: Vec<ParticleInit> = Vec::with_capacity(spec.count);
    for (k, p) in existing.iter().enumerate() {
        grid.entry(key(p.pos)).or_default().push(usize::MAX - k);
    }
    let get = |placed: &[ParticleInit], idx: usize| -> (DVec3, f64) {
        if idx > usize::MAX / 2 {
            let p = &existing[usize::MAX - idx];
            (p.pos, p.radius)
        } else {
            (placed[idx].pos, placed[idx].radius)
        }
    };
    let mut buf = ContactBuf::default();
    // closed workpieces: a sphere wholly inside one touches no triangle, yet does not fit
    let solids: Vec<(usize, &crate::geometry::TriangleMesh)> = walls
        .iter()
        .enumerate()
        .filter_map(|(k, w)| match &w.shape {
            crate::geometry::WallShape::Mesh(m) if w.kind == "workpiece" && m.open_edges() == 0 => Some((k, &**m)),
            _ => None,
        })
        .collect();
    let fits = |placed: &[ParticleInit], grid: &HashMap<(i64, i64, i64), Vec<usize>>, p: DVec3, r: f64, buf: &mut ContactBuf| {
        for w in walls {
            buf.clear();
            let local = w.state.rotation.inverse() * (p - w.state.translation);
            w.shape.contacts(local, r, buf);
            if !buf.is_empty() {
                return false;
            }
        }
        for &(k, m) in &solids {
            let w = &walls[k];
            if m.contains(w.state.rotation.inverse() * (p - w.state.translation)) {
                return false;
            }
        }
        let (cx, cy, cz) = key(p);
        // a neighbour's centre is within r + r_max_any; existing particles may be larger than the fill's
        for dz in -1..=1 {
            for dy in -1..=1 {
                for dx in -1..=1 {
                    if let Some(list) = grid.get(&(cx + dx, cy + dy, cz + dz)) {
                        for &idx in list {
                            let (q, rq) = get(placed, idx);
                            if (p - q).length_squared() < (r + rq) * (r + rq) {
                                return false;
                            }
                        }
                    }
                }
            }
        }
        true
    };
    let bounds = region_bounds(spec, walls);
    if !(bounds.1 - bounds.0).cmpge(DVec3::ZERO).all() || !(bounds.1 - bounds.0).is_finite() {
        return Err(Error::invalid(
            "fill.region",
            format!("centres between {:?} and {:?}", bounds.0.to_array(), bounds.1.to_array()),
            "the region leaves no room for a sphere (for a bowl: z_max must be above the trough floor by a diameter)",
            "enlarge the fill region (fill.region.max, or fill.region.z_max)",
        ));
    }
    let radius = |rng: &mut ChaCha8Rng| {
        if spec.radius_max > spec.radius_min { rng.random_range(spec.radius_min..spec.radius_max) } else { spec.radius_min }
    };
    // inside every wall that holds the media (a region reaching past a container would put spheres
    // outside it, where no wall touches them)
    let in_containers = |p: DVec3, r: f64| walls.iter().all(|w| w.container_depth(p).is_none_or(|d| d >= r));
    let in_region = |p: DVec3, r: f64| {
        in_containers(p, r)
            && match spec.region {
                FillRegion::Box { min, max } => (p - DVec3::splat(r)).cmpge(min).all() && (p + DVec3::splat(r)).cmple(max).all(),
                FillRegion::Bowl { wall, z_max } => {
                    let w = &walls[wall];
                    let local = w.state.rotation.inverse() * (p - w.state.translation);
                    match &w.shape {
                        WallShape::Bowl(b) => local.z + r <= z_max && b.signed_distance(local).0 >= r,
                        _ => false,
                    }
                }
            }
    };
    // a box region with a corner outside a container: most draws land where no sphere may go
    let reaches_out = walls.iter().enumerate().find(|(_, w)| {
        let (lo, hi) = bounds;
        (0..8).any(|c| {
            let corner = DVec3::new([lo.x, hi.x][c & 1], [lo.y, hi.y][(c >> 1) & 1], [lo.z, hi.z][c >> 2]);
            w.container_depth(corner).is_some_and(|d| d < 0.0)
        })
    });
    let cannot_fit = |placed: usize| match (spec.region, reaches_out) {
        (FillRegion::Box { .. }, Some((j, w))) => Error::invalid(
            "fill.region",
            format!("{:?} to {:?}", bounds.0.to_array(), bounds.1.to_array()),
            format!("only {placed} of {} spheres fit: the region reaches outside walls[{j}] ({}), where no sphere is placed", spec.count, w.kind),
            "make the fill region lie inside the container",
        ),
        _ => Error::invalid(
            "fill.count",
            spec.count,
            format!("only {placed} spheres fit in the fill region"),
            "enlarge fill.region, lower fill.count, or use fill.arrangement = \"lattice\" (denser)",
        ),
    };
    match spec.arrangement {
        Arrangement::Random => {
            for _ in 0..spec.count {
                let r = radius(&mut rng);
                let mut ok = false;
                for _ in 0..2000 {
                    let p = DVec3::new(
                        rng.random_range(bounds.0.x..=bounds.1.x),
                        rng.random_range(bounds.0.y..=bounds.1.y),
                        rng.random_range(bounds.0.z..=bounds.1.z),
                    );
                    if in_region(p, r) && fits(&placed, &grid, p, r, &mut buf) {
                        grid.entry(key(p)).or_default().push(placed.len());
                        placed.push(init(p, r, density, spec.material));
                        ok = true;
                        break;
                    }
                }
                if !ok {
                    return Err(cannot_fit(placed.len()));
                }
            }
        }
        Arrangement::Lattice => {
            let a = spec.lattice_spacing;
            let jitter = spec.lattice_jitter;
            // sites at the centres of cubes of side a from the region's lower corner
            let lower = bounds.0 - DVec3::splat(spec.radius_max);
            let n = ((bounds.1 - lower) / a).floor() + DVec3::ONE;
            let (nx, ny, nz) = (n.x as usize, n.y as usize, n.z as usize);
            // a region far larger than the fill (most sites outside the bowl, say) would be walked site by
            // site: refuse before that takes for ever
            if n.x * n.y * n.z > 1e3 * spec.count as f64 + 1e7 {
                return Err(Error::invalid(
                    "fill.region",
                    format!("{nx} x {ny} x {nz} lattice sites"),
                    format!("far more sites than the {} spheres to place", spec.count),
                    "make the fill region fit the fill (a few times its volume)",
                ));
            }
            'outer: for k in 0..nz {
                for j in 0..ny {
                    for i in 0..nx {
                        if placed.len() == spec.count {
                            break 'outer;
                        }
                        let r = radius(&mut rng);
                        let site = lower + (DVec3::new(i as f64, j as f64, k as f64) + DVec3::splat(0.5)) * a;
                        let p = site + DVec3::new(rng.random_range(-jitter..=jitter), rng.random_range(-jitter..=jitter), rng.random_range(-jitter..=jitter));
                        if in_region(p, r) && fits(&placed, &grid, p, r, &mut buf) {
                            grid.entry(key(p)).or_default().push(placed.len());
                            placed.push(init(p, r, density, spec.material));
                        }
                    }
                }
            }
            if placed.len() < spec.count {
                return Err(cannot_fit(placed.len()));
            }
        }
    }
    Ok(placed)
}

fn init(pos: DVec3, radius: f64, density: f64, material: u16) -> ParticleInit {
    ParticleInit { pos, vel: DVec3::ZERO, omega: DVec3::ZERO, radius, density, material }
}

/// World-frame box in which centres are drawn (for a lattice, its first site is the lower corner).
fn region_bounds(spec: &FillSpec, walls: &[Wall]) -> (DVec3, DVec3) {
    let r = spec.radius_max;
    match spec.region {
        FillRegion::Box { min, max } => (min + DVec3::splat(r), max - DVec3::splat(r)),
        FillRegion::Bowl { wall, z_max } => {
            let w = &walls[wall];
            let WallShape::Bowl(b) = &w.shape else { unreachable!("validated: fill region wall is a bowl") };
            let ro = b.outer_radius - r;
            let lo = DVec3::new(-ro, -ro, b.floor_z + r);
            let hi = DVec3::new(ro, ro, z_max - r);
            // bowls are placed by translation only when filled (at rest)
            (lo + w.state.translation, hi + w.state.translation)
        }
    }
}
