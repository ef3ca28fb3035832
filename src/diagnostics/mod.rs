//! Time-step estimates, blow-up guards and run statistics.
//!
//! Rayleigh time (Li et al. 2005; as in LIGGGHTS `check/timestep/gran`):
//! `t_R = pi R sqrt(rho / G) / (0.1631 nu + 0.8766)`.
//! Hertz contact duration at impact speed v (Johnson 1985, eq. 11.24; DESIGN.md):
//! `t_c = 2.87 (m*^2 / (R* E*^2 v))^(1/5)`. A linear spring of stiffness k: `t_c = pi sqrt(m*/k)`.

use std::f64::consts::PI;

/// Rayleigh wave time of a sphere [s].
pub fn rayleigh_time(radius: f64, density: f64, shear_modulus: f64, poisson_ratio: f64) -> f64 {
    PI * radius * (density / shear_modulus).sqrt() / (0.1631 * poisson_ratio + 0.8766)
}

/// Hertz contact duration [s] at relative normal impact speed `v`.
pub fn hertz_contact_time(m_eff: f64, r_eff: f64, e_star: f64, v: f64) -> f64 {
    2.87 * (m_eff * m_eff / (r_eff * e_star * e_star * v)).powf(0.2)
}

/// Hertz peak overlap at impact speed `v` [m]: `(15 m* v^2 / (16 E* sqrt(R*)))^(2/5)`.
pub fn hertz_max_overlap(m_eff: f64, r_eff: f64, e_star: f64, v: f64) -> f64 {
    (15.0 * m_eff * v * v / (16.0 * e_star * r_eff.sqrt())).powf(0.4)
}

/// Hertz peak force [N] at impact speed `v`.
pub fn hertz_max_force(m_eff: f64, r_eff: f64, e_star: f64, v: f64) -> f64 {
    4.0 / 3.0 * e_star * r_eff.sqrt() * hertz_max_overlap(m_eff, r_eff, e_star, v).powf(1.5)
}

/// Undamped linear-spring contact duration [s].
pub fn linear_contact_time(m_eff: f64, stiffness: f64) -> f64 {
    PI * (m_eff / stiffness).sqrt()
}

/// Statistics of one step that the guards and outputs read.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct StepStats {
    /// Particle-particle contacts (overlap > 0).
    pub contacts: usize,
    /// Particle-wall contacts.
    pub wall_contacts: usize,
    /// Largest overlap / smaller radius over all contacts.
    pub max_overlap_ratio: f64,
    /// Wall contacts that did not fit the per-wall slots (should stay 0).
    pub dropped_wall_contacts: usize,
}
