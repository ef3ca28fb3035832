//! Many-particle checks: a dense bed settles and stays at rest; the grid finds exactly the brute-force
//! pairs; results do not depend on the thread count.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

mod common;
use common::*;
use glam::DVec3;
use proptest::prelude::*;
use vibrobowl::neighbour::{NeighbourList, brute};

fn bed(n: usize, extra: &str) -> String {
    format!(
        "format_version = 1\nseed = 7\nduration = 0.1\n{extra}\n{}{}\
         [[walls]]\ntype = \"box_mesh\"\nmin = [-0.05, -0.05, 0]\nmax = [0.05, 0.05, 0.3]\nmaterial = \"wall\"\n\
         [fill]\ncount = {n}\nmaterial = \"m\"\nradius_min = 0.004\nradius_max = 0.005\n\
         region = {{ type = \"box\", min = [-0.05, -0.05, 0], max = [0.05, 0.05, 0.3] }}\narrangement = \"lattice\"\n\
         settle_time = 1.0\nsettle_rms_speed = 1e-3\n",
        material("m", 5e7, 0.3, 2500.0, 0.5, 0.35),
        material("wall", 5e7, 0.3, 2500.0, 0.5, 0.35),
    )
}

/// A 300-sphere polydisperse bed (e = 0.1) settles in a box for 1 s; then, over 10^4 more steps, there is
/// no energy creep. Without rolling resistance a few spheres keep rolling on the surface for ever (that is
/// physical), so the bed is not still; what must hold is that energy only goes down: the total mechanical
/// energy (kinetic + rotational + gravitational) is at no sample (every 100 steps) higher than where it
/// started, within 1e-9 J (about the elastic energy stored in a bed of such contacts, which our sum leaves
/// out). The kinetic energy alone is no invariant: a rattler that falls off a sphere turns potential
/// energy into motion, several times the resting bed's kinetic energy (an earlier bound of 5 % on it
/// failed for round-off changes of the wall contact's overlap, 1e-15 relative). A leaking history spring
/// or an unstable contact grows energy without bound and fails this by orders of magnitude.
#[test]
fn dense_bed_settles_and_stays_at_rest() {
    let sc = scene(&bed(300, "").replace("restitution = 0.5", "restitution = 0.1"));
    let mut s = stepper(&sc, 1);
    vibrobowl::runner::settle(&sc, s.as_mut(), &mut |_| Ok(())).unwrap().unwrap();
    let energy = |s: &dyn vibrobowl::step::Stepper| {
        let p = &s.world().particles;
        let (t, r) = p.kinetic_energy();
        t + r + p.potential_energy(s.world().gravity)
    };
    let e0 = energy(s.as_ref());
    let mut e_max = f64::NEG_INFINITY;
    for _ in 0..100 {
        s.step_n(100).unwrap();
        e_max = e_max.max(energy(s.as_ref()));
    }
    let p = &s.world().particles;
    let rms = (2.0 * p.kinetic_energy().0 / p.total_mass()).sqrt();
    assert!(e_max <= e0 + 1e-9, "mechanical energy crept up within the window: {e0} -> max {e_max}");
    assert!(rms < 2e-3, "the bed is not at rest: rms speed {rms} m/s");
    // the bed is dense: most spheres touch others (a loose pile of isolated spheres would pass the above)
    assert!(s.stats().contacts > 300, "only {} contacts", s.stats().contacts);
}

/// The same bed with EPSD rolling resistance (e = 0.5), settled, only loses energy and comes to rest: over
/// 10^4 steps its mechanical energy, the contacts' normal elastic energy included (a soft bed relaxing
/// turns that into motion), never rises above where it started (1e-9 J, the tangential and rolling
/// springs' energy, left out), and its kinetic energy, spin included, ends below 1e-9 J. Before EPSD resisted twisting, lone spheres on the floor kept
/// spinning about its normal: 4.65e-7 J of spin held for ever in docs/epsd-bed.toml (a 400-sphere bed).
#[test]
fn a_settled_epsd_bed_only_loses_energy_and_comes_to_rest() {
    let text = bed(400, "[contact]\nrolling = \"epsd\"").replace("friction = 0.35\n", "friction = 0.35\nrolling_friction = 0.02\n");
    let sc = scene(&text.replace("settle_rms_speed = 1e-3", "settle_rms_speed = 1e-4"));
    let mut s = stepper(&sc, 1);
    vibrobowl::runner::settle(&sc, s.as_mut(), &mut |_| Ok(())).unwrap().unwrap();
    let energy = |s: &dyn vibrobowl::step::Stepper| {
        let p = &s.world().particles;
        let (t, r) = p.kinetic_energy();
        t + r + p.potential_energy(s.world().gravity) + s.contact_elastic_energy()
    };
    let e0 = energy(s.as_ref());
    let mut e_max = f64::NEG_INFINITY;
    for _ in 0..100 {
        s.step_n(100).unwrap();
        e_max = e_max.max(energy(s.as_ref()));
    }
    assert!(e_max <= e0 + 1e-9, "mechanical energy crept up: {e0} -> max {e_max}");
    let (t, r) = s.world().particles.kinetic_energy();
    assert!(t + r < 1e-9, "the bed is not at rest: kinetic {t:.3e} J, rotational {r:.3e} J");
}

