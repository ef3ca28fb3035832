//! Materials and the per-material-pair parameter table.
//!
//! Mixing rules (docs/physics.md; Chung & Ooi 2011, Granular Matter 13:643; LIGGGHTS `normal_model_hertz`):
//! `1/E* = (1-nu_i^2)/E_i + (1-nu_j^2)/E_j`, `1/G* = 2(2-nu_i)(1+nu_i)/E_i + 2(2-nu_j)(1+nu_j)/E_j`.
//! Damping from restitution `e`: `beta = ln e / sqrt(ln^2 e + pi^2)` (beta = -1 at e = 0, the limit).
//! R* and m* depend on the particles' radii and masses and are formed per contact (two divisions); all that
//! depends only on the materials is formed here once.

use serde::{Deserialize, Serialize};

/// An elastic-frictional material (SI units).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Material {
    pub name: String,
    /// Young's modulus E [Pa].
    pub young_modulus: f64,
    /// Poisson ratio nu [-], in (-1, 0.5).
    pub poisson_ratio: f64,
    /// Density [kg/m^3]; unused for walls.
    pub density: f64,
    /// Coefficient of restitution e in [0, 1].
    pub restitution: f64,
    /// Sliding (Coulomb) friction coefficient mu [-].
    pub friction: f64,
    /// Rolling friction coefficient mu_r [-] (torque = mu_r R* |F_n|).
    pub rolling_friction: f64,
    /// How a surface of this material wears, when given.
    pub wear: Option<crate::surface::WearModel>,
}

impl Material {
    /// Shear modulus G = E / (2 (1 + nu)) [Pa].
    pub fn shear_modulus(&self) -> f64 {
        self.young_modulus / (2.0 * (1.0 + self.poisson_ratio))
    }
}

/// Explicit values for one pair of materials; what is left out follows the mixing rule.
#[derive(Debug, Clone, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PairOverride {
    pub restitution: Option<f64>,
    pub friction: Option<f64>,
    pub rolling_friction: Option<f64>,
}

/// Everything a contact between two materials needs that does not depend on the particles' sizes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PairParams {
    /// Effective Young's modulus E* [Pa].
    pub e_star: f64,
    /// Effective shear modulus G* [Pa].
    pub g_star: f64,
    /// Restitution of the pair [-].
    pub restitution: f64,
    /// beta = ln e / sqrt(ln^2 e + pi^2), in [-1, 0].
    pub beta: f64,
    /// Sliding friction of the pair.
    pub friction: f64,
    /// Rolling friction of the pair.
    pub rolling_friction: f64,
    /// Mindlin's ratio of tangential to normal stiffness, S_t / S_n = 8 G* / (2 E*) = 4 G* / E*.
    pub kt_over_kn: f64,
    /// sqrt(kt_over_kn), so that the tangential damping needs no square root of its own.
    pub sqrt_kt_over_kn: f64,
}

/// beta from restitution; e = 0 is the critically damped limit beta = -1 (ln 0 would give NaN).
pub fn beta_from_restitution(e: f64) -> f64 {
    if e <= 0.0 {
        -1.0
    } else if e >= 1.0 {
        0.0
    } else {
        let le = e.ln();
        le / (le * le + std::f64::consts::PI.powi(2)).sqrt()
    }
}

impl PairParams {
    pub fn new(a: &Material, b: &Material, over: Option<&PairOverride>) -> Self {
        let inv_e = (1.0 - a.poisson_ratio.powi(2)) / a.young_modulus + (1.0 - b.poisson_ratio.powi(2)) / b.young_modulus;
        let inv_g = 2.0 * (2.0 - a.poisson_ratio) * (1.0 + a.poisson_ratio) / a.young_modulus
            + 2.0 * (2.0 - b.poisson_ratio) * (1.0 + b.poisson_ratio) / b.young_modulus;
        let e_star = 1.0 / inv_e;
        let g_star = 1.0 / inv_g;
        // Mixing rule where the preset gives no pair value: the arithmetic mean (identical materials give
        // their own value). A preset that knows better sets [[material_pairs]].
        let mean = |x: f64, y: f64| 0.5 * (x + y);
        let over = over.cloned().unwrap_or_default();
        let restitution = over.restitution.unwrap_or(mean(a.restitution, b.restitution));
        let friction = over.friction.unwrap_or(mean(a.friction, b.friction));
        let rolling_friction = over.rolling_friction.unwrap_or(mean(a.rolling_friction, b.rolling_friction));
        let kt_over_kn = 4.0 * g_star / e_star;
        PairParams {
            e_star,
            g_star,
            restitution,
            beta: beta_from_restitution(restitution),
            friction,
            rolling_friction,
            kt_over_kn,
            sqrt_kt_over_kn: kt_over_kn.sqrt(),
        }
    }
}

/// Pair parameters for every ordered pair of materials, indexed by material ids.
#[derive(Debug, Clone, Serialize)]
pub struct PairTable {
    count: usize,
    pairs: Vec<PairParams>,
}

impl PairTable {
    pub fn new(materials: &[Material], overrides: &[(usize, usize, PairOverride)]) -> Self {
        let n = materials.len();
        let mut pairs = Vec::with_capacity(n * n);
        for i in 0..n {
            for j in 0..n {
                let over = overrides.iter().find(|(a, b, _)| (*a == i && *b == j) || (*a == j && *b == i)).map(|(_, _, o)| o);
                pairs.push(PairParams::new(&materials[i], &materials[j], over));
            }
        }
        PairTable { count: n, pairs }
    }

    #[inline(always)]
    pub fn get(&self, a: u16, b: u16) -> &PairParams {
        &self.pairs[a as usize * self.count + b as usize]
    }

    pub fn material_count(&self) -> usize {
        self.count
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn glass() -> Material {
        Material {
            name: "glass".into(),
            young_modulus: 48e9,
            poisson_ratio: 0.2,
            density: 2800.0,
            restitution: 1.0,
            friction: 0.0,
            rolling_friction: 0.0,
            wear: None,
        }
    }

    #[test]
    fn effective_modulus_of_identical_spheres_is_half_plane_strain_modulus() {
        let g = glass();
        let p = PairParams::new(&g, &g, None);
        let expect = g.young_modulus / (2.0 * (1.0 - 0.04));
        assert!((p.e_star - expect).abs() / expect < 1e-14);
    }

    #[test]
    fn beta_limits() {
        assert_eq!(beta_from_restitution(0.0), -1.0);
        assert_eq!(beta_from_restitution(1.0), 0.0);
        assert!((beta_from_restitution(0.5) + 0.2155).abs() < 1e-4);
    }
}
