//! docs/scene-reference.md is the schema's own listing (`vibrobowl scene-reference`): this test fails when
//! the file and the schema differ, and checks that the listing names keys a preset really has.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use std::path::Path;

#[test]
fn the_scene_reference_is_up_to_date() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/scene-reference.md");
    let now = vibrobowl::scene::reference::markdown();
    if std::env::var_os("VIBROBOWL_BLESS").is_some() {
        std::fs::write(&path, &now).unwrap();
    }
    let written = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        written == now,
        "docs/scene-reference.md is out of date with src/scene/raw.rs: regenerate it with\n  \
         cargo run --release -- scene-reference > docs/scene-reference.md\n(or VIBROBOWL_BLESS=1 cargo test --release --test scene_reference)"
    );
}

/// Every key of every preset (flattened to `a.b.c`, list indices dropped) is in the reference, and the
/// reference's keys are ones the schema reads: a preset that loads has no key the reference misses.
#[test]
fn the_reference_lists_every_key_the_presets_use() {
    let keys = vibrobowl::scene::reference::keys();
    assert!(keys.len() > 100, "{} keys", keys.len());
    for must in ["drive.phase_deg", "materials.young_modulus", "walls.inner_radius", "fill.region.z_max", "container.support_rings.stiffness"] {
        assert!(keys.iter().any(|k| k == must), "{must} not listed");
    }
    fn flatten(v: &toml::Value, path: String, out: &mut Vec<String>) {
        match v {
            toml::Value::Table(t) => {
                for (k, v) in t {
                    let p = if path.is_empty() { k.clone() } else { format!("{path}.{k}") };
                    // a tagged table's `type` is a variant's name, not a key of its own
                    if k != "type" {
                        flatten(v, p, out);
                    }
                }
            }
            toml::Value::Array(a) if a.iter().all(|x| x.is_table()) && !a.is_empty() => a.iter().for_each(|x| flatten(x, path.clone(), out)),
            _ => out.push(path),
        }
    }
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets");
    let mut checked = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_some_and(|e| e == "toml") {
            let table: toml::Value = toml::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
            let mut used = Vec::new();
            flatten(&table, String::new(), &mut used);
            for k in used {
                assert!(keys.contains(&k), "{}: `{k}` is not in the scene reference", p.display());
                checked += 1;
            }
        }
    }
    assert!(checked > 100, "{checked} keys checked");
}
