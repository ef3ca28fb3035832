//! Imports run one way: each of the crate's modules may use only the modules below it in [`LAYERS`]
//! (docs/ARCHITECTURE.md, "Layers"). The engine (up to `step`) knows nothing of the runner, the sinks,
//! the GPU, the app or the command line; the sinks know nothing of the runner but what it hands them.
//!
//! Read from the source: every `crate::MODULE` path outside comments, per top-level module. A new module
//! must be placed in the list, or this test names it. The same holds inside each folder ([`SUBLAYERS`]:
//! a file may use only the files below it; `mod.rs`, the folder's face, may use them all), and for the
//! external crates of windows, GPUs and Rerun ([`HEAVY_CRATES`]), which only their own layers name.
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

/// The files (or sub-folders) of each folder, lowest first.
const SUBLAYERS: &[(&str, &[&str])] = &[
    ("app", &["render", "view"]),
    ("contact", &["material", "normal_hertz", "normal_linear", "normal_tabular", "rolling_cdt", "rolling_epsd", "tangential_coulomb", "tangential_history"]),
    ("geometry", &["plane", "bowl", "parts", "mesh", "wall"]),
    ("gpu", &["shader", "build", "machine", "mesh", "upload", "transfer", "stepper"]),
    ("integrate", &["rigid", "team"]),
    ("io", &["claim", "vtk"]),
    ("machine", &["support", "drive", "linear"]),
    ("neighbour", &["brute"]),
    ("runner", &["periods", "state", "checkpoint", "settle", "run", "sink", "snapshot", "outputs", "headless", "live", "bench"]),
    (
        "scene",
        &[
            "raw",
            "overrides",
            "materials",
            "fill_spec",
            "time_step",
            "fill",
            "build",
            "machine_spec",
            "operating",
            "reference",
            "resolved",
            "walls",
            "workpiece",
        ],
    ),
    ("step", &["build", "pairs", "pass", "rebuild", "stepper", "walls"]),
    ("study", &["plot", "impact", "convergence", "stability"]),
    ("sweep", &["slurm", "results"]),
    ("world", &["body"]),
];

/// External crates of windows, GPUs and Rerun, and the layers that may name them: the engine and every
/// other layer name none (the runner reaches the GPU through `gpu`).
const HEAVY_CRATES: &[(&str, &[&str])] = &[
    ("wgpu", &["gpu", "app"]),
    ("eframe", &["app"]),
    ("egui", &["app"]),
    ("egui_plot", &["app"]),
    ("egui_kittest", &[]),
    ("winit", &["app"]),
    ("rerun", &["rerun_sink", "app"]),
];

/// The code of a line: before any `//` comment.
fn code(line: &str) -> &str {
    line.split("//").next().unwrap()
}

/// The names that follow `prefix` in `code` where `prefix` starts a path (not inside another name).
fn paths_after<'a>(code: &'a str, prefix: &'a str) -> impl Iterator<Item = String> + 'a {
    code.match_indices(prefix)
        .filter_map(move |(at, _)| {
            let before = code[..at].chars().next_back();
            if before.is_some_and(|c| c.is_ascii_alphanumeric() || c == '_' || c == ':') {
                return None;
            }
            let rest = &code[at + prefix.len()..];
            let names: Vec<String> = match rest.strip_prefix('{') {
                Some(list) => list.split('}').next().unwrap().split(',').map(|n| n.trim().split("::").next().unwrap().to_string()).collect(),
                None => vec![rest.chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect()],
            };
            Some(names)
        })
        .flatten()
}

/// Every `.rs` file under `src/`: its path relative to `src/` and its text.
fn sources() -> Vec<(std::path::PathBuf, String)> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut out = Vec::new();
    let mut stack = vec![src.clone()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|e| e == "rs") {
                out.push((path.strip_prefix(&src).unwrap().to_path_buf(), std::fs::read_to_string(&path).unwrap()));
            }
        }
    }
    out.sort();
    out
}

/// The top-level module a source file belongs to.
fn top_module(rel: &Path) -> String {
    rel.components().next().unwrap().as_os_str().to_string_lossy().trim_end_matches(".rs").to_string()
}

