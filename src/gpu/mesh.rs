//! Mesh walls packed for the device (`shaders/dem_mesh.wgsl`): every mesh wall's header, vertices
//! (wall frame, as f32 bits), triangles with their edges, edges with their triangles and vertices, its
//! contact grid (each cell's start and the cells' triangle lists) and each vertex's lowest-index triangle
//! (where the surface accounts put a vertex contact), one after another in one buffer of
//! words, so that a scene's meshes take one binding.

use crate::geometry::{TriangleMesh, Wall, WallShape};

/// Words of a mesh's header (shaders/dem_mesh.wgsl).
const HEADER: usize = 11;

/// The words of every mesh wall and, per wall, where its header begins (0 for an analytic wall).
pub fn pack(walls: &[Wall]) -> (Vec<u32>, Vec<u32>) {
    // word 0 is never a header, so that an analytic wall's 0 names none
    let mut words = vec![0u32; 4];
    let mut headers = vec![0u32; walls.len()];
    for (w, wall) in walls.iter().enumerate() {
        if let WallShape::Mesh(m) = &wall.shape {
            headers[w] = words.len() as u32;
            push_mesh(&mut words, m);
        }
    }
    (words, headers)
}

/// Words `pack` would write: checked against the device's binding limit before anything is built.
pub fn packed_words(walls: &[Wall]) -> usize {
    4 + walls
        .iter()
        .map(|w| match &w.shape {
            WallShape::Mesh(m) => {
                let a = m.arrays();
                HEADER + 3 * m.vertices.len() + 6 * m.triangles.len() + 4 * a.edge_tris.len() + a.cell_start.len() + a.cell_tris.len() + a.vertex_tri.len()
            }
            _ => 0,
        })
        .sum::<usize>()
}

fn push_mesh(words: &mut Vec<u32>, m: &TriangleMesh) {
    let a = m.arrays();
    let h = words.len();
    let [nx, ny, nz] = a.grid_dims;
    words.extend([nx as u32, ny as u32, nz as u32, m.triangles.len() as u32, a.edge_tris.len() as u32, 0, 0, 0, 0, 0, 0]);
    words[h + 5] = words.len() as u32;
    words.extend(m.vertices.iter().flat_map(|v| [v.x as f32, v.y as f32, v.z as f32]).map(f32::to_bits));
    words[h + 6] = words.len() as u32;
    for (t, e) in m.triangles.iter().zip(a.tri_edges) {
        words.extend(t.iter().chain(e));
    }
    words[h + 7] = words.len() as u32;
    for (t, v) in a.edge_tris.iter().zip(a.edge_verts) {
        words.extend(t.iter().chain(v));
    }
    words[h + 8] = words.len() as u32;
    words.extend_from_slice(a.cell_start);
    words[h + 9] = words.len() as u32;
    words.extend_from_slice(a.cell_tris);
    words[h + 10] = words.len() as u32;
    words.extend_from_slice(a.vertex_tri);
}
