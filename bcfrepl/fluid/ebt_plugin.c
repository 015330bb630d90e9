// Lighthill's elongated-body reactive forces as a MuJoCo passive-force plugin "bcfrepl.ebt"
// (paper Sec. 4.1, 5.1, 6.1: what limits the BCFbot's speed; Lighthill 1971, Porez, Boyer &
// Ijspeert IJRR 2014). Built on demand by bcfrepl.native.build_plugin against the headers in
// the mujoco wheel, loaded with mujoco.mj_loadPluginLibrary; runs inside mj_passive, so
// mujoco.batch and mujoco.rollout step it with no Python per step.
//
// Two parts, both in the horizontal plane (the robot is planar), fluid at rest:
//
// 1. Sections: every rigid segment (head, links, fin) carries the potential-flow added mass of
//    its cross-sections, m_t along its axis, m_n across it, I_a in yaw, about its centre c.
//    The reactive wrench is Kirchhoff's, F = -d/dt(P) in the moving frame, P = (m_t u, m_n w):
//      F = -m_t (a.t) t - m_n (a.n) n + (m_n - m_t) W (w t + u n)
//      N = -I_a dW/dt - (m_n - m_t) u w                       (Munk moment)
//    with (u, w) the centre's velocity along t and n, a its acceleration, W the yaw rate.
//    Summed over Lighthill's slices this is -d/dt (m w n) per unit length.
// 2. Trailing edge: the lateral momentum carried into the wake at the fin's edge,
//      F_te = g(u) m_te (1/2 w^2 t - u w n),   m_te = beta rho pi s^2 / 4,
//    t the body axis pointing forward, g a ramp 0 -> 1 over u = 0 .. U_GATE (no wake is shed
//    from the edge when the fluid does not leave the body there).
//
// Stability ("coupling" attribute):
//   implicit (default): the acceleration part is solved together with the rest of the
//     dynamics. With G the K section rows (a.t, a.n, dW/dt) = G qacc + gdot, A = G M^-1 G',
//     the reactive multipliers lam solve (Ma^-1 + A) lam = -(b + gdot), b = G M^-1 f the
//     sections' accelerations under every other force f of this step (passive, actuators,
//     bias; the model has no active constraints): the same qacc as (M + G' Ma G) qacc = f, by
//     Woodbury, with nothing lagged. The fin's added mass (~50x its own) never enters explicitly.
//     (MuJoCo's implicit integrator then applies its own (M - h D)^-1 velocity update.)
//     The trailing-edge force is linearly implicit in the edge's velocity:
//     F <- (I - dt D A_te)^-1 F, D = dF/dV, A_te = J M^-1 J' at the edge.
//   explicit: lam = -Ma (G qacc_prev + gdot) and the edge force at the current velocity
//     (kept to show why it fails: the fin's added mass ratio makes it diverge).
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mjplugin.h>
#include <mujoco/mujoco.h>

#define MAXSEC 16
#define U_GATE 0.01  // m/s: ramp of the trailing-edge gate

typedef struct {
  int nsec;
  int body[MAXSEC];
  double c[MAXSEC][2];            // section centre in the body frame (m)
  double mt[MAXSEC], mn[MAXSEC];  // added mass along / across the axis (kg)
  double ia[MAXSEC];              // added yaw inertia about the centre (kg m^2)
  int nrow;                       // rows with a nonzero added mass
  int row_sec[3 * MAXSEC], row_kind[3 * MAXSEC];  // kind 0: t, 1: n, 2: yaw
  double row_mass[3 * MAXSEC];
  int te_body;                    // -1: no trailing-edge term
  double te_pos[2], te_mass;
  int implicit;
} EbtConfig;

static const char* ATTRS[] = {"sections", "te", "coupling"};