/// Inside each folder: each file (or sub-folder) and the siblings its code names (`super::NAME` from a
/// file of the folder, `super::super::NAME` from one a folder deeper, `crate::FOLDER::NAME`).
fn sibling_uses() -> BTreeMap<(String, String), BTreeMap<String, String>> {
    let mut out: BTreeMap<(String, String), BTreeMap<String, String>> = BTreeMap::new();
    for (rel, text) in sources() {
        let parts: Vec<String> = rel.components().map(|c| c.as_os_str().to_string_lossy().into_owned()).collect();
        if parts.len() < 2 || parts[1..] == ["mod.rs".to_string()] {
            continue;
        }
        let (folder, child) = (parts[0].clone(), parts[1].trim_end_matches(".rs").to_string());
        let up = if parts.len() == 2 { "super::" } else { "super::super::" };
        let own = format!("crate::{folder}::");
        for (n, line) in text.lines().enumerate() {
            let code = code(line);
            for name in paths_after(code, up).chain(paths_after(code, &own)) {
                if name != child && !name.is_empty() {
                    out.entry((folder.clone(), child.clone())).or_default().entry(name).or_insert_with(|| format!("{}:{}", rel.display(), n + 1));
                }
            }
        }
    }
    out
}

#[test]
fn inside_each_folder_files_use_only_the_files_below_them() {
    let files = |folder: &str| -> Vec<String> {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("src").join(folder);
        let mut names: Vec<String> =
            std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().trim_end_matches(".rs").to_string()).collect();
        names.retain(|n| n != "mod");
        names.sort();
        names.dedup();
        names
    };
    let mut wrong = Vec::new();
    for (folder, order) in SUBLAYERS {
        for f in files(folder) {
            if !order.contains(&f.as_str()) {
                wrong.push(format!("`{folder}/{f}` is not in SUBLAYERS: place it there"));
            }
        }
    }
    // a folder with files beside its mod.rs
    let folders: Vec<String> = sources().iter().filter(|(r, _)| r.components().count() > 1 && !r.ends_with("mod.rs")).map(|(r, _)| top_module(r)).collect();
    for f in folders {
        if !SUBLAYERS.iter().any(|(s, _)| *s == f) {
            wrong.push(format!("folder `{f}` is not in SUBLAYERS: place it there"));
        }
    }
    for ((folder, child), used) in sibling_uses() {
        let Some((_, order)) = SUBLAYERS.iter().find(|(f, _)| *f == folder) else { continue };
        let Some(mine) = order.iter().position(|c| *c == child) else { continue };
        for (other, at) in used {
            if let Some(theirs) = order.iter().position(|c| *c == other)
                && theirs > mine
            {
                wrong.push(format!("`{folder}/{child}` uses `{other}`, a file above it ({at})"));
            }
        }
    }
    wrong.dedup();
    assert!(wrong.is_empty(), "imports that run the wrong way inside folders:\n{}", wrong.join("\n"));
}

#[test]
fn only_their_own_layers_name_the_window_gpu_and_rerun_crates() {
    let mut wrong = Vec::new();
    for (rel, text) in sources() {
        let module = top_module(&rel);
        for (n, line) in text.lines().enumerate() {
            let code = code(line);
            for (krate, allowed) in HEAVY_CRATES {
                let named = paths_after(code, &format!("{krate}::")).next().is_some() || code.trim_start().starts_with(&format!("use {krate}"));
                if named && !allowed.contains(&module.as_str()) {
                    wrong.push(format!("`{module}` names the crate `{krate}` ({}:{})", rel.display(), n + 1));
                }
            }
        }
    }
    assert!(wrong.is_empty(), "heavy crates outside their layers:\n{}", wrong.join("\n"));
}

/// The checks find what they look for: a planted use of a file above, and of `wgpu` in the engine, are
/// seen by the same readers.
#[test]
fn the_folder_and_crate_readers_see_a_use() {
    assert_eq!(paths_after("use super::{run::Run, sink};", "super::").collect::<Vec<_>>(), vec!["run", "sink"]);
    assert_eq!(paths_after("let d: wgpu::Device = x;", "wgpu::").collect::<Vec<_>>(), vec!["Device"]);
    assert_eq!(paths_after("crate::rerun_sink::X", "rerun::").count(), 0, "`rerun_sink` is not the `rerun` crate");
    let u = sibling_uses();
    assert!(u[&("runner".to_string(), "headless".to_string())].contains_key("run"), "{:?}", u.keys().collect::<Vec<_>>());
}

/// Each top-level module and the other top-level modules its code names (`crate::NAME`).
fn uses() -> BTreeMap<String, BTreeMap<String, String>> {
    let mut out: BTreeMap<String, BTreeMap<String, String>> = BTreeMap::new();
    for (rel, text) in sources() {
        let module = top_module(&rel);
        if matches!(module.as_str(), "lib" | "main" | "cli") {
            continue;
        }
        for (n, line) in text.lines().enumerate() {
            let code = code(line);
            for (at, _) in code.match_indices("crate::") {
                let name: String = code[at + 7..].chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect();
                if name != module {
                    out.entry(module.clone()).or_default().entry(name).or_insert_with(|| format!("{}:{}", rel.display(), n + 1));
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
