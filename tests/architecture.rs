//! The floors of docs/architecture.md, checked on the source: which top-level module may name
//! which (`crate::X` paths, `use` lines included), that only `app` names clap and only
//! `engine::gpu` names wgpu, and that the top-level modules import each other without a circle.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Each top-level module and the top-level modules it may name.
const ALLOWED: &[(&str, &[&str])] = &[
    (
        "app",
        &[
            "analysis", "config", "engine", "error", "kernels", "layout", "models", "output",
        ],
    ),
    (
        "engine",
        &["config", "error", "kernels", "layout", "models", "shaders"],
    ),
    ("config", &["error", "models", "output"]),
    ("analysis", &["kernels"]),
    ("kernels", &["layout"]),
    ("output", &["error"]),
    ("shaders", &["config", "kernels", "layout"]),
    ("models", &["layout"]),
    ("layout", &[]),
    ("error", &[]),
];

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().and_then(|x| x.to_str()) == Some("rs") {
            out.push(p);
        }
    }
}

/// The top-level module a file of src/ belongs to (None for lib.rs and main.rs).
fn module_of(src: &Path, file: &Path) -> Option<String> {
    let rel = file.strip_prefix(src).unwrap();
    let first = rel.components().next()?.as_os_str().to_str()?.to_string();
    match first.as_str() {
        "lib.rs" | "main.rs" => None,
        f => Some(f.trim_end_matches(".rs").to_string()),
    }
}

/// The top-level modules a source text names as `crate::X`, comments left out.
fn named(text: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for line in text.lines() {
        let code = line.split("//").next().unwrap_or("");
        let mut rest = code;
        while let Some(i) = rest.find("crate::") {
            rest = &rest[i + 7..];
            let m: String = rest
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            // `crate::note!` is error.rs's macro, exported at the crate root.
            let m = if m == "note" { "error".to_string() } else { m };
            if !m.is_empty() {
                out.insert(m);
            }
        }
    }
    out
}

fn graph() -> BTreeMap<String, BTreeSet<String>> {
    let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for f in files {
        let Some(m) = module_of(&src, &f) else {
            continue;
        };
        let text = std::fs::read_to_string(&f).unwrap();
        let e = g.entry(m.clone()).or_default();
        for n in named(&text) {
            if n != m {
                e.insert(n);
            }
        }
    }
    g
}

#[test]
fn every_import_points_down() {
    let g = graph();
    for (m, uses) in &g {
        let allowed = ALLOWED
            .iter()
            .find(|(a, _)| a == m)
            .unwrap_or_else(|| {
                panic!("top-level module {m} is not in ALLOWED (docs/architecture.md)")
            })
            .1;
        for u in uses {
            assert!(
                allowed.contains(&u.as_str()),
                "{m} names crate::{u}, which its floor may not import (allowed: {allowed:?})"
            );
        }
    }
}

#[test]
fn no_circle_between_top_level_modules() {
    let g = graph();
    // Depth-first search for a back edge.
    fn visit(
        m: &str,
        g: &BTreeMap<String, BTreeSet<String>>,
        path: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) {
        if done.contains(m) {
            return;
        }
        if let Some(i) = path.iter().position(|p| p == m) {
            panic!("import circle: {} -> {m}", path[i..].join(" -> "));
        }
        path.push(m.to_string());
        for n in g.get(m).into_iter().flatten() {
            visit(n, g, path, done);
        }
        path.pop();
        done.insert(m.to_string());
    }
    let mut done = BTreeSet::new();
    for m in g.keys() {
        visit(m, &g, &mut Vec::new(), &mut done);
    }
}

#[test]
fn clap_only_in_app_and_wgpu_only_in_the_gpu_backend() {
    let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    for f in files {
        let rel = f.strip_prefix(&src).unwrap().to_string_lossy().to_string();
        let text = std::fs::read_to_string(&f).unwrap();
        let code: String = text
            .lines()
            .map(|l| l.split("//").next().unwrap_or(""))
            .collect::<Vec<_>>()
            .join("\n");
        if code.contains("clap::") || code.contains("use clap") {
            assert!(
                rel.starts_with("app/") || rel == "main.rs",
                "{rel} names clap; only app/ (and main.rs) may"
            );
        }
        if code.contains("wgpu::") {
            assert!(
                rel.starts_with("engine/gpu/"),
                "{rel} names wgpu; only engine/gpu/ may"
            );
        }
    }
}

#[test]
fn the_checker_sees_an_upward_import() {
    let t =
        "use crate::app::cli; // crate::output in a comment\nlet x = crate::engine::sweep::run;";
    let n = named(t);
    assert!(n.contains("app") && n.contains("engine") && !n.contains("output"));
}
