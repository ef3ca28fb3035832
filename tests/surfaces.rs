//! Surface accounting on workpieces ([`vibrobowl::surface`]) against analytic values and invariants:
//! a normal impact on a fixtured plate (impact energy, dissipated work, impulse), a sphere sliding into
//! rolling (the sliding work the rigid-body solution dissipates), the same plate as 2 and 200 triangles,
//! bit-identical totals for 1 and 2 threads, and accounting that never changes the trajectories.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

mod common;
use common::{material, rel};
use glam::DVec3;
use std::path::Path;
use vibrobowl::geometry::parts;
use vibrobowl::runner::{build_stepper, build_world};
use vibrobowl::scene::Scene;
use vibrobowl::step::Stepper;

const R: f64 = 0.005;
const RHO: f64 = 2500.0;

fn sphere_mass() -> f64 {
    RHO * 4.0 / 3.0 * std::f64::consts::PI * R.powi(3)
}

/// A sphere and a fixtured square plate of side 0.1 m (z = 0, centred on the origin) cut into
/// `cells` x `cells` squares, in `dir`.
fn plate_scene(dir: &Path, cells: usize, sphere: &str, extra: &str) -> Scene {
    parts::write_stl(&dir.join("plate.stl"), &parts::plate(0.1, 0.1, cells, cells)).unwrap();
    let materials = material("media", 1e8, 0.25, RHO, 0.5, 0.3) + &material("steel", 2e11, 0.3, 7800.0, 0.5, 0.3);
    let text = format!(
        r#"
format_version = 1
name = "plate"
duration = 0.01
{extra}
[time_step]
dt = 2e-7
{materials}[[particles]]
{sphere}
radius = {R}
material = "media"
[[workpieces]]
name = "plate"
file = "plate.stl"
position = [-0.05, -0.05, 0.0]
material = "steel"
mode = "fixtured"
"#
    );
    Scene::from_toml(&text, "test", dir, &[]).unwrap_or_else(|e| panic!("{e}"))
}

fn accounted(scene: &Scene, threads: usize, steps: u64) -> Box<dyn Stepper> {
    let mut s = build_stepper(scene, build_world(scene).unwrap(), threads);
    s.record_surfaces(true);
    s.step_n(steps).unwrap();
    s
}

/// A sphere hits the plate normally at v = 1 m/s without gravity. The impact energy is 1/2 m v^2 taken
/// at the first contact step, where the free flight has left v exact (1e-9: round-off). The damped Hertz
/// law with the attractive end of contact rebounds at exactly e (tests/impact.rs), so the contact
/// dissipates 1/2 m v^2 (1 - e^2) and its impulse is m v (1 + e); 1 % covers the rectangle rule at
/// t_c / 1800 (dt 2e-7 s against t_c ~ 3.6e-4 s). One impact, on one triangle.
#[test]
fn a_normal_impact_on_a_plate_gives_the_rigid_body_values() {
    let dir = tempfile::tempdir().unwrap();
    let (v, e, m) = (1.0, 0.5, sphere_mass());
    let scene = plate_scene(dir.path(), 1, &format!("position = [0.013, -0.021, {}]\nvelocity = [0.0, 0.0, -{v}]", R + 1e-4), "gravity = [0.0, 0.0, 0.0]");
    let s = accounted(&scene, 1, 5000);
    let p = s.world().particles.vel[0];
    assert!(p.z > 0.0 && (p.z / v - e).abs() < 1e-3, "rebound {p}");
    let acc = s.surfaces().unwrap();
    let t = acc.wall_total(0);
    assert_eq!(t.impacts, 1);
    assert!(rel(t.impact_energy, 0.5 * m * v * v) < 1e-9, "impact energy {} against {}", t.impact_energy, 0.5 * m * v * v);
    assert!(rel(t.dissipated_normal_work, 0.5 * m * v * v * (1.0 - e * e)) < 0.01, "dissipated {}", t.dissipated_normal_work);
    assert!(rel(t.normal_impulse, m * v * (1.0 + e)) < 0.01, "impulse {}", t.normal_impulse);
    assert_eq!(t.sliding_work, 0.0, "a normal impact does not slide");
    assert_eq!(acc.walls[0].iter().filter(|c| c.impacts > 0).count(), 1);
    assert!((acc.seconds - 5000.0 * 2e-7).abs() < 1e-15);
}

