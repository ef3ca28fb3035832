//! The vibratory machine against its own linear theory: the empty container's steady forced response and
//! natural frequencies from (K - w^2 M + i w C) q = f and the eigenvalues of M^-1 K, solved here with
//! nalgebra; the energy balance of the coupled machine; the static load of resting media; the flow of the
//! small preset; the prescribed-motion mode.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

mod common;
use common::*;
use glam::{DQuat, DVec3};
use nalgebra::{Complex, SymmetricEigen};
use vibrobowl::machine::{Container, linear};
use vibrobowl::step::Stepper;

fn preset_text(name: &str) -> String {
    std::fs::read_to_string(format!("{}/presets/{name}", env!("CARGO_MANIFEST_DIR"))).unwrap()
}

fn container(s: &dyn Stepper) -> &Container {
    s.world().machine.container().unwrap()
}

fn coords(c: &Container) -> [f64; 6] {
    linear::coords(c, 9.81)
}

/// Empty container, drive on at full speed: the steady state matches the linear solution in amplitude and
/// phase, all six coordinates, within 0.5 % (the tolerance). The run starts on the linear
/// solution, so there is nothing to wait for: any difference between the simulated and the linear machine
/// shows as a drift away from it, which the fit over the last 2 s measures. The remaining nonlinearity
/// (rotation of the weights' force with the tilt, ~5 mrad) is of order 0.5 % of the tilt's coupling.
#[test]
fn empty_container_steady_state_matches_the_linear_solution() {
    let sc = empty_machine(&["drive.ramp_time=0.0"]);
    let mut s = stepper(&sc, 1);
    let c0 = container(s.as_ref()).clone();
    let w = c0.drive.as_ref().unwrap().omega;
    let q = linear::steady_response(&c0, 9.81).unwrap();
    linear::start_on(s.machine_mut().container_mut().unwrap(), &q);
    s.machine_mut().start_spin(0.0);
    let dt = s.dt();
    let total = (10.0 / dt) as u64;
    let fit_from = total - (2.0 / dt) as u64;
    let mut ata = nalgebra::Matrix3::<f64>::zeros();
    let mut atb = [nalgebra::Vector3::<f64>::zeros(); 6];
    for n in 0..total {
        s.step_n(1).unwrap();
        if n >= fit_from {
            let t = s.world().time;
            let row = nalgebra::Vector3::new(1.0, (w * t).cos(), (w * t).sin());
            ata += row * row.transpose();
            let qk = coords(container(s.as_ref()));
            for k in 0..6 {
                atb[k] += row * qk[k];
            }
        }
    }
    let lu = ata.lu();
    let scale_t = (0..3).map(|k| q[k].norm()).fold(0.0, f64::max);
    let scale_r = (3..6).map(|k| q[k].norm()).fold(0.0, f64::max);
    for k in 0..6 {
        let x = lu.solve(&atb[k]).unwrap();
        let sim = Complex::new(x[1], -x[2]); // a cos + b sin = Re[(a - i b) e^(i w t)]
        let scale = if k < 3 { scale_t } else { scale_r };
        if q[k].norm() < 1e-2 * scale {
            // a coordinate the drive barely moves (vertical, twist): it must stay small
            assert!(sim.norm() < 2e-2 * scale, "coordinate {k}: {} (linear {})", sim.norm(), q[k].norm());
            continue;
        }
        let err = (sim - q[k]).norm() / q[k].norm();
        assert!(err < 5e-3, "coordinate {k}: simulated {sim:.6e}, linear {:.6e}, error {err:.2e}", q[k]);
    }
}

