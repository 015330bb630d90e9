// Lighthill's elongated-body reactive forces as a MuJoCo passive-force plugin "bcfrepl.ebt"
// (paper Sec. 4.1, 5.1, 6.1: what limits the BCFbot's speed; Lighthill 1971, Porez, Boyer &
// Ijspeert IJRR 2014). Built on demand by bcfrepl.fluid.plugin_library against the headers in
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
// 3. Surface ("wave" attribute, any fluid model): the wave-making drag of a section swimming at a
//    depth h under a free surface, Lamb's (Hydrodynamics Art. 247) 2D result per unit crest-parallel
//    extent, R' = coef 4 pi^2 rho U^2 a (a/h)^3 gam^3 exp(-2 gam), gam = g h / U^2, a the section's
//    half-height, opposite the section centre's velocity, times its extent across that velocity
//    |sin th| L + |cos th| w. Deep water (h -> inf) makes it vanish exactly (exp underflows).
// 4. Foil ("foil" attribute): the caudal fin's circulatory lift, thin-aerofoil theory at the
//    3/4-chord point P: alpha_qs = atan(w/u) of P's velocity in the fin frame, Wagner's build-up by
//    R.T. Jones' two exponentials (states x1, x2; the time-domain Theodorsen C(k)), lift
//    coef 1/2 rho |v|^2 S CLa clamp(alpha_eff) perpendicular to P's velocity (so with the leading-edge
//    suction), gated in like the trailing edge over u = 0 .. U_GATE.
// A second plugin in this library, "bcfrepl.servo", is an actuator: a position servo with a dead
// band, tau = clamp(kp dz(ctrl - q), +-tau_stall), dz(e) = sign(e) max(|e| - band, 0).
//
// Stability ("coupling" attribute):
//   implicit (default): the acceleration part is solved together with the rest of the
//     dynamics. With G the K section rows (a.t, a.n, dW/dt) = G qacc + gdot and f every other
//     force of this step (passive, actuators, bias; the model has no active constraints), the
//     plugin solves (M + G' Ma G) qacc = f - G' Ma gdot and applies lam = -Ma (G qacc + gdot):
//     by Woodbury the same multipliers as (Ma^-1 + G M^-1 G') lam = -(G M^-1 f + gdot), with
//     nothing lagged. The fin's added mass (~50x its own) never enters explicitly.
//     (MuJoCo's implicit integrator then applies its own (M - h D)^-1 velocity update.)
//     The trailing-edge force is linearly implicit in the edge's velocity:
//     F <- (I - dt D A_te)^-1 F, D = dF/dV, A_te = J M^-1 J' at the edge.
//   explicit: lam = -Ma (G qacc_prev + gdot) and the edge force at the current velocity
//     (kept to show why it fails: the fin's added mass ratio makes it diverge).
//
// Cost (bench.py: ~1.15x a quasi-steady step, thrust and swim): everything geometry-only (each
// section's chain of dofs) and all workspace is built at init, a step allocates nothing; point
// velocities come from cvel and Jdot qvel from cdof_dot (one pass over the tree, no
// mj_jac / mj_jacDot per section), and the bias force from an RNE on those same accelerations
// (MuJoCo fills qfrc_bias only after mj_passive). For nv ~ 7 one dense nv x nv Cholesky of
// M + G' Ma G is cheaper than Woodbury's K = 13 solves with M and a K x K factorisation.
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mjplugin.h>
#include <mujoco/mujoco.h>

#define MAXSEC 16
#define U_GATE 0.01  // m/s: ramp of the trailing-edge gate
#define NCHAIN (2 * MAXSEC + 2)
#define PI_SQ 9.8696044010893586
#define CH_WAVE (MAXSEC + 1)
#define CH_FOIL (2 * MAXSEC + 1)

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
  int nwave;                      // surface sections
  int wbody[MAXSEC];
  double wc[MAXSEC][2], wa[MAXSEC], wlen[MAXSEC], wwid[MAXSEC];
  double wg, wdepth, wcoef;
  int foil_body;                  // -1: no foil term
  double foil_pos[2], foil_chord, foil_area, foil_cla, foil_stall, foil_coef;
} EbtConfig;

// Per-MjData state built once at init (geometry-only quantities and workspace), so that a
// step allocates nothing: the dofs that move each section's body (its kinematic chain, as
// mj_jac walks it), and dense nv-sized buffers whose entries outside a chain stay zero.
typedef struct {
  EbtConfig cfg;
  int nv, nbody;
  int nchain[NCHAIN], *chain[NCHAIN];  // [MAXSEC]: the trailing edge's body, then wave sections, foil
  mjtNum *G;     // K x nv section rows (a.t, a.n, dW/dt) = G qacc + gdot
  mjtNum *Jt;    // 2 x nv trailing-edge point Jacobian (x, y)
  mjtNum *Xt;    // 2 x nv M^-1 Jt'
  mjtNum *H;     // nv x nv: M + G' Ma G, then its Cholesky factor (lower)
  mjtNum *Q, *f, *bias, *qacc, *rhs;  // nv
  mjtNum *Abias; // nbody x 6: spatial bias acceleration sum(cdof_dot qvel) (rot:lin)
  mjtNum *cfrc;  // nbody x 6: body forces of the bias RNE
  int *chainbuf;
} EbtData;