static int parse(const mjModel* m, int instance, EbtConfig* cfg) {
  memset(cfg, 0, sizeof(*cfg));
  cfg->te_body = -1;
  cfg->implicit = 1;
  const char* s = mj_getPluginConfig(m, instance, "sections");
  if (s) {
    char* end;
    const char* p = s;
    for (;;) {
      double v[7];
      int k;
      for (k = 0; k < 7; k++) {
        v[k] = strtod(p, &end);
        if (end == p) break;
        p = end;
      }
      if (k == 0) break;
      if (k != 7 || cfg->nsec >= MAXSEC) {
        mju_warning("bcfrepl.ebt: 'sections' needs 7 numbers per section (body cx cy mt mn ia 0), max %d", MAXSEC);
        return -1;
      }
      int i = cfg->nsec++;
      cfg->body[i] = (int)v[0];
      cfg->c[i][0] = v[1];
      cfg->c[i][1] = v[2];
      cfg->mt[i] = v[3];
      cfg->mn[i] = v[4];
      cfg->ia[i] = v[5];
      if (cfg->body[i] < 1 || cfg->body[i] >= m->nbody) {
        mju_warning("bcfrepl.ebt: section body id %d out of range", cfg->body[i]);
        return -1;
      }
    }
  }
  for (int i = 0; i < cfg->nsec; i++) {
    double ms[3] = {cfg->mt[i], cfg->mn[i], cfg->ia[i]};
    for (int k = 0; k < 3; k++) {
      if (ms[k] > 0) {
        cfg->row_sec[cfg->nrow] = i;
        cfg->row_kind[cfg->nrow] = k;
        cfg->row_mass[cfg->nrow] = ms[k];
        cfg->nrow++;
      }
    }
  }
  const char* t = mj_getPluginConfig(m, instance, "te");
  if (t && strlen(t) > 0) {
    double v[4];
    if (sscanf(t, "%lf %lf %lf %lf", &v[0], &v[1], &v[2], &v[3]) == 4 && v[3] > 0) {
      cfg->te_body = (int)v[0];
      cfg->te_pos[0] = v[1];
      cfg->te_pos[1] = v[2];
      cfg->te_mass = v[3];
    }
  }
  const char* c = mj_getPluginConfig(m, instance, "coupling");
  if (c && strcmp(c, "explicit") == 0) cfg->implicit = 0;
  return 0;
}

static int ebt_nstate(const mjModel* m, int instance) {
  EbtConfig cfg;
  if (parse(m, instance, &cfg)) return 0;
  return cfg.nrow;  // lam of the previous step
}

static int ebt_init(const mjModel* m, mjData* d, int instance) {
  EbtConfig* cfg = (EbtConfig*)malloc(sizeof(EbtConfig));
  if (!cfg || parse(m, instance, cfg)) {
    free(cfg);
    return -1;
  }
  d->plugin_data[instance] = (uintptr_t)cfg;
  return 0;
}

static void ebt_destroy(mjData* d, int instance) {
  free((void*)d->plugin_data[instance]);
  d->plugin_data[instance] = 0;
}

static void ebt_copy(mjData* dest, const mjModel* m, const mjData* src, int instance) {
  (void)m;
  EbtConfig* cfg = (EbtConfig*)malloc(sizeof(EbtConfig));
  memcpy(cfg, (const void*)src->plugin_data[instance], sizeof(EbtConfig));
  dest->plugin_data[instance] = (uintptr_t)cfg;
}

static void ebt_reset(const mjModel* m, mjtNum* state, void* data, int instance) {
  (void)data;
  int n = (instance + 1 < m->nplugin ? m->plugin_stateadr[instance + 1] : m->npluginstate) - m->plugin_stateadr[instance];
  for (int i = 0; i < n; i++) state[i] = 0;
}

// world point of (x, y) in body b's frame, and the body's axis t = its x axis
static void frame(const mjData* d, int b, const double c[2], mjtNum pt[3], double t[2]) {
  const mjtNum* R = d->xmat + 9 * b;
  const mjtNum* x = d->xpos + 3 * b;
  for (int k = 0; k < 3; k++) pt[k] = x[k] + R[3 * k] * c[0] + R[3 * k + 1] * c[1];
  double nrm = sqrt(R[0] * R[0] + R[3] * R[3]);
  t[0] = R[0] / nrm;
  t[1] = R[3] / nrm;
}

