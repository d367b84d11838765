//! The floors of `docs/architecture.md` §3, read off the sources: every `crate::…` (and
//! `super::…` that leaves a file's module) path names a top-level module, and a module may name
//! only modules on its own floor or below, with no circle among them. The lists here are the
//! document's tables; a new module goes into both.

use crate::deploy_kit::workspace;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The shared crate's floors, bottom first (`docs/architecture.md` §3.1).
const SHARED: &[&[&str]] = &[
    &["validation", "limits", "batch"],
    &["vehicle"],
    &["scenario"],
    &["physics"],
    &["sensitivity"],
    &["sweep"],
    &["study"],
    &["convergence", "plot"],
    &["api", "lease"],
    &["lib"],
];

/// The server's floors, bottom first (`docs/architecture.md` §3.2).
const SERVER: &[&[&str]] = &[
    &["settings", "problem", "time", "metrics", "events"],
    &["store", "queue"],
    &["services"],
    &["routes", "local_workers"],
    &["app", "main", "lib"],
];

/// Every `.rs` file under `dir`, sorted.
fn sources(dir: &Path) -> Vec<PathBuf> {
    let mut files = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).expect("source directory") {
            let path = entry.expect("directory entry").path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|e| e == "rs") {
                files.push(path);
            }
        }
    }
    files.sort();
    files
}

/// The module path of a source file: `src/a/b.rs` → `[a, b]`, `src/a/mod.rs` → `[a]`,
/// `src/lib.rs` → `[]`.
fn module_path(src: &Path, file: &Path) -> Vec<String> {
    let relative = file.strip_prefix(src).expect("file under src");
    let mut parts: Vec<String> = relative
        .iter()
        .map(|p| p.to_string_lossy().trim_end_matches(".rs").to_string())
        .collect();
    if matches!(
        parts.last().map(String::as_str),
        Some("mod" | "lib" | "main")
    ) {
        let last = parts.pop().unwrap();
        if parts.is_empty() && last == "main" {
            parts.push(last);
        }
    }
    parts
}

/// The identifier at the start of `text`.
fn ident(text: &str) -> &str {
    let end = text
        .find(|c: char| !(c.is_alphanumeric() || c == '_'))
        .unwrap_or(text.len());
    &text[..end]
}

/// The first segments a path that starts at `text` (just after `crate::` or a resolved
/// `super::`) names: one identifier, or each top-level item of a `{…}` group.
fn first_segments(text: &str) -> Vec<String> {
    let Some(group) = text.strip_prefix('{') else {
        return vec![ident(text).to_string()];
    };
    let mut names = Vec::new();
    let (mut depth, mut start) = (0usize, 0usize);
    for (i, c) in group.char_indices() {
        match c {
            '{' => depth += 1,
            '}' if depth == 0 => {
                names.push(ident(group[start..].trim_start()).to_string());
                break;
            }
            '}' => depth -= 1,
            ',' if depth == 0 => {
                names.push(ident(group[start..].trim_start()).to_string());
                start = i + 1;
            }
            _ => {}
        }
    }
    names.retain(|n| !n.is_empty());
    names
}

/// The top-level modules each top-level module of the crate at `src` names.
fn imports(src: &Path, modules: &BTreeSet<&str>) -> BTreeMap<String, BTreeSet<String>> {
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for file in sources(src) {
        let text = std::fs::read_to_string(&file).expect("source file");
        let path = module_path(src, &file);
        let own = path.first().cloned().unwrap_or_else(|| "lib".into());
        let entry = graph.entry(own.clone()).or_default();
        let code: String = text
            .lines()
            .filter(|l| !l.trim_start().starts_with("//"))
            .collect::<Vec<_>>()
            .join("\n");
        for (at, _) in code.match_indices("crate::") {
            let before = code[..at].chars().last();
            if before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == '$') {
                continue;
            }
            for name in first_segments(&code[at + "crate::".len()..]) {
                if modules.contains(name.as_str()) && name != own {
                    entry.insert(name);
                }
            }
        }
        // `super::` chains that climb out of the file's top-level module reach the root.
        for (at, _) in code.match_indices("super::") {
            if code[..at].ends_with("super::") {
                continue;
            }
            let mut rest = &code[at..];
            let mut climbs = 0;
            while let Some(r) = rest.strip_prefix("super::") {
                climbs += 1;
                rest = r;
            }
            if climbs >= path.len() {
                for name in first_segments(rest) {
                    if modules.contains(name.as_str()) && name != own {
                        entry.insert(name);
                    }
                }
            }
        }
    }
    graph
}

