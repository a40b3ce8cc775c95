//! Every struct and index table the GPU sees, declared once.
//!
//! `SimParams` (f32) and `SimParamsF64` are the uniform of `shaders/ensemble.wgsl` in its two
//! float types, declared once by one macro (its WGSL declaration lives in
//! `shaders/common.wgsl` and is checked against this one by `tests/naga_layout.rs`). The
//! structure-of-arrays tables (`PARAM_FIELDS`, `STATE_F_FIELDS`, `STATE_U_FIELDS`) and the fit
//! constants are emitted into the WGSL source by `shaders.rs` from these Rust definitions, so they
//! cannot drift apart.

use bytemuck::{Pod, Zeroable};

/// Slots per period of the sliding phase fit (one ring slot per 2π/NFIT of basis phase).
pub const NFIT: usize = 16;
/// Ring storage per trajectory, `NFIT` entries per ring (ring `id` at offset `id * NFIT`): the
/// slot integrals ∫ x cos θ dθ and ∫ x sin θ dθ (ids 0, 1), the force at the slot boundaries
/// (2), the slot integrals of x2 (3, 4), Δβ (5); then the sample times, `2 * NFIT` long, at
/// offset `RING_T * NFIT`.
pub const RING_LEN: usize = 8 * NFIT;
pub const RING_XC: u32 = 0;
pub const RING_XS: u32 = 1;
pub const RING_F: u32 = 2;
pub const RING_X2C: u32 = 3;
pub const RING_X2S: u32 = 4;
pub const RING_DB: u32 = 5;
pub const RING_T: u32 = 6;
/// Length of the sample-time ring (two periods of samples).
pub const NTIME: usize = 2 * NFIT;

/// Invocations per workgroup of the ensemble kernel (1-D).
pub const WORKGROUP_SIZE: u32 = 64;

/// Model ids as the kernels see them.
pub const MODEL_FORCED: u32 = 0;
pub const MODEL_SELF_SUSTAINED: u32 = 1;
pub const MODEL_COUPLED: u32 = 2;
/// Integration scheme ids.
pub const METHOD_RK4: u32 = 0;
pub const METHOD_RK2: u32 = 1;
/// Integer status kept in the state: running (finite so far) or diverged (stopped).
pub const STATUS_RUNNING: u32 = 0;
pub const STATUS_DIVERGED: u32 = 1;

