//! The studies' quick forms, run through the command line as CI runs them, and their results asserted:
//! velocity Verlet's observed order near 2 on the smooth problems, and every stability case classified
//! as expected (a caught case within a bounded number of steps, with a named cause, never a NaN).
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use std::path::Path;
use std::process::Command;

fn vibrobowl() -> Command {
    Command::new(env!("CARGO_BIN_EXE_vibrobowl"))
}

fn csv(path: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(path).unwrap();
    assert!(!text.contains("NaN") && !text.to_lowercase().contains(",inf"), "{} holds a non-finite value", path.display());
    text.lines()
        .skip(1)
        .map(|l| {
            // the cause (last but one column of stability.csv) is quoted and may hold commas
            let mut cells = Vec::new();
            let mut cur = String::new();
            let mut quoted = false;
            for ch in l.chars() {
                match ch {
                    '"' => quoted = !quoted,
                    ',' if !quoted => cells.push(std::mem::take(&mut cur)),
                    c => cur.push(c),
                }
            }
            cells.push(cur);
            cells
        })
        .collect()
}

#[test]
fn convergence_quick_shows_second_order_for_velocity_verlet() {
    let out = tempfile::tempdir().unwrap();
    let o = vibrobowl().args(["study", "convergence", "--quick", "--out"]).arg(out.path()).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8(o.stdout).unwrap();
    for name in ["convergence.csv", "convergence.md"] {
        assert!(out.path().join(name).exists(), "{name} missing");
    }
    if cfg!(feature = "plots") {
        for name in ["convergence_dt.png", "convergence_wall.png"] {
            let bytes = std::fs::read(out.path().join(name)).unwrap();
            assert!(bytes.starts_with(b"\x89PNG"), "{name} is not a PNG");
        }
    }
    let order = |problem: &str, quantity: &str| -> f64 {
        let line = stdout
            .lines()
            .find(|l| l.starts_with(problem) && l.contains(&format!("{quantity}, velocity Verlet")))
            .unwrap_or_else(|| panic!("no order for {problem} {quantity}:\n{stdout}"));
        line.rsplit(' ').next().unwrap().parse().unwrap()
    };
    // elastic Hertz impacts are smooth: second order, within 0.25 (the fit spans a factor 4-8 in dt)
    for (p, q) in
        [("Chung & Ooi 1", "contact duration"), ("Chung & Ooi 1", "peak force"), ("Chung & Ooi 2", "contact duration"), ("Chung & Ooi 2", "peak force")]
    {
        let k = order(p, q);
        assert!((k - 2.0).abs() < 0.25, "{p} {q}: order {k}");
    }
    // the container: between first and second order (its damper force is taken from the half-step
    // velocity, a first-order term with a small coefficient; the full ladder measures 1.5)
    let k = order("empty container", "sway amplitude x");
    assert!(k > 1.2 && k < 2.3, "container order {k}");
    // the amplitude at T/400 (the auto dt's machine bound) agrees with the linear theory to 1 %
    let rows = csv(&out.path().join("convergence.csv"));
    let at400 = rows.iter().find(|r| r[0].starts_with("empty container") && r[2] == "velocity Verlet" && r[3] == "linear theory" && r[4] == "400").unwrap();
    assert!(at400[9].parse::<f64>().unwrap() < 1e-2, "{at400:?}");
    // the loaded bowl was run at the default dt and at a quarter of it, over seeds
    assert!(rows.iter().any(|r| r[0].starts_with("small loaded bowl") && r[3] == "dt/4 run"));
}

#[test]
fn stability_quick_classifies_every_case_as_expected() {
    let out = tempfile::tempdir().unwrap();
    let o = vibrobowl().args(["study", "stability", "--quick", "--out"]).arg(out.path()).output().unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&o.stderr));
    let rows = csv(&out.path().join("stability.csv"));
    assert!(rows.len() >= 24, "{} cases", rows.len());
    let (mut stable, mut caught) = (0, 0);
    for r in &rows {
        let (name, expected, outcome) = (&r[0], &r[2], &r[3]);
        match outcome.as_str() {
            "stable" => stable += 1,
            "caught" => {
                caught += 1;
                assert_eq!(expected, "stable or caught", "{name} was caught but should be stable");
                // the guards look every guard.check_every = 10 steps: caught within 100 of the start of
                // the blow-up at most, and named
                let step: u64 = r[10].parse().unwrap();
                assert!(step <= 100, "{name}: caught late, at step {step}");
                assert!(r[12].contains("guard") || r[12].contains("non-finite"), "{name}: cause {:?}", r[12]);
            }
            other => panic!("{name}: {other}: {}", r[12]),
        }
        if expected == "stable" {
            assert_eq!(outcome, "stable", "{name}");
        }
    }
    // the matrix covers both outcomes: dt far above the limit must be caught
    assert!(stable >= 20 && caught >= 1, "stable {stable}, caught {caught}");
    // columns: 8 max overlap, 14 energy balance error, 15 drive work [J], 16 energy change [M g d]
    let col = |name: &str, k: usize| -> f64 { rows.iter().find(|r| r[0] == name).unwrap_or_else(|| panic!("no case {name}"))[k].parse().unwrap() };
    // a driven case is measured over its spin: the operating points differ in what the drive did and
    // in the bed's largest overlap (they were identical, measured over the fill they share)
    let phases = ["phase angle 0 deg", "phase angle 90 deg", "phase angle 180 deg"];
    for (i, a) in phases.iter().enumerate() {
        for b in &phases[i + 1..] {
            assert!(col(a, 15) != col(b, 15) && col(a, 8) != col(b, 8), "{a} and {b} measure the same");
        }
    }
    assert!(col("shaft speed 3x", 15) > 2.0 * col("shaft speed 2x", 15), "the drive's work grows with its speed");
    // a stable driven case's energy balance closes: within 1 % of the drive's work (the remainder is the
    // tangential springs' stored energy, counted as dissipated, and the trapezoidal work sums' O(dt^2))
    for r in rows.iter().filter(|r| r[9] == "true" && r[3] == "stable") {
        let e: f64 = r[14].parse().unwrap();
        assert!(e.abs() < 1e-2, "{}: energy balance error {e}", r[0]);
    }
    // the settling bed loses what friction and rolling resistance take: the cases differ
    let frictions = ["friction 0", "friction 0.35", "friction 1", "friction 10"];
    for (i, a) in frictions.iter().enumerate() {
        for b in &frictions[i + 1..] {
            assert!(col(a, 16) != col(b, 16), "{a} and {b} measure the same");
        }
    }
    assert!(col("rolling resistance (EPSD, 0.1)", 16) != col("rolling resistance (CDT, 0.1)", 16));
    for needle in [
        "Young's modulus 1e5",
        "Young's modulus 2e11",
        "restitution 0,",
        "friction 10",
        "size ratio 1:5",
        "10 % overlapped",
        "phase angle 180",
        "shaft speed 2x",
        "shaft speed 3x",
        "restitution 0, driven",
        "friction 10, driven",
        "dt 1.1 x the limit",
        "dt 5 x the limit",
    ] {
        assert!(std::fs::read_to_string(out.path().join("stability.csv")).unwrap().contains(needle), "no case {needle}");
    }
}
