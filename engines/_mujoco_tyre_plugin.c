/* combistab.tyres: the tyre plug-in and the exact constant-forward-speed drive as a MuJoCo engine
 * plugin (passive and actuator capabilities, with an advance step).
 *
 * The lateral-force laws are not written here: engines/_mujoco_plugin.py generates them from the
 * registered tyre plug-in's SymPy expression (sympy.ccode) and puts them where COMBISTAB_TYRE_LAWS
 * stands below, so derive/, the other engines and this plugin share one definition.
 *
 * Configuration (MJCF plugin instance attributes; lengths m, loads N, stiffness N/rad, speed m/s):
 *   wheels     7 tokens per lumped wheel: BODY LAW X Y Q C MU (its body's name, the law's name,
 *              its position in the body frame, static load, cornering stiffness, friction)
 *   speed      the forward speed V of the towing body's origin, kept constant
 *   baumgarte  the rate beta [1/s] at which a drift of that speed is removed
 *   steered    (optional) one token per wheel, 1 for a steered wheel, 0 for the others; absent:
 *              none is steered
 *   steer      (optional) the name of a custom <numeric> element holding the steer table of
 *              delta(t) [rad] (scenarios/_steer_input.py): h [s], then the n >= 2 knot angles
 *              delta_k [rad], then the n knot rates delta'_k [rad/s] (size 1 + 2 n), knots at
 *              t_k = k h, the last angle 0; absent: straight ahead. init copies and checks it and
 *              refuses a malformed one (a line on MuJoCo's warning channel says what is wrong).
 * The instance is referenced by one actuator with a site transmission at the towing body's origin
 * along its x axis (gear 1 0 0 0 0 0): its force is the drive force D.
 *
 * Each evaluation of the equations (every RK4 stage):
 *   passive stage   each wheel's velocity in its body frame (mj_objectVelocity at the body origin:
 *                   (u_x, u_y) = (u - r y, v + r x)), tan(slip) = u_y / u_x, the law's lateral
 *                   force S along the body's y axis; per body, the wheels' force and yaw moment
 *                   into qfrc_passive by mj_applyFT (MuJoCo's own J^T). A steered wheel's slip is
 *                   alpha - delta(t), tan(alpha - delta) = (u_y cos d - u_x sin d) / (u_x cos d +
 *                   u_y sin d), its force still along the body's y axis (the small-angle convention
 *                   of the steer input); delta(t) is the table's cubic Hermite interpolant at
 *                   d->time, which MuJoCo's RK4 sets to each stage's own time (t, t + h/2, t + h/2,
 *                   t + h; checked on mujoco 4.2.0), so the stages see the input at their times.
 *                   The rolling-back check stays on u_x.
 *   actuator stage  the drive force that holds the towing body's forward speed u0 exactly:
 *                   u0' = g . qacc + v0 r0 = a, qacc = M^-1 (f - c + g D), so
 *                   D = (a - v0 r0 - g . M^-1 (f - c)) / (g . M^-1 g), with g the generalized
 *                   direction of a unit force along the towing body's x axis at its origin, f
 *                   qfrc_passive + qfrc_applied, c qfrc_bias and a = -beta (u0 - V) held over
 *                   the step.
 * After each step (advance): the step's drift of u0 is removed by projecting qvel onto u0 = V
 * along M^-1 g (the velocity change of an impulse of the drive), and a is set from what is left;
 * after the projection that is rounding (u0 - V <= 1e-14 m/s), so the Baumgarte term a matters
 * only where no projection follows a step (an integrator other than mj_step's, a state set by
 * hand before the first step).
 *
 * Applied loads: qfrc_applied enters f, so the drive holds u0 = V against it; xfrc_applied (the
 * viewer's mouse perturbation) does not (MuJoCo has no public call that maps it here), and then
 * only the projection after each step restores the speed.
 *
 * A wheel that does not roll forward (longitudinal velocity <= 0) or a non-finite force is
 * recorded in the plugin state (first time and reason) and that evaluation applies no tyre and no
 * drive force. Everything per data lives in mjData (plugin_data, plugin_state, its stack), nothing
 * in globals, so that threaded rollouts are bit-identical to serial ones.
 */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mujoco.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

#define PLUGIN_NAME "combistab.tyres"

