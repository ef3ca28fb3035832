//! Workpieces: parts in the media, read from STL and placed in the bowl frame; a fixtured part is a mesh
//! wall carried by the container (its reactions act on the container as the bowl's do), whose surface is
//! accounted triangle by triangle ([`crate::surface`]).
//!
//! Checks before anything runs: the name (it names the outputs), the mesh, and that the part lies in the
//! media's space: every vertex inside each analytic wall (the trough of a bowl, the front of a plane), and
//! no vertex of one part inside another closed part.

use super::raw::RawWorkpiece;
use super::{positive, vec3};
use crate::error::{Error, Result};
use crate::geometry::{TriangleMesh, WallShape};
use crate::world::Wall;
use glam::{DQuat, DVec3};
use std::path::Path;
use std::sync::Arc;

/// The parts as walls, checked against the scene's other walls (`walls`, at rest).
pub(super) fn build(raw: &[RawWorkpiece], base_dir: &Path, margin: f64, walls: &[Wall], material_id: &dyn Fn(&str, &str) -> Result<u16>) -> Result<Vec<Wall>> {
    let mut parts: Vec<Wall> = Vec::new();
    for (k, w) in raw.iter().enumerate() {
        let key = |f: &str| format!("workpieces[{k}].{f}");
        let name_ok = !w.name.is_empty() && w.name.len() <= 64 && w.name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
        if !name_ok {
            return Err(Error::invalid(key("name"), format!("\"{}\"", w.name), "a part's name names its output files", "use 1 to 64 letters, digits, '_' or '-', e.g. \"ring\""));
        }
        if parts.iter().any(|p| p.name == w.name) || w.name.starts_with("wall_") {
            return Err(Error::invalid(key("name"), format!("\"{}\"", w.name), "another surface has this name (walls are wall_0, wall_1, ...)", "give each part its own name"));
        }
        if w.mode != "fixtured" {
            let why = if w.mode == "free" { "free (6-DOF) parts are not in this build yet" } else { "unknown mode" };
            return Err(Error::invalid(key("mode"), format!("\"{}\"", w.mode), why, "use mode = \"fixtured\" (the part is held by a fixture on the container)"));
        }
        let scale = positive(&key("scale"), w.scale.unwrap_or(1.0), "the file's length unit in m (0.001 for mm)")?;
        let position = vec3(&key("position"), w.position.unwrap_or([0.0; 3]))?;
        let [ax, ay, az] = vec3(&key("orientation_deg"), w.orientation_deg.unwrap_or([0.0; 3]))?.to_array().map(f64::to_radians);
        // x first, then y, then z, about the bowl frame's fixed axes
        let turn = DQuat::from_rotation_z(az) * DQuat::from_rotation_y(ay) * DQuat::from_rotation_x(ax);
        let path = base_dir.join(&w.file);
        let fix = "give the path (relative to the scene file) of a valid STL file without degenerate triangles";
        let read = TriangleMesh::from_stl(&path, scale, margin).map_err(|e| Error::invalid(key("file"), format!("\"{}\"", path.display()), e, fix))?;
        let vertices = read.vertices.iter().map(|v| turn * *v + position).collect();
        let mesh = TriangleMesh::new(vertices, read.triangles.clone(), margin).map_err(|e| Error::invalid(key("file"), format!("\"{}\"", path.display()), e.to_string(), fix))?;
        check_clear_of_walls(&mesh, walls).map_err(|wall| {
            Error::invalid(key("position"), format!("{position}"), format!("the part `{}` overlaps {wall}", w.name), "move or turn the part so that it lies wholly in the media's space")
        })?;
        for other in &parts {
            if let WallShape::Mesh(m) = &other.shape {
                if overlaps(&mesh, m) {
                    return Err(Error::invalid(key("position"), format!("{position}"), format!("the parts `{}` and `{}` overlap", w.name, other.name), "move one of them"));
                }
            }
        }
        let mut wall = Wall::new(WallShape::Mesh(Arc::new(mesh)), material_id(&key("material"), &w.material)?);
        wall.name = w.name.clone();
        wall.kind = "workpiece";
        parts.push(wall);
    }
    Ok(parts)
}

/// The first analytic wall some vertex of the mesh lies behind (in the wall's solid), named.
fn check_clear_of_walls(mesh: &TriangleMesh, walls: &[Wall]) -> std::result::Result<(), String> {
    for w in walls {
        let to_local = |x: DVec3| w.state.rotation.inverse() * (x - w.state.translation);
        let behind = |x: DVec3| match &w.shape {
            WallShape::Bowl(b) => b.signed_distance(to_local(x)).0 <= 0.0,
            WallShape::Plane(p) => (to_local(x) - p.point).dot(p.normal) <= 0.0,
            WallShape::Mesh(_) => false,
        };
        if mesh.vertices.iter().any(|&v| behind(v)) {
            return Err(format!("{} (a {} wall): a vertex lies outside the media's space", w.name, w.kind));
        }
    }
    Ok(())
}

/// Whether a vertex of either mesh lies inside the other (where that one is closed).
fn overlaps(a: &TriangleMesh, b: &TriangleMesh) -> bool {
    let inside = |m: &TriangleMesh, of: &TriangleMesh| m.open_edges() == 0 && of.vertices.iter().any(|&v| m.contains(v));
    inside(a, b) || inside(b, a)
}
