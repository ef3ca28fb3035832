//! The time step (`[time_step]`): the Rayleigh and Hertz times of every pair, the machine's time
//! scale, the stability limit, and the automatic or given dt checked against it.

use super::raw::*;
use super::*;

/// The time step (`[time_step]`): the Rayleigh and Hertz times of every pair in the scene, the machine's
/// own time scale, the stability limit, and the automatic or given dt checked against it.
#[allow(clippy::too_many_arguments)]
pub(super) fn time_step(
    ts: &RawTimeStep,
    materials: &[Material],
    pairs: &PairTable,
    contact: &ContactSpec,
    particles: &[ParticleInit],
    fill: Option<&FillSpec>,
    walls: &[Wall],
    machine: &Machine,
    r_min: f64,
) -> Result<TimeStep> {
    let impact_speed = positive("time_step.impact_speed", ts.impact_speed.unwrap_or(1.0), "the expected impact speed in m/s, e.g. 1")?;
    let rayleigh_fraction = positive("time_step.rayleigh_fraction", ts.rayleigh_fraction.unwrap_or(0.1), "a fraction such as 0.1")?;
    let hertz_fraction = positive("time_step.hertz_fraction", ts.hertz_fraction.unwrap_or(0.05), "a fraction such as 0.05")?;
    let integrator = match ts.integrator.as_deref().unwrap_or("velocity_verlet") {
        "velocity_verlet" => Integrator::VelocityVerlet,
        "symplectic_euler" => Integrator::SymplecticEuler,
        other => {
            return Err(Error::invalid(
                "time_step.integrator",
                format!("\"{other}\""),
                "unknown integrator",
                "use \"velocity_verlet\" or \"symplectic_euler\"",
            ));
        }
    };
    let used: Vec<u16> = particles.iter().map(|p| p.material).chain(fill.iter().map(|f| f.material)).collect();
    let mut rayleigh_time = f64::INFINITY;
    let mut contact_time = f64::INFINITY;
    let partners: Vec<u16> = used.iter().copied().chain(walls.iter().map(|w| w.material)).collect();
    // the material (pair) that sets each time, for a message when the time step comes out absurd
    let (mut rayleigh_of, mut contact_of) = (0u16, (0u16, 0u16));
    for &a in &used {
        let ma = &materials[a as usize];
        let t_r = diagnostics::rayleigh_time(r_min, ma.density, ma.shear_modulus(), ma.poisson_ratio);
        // (a NaN time is kept: the time step then comes out NaN and is refused naming this material)
        if t_r.is_nan() || t_r < rayleigh_time {
            (rayleigh_time, rayleigh_of) = (t_r, a);
        }
        let m_a = ma.density * 4.0 / 3.0 * std::f64::consts::PI * r_min.powi(3);
        for &b in &partners {
            let is_wall = !used.contains(&b) || walls.iter().any(|w| w.material == b);
            let mb = &materials[b as usize];
            let m_b = mb.density * 4.0 / 3.0 * std::f64::consts::PI * r_min.powi(3);
            // the lightest, smallest pair: two r_min spheres (or one on a wall: m* = m, R* = r)
            let mut cases = vec![(m_a * m_b / (m_a + m_b), 0.5 * r_min)];
            if is_wall {
                cases.push((m_a, r_min));
            }
            for (m_eff, r_eff) in cases {
                let t = match &contact.normal {
                    NormalSpec::Hertz => diagnostics::hertz_contact_time(m_eff, r_eff, pairs.get(a, b).e_star, impact_speed),
                    NormalSpec::Linear { stiffness } => diagnostics::linear_contact_time(m_eff, *stiffness),
                    NormalSpec::Tabular { points } => {
                        let k = crate::contact::TabularCurve::new(points);
                        diagnostics::linear_contact_time(m_eff, crate::contact::NormalModel::linear_stiffness_bound(&k).unwrap_or(f64::INFINITY))
                    }
                };
                if t.is_nan() || t < contact_time {
                    (contact_time, contact_of) = (t, (a, b));
                }
            }
        }
    }
    // the machine's own time scale: the shaft period and the stiffest support mode (2 pi sqrt(M/K))
    let machine_period = match &machine {
        Machine::Dynamic { container, .. } => {
            let k: f64 = container.supports.iter().map(|s| s.stiffness).sum();
            let mut t = std::f64::consts::TAU * (container.mass / k.max(1e-30)).sqrt();
            if let Some(d) = &container.drive {
                t = t.min(std::f64::consts::TAU / d.omega);
            }
            t
        }
        Machine::Prescribed { motion, .. } if motion.omega != 0.0 => std::f64::consts::TAU / motion.omega.abs(),
        _ => f64::INFINITY,
    };
    let limit = (0.2 * rayleigh_time).min(0.1 * contact_time).min(machine_period / 20.0);
    let auto_dt = (rayleigh_fraction * rayleigh_time).min(hertz_fraction * contact_time).min(machine_period / 400.0);
    let (dt, auto) = match &ts.dt {
        None => (auto_dt, true),
        Some(toml::Value::String(s)) if s == "auto" => (auto_dt, true),
        Some(toml::Value::Float(x)) => (*x, false),
        Some(toml::Value::Integer(x)) => (*x as f64, false),
        Some(other) => {
            return Err(Error::invalid("time_step.dt", other, "not a time step", "set time_step.dt = \"auto\" or a number of seconds, e.g. 1e-6"));
        }
    };
    if auto && (auto_dt.is_nan() || auto_dt < MIN_AUTO_DT) {
        let (by_contact, by_rayleigh) = (hertz_fraction * contact_time, rayleigh_fraction * rayleigh_time);
        let by_rayleigh = by_contact.is_nan() || by_rayleigh.is_nan() || by_contact >= by_rayleigh;
        return Err(absurd_time_step(auto_dt, (rayleigh_time, rayleigh_of), (contact_time, contact_of), by_rayleigh, materials, r_min));
    }
    let dt = positive("time_step.dt", dt, "a time step in s, or \"auto\"")?;
    if dt > limit && !ts.allow_unstable {
        return Err(Error::invalid(
            "time_step.dt",
            dt,
            format!(
                "above the stability limit {limit:.3e} s = min(0.2 x Rayleigh time {rayleigh_time:.3e} s, 0.1 x contact time {contact_time:.3e} s at impact speed {impact_speed} m/s)"
            ),
            format!("use time_step.dt = \"auto\" ({auto_dt:.3e} s) or a value <= {limit:.3e} s; or set time_step.allow_unstable = true to run anyway"),
        ));
    }
    Ok(TimeStep {
        dt,
        auto,
        integrator,
        rayleigh_time,
        contact_time,
        impact_speed,
        rayleigh_fraction,
        hertz_fraction,
        limit,
        allow_unstable: ts.allow_unstable,
    })
}

/// Names the material behind a derived time step too short to run (or zero, or not a number): its
/// Young's modulus and density, and the times they give.
pub(super) fn absurd_time_step(
    dt: f64,
    (t_r, rayleigh_of): (f64, u16),
    (t_c, contact_of): (f64, (u16, u16)),
    by_rayleigh: bool,
    materials: &[Material],
    r_min: f64,
) -> Error {
    let (k, why) = if by_rayleigh {
        (rayleigh_of, format!("its Rayleigh time at radius {r_min:.3e} m is {t_r:.3e} s"))
    } else {
        let (a, b) = contact_of;
        (a, format!("the contact time of `{}` on `{}` is {t_c:.3e} s", materials[a as usize].name, materials[b as usize].name))
    };
    let m = &materials[k as usize];
    Error::invalid(
        format!("materials[{k}]"),
        format!("`{}` (young_modulus = {:e} Pa, density = {:e} kg/m^3)", m.name, m.young_modulus, m.density),
        format!("{why}, which makes the derived time step {dt:.3e} s (at least {MIN_AUTO_DT:e} s is needed to run)"),
        "give the material a real solid's values: Young's modulus 1e6-1e12 Pa (rubber to diamond), density 100-20000 kg/m^3",
    )
}
