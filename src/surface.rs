//! Surface accounting: what the media do to every wall and workpiece, per triangle of a mesh and per
//! analytic wall as a whole (the finishing intensity a finishing engineer reads off a part).
//!
//! Per contact step the wall pass makes one [`SurfaceEvent`] (the triangle whose face, edge or vertex holds
//! the contact; an edge or vertex shared by several triangles goes to the lowest-index one,
//! [`crate::geometry::TriangleMesh::triangle_of_key`]); the events of each particle chunk are added to the
//! totals chunk after chunk in order, so the sums are the same for any thread count. Definitions (docs/physics.md,
//! "Surface intensity"):
//! - impact: a contact of a sphere with a wall that begins this step (the sphere touched no feature of
//!   that wall the step before); impact energy `1/2 m* v_n^2` at that step (m* = the sphere's mass on a
//!   wall), v_n the normal approach speed.
//! - normal impulse `sum F_n dt`; dissipated normal work `sum -(F_n - F_elastic) v_n dt`, the damping's
//!   power against the normal velocity (for the restitution-damped law one impact dissipates
//!   `1/2 m* v_n^2 (1 - e^2)`).
//! - sliding work `sum |F_t . v_slip| dt` over the steps where the Coulomb cap holds (the tangential
//!   spring's work while sticking is stored and given back, not dissipated).
//! - wear volume by the surface material's [`WearModel`]: Archard's sliding wear from the load times the
//!   sliding distance, or Bitter's deformation wear from the impacts' normal energy.
//! - mean pressure: the normal impulse over the area and the accounted time.

use serde::{Deserialize, Serialize};

/// What one triangle (or analytic wall) has received so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct CellTotals {
    /// Contacts that began.
    pub impacts: u64,
    /// [N s]
    pub normal_impulse: f64,
    /// [J]
    pub impact_energy: f64,
    /// [J]
    pub dissipated_normal_work: f64,
    /// [J]
    pub sliding_work: f64,
    /// The tangential force's whole work against the slip, sticking or sliding, `sum -F_t . v_slip dt` [J]
    /// (while sticking it is mostly the tangential spring's stored energy, given back later).
    #[serde(default)]
    pub tangential_work: f64,
    /// [N]
    pub max_normal_force: f64,
    /// Archard's load times sliding distance, `sum F_n |v_slip| dt` [N m].
    pub load_sliding_distance: f64,
}

/// How a surface loses material under the media, from its accounts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case")]
pub enum WearModel {
    /// Sliding wear, Archard (J. Appl. Phys. 24 (1953) 981): `V = k / H sum F_n |v_slip| dt`, k the
    /// dimensionless wear coefficient and H the hardness [Pa]. Stock removal by sliding media (the
    /// Preston integral of finishing).
    Archard { coefficient: f64, hardness_pa: f64 },
    /// Impact wear: the deformation wear of Bitter (Wear 6 (1963) 5-21, 169-190; after Finnie, Wear 3
    /// (1960) 87), `V = sum 1/2 m (v_n - K)^2 / eps`, with the elastic-limit speed K taken as 0: the
    /// impacts' normal energy over the deformation wear factor eps [J/m^3], the energy that removes a unit
    /// volume. Finnie's cutting term needs each impact's angle, which the accounts do not keep.
    ImpactDeformation { energy_per_volume_j_m3: f64 },
}

impl WearModel {
    /// The volume worn off a cell with these totals [m^3].
    pub fn volume(&self, c: &CellTotals) -> f64 {
        match *self {
            WearModel::Archard { coefficient, hardness_pa } => coefficient / hardness_pa * c.load_sliding_distance,
            WearModel::ImpactDeformation { energy_per_volume_j_m3 } => c.impact_energy / energy_per_volume_j_m3,
        }
    }
}

/// One contact step on one triangle (or analytic wall).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SurfaceEvent {
    pub wall: u32,
    pub cell: u32,
    /// The contact began this step; `impact_energy` is then its `1/2 m* v_n^2` [J].
    pub onset: bool,
    pub impact_energy: f64,
    /// Signed normal force [N] (> 0 repulsive).
    pub normal_force: f64,
    /// This step's dissipated normal work [J].
    pub dissipated: f64,
    /// This step's sliding work [J] (0 while sticking).
    pub sliding: f64,
    /// This step's tangential work, sticking or sliding [J].
    pub tangential: f64,
    /// This step's `F_n |v_slip| dt` [N m].
    pub load_slide: f64,
}

impl CellTotals {
    #[inline]
    pub fn add(&mut self, e: &SurfaceEvent, dt: f64) {
        if e.onset {
            self.impacts += 1;
            self.impact_energy += e.impact_energy;
        }
        self.normal_impulse += e.normal_force * dt;
        self.dissipated_normal_work += e.dissipated;
        self.sliding_work += e.sliding;
        self.tangential_work += e.tangential;
        self.max_normal_force = self.max_normal_force.max(e.normal_force);
        self.load_sliding_distance += e.load_slide;
    }