/* COMBISTAB_TYRE_LAWS: N_LAWS, law_names[], law_functions[] (double t, Q, C, mu) -> S [N] */

/* The plugin state (mjtNum each), then tan(slip) of every wheel, then its force [N]. */
enum {
  STATE_SPEED,         /* V [m/s]: initialised from the "speed" attribute, may be set per run */
  STATE_RATE,          /* a [m/s^2]: the speed correction held over the step */
  STATE_TROUBLE,       /* 0, or the first trouble: 1 a wheel rolls back, 2 a non-finite force */
  STATE_TROUBLE_TIME,  /* the time [s] of the evaluation that first found it */
  STATE_DRIVE,         /* the last evaluation's drive force D [N] */
  STATE_DRIFT,         /* u0 - V [m/s] the last step left, before the projection */
  STATE_RESIDUAL,      /* u0 - V [m/s] after the projection */
  STATE_STEER,         /* the last evaluation's steer angle delta [rad] (0 without a table) */
  STATE_WHEELS
};

enum { TROUBLE_ROLLING_BACK = 1, TROUBLE_NON_FINITE = 2 };

static const char* const attributes[] = {"wheels", "speed", "baumgarte", "steered", "steer"};

typedef struct {
  int body, law, steered;
  double x, y, load, stiffness, mu;
} Wheel;

/* delta(t) [rad] as scenarios/_steer_input.py's SteerInput.angle, operation for operation (the
 * same rounding): the cubic Hermite interpolant of the knots (angles[k], rates[k]) at t_k = k h,
 * 0 outside [0, h (n - 1)]. */
static double steer_angle(const double* angles, const double* rates, int n, double h, double t) {
  if (!(t >= 0.0 && t <= h * (double)(n - 1))) return 0.0;
  double position = t / h, floor_position = floor(position);
  int k = floor_position < 0.0 ? 0 : (floor_position > n - 2 ? n - 2 : (int)floor_position);
  double s = position - (double)k;
  double a0 = angles[k], a1 = angles[k + 1], m0 = rates[k] * h, m1 = rates[k + 1] * h;
  double s2 = s * s, s3 = s * s * s;
  return (2.0 * s3 - 3.0 * s2 + 1.0) * a0 + (s3 - 2.0 * s2 + s) * m0 + (-2.0 * s3 + 3.0 * s2) * a1 +
         (s3 - s2) * m1;
}

typedef struct {
  int nwheel;
  Wheel* wheel;
  int towing_body;    /* the drive site's body: unit 0 */
  int drive_output;   /* the drive actuator's address in actuator_force */
  double baumgarte;
  int trouble_now;    /* set by this evaluation's passive stage */
  int nknot;          /* the steer table's knots (0: no table, straight ahead) */
  double steer_step;  /* its h [s] */
  double* steer;      /* its angles (nknot), then its rates (nknot): init's checked copy */
} Tyres;

/* The number of whitespace-separated tokens of text. */
static int count_tokens(const char* text) {
  int n = 0, inside = 0;
  for (const char* c = text; c && *c; c++) {
    int space = (*c == ' ' || *c == '\t' || *c == '\n' || *c == '\r');
    if (!space && !inside) n++;
    inside = !space;
  }
  return n;
}

static int wheel_count(const mjModel* m, int instance) {
  const char* wheels = mj_getPluginConfig(m, instance, "wheels");
  int n = wheels ? count_tokens(wheels) : 0;
  return n % 7 == 0 ? n / 7 : -1;
}

static int parse_number(const char* text, double* value) {
  char* end = NULL;
  if (!text || !*text) return -1;
  *value = strtod(text, &end);
  return (end && *end == '\0' && isfinite(*value)) ? 0 : -1;
}

static int nstate(const mjModel* m, int instance) {
  int n = wheel_count(m, instance);
  return STATE_WHEELS + 2 * (n > 0 ? n : 0);
}

static void reset(const mjModel* m, mjtNum* state, void* plugin_data, int instance) {
  (void)plugin_data;
  double speed = 0.0;
  mju_zero(state, nstate(m, instance));
  if (parse_number(mj_getPluginConfig(m, instance, "speed"), &speed) == 0) state[STATE_SPEED] = speed;
}

