//! The container's walls (`[[walls]]`) and the mesh files a scene reads, kept for the scenes edited
//! from it.

use super::raw::{RawMotion, RawScene, RawWall};
use super::{MAX_BOX_TRIANGLES, finite, material_id, positive, vec3};
use crate::contact::material::Material;
use crate::error::{Error, Result};
use crate::geometry::MeshError;
use crate::geometry::{AnnularBowl, Plane, TriangleMesh, Wall, WallMotion, WallShape};
use glam::DVec3;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// The STL files a scene reads, each read once: a scene edited from it (a slider moved in the app, a
/// study's case) is validated again without reading its files again.
#[derive(Debug, Default)]
pub(crate) struct MeshFiles {
    /// The folder relative paths start from (the scene file's).
    base_dir: PathBuf,
    /// By path, scale and contact margin (their bits).
    read: Mutex<HashMap<(PathBuf, u64, u64), Arc<TriangleMesh>>>,
    /// Files read from disk so far.
    reads: std::sync::atomic::AtomicUsize,
}

impl MeshFiles {
    pub(crate) fn new(base_dir: &Path) -> Self {
        MeshFiles { base_dir: base_dir.to_path_buf(), ..Default::default() }
    }

    /// Where a file named in the scene lies.
    pub(crate) fn path(&self, file: impl AsRef<Path>) -> PathBuf {
        self.base_dir.join(file)
    }

    /// The mesh of an STL file at `scale` [m per file unit] with its contact grid for `margin` [m].
    pub(crate) fn read(&self, path: &Path, scale: f64, margin: f64) -> std::result::Result<Arc<TriangleMesh>, MeshError> {
        let key = (path.to_path_buf(), scale.to_bits(), margin.to_bits());
        let mut read = self.read.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        if let Some(m) = read.get(&key) {
            return Ok(m.clone());
        }
        let mesh = Arc::new(TriangleMesh::from_stl(path, scale, margin)?);
        self.reads.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        read.insert(key, mesh.clone());
        Ok(mesh)
    }

    /// Files read from disk so far.
    pub(crate) fn reads(&self) -> usize {
        self.reads.load(std::sync::atomic::Ordering::Relaxed)
    }
}

/// The scene's own walls (`[[walls]]`, meshes read relative to `base_dir`, grids sized for spheres up to
/// `r_max`) and the indices of those the container carries.
pub(super) fn container_walls(raw: &RawScene, files: &MeshFiles, r_max: f64, materials: &[Material]) -> Result<(Vec<Wall>, Vec<usize>)> {
    let material_id = |key: &str, name: &str| material_id(materials, key, name);
    let mut walls = Vec::new();
    let mut carried = Vec::new();
    for (k, w) in raw.walls.iter().enumerate() {
        let key = |f: &str| format!("walls[{k}].{f}");
        let (shape, material, motion, on_container) = match w {
            RawWall::Plane { point, normal, material, motion, on_container } => {
                let n = vec3(&key("normal"), *normal)?;
                if n.length() < 1e-12 {
                    return Err(Error::invalid(key("normal"), format!("{normal:?}"), "the normal has zero length", "give the plane's normal, e.g. [0, 0, 1]"));
                }
                (WallShape::Plane(Plane { point: vec3(&key("point"), *point)?, normal: n.normalize() }), material, motion, on_container)
            }
            RawWall::Bowl { inner_radius, outer_radius, floor_z, material, motion, on_container } => {
                let ri = positive(&key("inner_radius"), *inner_radius, "the central column's radius in m")?;
                let ro = positive(&key("outer_radius"), *outer_radius, "the outer wall's radius in m")?;
                if ro - ri <= 2.0 * r_max {
                    return Err(Error::invalid(
                        key("outer_radius"),
                        ro,
                        format!("the trough ({:.4} m wide) is not wider than the largest sphere's diameter ({:.4} m)", ro - ri, 2.0 * r_max),
                        "make outer_radius - inner_radius larger than a sphere diameter (several diameters for a real bowl)",
                    ));
                }
                (
                    WallShape::Bowl(AnnularBowl { inner_radius: ri, outer_radius: ro, floor_z: finite(&key("floor_z"), *floor_z)? }),
                    material,
                    motion,
                    on_container,
                )
            }
            RawWall::Mesh { file, scale, offset, material, motion, on_container } => {
                let scale = positive(&key("scale"), scale.unwrap_or(1.0), "the file's length unit in m (0.001 for mm)")?;
                let path = files.path(file);
                let mut mesh = files.read(&path, scale, r_max).map_err(|e| {
                    Error::invalid(
                        key("file"),
                        format!("\"{}\"", path.display()),
                        e.to_string(),
                        "give the path (relative to the scene file) of a valid STL file without degenerate triangles",
                    )
                })?;
                if let Some(o) = offset {
                    let o = vec3(&key("offset"), *o)?;
                    let moved = TriangleMesh::new(mesh.vertices.iter().map(|v| *v + o).collect(), mesh.triangles.clone(), r_max)
                        .map_err(|e| Error::invalid(key("offset"), format!("{o}"), e.to_string(), "check the mesh"))?;
                    mesh = Arc::new(moved);
                }
                (WallShape::Mesh(mesh), material, motion, on_container)
            }
            RawWall::BoxMesh { min, max, cell, material, motion, on_container } => {
                let (lo, hi) = (vec3(&key("min"), *min)?, vec3(&key("max"), *max)?);
                let cell = cell.map(|c| positive(&key("cell"), c, "a cell size in m, e.g. 0.03")).transpose()?;
                if let Some(c) = cell {
                    // the triangles it would make (floor and four sides, two a square), counted
                    // before any is: its grid and its per-triangle accounts grow with them
                    let n = ((hi - lo) / c).ceil().max(DVec3::ONE);
                    let triangles = 2.0 * (n.x * n.y + 2.0 * n.z * (n.x + n.y));
                    if triangles.is_nan() || triangles > MAX_BOX_TRIANGLES {
                        return Err(Error::invalid(
                            key("cell"),
                            c,
                            format!("would split the box into {triangles:.3e} triangles (at most {MAX_BOX_TRIANGLES:e})"),
                            "use a cell of a few sphere diameters",
                        ));
                    }
                }
                let mesh = TriangleMesh::open_box(lo, hi, cell, r_max)
                    .map_err(|e| Error::invalid(key("max"), format!("{max:?}"), e.to_string(), "give max > min on every axis"))?;
                (WallShape::Mesh(Arc::new(mesh)), material, motion, on_container)
            }
        };
        if *on_container {
            if motion.is_some() {
                return Err(Error::invalid(
                    key("motion"),
                    "{...}",
                    "a wall on the container moves with it and cannot have a motion of its own",
                    "remove the motion, or on_container",
                ));
            }
            carried.push(k);
        }
        let mut wall = Wall::new(shape, material_id(&key("material"), material)?);
        wall.name = format!("wall_{k}");
        if matches!(w, RawWall::BoxMesh { .. }) {
            wall.kind = "box_mesh";
        }
        if let Some(RawMotion::Sine { amplitude, omega, phase_deg }) = motion {
            wall.state.motion = WallMotion::Sine {
                amplitude: vec3(&key("motion.amplitude"), *amplitude)?,
                omega: finite(&key("motion.omega"), *omega)?,
                phase: finite(&key("motion.phase_deg"), *phase_deg)?.to_radians(),
            };
        }
        walls.push(wall);
    }
    Ok((walls, carried))
}
