//! The materials, their pairs (`[[materials]]`, `[[material_pairs]]`) and the contact law (`[contact]`)
//! of a scene, validated.

use super::raw::*;
use super::*;
use crate::surface::WearModel;

/// The materials (`[[materials]]`) and the pair table their mixing rules and `[[material_pairs]]` give.
pub(super) fn materials_and_pairs(raw: &RawScene) -> Result<(Vec<Material>, PairTable)> {
    if raw.materials.is_empty() {
        return Err(Error::invalid(
            "materials",
            "[]",
            "no material is defined",
            "add a [[materials]] table with name, young_modulus, poisson_ratio, density, restitution, friction",
        ));
    }
    if raw.materials.len() > u16::MAX as usize {
        return Err(Error::invalid("materials", raw.materials.len(), "too many materials", "use at most 65535"));
    }
    let mut materials = Vec::new();
    for (k, m) in raw.materials.iter().enumerate() {
        let key = |f: &str| format!("materials[{k}].{f}");
        if materials.iter().any(|x: &Material| x.name == m.name) {
            return Err(Error::invalid(key("name"), &m.name, "two materials have this name", "give each material its own name"));
        }
        materials.push(Material {
            name: m.name.clone(),
            young_modulus: positive(&key("young_modulus"), m.young_modulus, "Young's modulus in Pa, e.g. 5e7")?,
            poisson_ratio: {
                let nu = finite(&key("poisson_ratio"), m.poisson_ratio)?;
                if !(nu > -1.0 && nu < 0.5) {
                    return Err(Error::invalid(
                        key("poisson_ratio"),
                        nu,
                        "the Poisson ratio of an elastic solid lies in (-1, 0.5)",
                        "use a value such as 0.25 (ceramics 0.2-0.3, steel 0.3)",
                    ));
                }
                nu
            },
            density: positive(&key("density"), m.density, "density in kg/m^3, e.g. 2500")?,
            restitution: unit_interval(&key("restitution"), m.restitution)?,
            friction: non_negative(&key("friction"), m.friction, "a friction coefficient >= 0, e.g. 0.35")?,
            rolling_friction: non_negative(&key("rolling_friction"), m.rolling_friction, "a rolling friction coefficient >= 0, e.g. 0.01")?,
            wear: match (m.wear_coefficient, m.hardness, m.impact_wear_energy) {
                (None, None, None) => None,
                (Some(k), Some(h), None) => Some(WearModel::Archard {
                    coefficient: non_negative(&key("wear_coefficient"), k, "Archard's dimensionless wear coefficient, e.g. 1e-4")?,
                    hardness_pa: positive(&key("hardness"), h, "a hardness in Pa, e.g. 2e9 (HV 200)")?,
                }),
                (None, None, Some(eps)) => Some(WearModel::ImpactDeformation {
                    energy_per_volume_j_m3: positive(&key("impact_wear_energy"), eps, "Bitter's deformation wear factor in J/m^3, e.g. 1e9")?,
                }),
                (_, _, Some(eps)) => {
                    return Err(Error::invalid(
                        key("impact_wear_energy"),
                        eps,
                        "a surface wears by one model: Archard's (wear_coefficient, hardness) or impact wear (impact_wear_energy)",
                        "give either wear_coefficient and hardness, or impact_wear_energy",
                    ));
                }
                _ => {
                    return Err(Error::invalid(
                        key("wear_coefficient"),
                        format!("{:?} / hardness {:?}", m.wear_coefficient, m.hardness),
                        "Archard wear needs both the wear coefficient and the hardness",
                        "give both wear_coefficient and hardness, or neither",
                    ));
                }
            },
        });
    }
    let material_id = |key: &str, name: &str| material_id(&materials, key, name);
    let mut overrides = Vec::new();
    for (k, p) in raw.material_pairs.iter().enumerate() {
        let key = |f: &str| format!("material_pairs[{k}].{f}");
        let a = material_id(&key("a"), &p.a)?;
        let b = material_id(&key("b"), &p.b)?;
        let o = PairOverride {
            restitution: p.restitution.map(|e| unit_interval(&key("restitution"), e)).transpose()?,
            friction: p.friction.map(|f| non_negative(&key("friction"), f, "a friction coefficient >= 0")).transpose()?,
            rolling_friction: p.rolling_friction.map(|f| non_negative(&key("rolling_friction"), f, "a rolling friction coefficient >= 0")).transpose()?,
        };
        overrides.push((a as usize, b as usize, o));
    }
    let pairs = PairTable::new(&materials, &overrides);
    Ok((materials, pairs))
}

