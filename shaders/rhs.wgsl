// rhs.wgsl, Rust twin: src/kernels/rhs.rs
// right-hand sides of the models.

struct TrajParams {
    phi0: f32,
    f0: f32,
    omega_drive: f32,
    q_inv: f32,
    beta: f32,
    omega2: f32,
    q2_inv: f32,
    j1: f32,
    j2: f32,
}

// ẍ1 = f0·drive_c − Q⁻¹ v − x − β x³ + J1 x2
fn accel1(p: TrajParams, x: f32, v: f32, x2: f32, drive_c: f32) -> f32 {
    return p.f0 * drive_c - p.q_inv * v - x - p.beta * x * x * x + p.j1 * x2;
}

// ẍ2 = ω2² (J2 x1 − x2) − ω2 Q2⁻¹ v2
fn accel2(p: TrajParams, x1: f32, x2: f32, v2: f32) -> f32 {
    return p.omega2 * p.omega2 * (p.j2 * x1 - x2) - p.omega2 * p.q2_inv * v2;
}
