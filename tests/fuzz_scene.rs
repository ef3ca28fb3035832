//! The scene loader never panics: mutated presets and arbitrary text all get Ok or a named error.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use proptest::prelude::*;
use std::path::Path;
use vibrobowl::scene::Scene;

fn presets() -> Vec<String> {
    ["box-settle.toml", "single-impact.toml", "bowl-small.toml", "paper-table1.toml"]
        .iter()
        .map(|p| std::fs::read_to_string(format!("{}/presets/{p}", env!("CARGO_MANIFEST_DIR"))).unwrap())
        .collect()
}

/// Values a mutation may put in place of a preset's value.
fn value() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("0".to_string()),
        Just("-1".to_string()),
        Just("1e308".to_string()),
        Just("-1e-300".to_string()),
        Just("\"auto\"".to_string()),
        Just("\"\"".to_string()),
        Just("[]".to_string()),
        Just("[1, 2]".to_string()),
        Just("{ type = \"box\" }".to_string()),
        Just("true".to_string()),
        any::<f64>().prop_map(|x| format!("{x:e}")),
        any::<i64>().prop_map(|x| x.to_string()),
        "[a-z_]{0,12}".prop_map(|s| format!("\"{s}\"")),
    ]
}

fn load(text: &str) {
    // Ok or Err, never a panic; an Ok scene's fill must also place or refuse cleanly
    if let Ok(scene) = Scene::from_toml(text, "fuzz", Path::new("presets"), &[])
        && scene.particle_count() < 20_000
    {
        let _ = vibrobowl::runner::build_world(&scene);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    /// A preset with one to three values replaced (the line's text after `=`), or a line deleted.
    #[test]
    fn mutated_presets_never_panic(which in 0usize..4, edits in prop::collection::vec((0usize..200, value(), any::<bool>()), 1..4)) {
        let base = &presets()[which];
        let mut lines: Vec<String> = base.lines().map(String::from).collect();
        for (at, v, delete) in edits {
            let k = at % lines.len();
            if delete {
                lines.remove(k);
            } else if let Some(eq) = lines[k].find('=') {
                let head = lines[k][..eq].to_string();
                lines[k] = format!("{head}= {v}");
            }
        }
        load(&lines.join("\n"));
    }

    /// Arbitrary text, and arbitrary text after a valid header.
    #[test]
    fn arbitrary_text_never_panics(text in "\\PC{0,400}") {
        load(&text);
        load(&format!("format_version = 1\nduration = 1.0\n{text}"));
    }
}
