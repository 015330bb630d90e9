/* The CPG network of eq. 9 (Hameed et al. 2025, Sec. 3.2), integrated natively.
 *
 * Mirrors bcfrepl.cpg.CPG.rollout_numpy (same equations, same RK4 step; the coupling sines
 * are expanded by the angle-difference identity and the RK4 stages' sines are the step's sines
 * rotated by the stage's small phase increment, so the two agree to rounding, 1e-12). Python calls
 * this through ctypes once per chunk of physics steps, so no Python runs per substep.
 *
 * Per robot b, N oscillators; state s = [phase(N), u(N), du(N), d(N), dd(N)],
 * set points sp = [freq_hz, psi(N-1), U(N), D(N)].
 *   dphase_i = 2 pi f + w u_{i-1} sin(phase_{i-1} - phase_i - psi_{i-1})
 *                     + w u_{i+1} sin(phase_{i+1} - phase_i + psi_i)
 *   ddu_i = c1 (c1/4 (U_i - u_i) - du_i),  ddd_i = c2 (c2/4 (D_i - d_i) - dd_i)
 *   alpha_i = u_i sin(phase_i) + d_i
 */
#include <math.h>
#include <string.h>

#define MAXN 32
static const double TWO_PI = 6.283185307179586476925286766559;

/* sin and cos of a small angle x by their Taylor series, short for |x| < 0.03 and long for
 * |x| < 0.3 (either way the first omitted term is below 1e-19: exact to rounding; reciprocal
 * constants, no divisions); a larger x falls back to libm. */
static inline void sincos_small(double x, double *s, double *c) {
  if (fabs(x) < 0.03) { /* the usual case: a stage's increment is ~2 pi f dt / 2 = 0.006 at 1 Hz, 2 ms */
    const double x2 = x * x;
    *s = x * (1 - x2 * (1.0 / 6) * (1 - x2 * (1.0 / 20) * (1 - x2 * (1.0 / 42))));
    *c = 1 - x2 * 0.5 * (1 - x2 * (1.0 / 12) * (1 - x2 * (1.0 / 30) * (1 - x2 * (1.0 / 56))));
  } else if (fabs(x) < 0.3) {
    const double x2 = x * x;
    *s = x * (1 - x2 * (1.0 / 6) * (1 - x2 * (1.0 / 20) * (1 - x2 * (1.0 / 42) * (1 - x2 * (1.0 / 72) *
         (1 - x2 * (1.0 / 110) * (1 - x2 * (1.0 / 156)))))));
    *c = 1 - x2 * 0.5 * (1 - x2 * (1.0 / 12) * (1 - x2 * (1.0 / 30) * (1 - x2 * (1.0 / 56) * (1 - x2 * (1.0 / 90) *
         (1 - x2 * (1.0 / 132) * (1 - x2 * (1.0 / 182)))))));
  } else {
    *s = sin(x);
    *c = cos(x);
  }
}

/* The right-hand side at the state s, given sn[i] = sin(phase_i), cs[i] = cos(phase_i).
 * sin(a - b - psi) = (sin a cos b - cos a sin b) cos psi - (cos a cos b + sin a sin b) sin psi:
 * the couplings need only each oscillator's own sin and cos, once per neighbour pair. */
