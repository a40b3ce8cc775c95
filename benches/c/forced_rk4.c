/* The hand-vectorised C reference loop for the CPU backend's forced f32 throughput
 * (scripts/c-loop.sh builds and times it against `duffsweep sweep` on the same work).
 *
 * The same work as the forced f32 row of `duffsweep bench`: N trajectories, Ω = 0.5…3.5
 * (linspace), f0 = 1, Q⁻¹ = 0.1, α = 1, β = 0.4/3 (β̃ = 0.1), from x = 1, v = 0, RK4 with
 * dt = 0.01 for S steps, the drive's phasor rotated by (cos Ωdt/2, sin Ωdt/2) at the stages and
 * re-normalised once a step exactly as `kernels::stepper::step_mech` does (101 flops a step), and
 * the peak |x| over the last max(S·dt/4, 60) time units (or T_MEASURE). What the loop leaves out
 * that the kernel does: the divergence test, the phase fit and its observables, the rows.
 *
 * How it is written to be fast: GCC vector types of one register's floats (16 where the
 * compiler targets AVX-512, i.e. -march=native on a CPU that has it; else 8, AVX2), two groups
 * interleaved in every step (two independent dependency chains hide latency), FMA contraction
 * (-ffp-contract=fast), OpenMP over blocks of two registers' trajectories.
 *
 * Usage: forced_rk4 N STEPS [K [T_MEASURE]]. Output (stdout, one line): trajectories, steps,
 * seconds, trajectory-steps/s, a checksum (the sum of the peaks) and the vector width W; with K > 0, also the peaks
 * of every K-th trajectory, one per line, to compare with the sweep's `peak` column. T_MEASURE
 * replaces the peak's window max(STEPS·dt/4, 60).
 */
#include <math.h>
#include <omp.h>
#include <stdio.h>
#include <stdlib.h>

#ifdef __AVX512F__
#define W 16 /* floats per vector: one AVX-512 register */
#else
#define W 8 /* one AVX2 register */
#endif
typedef float vf __attribute__((vector_size(4 * W)));
typedef int vi __attribute__((vector_size(4 * W)));
#ifndef G
#define G 2 /* interleaved groups of W lanes (-DG=1 for one) */
#endif
#define LANES (W * G)

static inline vf splat(float a) { return (vf){} + a; }

static inline vf vabs(vf a) { return (vf)((vi)a & 0x7fffffff); }

static inline vf vmax(vf a, vf b) {
    vi m = a > b;
    return (vf)(((vi)a & m) | ((vi)b & ~m));
}

int main(int argc, char **argv) {
    long n = argc > 1 ? atol(argv[1]) : 65536;
    long steps = argc > 2 ? atol(argv[2]) : 20000;
    long every = argc > 3 ? atol(argv[3]) : 0;
    double t_meas_arg = argc > 4 ? atof(argv[4]) : 0.0;
    if (n < LANES || n % LANES != 0 || steps < 1) {
        fprintf(stderr, "usage: forced_rk4 N STEPS [K]: N a multiple of %d\n", LANES);
        return 2;
    }
    const float dt = 0.01f, half = dt * 0.5f, w6 = dt * (1.0f / 6.0f);
    const vf f0 = splat(1.0f), q = splat(0.1f), al = splat(1.0f), be = splat((float)(0.4 / 3.0));
    double t_end = steps * 0.01, t_meas = t_meas_arg > 0.0 ? t_meas_arg : fmax(t_end / 4.0, 60.0);
    if (t_meas > t_end) t_meas = t_end;
    long measure_step = (long)llround((t_end - t_meas) / 0.01);
    float *peaks = malloc(sizeof(float) * n);
    double t0 = omp_get_wtime();
#pragma omp parallel for schedule(static)
    for (long b = 0; b < n / LANES; b++) {
        vf x[G], v[G], cd[G], sd[G], rc[G], rs[G], pk[G];
        for (int g = 0; g < G; g++) {
            for (int l = 0; l < W; l++) {
                long i = b * LANES + g * W + l;
                double om = 0.5 + 3.0 * (double)i / (double)(n - 1);
                rc[g][l] = (float)cos(om * 0.01 * 0.5);
                rs[g][l] = (float)sin(om * 0.01 * 0.5);
            }
            x[g] = splat(1.0f);
            v[g] = splat(0.0f);
            cd[g] = splat(1.0f);
            sd[g] = splat(0.0f);
            pk[g] = splat(0.0f);
        }
        for (long s = 0; s < steps; s++) {
            for (int g = 0; g < G; g++) {
                vf ch = cd[g] * rc[g] - sd[g] * rs[g], sh = sd[g] * rc[g] + cd[g] * rs[g];
                vf c1 = ch * rc[g] - sh * rs[g], s1 = sh * rc[g] + ch * rs[g];
                vf x0 = x[g], v0 = v[g];
                vf a1 = f0 * cd[g] - q * v0 - al * x0 - be * x0 * x0 * x0;
                vf xa = x0 + half * v0, va = v0 + half * a1;
                vf a2 = f0 * ch - q * va - al * xa - be * xa * xa * xa;
                vf xb = x0 + half * va, vb = v0 + half * a2;
                vf a3 = f0 * ch - q * vb - al * xb - be * xb * xb * xb;
                vf xc = x0 + dt * vb, vc = v0 + dt * a3;
                vf a4 = f0 * c1 - q * vc - al * xc - be * xc * xc * xc;
                x[g] = x0 + w6 * (v0 + 2.0f * (va + vb) + vc);
                v[g] = v0 + w6 * (a1 + 2.0f * (a2 + a3) + a4);
                vf gn = (3.0f - (c1 * c1 + s1 * s1)) * 0.5f;
                cd[g] = c1 * gn;
                sd[g] = s1 * gn;
            }
            if (s >= measure_step)
                for (int g = 0; g < G; g++) pk[g] = vmax(pk[g], vabs(x[g]));
        }
        for (int g = 0; g < G; g++)
            for (int l = 0; l < W; l++) peaks[b * LANES + g * W + l] = pk[g][l];
    }
    double secs = omp_get_wtime() - t0;
    double sum = 0.0;
    for (long i = 0; i < n; i++) sum += peaks[i];
    printf("%ld %ld %.4f %.4e %.6e %d\n", n, steps, secs, (double)n * steps / secs, sum, W);
    if (every > 0)
        for (long i = 0; i < n; i += every) printf("%ld %.7e\n", i, peaks[i]);
    free(peaks);
    return 0;
}
