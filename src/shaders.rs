//! Assembles each kernel's WGSL source: constants generated from `layout.rs`, then
//! `shaders/*.wgsl` concatenated in a fixed order.

use crate::layout::*;

/// The WGSL files of the ensemble kernel, in assembly order (name, source).
pub const ENSEMBLE_FILES: [(&str, &str); 5] = [
    ("common.wgsl", include_str!("../shaders/common.wgsl")),
    ("rhs.wgsl", include_str!("../shaders/rhs.wgsl")),
    ("stepper.wgsl", include_str!("../shaders/stepper.wgsl")),
    ("phase_fit.wgsl", include_str!("../shaders/phase_fit.wgsl")),
    ("ensemble.wgsl", include_str!("../shaders/ensemble.wgsl")),
];

/// Entry point of the ensemble kernel (full steps).
pub const ENSEMBLE_ENTRY: &str = "main";
/// Entry point for steps before every trajectory's `fit_from` (integration only).
pub const ENSEMBLE_INTEGRATE_ENTRY: &str = "main_integrate";

fn upper(name: &str) -> String {
    name.to_ascii_uppercase()
}

/// The `const` declarations every kernel sees, generated from the Rust tables.
pub fn constants_wgsl() -> String {
    let mut s = String::from("// generated from src/layout.rs by src/shaders.rs\n");
    let u =
        |s: &mut String, name: &str, v: u32| s.push_str(&format!("const {name}: u32 = {v}u;\n"));
    u(&mut s, "NFIT", NFIT as u32);
    u(&mut s, "RING_LEN", RING_LEN as u32);
    u(&mut s, "RING_X", RING_X);
    u(&mut s, "RING_F", RING_F);
    u(&mut s, "RING_X2", RING_X2);
    u(&mut s, "RING_DB", RING_DB);
    u(&mut s, "RING_T", RING_T);
    u(&mut s, "NTIME", NTIME as u32);
    u(&mut s, "WORKGROUP_SIZE", WORKGROUP_SIZE);
    u(&mut s, "MODEL_FORCED", MODEL_FORCED);
    u(&mut s, "MODEL_SELF_SUSTAINED", MODEL_SELF_SUSTAINED);
    u(&mut s, "MODEL_COUPLED", MODEL_COUPLED);
    u(&mut s, "METHOD_RK4", METHOD_RK4);
    u(&mut s, "METHOD_RK2", METHOD_RK2);
    u(&mut s, "STATUS_RUNNING", STATUS_RUNNING);
    u(&mut s, "STATUS_DIVERGED", STATUS_DIVERGED);
    u(&mut s, "BIND_SIM", BIND_SIM);
    u(&mut s, "BIND_PARAMS", BIND_PARAMS);
    u(&mut s, "BIND_STATE_F", BIND_STATE_F);
    u(&mut s, "BIND_STATE_U", BIND_STATE_U);
    u(&mut s, "BIND_RINGS", BIND_RINGS);
    for (k, f) in PARAM_FIELDS.iter().enumerate() {
        u(&mut s, &format!("P_{}", upper(f)), k as u32);
    }
    for (k, f) in STATE_F_FIELDS.iter().enumerate() {
        u(&mut s, &format!("SF_{}", upper(f)), k as u32);
    }
    for (k, f) in STATE_U_FIELDS.iter().enumerate() {
        u(&mut s, &format!("SU_{}", upper(f)), k as u32);
    }
    let list = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:?}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    s.push_str(&format!(
        "const BASIS_COS = array<f32, {NFIT}>({});\nconst BASIS_SIN = array<f32, {NFIT}>({});\n",
        list(&crate::kernels::phase_fit::BASIS_COS),
        list(&crate::kernels::phase_fit::BASIS_SIN)
    ));
    s.push_str(&format!(
        "const TWO_PI: f32 = {:?};\nconst PI: f32 = {:?};\nconst TINY: f32 = {:e};\n",
        std::f64::consts::TAU,
        std::f64::consts::PI,
        <f32 as crate::kernels::real::Real>::TINY
    ));
    s
}

/// The assembled WGSL of the ensemble kernel.
pub fn ensemble_source() -> String {
    let mut s = constants_wgsl();
    for (name, src) in ENSEMBLE_FILES {
        s.push_str(&format!("\n// ---- {name} ----\n"));
        s.push_str(src);
    }
    s
}