/// Same scene, same seed: 1, 2 and 3 threads give bit-identical states (fixed-order reductions, see
/// src/step/). Shaken so that contacts, sliding and neighbour rebuilds all happen; a small bed (the pair
/// loop by colours) and a wide one (by domains, see `run_domains` in src/step/pass.rs).
#[test]
fn results_do_not_depend_on_the_thread_count() {
    for (n, half_width) in [(300, "0.05"), (3000, "0.15")] {
        let shaken =
            bed(n, "").replace("-0.05, -0.05", &format!("-{half_width}, -{half_width}")).replace("0.05, 0.05", &format!("{half_width}, {half_width}")).replace(
                "material = \"wall\"\n\n[fill]",
                "material = \"wall\"\nmotion = { type = \"sine\", amplitude = [0.0, 0.0, 0.002], omega = 146.9 }\n[fill]",
            );
        let sc = scene(&shaken.replace("settle_time = 1.0", "settle_time = 0.05"));
        let run = |threads| {
            let mut s = stepper(&sc, threads);
            vibrobowl::runner::settle(&sc, s.as_mut(), &mut |_| Ok(())).unwrap();
            s.step_n(3000).unwrap();
            assert!(s.neighbour_builds() > 2);
            s.world().clone()
        };
        let a = run(1);
        assert_eq!(a.particles.len(), n);
        for threads in [2, 3] {
            let b = run(threads);
            assert_eq!(a.particles.id, b.particles.id, "N = {n}, {threads} threads");
            assert_eq!(a.particles.pos, b.particles.pos, "N = {n}, {threads} threads");
            assert_eq!(a.particles.vel, b.particles.vel);
            assert_eq!(a.particles.omega, b.particles.omega);
            assert_eq!(a.walls[0].state.reaction_force, b.walls[0].state.reaction_force);
        }
    }
}

/// A batch of steps (whose passes fuse one step's closing half kick with the next step's opening kick and
/// drift) gives bit for bit the state of the same steps taken one at a time (unfused).
#[test]
fn a_batch_of_steps_equals_single_steps() {
    let sc = scene(&bed(200, ""));
    for threads in [1, 2] {
        let (mut a, mut b) = (stepper(&sc, threads), stepper(&sc, threads));
        a.step_n(2000).unwrap();
        for _ in 0..2000 {
            b.step_n(1).unwrap();
        }
        let (pa, pb) = (&a.world().particles, &b.world().particles);
        assert!(a.neighbour_builds() > 2, "the run should cross neighbour rebuilds: {}", a.neighbour_builds());
        assert_eq!(pa.id, pb.id);
        assert_eq!(pa.pos, pb.pos, "{threads} threads");
        assert_eq!(pa.vel, pb.vel);
        assert_eq!(pa.omega, pb.omega);
        assert_eq!(a.world().walls[0].state.reaction_force, b.world().walls[0].state.reaction_force);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    /// For random polydisperse packings (radii spread 1:5, some particles far away so the grid is
    /// stretched) the cell grid lists exactly the pairs within r_i + r_j + skin that brute force finds.
    #[test]
    fn grid_pairs_equal_brute_force(
        pts in prop::collection::vec((-0.1f64..0.1, -0.1f64..0.1, -0.1f64..0.1, 0.002f64..0.01), 2..300),
        skin in 0.0f64..0.004,
        far in prop::option::of(1.0f64..50.0),
    ) {
        let mut pos: Vec<DVec3> = pts.iter().map(|p| DVec3::new(p.0, p.1, p.2)).collect();
        let radius: Vec<f64> = pts.iter().map(|p| p.3).collect();
        if let Some(f) = far { pos[0] = DVec3::splat(f); }
        let rmax = radius.iter().cloned().fold(0.0, f64::max);
        let mut nl = NeighbourList::new(skin);
        let order: Vec<u32> = nl.cell_order(&pos, rmax).to_vec();
        let sorted_pos: Vec<DVec3> = order.iter().map(|&o| pos[o as usize]).collect();
        let sorted_r: Vec<f64> = order.iter().map(|&o| radius[o as usize]).collect();
        nl.build_sorted(&sorted_pos, &sorted_r, 16, None);
        let mut got: Vec<(u32, u32)> = nl
            .pairs()
            .map(|(i, j)| {
                let (a, b) = (order[i], order[j]);
                (a.min(b), a.max(b))
            })
            .collect();
        got.sort();
        let want = brute::pairs_within(&pos, &radius, skin);
        prop_assert_eq!(got, want);
        // the chunks cover the rows in order, and a chunk's rows reach no farther than its window (chunks
        // of one colour then write disjoint particles, which the parallel pair loop relies on)
        let chunks = nl.chunk_start.len() - 1;
        prop_assert_eq!(nl.chunk_start[0], 0);
        prop_assert_eq!(nl.chunk_start[chunks] as usize, pos.len());
        prop_assert!(nl.colours >= 1);
        for c in 0..chunks {
            let (lo, hi) = (nl.chunk_start[c] as usize, nl.chunk_start[c + 1] as usize);
            prop_assert!(lo < hi);
            let (w0, w1) = nl.chunk_window(c);
            prop_assert_eq!(w0, lo);
            if c + nl.colours < chunks {
                prop_assert!(w1 <= nl.chunk_start[c + nl.colours] as usize);
            }
            for p in nl.row_start[lo] as usize..nl.row_start[hi] as usize {
                prop_assert!((nl.pair_j[p] as usize) < w1, "pair {} of chunk {} reaches {} past its window end {}", p, c, nl.pair_j[p], w1);
            }
        }
    }
}
