//! The resolved scene: every value of a validated [`Scene`] after defaults and `--set`, in SI units. It
//! goes into `summary.json` (so a result can be traced and rerun) and, flattened to key paths, into a
//! checkpoint (a resume with any other value is refused naming the key).
//!
//! Meshes and explicit particles are recorded by their counts and an FNV-1a hash of their exact bits, not
//! element by element: a summary stays readable and a changed vertex still changes the record.

use super::Scene;
use crate::geometry::fnv1a_words as fnv_words;
use serde_json::{Value, json};

fn to_value(v: impl serde::Serialize) -> Value {
    serde_json::to_value(v).unwrap_or(Value::Null)
}

impl Scene {
    /// Every value the run uses, as JSON.
    pub fn resolved(&self) -> Value {
        let walls: Vec<Value> = self
            .walls
            .iter()
            .map(|w| {
                json!({
                    "name": w.name, "kind": w.kind, "material": w.material, "shape": w.shape.describe(),
                    "rotation": to_value(w.state.rotation), "translation": to_value(w.state.translation),
                    "motion": to_value(w.state.motion),
                })
            })
            .collect();
        // every field's exact bits
        let particle_bits = self.particles.iter().flat_map(|p| {
            let v = [p.pos, p.vel, p.omega].map(|v| v.to_array().map(f64::to_bits));
            v.into_iter().flatten().chain([p.radius.to_bits(), p.density.to_bits(), u64::from(p.material)])
        });
        json!({
            "name": self.name,
            "seed": self.seed,
            "gravity": to_value(self.gravity),
            "duration": self.duration,
            "materials": to_value(&self.materials),
            "pairs": to_value(&self.pairs),
            "contact": to_value(&self.contact),
            "time_step": to_value(self.time_step),
            "walls": walls,
            "particles": { "count": self.particles.len(), "fnv1a": fnv_words(particle_bits) },
            "fill": to_value(self.fill),
            "skin": self.skin,
            "output": to_value(self.output),
            "guard": to_value(self.guard),
            "machine": to_value(&self.machine),
            "bodies": to_value(&self.bodies),
        })
    }

    /// [`Scene::resolved`] as `key.path[i] = value` pairs in a fixed order.
    pub fn resolved_keys(&self) -> Vec<(String, String)> {
        let mut out = Vec::new();
        flatten(&self.resolved(), String::new(), &mut out);
        out
    }
}

fn flatten(v: &Value, key: String, out: &mut Vec<(String, String)>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                flatten(x, if key.is_empty() { k.clone() } else { format!("{key}.{k}") }, out);
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                flatten(x, format!("{key}[{i}]"), out);
            }
            if a.is_empty() {
                out.push((key, "[]".into()));
            }
        }
        _ => out.push((key, v.to_string())),
    }
}

/// The keys whose values differ between two flattened scenes (a key in one only counts), as
/// `key: was A, is B`, at most `limit` of them.
pub fn differences(was: &[(String, String)], is: &[(String, String)], limit: usize) -> Vec<String> {
    use std::collections::BTreeMap;
    let a: BTreeMap<&str, &str> = was.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect();
    let b: BTreeMap<&str, &str> = is.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect();
    let mut keys: Vec<&str> = a.keys().chain(b.keys()).copied().collect();
    keys.sort_unstable();
    keys.dedup();
    keys.into_iter()
        .filter(|k| a.get(k) != b.get(k))
        .take(limit)
        .map(|k| format!("`{k}` was {} in the checkpoint's run, is {} now", a.get(k).unwrap_or(&"(absent)"), b.get(k).unwrap_or(&"(absent)")))
        .collect()
}