/// A sphere launched sliding at v0 without spin on the plate under gravity: Coulomb friction mu m g
/// brakes it until it rolls at 5 v0 / 7, dissipating 1/2 m v0^2 - 1/2 (7/5) m (5 v0/7)^2 = m v0^2 / 7
/// (docs/physics.md's sliding-to-rolling solution). All of it is sliding work: 1 % (the tangential spring's
/// stored energy and the time the contact first sticks are far below it).
#[test]
fn sliding_into_rolling_dissipates_the_rigid_body_energy_as_sliding_work() {
    let dir = tempfile::tempdir().unwrap();
    let (v0, m, g) = (0.4, sphere_mass(), 9.81);
    // rest at the static Hertz overlap, so the start rings little
    let e_star = 1.0 / ((1.0 - 0.25f64.powi(2)) / 1e8 + (1.0 - 0.3f64.powi(2)) / 2e11);
    let d0 = (m * g / (4.0 / 3.0 * e_star * R.sqrt())).powf(2.0 / 3.0);
    // along x at y = -0.03 from x = 0: inside one triangle of the two (the diagonal is y = x)
    let scene = plate_scene(dir.path(), 1, &format!("position = [0.0, -0.03, {}]\nvelocity = [{v0}, 0.0, 0.0]", R - d0), "");
    let t_roll = 2.0 * v0 / (7.0 * 0.3 * g);
    let s = accounted(&scene, 1, ((1.5 * t_roll) / 2e-7) as u64);
    let w = s.surfaces().unwrap().wall_total(0).sliding_work;
    let want = m * v0 * v0 / 7.0;
    assert!(rel(w, want) < 0.01, "sliding work {w} against m v0^2 / 7 = {want}");
    let v = s.world().particles.vel[0];
    assert!(rel(v.x, 5.0 * v0 / 7.0) < 0.01, "rolling speed {v}");
}

/// The same impacts (one normal, one oblique with sliding) on the plate as 2 triangles and as 200: the
/// contacts lie inside a face of either, so the totals agree to round-off (1e-9).
#[test]
fn two_or_two_hundred_triangles_give_the_same_totals() {
    let run = |cells: usize| {
        let dir = tempfile::tempdir().unwrap();
        let sphere = format!("position = [0.0131, -0.0217, {}]\nvelocity = [0.6, 0.2, -1.0]\nangular_velocity = [30.0, 0.0, 0.0]", R + 1e-4);
        let scene = plate_scene(dir.path(), cells, &sphere, "gravity = [0.0, 0.0, 0.0]");
        let s = accounted(&scene, 1, 5000);
        (s.surfaces().unwrap().wall_total(0), s.surfaces().unwrap().walls[0].len())
    };
    let ((a, na), (b, nb)) = (run(1), run(10));
    assert_eq!((na, nb), (2, 200));
    assert_eq!(a.impacts, 1);
    assert_eq!(a.impacts, b.impacts);
    assert!(a.sliding_work > 0.0, "the oblique impact slides");
    for (x, y, what) in [
        (a.impact_energy, b.impact_energy, "impact energy"),
        (a.normal_impulse, b.normal_impulse, "impulse"),
        (a.dissipated_normal_work, b.dissipated_normal_work, "dissipated"),
        (a.sliding_work, b.sliding_work, "sliding work"),
        (a.max_normal_force, b.max_normal_force, "max force"),
    ] {
        assert!(rel(x, y) < 1e-9, "{what}: {x} with 2 triangles, {y} with 200");
    }
}

/// Media poured on a fixtured ring in a box: the totals, per triangle, are bit for bit the same on 1 and
/// 2 threads (chunk events are added in chunk order), and turning the accounting on changes no
/// trajectory.
#[test]
fn accounting_repeats_for_any_thread_count_and_changes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    parts::write_stl(&dir.path().join("ring.stl"), &parts::ring(0.02, 0.035, 0.012, 32)).unwrap();
    let text = r#"
