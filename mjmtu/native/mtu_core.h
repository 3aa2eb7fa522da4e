/* mjmtu's Hill MTU in C: the shared declarations of the C core (curves.c, fiber_step.c), used by
 * the MuJoCo callbacks (callbacks.c), the stride playback (playback.c) and the actuator plugin
 * mjmtu.hill_mtu (plugin.c). One copy of the physics: every front end calls these functions.
 *
 * Python twins: mjmtu/curves.py (curves.c), mjmtu/mtu.py (fiber_step.c), mjmtu/actuator_params.py
 * (the parameter layout, MJMTU_DYNPRM_SIZE values, read by params_from).
 */
#ifndef MJMTU_MTU_CORE_H_
#define MJMTU_MTU_CORE_H_

#include <math.h>

#include <mujoco/mujoco.h>

#if defined(_WIN32)
#define MJMTU_EXPORT __declspec(dllexport)
#define MJMTU_THREAD_LOCAL __declspec(thread)
#else
#define MJMTU_EXPORT __attribute__((visibility("default")))
#define MJMTU_THREAD_LOCAL __thread
#endif

/* ---- constants of mjmtu/curves.py ------------------------------------------------------------ */

/* S2 */
#define FL_ACTIVE_EXPONENT 3.19
#define FL_ACTIVE_PEAK 0.87 /* as printed; the "peak_at_l_ce0" reading puts the peak at 1 */
#define FL_ACTIVE_WIDTH 0.39
/* S3 */
#define FL_PASSIVE_SCALE 2.38e-2
#define FL_PASSIVE_RATE 5.31
/* S5/S6 */
#define FV_CURVATURE_G 0.17
#define FV_ECCENTRIC_PLATEAU 1.8
#define FV_ECCENTRIC_SLOPE 7.56
/* S7/S8 */
#define TENDON_TOE_Q 20.0
#define TENDON_TOE_DEPTH 0.9

/* ln 2, as numpy's NPY_LOGE2 (logaddexp) */
#define MJMTU_LOGE2 0.693147180559945309417232121458176568

/* fV as v~ -> -inf: 1.8 + 0.8 G / 7.56 (same operation order as curves.py) */
#define FV_ECCENTRIC_ASYMPTOTE (FV_ECCENTRIC_PLATEAU + 0.8 * FV_CURVATURE_G / FV_ECCENTRIC_SLOPE)
/* fV as v~ -> +inf: -G */
#define FV_CONCENTRIC_ASYMPTOTE (-FV_CURVATURE_G)

/* backward-Euler solver settings of mtu.fiber_length_backward_euler / _backward_euler_solve */
#define BE_TOL 1e-14          /* m: Newton correction (or bisection step) that ends the solve */
#define BE_RESIDUAL_TOL 1e-15 /* m: |r| that counts as solved */
#define BE_MAX_EVALUATIONS 50

/* ---- parameter record (mtu.MuscleTendonParameters) ------------------------------------------- */

typedef struct {
  double f_max;
  double l_ce0;
  double l_see0;
  double k_see;
  double v_max_per_l_ce0;
  double fl_active_peak;      /* MuscleTendonParameters.fl_active_peak: 0.87 or 1 (NaN: invalid code) */
  int passive_zero_below;     /* MuscleTendonParameters.passive_zero_below_l_ce0: 0 or 1 (-1: invalid) */
  int readings_valid;         /* 0 when dynprm[6] or dynprm[7] is not 0 or 1 */
} mtu_params;

/* The number of dynprm values params_from reads (the layout of mjmtu/actuator_params.py); the
 * loader checks it (mjmtu_dynprm_size). */
#define MJMTU_DYNPRM_SIZE 8

/* dynprm = F_max, L_CE0, L_SEE0, K_SEE, Vmax_per_L_CE0, scheme, S2 reading, S3 reading (the
 * actuator's, or a caller's array of MJMTU_DYNPRM_SIZE values) */
static inline mtu_params params_from(const double* prm) {
  mtu_params p;
  p.f_max = prm[0];
  p.l_ce0 = prm[1];
  p.l_see0 = prm[2];
  p.k_see = prm[3];
  p.v_max_per_l_ce0 = prm[4];
  p.fl_active_peak = prm[6] == 0.0 ? FL_ACTIVE_PEAK : (prm[6] == 1.0 ? 1.0 : NAN);
  p.passive_zero_below = prm[7] == 0.0 ? 0 : (prm[7] == 1.0 ? 1 : -1);
  p.readings_valid = (prm[6] == 0.0 || prm[6] == 1.0) && p.passive_zero_below >= 0;
  return p;
}

static inline mtu_params params_of(const mjModel* m, int id) {
  return params_from(m->actuator_dynprm + (size_t)id * mjNDYN);
}

/* MuscleTendonParameters.v_max */
static inline double v_max(const mtu_params* p) {
  return p->v_max_per_l_ce0 * p->l_ce0;
}

/* The CE integration schemes, by their number in dynprm[5] (mtu._integration_scheme). */
enum { MJMTU_BACKWARD_EULER = 0, MJMTU_LINEARLY_IMPLICIT_EULER = 1, MJMTU_UNKNOWN_SCHEME = -1 };

/* ---- curves.c (mjmtu/curves.py) ---- */
double logaddexp(double x, double y);
double fl_active(const mtu_params* p, double l_norm);
double fl_passive(const mtu_params* p, double l_norm);
double fv_inverse(double f);
double fv_curve(double v);
double tendon_force_length(double stretch_m, double f_max, double k_see);

/* ---- callbacks.c ---- */
MJMTU_EXPORT void mjmtu_prescribe_fiber(const mjData* d, int actuator);

/* ---- fiber_step.c (mjmtu/mtu.py) ---- */
double tendon_force(const mtu_params* p, double l_see);
double tendon_length(const mtu_params* p, double force_n);
double activation_from_force(const mtu_params* p, double force_n, double l_ce, double v_ce);
double isometric_fiber_length(const mtu_params* p, double l_mtu, double activation);
int scheme_of(double value);
double fiber_length_backward_euler(const mtu_params* p, double l_ce_old, double l_mtu_new,
                                   double activation, double dt, int* evaluations);
double fiber_length_step(const mtu_params* p, int scheme, double l_ce_old, double l_mtu_new,
                         double activation, double dt, int* evaluations);

#endif  /* MJMTU_MTU_CORE_H_ */
