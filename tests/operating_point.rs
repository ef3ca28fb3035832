//! The typed operating point (`Scene::with_operating_point`, the app's sliders and the studies' way to
//! change a scene): it changes what it names and nothing else, and the scene is validated afresh (the
//! automatic time step follows the modulus).
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use std::path::Path;
use vibrobowl::scene::{OperatingPoint, Scene, differences};

fn preset(name: &str) -> Scene {
    Scene::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("presets").join(name), &[]).unwrap()
}

/// Every resolved value of the scene, as key paths.
fn keys(s: &Scene) -> Vec<(String, String)> {
    s.resolved_keys()
}

/// A scene at its own operating point is itself, value for value (the media-wall pair written out holds
/// the values the mixing rules gave, so the pair table is unchanged too).
#[test]
fn a_scene_at_its_own_operating_point_is_unchanged() {
    for name in ["bowl-small.toml", "paper-table1.toml", "bowl-small-prescribed.toml"] {
        let s = preset(name);
        let same = s.with_operating_point(&OperatingPoint::of(&s)).unwrap();
        let changed = differences(&keys(&s), &keys(&same), 100);
        assert!(changed.is_empty(), "{name}: {changed:?}");
        assert_eq!(s.pairs.get(0, 0).friction, same.pairs.get(0, 0).friction);
        assert_eq!(s.time_step.dt, same.time_step.dt, "{name}");
    }
}

/// Each value lands where it names: the drive's phase (radians inside), the shaft speed, the modulus of
/// every material (and a smaller automatic dt), the media's
/// friction with itself and with the wall, the restitution of every pair.
#[test]
fn each_value_changes_what_it_names() {
    let s = preset("bowl-small.toml");
    let was = OperatingPoint::of(&s);
    let op = OperatingPoint {
        phase_deg: Some(120.0),
        omega: was.omega.map(|w| 1.5 * w),
        young_modulus: 16.0 * was.young_modulus,
        friction_media: 0.6,
        friction_wall: 0.15,
        restitution: 0.3,
    };
    let t = s.with_operating_point(&op).unwrap();
    // read back: the phase through radians and back to degrees is off by an ulp or so
    let back = OperatingPoint::of(&t);
    assert!((back.phase_deg.unwrap() - 120.0).abs() < 1e-9, "{back:?}");
    assert_eq!(OperatingPoint { phase_deg: op.phase_deg, ..back }, op, "the operating point read back");
    assert!((t.machine.phase().unwrap() - 120f64.to_radians()).abs() < 1e-12);
    assert!(t.materials.iter().all(|m| m.young_modulus == op.young_modulus));
    let media = t.fill.unwrap().material;
    let wall = t.walls[0].material;
    assert_eq!(t.pairs.get(media, media).friction, 0.6);
    assert_eq!(t.pairs.get(media, wall).friction, 0.15);
    assert_eq!(t.pairs.get(media, wall).restitution, 0.3);
    // the automatic step follows the modulus: the Rayleigh time, pi R sqrt(rho / G) / (0.1631 nu + 0.8766)
    // with G = E / 2(1 + nu), binds in this preset and falls as E^-1/2, so 16x stiffer is 4x smaller (the
    // Hertz time, ~E^-2/5, binds neither before nor after)
    let ratio = s.time_step.dt / t.time_step.dt;
    assert!((ratio - 4.0).abs() < 1e-9, "dt {:e} -> {:e} (ratio {ratio})", s.time_step.dt, t.time_step.dt);
    // nothing else moved: gravity, the fill, the walls' shapes
    let moved: Vec<String> = differences(&keys(&s), &keys(&t), 1000);
    assert!(moved.len() > 5, "{moved:?}");
    for d in &moved {
        // (the timeseries interval is 20 rows a shaft period: it follows the speed)
        let named = ["materials", "pairs", "machine", "time_step", "output.timeseries_every"].iter().any(|k| d.starts_with(&format!("`{k}")));
        assert!(named, "an unnamed value changed: {d}");
    }
}

/// A value the scene has no place for is refused by name, not dropped.
#[test]
fn a_phase_for_a_scene_without_a_drive_is_refused() {
    let s = preset("box-settle.toml");
    let op = OperatingPoint { phase_deg: Some(90.0), ..OperatingPoint::of(&s) };
    let e = s.with_operating_point(&op).unwrap_err().to_string();
    assert!(e.contains("drive.phase_deg") && e.contains("no [drive]"), "{e}");
}