static const char* ATTRS[] = {"sections", "te", "coupling", "wave", "foil"};

// Jones' approximation of Wagner's function: phi(s) = 1 - A1 exp(-b1 s) - A2 exp(-b2 s), s = 2 U t / c
#define JONES_A1 0.165
#define JONES_B1 0.0455
#define JONES_A2 0.335
#define JONES_B2 0.3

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
      if (cfg->te_body < 1 || cfg->te_body >= m->nbody) {
        mju_warning("bcfrepl.ebt: trailing-edge body id %d out of range", cfg->te_body);
        return -1;
      }
    }
  }
  const char* c = mj_getPluginConfig(m, instance, "coupling");
  if (c && strcmp(c, "explicit") == 0) cfg->implicit = 0;
  cfg->foil_body = -1;
  const char* w = mj_getPluginConfig(m, instance, "wave");
  if (w && strlen(w) > 0) {  // g depth coef, then per section: body cx cy a length width
    char* end;
    const char* p = w;
    double head[3];
    for (int k = 0; k < 3; k++) {
      head[k] = strtod(p, &end);
      if (end == p) {
        mju_warning("bcfrepl.ebt: 'wave' needs g depth coef, then 6 numbers per section");
        return -1;
      }
      p = end;
    }
    cfg->wg = head[0], cfg->wdepth = head[1], cfg->wcoef = head[2];
    for (;;) {
      double v[6];
      int k;
      for (k = 0; k < 6; k++) {
        v[k] = strtod(p, &end);
        if (end == p) break;
        p = end;
      }
      if (k == 0) break;
      if (k != 6 || cfg->nwave >= MAXSEC || (int)v[0] < 1 || (int)v[0] >= m->nbody) {
        mju_warning("bcfrepl.ebt: 'wave' section needs 6 numbers (body cx cy a length width), valid body");
        return -1;
      }
      int i = cfg->nwave++;
      cfg->wbody[i] = (int)v[0];
      cfg->wc[i][0] = v[1], cfg->wc[i][1] = v[2];
      cfg->wa[i] = v[3], cfg->wlen[i] = v[4], cfg->wwid[i] = v[5];
    }
  }
  const char* f = mj_getPluginConfig(m, instance, "foil");
  if (f && strlen(f) > 0) {  // body px py chord area cla stall coef
    double v[8];
    if (sscanf(f, "%lf %lf %lf %lf %lf %lf %lf %lf", &v[0], &v[1], &v[2], &v[3], &v[4], &v[5], &v[6], &v[7]) != 8 ||
        (int)v[0] < 1 || (int)v[0] >= m->nbody) {
      mju_warning("bcfrepl.ebt: 'foil' needs body px py chord area cla stall coef");
      return -1;
    }
    cfg->foil_body = (int)v[0];
    cfg->foil_pos[0] = v[1], cfg->foil_pos[1] = v[2];
    cfg->foil_chord = v[3], cfg->foil_area = v[4], cfg->foil_cla = v[5], cfg->foil_stall = v[6];
    cfg->foil_coef = v[7];
  }
  return 0;
}

static int ebt_nstate(const mjModel* m, int instance) {
  EbtConfig cfg;
  if (parse(m, instance, &cfg)) return 0;
  return cfg.nrow + (cfg.foil_body > 0 ? 2 : 0);  // lam of the previous step; the foil's Wagner states
}

// the dofs that move body b, ascending (mj_jac's chain: b's last dof, or its nearest ancestor's,
// then dof_parentid)
static int body_chain(const mjModel* m, int b, int* out) {
  while (b > 0 && m->body_dofnum[b] == 0) b = m->body_parentid[b];
  int n = 0;
  if (b > 0) {
    for (int j = m->body_dofadr[b] + m->body_dofnum[b] - 1; j >= 0; j = m->dof_parentid[j]) out[n++] = j;
  }
  for (int i = 0; i < n / 2; i++) {
    int tmp = out[i];
    out[i] = out[n - 1 - i];
    out[n - 1 - i] = tmp;
  }
  return n;
}

