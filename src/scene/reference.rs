//! The scene reference (docs/scene-reference.md), generated from the schema's own source
//! ([`super::raw`]): every key with its type, unit, whether it must be given, and its doc comment (which
//! says the default and the allowed values). Read from the source at build time, so the reference cannot
//! drift from what the program reads; `tests/scene_reference.rs` fails when the file is out of date.

use std::fmt::Write as _;

const SCHEMA: &str = include_str!("raw.rs");

#[derive(Debug, Default)]
struct Field {
    name: String,
    ty: String,
    doc: String,
    /// `#[serde(default ...)]`: may be left out.
    defaulted: bool,
}

#[derive(Debug, Default)]
struct Variant {
    /// As written in `type = "..."` (snake case).
    tag: String,
    doc: String,
    fields: Vec<Field>,
}

#[derive(Debug, Default)]
struct Item {
    name: String,
    doc: String,
    fields: Vec<Field>,
    variants: Vec<Variant>,
}

fn snake(name: &str) -> String {
    let mut s = String::new();
    for (i, c) in name.chars().enumerate() {
        if c.is_uppercase() && i > 0 {
            s.push('_');
        }
        s.push(c.to_ascii_lowercase());
    }
    s
}

/// The schema's structs and enums with their fields and doc comments, read line by line (the file keeps
/// one field a line; `impl` blocks and functions are passed over).
fn parse() -> Vec<Item> {
    let (mut items, mut doc, mut defaulted, mut skip) = (Vec::<Item>::new(), Vec::<String>::new(), false, false);
    let take = |doc: &mut Vec<String>| std::mem::take(doc).join(" ");
    for line in SCHEMA.lines() {
        let t = line.trim();
        if skip {
            skip = line != "}";
            continue;
        }
        if line.starts_with("impl") || line.starts_with("fn ") {
            skip = !line.ends_with('}');
            continue;
        }
        if let Some(d) = t.strip_prefix("///") {
            doc.push(d.trim().to_string());
        } else if t.starts_with("#[serde(") {
            defaulted |= t.contains("default");
        } else if let Some(rest) = line.strip_prefix("pub struct ").or_else(|| line.strip_prefix("pub enum ")) {
            let name = rest.trim_end_matches(" {").to_string();
            items.push(Item { name, doc: take(&mut doc), ..Default::default() });
            defaulted = false;
        } else if let (Some(item), Some(rest)) = (items.last_mut(), line.strip_prefix("    pub ")) {
            let (name, ty) = rest.split_once(": ").unwrap_or((rest, ""));
            item.fields.push(Field { name: name.to_string(), ty: ty.trim_end_matches(',').to_string(), doc: take(&mut doc), defaulted });
            defaulted = false;
        } else if let (Some(item), Some(rest)) = (items.last_mut(), line.strip_prefix("        ")) {
            if let (Some(v), Some((name, ty))) = (item.variants.last_mut(), rest.split_once(": ")) {
                v.fields.push(Field { name: name.to_string(), ty: ty.trim_end_matches(',').to_string(), doc: take(&mut doc), defaulted });
            }
            defaulted = false;
        } else if let (Some(item), Some(name)) = (items.last_mut(), line.strip_prefix("    ").and_then(|l| l.strip_suffix(" {"))) {
            item.variants.push(Variant { tag: snake(name), doc: take(&mut doc), fields: Vec::new() });
        } else if t.is_empty() || t == "}" || t == "}," {
            doc.clear();
        }
    }
    items
}

/// The schema type named by a field's type, if it is one (`RawFill`, `Option<RawFill>`, `Vec<RawWall>`),
/// and whether it is a list of tables.
fn table_of(ty: &str) -> Option<(&str, bool)> {
    let inner = ty.strip_prefix("Option<").and_then(|t| t.strip_suffix('>')).unwrap_or(ty);
    match inner.strip_prefix("Vec<").and_then(|t| t.strip_suffix('>')) {
        Some(t) if t.starts_with("Raw") => Some((t, true)),
        _ if inner.starts_with("Raw") => Some((inner, false)),
        _ => None,
    }
}

