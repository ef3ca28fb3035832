//! The fill (`[fill]`): its region, sizes, arrangement and settle criterion, validated.

use super::raw::*;
use super::*;

/// The fill (`[fill]`): counts, sizes, region and arrangement checked.
pub(super) fn fill_spec(raw: &RawScene, materials: &[Material]) -> Result<Option<FillSpec>> {
    let material_id = |key: &str, name: &str| material_id(materials, key, name);
    const MAX_PARTICLES: usize = 50_000_000;
    let fill = match raw.fill.as_ref() {
        None => None,
        Some(f) => {
            if f.count == 0 || f.count > MAX_PARTICLES {
                return Err(Error::invalid(
                    "fill.count",
                    f.count,
                    format!("the count must be between 1 and {MAX_PARTICLES} (memory)"),
                    "use a count such as 2000",
                ));
            }
            let material = material_id("fill.material", &f.material)?;
            let (rmin, rmax) = match (f.radius, f.radius_min, f.radius_max) {
                (Some(r), None, None) => {
                    let r = positive("fill.radius", r, "a radius in m, e.g. 0.005")?;
                    (r, r)
                }
                (None, Some(a), Some(b)) => {
                    let a = positive("fill.radius_min", a, "a radius in m")?;
                    let b = positive("fill.radius_max", b, "a radius in m")?;
                    if b < a {
                        return Err(Error::invalid("fill.radius_max", b, "smaller than fill.radius_min", "swap them"));
                    }
                    (a, b)
                }
                _ => {
                    return Err(Error::invalid(
                        "fill.radius",
                        "(radius, radius_min, radius_max)",
                        "give either radius (one size) or both radius_min and radius_max (uniform distribution)",
                        "set fill.radius = 0.005, or fill.radius_min and fill.radius_max",
                    ));
                }
            };
            let region = match &f.region {
                RawRegion::Box { min, max } => {
                    let (lo, hi) = (vec3("fill.region.min", *min)?, vec3("fill.region.max", *max)?);
                    if !(hi - lo).cmpgt(DVec3::splat(2.0 * rmax)).all() {
                        return Err(Error::invalid(
                            "fill.region.max",
                            format!("{max:?}"),
                            "the box is not larger than one sphere diameter in every direction",
                            "make fill.region.max exceed fill.region.min by more than 2 x radius on each axis",
                        ));
                    }
                    FillRegion::Box { min: lo, max: hi }
                }
                RawRegion::Bowl { z_max } => {
                    let wall = raw.walls.iter().position(|w| matches!(w, RawWall::Bowl { .. })).ok_or_else(|| {
                        Error::invalid(
                            "fill.region.type",
                            "\"bowl\"",
                            "the scene has no bowl wall to fill",
                            "add a [[walls]] of type = \"bowl\", or fill a box region",
                        )
                    })?;
                    FillRegion::Bowl { wall, z_max: finite("fill.region.z_max", *z_max)? }
                }
            };
            let arrangement = match f.arrangement.as_deref().unwrap_or("random") {
                "random" => Arrangement::Random,
                "lattice" => Arrangement::Lattice,
                other => return Err(Error::invalid("fill.arrangement", format!("\"{other}\""), "unknown arrangement", "use \"random\" or \"lattice\"")),
            };
            let lattice_spacing = positive("fill.lattice_spacing", f.lattice_spacing.unwrap_or(2.2 * rmax), "a spacing in m larger than the sphere diameter")?;
            if lattice_spacing < 2.0 * rmax {
                return Err(Error::invalid(
                    "fill.lattice_spacing",
                    lattice_spacing,
                    "smaller than a sphere diameter: lattice neighbours would overlap",
                    format!("use a spacing >= {:.4e} m", 2.0 * rmax),
                ));
            }
            let lattice_jitter = non_negative("fill.lattice_jitter", f.lattice_jitter.unwrap_or(0.45 * (lattice_spacing - 2.0 * rmax)), "a distance in m")?;
            if 2.0 * lattice_jitter > lattice_spacing - 2.0 * rmax {
                return Err(Error::invalid(
                    "fill.lattice_jitter",
                    lattice_jitter,
                    "large enough for lattice neighbours to overlap",
                    format!("use at most {:.4e} m (half the gap between spheres)", 0.5 * (lattice_spacing - 2.0 * rmax)),
                ));
            }
            Some(FillSpec {
                count: f.count,
                material,
                radius_min: rmin,
                radius_max: rmax,
                region,
                arrangement,
                lattice_spacing,
                lattice_jitter,
                settle_time: non_negative("fill.settle_time", f.settle_time.unwrap_or(0.0), "a time in s")?,
                settle_rms_speed: positive("fill.settle_rms_speed", f.settle_rms_speed.unwrap_or(0.005), "a speed in m/s, e.g. 0.005")?,
            })
        }
    };
    Ok(fill)
}