static EbtData* ebt_alloc(const mjModel* m, const EbtConfig* cfg) {
  const int nv = m->nv, K = cfg->nrow, nb = m->nbody;
  size_t nnum = (size_t)K * nv + 4 * (size_t)nv + (size_t)nv * nv + 5 * (size_t)nv + 12 * (size_t)nb;
  EbtData* e = (EbtData*)calloc(1, sizeof(EbtData) + nnum * sizeof(mjtNum) + NCHAIN * (nv + 1) * sizeof(int));
  if (!e) return NULL;
  e->cfg = *cfg;
  e->nv = nv;
  e->nbody = nb;
  mjtNum* p = (mjtNum*)(e + 1);
  e->G = p, p += (size_t)K * nv;
  e->Jt = p, p += 2 * nv;
  e->Xt = p, p += 2 * nv;
  e->H = p, p += (size_t)nv * nv;
  e->Q = p, p += nv;
  e->f = p, p += nv;
  e->bias = p, p += nv;
  e->qacc = p, p += nv;
  e->rhs = p, p += nv;
  e->Abias = p, p += 6 * nb;
  e->cfrc = p, p += 6 * nb;
  e->chainbuf = (int*)p;
  for (int i = 0; i < NCHAIN; i++) {
    e->chain[i] = e->chainbuf + i * (nv + 1);
    int b = 0;
    if (i < cfg->nsec) b = cfg->body[i];
    else if (i == MAXSEC && cfg->te_body > 0) b = cfg->te_body;
    else if (i >= CH_WAVE && i < CH_WAVE + cfg->nwave) b = cfg->wbody[i - CH_WAVE];
    else if (i == CH_FOIL && cfg->foil_body > 0) b = cfg->foil_body;
    e->nchain[i] = b > 0 ? body_chain(m, b, e->chain[i]) : 0;
  }
  return e;
}

static int ebt_init(const mjModel* m, mjData* d, int instance) {
  EbtConfig cfg;
  if (parse(m, instance, &cfg)) return -1;
  EbtData* e = ebt_alloc(m, &cfg);
  if (!e) return -1;
  d->plugin_data[instance] = (uintptr_t)e;
  return 0;
}

static void ebt_destroy(mjData* d, int instance) {
  free((void*)d->plugin_data[instance]);
  d->plugin_data[instance] = 0;
}

// mj_copyData keeps dest's own plugin_data (from its init, same model): reuse it, so that copying
// into an existing MjData neither leaks nor allocates
static void ebt_copy(mjData* dest, const mjModel* m, const mjData* src, int instance) {
  const EbtData* s = (const EbtData*)src->plugin_data[instance];
  EbtData* e = (EbtData*)dest->plugin_data[instance];
  if (e && s && e != s && e->nv == m->nv && e->nbody == m->nbody && e->cfg.nrow == s->cfg.nrow &&
      e->cfg.nwave == s->cfg.nwave && e->cfg.foil_body == s->cfg.foil_body) {
    e->cfg = s->cfg;  // the chains and workspace follow from the model, already built
    return;
  }
  if (e && e != s) free(e);
  dest->plugin_data[instance] = (uintptr_t)(s ? ebt_alloc(m, &s->cfg) : NULL);
}

static void ebt_reset(const mjModel* m, mjtNum* state, void* data, int instance) {
  (void)data;
  int n = (instance + 1 < m->nplugin ? m->plugin_stateadr[instance + 1] : m->npluginstate) - m->plugin_stateadr[instance];
  for (int i = 0; i < n; i++) state[i] = 0;
}

// world point of (x, y) in body b's frame, its offset from the tree's com (mj_jac's reference
// point), and the body's axis t = its x axis
static void frame(const mjModel* m, const mjData* d, int b, const double c[2], mjtNum off[3], double t[2]) {
  const mjtNum* R = d->xmat + 9 * b;
  const mjtNum* x = d->xpos + 3 * b;
  const mjtNum* com = d->subtree_com + 3 * m->body_rootid[b];
  for (int k = 0; k < 3; k++) off[k] = x[k] + R[3 * k] * c[0] + R[3 * k + 1] * c[1] - com[k];
  double nrm = sqrt(R[0] * R[0] + R[3] * R[3]);
  t[0] = R[0] / nrm;
  t[1] = R[3] / nrm;
}

// x, y rows of the point Jacobian (cdof_lin + cdof_rot x off, as mj_jac) on a chain's dofs
static void point_jac(const mjData* d, const int* ch, int nch, const mjtNum off[3], mjtNum* jx, mjtNum* jy) {
  for (int k = 0; k < nch; k++) {
    const int j = ch[k];
    const mjtNum* cd = d->cdof + 6 * j;
    jx[j] = cd[3] + (cd[1] * off[2] - cd[2] * off[1]);
    jy[j] = cd[4] + (cd[2] * off[0] - cd[0] * off[2]);
  }
}

