// common.wgsl: declarations shared by every kernel; mirrors src/layout.rs (SimParams is checked
// against the Rust struct by tests/naga_layout.rs). The constants (NFIT, ring ids, model ids,
// SoA field indices, ...) are generated from src/layout.rs by src/shaders.rs and prepended.

struct SimParams {
    n_traj: u32,
    model: u32,
    method: u32,
    steps: u32,
    step0: u32,
    measure_step: u32,
    total_steps: u32,
    _pad0: u32,
    sec_k: u32,
    sec_from: u32,
    lyap: u32,
    lyap_from: u32,
    dt: real,
    omega_lo: real,
    omega_hi: real,
    diverge_bound: real,
    sec_c: real,
    sec_s: real,
    _pad3: real,
    _pad4: real,
}
