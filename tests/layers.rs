//! Imports run one way: each of the crate's modules may use only the modules below it in [`LAYERS`]
//! (docs/ARCHITECTURE.md, "Layers"). The engine (up to `step`) knows nothing of the runner, the sinks,
//! the GPU, the app or the command line; the sinks know nothing of the runner but what it hands them.
//!
//! Read from the source: every `crate::MODULE` path outside comments, per top-level module. A new module
//! must be placed in the list, or this test names it.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use std::collections::BTreeMap;
use std::path::Path;

/// The crate's modules, lowest first.
const LAYERS: &[&str] = &[
    "error",
    "integrate",
    "geometry",
    "neighbour",
    "surface",
    "contact",
    "machine",
    "world",
    "diagnostics",
    "io",
    "scene",
    "step",
    "gpu",
    "runner",
    "rerun_sink",
    "study",
    "sweep",
    "app",
];

/// Each top-level module and the other top-level modules its code names (`crate::NAME`).
fn uses() -> BTreeMap<String, BTreeMap<String, String>> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut out: BTreeMap<String, BTreeMap<String, String>> = BTreeMap::new();
    let mut stack = vec![src.clone()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
                continue;
            }
            if path.extension().is_none_or(|e| e != "rs") {
                continue;
            }
            let rel = path.strip_prefix(&src).unwrap();
            let module = rel.components().next().unwrap().as_os_str().to_string_lossy().trim_end_matches(".rs").to_string();
            if matches!(module.as_str(), "lib" | "main" | "cli") {
                continue;
            }
            let text = std::fs::read_to_string(&path).unwrap();
            for (n, line) in text.lines().enumerate() {
                let code = line.split("//").next().unwrap();
                for (at, _) in code.match_indices("crate::") {
                    let name: String = code[at + 7..].chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect();
                    if name != module {
                        out.entry(module.clone()).or_default().entry(name).or_insert_with(|| format!("{}:{}", rel.display(), n + 1));
                    }
                }
            }
        }
    }
    out
}

#[test]
fn every_module_uses_only_the_layers_below_it() {
    let rank = |m: &str| LAYERS.iter().position(|l| *l == m);
    let mut wrong = Vec::new();
    for (module, used) in uses() {
        let Some(mine) = rank(&module) else {
            wrong.push(format!("module `{module}` is not in LAYERS: place it there"));
            continue;
        };
        for (other, at) in used {
            match rank(&other) {
                Some(theirs) if theirs < mine => {}
                Some(_) => wrong.push(format!("`{module}` uses `{other}`, a layer above or beside it ({at})")),
                None => wrong.push(format!("`{module}` uses `{other}`, which is not in LAYERS ({at})")),
            }
        }
    }
    assert!(wrong.is_empty(), "imports that run the wrong way:\n{}", wrong.join("\n"));
}

/// The test reads what it claims to: the engine's step does use lower layers, and the source walk finds
/// every layer that has code.
#[test]
fn the_walk_sees_the_crate() {
    let u = uses();
    assert!(u["step"].contains_key("neighbour") && u["step"].contains_key("contact"), "{:?}", u["step"]);
    assert!(u["runner"].contains_key("step"));
    for m in ["runner", "scene", "step", "io", "world"] {
        assert!(u.contains_key(m), "no uses read from `{m}`");
    }
}
