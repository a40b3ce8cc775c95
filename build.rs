//! The build id: an FNV-1a hash of the sources that make the numbers (the `.rs` and `.wgsl`
//! files under `src/` and `shaders/`, `Cargo.toml`, `Cargo.lock`, this file) and of the
//! compiler's `rustc -vV`, as `DUFFSWEEP_BUILD` (16 hex digits) for
//! `output::meta::BUILD_ID`. Sidecars and checkpoints record it, so `merge` and `--resume` can
//! refuse to join rows or continue states of two builds whose kernels may differ in their last
//! digits. Any change under `src/` or `shaders/` changes it (a comment too): it errs towards
//! refusing.

use std::path::{Path, PathBuf};

fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return;
    };
    for e in rd.flatten() {
        let p = e.path();
        if p.is_dir() {
            files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs" || x == "wgsl") {
            // Sources only: an editor's backup or swap file beside them changes nothing.
            out.push(p);
        }
    }
}

fn main() {
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| ".".into()));
    let mut list = Vec::new();
    for d in ["src", "shaders"] {
        println!("cargo:rerun-if-changed={d}");
        files(&root.join(d), &mut list);
    }
    for f in ["Cargo.toml", "Cargo.lock", "build.rs"] {
        println!("cargo:rerun-if-changed={f}");
        list.push(root.join(f));
    }
    let mut rel: Vec<(String, PathBuf)> = list
        .into_iter()
        .map(|p| {
            let r = p.strip_prefix(&root).unwrap_or(&p).to_string_lossy();
            (r.replace('\\', "/"), p)
        })
        .collect();
    rel.sort();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut add = |bytes: &[u8]| {
        for &b in bytes {
            h ^= b as u64;
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    };
    for (name, p) in &rel {
        let text = std::fs::read(p)
            .unwrap_or_else(|e| panic!("build.rs: cannot read {} ({e})", p.display()));
        add(name.as_bytes());
        add(&[0]);
        add(&text);
        add(&[0]);
    }
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
    if let Ok(o) = std::process::Command::new(rustc).arg("-vV").output() {
        add(&o.stdout);
    }
    println!("cargo:rustc-env=DUFFSWEEP_BUILD={h:016x}");
}
