//! The WGSL kernels against the Rust side, CPU only: every shared struct's size and member
//! offsets, every binding and the workgroup size, the SoA field tables, and validation of the
//! assembled kernel, in f32 and in f64, with the capabilities the device is opened with for each
//! (none for f32; SHADER_F64, naga's FLOAT64, for f64).

use duffsweep::config::Precision;
use duffsweep::engine::gpu::ensemble::ensemble_bindings;
use duffsweep::kernels::ensemble::Traj;
use duffsweep::layout::*;
use duffsweep::shaders;
use naga::valid::{Capabilities, ValidationFlags, Validator};

fn module_in(precision: Precision) -> naga::Module {
    let src = shaders::ensemble_source(precision);
    naga::front::wgsl::parse_str(&src).unwrap_or_else(|e| {
        panic!(
            "ensemble WGSL ({precision:?}) does not parse:\n{}",
            e.emit_to_string(&src)
        )
    })
}

fn module() -> naga::Module {
    module_in(Precision::F32)
}

#[test]
fn ensemble_kernel_validates_without_f64() {
    let m = module();
    // The f32 kernel needs no feature: validate with naga's defaults less FLOAT64.
    let caps = Capabilities::default() - Capabilities::FLOAT64;
    let mut v = Validator::new(ValidationFlags::all(), caps);
    v.validate(&m)
        .unwrap_or_else(|e| panic!("ensemble kernel fails validation: {e:?}"));
}

#[test]
fn f64_kernel_validates_with_float64_and_not_without() {
    let m = module_in(Precision::F64);
    let caps = (Capabilities::default() - Capabilities::FLOAT64) | Capabilities::FLOAT64;
    Validator::new(ValidationFlags::all(), caps)
        .validate(&m)
        .unwrap_or_else(|e| panic!("f64 ensemble kernel fails validation: {e:?}"));
    // It really is f64: without the capability it must be refused.
    let no64 = Capabilities::default() - Capabilities::FLOAT64;
    assert!(Validator::new(ValidationFlags::all(), no64)
        .validate(&m)
        .is_err());
}

fn check_sim_params(m: &naga::Module, size: usize, rust: Vec<(&'static str, usize)>, what: &str) {
    let (_, ty) = m
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some("SimParams"))
        .expect("SimParams declared in common.wgsl");
    let naga::TypeInner::Struct { members, span } = &ty.inner else {
        panic!("SimParams is not a struct")
    };
    assert_eq!(*span as usize, size, "{what} size");
    assert_eq!(members.len(), rust.len(), "{what} member count");
    for (mem, (name, off)) in members.iter().zip(rust) {
        assert_eq!(mem.name.as_deref(), Some(name), "{what} member order");
        assert_eq!(mem.offset as usize, off, "{what}: offset of {name}");
    }
}

#[test]
fn sim_params_matches_rust() {
    check_sim_params(
        &module(),
        std::mem::size_of::<SimParams>(),
        SimParams::offsets(),
        "SimParams (f32)",
    );
    check_sim_params(
        &module_in(Precision::F64),
        std::mem::size_of::<SimParamsF64>(),
        SimParamsF64::offsets(),
        "SimParamsF64",
    );
}

#[test]
fn bindings_and_workgroup_size_match_gpu_module() {
    let m = module();
    let mut found = Vec::new();
    for (_, g) in m.global_variables.iter() {
        if let Some(rb) = &g.binding {
            assert_eq!(rb.group, 0);
            let (kind, read_only) = match g.space {
                naga::AddressSpace::Uniform => ("uniform", true),
                naga::AddressSpace::Storage { access } => {
                    ("storage", !access.contains(naga::StorageAccess::STORE))
                }
                other => panic!("unexpected address space {other:?}"),
            };
            found.push((rb.binding, kind, read_only));
        }
    }
    found.sort();
    let mut want = ensemble_bindings();
    want.sort();
    assert_eq!(found, want);
    for name in [shaders::ENSEMBLE_ENTRY, shaders::ENSEMBLE_INTEGRATE_ENTRY] {
        let ep = m
            .entry_points
            .iter()
            .find(|e| e.name == name)
            .expect("entry point");
        assert_eq!(ep.stage, naga::ShaderStage::Compute);
        assert_eq!(ep.workgroup_size, [WORKGROUP_SIZE, 1, 1], "{name}");
    }
}

#[test]
fn state_field_tables_match_the_twin() {
    assert_eq!(Traj::<f32>::FLOAT_NAMES, &STATE_F_FIELDS[..]);
    assert_eq!(Traj::<f32>::INT_NAMES, &STATE_U_FIELDS[..]);
    // The WGSL Traj struct declares the same fields in the same order.
    let m = module();
    let (_, ty) = m
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some("Traj"))
        .expect("Traj declared in ensemble.wgsl");
    let naga::TypeInner::Struct { members, .. } = &ty.inner else {
        panic!("Traj is not a struct")
    };
    let names: Vec<&str> = members.iter().filter_map(|m| m.name.as_deref()).collect();
    let want: Vec<&str> = STATE_F_FIELDS
        .iter()
        .chain(STATE_U_FIELDS.iter())
        .copied()
        .collect();
    assert_eq!(
        names, want,
        "the WGSL Traj (its ring stays in the rings buffer)"
    );
}

#[test]
fn every_wgsl_file_names_its_twin() {
    for (name, src) in shaders::ENSEMBLE_FILES
        .into_iter()
        .chain([shaders::REAL64_FILE])
    {
        let first = src.lines().next().unwrap_or("");
        let stem = name.trim_end_matches(".wgsl");
        if stem == "common" {
            assert!(first.contains("layout.rs"), "{name} first line: {first}");
        } else {
            assert!(
                first.contains(&format!("src/kernels/{stem}.rs")),
                "{name} first line: {first}"
            );
        }
    }
}

#[test]
fn memory_per_trajectory_is_bounded_and_documented() {
    // 10 parameters, 53 float and 8 integer state words, 128 ring floats: 796 bytes, whatever dt
    // and Ω̂ (docs/phase-fit.md quotes this figure); sections add K·24 bytes (f32), at most
    // 24 KiB.
    assert_eq!(BYTES_PER_TRAJ, 828);
    assert_eq!(BYTES_PER_TRAJ_F64, 1624);
    assert_eq!(RING_LEN, 8 * NFIT);
}

#[test]
fn parameters_are_the_leading_inputs_in_order() {
    // gpu/ensemble.rs uploads inputs[0..10] as the SoA parameter fields.
    let cols: Vec<&str> = duffsweep::models::Input::ALL
        .iter()
        .map(|i| i.column())
        .collect();
    assert_eq!(&cols[..PARAM_FIELDS.len()], &PARAM_FIELDS[..]);
}
