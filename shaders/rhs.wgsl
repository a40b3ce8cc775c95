// rhs.wgsl, Rust twin: src/kernels/rhs.rs
// right-hand sides of the models.

struct TrajParams {
    phi0: real,
    f0: real,
    omega_drive: real,
    alpha: real,
    q_inv: real,
    beta: real,
    omega2: real,
    q2_inv: real,
    j1: real,
    j2: real,
}

// ẍ1 = f0·drive_c − Q⁻¹ v − α x − β x³ + J1 x2, fused as the twin fuses it
fn accel1(p: TrajParams, x: real, v: real, x2: real, drive_c: real) -> real {
    let rest = fma(p.f0, drive_c, fma(-p.q_inv, v, p.j1 * x2));
    return fma(-x, fma(p.beta, x * x, p.alpha), rest);
}

// ẍ2 = ω2² (J2 x1 − x2) − ω2 Q2⁻¹ v2
fn accel2(p: TrajParams, x1: real, x2: real, v2: real) -> real {
    return fma(p.omega2 * p.omega2, fma(p.j2, x1, -x2), -(p.omega2 * p.q2_inv) * v2);
}

// linearisation of accel1 (the force a given function of time); unfused, as in the twin
fn daccel1(p: TrajParams, x: real, dx: real, dv: real, dx2: real) -> real {
    return -(p.q_inv * dv) - (p.alpha + 3.0 * p.beta * x * x) * dx + p.j1 * dx2;
}

// linearisation of accel2
fn daccel2(p: TrajParams, dx1: real, dx2: real, dv2: real) -> real {
    return p.omega2 * p.omega2 * (p.j2 * dx1 - dx2) - p.omega2 * p.q2_inv * dv2;
}