format_version = 1
name = "ring bed"
duration = 0.05
[[materials]]
name = "media"
young_modulus = 5e7
poisson_ratio = 0.25
density = 2500.0
restitution = 0.5
friction = 0.4
[[materials]]
name = "steel"
young_modulus = 2e11
poisson_ratio = 0.3
density = 7800.0
restitution = 0.5
friction = 0.3
wear_coefficient = 1e-4
hardness = 2e9
[[walls]]
type = "box_mesh"
min = [-0.1, -0.1, 0.0]
max = [0.1, 0.1, 0.3]
material = "steel"
[fill]
count = 1500
material = "media"
radius = 0.004
region = { type = "box", min = [-0.1, -0.1, 0.0], max = [0.1, 0.1, 0.12] }
[[workpieces]]
name = "ring"
file = "ring.stl"
position = [0.0, 0.0, 0.04]
orientation_deg = [90.0, 0.0, 0.0]
material = "steel"
mode = "fixtured"
"#;
    let scene = Scene::from_toml(text, "test", dir.path(), &[]).unwrap_or_else(|e| panic!("{e}"));
    assert!(scene.output.surfaces, "on by default with a workpiece");
    let run = |threads: usize, account: bool| {
        let mut s = build_stepper(&scene, build_world(&scene).unwrap(), threads);
        s.record_surfaces(account);
        s.step_n(12000).unwrap();
        let acc = s.surfaces().cloned();
        (s.world().particles.pos.clone(), acc)
    };
    let (pos1, acc1) = run(1, true);
    let (pos2, acc2) = run(2, true);
    let (pos_off, acc_off) = run(2, false);
    let (acc1, acc2) = (acc1.unwrap(), acc2.unwrap());
    assert!(acc_off.is_none());
    assert_eq!(pos1, pos2);
    assert_eq!(pos1, pos_off, "accounting changed a trajectory");
    assert_eq!(acc1, acc2, "the totals differ between 1 and 2 threads");
    let ring = acc1.wall_total(1);
    assert!(ring.impacts > 20 && ring.impact_energy > 0.0 && ring.sliding_work > 0.0, "{ring:?}");
    let floor = acc1.wall_total(0);
    assert!(floor.impacts > ring.impacts, "the box takes most of the pour: {floor:?} against {ring:?}");
    let infos = scene.surface_infos();
    let summary = vibrobowl::surface::SurfaceSummary::of(&infos[1], &acc1.walls[1], acc1.seconds);
    assert_eq!(summary.name, "ring");
    assert!(summary.wear_volume_m3.unwrap() > 0.0);
    // the material's wear model reads its own total: Archard's k/H times the load x slip, or with impact
    // wear the normal impact energy over eps (the same accounts)
    // (the summary sums the cells itself: the same sum to round-off)
    let close = |a: Option<f64>, b: f64| a.is_some_and(|a| (a - b).abs() <= 1e-12 * b.abs());
    assert!(close(summary.wear_volume_m3, 1e-4 / 2e9 * ring.load_sliding_distance), "{:?}", summary.wear_volume_m3);
    let impact = scene
        .edited(|raw| {
            let steel = &mut raw.materials[1];
            (steel.wear_coefficient, steel.hardness, steel.impact_wear_energy) = (None, None, Some(1e9));
            Ok(())
        })
        .unwrap();
    let info = &impact.surface_infos()[1];
    assert_eq!(info.wear, Some(vibrobowl::surface::WearModel::ImpactDeformation { energy_per_volume_j_m3: 1e9 }));
    let by_impact = vibrobowl::surface::SurfaceSummary::of(info, &acc1.walls[1], acc1.seconds);
    assert!(close(by_impact.wear_volume_m3, ring.impact_energy / 1e9), "{:?}", by_impact.wear_volume_m3);
    assert!(summary.energy_per_area_cov.unwrap() > 0.0 && summary.low_intensity_area_fraction.unwrap() < 1.0);
}

