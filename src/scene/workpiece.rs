//! Workpieces: parts in the media, read from STL and placed in the bowl frame; a fixtured part is a mesh
//! wall carried by the container (its reactions act on the container as the bowl's do), a free part a
//! rigid body of its own ([`crate::world::body`]: mass, centre and inertia from its closed mesh and its
//! material's density); either's surface is accounted triangle by triangle ([`crate::surface`]).
//!
//! Checks before anything runs: the name (it names the outputs), the mesh, and that the part lies in the
//! media's space: every vertex inside each analytic wall (the trough of a bowl, the front of a plane), and
//! no vertex of one part inside another closed part.

use super::raw::RawWorkpiece;
use super::{positive, vec3};
use crate::error::{Error, Result};
use crate::geometry::Wall;
use crate::geometry::{TriangleMesh, WallShape};
use crate::world::body::FreeBody;
use glam::{DQuat, DVec3};
use std::sync::Arc;

/// A part as its wall, and its rigid body when it is free.
pub(super) struct Part {
    pub wall: Wall,
    pub body: Option<FreeBody>,
}

/// The parts, checked against the scene's other walls (`walls`, at rest); `density` of each material.
pub(super) fn build(
    raw: &[RawWorkpiece],
    files: &super::walls::MeshFiles,
    margin: f64,
    walls: &[Wall],
    material_id: &dyn Fn(&str, &str) -> Result<u16>,
    density: &dyn Fn(u16) -> f64,
) -> Result<Vec<Part>> {
    let mut parts: Vec<Wall> = Vec::new();
    let mut out = Vec::new();
    for (k, w) in raw.iter().enumerate() {
        let key = |f: &str| format!("workpieces[{k}].{f}");
        let name_ok = !w.name.is_empty() && w.name.len() <= 64 && w.name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
        if !name_ok {
            return Err(Error::invalid(
                key("name"),
                format!("\"{}\"", w.name),
                "a part's name names its output files",
                "use 1 to 64 letters, digits, '_' or '-', e.g. \"ring\"",
            ));
        }
        if parts.iter().any(|p| p.name == w.name) || w.name.starts_with("wall_") {
            return Err(Error::invalid(
                key("name"),
                format!("\"{}\"", w.name),
                "another surface has this name (walls are wall_0, wall_1, ...)",
                "give each part its own name",
            ));
        }
        let free = match w.mode.as_str() {
            "fixtured" => false,
            "free" => true,
            other => {
                return Err(Error::invalid(
                    key("mode"),
                    format!("\"{other}\""),
                    "unknown mode",
                    "use mode = \"fixtured\" (held by a fixture on the container) or \"free\" (a rigid body in the media)",
                ));
            }
        };
        let after_settle = match w.placement.as_deref() {
            None | Some("before_fill") => false,
            Some("after_settle") if free => true,
            Some("after_settle") => {
                let fix = "use placement = \"before_fill\", or mode = \"free\" to drop the part in";
                return Err(Error::invalid(key("placement"), "\"after_settle\"", "a fixtured part is in its fixture from the start", fix));
            }
            Some(other) => {
                let fix = "use \"before_fill\" (the media are filled round the part) or \"after_settle\" (a free part dropped in at its pose after the settle)";
                return Err(Error::invalid(key("placement"), format!("\"{other}\""), "unknown placement", fix));
            }
        };
        if !free && w.corner_radius.is_some() {
            return Err(Error::invalid(
                key("corner_radius"),
                format!("{:?}", w.corner_radius),
                "only a free part touches the walls at its corners",
                "remove corner_radius, or set mode = \"free\"",
            ));
        }
        let scale = positive(&key("scale"), w.scale.unwrap_or(1.0), "the file's length unit in m (0.001 for mm)")?;
        let position = vec3(&key("position"), w.position.unwrap_or([0.0; 3]))?;
        let [ax, ay, az] = vec3(&key("orientation_deg"), w.orientation_deg.unwrap_or([0.0; 3]))?.to_array().map(f64::to_radians);
        // x first, then y, then z, about the bowl frame's fixed axes
        let turn = DQuat::from_rotation_z(az) * DQuat::from_rotation_y(ay) * DQuat::from_rotation_x(ax);
        let path = files.path(&w.file);
        let fix = "give the path (relative to the scene file) of a valid STL file without degenerate triangles";
        let read = files.read(&path, scale, margin).map_err(|e| Error::invalid(key("file"), format!("\"{}\"", path.display()), e.to_string(), fix))?;
        let vertices = read.vertices.iter().map(|v| turn.mul_vec3(*v) + position).collect();
        let mesh = TriangleMesh::new(vertices, read.triangles.clone(), margin)
            .map_err(|e| Error::invalid(key("file"), format!("\"{}\"", path.display()), e.to_string(), fix))?;
        if let Some(wall) = wall_behind(&mesh, walls) {
            return Err(Error::invalid(
                key("position"),
                format!("{position}"),
                format!("the part `{}` overlaps {} (a {} wall): a vertex lies outside the media's space", w.name, wall.name, wall.kind),
                "move or turn the part so that it lies wholly in the media's space",
            ));
        }
        let touching = parts.iter().find(|other| matches!(&other.shape, WallShape::Mesh(m) if overlaps(&mesh, m)));
        if let Some(other) = touching {
            return Err(Error::invalid(
                key("position"),
                format!("{position}"),
                format!("the parts `{}` and `{}` overlap", w.name, other.name),
                "move one of them",
            ));
        }
        let material = material_id(&key("material"), &w.material)?;
        let (surface, body) = if free { free_body(&mesh, &key, margin, material, density(material), w.corner_radius)? } else { (mesh.clone(), None) };
        let mut wall = Wall::new(WallShape::Mesh(Arc::new(surface)), material);
        wall.name = w.name.clone();
        wall.kind = "workpiece";
        let body = body.map(|b| FreeBody { parked: after_settle, ..b });
        if let Some(b) = &body {
            b.place(&mut wall);
        }
        let mut placed = wall.clone();
        placed.shape = WallShape::Mesh(Arc::new(mesh));
        placed.state = Wall::new(placed.shape.clone(), material).state;
        parts.push(placed);
        out.push(Part { wall, body });
    }
    Ok(out)
}

