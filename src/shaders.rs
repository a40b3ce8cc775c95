//! Assembles each kernel's WGSL source: constants generated from `layout.rs`, then
//! `shaders/*.wgsl` concatenated in a fixed order, in one of two float types.
//!
//! The WGSL is written against `alias real`, which the header makes `f32` or `f64`, and calls
//! `rcos`, `rsin` and `ratan2`: the arithmetic versions of `shaders/real32.wgsl` in f32 (the
//! built-ins' precision is the driver's: Vulkan bounds them loosely) and of
//! `shaders/real64.wgsl` in f64 (Vulkan's GLSL.std.450 has no 64-bit Sin, Cos or Atan2).

use crate::config::Precision;
use crate::kernels::{real32, real64};
use crate::layout::*;

/// The WGSL files of the ensemble kernel, in assembly order (name, source).
pub const ENSEMBLE_FILES: [(&str, &str); 5] = [
    ("common.wgsl", include_str!("../shaders/common.wgsl")),
    ("rhs.wgsl", include_str!("../shaders/rhs.wgsl")),
    ("stepper.wgsl", include_str!("../shaders/stepper.wgsl")),
    ("phase_fit.wgsl", include_str!("../shaders/phase_fit.wgsl")),
    ("ensemble.wgsl", include_str!("../shaders/ensemble.wgsl")),
];

/// The f64 kernel's cos, sin and atan2 (twin: `kernels/real64.rs`), placed after the header.
pub const REAL64_FILE: (&str, &str) = ("real64.wgsl", include_str!("../shaders/real64.wgsl"));

/// The f32 kernel's cos, sin and atan2 (twin: `kernels/real32.rs`), placed after the header.
pub const REAL32_FILE: (&str, &str) = ("real32.wgsl", include_str!("../shaders/real32.wgsl"));

/// Entry point of the ensemble kernel (full steps).
pub const ENSEMBLE_ENTRY: &str = "main";
/// Entry point for steps before every trajectory's `fit_from` (integration only).
pub const ENSEMBLE_INTEGRATE_ENTRY: &str = "main_integrate";

fn upper(name: &str) -> String {
    name.to_ascii_uppercase()
}

/// The `const` declarations every kernel sees, generated from the Rust tables, for kernels in
/// `precision`.
pub fn constants_wgsl(precision: Precision) -> String {
    let mut s = String::from("// generated from src/layout.rs by src/shaders.rs\n");
    let (real, real_max, tiny) = match precision {
        Precision::F32 => (
            "f32",
            f32::MAX as f64,
            <f32 as crate::kernels::real::Real>::TINY as f64,
        ),
        Precision::F64 => ("f64", f64::MAX, <f64 as crate::kernels::real::Real>::TINY),
    };
    s.push_str(&format!("alias real = {real};\n"));
    let u =
        |s: &mut String, name: &str, v: u32| s.push_str(&format!("const {name}: u32 = {v}u;\n"));
    u(&mut s, "NFIT", NFIT as u32);
    u(&mut s, "RING_LEN", RING_LEN as u32);
    u(&mut s, "RING_XC", RING_XC);
    u(&mut s, "RING_XS", RING_XS);
    u(&mut s, "RING_F", RING_F);
    u(&mut s, "RING_X2C", RING_X2C);
    u(&mut s, "RING_X2S", RING_X2S);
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
    u(&mut s, "BIND_SECTIONS", BIND_SECTIONS);
    u(&mut s, "LYAP_EVERY", LYAP_EVERY);
    u(&mut s, "BIND_SECTION_STEPS", BIND_SECTION_STEPS);
    for (k, f) in PARAM_FIELDS.iter().enumerate() {
        u(&mut s, &format!("P_{}", upper(f)), k as u32);
    }
    for (k, f) in STATE_F_FIELDS.iter().enumerate() {
        u(&mut s, &format!("SF_{}", upper(f)), k as u32);
    }
    for (k, f) in STATE_U_FIELDS.iter().enumerate() {
        u(&mut s, &format!("SU_{}", upper(f)), k as u32);
    }
    for (k, f) in SECTION_FIELDS.iter().enumerate() {
        u(&mut s, &format!("SEC_{}", upper(f)), k as u32);
    }
    let list = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:?}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    s.push_str(&format!(
        "const BASIS_COS = array<real, {NFIT}>({});\nconst BASIS_SIN = array<real, {NFIT}>({});\n",
        list(&crate::kernels::phase_fit::BASIS_COS),
        list(&crate::kernels::phase_fit::BASIS_SIN)
    ));
    s.push_str(&format!(
        "const SMALL_COS = array<real, 6>({});\nconst SMALL_SIN = array<real, 6>({});\n\
         const SMALL_ANGLE: real = {:?};\n",
        list(&crate::kernels::phase_fit::SMALL_COS),
        list(&crate::kernels::phase_fit::SMALL_SIN),
        crate::kernels::phase_fit::SMALL_ANGLE
    ));
    s.push_str(&format!(
        "const TWO_PI: real = {:?};\nconst PI: real = {:?};\nconst FRAC_1_PI: real = {:?};\n\
         const TINY: real = {:e};\nconst REAL_MAX: real = {:e};\nconst LYAP_SCALE: real = {:e};\n",
        std::f64::consts::TAU,
        std::f64::consts::PI,
        std::f64::consts::FRAC_1_PI,
        tiny,
        real_max,
        LYAP_SCALE
    ));
    s
}