/* The towing body must be the planar root of the other units' joints: a child of the world with
 * slides along world x and y (dofs 0 and 1) and a hinge about z through its origin (dof 2), so
 * that u0 = cos(psi) x' + sin(psi) y' from qpos and qvel (the projection after each step). */
static const char* check_towing_body(const mjModel* m, int body) {
  if (m->body_parentid[body] != 0 || m->body_jntnum[body] != 3) {
    return "the drive site's body must be a child of the world with three joints (slide x, slide y, hinge z)";
  }
  static const int types[3] = {mjJNT_SLIDE, mjJNT_SLIDE, mjJNT_HINGE};
  static const double axes[3][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  for (int k = 0; k < 3; k++) {
    int j = m->body_jntadr[body] + k;
    if (m->jnt_type[j] != types[k] || m->jnt_dofadr[j] != k || m->jnt_qposadr[j] != k) {
      return "the towing body's joints must be slide x, slide y, hinge z at dofs 0, 1, 2";
    }
    for (int i = 0; i < 3; i++) {
      if (m->jnt_axis[3 * j + i] != axes[k][i]) return "the towing body's joint axes must be x, y, z";
      if (k == 2 && m->jnt_pos[3 * j + i] != 0.0) return "the towing body's hinge must be at its origin";
    }
  }
  return NULL;
}

static int fail(Tyres* tyres, const char* what) {
  mju_warning("%s: %s", PLUGIN_NAME, what);
  if (tyres) {
    free(tyres->wheel);
    free(tyres->steer);
    free(tyres);
  }
  return -1;
}

/* An optional attribute: NULL when absent or empty. */
static const char* optional_config(const mjModel* m, int instance, const char* name) {
  const char* text = mj_getPluginConfig(m, instance, name);
  return (text && count_tokens(text) > 0) ? text : NULL;
}

/* The 'steered' flags into the wheels; NULL, or what is wrong. */
static const char* read_steered(const mjModel* m, int instance, Tyres* tyres) {
  const char* text = optional_config(m, instance, "steered");
  if (!text) return NULL;
  if (count_tokens(text) != tyres->nwheel) {
    return "attribute 'steered' needs one token per wheel of 'wheels' (1 steered, 0 not)";
  }
  const char* c = text;
  for (int k = 0; k < tyres->nwheel; k++) {
    while (*c == ' ' || *c == '\t' || *c == '\n' || *c == '\r') c++;
    int flag = *c == '1' ? 1 : (*c == '0' ? 0 : -1);
    c++;
    if (flag < 0 || !(*c == '\0' || *c == ' ' || *c == '\t' || *c == '\n' || *c == '\r')) {
      return "attribute 'steered' must be tokens 0 or 1, one per wheel";
    }
    tyres->wheel[k].steered = flag;
  }
  return NULL;
}

/* The steer table named by 'steer', checked and copied; NULL, or what is wrong. */
static const char* read_steer_table(const mjModel* m, int instance, Tyres* tyres) {
  const char* name = optional_config(m, instance, "steer");
  if (!name) return NULL;
  int id = mj_name2id(m, mjOBJ_NUMERIC, name);
  if (id < 0) return "attribute 'steer' names no custom <numeric> element of the model";
  int size = m->numeric_size[id];
  const mjtNum* data = m->numeric_data + m->numeric_adr[id];
  if (size < 5 || size % 2 != 1) {
    return "the steer table must be h, then n >= 2 angles, then n rates (an odd size >= 5)";
  }
  for (int i = 0; i < size; i++) {
    if (!isfinite(data[i])) return "the steer table's numbers must be finite";
  }
  int n = (size - 1) / 2;
  if (!(data[0] > 0.0)) return "the steer table's step h (its first number) must be > 0 s";
  if (data[n] != 0.0) return "the steer table must end straight ahead (its last angle 0)";
  int steered = 0;
  for (int k = 0; k < tyres->nwheel; k++) steered += tyres->wheel[k].steered;
  if (!steered) return "a steer table needs steered wheels (attribute 'steered')";
  tyres->steer = (double*)malloc(2 * n * sizeof(double));
  if (!tyres->steer) return "out of memory";
  memcpy(tyres->steer, data + 1, 2 * n * sizeof(double));
  tyres->steer_step = data[0];
  tyres->nknot = n;
  return NULL;
}

static int init(const mjModel* m, mjData* d, int instance) {
  Tyres* tyres = (Tyres*)calloc(1, sizeof(Tyres));
  if (!tyres) return fail(NULL, "out of memory");
  int n = wheel_count(m, instance);
  if (n <= 0) return fail(tyres, "attribute 'wheels' needs 7 tokens per wheel: BODY LAW X Y Q C MU");
  if (parse_number(mj_getPluginConfig(m, instance, "baumgarte"), &tyres->baumgarte) != 0 ||
      tyres->baumgarte < 0) {
    return fail(tyres, "attribute 'baumgarte' must be a finite number >= 0 [1/s]");
  }
  double speed;
  if (parse_number(mj_getPluginConfig(m, instance, "speed"), &speed) != 0 || !(speed > 0)) {
    return fail(tyres, "attribute 'speed' must be a finite number > 0 [m/s]");
  }
  tyres->nwheel = n;
  tyres->wheel = (Wheel*)calloc(n, sizeof(Wheel));
  char* text = strdup(mj_getPluginConfig(m, instance, "wheels"));
  if (!tyres->wheel || !text) {
    free(text);
    return fail(tyres, "out of memory");
  }
  char* save = NULL;
  char* token[7];
  for (int k = 0; k < n; k++) {
    int missing = 0;
    for (int i = 0; i < 7; i++) {
      token[i] = strtok_r(k == 0 && i == 0 ? text : NULL, " \t\r\n", &save);
      missing = missing || !token[i];
    }
    if (missing) {  /* cannot happen after wheel_count, kept for safety */
      free(text);
      return fail(tyres, "attribute 'wheels' needs 7 tokens per wheel: BODY LAW X Y Q C MU");
    }
    Wheel* w = &tyres->wheel[k];
    w->body = mj_name2id(m, mjOBJ_BODY, token[0]);
    w->law = -1;
    for (int l = 0; l < N_LAWS; l++) {
      if (strcmp(token[1], law_names[l]) == 0) w->law = l;
    }
    int bad = w->body < 0 || w->law < 0;
    bad = bad || parse_number(token[2], &w->x) || parse_number(token[3], &w->y);
    bad = bad || parse_number(token[4], &w->load) || parse_number(token[5], &w->stiffness);
    bad = bad || parse_number(token[6], &w->mu);
    bad = bad || !(w->load > 0) || !(w->stiffness > 0) || !(w->mu > 0);
    if (bad) {
      mju_warning("%s: wheel %d of attribute 'wheels' (body '%s', law '%s') is not BODY LAW X Y Q C MU: "
                  "a body of the model, a known law, then numbers with Q, C, MU > 0",
                  PLUGIN_NAME, k, token[0] ? token[0] : "", token[1] ? token[1] : "");
      free(text);
      return fail(tyres, "bad 'wheels' attribute (see the line above)");
    }
  }
  free(text);
  const char* steer_problem = read_steered(m, instance, tyres);
  if (!steer_problem) steer_problem = read_steer_table(m, instance, tyres);
  if (steer_problem) return fail(tyres, steer_problem);
  tyres->drive_output = -1;
  for (int i = 0; i < m->nu; i++) {
    if (m->actuator_plugin[i] == instance) {
      if (m->actuator_trntype[i] != mjTRN_SITE || tyres->drive_output >= 0) {
        return fail(tyres, "the instance needs exactly one actuator, with a site transmission");
      }
      int site = m->actuator_trnid[2 * i];
      const mjtNum* pos = m->site_pos + 3 * site;
      const mjtNum* quat = m->site_quat + 4 * site;
      const mjtNum* gear = m->actuator_gear + 6 * i;
      if (pos[0] != 0 || pos[1] != 0 || pos[2] != 0 || quat[0] != 1 || quat[1] != 0 || quat[2] != 0 ||
          quat[3] != 0 || gear[0] != 1 || gear[1] != 0 || gear[2] != 0 || gear[3] != 0 || gear[4] != 0 ||
          gear[5] != 0) {
        return fail(tyres, "the drive actuator's site must be its body's origin, aligned with the body "
                           "(no rotation), with gear 1 0 0 0 0 0: the drive pushes along the body's x axis");
      }
      tyres->towing_body = m->site_bodyid[site];
      tyres->drive_output = m->actuator_outadr[i];
    }
  }
  if (tyres->drive_output < 0) return fail(tyres, "no actuator references the instance (the drive)");
  const char* problem = check_towing_body(m, tyres->towing_body);
  if (problem) return fail(tyres, problem);
  d->plugin_data[instance] = (uintptr_t)tyres;
  return 0;
}

static void destroy(mjData* d, int instance) {
  Tyres* tyres = (Tyres*)d->plugin_data[instance];
  if (tyres) {
    free(tyres->wheel);
    free(tyres->steer);
    free(tyres);
  }
  d->plugin_data[instance] = 0;
}

static void record_trouble(mjtNum* state, int code, double time) {
  if (state[STATE_TROUBLE] == 0) {
    state[STATE_TROUBLE] = code;
    state[STATE_TROUBLE_TIME] = time;
  }
}

/* Passive stage: the wheels' lateral forces into qfrc_passive (none when a wheel is in trouble). */
static void tyre_forces(const mjModel* m, mjData* d, Tyres* tyres, mjtNum* state) {
  int nv = m->nv, n = tyres->nwheel, trouble = 0;
  double delta = tyres->nknot ? steer_angle(tyres->steer, tyres->steer + tyres->nknot, tyres->nknot,
                                            tyres->steer_step, d->time)
                              : 0.0;
  double cos_delta = cos(delta), sin_delta = sin(delta);
  state[STATE_STEER] = delta;
  mj_markStack(d);
  mjtNum* f = mj_stackAllocNum(d, nv);
  mju_zero(f, nv);
  for (int k = 0; k < n && !trouble;) {
    int body = tyres->wheel[k].body;
    mjtNum velocity[6];  /* at the body origin, body axes: (rotation, translation) */
    mj_objectVelocity(m, d, mjOBJ_XBODY, body, velocity, 1);
    double r = velocity[2], u = velocity[3], v = velocity[4], lateral = 0.0, moment = 0.0;
    for (; k < n && tyres->wheel[k].body == body; k++) {
      const Wheel* w = &tyres->wheel[k];
      double longitudinal = u - r * w->y;
      if (!(longitudinal > 0.0)) {
        trouble = longitudinal <= 0.0 ? TROUBLE_ROLLING_BACK : TROUBLE_NON_FINITE;
        break;
      }
      /* tan(alpha - delta) of a steered wheel; without steer (delta = 0) the same branch as before
       * the steer input, so a model without a table steps bit-identically. */
      double t = (w->steered && delta != 0.0)
                     ? ((v + r * w->x) * cos_delta - longitudinal * sin_delta) /
                           (longitudinal * cos_delta + (v + r * w->x) * sin_delta)
                     : (v + r * w->x) / longitudinal;
      double s = law_functions[w->law](t, w->load, w->stiffness, w->mu);
      if (!isfinite(s)) {
        trouble = TROUBLE_NON_FINITE;
        break;
      }
      state[STATE_WHEELS + k] = t;
      state[STATE_WHEELS + n + k] = s;
      lateral += s;
      moment += w->x * s;
    }
    if (trouble) break;
    const mjtNum* R = d->xmat + 9 * body;  /* row-major: column j is (R[j], R[3 + j], R[6 + j]) */
    mjtNum force[3] = {lateral * R[1], lateral * R[4], lateral * R[7]};
    mjtNum torque[3] = {moment * R[2], moment * R[5], moment * R[8]};
    mj_applyFT(m, d, force, torque, d->xpos + 3 * body, body, f);
  }
  tyres->trouble_now = trouble;
  if (trouble) {
    record_trouble(state, trouble, d->time);
  } else {
    mju_addTo(d->qfrc_passive, f, nv);
  }
  mj_freeStack(d);
}

/* Actuator stage: the drive force D that holds u0' = a (see the header). */
static void drive_force(const mjModel* m, mjData* d, Tyres* tyres, mjtNum* state) {
  int nv = m->nv, body = tyres->towing_body;
  double drive = 0.0;
  if (!tyres->trouble_now) {
    mj_markStack(d);
    mjtNum* rhs = mj_stackAllocNum(d, 2 * nv);
    mjtNum* solution = mj_stackAllocNum(d, 2 * nv);
    const mjtNum* R = d->xmat + 9 * body;
    mjtNum x_axis[3] = {R[0], R[3], R[6]}, no_torque[3] = {0.0, 0.0, 0.0};
    mju_zero(rhs, nv);
    mj_applyFT(m, d, x_axis, no_torque, d->xpos + 3 * body, body, rhs);
    for (int i = 0; i < nv; i++) rhs[nv + i] = d->qfrc_passive[i] + d->qfrc_applied[i] - d->qfrc_bias[i];
    mj_solveM(m, d, solution, rhs, 2);
    mjtNum velocity[6];
    mj_objectVelocity(m, d, mjOBJ_XBODY, body, velocity, 1);
    double r0 = velocity[2], v0 = velocity[4];
    drive = (state[STATE_RATE] - v0 * r0 - mju_dot(rhs, solution + nv, nv)) / mju_dot(rhs, solution, nv);
    if (!isfinite(drive)) {
      record_trouble(state, TROUBLE_NON_FINITE, d->time);
      drive = 0.0;
    }
    mj_freeStack(d);
  }
  d->actuator_force[tyres->drive_output] = drive;
  state[STATE_DRIVE] = drive;
}

static void compute(const mjModel* m, mjData* d, int instance, int capability_bit) {
  Tyres* tyres = (Tyres*)d->plugin_data[instance];
  mjtNum* state = d->plugin_state + m->plugin_stateadr[instance];
  if (capability_bit == mjPLUGIN_PASSIVE) {
    tyre_forces(m, d, tyres, state);
  } else if (capability_bit == mjPLUGIN_ACTUATOR) {
    drive_force(m, d, tyres, state);
  }
}

/* After each step: project qvel onto u0 = V along M^-1 g (M as the step's last stage left it)
 * and hold a = -beta (u0 - V) over the next step. */
static void advance(const mjModel* m, mjData* d, int instance) {
  Tyres* tyres = (Tyres*)d->plugin_data[instance];
  mjtNum* state = d->plugin_state + m->plugin_stateadr[instance];
  int nv = m->nv;
  double speed = state[STATE_SPEED], c = cos(d->qpos[2]), s = sin(d->qpos[2]);
  double error = c * d->qvel[0] + s * d->qvel[1] - speed;
  state[STATE_DRIFT] = error;
  if (error != 0.0) {
    mj_markStack(d);
    mjtNum* row = mj_stackAllocNum(d, nv);
    mjtNum* solution = mj_stackAllocNum(d, nv);
    mju_zero(row, nv);
    row[0] = c;
    row[1] = s;
    mj_solveM(m, d, solution, row, 1);
    double scale = error / mju_dot(row, solution, nv);
    for (int i = 0; i < nv; i++) d->qvel[i] -= solution[i] * scale;
    error = c * d->qvel[0] + s * d->qvel[1] - speed;
    mj_freeStack(d);
  }
  state[STATE_RESIDUAL] = error;
  state[STATE_RATE] = -tyres->baumgarte * error;
}

/* For tests and tools: the law `law` (an index of law_names) at one slip; NaN for a bad index. */
double combistab_lateral_force(int law, double tan_slip, double load, double stiffness, double mu) {
  return (law >= 0 && law < N_LAWS) ? law_functions[law](tan_slip, load, stiffness, mu) : NAN;
}

/* For tests and tools: the plugin's own delta(t) [rad] of a table (angles, then rates: 2 n). */
double combistab_steer_angle(const double* table, int n, double h, double t) {
  return (n >= 2 && h > 0.0) ? steer_angle(table, table + n, n, h, t) : NAN;
}

mjPLUGIN_LIB_INIT(combistab_tyres) {
  mjpPlugin plugin;
  mjp_defaultPlugin(&plugin);
  plugin.name = PLUGIN_NAME;
  plugin.capabilityflags = mjPLUGIN_PASSIVE | mjPLUGIN_ACTUATOR;
  plugin.nattribute = sizeof(attributes) / sizeof(attributes[0]);
  plugin.attributes = attributes;
  plugin.nstate = nstate;
  plugin.init = init;
  plugin.destroy = destroy;
  plugin.reset = reset;
  plugin.compute = compute;
  plugin.advance = advance;
  mjp_registerPlugin(&plugin);
}