static double dotv(const mjtNum* a, const mjtNum* b, int n) {
  double s = 0;
  for (int i = 0; i < n; i++) s += a[i] * b[i];
  return s;
}

static void ebt_compute(const mjModel* m, mjData* d, int instance, int capability_bit) {
  (void)capability_bit;
  const EbtConfig* cfg = (const EbtConfig*)d->plugin_data[instance];
  if (!cfg) return;
  const int nv = m->nv, K = cfg->nrow;
  const mjtNum* qv = d->qvel;
  mjtNum* lam_prev = d->plugin_state + m->plugin_stateadr[instance];
  mj_markStack(d);
  mjtNum* jp = mj_stackAllocNum(d, 3 * nv);
  mjtNum* jr = mj_stackAllocNum(d, 3 * nv);
  mjtNum* jdp = mj_stackAllocNum(d, 3 * nv);
  mjtNum* jdr = mj_stackAllocNum(d, 3 * nv);
  mjtNum* Q = mj_stackAllocNum(d, nv);
  mju_zero(Q, nv);
  mjtNum* G = K ? mj_stackAllocNum(d, K * nv) : NULL;
  mjtNum* gdot = K ? mj_stackAllocNum(d, K) : NULL;

  // --- sections: rows of G, their velocity-product accelerations, velocity wrenches ---
  int row = 0;
  for (int i = 0; i < cfg->nsec; i++) {
    mjtNum pt[3];
    double t[2], n[2];
    frame(d, cfg->body[i], cfg->c[i], pt, t);
    n[0] = -t[1];
    n[1] = t[0];
    mj_jac(m, d, jp, jr, pt, cfg->body[i]);
    mj_jacDot(m, d, jdp, jdr, pt, cfg->body[i]);
    double vx = dotv(jp, qv, nv), vy = dotv(jp + nv, qv, nv), W = dotv(jr + 2 * nv, qv, nv);
    double ax = dotv(jdp, qv, nv), ay = dotv(jdp + nv, qv, nv), aw = dotv(jdr + 2 * nv, qv, nv);
    double u = vx * t[0] + vy * t[1], w = vx * n[0] + vy * n[1];
    double dm = cfg->mn[i] - cfg->mt[i];
    double Fx = dm * W * (w * t[0] + u * n[0]), Fy = dm * W * (w * t[1] + u * n[1]), N = -dm * u * w;
    for (int j = 0; j < nv; j++) Q[j] += jp[j] * Fx + jp[nv + j] * Fy + jr[2 * nv + j] * N;
    while (row < K && cfg->row_sec[row] == i) {
      mjtNum* g = G + row * nv;
      switch (cfg->row_kind[row]) {
        case 0:
          for (int j = 0; j < nv; j++) g[j] = t[0] * jp[j] + t[1] * jp[nv + j];
          gdot[row] = t[0] * ax + t[1] * ay;
          break;
        case 1:
          for (int j = 0; j < nv; j++) g[j] = n[0] * jp[j] + n[1] * jp[nv + j];
          gdot[row] = n[0] * ax + n[1] * ay;
          break;
        default:
          for (int j = 0; j < nv; j++) g[j] = jr[2 * nv + j];
          gdot[row] = aw;
      }
      row++;
    }
  }

  // --- the acceleration (added-mass) part ---
  if (K) {
    mjtNum* lam = mj_stackAllocNum(d, K);
    if (cfg->implicit) {
      mjtNum* X = mj_stackAllocNum(d, K * nv);
      mjtNum* S = mj_stackAllocNum(d, K * K);
      mjtNum* rhs = mj_stackAllocNum(d, K);
      mj_solveM(m, d, X, G, K);  // rows of X: M^-1 G_i'
      for (int a = 0; a < K; a++)
        for (int b = 0; b < K; b++) S[a * K + b] = dotv(G + a * nv, X + b * nv, nv);
      // every other force of this step: passive so far (springs, fluid), this plugin's velocity
      // wrenches, actuators (computed here as MuJoCo will right after), minus bias (RNE)
      mjtNum* f = mj_stackAllocNum(d, nv);
      mjtNum* Mf = mj_stackAllocNum(d, nv);
      mj_fwdActuation(m, d);
      mj_rne(m, d, 0, f);
      for (int j = 0; j < nv; j++) f[j] = d->qfrc_passive[j] + Q[j] + d->qfrc_actuator[j] - f[j];
      mj_solveM(m, d, Mf, f, 1);
      for (int a = 0; a < K; a++) rhs[a] = -(dotv(G + a * nv, Mf, nv) + gdot[a]);  // b = G M^-1 f
      for (int a = 0; a < K; a++) S[a * K + a] += 1.0 / cfg->row_mass[a];
      mju_cholFactor(S, K, 1e-12);
      mju_cholSolve(lam, S, rhs, K);
    } else {
      for (int a = 0; a < K; a++) lam[a] = -cfg->row_mass[a] * (dotv(G + a * nv, d->qacc, nv) + gdot[a]);
    }
    for (int a = 0; a < K; a++) {
      for (int j = 0; j < nv; j++) Q[j] += G[a * nv + j] * lam[a];
      lam_prev[a] = lam[a];
    }
  }

  // --- trailing edge ---
  if (cfg->te_body > 0) {
    mjtNum pt[3];
    double t[2], n[2];
    frame(d, cfg->te_body, cfg->te_pos, pt, t);
    n[0] = -t[1];
    n[1] = t[0];
    mj_jac(m, d, jp, jr, pt, cfg->te_body);
    double vx = dotv(jp, qv, nv), vy = dotv(jp + nv, qv, nv);
    double u = vx * t[0] + vy * t[1], w = vx * n[0] + vy * n[1];
    double g = u <= 0 ? 0.0 : (u >= U_GATE ? 1.0 : u / U_GATE);
    double mte = cfg->te_mass * g;
    double F[2] = {mte * (0.5 * w * w * t[0] - u * w * n[0]), mte * (0.5 * w * w * t[1] - u * w * n[1])};
    if (cfg->implicit && mte > 0) {
      // D = dF/dV = mte [w t n' - w n t' - u n n']
      double D[2][2];
      for (int a = 0; a < 2; a++)
        for (int b = 0; b < 2; b++) D[a][b] = mte * (w * t[a] * n[b] - w * n[a] * t[b] - u * n[a] * n[b]);
      mjtNum* Jt = mj_stackAllocNum(d, 2 * nv);
      mjtNum* Xt = mj_stackAllocNum(d, 2 * nv);
      mju_copy(Jt, jp, 2 * nv);
      mj_solveM(m, d, Xt, Jt, 2);
      double Am[2][2], B[2][2];
      for (int a = 0; a < 2; a++)
        for (int b = 0; b < 2; b++) Am[a][b] = dotv(Jt + a * nv, Xt + b * nv, nv);
      double h = m->opt.timestep;
      for (int a = 0; a < 2; a++)
        for (int b = 0; b < 2; b++) B[a][b] = (a == b) - h * (D[a][0] * Am[0][b] + D[a][1] * Am[1][b]);
      double det = B[0][0] * B[1][1] - B[0][1] * B[1][0];
      if (fabs(det) > 1e-9) {
        double f0 = (B[1][1] * F[0] - B[0][1] * F[1]) / det, f1 = (-B[1][0] * F[0] + B[0][0] * F[1]) / det;
        F[0] = f0;
        F[1] = f1;
      }
    }
    for (int j = 0; j < nv; j++) Q[j] += jp[j] * F[0] + jp[nv + j] * F[1];
  }
  mju_addTo(d->qfrc_passive, Q, nv);
  mj_freeStack(d);
}

mjPLUGIN_LIB_INIT(bcfrepl_ebt) {
  mjpPlugin p;
  mjp_defaultPlugin(&p);
  p.name = "bcfrepl.ebt";
  p.capabilityflags = mjPLUGIN_PASSIVE;
  p.nattribute = 3;
  p.attributes = ATTRS;
  p.nstate = ebt_nstate;
  p.init = ebt_init;
  p.destroy = ebt_destroy;
  p.copy = ebt_copy;
  p.reset = ebt_reset;
  p.compute = ebt_compute;
  mjp_registerPlugin(&p);
}
