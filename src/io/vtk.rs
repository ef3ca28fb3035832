//! ParaView output: one VTK XML PolyData file (`.vtp`, ASCII) per frame for the particles (points with
//! radius, velocity, angular velocity, force, material and id) and one for the walls in their pose
//! (triangles: meshes as they are, the analytic bowl tessellated, planes as a square patch), and a `.pvd`
//! collection of each with the simulated times, rewritten after every frame so it is always complete.

use crate::error::{Error, Result};
use crate::geometry::WallShape;
use crate::world::World;
use glam::DVec3;
use std::fmt::Write as _;
use std::path::Path;

fn write_atomic(path: &Path, text: &str) -> Result<()> {
    super::write_atomic(path, text.as_bytes())
}

fn data_array(out: &mut String, name: &str, kind: &str, comps: usize, values: impl Iterator<Item = String>) {
    let _ = writeln!(out, "<DataArray type=\"{kind}\" Name=\"{name}\" NumberOfComponents=\"{comps}\" format=\"ascii\">");
    for v in values {
        out.push_str(&v);
        out.push('\n');
    }
    out.push_str("</DataArray>\n");
}

fn v3(v: DVec3) -> String {
    format!("{:e} {:e} {:e}", v.x, v.y, v.z)
}

/// The particles as points (with a vertex cell each, so they show without a glyph filter).
pub fn particles_vtp(world: &World) -> String {
    let p = &world.particles;
    let mut order = Vec::new();
    p.by_id(&mut order);
    let n = p.len();
    let mut s = String::with_capacity(n * 200);
    s.push_str("<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"0.1\" byte_order=\"LittleEndian\">\n<PolyData>\n");
    let _ = writeln!(s, "<Piece NumberOfPoints=\"{n}\" NumberOfVerts=\"{n}\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">");
    s.push_str("<Points>\n");
    data_array(&mut s, "Points", "Float64", 3, order.iter().map(|&k| v3(p.pos[k as usize])));
    s.push_str("</Points>\n<PointData Scalars=\"radius\" Vectors=\"velocity\">\n");
    data_array(&mut s, "radius", "Float64", 1, order.iter().map(|&k| format!("{:e}", p.radius[k as usize])));
    data_array(&mut s, "velocity", "Float64", 3, order.iter().map(|&k| v3(p.vel[k as usize])));
    data_array(&mut s, "angular_velocity", "Float64", 3, order.iter().map(|&k| v3(p.omega[k as usize])));
    data_array(&mut s, "force", "Float64", 3, order.iter().map(|&k| v3(p.force[k as usize])));
    data_array(&mut s, "material", "Int32", 1, order.iter().map(|&k| p.material[k as usize].to_string()));
    data_array(&mut s, "id", "Int32", 1, order.iter().map(|&k| p.id[k as usize].to_string()));
    s.push_str("</PointData>\n<Verts>\n");
    data_array(&mut s, "connectivity", "Int32", 1, (0..n).map(|k| k.to_string()));
    data_array(&mut s, "offsets", "Int32", 1, (1..=n).map(|k| k.to_string()));
    s.push_str("</Verts>\n</Piece>\n</PolyData>\n</VTKFile>\n");
    s
}

/// Triangles of every wall in the world frame (each shape's display mesh; a bowl drawn up to one trough
/// width above its bend).
pub fn wall_triangles(world: &World) -> (Vec<DVec3>, Vec<[usize; 3]>) {
    let mut pts = Vec::new();
    let mut tris = Vec::new();
    for w in &world.walls {
        let to_world = |x: [f32; 3]| w.state.translation + w.state.rotation * glam::Vec3::from_array(x).as_dvec3();
        let base = pts.len();
        let (verts, faces) = match &w.shape {
            // a mesh's own vertices, in double precision
            WallShape::Mesh(m) => (m.vertices.iter().map(|v| w.state.translation + w.state.rotation * *v).collect(), m.triangles.clone()),
            shape => {
                let (v, f) = shape.display_mesh(shape.default_top());
                (v.into_iter().map(to_world).collect::<Vec<_>>(), f)
            }
        };
        pts.extend(verts);
        tris.extend(faces.iter().map(|t| t.map(|k| base + k as usize)));
    }
    (pts, tris)
}

pub fn walls_vtp(world: &World) -> String {
    let (pts, tris) = wall_triangles(world);
    let mut s = String::new();
    s.push_str("<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"0.1\" byte_order=\"LittleEndian\">\n<PolyData>\n");
    let _ =
        writeln!(s, "<Piece NumberOfPoints=\"{}\" NumberOfVerts=\"0\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"{}\">", pts.len(), tris.len());
    s.push_str("<Points>\n");
    data_array(&mut s, "Points", "Float64", 3, pts.iter().map(|p| v3(*p)));
    s.push_str("</Points>\n<Polys>\n");
    data_array(&mut s, "connectivity", "Int32", 1, tris.iter().map(|t| format!("{} {} {}", t[0], t[1], t[2])));
    data_array(&mut s, "offsets", "Int32", 1, (1..=tris.len()).map(|k| (3 * k).to_string()));
    s.push_str("</Polys>\n</Piece>\n</PolyData>\n</VTKFile>\n");
    s
}

fn pvd(frames: &[(f64, String)]) -> String {
    let mut s = String::from("<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n<Collection>\n");
    for (t, file) in frames {
        let _ = writeln!(s, "<DataSet timestep=\"{t:e}\" part=\"0\" file=\"{file}\"/>");
    }
    s.push_str("</Collection>\n</VTKFile>\n");
    s
}

/// Writes frame `index` into `dir/vtk/` and rewrites `dir/particles.pvd` and `dir/walls.pvd`; `frames`
/// collects (time, frame name) pairs.
pub fn write_frame(dir: &Path, world: &World, frames: &mut Vec<(f64, String)>) -> Result<()> {
    let vtk = dir.join("vtk");
    std::fs::create_dir_all(&vtk).map_err(|source| Error::Output { path: vtk.clone(), source })?;
    let name = format!("{:06}", frames.len());
    write_atomic(&vtk.join(format!("particles_{name}.vtp")), &particles_vtp(world))?;
    write_atomic(&vtk.join(format!("walls_{name}.vtp")), &walls_vtp(world))?;
    frames.push((world.time, name));
    let list = |kind: &str| -> Vec<(f64, String)> { frames.iter().map(|(t, n)| (*t, format!("vtk/{kind}_{n}.vtp"))).collect() };
    write_atomic(&dir.join("particles.pvd"), &pvd(&list("particles")))?;
    write_atomic(&dir.join("walls.pvd"), &pvd(&list("walls")))
}

/// One accounted mesh surface as triangles with its per-triangle totals as cell data (the names of
/// [`crate::surface`]: impacts, normal_impulse [N s], impact_energy, dissipated_normal_work, sliding_work
/// [J], max_normal_force [N], mean_pressure [Pa], wear_volume [m^3] where the material has wear constants,
/// and impact energy and sliding work per area [J/m^2]). `to_world` places the mesh's vertices.
pub fn surface_vtp(
    mesh: &crate::geometry::TriangleMesh,
    to_world: impl Fn(DVec3) -> DVec3,
    cells: &[crate::surface::CellTotals],
    seconds: f64,
    wear: Option<crate::surface::WearModel>,
) -> String {
    let areas: Vec<f64> = (0..mesh.triangles.len()).map(|t| mesh.triangle_area(t)).collect();
    let mut s = String::new();
    s.push_str("<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"0.1\" byte_order=\"LittleEndian\">\n<PolyData>\n");
    let _ = writeln!(
        s,
        "<Piece NumberOfPoints=\"{}\" NumberOfVerts=\"0\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"{}\">",
        mesh.vertices.len(),
        cells.len()
    );
    s.push_str("<Points>\n");
    data_array(&mut s, "Points", "Float64", 3, mesh.vertices.iter().map(|p| v3(to_world(*p))));
    s.push_str("</Points>\n<CellData Scalars=\"impact_energy\">\n");
    let field = |s: &mut String, name: &str, f: &dyn Fn(usize) -> f64| data_array(s, name, "Float64", 1, (0..cells.len()).map(|k| format!("{:e}", f(k))));
    data_array(&mut s, "impacts", "Int64", 1, cells.iter().map(|c| c.impacts.to_string()));
    field(&mut s, "normal_impulse", &|k| cells[k].normal_impulse);
    field(&mut s, "impact_energy", &|k| cells[k].impact_energy);
    field(&mut s, "dissipated_normal_work", &|k| cells[k].dissipated_normal_work);
    field(&mut s, "sliding_work", &|k| cells[k].sliding_work);
    field(&mut s, "max_normal_force", &|k| cells[k].max_normal_force);
    field(&mut s, "mean_pressure", &|k| if seconds > 0.0 { cells[k].normal_impulse / areas[k] / seconds } else { 0.0 });
    if let Some(w) = wear {
        field(&mut s, "wear_volume", &|k| w.volume(&cells[k]));
    }
    field(&mut s, "impact_energy_per_area", &|k| cells[k].impact_energy / areas[k]);
    field(&mut s, "sliding_work_per_area", &|k| cells[k].sliding_work / areas[k]);
    s.push_str("</CellData>\n<Polys>\n");
    data_array(&mut s, "connectivity", "Int32", 1, mesh.triangles.iter().map(|t| format!("{} {} {}", t[0], t[1], t[2])));
    data_array(&mut s, "offsets", "Int32", 1, (1..=cells.len()).map(|k| (3 * k).to_string()));
    s.push_str("</Polys>\n</Piece>\n</PolyData>\n</VTKFile>\n");
    s
}

/// Writes every accounted mesh surface of `world`: `dir/surfaces/NAME.vtp` in the bowl frame (the wall's
/// own), or with `frame = Some(index)` the frame's `dir/vtk/NAME_NNNNNN.vtp` in the world pose.
pub fn write_surfaces(
    dir: &Path,
    world: &World,
    accounts: &crate::surface::SurfaceAccounts,
    wear: &[Option<crate::surface::WearModel>],
    frame: Option<usize>,
) -> Result<()> {
    let sub = dir.join(if frame.is_some() { "vtk" } else { "surfaces" });
    std::fs::create_dir_all(&sub).map_err(|source| Error::Output { path: sub.clone(), source })?;
    for (k, w) in world.walls.iter().enumerate() {
        let WallShape::Mesh(m) = &w.shape else { continue };
        let text = match frame {
            Some(_) => surface_vtp(m, |x| w.state.translation + w.state.rotation * x, &accounts.walls[k], accounts.seconds, wear[k]),
            None => surface_vtp(m, |x| x, &accounts.walls[k], accounts.seconds, wear[k]),
        };
        let file = match frame {
            Some(i) => format!("{}_{i:06}.vtp", w.name),
            None => format!("{}.vtp", w.name),
        };
        write_atomic(&sub.join(file), &text)?;
    }
    Ok(())
}