/// Parts that would start inside a wall or another part, and the modes this build has not, are refused
/// by name before anything runs.
#[test]
fn misplaced_parts_and_unknown_modes_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    parts::write_stl(&dir.path().join("bar.stl"), &parts::closed_box(DVec3::ZERO, DVec3::new(0.05, 0.01, 0.01))).unwrap();
    let base = |parts: &str| {
        format!(
            r#"
format_version = 1
duration = 0.1
[[materials]]
name = "m"
young_modulus = 1e8
poisson_ratio = 0.25
density = 2500.0
restitution = 0.5
friction = 0.3
[[walls]]
type = "bowl"
inner_radius = 0.1
outer_radius = 0.2
floor_z = 0.0
material = "m"
[[particles]]
position = [0.15, 0.0, 0.05]
radius = 0.004
material = "m"
{parts}
"#
        )
    };
    let part = |name: &str, pos: [f64; 3], mode: &str| {
        format!("[[workpieces]]\nname = \"{name}\"\nfile = \"bar.stl\"\nposition = {pos:?}\nmaterial = \"m\"\nmode = \"{mode}\"\n")
    };
    let err = |text: String| Scene::from_toml(&text, "t", dir.path(), &[]).err().map(|e| e.to_string()).unwrap_or_default();
    assert!(Scene::from_toml(&base(&part("bar", [0.13, 0.0, 0.03], "fixtured")), "t", dir.path(), &[]).is_ok());
    let e = err(base(&part("bar", [0.13, 0.0, -0.01], "fixtured")));
    assert!(e.contains("`bar` overlaps wall_0"), "{e}");
    let e = err(base(&(part("a", [0.13, 0.0, 0.03], "fixtured") + &part("b", [0.14, 0.005, 0.035], "fixtured"))));
    assert!(e.contains("`b` and `a` overlap"), "{e}");
    let e = err(base(&part("bar", [0.13, 0.0, 0.03], "glued")));
    assert!(e.contains("workpieces[0].mode") && e.contains("unknown mode"), "{e}");
    let e = err(base(&(part("a", [0.13, 0.0, 0.03], "fixtured") + &part("a", [0.13, 0.05, 0.03], "fixtured"))));
    assert!(e.contains("another surface has this name"), "{e}");
}

/// A closed cube as a free part in `dir`, with a plane floor and one far sphere (a scene needs media).
fn cube_scene(dir: &Path, side: f64, centre: [f64; 3], gravity: &str, sphere: &str) -> Scene {
    parts::write_stl(&dir.join("cube.stl"), &parts::closed_box(DVec3::splat(-side / 2.0), DVec3::splat(side / 2.0))).unwrap();
    let materials = material("media", 1e8, 0.25, RHO, 0.5, 0.3) + &material("steel", 1e8, 0.3, 7800.0, 0.3, 0.3);
    let text = format!(
        r#"
format_version = 1
duration = 1.0
{gravity}
[time_step]
dt = 2e-6
{materials}[[walls]]
type = "plane"
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
material = "steel"
[[particles]]
{sphere}
radius = {R}
material = "media"
[[workpieces]]
name = "cube"
file = "cube.stl"
position = {centre:?}
material = "steel"
mode = "free"
"#
    );
    Scene::from_toml(&text, "test", dir, &[]).unwrap_or_else(|e| panic!("{e}"))
}