/// Empty container, drive off, no damping, displaced along each mode shape: it oscillates at the mode's
/// frequency, sqrt of the eigenvalue of M^-1 K, within 0.5 % (measured over 10 periods from interpolated
/// zero crossings of the modal coordinate).
#[test]
fn natural_frequencies_match_the_eigenvalues() {
    let zero_damping = ["container.support_rings[0].damping=0.0", "container.support_rings[1].damping=0.0"];
    let sc = empty_machine(&zero_damping);
    let c0 = container(stepper(&sc, 1).as_ref()).clone();
    let (m, k, _) = linear::small_motion_matrices(&c0, 9.81);
    // symmetric form M^-1/2 K M^-1/2 (M block diagonal; the inertia is diagonal in this preset)
    let mh = m.map(|x| if x > 0.0 { 1.0 / x.sqrt() } else { 0.0 });
    let eig = SymmetricEigen::new(&mh * &k * &mh);
    for mode in 0..6 {
        let lambda = eig.eigenvalues[mode];
        let shape = &mh * eig.eigenvectors.column(mode);
        let omega_n = lambda.sqrt();
        let mut s = stepper(&sc, 1);
        // 0.1 mm or 0.3 mrad at most: small enough to stay linear
        let tmax = (0..3).map(|i| shape[i].abs()).fold(1e-30f64, f64::max);
        let rmax = (3..6).map(|i| shape[i].abs()).fold(1e-30f64, f64::max);
        let amp = (1e-4 / tmax).min(3e-4 / rmax);
        {
            let c = s.machine_mut().container_mut().unwrap();
            c.position += DVec3::new(shape[0], shape[1], shape[2]) * amp;
            c.rotation = DQuat::from_scaled_axis(DVec3::new(shape[3], shape[4], shape[5]) * amp);
        }
        // modal coordinate: shape^T M q
        let mq = &m * &shape;
        let modal = |s: &dyn Stepper| {
            let q = coords(container(s));
            (0..6).map(|i| mq[i] * q[i]).sum::<f64>()
        };
        let dt = s.dt();
        let period = std::f64::consts::TAU / omega_n;
        let mut crossings = Vec::new();
        let mut prev = modal(s.as_ref());
        let mut t_prev = 0.0;
        while crossings.len() < 21 && s.world().time < 30.0 * period {
            s.step_n(1).unwrap();
            let now = modal(s.as_ref());
            let t = s.world().time;
            if prev.signum() != now.signum() && now != 0.0 {
                crossings.push(t_prev + dt * prev.abs() / (prev.abs() + now.abs()));
            }
            prev = now;
            t_prev = t;
        }
        assert!(crossings.len() >= 21, "mode {mode}: too few crossings");
        let measured = (crossings[20] - crossings[0]) / 10.0;
        assert!(rel(measured, period) < 5e-3, "mode {mode}: period {measured:.6} s, eigenvalue gives {period:.6} s");
    }
}

/// With damping and friction off (restitution 1, no support dampers, no tangential force) the energy of
/// media, contacts, container and springs changes only by the drive's work, over 10 shaft periods of the
/// small preset with the media falling into the shaking bowl. Bound: 1 % of the drive's work plus 1 % of
/// the media's kinetic energy scale. Velocity Verlet conserves a shadow energy; the drive work is
/// summed from half-step velocities (error O(dt^2)), and contacts at t_c/26 carry a transient energy error
/// of ~(w dt)^2/8 of their elastic energy.
#[test]
fn energy_balance_without_damping_or_friction() {
    let over = [
        "materials[0].restitution=1.0",
        "materials[1].restitution=1.0",
        "material_pairs[0].restitution=1.0",
        "contact.tangential=\"off\"",
        "container.support_rings[0].damping=0.0",
        "container.support_rings[1].damping=0.0",
        "fill.settle_time=0.0",
        "drive.ramp_time=0.0",
    ];
    let over: Vec<String> = over.iter().map(|s| s.to_string()).collect();
    let sc = vibrobowl::scene::Scene::from_toml(&preset_text("bowl-small.toml"), "small", std::path::Path::new("."), &over).unwrap();
    let mut s = stepper(&sc, 1);
    s.machine_mut().start_spin(0.0);
    let g = 9.81;
    let energy = |s: &dyn Stepper| {
        let w = s.world();
        let (t, r) = w.particles.kinetic_energy();
        let c = w.machine.container().unwrap();
        t + r + w.particles.potential_energy(w.gravity) + s.contact_elastic_energy() + c.kinetic_energy() + c.spring_energy() + c.mass * g * c.position.z
            - c.drive_work
    };
    let e0 = energy(s.as_ref());
    let period = std::f64::consts::TAU / 146.9;
    let steps = (10.0 * period / s.dt()) as u64;
    let mut worst = 0.0f64;
    let mut ke_scale = 0.0f64;
    for _ in 0..100 {
        s.step_n(steps / 100).unwrap();
        worst = worst.max((energy(s.as_ref()) - e0).abs());
        ke_scale = ke_scale.max(s.world().particles.kinetic_energy().0);
    }
    let work = container(s.as_ref()).drive_work.abs();
    assert!(work > 0.0);
    let bound = 0.01 * work + 0.01 * ke_scale;
    assert!(worst < bound, "energy drifted by {worst:.3e} J (bound {bound:.3e} J, drive work {work:.3e} J)");
}

