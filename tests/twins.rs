//! Every WGSL kernel file against its Rust twin, CPU only: the functions naga finds in the
//! assembled kernel, file by file in the order they are written, must be the functions of
//! `src/kernels/<same stem>.rs` in the same order. Host-only code lives outside `kernels/`
//! (`engine::setup`), so the only differences allowed are the ones listed here, each with its
//! reason: the GPU's buffer access and entry points, and the Rust twin's one state accessor
//! that the WGSL inlines.

use duffsweep::config::Precision;
use duffsweep::shaders;

/// WGSL functions with no Rust twin: they read or write the storage buffers (the twin holds a
/// `Traj` and `TrajParams` in memory), build `Sim` from the uniform (`engine::setup::sim_for`
/// on the host), or stand for a `Real` method (`is_finite`).
const GPU_ONLY: &[(&str, &str)] = &[
    ("ensemble", "load_params"),
    ("ensemble", "load_traj"),
    ("ensemble", "store_traj"),
    ("ensemble", "is_finite"),
    ("ensemble", "sim_of"),
];

/// Entry points and the twin function that is their body.
const ENTRY_TWINS: &[(&str, &str)] = &[
    ("main", "run_steps"),
    ("main_integrate", "run_steps_integrate"),
];

/// Rust twin functions with no WGSL function of their own: `Traj::slot_acc` gathers the slot
/// accumulators, which the WGSL reads in place (as one vec4 in `sample_clock`).
const TWIN_ONLY: &[(&str, &str)] = &[("ensemble", "slot_acc")];

/// Functions `src/shaders.rs` generates for the kernel's float type (the twin's `Real::cos`,
/// `sin`, `atan2`; they call real32.wgsl in f32 and real64.wgsl in f64).
const GENERATED: &[&str] = &["rcos", "rsin", "ratan2"];

/// The names of the functions defined in `src` (WGSL: `fn name(` at the start of a line), in
/// the order they appear, restricted to `known`.
fn wgsl_order(src: &str, known: &[String]) -> Vec<String> {
    let mut at: Vec<(usize, String)> = known
        .iter()
        .filter_map(|n| {
            let pat = format!("fn {n}(");
            src.lines()
                .scan(0usize, |off, l| {
                    let here = *off;
                    *off += l.len() + 1;
                    Some((here, l))
                })
                .find(|(_, l)| l.starts_with(&pat))
                .map(|(pos, _)| (pos, n.clone()))
        })
        .collect();
    at.sort();
    at.into_iter().map(|(_, n)| n).collect()
}

/// The functions of a Rust twin in order: free functions (`pub fn` / `fn` at the start of a
/// line) and methods of its `impl` blocks (four spaces in), up to its test module.
fn rust_order(src: &str) -> Vec<String> {
    let body = src.split("#[cfg(test)]").next().unwrap_or(src);
    let mut out = Vec::new();
    let mut in_impl = false;
    for l in body.lines() {
        if l.starts_with("impl") {
            in_impl = true;
        } else if l.starts_with('}') {
            in_impl = false;
        }
        let rest = if let Some(r) = l.strip_prefix("    ").filter(|_| in_impl) {
            r
        } else {
            l
        };
        let rest = rest.strip_prefix("pub ").unwrap_or(rest);
        let rest = rest.strip_prefix("const ").unwrap_or(rest);
        if let Some(r) = rest.strip_prefix("fn ") {
            let name: String = r
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            if !name.is_empty() && (in_impl || !l.starts_with(' ')) {
                out.push(name);
            }
        }
    }
    out
}

#[test]
fn every_wgsl_function_has_its_twin_in_the_same_order() {
    // The two kernels hold every file between them (real64.wgsl only in f64, real32.wgsl only
    // in f32).
    let mut names: Vec<String> = Vec::new();
    for precision in [Precision::F64, Precision::F32] {
        let src = shaders::ensemble_source(precision);
        let module = naga::front::wgsl::parse_str(&src).unwrap_or_else(|e| {
            panic!("ensemble WGSL does not parse:\n{}", e.emit_to_string(&src))
        });
        for n in module
            .functions
            .iter()
            .filter_map(|(_, f)| f.name.clone())
            .chain(module.entry_points.iter().map(|e| e.name.clone()))
        {
            if !names.contains(&n) {
                names.push(n);
            }
        }
    }
    let root = env!("CARGO_MANIFEST_DIR");
    let mut checked = 0;
    let mut seen = Vec::new();
    for entry in std::fs::read_dir(format!("{root}/shaders")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) != Some("wgsl") {
            continue;
        }
        let stem = path.file_stem().unwrap().to_str().unwrap().to_string();
        let wgsl = std::fs::read_to_string(&path).unwrap();
        let first = wgsl.lines().next().unwrap_or("");
        let twin_path = format!("{root}/src/kernels/{stem}.rs");
        let order = wgsl_order(&wgsl, &names);
        seen.extend(order.iter().cloned());
        let Ok(twin) = std::fs::read_to_string(&twin_path) else {
            // common.wgsl mirrors layout.rs (structs and constants only, checked by
            // tests/naga_layout.rs); it must hold no function.
            assert!(
                order.is_empty(),
                "{stem}.wgsl has functions {order:?} but no twin {twin_path}"
            );
            continue;
        };
        assert!(
            first.contains(&format!("src/kernels/{stem}.rs")),
            "{stem}.wgsl's first line must name its twin: {first}"
        );
        assert!(
            twin.contains(&format!("shaders/{stem}.wgsl")),
            "src/kernels/{stem}.rs's module doc must name shaders/{stem}.wgsl"
        );
        let want: Vec<String> = order
            .iter()
            .filter(|n| !GPU_ONLY.contains(&(stem.as_str(), n.as_str())))
            .map(|n| {
                ENTRY_TWINS
                    .iter()
                    .find(|(e, _)| e == n)
                    .map_or(n.clone(), |(_, t)| t.to_string())
            })
            .collect();
        let got: Vec<String> = rust_order(&twin)
            .into_iter()
            .filter(|n| !TWIN_ONLY.contains(&(stem.as_str(), n.as_str())))
            .collect();
        assert_eq!(
            got, want,
            "src/kernels/{stem}.rs (left) against shaders/{stem}.wgsl (right, GPU-only functions \
             and entry points mapped): the same functions in the same order"
        );
        checked += 1;
    }
    assert!(checked >= 5, "only {checked} twins checked");
    // Every function naga found was in one of the files.
    for n in &names {
        assert!(
            seen.contains(n) || GENERATED.contains(&n.as_str()),
            "{n} was found by naga but in no shaders/*.wgsl file"
        );
    }
}

#[test]
fn the_order_check_sees_a_swap() {
    // The check itself: a twin with two functions swapped does not pass.
    let twin = "pub fn a() {}\nfn b() {}\nimpl X {\n    pub fn c(&self) {}\n}\n";
    assert_eq!(rust_order(twin), ["a", "b", "c"]);
    let wgsl = "fn b() {}\nfn a() {}\n";
    let names = vec!["a".to_string(), "b".to_string()];
    assert_eq!(wgsl_order(wgsl, &names), ["b", "a"]);
    assert_ne!(rust_order(twin)[..2], wgsl_order(wgsl, &names)[..]);
}