// velocity (x, y) of the body point at off, and the body's yaw rate, from cvel
static void point_vel(const mjData* d, int b, const mjtNum off[3], double v[2], double* W) {
  const mjtNum* cv = d->cvel + 6 * b;
  v[0] = cv[3] + (cv[1] * off[2] - cv[2] * off[1]);
  v[1] = cv[4] + (cv[2] * off[0] - cv[0] * off[2]);
  *W = cv[2];
}

// dense Cholesky H = L L' in place (lower triangle), n x n (H is M plus a PSD term: SPD)
static void chol(mjtNum* H, int n) {
  for (int j = 0; j < n; j++) {
    mjtNum s = H[j * n + j];
    for (int k = 0; k < j; k++) s -= H[j * n + k] * H[j * n + k];
    if (s < 1e-15) s = 1e-15;
    s = sqrt(s);
    H[j * n + j] = s;
    const mjtNum inv = 1.0 / s;
    for (int i = j + 1; i < n; i++) {
      mjtNum a = H[i * n + j];
      for (int k = 0; k < j; k++) a -= H[i * n + k] * H[j * n + k];
      H[i * n + j] = a * inv;
    }
  }
}

static void chol_solve(const mjtNum* L, int n, mjtNum* x) {
  for (int i = 0; i < n; i++) {
    mjtNum s = x[i];
    for (int k = 0; k < i; k++) s -= L[i * n + k] * x[k];
    x[i] = s / L[i * n + i];
  }
  for (int i = n - 1; i >= 0; i--) {
    mjtNum s = x[i];
    for (int k = i + 1; k < n; k++) s -= L[k * n + i] * x[k];
    x[i] = s / L[i * n + i];
  }
}

// cinert (10: I_xx I_yy I_zz I_xy I_xz I_yz, m c, m) times a motion vector (rot:lin), as mju_mulInertVec
static void mul_inert(mjtNum r[6], const mjtNum* i, const mjtNum v[6]) {
  r[0] = i[0] * v[0] + i[3] * v[1] + i[4] * v[2] - i[8] * v[4] + i[7] * v[5];
  r[1] = i[3] * v[0] + i[1] * v[1] + i[5] * v[2] + i[8] * v[3] - i[6] * v[5];
  r[2] = i[4] * v[0] + i[5] * v[1] + i[2] * v[2] - i[7] * v[3] + i[6] * v[4];
  r[3] = i[8] * v[1] - i[7] * v[2] + i[9] * v[3];
  r[4] = i[6] * v[2] - i[8] * v[0] + i[9] * v[4];
  r[5] = i[7] * v[0] - i[6] * v[1] + i[9] * v[5];
}

// qfrc_bias as mj_rne(m, d, 0, .) computes it (MuJoCo fills d->qfrc_bias only after mj_passive),
// reusing the bias accelerations A (without gravity) already summed for the sections:
// cfrc_b = cinert (A_b - g) + cvel x* (cinert cvel), summed from the leaves, projected on cdof
static void bias_force(const mjModel* m, const mjData* d, const mjtNum* A, mjtNum* cfrc, mjtNum* bias) {
  mjtNum g0[6] = {0, 0, 0, 0, 0, 0};
  if (!(m->opt.disableflags & mjDSBL_GRAVITY))
    for (int k = 0; k < 3; k++) g0[3 + k] = -m->opt.gravity[k];
  mju_zero(cfrc, 6);
  for (int b = 1; b < m->nbody; b++) {
    const mjtNum *I = d->cinert + 10 * b, *v = d->cvel + 6 * b, *Ab = A + 6 * b;
    mjtNum acc[6], h[6], *f = cfrc + 6 * b;
    for (int k = 0; k < 6; k++) acc[k] = Ab[k] + g0[k];
    mul_inert(f, I, acc);
    mul_inert(h, I, v);
    f[0] += -v[2] * h[1] + v[1] * h[2] - v[5] * h[4] + v[4] * h[5];
    f[1] += v[2] * h[0] - v[0] * h[2] + v[5] * h[3] - v[3] * h[5];
    f[2] += -v[1] * h[0] + v[0] * h[1] - v[4] * h[3] + v[3] * h[4];
    f[3] += -v[2] * h[4] + v[1] * h[5];
    f[4] += v[2] * h[3] - v[0] * h[5];
    f[5] += -v[1] * h[3] + v[0] * h[4];
  }
  for (int b = m->nbody - 1; b > 0; b--) {
    const int par = m->body_parentid[b];
    if (par)
      for (int k = 0; k < 6; k++) cfrc[6 * par + k] += cfrc[6 * b + k];
  }
  for (int j = 0; j < m->nv; j++) {
    const mjtNum *c = d->cdof + 6 * j, *f = cfrc + 6 * m->dof_bodyid[j];
    bias[j] = c[0] * f[0] + c[1] * f[1] + c[2] * f[2] + c[3] * f[3] + c[4] * f[4] + c[5] * f[5];
  }
}