    /// Adds another cell's totals (the largest force is the larger).
    pub fn merge(&mut self, o: &CellTotals) {
        self.impacts += o.impacts;
        self.normal_impulse += o.normal_impulse;
        self.impact_energy += o.impact_energy;
        self.dissipated_normal_work += o.dissipated_normal_work;
        self.sliding_work += o.sliding_work;
        self.tangential_work += o.tangential_work;
        self.max_normal_force = self.max_normal_force.max(o.max_normal_force);
        self.load_sliding_distance += o.load_sliding_distance;
    }
}

/// Every wall's totals (one cell per triangle of a mesh, one for an analytic wall) and the time they
/// cover.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SurfaceAccounts {
    pub walls: Vec<Vec<CellTotals>>,
    /// Simulated time accounted [s].
    pub seconds: f64,
    /// The media-media contacts' damping and tangential work against their relative motion over that time
    /// [J]: with the walls' dissipated and tangential work, every contact's share of an energy balance.
    #[serde(default)]
    pub media_contact_work: f64,
}

impl SurfaceAccounts {
    /// Zeroed totals, `cells[w]` cells for wall w.
    pub fn new(cells: impl IntoIterator<Item = usize>) -> Self {
        SurfaceAccounts { walls: cells.into_iter().map(|c| vec![CellTotals::default(); c]).collect(), seconds: 0.0, media_contact_work: 0.0 }
    }

    /// Adds events (in the order given) of a step of `dt`.
    pub fn add_events(&mut self, events: &[SurfaceEvent], dt: f64) {
        for e in events {
            self.walls[e.wall as usize][e.cell as usize].add(e, dt);
        }
    }

    /// Back to zero (the app's "reset accumulators").
    pub fn reset(&mut self) {
        for w in &mut self.walls {
            w.fill(CellTotals::default());
        }
        self.seconds = 0.0;
        self.media_contact_work = 0.0;
    }

    /// Wall w's totals over all its cells.
    pub fn wall_total(&self, w: usize) -> CellTotals {
        self.walls[w].iter().fold(CellTotals::default(), |mut a, c| {
            a.merge(c);
            a
        })
    }
}

/// What a surface is, for its summary: name, kind, the area of each cell (`None` for an unbounded
/// analytic wall) and the wear constants of its material.
#[derive(Debug, Clone)]
pub struct SurfaceInfo {
    pub name: String,
    /// `mesh`, `box_mesh`, `workpiece`, `plane` or `bowl`.
    pub kind: String,
    pub cell_areas: Option<Vec<f64>>,
    /// Archard wear coefficient k (dimensionless) and hardness H [Pa] of the surface's material.
    pub wear: Option<WearModel>,
}

/// One surface in `summary.json` (totals, per unit area, uniformity).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct SurfaceSummary {
    pub name: String,
    pub kind: String,
    /// Triangles (1 for an analytic wall).
    pub triangles: usize,
    pub area_m2: Option<f64>,
    pub seconds: f64,
    pub impacts: u64,
    pub normal_impulse_n_s: f64,
    pub impact_energy_j: f64,
    pub sliding_work_j: f64,
    /// The normal damping's work (the tangential part is `sliding_work_j`).
    pub dissipated_work_j: f64,
    /// The tangential force's whole work against the slip, sticking or sliding.
    pub tangential_work_j: f64,
    pub max_normal_force_n: f64,
    /// Archard wear; null without the material's `wear_coefficient` and `hardness`.
    pub wear_volume_m3: Option<f64>,
    pub mean_pressure_pa: Option<f64>,
    pub impact_energy_per_area_j_m2: Option<f64>,
    pub sliding_work_per_area_j_m2: Option<f64>,
    /// Impact energy and sliding work per second of accounted time [W].
    pub impact_power_w: f64,
    pub sliding_power_w: f64,
    /// Coefficient of variation of impact energy per area over the triangles, area-weighted (so that
    /// splitting a triangle in two does not change it); null for an analytic wall or no impacts.
    pub energy_per_area_cov: Option<f64>,
    /// Fraction of the area whose impact energy per area is under 10 % of the mean.
    pub low_intensity_area_fraction: Option<f64>,
}