static void deriv(int N, const double *s, const double *sn, const double *cs, const double *sp,
                  const double *cpsi, const double *spsi, double c1, double c2, double w, double *ds) {
  const double *u = s + N, *du = s + 2 * N, *d = s + 3 * N, *dd = s + 4 * N;
  const double f = sp[0], *U = sp + N, *D = sp + 2 * N;
  /* per neighbour pair k: g_k = sin(ph_k - ph_{k+1} - psi_k); the pair's other term is
   * sin(ph_{k+1} - ph_k + psi_k) = -g_k exactly */
  double g[MAXN];
  for (int k = 0; k < N - 1; k++) {
    double sd = sn[k] * cs[k + 1] - cs[k] * sn[k + 1], cd = cs[k] * cs[k + 1] + sn[k] * sn[k + 1];
    g[k] = sd * cpsi[k] - cd * spsi[k];
  }
  for (int i = 0; i < N; i++) {
    double dph = TWO_PI * f;
    if (i > 0) dph += w * u[i - 1] * g[i - 1];        /* w u_{i-1} sin(ph_{i-1} - ph_i - psi_{i-1}) */
    if (i < N - 1) dph += w * u[i + 1] * (-g[i]);     /* w u_{i+1} sin(ph_{i+1} - ph_i + psi_i) */
    ds[i] = dph;
    ds[N + i] = du[i];
    ds[2 * N + i] = c1 * (c1 / 4.0 * (U[i] - u[i]) - du[i]);
    ds[3 * N + i] = dd[i];
    ds[4 * N + i] = c2 * (c2 / 4.0 * (D[i] - d[i]) - dd[i]);
  }
}

/* tmp = s + h k, and the sin/cos of tmp's phases by rotating the step's base sin/cos
 * (sn0, cs0) by h k_phase: sin(a + x) = sin a cos x + cos a sin x. No libm call per RK4 stage. */
static void stage(int N, const double *s, const double *k, double h, const double *sn0, const double *cs0,
                  double *tmp, double *sn, double *cs) {
  for (int j = 0; j < 5 * N; j++) tmp[j] = s[j] + h * k[j];
  for (int i = 0; i < N; i++) {
    double sx, cx;
    sincos_small(h * k[i], &sx, &cx);
    sn[i] = sn0[i] * cx + cs0[i] * sx;
    cs[i] = cs0[i] * cx - sn0[i] * sx;
  }
}

/* state: (B, 5N) updated in place; setpoints: (B, 3N); alpha: (B, nsteps, N) out. */
int bcf_cpg_rollout(int B, int N, int nsteps, double dt, double c1, double c2, double w,
                    double *state, const double *setpoints, double *alpha) {
  if (N > MAXN || N < 1) return -1;
  const int M = 5 * N;
  double k1[5 * MAXN], k2[5 * MAXN], k3[5 * MAXN], k4[5 * MAXN], tmp[5 * MAXN];
  double cpsi[MAXN], spsi[MAXN], sn0[MAXN], cs0[MAXN], sn[MAXN], cs[MAXN];
  for (int b = 0; b < B; b++) {
    double *s = state + (long)b * M;
    const double *sp = setpoints + (long)b * 3 * N;
    for (int i = 0; i < N - 1; i++) { cpsi[i] = cos(sp[1 + i]); spsi[i] = sin(sp[1 + i]); }
    for (int k = 0; k < nsteps; k++) {
      double *out = alpha + ((long)b * nsteps + k) * N;
      for (int i = 0; i < N; i++) { sn0[i] = sin(s[i]); cs0[i] = cos(s[i]); }
      for (int i = 0; i < N; i++) out[i] = s[N + i] * sn0[i] + s[3 * N + i];
      deriv(N, s, sn0, cs0, sp, cpsi, spsi, c1, c2, w, k1);
      stage(N, s, k1, 0.5 * dt, sn0, cs0, tmp, sn, cs);
      deriv(N, tmp, sn, cs, sp, cpsi, spsi, c1, c2, w, k2);
      stage(N, s, k2, 0.5 * dt, sn0, cs0, tmp, sn, cs);
      deriv(N, tmp, sn, cs, sp, cpsi, spsi, c1, c2, w, k3);
      stage(N, s, k3, dt, sn0, cs0, tmp, sn, cs);
      deriv(N, tmp, sn, cs, sp, cpsi, spsi, c1, c2, w, k4);
      for (int j = 0; j < M; j++) s[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
      /* keep phases bounded; a common multiple of 2 pi per oscillator changes nothing */
      for (int i = 0; i < N; i++) if (s[i] > 1.0e4 || s[i] < -1.0e4) s[i] = fmod(s[i], TWO_PI);
    }
  }
  return 0;
}