static void ebt_compute(const mjModel* m, mjData* d, int instance, int capability_bit) {
  (void)capability_bit;
  EbtData* e = (EbtData*)d->plugin_data[instance];
  if (!e) return;
  const EbtConfig* cfg = &e->cfg;
  const int nv = m->nv, K = cfg->nrow;
  const mjtNum* qv = d->qvel;
  mjtNum* lam_prev = d->plugin_state + m->plugin_stateadr[instance];
  mjtNum* Q = e->Q;
  mju_zero(Q, nv);

  // spatial bias accelerations sum(cdof_dot qvel) along each body's chain (parents first):
  // a section point's Jdot qvel = A_lin + A_rot x off + omega x v
  if (K) {
    mjtNum* A = e->Abias;
    mju_zero(A, 6);
    for (int b = 1; b < m->nbody; b++) {
      mjtNum* Ab = A + 6 * b;
      mju_copy(Ab, A + 6 * m->body_parentid[b], 6);
      for (int j = m->body_dofadr[b], je = j + m->body_dofnum[b]; j < je; j++) {
        const mjtNum* cdd = d->cdof_dot + 6 * j;
        for (int k = 0; k < 6; k++) Ab[k] += cdd[k] * qv[j];
      }
    }
  }

  // --- sections: rows of G, their velocity-product accelerations, velocity wrenches ---
  double gdot[3 * MAXSEC];
  int row = 0;
  for (int i = 0; i < cfg->nsec; i++) {
    const int b = cfg->body[i], *ch = e->chain[i], nch = e->nchain[i];
    mjtNum off[3];
    double t[2], n[2], v[2], W;
    frame(m, d, b, cfg->c[i], off, t);
    n[0] = -t[1];
    n[1] = t[0];
    point_vel(d, b, off, v, &W);
    const mjtNum* Ab = e->Abias + 6 * b;
    const mjtNum* w3 = d->cvel + 6 * b;  // angular velocity (rot part)
    mjtNum vp[3] = {v[0], v[1], d->cvel[6 * b + 5] + (w3[0] * off[1] - w3[1] * off[0])};
    double ax = Ab[3] + (Ab[1] * off[2] - Ab[2] * off[1]) + (w3[1] * vp[2] - w3[2] * vp[1]);
    double ay = Ab[4] + (Ab[2] * off[0] - Ab[0] * off[2]) + (w3[2] * vp[0] - w3[0] * vp[2]);
    double aw = Ab[2];
    double u = v[0] * t[0] + v[1] * t[1], w = v[0] * n[0] + v[1] * n[1];
    double dm = cfg->mn[i] - cfg->mt[i];
    double Fx = dm * W * (w * t[0] + u * n[0]), Fy = dm * W * (w * t[1] + u * n[1]), N = -dm * u * w;
    for (int k = 0; k < nch; k++) {
      const int j = ch[k];
      const mjtNum* cd = d->cdof + 6 * j;
      const mjtNum jx = cd[3] + (cd[1] * off[2] - cd[2] * off[1]);
      const mjtNum jy = cd[4] + (cd[2] * off[0] - cd[0] * off[2]);
      Q[j] += jx * Fx + jy * Fy + cd[2] * N;
    }
    while (row < K && cfg->row_sec[row] == i) {
      mjtNum* g = e->G + row * nv;
      for (int k = 0; k < nch; k++) {
        const int j = ch[k];
        const mjtNum* cd = d->cdof + 6 * j;
        const mjtNum jx = cd[3] + (cd[1] * off[2] - cd[2] * off[1]);
        const mjtNum jy = cd[4] + (cd[2] * off[0] - cd[0] * off[2]);
        switch (cfg->row_kind[row]) {
          case 0: g[j] = t[0] * jx + t[1] * jy; break;
          case 1: g[j] = n[0] * jx + n[1] * jy; break;
          default: g[j] = cd[2];
        }
      }
      switch (cfg->row_kind[row]) {
        case 0: gdot[row] = t[0] * ax + t[1] * ay; break;
        case 1: gdot[row] = n[0] * ax + n[1] * ay; break;
        default: gdot[row] = aw;
      }
      row++;
    }
  }

  // --- surface: wave-making drag of each section (explicit: its velocity slope is small) ---
  for (int i = 0; i < cfg->nwave; i++) {
    const int b = cfg->wbody[i], *ch = e->chain[CH_WAVE + i], nch = e->nchain[CH_WAVE + i];
    mjtNum off[3];
    double t[2], v[2], W;
    frame(m, d, b, cfg->wc[i], off, t);
    point_vel(d, b, off, v, &W);
    const double U2 = v[0] * v[0] + v[1] * v[1];
    if (U2 < 1e-12) continue;
    const double U = sqrt(U2), a = cfg->wa[i];
    const double h = cfg->wdepth > a ? cfg->wdepth : a;
    const double gam = cfg->wg * h / U2, ah = a / h;
    const double ex = exp(-2.0 * gam);
    if (ex == 0.0) continue;  // deep water: nothing, exactly
    const double Rp = cfg->wcoef * 4.0 * PI_SQ * m->opt.density * U2 * a * ah * ah * ah * gam * gam * gam * ex;
    const double cs = fabs(v[0] * t[0] + v[1] * t[1]) / U, sn = fabs(-v[0] * t[1] + v[1] * t[0]) / U;
    const double R = Rp * (sn * cfg->wlen[i] + cs * cfg->wwid[i]);
    const double F[2] = {-R * v[0] / U, -R * v[1] / U};
    for (int k = 0; k < nch; k++) {
      const int j = ch[k];
      const mjtNum* cd = d->cdof + 6 * j;
      Q[j] += (cd[3] + (cd[1] * off[2] - cd[2] * off[1])) * F[0] + (cd[4] + (cd[2] * off[0] - cd[0] * off[2])) * F[1];
    }
  }

  // --- foil: the fin's circulatory lift with Wagner's build-up ---
  if (cfg->foil_body > 0) {
    const int b = cfg->foil_body, *ch = e->chain[CH_FOIL], nch = e->nchain[CH_FOIL];
    mjtNum* xs = d->plugin_state + m->plugin_stateadr[instance] + K;
    mjtNum off[3];
    double t[2], n[2], v[2], W;
    frame(m, d, b, cfg->foil_pos, off, t);
    n[0] = -t[1];
    n[1] = t[0];
    point_vel(d, b, off, v, &W);
    const double u = v[0] * t[0] + v[1] * t[1], w = v[0] * n[0] + v[1] * n[1];
    const double g = u <= 0 ? 0.0 : (u >= U_GATE ? 1.0 : u / U_GATE);
    if (g > 0) {
      const double aqs = atan2(w, u);
      double aeff = (1.0 - JONES_A1 - JONES_A2) * aqs + xs[0] + xs[1];
      if (aeff > cfg->foil_stall) aeff = cfg->foil_stall;
      if (aeff < -cfg->foil_stall) aeff = -cfg->foil_stall;
      const double V2 = u * u + w * w, V = sqrt(V2);
      const double L = g * cfg->foil_coef * 0.5 * m->opt.density * V2 * cfg->foil_area * cfg->foil_cla * aeff;
      // perpendicular to P's velocity, against the heave: (w t - u n) / |v|
      const double F[2] = {L * (w * t[0] - u * n[0]) / V, L * (w * t[1] - u * n[1]) / V};
      for (int k = 0; k < nch; k++) {
        const int j = ch[k];
        const mjtNum* cd = d->cdof + 6 * j;
        Q[j] += (cd[3] + (cd[1] * off[2] - cd[2] * off[1])) * F[0] + (cd[4] + (cd[2] * off[0] - cd[0] * off[2])) * F[1];
      }
      // the states relax towards A_i alpha_qs at rates b_i 2u/c (exact over the step)
      const double r = 2.0 * u / cfg->foil_chord, h = m->opt.timestep;
      const double e1 = exp(-JONES_B1 * r * h), e2 = exp(-JONES_B2 * r * h);
      xs[0] = xs[0] * e1 + JONES_A1 * aqs * (1.0 - e1);
      xs[1] = xs[1] * e2 + JONES_A2 * aqs * (1.0 - e2);
    }
  }

  // --- the acceleration (added-mass) part ---
  if (K) {
    double lam[3 * MAXSEC];
    if (cfg->implicit) {
      // (M + G' Ma G) qacc = f - G' Ma gdot, lam = -Ma (G qacc + gdot): the same multipliers as
      // the Woodbury form (Ma^-1 + G M^-1 G') lam = -(G M^-1 f + gdot), with one nv x nv
      // factorisation instead of K solves with M and a K x K one
      mjtNum *H = e->H, *f = e->f, *x = e->qacc;
      mj_fullM(m, d, H);
      // every other force of this step: passive so far (springs, fluid), this plugin's velocity
      // wrenches, actuators (computed here as MuJoCo will right after), minus bias (RNE)
      mj_fwdActuation(m, d);
#ifdef EBT_MJ_RNE  // (MuJoCo's own, for checking: same values to round-off, slower)
      mj_rne(m, d, 0, e->bias);
#else
      bias_force(m, d, e->Abias, e->cfrc, e->bias);
#endif
      for (int j = 0; j < nv; j++) x[j] = f[j] = d->qfrc_passive[j] + Q[j] + d->qfrc_actuator[j] - e->bias[j];
      // G' Ma G and G' Ma gdot, one section (its 1-3 rows share a chain) at a time
      for (int a0 = 0; a0 < K;) {
        const int sec = cfg->row_sec[a0], *ch = e->chain[sec], nch = e->nchain[sec];
        int a1 = a0 + 1;
        while (a1 < K && cfg->row_sec[a1] == sec) a1++;
        const int nr = a1 - a0;
        const mjtNum* g0 = e->G + a0 * nv;
        const mjtNum* g1 = nr > 1 ? g0 + nv : g0;
        const mjtNum* g2 = nr > 2 ? g0 + 2 * nv : g0;
        const double m0 = cfg->row_mass[a0], m1 = nr > 1 ? cfg->row_mass[a0 + 1] : 0.0,
                     m2 = nr > 2 ? cfg->row_mass[a0 + 2] : 0.0;
        const double d0 = m0 * gdot[a0], d1 = nr > 1 ? m1 * gdot[a0 + 1] : 0.0, d2 = nr > 2 ? m2 * gdot[a0 + 2] : 0.0;
        for (int p = 0; p < nch; p++) {
          const int i = ch[p];
          const mjtNum u0 = m0 * g0[i], u1 = m1 * g1[i], u2 = m2 * g2[i];
          x[i] -= d0 * g0[i] + d1 * g1[i] + d2 * g2[i];
          mjtNum* Hi = H + i * nv;
          for (int q = 0; q <= p; q++) {
            const int j = ch[q];
            Hi[j] += u0 * g0[j] + u1 * g1[j] + u2 * g2[j];
          }
        }
        a0 = a1;
      }
      chol(H, nv);
      chol_solve(H, nv, x);
      for (int a = 0; a < K; a++) {
        const mjtNum* g = e->G + a * nv;
        const int* ch = e->chain[cfg->row_sec[a]];
        const int nch = e->nchain[cfg->row_sec[a]];
        double s = 0;
        for (int p = 0; p < nch; p++) s += g[ch[p]] * x[ch[p]];
        lam[a] = -cfg->row_mass[a] * (s + gdot[a]);
      }
    } else {
      for (int a = 0; a < K; a++) {
        const mjtNum* g = e->G + a * nv;
        const int* ch = e->chain[cfg->row_sec[a]];
        const int nch = e->nchain[cfg->row_sec[a]];
        double s = 0;
        for (int p = 0; p < nch; p++) s += g[ch[p]] * d->qacc[ch[p]];
        lam[a] = -cfg->row_mass[a] * (s + gdot[a]);
      }
    }
    for (int a = 0; a < K; a++) {
      const mjtNum* g = e->G + a * nv;
      const int* ch = e->chain[cfg->row_sec[a]];
      const int nch = e->nchain[cfg->row_sec[a]];
      for (int p = 0; p < nch; p++) Q[ch[p]] += g[ch[p]] * lam[a];
      lam_prev[a] = lam[a];
    }
  }

  // --- trailing edge ---
  if (cfg->te_body > 0) {
    const int b = cfg->te_body, *ch = e->chain[MAXSEC], nch = e->nchain[MAXSEC];
    mjtNum off[3];
    double t[2], n[2], v[2], W;
    frame(m, d, b, cfg->te_pos, off, t);
    n[0] = -t[1];
    n[1] = t[0];
    point_vel(d, b, off, v, &W);
    mjtNum *jx = e->Jt, *jy = e->Jt + nv;
    point_jac(d, ch, nch, off, jx, jy);
    double u = v[0] * t[0] + v[1] * t[1], w = v[0] * n[0] + v[1] * n[1];
    double g = u <= 0 ? 0.0 : (u >= U_GATE ? 1.0 : u / U_GATE);
    double mte = cfg->te_mass * g;
    double F[2] = {mte * (0.5 * w * w * t[0] - u * w * n[0]), mte * (0.5 * w * w * t[1] - u * w * n[1])};
    if (cfg->implicit && mte > 0) {
      // D = dF/dV = mte [w t n' - w n t' - u n n']
      double D[2][2];
      for (int a = 0; a < 2; a++)
        for (int c = 0; c < 2; c++) D[a][c] = mte * (w * t[a] * n[c] - w * n[a] * t[c] - u * n[a] * n[c]);
      mj_solveM(m, d, e->Xt, e->Jt, 2);  // rows: M^-1 J_x', M^-1 J_y'
      double Am[2][2], B[2][2];
      for (int a = 0; a < 2; a++)
        for (int c = 0; c < 2; c++) {
          double s = 0;
          for (int p = 0; p < nch; p++) s += e->Jt[a * nv + ch[p]] * e->Xt[c * nv + ch[p]];
          Am[a][c] = s;
        }
      double h = m->opt.timestep;
      for (int a = 0; a < 2; a++)
        for (int c = 0; c < 2; c++) B[a][c] = (a == c) - h * (D[a][0] * Am[0][c] + D[a][1] * Am[1][c]);
      double det = B[0][0] * B[1][1] - B[0][1] * B[1][0];
      if (fabs(det) > 1e-9) {
        double f0 = (B[1][1] * F[0] - B[0][1] * F[1]) / det, f1 = (-B[1][0] * F[0] + B[0][0] * F[1]) / det;
        F[0] = f0;
        F[1] = f1;
      }
    }
    for (int p = 0; p < nch; p++) Q[ch[p]] += jx[ch[p]] * F[0] + jy[ch[p]] * F[1];
  }
  mju_addTo(d->qfrc_passive, Q, nv);
}