impl SurfaceSummary {
    pub fn of(info: &SurfaceInfo, cells: &[CellTotals], seconds: f64) -> SurfaceSummary {
        let t = cells.iter().fold(CellTotals::default(), |mut a, c| {
            a.merge(c);
            a
        });
        let area = info.cell_areas.as_ref().map(|a| a.iter().sum::<f64>());
        let per = |x: f64| area.filter(|&a| a > 0.0).map(|a| x / a);
        let rate = |x: f64| if seconds > 0.0 { x / seconds } else { 0.0 };
        let (cov, low) = match &info.cell_areas {
            Some(areas) if t.impact_energy > 0.0 && areas.len() > 1 => uniformity(areas, cells),
            _ => (None, None),
        };
        SurfaceSummary {
            name: info.name.clone(),
            kind: info.kind.clone(),
            triangles: cells.len(),
            area_m2: area,
            seconds,
            impacts: t.impacts,
            normal_impulse_n_s: t.normal_impulse,
            impact_energy_j: t.impact_energy,
            sliding_work_j: t.sliding_work,
            dissipated_work_j: t.dissipated_normal_work,
            tangential_work_j: t.tangential_work,
            max_normal_force_n: t.max_normal_force,
            wear_volume_m3: info.wear.map(|w| w.volume(&t)),
            mean_pressure_pa: if seconds > 0.0 { per(t.normal_impulse / seconds) } else { None },
            impact_energy_per_area_j_m2: per(t.impact_energy),
            sliding_work_per_area_j_m2: per(t.sliding_work),
            impact_power_w: rate(t.impact_energy),
            sliding_power_w: rate(t.sliding_work),
            energy_per_area_cov: cov,
            low_intensity_area_fraction: low,
        }
    }
}

/// Area-weighted coefficient of variation of impact energy per area, and the area fraction under 10 % of
/// the mean.
fn uniformity(areas: &[f64], cells: &[CellTotals]) -> (Option<f64>, Option<f64>) {
    let total: f64 = areas.iter().sum();
    let mean = cells.iter().map(|c| c.impact_energy).sum::<f64>() / total;
    let var = areas.iter().zip(cells).map(|(a, c)| a * (c.impact_energy / a - mean).powi(2)).sum::<f64>() / total;
    let low = areas.iter().zip(cells).filter(|(a, c)| c.impact_energy / **a < 0.1 * mean).map(|(a, _)| a).sum::<f64>() / total;
    (Some(var.sqrt() / mean), Some(low))
}

/// A per-triangle field for maps (Rerun, the app, VTK): what each cell has received per unit area.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Intensity {
    /// Impact energy per area [J/m^2].
    #[default]
    ImpactEnergy,
    /// Sliding work per area [J/m^2].
    SlidingWork,
    /// Mean pressure [Pa].
    Pressure,
}

impl Intensity {
    pub const ALL: [Intensity; 3] = [Intensity::ImpactEnergy, Intensity::SlidingWork, Intensity::Pressure];

    pub fn label(self) -> &'static str {
        match self {
            Intensity::ImpactEnergy => "impact energy per area",
            Intensity::SlidingWork => "sliding work per area",
            Intensity::Pressure => "mean pressure",
        }
    }

    pub fn unit(self) -> &'static str {
        match self {
            Intensity::ImpactEnergy | Intensity::SlidingWork => "J/m^2",
            Intensity::Pressure => "Pa",
        }
    }

    /// The field's value on a cell of area `area` after `seconds` of accounting.
    pub fn of(self, c: &CellTotals, area: f64, seconds: f64) -> f64 {
        let a = area.max(f64::MIN_POSITIVE);
        match self {
            Intensity::ImpactEnergy => c.impact_energy / a,
            Intensity::SlidingWork => c.sliding_work / a,
            Intensity::Pressure => {
                if seconds > 0.0 {
                    c.normal_impulse / a / seconds
                } else {
                    0.0
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Uniform energy per area gives CoV 0 and no low-intensity area; one cell with nothing of two equal
    /// ones gives CoV 1 (mean e/2, deviations e/2 on both halves) and half the area low.
    #[test]
    fn uniformity_of_even_and_of_half_covered_surfaces() {
        let cell = |e: f64| CellTotals { impact_energy: e, ..Default::default() };
        let (cov, low) = uniformity(&[1.0, 3.0], &[cell(2.0), cell(6.0)]);
        assert!(cov.unwrap().abs() < 1e-15 && low.unwrap() == 0.0);
        let (cov, low) = uniformity(&[2.0, 2.0], &[cell(0.0), cell(4.0)]);
        assert!((cov.unwrap() - 1.0).abs() < 1e-15 && low.unwrap() == 0.5);
    }

    /// Each wear model reads its own total: Archard's the load times sliding distance, the impact model
    /// the normal impact energy; 1e-4 / 2e9 Pa x 3 N m = 1.5e-13 m^3, and 0.6 J / 2e9 J/m^3 = 3e-10 m^3
    /// (exact in binary to the last bit or two: compared within 1e-15 relative).
    #[test]
    fn each_wear_model_reads_its_own_total() {
        let c = CellTotals { load_sliding_distance: 3.0, impact_energy: 0.6, sliding_work: 7.0, ..Default::default() };
        let archard = WearModel::Archard { coefficient: 1e-4, hardness_pa: 2e9 };
        let impact = WearModel::ImpactDeformation { energy_per_volume_j_m3: 2e9 };
        assert!((archard.volume(&c) / 1.5e-13 - 1.0).abs() < 1e-15, "{}", archard.volume(&c));
        assert!((impact.volume(&c) / 3e-10 - 1.0).abs() < 1e-15, "{}", impact.volume(&c));
        let none = CellTotals::default();
        assert_eq!((archard.volume(&none), impact.volume(&none)), (0.0, 0.0));
    }
}
