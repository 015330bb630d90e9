/* The thrust task's last-cycle measurements (Hameed et al. 2025, Sec. 3.3, eq. 10b), natively.
 *
 * After each control step the dm_control task reads, from the sensordata rows of the last
 * tail-beat cycle, F_a (the mean of the mount force's magnitude), the sign of the mean thrust
 * and the neighbour phase lags of the joint angles. In numpy that is a dozen small array
 * operations, each paying a cold cache right after the physics rollout; here it is one pass.
 * It computes exactly what bcfrepl.tasks.reward.cycle_mean_force_N and joint_lags_rad compute
 * (tests/test_tasks.py checks the two to 1e-12):
 *
 *   F_a = mean_t sqrt(Fx^2 + Fy^2),   mean Fx           (the robot's force = -load cell)
 *   (a_j, b_j) = P y_j  with P the (2, T) least-squares projector onto cos, sin (+ mean)
 *   phase_j = atan2(-b_j, a_j),  lag_k = wrap(phase_k - phase_{k+1}) in (-pi, pi]
 *
 * sd: (T, nsens) rows; fx_col/fy_col: load-cell columns (-1: no load cell, F_a = NaN);
 * q_cols: N joint-angle columns (N <= 32); P: (2, T) or NULL (no lags); out: [F_a, mean Fx, lags(N-1)].
 */
#include <math.h>
#include <stddef.h>

static const double PI = 3.141592653589793238462643383279;

int bcf_cycle_stats(int T, int nsens, const double *sd, int fx_col, int fy_col, int N, const int *q_cols,
                    const double *P, double *out) {
  if (N < 1 || N > 32 || T < 0) return -1;
  if (fx_col < 0 || T == 0) {
    out[0] = out[1] = (fx_col < 0 && T > 0) ? NAN : 0.0;
  } else {
    double sum_mag = 0.0, sum_fx = 0.0;
    for (int t = 0; t < T; t++) {
      const double fx = sd[(long)t * nsens + fx_col], fy = sd[(long)t * nsens + fy_col];
      sum_mag += sqrt(fx * fx + fy * fy);
      sum_fx += fx;
    }
    out[0] = sum_mag / T;
    out[1] = -sum_fx / T;
  }
  double a[32] = {0}, b[32] = {0};
  if (P == NULL) {
    for (int k = 0; k < N - 1; k++) out[2 + k] = 0.0;
    return 0;
  }
  for (int t = 0; t < T; t++) {
    const double *row = sd + (long)t * nsens, pc = P[t], ps = P[T + t];
    for (int j = 0; j < N; j++) {
      const double y = row[q_cols[j]];
      a[j] += pc * y;
      b[j] += ps * y;
    }
  }
  for (int k = 0; k < N - 1; k++) {
    double d = atan2(-b[k], a[k]) - atan2(-b[k + 1], a[k + 1]);
    d = remainder(d, 2.0 * PI); /* [-pi, pi] */
    out[2 + k] = (d <= -PI) ? d + 2.0 * PI : d;
  }
  return 0;
}