// --- bcfrepl.servo: a position servo with a dead band (one instance per actuator) ---
static const char* SERVO_ATTRS[] = {"kp", "stall", "deadband"};

typedef struct {
  double kp, stall, band;
  int act;
} ServoData;

static int servo_init(const mjModel* m, mjData* d, int instance) {
  ServoData* s = (ServoData*)calloc(1, sizeof(ServoData));
  if (!s) return -1;
  const char* k = mj_getPluginConfig(m, instance, "kp");
  const char* st = mj_getPluginConfig(m, instance, "stall");
  const char* db = mj_getPluginConfig(m, instance, "deadband");
  s->kp = k ? strtod(k, NULL) : 0.0;
  s->stall = st ? strtod(st, NULL) : 0.0;
  s->band = db ? strtod(db, NULL) : 0.0;
  s->act = -1;
  for (int i = 0; i < m->nu; i++)
    if (m->actuator_plugin[i] == instance) s->act = i;
  if (s->act < 0 || !(s->kp > 0) || !(s->stall > 0) || s->band < 0) {
    mju_warning("bcfrepl.servo: needs kp > 0, stall > 0, deadband >= 0 and one actuator");
    free(s);
    return -1;
  }
  d->plugin_data[instance] = (uintptr_t)s;
  return 0;
}

