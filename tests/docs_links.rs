//! The docs stand alone: every link and image in README.md and docs/*.md points at a file inside the
//! repository (a clone has no `../shared`), and every path the prose names in backticks that starts with a
//! top-level folder of the repository exists.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// README.md and every Markdown file under docs/.
fn documents() -> Vec<PathBuf> {
    let mut out = vec![root().join("README.md")];
    let mut stack = vec![root().join("docs")];
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "md") {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

/// The targets of `[text](target)` and `![alt](target)` links, outside code blocks and code spans.
fn link_targets(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    let mut fenced = false;
    for (n, line) in text.lines().enumerate() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            continue;
        }
        if fenced {
            continue;
        }
        // code spans hold no links
        let prose: String = line.split('`').step_by(2).collect::<Vec<_>>().join(" ");
        for (at, _) in prose.match_indices("](") {
            let rest = &prose[at + 2..];
            if let Some(end) = rest.find(')') {
                out.push((n + 1, rest[..end].trim().to_string()));
            }
        }
    }
    out
}

/// Whether a target is another site's (not checked here: no network).
fn external(target: &str) -> bool {
    ["http://", "https://", "mailto:"].iter().any(|p| target.starts_with(p))
}

#[test]
fn every_link_in_the_docs_resolves_inside_the_repository() {
    let root = root().canonicalize().unwrap();
    let mut wrong = Vec::new();
    let mut checked = 0;
    for doc in documents() {
        let text = std::fs::read_to_string(&doc).unwrap();
        let dir = doc.parent().unwrap();
        for (line, target) in link_targets(&text) {
            if external(&target) || target.starts_with('#') {
                continue;
            }
            let path = target.split('#').next().unwrap();
            let at = format!("{}:{line}", doc.strip_prefix(&root).unwrap_or(&doc).display());
            match dir.join(path).canonicalize() {
                Ok(p) if p.starts_with(&root) => checked += 1,
                Ok(p) => wrong.push(format!("{at}: `{target}` lies outside the repository ({})", p.display())),
                Err(_) => wrong.push(format!("{at}: `{target}` does not exist")),
            }
        }
    }
    assert!(wrong.is_empty(), "links that do not resolve inside the repository:\n{}", wrong.join("\n"));
    // the reader reads: the README alone links its docs and pictures
    assert!(checked > 20, "only {checked} links checked");
}

#[test]
fn no_doc_points_outside_the_repository() {
    let mut wrong = Vec::new();
    for doc in documents() {
        let text = std::fs::read_to_string(&doc).unwrap();
        for (n, line) in text.lines().enumerate() {
            for outside in ["../shared", "shared/DESIGN", "DESIGN.md", "shared/peers", "shared/reference"] {
                if line.contains(outside) {
                    wrong.push(format!("{}:{}: names `{outside}`", doc.display(), n + 1));
                }
            }
        }
    }
    assert!(wrong.is_empty(), "docs that point outside the repository:\n{}", wrong.join("\n"));
}

/// The link reader finds links and images, and skips code.
#[test]
fn the_link_reader_sees_links_and_skips_code() {
    let text = "See [a](docs/a.md) and ![b](assets/b.png).\n`[c](no.md)`\n```\n[d](no.md)\n```\n";
    let got: Vec<String> = link_targets(text).into_iter().map(|(_, t)| t).collect();
    assert_eq!(got, vec!["docs/a.md", "assets/b.png"]);
    assert!(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/physics.md").exists());
}
