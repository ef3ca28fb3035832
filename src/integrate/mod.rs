//! Time integration of the spheres.
//!
//! Velocity Verlet (Swope et al. 1982; LIGGGHTS `fix nve/sphere`): half kick, drift, forces, half kick.
//! Velocity-dependent forces (damping, friction) are evaluated with the half-step velocity, as LIGGGHTS
//! does. Symplectic Euler: forces at (x_n, v_n), full kick, then drift with the new velocity. Both take one
//! force evaluation per step, so their costs compare one to one.
//!
//! Gravity is applied here as an acceleration; the force arrays hold contact forces only.

use glam::DVec3;
use rayon::prelude::*;

/// Particles per parallel task: large enough that scheduling is negligible, and fixed so that results do not
/// depend on the thread count.
pub const CHUNK: usize = 1024;

/// `v += h (F/m + g)`, `w += h T/I`.
#[allow(clippy::too_many_arguments)]
pub fn kick(
    vel: &mut [DVec3],
    omega: &mut [DVec3],
    force: &[DVec3],
    torque: &[DVec3],
    inv_mass: &[f64],
    inv_inertia: &[f64],
    gravity: DVec3,
    h: f64,
    parallel: bool,
) {
    let body = |(k0, (v, w)): (usize, (&mut [DVec3], &mut [DVec3]))| {
        for k in 0..v.len() {
            let g = k0 * CHUNK + k;
            v[k] += (force[g] * inv_mass[g] + gravity) * h;
            w[k] += torque[g] * (inv_inertia[g] * h);
        }
    };
    if parallel {
        vel.par_chunks_mut(CHUNK)
            .zip(omega.par_chunks_mut(CHUNK))
            .enumerate()
            .for_each(body);
    } else {
        vel.chunks_mut(CHUNK)
            .zip(omega.chunks_mut(CHUNK))
            .enumerate()
            .for_each(body);
    }
}

/// `x += dt v`.
pub fn drift(pos: &mut [DVec3], vel: &[DVec3], dt: f64, parallel: bool) {
    if parallel {
        pos.par_iter_mut()
            .zip(vel.par_iter())
            .for_each(|(x, v)| *x += *v * dt);
    } else {
        for (x, v) in pos.iter_mut().zip(vel) {
            *x += *v * dt;
        }
    }
}
