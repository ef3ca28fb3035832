//! Time-step estimates, blow-up guards and run statistics.
//!
//! Rayleigh time (Li et al. 2005; as in LIGGGHTS `check/timestep/gran`):
//! `t_R = pi R sqrt(rho / G) / (0.1631 nu + 0.8766)`.
//! Hertz contact duration at impact speed v (Johnson 1985, eq. 11.24; docs/physics.md):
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
#[derive(Debug, Clone, Copy, Default, serde::Serialize, serde::Deserialize)]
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

/// Histograms of media-wall impacts: normal impact speed at the onset of each contact, and the normal
/// force of every wall contact at every step (a time-weighted distribution). Log bins, 10 a decade.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImpactHistogram {
    pub speed_bins: [u32; SPEED_BINS],
    pub speed_count: u64,
    pub speed_sum: f64,
    pub force_bins: [u32; FORCE_BINS],
    pub force_count: u64,
    pub force_sum: f64,
}

pub const SPEED_BINS: usize = 70;
pub const FORCE_BINS: usize = 90;
/// Lowest bin edges: 1e-6 m/s and 1e-5 N.
const SPEED_LO: f64 = -6.0;
const FORCE_LO: f64 = -5.0;

impl Default for ImpactHistogram {
    fn default() -> Self {
        ImpactHistogram { speed_bins: [0; SPEED_BINS], speed_count: 0, speed_sum: 0.0, force_bins: [0; FORCE_BINS], force_count: 0, force_sum: 0.0 }
    }
}

fn bin(x: f64, lo: f64, n: usize) -> usize {
    (((x.max(1e-300).log10() - lo) * 10.0).floor().max(0.0) as usize).min(n - 1)
}

impl ImpactHistogram {
    /// As plain vectors and sums, for a checkpoint (serde has no impls for arrays this long).
    pub fn to_parts(&self) -> (Vec<u32>, u64, f64, Vec<u32>, u64, f64) {
        (self.speed_bins.to_vec(), self.speed_count, self.speed_sum, self.force_bins.to_vec(), self.force_count, self.force_sum)
    }

    pub fn from_parts(p: &(Vec<u32>, u64, f64, Vec<u32>, u64, f64)) -> Option<Self> {
        Some(ImpactHistogram {
            speed_bins: p.0.clone().try_into().ok()?,
            speed_count: p.1,
            speed_sum: p.2,
            force_bins: p.3.clone().try_into().ok()?,
            force_count: p.4,
            force_sum: p.5,
        })
    }

    #[inline]
    pub fn add_impact(&mut self, speed: f64) {
        self.speed_bins[bin(speed, SPEED_LO, SPEED_BINS)] += 1;
        self.speed_count += 1;
        self.speed_sum += speed;
    }
    #[inline]
    pub fn add_force(&mut self, force: f64) {
        self.force_bins[bin(force, FORCE_LO, FORCE_BINS)] += 1;
        self.force_count += 1;
        self.force_sum += force;
    }
    pub fn merge(&mut self, o: &ImpactHistogram) {
        for (a, b) in self.speed_bins.iter_mut().zip(&o.speed_bins) {
            *a += b;
        }
        for (a, b) in self.force_bins.iter_mut().zip(&o.force_bins) {
            *a += b;
        }
        self.speed_count += o.speed_count;
        self.speed_sum += o.speed_sum;
        self.force_count += o.force_count;
        self.force_sum += o.force_sum;
    }

    /// Percentile from the histogram, at the geometric centre of its bin.
    fn percentile(bins: &[u32], count: u64, lo: f64, q: f64) -> f64 {
        if count == 0 {
            return 0.0;
        }
        let target = (q * count as f64).ceil().max(1.0) as u64;
        let mut acc = 0u64;
        for (k, &b) in bins.iter().enumerate() {
            acc += b as u64;
            if acc >= target {
                return 10f64.powf(lo + (k as f64 + 0.5) / 10.0);
            }
        }
        10f64.powf(lo + bins.len() as f64 / 10.0)
    }

