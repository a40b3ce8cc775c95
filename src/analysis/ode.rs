//! Fixed-step Dormand–Prince 5(4) (the 5th-order solution; FSAL not used) for the exact
//! periodic orbits of `analysis::periodic`, generic over the kernels' [`Num`] so that it runs in
//! f64 and on [`Dual`](super::dual::Dual) numbers (derivatives of the end state with respect to
//! the initial state and the frequency: the shooting Jacobian and the monodromy matrix). A fixed
//! step makes the discrete flow a smooth function of its inputs, which Newton needs. No WGSL twin.

use crate::kernels::real::Num;

const C: [f64; 7] = [0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0];
const A: [[f64; 6]; 7] = [
    [0.0; 6],
    [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
    [
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
        0.0,
        0.0,
    ],
    [
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
        0.0,
    ],
    [
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
    ],
];
const B: [f64; 7] = [
    35.0 / 384.0,
    0.0,
    500.0 / 1113.0,
    125.0 / 192.0,
    -2187.0 / 6784.0,
    11.0 / 84.0,
    0.0,
];

/// Stages per step.
pub const STAGES: usize = 7;

/// The drive's phase at stage `s` of step `step` of `n`: θ = 2π (step + c_s)/n.
#[inline]
pub fn stage_theta(step: usize, s: usize, n: usize) -> f64 {
    std::f64::consts::TAU * (step as f64 + C[s]) / n as f64
}

/// Integrates y' = f(i, θ, y) over n steps of size h, where θ = [`stage_theta`] is the phase of
/// the drive at the stage time (the drive completes one period over the n steps) and
/// i = step·[`STAGES`] + stage indexes the stage (for tables of functions of θ). `observe(k, y)`
/// is called at every step end (k = 1..=n). Generic over `f` so that it inlines.
pub fn dopri5_period<T: Num, const M: usize, F: Fn(usize, f64, &[T; M]) -> [T; M]>(
    f: &F,
    y0: [T; M],
    h: T,
    n: usize,
    observe: &mut dyn FnMut(usize, &[T; M]),
) -> [T; M] {
    let mut y = y0;
    let mut k = [[T::cst(0.0); M]; STAGES];
    // h·a and h·b once per call (the same products as in the loop).
    let ah: [[T; 6]; STAGES] =
        std::array::from_fn(|s| std::array::from_fn(|j| h * T::cst(A[s][j])));
    let bh: [T; STAGES] = std::array::from_fn(|s| h * T::cst(B[s]));
    for step in 0..n {
        for s in 0..STAGES {
            let mut ys = y;
            for (j, kj) in k.iter().enumerate().take(s) {
                if A[s][j] != 0.0 {
                    let a = ah[s][j];
                    for i in 0..M {
                        ys[i] += a * kj[i];
                    }
                }
            }
            k[s] = f(step * STAGES + s, stage_theta(step, s, n), &ys);
        }
        for (s, ks) in k.iter().enumerate() {
            if B[s] != 0.0 {
                let b = bh[s];
                for i in 0..M {
                    y[i] += b * ks[i];
                }
            }
        }
        observe(step + 1, &y);
    }
    y
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn fifth_order_on_a_harmonic_oscillator() {
        // y'' = −y over one period 2π: exact return to (1, 0); error ∝ h⁵ overall.
        let f = |_: usize, _: f64, y: &[f64; 2]| [y[1], -y[0]];
        let err = |n: usize| {
            let y = dopri5_period(
                &f,
                [1.0, 0.0],
                std::f64::consts::TAU / n as f64,
                n,
                &mut |_, _| {},
            );
            ((y[0] - 1.0).powi(2) + y[1].powi(2)).sqrt()
        };
        let (e1, e2) = (err(50), err(100));
        let order = (e1 / e2).log2();
        assert!(order > 4.7 && order < 6.3, "order {order} ({e1:e}, {e2:e})");
        assert!(err(400) < 1e-10);
    }
}