/// A free cube's mass and inertia are those of a cube (rho a^3, rho a^5 / 6 about any axis through its
/// centre; 1e-6: STL stores f32 coordinates, 6e-8 relative each, a^5 five times that); dropped on a plane it comes to rest with its corners' contact forces summing
/// to its weight (1e-3: the remaining ring-down of the contact after 0.4 s of damping).
#[test]
fn a_free_part_settles_with_its_weight_on_its_corners() {
    let dir = tempfile::tempdir().unwrap();
    let a = 0.03;
    let scene = cube_scene(dir.path(), a, [0.0, 0.0, a / 2.0 + 0.002], "", "position = [0.3, 0.3, 0.005]");
    let b = &scene.bodies[0];
    let m = 7800.0 * a.powi(3);
    assert!(rel(b.mass, m) < 1e-6, "{} against {m}", b.mass);
    assert!(rel(b.inertia.x_axis.x, m * a * a / 6.0) < 1e-6 && rel(b.inertia.z_axis.z, m * a * a / 6.0) < 1e-6);
    let mut s = build_stepper(&scene, build_world(&scene).unwrap(), 1);
    s.step_n(200_000).unwrap();
    let body = &s.world().bodies[0];
    let weight = m * 9.81;
    assert!(body.velocity.length() < 1e-4, "still moving: {}", body.velocity);
    assert!((body.wall_contact_force.z / weight - 1.0).abs() < 1e-3, "corner forces {} against the weight {weight}", body.wall_contact_force);
    assert!(body.wall_contact_force.truncate().length() < 1e-3 * weight);
    // the plane carries it and the resting sphere: its reaction is their weight, downwards
    let carried = weight + sphere_mass() * 9.81;
    assert!((s.world().walls[0].state.reaction_force.z / -carried - 1.0).abs() < 1e-3, "{}", s.world().walls[0].state.reaction_force);
}

/// A sphere strikes a free cube off its centre without gravity: the impact sets the cube moving and
/// spinning, and the total linear momentum and the angular momentum about the origin (sphere orbit and
/// spin plus the cube's) stay as they were: the forces are equal and opposite and act at the same point.
/// A cube's inertia is isotropic, so its free rotation has no gyroscopic error: 1e-9 of the sphere's
/// momentum (round-off over the steps).
#[test]
fn a_struck_free_part_conserves_momentum() {
    let dir = tempfile::tempdir().unwrap();
    let a = 0.03;
    let sphere = "position = [-0.03, 0.008, 0.1]\nvelocity = [2.0, 0.0, 0.0]\nangular_velocity = [0.0, 0.0, 50.0]";
    let scene = cube_scene(dir.path(), a, [0.0, 0.0, 0.1], "gravity = [0.0, 0.0, 0.0]", sphere);
    let mut s = build_stepper(&scene, build_world(&scene).unwrap(), 1);
    let momenta = |s: &dyn Stepper| {
        let w = s.world();
        let (p, l) = w.bodies[0].momenta();
        (p + w.particles.momentum(), l + w.particles.angular_momentum())
    };
    let (p0, l0) = momenta(s.as_ref());
    s.step_n(10_000).unwrap();
    let (p1, l1) = momenta(s.as_ref());
    let body = &s.world().bodies[0];
    assert!(body.velocity.x > 0.01 && body.angular_velocity.length() > 0.1, "the impact moved the cube: {body:?}");
    let scale = p0.length();
    assert!((p1 - p0).length() < 1e-9 * scale, "linear momentum {p0} -> {p1}");
    assert!((l1 - l0).length() < 1e-9 * scale * 0.1, "angular momentum {l0} -> {l1}");
}

/// A free part needs a closed surface (its mass comes from the volume): an open one is refused with the
/// number of open edges.
#[test]
fn an_open_free_part_is_refused_with_its_open_edges() {
    let dir = tempfile::tempdir().unwrap();
    parts::write_stl(&dir.path().join("cube.stl"), &parts::plate(0.03, 0.03, 2, 2)).unwrap();
    let scene = |mode: &str| {
        format!(
            "format_version = 1\nduration = 1.0\n[[materials]]\nname = \"m\"\nyoung_modulus = 1e8\npoisson_ratio = 0.25\ndensity = 2500.0\nrestitution = 0.5\nfriction = 0.3\n[[particles]]\nposition = [0.3, 0.0, 0.0]\nradius = 0.005\nmaterial = \"m\"\n[[workpieces]]\nname = \"p\"\nfile = \"cube.stl\"\nmaterial = \"m\"\nmode = \"{mode}\"\n"
        )
    };
    let e = Scene::from_toml(&scene("free"), "t", dir.path(), &[]).err().map(|e| e.to_string()).unwrap_or_default();
    assert!(e.contains("8 open edges") && e.contains("closed"), "{e}");
    assert!(Scene::from_toml(&scene("fixtured"), "t", dir.path(), &[]).is_ok());
}