/// Checks the crate at `src` against `floors`: every top-level module is on a floor, names
/// nothing above its floor, and the modules' graph has no circle.
fn check_floors(src: &Path, floors: &[&[&str]]) {
    let floor_of: BTreeMap<&str, usize> = floors
        .iter()
        .enumerate()
        .flat_map(|(f, names)| names.iter().map(move |n| (*n, f)))
        .collect();
    let modules: BTreeSet<&str> = floor_of.keys().copied().collect();
    let on_disk: BTreeSet<String> = sources(src)
        .iter()
        .map(|f| {
            module_path(src, f)
                .first()
                .cloned()
                .unwrap_or_else(|| "lib".into())
        })
        .collect();
    for module in &on_disk {
        assert!(
            floor_of.contains_key(module.as_str()),
            "{}: module {module} is on no floor of docs/architecture.md",
            src.display()
        );
    }
    let graph = imports(src, &modules);
    let mut upward = Vec::new();
    for (module, names) in &graph {
        for name in names {
            if floor_of[name.as_str()] > floor_of[module.as_str()] {
                upward.push(format!("{module} -> {name}"));
            }
        }
    }
    assert!(
        upward.is_empty(),
        "{}: upward arrows {upward:?}",
        src.display()
    );
    // No circle: repeatedly remove the modules that name no remaining module.
    let mut left = graph.clone();
    loop {
        let leaves: Vec<String> = left
            .iter()
            .filter(|(_, names)| names.iter().all(|n| !left.contains_key(n)))
            .map(|(m, _)| m.clone())
            .collect();
        if leaves.is_empty() {
            break;
        }
        for leaf in leaves {
            left.remove(&leaf);
        }
    }
    assert!(
        left.is_empty(),
        "{}: import circle among {:?}",
        src.display(),
        left.keys().collect::<Vec<_>>()
    );
}

#[test]
fn the_shared_crate_imports_only_downwards_without_circles() {
    check_floors(&workspace().join("shared/src"), SHARED);
}

#[test]
fn the_server_imports_only_downwards_without_circles() {
    check_floors(&workspace().join("server/src"), SERVER);
}

#[test]
fn the_floor_check_sees_an_upward_arrow() {
    // The check itself, on a made-up crate: `low` naming `high` through a `use` group.
    let dir = tempfile::tempdir().expect("temporary directory");
    let src = dir.path();
    std::fs::create_dir_all(src.join("low")).unwrap();
    std::fs::write(src.join("lib.rs"), "mod low;\nmod high;\n").unwrap();
    std::fs::write(
        src.join("low/mod.rs"),
        "use crate::{high::Thing, low::x};\n",
    )
    .unwrap();
    std::fs::write(src.join("high.rs"), "use super::low::x;\n").unwrap();
    let floors: &[&[&str]] = &[&["low"], &["high"], &["lib"]];
    let graph = imports(src, &["low", "high", "lib"].into_iter().collect());
    assert_eq!(graph["low"], ["high".to_string()].into_iter().collect());
    assert_eq!(graph["high"], ["low".to_string()].into_iter().collect());
    let caught = std::panic::catch_unwind(|| check_floors(src, floors));
    assert!(caught.is_err(), "an upward arrow went unnoticed");
}