    pub fn summary(&self) -> ImpactSummary {
        let sp = |q| Self::percentile(&self.speed_bins, self.speed_count, SPEED_LO, q);
        let fp = |q| Self::percentile(&self.force_bins, self.force_count, FORCE_LO, q);
        ImpactSummary {
            impacts: self.speed_count,
            impact_speed_mean: if self.speed_count > 0 { self.speed_sum / self.speed_count as f64 } else { 0.0 },
            impact_speed_p50: sp(0.5),
            impact_speed_p90: sp(0.9),
            impact_speed_p99: sp(0.99),
            contact_samples: self.force_count,
            normal_force_mean: if self.force_count > 0 { self.force_sum / self.force_count as f64 } else { 0.0 },
            normal_force_p50: fp(0.5),
            normal_force_p90: fp(0.9),
            normal_force_p99: fp(0.99),
            spectra: ImpactSpectra {
                bins_per_decade: 10,
                impact_speed_lowest_edge_m_s: 10f64.powf(SPEED_LO),
                impact_speed_counts: self.speed_bins.to_vec(),
                normal_force_lowest_edge_n: 10f64.powf(FORCE_LO),
                normal_force_counts: self.force_bins.to_vec(),
            },
        }
    }
}

/// Wall-impact statistics for a report (speeds in m/s, forces in N; percentiles to a tenth of a decade).
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct ImpactSummary {
    pub impacts: u64,
    pub impact_speed_mean: f64,
    pub impact_speed_p50: f64,
    pub impact_speed_p90: f64,
    pub impact_speed_p99: f64,
    pub contact_samples: u64,
    pub normal_force_mean: f64,
    pub normal_force_p50: f64,
    pub normal_force_p90: f64,
    pub normal_force_p99: f64,
    /// The histograms themselves (the spectra a report plots).
    pub spectra: ImpactSpectra,
}

/// [`ImpactHistogram`]'s bins as written to `summary.json`: bin k of a quantity spans
/// `lowest_edge * 10^(k / bins_per_decade)` to the next edge; the first bin also holds everything below,
/// the last everything above. Force counts are wall-contact steps (a time-weighted distribution).
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct ImpactSpectra {
    pub bins_per_decade: u32,
    pub impact_speed_lowest_edge_m_s: f64,
    pub impact_speed_counts: Vec<u32>,
    pub normal_force_lowest_edge_n: f64,
    pub normal_force_counts: Vec<u32>,
}

/// Bulk flow of the media in the bowl, measured in the bowl's frame (velocities relative to the wall):
/// `circulation` is the mean azimuthal velocity about the bowl axis [m/s] (positive counter-clockwise
/// seen from above, the shaft's sense); `rollover` is the mean velocity round the bed's centroid in the
/// trough cross-section (r, z) [m/s], positive when the media rise at the outer wall and sink at the
/// column.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct BowlFlow {
    pub circulation: f64,
    pub rollover: f64,
}

pub fn bowl_flow(p: &crate::world::Particles, wall: &crate::geometry::Wall) -> BowlFlow {
    let n = p.len();
    if n == 0 {
        return BowlFlow::default();
    }
    let inv = wall.state.rotation.inverse();
    let mut cyl = Vec::with_capacity(n);
    let (mut rc, mut zc) = (0.0, 0.0);
    let mut circ = 0.0;
    for k in 0..n {
        let x = inv * (p.pos[k] - wall.state.translation);
        let v = inv * (p.vel[k] - wall.velocity_at(p.pos[k]));
        let r = (x.x * x.x + x.y * x.y).sqrt().max(1e-12);
        let (er, et) = (glam::DVec3::new(x.x / r, x.y / r, 0.0), glam::DVec3::new(-x.y / r, x.x / r, 0.0));
        circ += v.dot(et);
        rc += r;
        zc += x.z;
        cyl.push((r, x.z, v.dot(er), v.z));
    }
    rc /= n as f64;
    zc /= n as f64;
    let mut roll = 0.0;
    for (r, z, vr, vz) in cyl {
        let (dr, dz) = (r - rc, z - zc);
        let d = (dr * dr + dz * dz).sqrt();
        if d > 0.0 {
            // (d x v) . e_theta with d = (dr, dz): counter-clockwise in the (r, z) plane
            roll += (dr * vz - dz * vr) / d;
        }
    }
    BowlFlow { circulation: circ / n as f64, rollover: roll / n as f64 }
}