/// A free part dropped in after the settle (`placement = "after_settle"`), its lower half in the settled
/// layer of media (600 spheres of 8 mm on a 0.2 m square floor): while the media settle it is out of reach (the settled bed is the one the scene without the part gives, sphere for sphere); then it
/// drops in at its pose, the media it overlaps are taken out (and counted), and the spin runs.
#[test]
fn a_part_dropped_in_after_the_settle_takes_out_the_media_it_overlaps() {
    let dir = tempfile::tempdir().unwrap();
    parts::write_stl(&dir.path().join("cube.stl"), &parts::closed_box(DVec3::splat(-0.015), DVec3::splat(0.015))).unwrap();
    let base = r#"
format_version = 1
name = "drop"
duration = 0.1
[[materials]]
name = "media"
young_modulus = 5e7
poisson_ratio = 0.25
density = 2500.0
restitution = 0.5
friction = 0.4
[[materials]]
name = "steel"
young_modulus = 5e7
poisson_ratio = 0.3
density = 7800.0
restitution = 0.5
friction = 0.3
[[walls]]
type = "box_mesh"
min = [-0.1, -0.1, 0.0]
max = [0.1, 0.1, 0.3]
material = "steel"
[fill]
count = 600
material = "media"
radius = 0.004
region = { type = "box", min = [-0.1, -0.1, 0.0], max = [0.1, 0.1, 0.06] }
settle_time = 0.3
"#;
    let part = "[[workpieces]]\nname = \"cube\"\nfile = \"cube.stl\"\nposition = [0.0, 0.0, 0.02]\nmaterial = \"steel\"\nmode = \"free\"\nplacement = \"after_settle\"\n";
    let run = |text: &str, out: &str| {
        let scene = Scene::from_toml(text, "test", dir.path(), &[]).unwrap_or_else(|e| panic!("{e}"));
        let summary = vibrobowl::runner::run_headless(&scene, &vibrobowl::runner::RunOptions::new(dir.path().join(out))).unwrap();
        let settled: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.path().join(out).join("settled.json")).unwrap()).unwrap();
        (summary, settled["particles"].clone())
    };
    let (plain, bed) = run(base, "plain");
    let (dropped, bed_with_part) = run(&format!("{base}{part}"), "dropped");
    assert_eq!(bed, bed_with_part, "the waiting part changed the settle");
    assert_eq!(plain.media_removed_for_parts, 0);
    let removed = dropped.media_removed_for_parts;
    assert!(removed > 5 && removed < 100, "{removed} media taken out for a 30 mm cube reaching into a layer of 8 mm media");
    assert_eq!(dropped.particles, 600 - removed);
    assert_eq!(dropped.status, "completed");
    // it falls into the hole it left and onto the bed below
    let ts = std::fs::read_to_string(dir.path().join("dropped/timeseries.csv")).unwrap();
    let header: Vec<&str> = ts.lines().next().unwrap().split(',').collect();
    let z = header.iter().position(|h| *h == "cube_z").unwrap();
    let last: f64 = ts.lines().last().unwrap().split(',').nth(z).unwrap().parse().unwrap();
    assert!(last < 0.02 - 1e-3, "the part did not fall: z = {last}");
    let cube = dropped.surfaces.iter().find(|s| s.name == "cube").unwrap();
    assert!(cube.impacts > 0, "the media did not touch the dropped part: {cube:?}");
}