/// A free part's surface in its body frame (origin at the centre of mass) and its body at the placed pose
/// (`placed`: the mesh where the scene puts it, bowl frame). The mesh must be closed.
fn free_body(
    placed: &TriangleMesh,
    key: &dyn Fn(&str) -> String,
    margin: f64,
    material: u16,
    density: f64,
    corner_radius: Option<f64>,
) -> Result<(TriangleMesh, Option<FreeBody>)> {
    let open = placed.open_edges();
    if open > 0 {
        return Err(Error::invalid(
            key("file"),
            format!("{open} open edges"),
            "a free part's mesh must be closed (its mass and inertia come from the volume it bounds)",
            "close the surface (every edge shared by two triangles), or fixture the part",
        ));
    }
    let props =
        placed.mass_properties(density).ok_or_else(|| Error::invalid(key("file"), "(volume 0)", "the mesh encloses no volume", "give a closed solid part"))?;
    let corner_radius = positive(&key("corner_radius"), corner_radius.unwrap_or(5e-4), "the rounding of the part's corners in m, e.g. 5e-4")?;
    // body axes = the bowl's axes at placement; the inertia is taken about the centre there
    let vertices = placed.vertices.iter().map(|v| *v - props.centre).collect();
    let surface =
        TriangleMesh::new(vertices, placed.triangles.clone(), margin).map_err(|e| Error::invalid(key("file"), "(centred)", e.to_string(), "check the mesh"))?;
    let body = FreeBody {
        wall: 0,
        mass: props.mass,
        inertia: props.inertia,
        position: props.centre,
        rotation: DQuat::IDENTITY,
        velocity: DVec3::ZERO,
        angular_velocity: DVec3::ZERO,
        force: DVec3::ZERO,
        torque: DVec3::ZERO,
        wall_contact_force: DVec3::ZERO,
        corner_radius,
        material,
        parked: false,
    };
    Ok((surface, Some(body)))
}

/// The first analytic wall some vertex of the mesh lies behind (in the wall's solid).
fn wall_behind<'a>(mesh: &TriangleMesh, walls: &'a [Wall]) -> Option<&'a Wall> {
    for w in walls {
        let to_local = |x: DVec3| w.state.rotation.inverse() * (x - w.state.translation);
        let behind = |x: DVec3| match &w.shape {
            WallShape::Bowl(b) => b.signed_distance(to_local(x)).0 <= 0.0,
            WallShape::Plane(p) => (to_local(x) - p.point).dot(p.normal) <= 0.0,
            WallShape::Mesh(_) => false,
        };
        if mesh.vertices.iter().any(|&v| behind(v)) {
            return Some(w);
        }
    }
    None
}

/// Whether a vertex of either mesh lies inside the other (where that one is closed).
fn overlaps(a: &TriangleMesh, b: &TriangleMesh) -> bool {
    let inside = |m: &TriangleMesh, of: &TriangleMesh| m.open_edges() == 0 && of.vertices.iter().any(|&v| m.contains(v));
    inside(a, b) || inside(b, a)
}
