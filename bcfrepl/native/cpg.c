/* The CPG network of eq. 9 (Hameed et al. 2025, Sec. 3.2), integrated natively.
 *
 * Mirrors bcfrepl.cpg.CPG.rollout_numpy (same equations, same RK4 step; the coupling sines
 * are expanded by the angle-difference identity, so the two agree to rounding, 1e-12). Python calls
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

/* sin(a - b - psi) = (sin a cos b - cos a sin b) cos psi - (cos a cos b + sin a sin b) sin psi:
 * one sin and one cos per oscillator per stage instead of two sines per coupling. */
static void deriv(int N, const double *s, const double *sp, const double *cpsi, const double *spsi,
                  double c1, double c2, double w, double *ds) {
  const double *ph = s, *u = s + N, *du = s + 2 * N, *d = s + 3 * N, *dd = s + 4 * N;
  const double f = sp[0], *U = sp + N, *D = sp + 2 * N;
  double sn[MAXN], cs[MAXN];
  for (int i = 0; i < N; i++) { sn[i] = sin(ph[i]); cs[i] = cos(ph[i]); }
  for (int i = 0; i < N; i++) {
    double dph = TWO_PI * f;
    if (i > 0) { /* w u_{i-1} sin(ph_{i-1} - ph_i - psi_{i-1}) */
      double sd = sn[i - 1] * cs[i] - cs[i - 1] * sn[i], cd = cs[i - 1] * cs[i] + sn[i - 1] * sn[i];
      dph += w * u[i - 1] * (sd * cpsi[i - 1] - cd * spsi[i - 1]);
    }
    if (i < N - 1) { /* w u_{i+1} sin(ph_{i+1} - ph_i + psi_i) */
      double sd = sn[i + 1] * cs[i] - cs[i + 1] * sn[i], cd = cs[i + 1] * cs[i] + sn[i + 1] * sn[i];
      dph += w * u[i + 1] * (sd * cpsi[i] + cd * spsi[i]);
    }
    ds[i] = dph;
    ds[N + i] = du[i];
    ds[2 * N + i] = c1 * (c1 / 4.0 * (U[i] - u[i]) - du[i]);
    ds[3 * N + i] = dd[i];
    ds[4 * N + i] = c2 * (c2 / 4.0 * (D[i] - d[i]) - dd[i]);
  }
}

/* state: (B, 5N) updated in place; setpoints: (B, 3N); alpha: (B, nsteps, N) out. */
int bcf_cpg_rollout(int B, int N, int nsteps, double dt, double c1, double c2, double w,
                    double *state, const double *setpoints, double *alpha) {
  if (N > MAXN || N < 1) return -1;
  const int M = 5 * N;
  double k1[5 * MAXN], k2[5 * MAXN], k3[5 * MAXN], k4[5 * MAXN], tmp[5 * MAXN];
  double cpsi[MAXN], spsi[MAXN];
  for (int b = 0; b < B; b++) {
    double *s = state + (long)b * M;
    const double *sp = setpoints + (long)b * 3 * N;
    for (int i = 0; i < N - 1; i++) { cpsi[i] = cos(sp[1 + i]); spsi[i] = sin(sp[1 + i]); }
    for (int k = 0; k < nsteps; k++) {
      double *out = alpha + ((long)b * nsteps + k) * N;
      for (int i = 0; i < N; i++) out[i] = s[N + i] * sin(s[i]) + s[3 * N + i];
      deriv(N, s, sp, cpsi, spsi, c1, c2, w, k1);
      for (int j = 0; j < M; j++) tmp[j] = s[j] + 0.5 * dt * k1[j];
      deriv(N, tmp, sp, cpsi, spsi, c1, c2, w, k2);
      for (int j = 0; j < M; j++) tmp[j] = s[j] + 0.5 * dt * k2[j];
      deriv(N, tmp, sp, cpsi, spsi, c1, c2, w, k3);
      for (int j = 0; j < M; j++) tmp[j] = s[j] + dt * k3[j];
      deriv(N, tmp, sp, cpsi, spsi, c1, c2, w, k4);
      for (int j = 0; j < M; j++) s[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
      /* keep phases bounded; a common multiple of 2 pi per oscillator changes nothing */
      for (int i = 0; i < N; i++) if (s[i] > 1.0e4 || s[i] < -1.0e4) s[i] = fmod(s[i], TWO_PI);
    }
  }
  return 0;
}