/// The accounts close a sphere's energy balance: a sphere thrown with backspin at the plate under gravity
/// bounces, slides and rolls; what its mechanical energy (kinetic, rotational, potential, and the contact's
/// elastic energy at the end) lost is what the plate's accounts took, normal damping plus the tangential
/// force's work. 1 %: the discrete work (forces against the half-step velocity, t_c / 1800 a step) and the
/// tangential spring's energy left at the end are far below it.
#[test]
fn the_accounts_close_a_bouncing_spheres_energy_balance() {
    let dir = tempfile::tempdir().unwrap();
    let scene = plate_scene(dir.path(), 4, "position = [-0.03, -0.03, 0.01]\nvelocity = [0.6, 0.1, -0.3]\nangular_velocity = [0.0, -80.0, 0.0]", "");
    let energy = |s: &dyn Stepper| {
        let p = &s.world().particles;
        let (t, r) = p.kinetic_energy();
        t + r + p.potential_energy(s.world().gravity) + s.contact_elastic_energy()
    };
    let mut s = build_stepper(&scene, build_world(&scene).unwrap(), 1);
    s.record_surfaces(true);
    let e0 = energy(s.as_ref());
    s.step_n(600_000).unwrap();
    let lost = e0 - energy(s.as_ref());
    let t = s.surfaces().unwrap().wall_total(0);
    // thrown with backspin it bounces several times and slides far: each part of the balance is a good share
    // of it (measured: normal 39 %, tangential 61 %, of it sliding 51 %), so leaving one out fails
    assert!(t.impacts >= 3 && t.sliding_work > 0.2 * lost && t.dissipated_normal_work > 0.2 * lost, "it should bounce and slide: {t:?}");
    let taken = t.dissipated_normal_work + t.tangential_work;
    assert!(lost > 0.0 && rel(taken, lost) < 0.01, "lost {lost} J, accounted {taken} J ({t:?})");
}

/// The energy balance of the small bowl with a fixtured part through the start of the spin: the drive's
/// work and the support dampers' equal the change of the media's and the container's kinetic and
/// potential energy, the springs' and the contacts' elastic energy, and what every contact takes (the
/// walls' and the part's dissipated and tangential work, the media-media contacts' damping and tangential
/// work): within 1 % of the drive's work and 10 % of the contacts' share (the discrete contact work,
/// forces against half-step velocities, and the drive's trapezoidal sum are well inside both).
#[test]
fn the_small_bowl_with_a_part_balances_its_energy() {
    let presets = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets");
    let text = std::fs::read_to_string(presets.join("bowl-small.toml")).unwrap()
        + "\n[[workpieces]]\nname = \"ring\"\nfile = \"../assets/ring.stl\"\nposition = [0.2, 0.004, 0.024]\norientation_deg = [90.0, 0.0, 0.0]\nmaterial = \"bowl\"\nmode = \"fixtured\"\n";
    let scene = Scene::from_toml(&text, "test", &presets, &[]).unwrap_or_else(|e| panic!("{e}"));
    let mut s = build_stepper(&scene, build_world(&scene).unwrap(), 2);
    s.step_n(20_000).unwrap();
    let t = s.world().time;
    s.machine_mut().start_spin(t);
    s.record_surfaces(true);
    let state = |s: &dyn Stepper| {
        let w = s.world();
        let (kt, kr) = w.particles.kinetic_energy();
        let c = w.machine.container().unwrap();
        let energy = kt + kr + w.particles.potential_energy(w.gravity) + c.kinetic_energy() - c.mass * w.gravity.dot(c.position)
            + c.spring_energy()
            + s.contact_elastic_energy();
        (energy, c.drive_work, c.damper_work)
    };
    let (e0, drive0, damper0) = state(s.as_ref());
    s.step_n(20_000).unwrap();
    let (e1, drive1, damper1) = state(s.as_ref());
    let acc = s.surfaces().unwrap();
    let walls: f64 = (0..s.world().walls.len()).map(|w| acc.wall_total(w)).map(|c| c.dissipated_normal_work + c.tangential_work).sum();
    let (drive, damper) = (drive1 - drive0, damper1 - damper0);
    let taken = e1 - e0 + walls + acc.media_contact_work;
    assert!(drive > 1.0 && acc.wall_total(1).impacts > 0, "drive {drive} J, ring {:?}", acc.wall_total(1));
    // the contacts take under 1 % of the drive's work here, so the residual is held to a tenth of theirs
    // too: a term left out (the walls' 0.024 J, the media's 0.010 J) fails (measured residual ~5e-4 J)
    let residual = ((drive + damper) - taken).abs();
    assert!(
        residual < 0.01 * drive && residual < 0.1 * (walls + acc.media_contact_work),
        "drive {drive} + dampers {damper} against the energy change {} + walls {walls} + media {}",
        e1 - e0,
        acc.media_contact_work
    );
}