/// A field's type as a preset writes it.
fn written(ty: &str) -> String {
    let inner = ty.strip_prefix("Option<").and_then(|t| t.strip_suffix('>')).unwrap_or(ty);
    match inner {
        "f64" => "number".into(),
        "u32" | "u64" | "usize" => "integer".into(),
        "bool" => "true / false".into(),
        "String" => "text".into(),
        "[f64; 3]" => "[x, y, z]".into(),
        "[[f64; 3]; 3]" => "3 x 3 numbers".into(),
        "Vec<[f64; 2]>" => "[[a, b], ...]".into(),
        "toml::Value" => "\"auto\" or number".into(),
        t => match table_of(t) {
            Some((_, true)) => "list of tables".into(),
            Some(_) => "table".into(),
            None => t.to_string(),
        },
    }
}

/// The unit a doc comment names first in brackets (`[m]`, `[N s/m]`), if it is one.
fn unit(doc: &str) -> String {
    const UNITS: [&str; 17] = ["m", "s", "kg", "Pa", "deg", "rad/s", "m/s", "m/s^2", "N/m", "N s/m", "kg m^2", "kg/m^3", "N", "-", "J", "rad", "J/m^3"];
    let mut rest = doc;
    while let Some(at) = rest.find('[') {
        let after = &rest[at + 1..];
        if let Some(end) = after.find(']') {
            if UNITS.contains(&&after[..end]) {
                return after[..end].to_string();
            }
            rest = &after[end..];
        } else {
            break;
        }
    }
    String::new()
}

fn cell(s: &str) -> String {
    s.replace('|', "\\|")
}

fn table(out: &mut String, fields: &[Field], path: &str) {
    let _ = writeln!(out, "| key | type | unit | given | meaning |\n|---|---|---|---|---|");
    for f in fields {
        let key = if path.is_empty() { f.name.clone() } else { format!("{path}.{}", f.name) };
        let given = if f.defaulted || f.ty.starts_with("Option<") { "optional" } else { "required" };
        let see = match table_of(&f.ty) {
            Some((_, true)) => format!(" See `[[{key}]]`."),
            Some(_) => format!(" See `[{key}]`."),
            None => String::new(),
        };
        let _ = writeln!(out, "| `{key}` | {} | {} | {given} | {}{see} |", cell(&written(&f.ty)), unit(&f.doc), cell(&f.doc));
    }
    out.push('\n');
}

fn section(out: &mut String, items: &[Item], name: &str, path: &str, list: bool) {
    let Some(item) = items.iter().find(|i| i.name == name) else { return };
    if !path.is_empty() {
        let head = if list { format!("[[{path}]]") } else { format!("[{path}]") };
        let _ = writeln!(out, "## `{head}`\n");
    }
    if !item.doc.is_empty() {
        let _ = writeln!(out, "{}\n", item.doc);
    }
    if item.variants.is_empty() {
        table(out, &item.fields, path);
    } else {
        let _ = writeln!(out, "One of these, by its `type`:\n");
        for v in &item.variants {
            let _ = writeln!(out, "### `type = \"{}\"`\n", v.tag);
            if !v.doc.is_empty() {
                let _ = writeln!(out, "{}\n", v.doc);
            }
            table(out, &v.fields, path);
        }
    }
    let nested = item.fields.iter().chain(item.variants.iter().flat_map(|v| &v.fields));
    let mut seen = Vec::new();
    for f in nested {
        if let Some((ty, list)) = table_of(&f.ty)
            && !seen.contains(&f.name)
        {
            seen.push(f.name.clone());
            let key = if path.is_empty() { f.name.clone() } else { format!("{path}.{}", f.name) };
            section(out, items, ty, &key, list);
        }
    }
}

/// docs/scene-reference.md.
pub fn markdown() -> String {
    let items = parse();
    let mut out = String::from(
        "# Scene reference\n\n\
         Every key a scene (preset) file may hold, generated from the schema (`src/scene/raw.rs`) by\n\
         `vibrobowl scene-reference`; `cargo test --test scene_reference` fails when this file is out of\n\
         date. SI units unless a key names its own (`phase_deg`); unknown keys are refused. \"optional\" keys\n\
         take the default their meaning gives. Any key can be set from the command line: `--set\n\
         drive.phase_deg=90`, `--set 'walls[0].material=\"steel\"'`.\n\n\
         ## Top level\n\n",
    );
    section(&mut out, &items, "RawScene", "", false);
    out
}

/// Every key path the reference lists (for its test).
pub fn keys() -> Vec<String> {
    markdown().lines().filter_map(|l| l.strip_prefix("| `").and_then(|l| l.split('`').next()).map(str::to_string)).collect()
}