static void servo_destroy(mjData* d, int instance) {
  free((void*)d->plugin_data[instance]);
  d->plugin_data[instance] = 0;
}

static void servo_copy(mjData* dest, const mjModel* m, const mjData* src, int instance) {
  (void)m;
  const ServoData* s = (const ServoData*)src->plugin_data[instance];
  ServoData* e = (ServoData*)dest->plugin_data[instance];
  if (e && s && e != s) {
    *e = *s;
    return;
  }
  if (!e && s) {
    e = (ServoData*)malloc(sizeof(ServoData));
    if (e) *e = *s;
    dest->plugin_data[instance] = (uintptr_t)e;
  }
}

static int servo_nstate(const mjModel* m, int instance) {
  (void)m, (void)instance;
  return 0;
}

static void servo_compute(const mjModel* m, mjData* d, int instance, int capability_bit) {
  (void)capability_bit;
  const ServoData* s = (const ServoData*)d->plugin_data[instance];
  if (!s) return;
  const int i = s->act;
  double u = d->ctrl[i];
  if (m->actuator_ctrllimited[i]) {
    const double lo = m->actuator_ctrlrange[2 * i], hi = m->actuator_ctrlrange[2 * i + 1];
    u = u < lo ? lo : (u > hi ? hi : u);
  }
  double err = u - d->actuator_length[i];
  const double mag = fabs(err) - s->band;
  err = mag <= 0 ? 0.0 : (err > 0 ? mag : -mag);
  double f = s->kp * err;
  f = f > s->stall ? s->stall : (f < -s->stall ? -s->stall : f);
  d->actuator_force[i] = f;
}

mjPLUGIN_LIB_INIT(bcfrepl_ebt) {
  mjpPlugin p;
  mjp_defaultPlugin(&p);
  p.name = "bcfrepl.ebt";
  p.capabilityflags = mjPLUGIN_PASSIVE;
  p.nattribute = 5;
  p.attributes = ATTRS;
  p.nstate = ebt_nstate;
  p.init = ebt_init;
  p.destroy = ebt_destroy;
  p.copy = ebt_copy;
  p.reset = ebt_reset;
  p.compute = ebt_compute;
  mjp_registerPlugin(&p);

  mjpPlugin sp;
  mjp_defaultPlugin(&sp);
  sp.name = "bcfrepl.servo";
  sp.capabilityflags = mjPLUGIN_ACTUATOR;
  sp.nattribute = 3;
  sp.attributes = SERVO_ATTRS;
  sp.nstate = servo_nstate;
  sp.init = servo_init;
  sp.destroy = servo_destroy;
  sp.copy = servo_copy;
  sp.compute = servo_compute;
  mjp_registerPlugin(&sp);
}