/// The f64 kernel's math constants, from `kernels/real64.rs`.
fn real64_constants() -> String {
    let mut s = String::from("// generated from src/kernels/real64.rs by src/shaders.rs\n");
    let mut c = |name: String, v: f64| s.push_str(&format!("const {name}: f64 = {v:?};\n"));
    let tables: [(&str, &[f64]); 5] = [
        ("SIN_COEF", &real64::SIN_COEF),
        ("COS_COEF", &real64::COS_COEF),
        ("ATAN_COEF", &real64::ATAN_COEF),
        ("ATAN_HI", &real64::ATAN_HI),
        ("ATAN_LO", &real64::ATAN_LO),
    ];
    for (name, t) in tables {
        for (k, v) in t.iter().enumerate() {
            c(format!("{name}_{k}"), *v);
        }
    }
    for (name, v) in [
        ("RED_PIO2_HI", real64::RED_PIO2_HI),
        ("RED_PIO2_LO", real64::RED_PIO2_LO),
        ("TWO_OVER_PI", real64::TWO_OVER_PI),
        ("PIO2_HI", real64::PIO2_HI),
        ("PIO2_LO", real64::PIO2_LO),
        ("PI_HI", real64::PI_HI),
        ("PI_LO", real64::PI_LO),
    ] {
        c(name.to_string(), v);
    }
    s
}

/// The f32 kernel's math constants, from `kernels/real32.rs`: each f32 written as the f64 it
/// equals exactly, so that the literal reads back as the twin's f32 without a double rounding.
fn real32_constants() -> String {
    let mut s = String::from("// generated from src/kernels/real32.rs by src/shaders.rs\n");
    let mut c = |name: String, v: f32| {
        s.push_str(&format!("const R32_{name}: f32 = {:?};\n", v as f64));
    };
    let tables: [(&str, &[f32]); 4] = [
        ("SIN_COEF", &real32::SIN_COEF),
        ("COS_COEF", &real32::COS_COEF),
        ("ATAN_COEF", &real32::ATAN_COEF),
        ("RED_PIO2", &real32::RED_PIO2),
    ];
    for (name, t) in tables {
        for (k, v) in t.iter().enumerate() {
            c(format!("{name}_{k}"), *v);
        }
    }
    for (name, v) in [
        ("TWO_OVER_PI", real32::TWO_OVER_PI),
        ("TAN_PI8", real32::TAN_PI8),
        ("PIO4_HI", real32::PIO4_HI),
        ("PIO4_LO", real32::PIO4_LO),
        ("PIO2_HI", real32::PIO2_HI),
        ("PIO2_LO", real32::PIO2_LO),
        ("PI_HI", real32::PI_HI),
        ("PI_LO", real32::PI_LO),
    ] {
        c(name.to_string(), v);
    }
    s
}

/// `rcos`, `rsin`, `ratan2` for the kernel's float type.
fn real_functions(precision: Precision) -> String {
    let (c, s, a) = match precision {
        Precision::F32 => ("cos32", "sin32", "atan2_32"),
        Precision::F64 => ("cos64", "sin64", "atan2_64"),
    };
    format!(
        "fn rcos(a: real) -> real {{ return {c}(a); }}\n\
         fn rsin(a: real) -> real {{ return {s}(a); }}\n\
         fn ratan2(y: real, x: real) -> real {{ return {a}(y, x); }}\n"
    )
}

/// The assembled WGSL of the ensemble kernel in `precision`.
pub fn ensemble_source(precision: Precision) -> String {
    let mut s = constants_wgsl(precision);
    if precision == Precision::F64 {
        s.push_str(&real64_constants());
        s.push_str(&format!("\n// ---- {} ----\n", REAL64_FILE.0));
        s.push_str(REAL64_FILE.1);
    } else {
        s.push_str(&real32_constants());
        s.push_str(&format!("\n// ---- {} ----\n", REAL32_FILE.0));
        s.push_str(REAL32_FILE.1);
    }
    s.push_str(&real_functions(precision));
    for (name, src) in ENSEMBLE_FILES {
        s.push_str(&format!("\n// ---- {name} ----\n"));
        s.push_str(src);
    }
    s
}
