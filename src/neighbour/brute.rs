//! Brute-force pair search: the oracle the grid is tested against.

use glam::DVec3;

/// All pairs (i < j) with `|x_i - x_j| < r_i + r_j + skin`, sorted.
pub fn pairs_within(pos: &[DVec3], radius: &[f64], skin: f64) -> Vec<(u32, u32)> {
    let mut out = Vec::new();
    for i in 0..pos.len() {
        for j in i + 1..pos.len() {
            let cut = radius[i] + radius[j] + skin;
            if (pos[i] - pos[j]).length_squared() < cut * cut {
                out.push((i as u32, j as u32));
            }
        }
    }
    out
}