/// The contact law's parts (`[contact]`).
pub(super) fn contact_spec(c: &RawContact) -> Result<ContactSpec> {
    let normal = match c.normal.as_deref().unwrap_or("hertz") {
        "hertz" => NormalSpec::Hertz,
        "linear" => {
            let k = c.linear_stiffness.ok_or_else(|| {
                Error::invalid(
                    "contact.linear_stiffness",
                    "(missing)",
                    "normal = \"linear\" needs a spring stiffness",
                    "set contact.linear_stiffness in N/m, e.g. 1e5",
                )
            })?;
            NormalSpec::Linear { stiffness: positive("contact.linear_stiffness", k, "a stiffness in N/m, e.g. 1e5")? }
        }
        "tabular" => {
            let t = c.table.clone().ok_or_else(|| {
                Error::invalid(
                    "contact.table",
                    "(missing)",
                    "normal = \"tabular\" needs a force-overlap table",
                    "set contact.table = [[overlap_m, force_N], ...], increasing",
                )
            })?;
            validate_table(&t)?;
            NormalSpec::Tabular { points: t }
        }
        other => return Err(Error::invalid("contact.normal", format!("\"{other}\""), "unknown normal model", "use \"hertz\", \"linear\" or \"tabular\"")),
    };
    if let (Some(k), false) = (c.linear_stiffness, matches!(normal, NormalSpec::Linear { .. })) {
        return Err(Error::invalid(
            "contact.linear_stiffness",
            k,
            "set, but the normal model is not \"linear\"",
            "remove it, or set contact.normal = \"linear\"",
        ));
    }
    if c.table.is_some() && !matches!(normal, NormalSpec::Tabular { .. }) {
        return Err(Error::invalid("contact.table", "[...]", "set, but the normal model is not \"tabular\"", "remove it, or set contact.normal = \"tabular\""));
    }
    let tangential = match c.tangential.as_deref().unwrap_or("history") {
        "history" => TangentialKind::History,
        "coulomb" => TangentialKind::Coulomb { damped: c.tangential_damping.unwrap_or(true) },
        "off" => TangentialKind::Off,
        other => {
            return Err(Error::invalid("contact.tangential", format!("\"{other}\""), "unknown tangential model", "use \"history\", \"coulomb\" or \"off\""));
        }
    };
    if let (Some(d), false) = (c.tangential_damping, matches!(tangential, TangentialKind::Coulomb { .. })) {
        return Err(Error::invalid(
            "contact.tangential_damping",
            d,
            "set, but only the \"coulomb\" tangential law has a choice of damping (\"history\" is LIGGGHTS' and always damped)",
            "remove it, or set contact.tangential = \"coulomb\"",
        ));
    }
    let rolling = match c.rolling.as_deref().unwrap_or("off") {
        "off" => RollingKind::Off,
        "cdt" => RollingKind::Cdt,
        "epsd" => RollingKind::Epsd,
        other => return Err(Error::invalid("contact.rolling", format!("\"{other}\""), "unknown rolling model", "use \"off\", \"cdt\" or \"epsd\"")),
    };
    if rolling != RollingKind::Off && tangential == TangentialKind::Off {
        return Err(Error::invalid(
            "contact.rolling",
            format!("{rolling:?}").to_lowercase(),
            "rolling resistance without sliding friction is not a supported combination (a sphere could not roll)",
            "set contact.tangential = \"history\", or contact.rolling = \"off\"",
        ));
    }
    let rolling_damping = non_negative("contact.rolling_damping", c.rolling_damping.unwrap_or(0.3), "a damping ratio >= 0, e.g. 0.3")?;
    Ok(ContactSpec { normal, tangential, rolling, attractive: c.attractive.unwrap_or(true), rolling_damping })
}

fn validate_table(t: &[[f64; 2]]) -> Result<()> {
    if t.is_empty() {
        return Err(Error::invalid("contact.table", "[]", "the table is empty", "give at least one [overlap_m, force_N] point after the origin"));
    }
    let (mut x0, mut f0) = (0.0, 0.0);
    for (k, p) in t.iter().enumerate() {
        let key = format!("contact.table[{k}]");
        if !(p[0].is_finite() && p[1].is_finite()) {
            return Err(Error::invalid(key, format!("{p:?}"), "not a finite number", "use finite overlaps and forces"));
        }
        if p[0] <= x0 {
            return Err(Error::invalid(key, format!("{p:?}"), "overlaps must increase strictly from 0", "sort the points by overlap; (0, 0) is implied"));
        }
        if p[1] < f0 {
            return Err(Error::invalid(
                key,
                format!("{p:?}"),
                "forces must not decrease with overlap (the stiffness would be negative)",
                "give a non-decreasing force curve",
            ));
        }
        x0 = p[0];
        f0 = p[1];
    }
    if f0 <= 0.0 {
        return Err(Error::invalid("contact.table", format!("{t:?}"), "the curve carries no force", "give positive forces"));
    }
    Ok(())
}