/// Media resting in the bowl, drive off: the supports carry container and media, the spring forces summing
/// to the total weight (to 1e-3: what is left of the settling motion), and the media lower the container
/// by m_media g / k_vertical (to 1 %). The support dampers are raised to damp the container's bounce in a
/// second (statics do not depend on them).
#[test]
fn resting_media_load_the_supports_with_their_weight() {
    let over: Vec<String> = [
        "container.support_rings[0].damping=2000.0",
        "container.support_rings[1].damping=2000.0",
        "fill.settle_time=1.5",
        "fill.settle_rms_speed=1e-4",
        "materials[0].restitution=0.2",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let sc = vibrobowl::scene::Scene::from_toml(&preset_text("bowl-small.toml"), "small", std::path::Path::new("."), &over).unwrap();
    let mut s = stepper(&sc, 1);
    let z0 = container(s.as_ref()).position.z;
    vibrobowl::runner::settle(&sc, s.as_mut(), &mut |_| Ok(())).unwrap();
    let c = container(s.as_ref());
    let media = s.world().particles.total_mass();
    let g = 9.81;
    let spring_z: f64 = c
        .supports
        .iter()
        .map(|sp| {
            let u = (c.world_point(sp.point) - sp.rest_world).dot(sp.direction);
            -(sp.stiffness * u) * sp.direction.z
        })
        .sum();
    let weight = (c.mass + media) * g;
    assert!(rel(spring_z, weight) < 1e-3, "springs carry {spring_z} N, weight {weight} N");
    let drop = z0 - c.position.z;
    let expect = media * g / c.vertical_stiffness();
    assert!(rel(drop, expect) < 0.01, "lowered by {drop:.4e} m, expected {expect:.4e} m");
}

/// The small preset fills, spins, and its media circulate round the bowl in one direction, period after
/// period, and roll over in the cross-section (the paper's two motions). The mean speeds are reported by
/// `vibrobowl run`; here: every period-averaged circulation over the last half has the same sign and at
/// least 5 mm/s, and the roll-over is not zero.
#[test]
fn the_small_bowl_circulates_in_a_steady_direction() {
    let out = tempfile::tempdir().unwrap();
    let sc = vibrobowl::scene::Scene::load(std::path::Path::new(&format!("{}/presets/bowl-small.toml", env!("CARGO_MANIFEST_DIR"))), &[]).unwrap();
    let opts = vibrobowl::runner::RunOptions::new(out.path());
    let sum = vibrobowl::runner::run_headless(&sc, &opts).unwrap();
    let m = sum.machine.unwrap();
    assert!(m.periods_averaged >= 8);
    let sign = m.circulation.signum();
    for c in &m.circulation_per_period {
        assert!(c.signum() == sign && c.abs() > 5e-3, "circulation per period {:?}", m.circulation_per_period);
    }
    assert!(m.rollover.abs() > 1e-3, "no roll-over: {}", m.rollover);
    let w = m.wall_impacts.as_ref().unwrap();
    assert!(w.impacts > 0);
    // the spectra written beside the percentiles hold every impact and every wall-contact sample, and the
    // median the summary names lies in the bin where the speed histogram's cumulative count passes half
    let speeds = &w.spectra.impact_speed_counts;
    assert_eq!(speeds.iter().map(|&c| c as u64).sum::<u64>(), w.impacts);
    assert_eq!(w.spectra.normal_force_counts.iter().map(|&c| c as u64).sum::<u64>(), w.contact_samples);
    let half = speeds.iter().scan(0u64, |acc, &c| {
        *acc += c as u64;
        Some(*acc)
    });
    let k = half.take_while(|&acc| 2 * acc < w.impacts).count();
    let edge = |k: usize| w.spectra.impact_speed_lowest_edge_m_s * 10f64.powf(k as f64 / w.spectra.bins_per_decade as f64);
    assert!(w.impact_speed_p50 > edge(k) && w.impact_speed_p50 < edge(k + 1), "p50 {} not in [{}, {}]", w.impact_speed_p50, edge(k), edge(k + 1));
    // the container moves about 1.3 mm (docs/physics.md's estimate, mass controlled)
    assert!(m.amplitude[0] > 5e-4 && m.amplitude[0] < 3e-3, "{:?}", m.amplitude);
    // a settled state was written and reads back
    let st = vibrobowl::runner::state::SettledState::read(&out.path().join("settled.json")).unwrap();
    assert_eq!(st.particles.len(), 300);
}

/// Prescribed mode: the bowl's origin runs on the circle of amplitude A, the rim dips by the tilt in the
/// direction omega t - lag, and the wall velocity is the time derivative of its pose (central difference,
/// to O(dt^2)).
#[test]
fn prescribed_motion_follows_its_definition() {
    use vibrobowl::machine::PrescribedMotion;
    let p = PrescribedMotion { amplitude: 1.3e-3, omega: 146.9, tilt: 0.004, tilt_lag: 0.5, pivot_z: -0.1, start_time: 0.0, ramp_time: 0.0 };
    for t in [0.001, 0.003, 0.0171, 0.05] {
        let (r, tr, v, w) = p.pose(t);
        let centre = tr + r * DVec3::new(0.0, 0.0, -0.1) - DVec3::new(0.0, 0.0, -0.1);
        assert!((centre.length() - 1.3e-3).abs() < 1e-12, "origin of the pivot off the circle at {t}");
        let psi = 146.9 * t - 0.5;
        let rim = r * DVec3::new(psi.cos(), psi.sin(), 0.0);
        assert!((rim.z + 0.004f64.sin()).abs() < 1e-12, "rim not dipping by the tilt towards psi at {t}");
        let h = 1e-7;
        let (r1, t1, _, _) = p.pose(t + h);
        let (r0, t0, _, _) = p.pose(t - h);
        let vfd = (t1 - t0) / (2.0 * h);
        // exact up to the O(tilt^2) part of the angular velocity, acting on the pivot's lever arm
        let allowance = 0.004f64.powi(2) * 146.9 * 0.1 + 1e-9;
        assert!((vfd - v).length() < allowance, "velocity {v} vs {vfd}");
        let wfd = (r1 * r0.inverse()).to_scaled_axis() / (2.0 * h);
        assert!((wfd - w).length() < 0.01 * w.length() + 1e-9, "angular velocity {w} vs {wfd} (first order in the tilt)");
    }
}

/// The prescribed start ramps: at the spin's start the bowl is at its rest pose and at rest, half way
/// through the ramp the radius is half the full one (the envelope u - sin(2 pi u)/(2 pi) at u = 1/2),
/// after it the motion is the unramped one, and throughout the velocities are the poses' time
/// derivatives (central differences, as above).
#[test]
fn a_prescribed_start_ramps_from_rest_without_a_jump() {
    use vibrobowl::machine::PrescribedMotion;
    let ramp = 3.0 * std::f64::consts::TAU / 146.9;
    let p = PrescribedMotion { amplitude: 2e-3, omega: 146.9, tilt: 0.008, tilt_lag: 0.5, pivot_z: -0.1, start_time: 0.2, ramp_time: ramp };
    let full = PrescribedMotion { ramp_time: 0.0, ..p };
    let (r, tr, v, w) = p.pose(0.2);
    assert!(r.angle_between(glam::DQuat::IDENTITY) < 1e-15 && tr.length() < 1e-15 && v.length() < 1e-15 && w.length() < 1e-15);
    let pivot = DVec3::new(0.0, 0.0, -0.1);
    let centre = |t: f64| {
        let (r, tr, _, _) = p.pose(t);
        tr + r * pivot - pivot
    };
    assert!((centre(0.2 + ramp / 2.0).length() - 1e-3).abs() < 1e-12, "half way: {}", centre(0.2 + ramp / 2.0).length());
    let (a, b) = (p.pose(0.2 + ramp + 0.01), full.pose(0.2 + ramp + 0.01));
    assert!(a.1 == b.1 && a.2 == b.2 && a.3 == b.3, "after the ramp the motion is the full one");
    for t in [0.2 + ramp * 0.05, 0.2 + ramp / 3.0, 0.2 + ramp * 0.9] {
        let h = 1e-7;
        let (r1, t1, _, _) = p.pose(t + h);
        let (r0, t0, _, _) = p.pose(t - h);
        let (_, _, v, w) = p.pose(t);
        let allowance = 0.008f64.powi(2) * 146.9 * 0.1 + 1e-9;
        assert!(((t1 - t0) / (2.0 * h) - v).length() < allowance, "velocity at {t}");
        // the vector part (2 sin(angle/2) along the axis): angles of 1e-10 rad resolve, acos would not
        let q = r1 * r0.inverse();
        let wfd = 2.0 * q.w.signum() * DVec3::new(q.x, q.y, q.z) / (2.0 * h);
        assert!((wfd - w).length() < 0.01 * w.length() + 1e-9, "angular velocity {w} vs {wfd} at {t}");
    }
}

/// A bed met by the prescribed gyration: with the default ramp its kinetic energy through the start
/// (the first 0.2 s, the ramp and two periods after it) stays within its steady range (at most 1.25 x the
/// steady maximum over 0.4-0.6 s: the bed's own swing between periods is ~15 %); started at once
/// (`ramp_time = 0`) the walls jump by the whole radius and tilt in one step and the bed is hit out of it
/// (the guard stops the run, or the energy leaves the steady range).
#[test]
fn a_settled_bed_meets_the_prescribed_start_within_its_steady_energy() {
    let run = |ramp: Option<&str>| {
        let out = tempfile::tempdir().unwrap();
        let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_vibrobowl"));
        cmd.args(["run", "--headless", "--quiet", &format!("{}/presets/bowl-small-prescribed.toml", env!("CARGO_MANIFEST_DIR")), "--duration", "0.6"]);
        if let Some(r) = ramp {
            cmd.args(["--set", r]);
        }
        let st = cmd.arg("--out").arg(out.path()).output().unwrap();
        let text = std::fs::read_to_string(out.path().join("timeseries.csv")).unwrap();
        let mut rows = text.lines().skip(1).map(|l| l.split(',').map(String::from).collect::<Vec<_>>()).filter(|r| r[1] == "run");
        let first = rows.next().map(|r| r[0].parse::<f64>().unwrap());
        let ke: Vec<(f64, f64)> = rows.map(|r| (r[0].parse::<f64>().unwrap() - first.unwrap(), r[3].parse().unwrap())).collect();
        let max = |a: f64, b: f64| ke.iter().filter(|(t, _)| *t >= a && *t < b).map(|k| k.1).fold(0.0, f64::max);
        (st.status.success(), max(0.0, 0.2), max(0.4, 0.61))
    };
    let (ok, start, steady) = run(None);
    assert!(ok && steady > 0.0, "the ramped run failed");
    assert!(start <= 1.25 * steady, "kinetic energy through the start {start} J, steady maximum {steady} J");
    let (ok, start, _) = run(Some("container.prescribed.ramp_time=0.0"));
    assert!(!ok || start > 1.25 * steady, "the jump went unnoticed: start {start} J, steady {steady} J");
}
