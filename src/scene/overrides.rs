//! `--set key.path=value`: an assignment written into the parsed preset before it is validated.

use crate::error::{Error, Result};

/// Applies `a.b[2].c=value` to the parsed preset. The value is read as TOML (`0.3`, `"lattice"`,
/// `[0, 0, 1]`, `true`); a bare word that is not TOML is taken as a string.
pub fn apply_override(table: &mut toml::Table, assignment: &str) -> Result<()> {
    let bad = |problem: String, fix: &str| Error::Override { assignment: assignment.to_string(), problem, fix: fix.to_string() };
    let (path, value_text) =
        assignment.split_once('=').ok_or_else(|| bad("no `=` in the assignment".into(), "write --set key.path=value, e.g. --set materials[0].friction=0.5"))?;
    let value: toml::Value = match toml::from_str::<toml::Table>(&format!("v = {value_text}")) {
        Ok(mut t) => t.remove("v").unwrap_or_else(|| toml::Value::String(value_text.trim().to_string())),
        Err(_) => toml::Value::String(value_text.trim().to_string()),
    };
    // split "a.b[2].c" into segments
    let mut segs: Vec<Seg> = Vec::new();
    for part in path.trim().split('.') {
        let (name, rest) = match part.find('[') {
            Some(k) => (&part[..k], &part[k..]),
            None => (part, ""),
        };
        if name.is_empty() && rest.is_empty() {
            return Err(bad("empty key segment".into(), "write keys like time_step.dt or walls[0].material"));
        }
        if !name.is_empty() {
            match name.parse::<usize>() {
                Ok(i) => segs.push(Seg::Index(i)),
                Err(_) => segs.push(Seg::Key(name.to_string())),
            }
        }
        let mut r = rest;
        while let Some(stripped) = r.strip_prefix('[') {
            let end = stripped.find(']').ok_or_else(|| bad("unclosed `[`".into(), "write an index as name[2]"))?;
            let i = stripped[..end].parse::<usize>().map_err(|_| bad(format!("`{}` is not an index", &stripped[..end]), "write an index as name[2]"))?;
            segs.push(Seg::Index(i));
            r = &stripped[end + 1..];
        }
    }
    let (last, init) = segs.split_last().ok_or_else(|| bad("no key".into(), "write --set key.path=value"))?;
    // walk from the root table
    let mut root_holder = toml::Value::Table(std::mem::take(table));
    {
        let mut node = &mut root_holder;
        for s in init {
            node = match s {
                Seg::Key(k) => {
                    let t = node
                        .as_table_mut()
                        .ok_or_else(|| bad(format!("`{k}` is under a value that is not a table"), "check the key path against the preset"))?;
                    t.entry(k.clone()).or_insert_with(|| toml::Value::Table(toml::Table::new()))
                }
                Seg::Index(i) => {
                    let a =
                        node.as_array_mut().ok_or_else(|| bad(format!("[{i}] indexes a value that is not a list"), "check the key path against the preset"))?;
                    let len = a.len();
                    a.get_mut(*i).ok_or_else(|| bad(format!("index {i} is past the end of a list of {len}"), "use an index that exists in the preset"))?
                }
            };
        }
        match last {
            Seg::Key(k) => {
                let t =
                    node.as_table_mut().ok_or_else(|| bad(format!("`{k}` is under a value that is not a table"), "check the key path against the preset"))?;
                t.insert(k.clone(), value);
            }
            Seg::Index(i) => {
                let a = node.as_array_mut().ok_or_else(|| bad(format!("[{i}] indexes a value that is not a list"), "check the key path"))?;
                let len = a.len();
                *a.get_mut(*i).ok_or_else(|| bad(format!("index {i} is past the end of a list of {len}"), "use an index that exists"))? = value;
            }
        }
    }
    if let toml::Value::Table(t) = root_holder {
        *table = t;
    }
    Ok(())
}

enum Seg {
    Key(String),
    Index(usize),
}