/// Declares the per-dispatch uniform of the ensemble kernel for one float type (the WGSL
/// declaration is `struct SimParams` in common.wgsl, whose float members are `real`).
macro_rules! sim_params {
    ($(#[$doc:meta])* $name:ident, $real:ty, $size:expr) => {
        $(#[$doc])*
        #[repr(C)]
        #[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
        pub struct $name {
            /// Trajectories in this chunk (the SoA stride).
            pub n_traj: u32,
            /// `MODEL_*`.
            pub model: u32,
            /// `METHOD_*`.
            pub method: u32,
            /// Steps to take in this dispatch.
            pub steps: u32,
            /// Global index of the first step of this dispatch.
            pub step0: u32,
            /// Global step index from which observables are measured.
            pub measure_step: u32,
            /// Total steps of the run (the measurement's halves split at its midpoint).
            pub total_steps: u32,
            pub _pad0: u32,
            /// Section ring length K per trajectory (`--sections`); 0: no sections.
            pub sec_k: u32,
            /// Global step index from which section crossings are recorded.
            pub sec_from: u32,
            /// 1: the tangent is integrated and renormalised (`--lyapunov`), 0: not.
            pub lyap: u32,
            /// Global step index from which the tangent's growth is accumulated.
            pub lyap_from: u32,
            /// Time step.
            pub dt: $real,
            /// Lower end of the band Ω̂ is clamped to.
            pub omega_lo: $real,
            /// Upper end of the band Ω̂ is clamped to.
            pub omega_hi: $real,
            /// |x| (or |x2|) beyond this marks a trajectory diverged.
            pub diverge_bound: $real,
            /// (cos ψ, sin ψ) of the section's force phase ψ (`--section-phase`).
            pub sec_c: $real,
            pub sec_s: $real,
            pub _pad3: $real,
            pub _pad4: $real,
        }

        const _: () = assert!(std::mem::size_of::<$name>() == $size);
        const _: () = assert!(std::mem::size_of::<$name>() % 16 == 0);

        impl $name {
            /// Offsets of the members, for the naga check.
            pub fn offsets() -> Vec<(&'static str, usize)> {
                use std::mem::offset_of;
                vec![
                    ("n_traj", offset_of!($name, n_traj)),
                    ("model", offset_of!($name, model)),
                    ("method", offset_of!($name, method)),
                    ("steps", offset_of!($name, steps)),
                    ("step0", offset_of!($name, step0)),
                    ("measure_step", offset_of!($name, measure_step)),
                    ("total_steps", offset_of!($name, total_steps)),
                    ("_pad0", offset_of!($name, _pad0)),
                    ("sec_k", offset_of!($name, sec_k)),
                    ("sec_from", offset_of!($name, sec_from)),
                    ("lyap", offset_of!($name, lyap)),
                    ("lyap_from", offset_of!($name, lyap_from)),
                    ("dt", offset_of!($name, dt)),
                    ("omega_lo", offset_of!($name, omega_lo)),
                    ("omega_hi", offset_of!($name, omega_hi)),
                    ("diverge_bound", offset_of!($name, diverge_bound)),
                    ("sec_c", offset_of!($name, sec_c)),
                    ("sec_s", offset_of!($name, sec_s)),
                    ("_pad3", offset_of!($name, _pad3)),
                    ("_pad4", offset_of!($name, _pad4)),
                ]
            }
        }
    };
}

sim_params!(
    /// Per-dispatch uniform of the f32 ensemble kernel. Mirrors `struct SimParams` in common.wgsl.
    SimParams,
    f32,
    80
);
sim_params!(
    /// Per-dispatch uniform of the f64 ensemble kernel (`real` = f64 in common.wgsl).
    SimParamsF64,
    f64,
    112
);

/// Per-trajectory parameters, stored SoA: field `k` of trajectory `i` at `k * n + i`.
pub const PARAM_FIELDS: [&str; 10] = [
    "phi0",
    "f0",
    "omega_drive",
    "alpha",
    "q_inv",
    "beta",
    "omega2",
    "q2_inv",
    "j1",
    "j2",
];

/// Float state of a trajectory, stored SoA in this order (`Traj` in kernels/ensemble.rs and in
/// ensemble.wgsl load and store these fields in exactly this order).
pub const STATE_F_FIELDS: [&str; 61] = [
    "x",
    "v",
    "x2",
    "v2",
    "cd",
    "sd",
    "rc",
    "rs",
    "omega_hat",
    "u",
    "gc",
    "gs",
    "kxc",
    "kxs",
    "k2c",
    "k2s",
    "sum_xc",
    "sum_xs",
    "sum_fc",
    "sum_fs",
    "sum_2c",
    "sum_2s",
    "sum_db",
    "acc_xc",
    "acc_xs",
    "acc_fc",
    "acc_fs",
    "acc_2c",
    "acc_2s",
    "acc_db",
    "prev_off",
    "beta_prev",
    "amp",
    "rate",
    "peak",
    "phase_acc",
    "phase_c",
    "time_acc",
    "time_c",
    "phase_at0",
    "time_at0",
    "phase_at1",
    "time_at1",
    "phase_at2",
    "time_at2",
    "phase_at3",
    "time_at3",
    "rmin1",
    "rmax1",
    "amin1",
    "amax1",
    "rmin2",
    "rmax2",
    "amin2",
    "amax2",
    "tx",
    "tv",
    "tx2",
    "tv2",
    "lyap_m",
    "lyap_e",
];
/// Integer state of a trajectory, stored SoA in this order.
pub const STATE_U_FIELDS: [&str; 8] = [
    "head",
    "count",
    "status",
    "nmeas",
    "steps_done",
    "nloc",
    "fit_from",
    "sec_n",
];

/// Steps between renormalisations of the tangent (`--lyapunov`).
pub const LYAP_EVERY: u32 = 32;
/// The tangent's accumulated growth is kept as lyap_m · LYAP_SCALE^lyap_e, lyap_m brought back
/// into [1/LYAP_SCALE, LYAP_SCALE] by a power of two: products only, no logarithm in a kernel
/// (WGSL has none for f64).
pub const LYAP_SCALE: f64 = 1152921504606846976.0; // 2^60

/// Floats of one recorded section crossing, in this order: the crossing's fraction s of its
/// step, then x, v, x2, v2 there. Entry j of trajectory i, field f, is at (f·K + j)·n + i; its
/// step index is in the section-steps buffer at j·n + i.
pub const SECTION_FIELDS: [&str; 5] = ["s", "x", "v", "x2", "v2"];
/// Indices into [`SECTION_FIELDS`] (the WGSL's `SEC_*` are generated from the table).
pub const SEC_S: u32 = 0;
pub const SEC_X: u32 = 1;
pub const SEC_V: u32 = 2;
pub const SEC_X2: u32 = 3;
pub const SEC_V2: u32 = 4;

/// Binding numbers of the ensemble kernel (group 0).
pub const BIND_SIM: u32 = 0;
pub const BIND_PARAMS: u32 = 1;
pub const BIND_STATE_F: u32 = 2;
pub const BIND_STATE_U: u32 = 3;
pub const BIND_RINGS: u32 = 4;
pub const BIND_SECTIONS: u32 = 5;
pub const BIND_SECTION_STEPS: u32 = 6;

/// Bytes of GPU storage one trajectory needs (params + float state + integer state + rings), f32,
/// without sections (K sections add K·(4·SECTION_FIELDS.len() + 4) bytes).
pub const BYTES_PER_TRAJ: usize =
    4 * (PARAM_FIELDS.len() + STATE_F_FIELDS.len() + STATE_U_FIELDS.len() + RING_LEN);
/// The same for the f64 kernel (the floats double, the integers stay u32; K sections add
/// K·(8·SECTION_FIELDS.len() + 4) bytes).
pub const BYTES_PER_TRAJ_F64: usize =
    8 * (PARAM_FIELDS.len() + STATE_F_FIELDS.len() + RING_LEN) + 4 * STATE_U_FIELDS.len();
