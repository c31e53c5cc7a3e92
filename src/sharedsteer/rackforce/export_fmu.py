"""FMI 2.0 co-simulation FMUs: the LT/BT/RR rack force estimators and the steering wheel, in standard C.

The FMU wraps the C99 estimator step of :mod:`sharedsteer.rackforce.export_c` (the same model
equations, generated from the CasADi variants of the model functions) in the FMI 2.0
co-simulation interface, so that CarMaker, CarSim, Simulink or any FMI master can run the
estimator in its own loop. :func:`build_fmu` writes ``modelDescription.xml``, the C source in
``sources/`` and ``binaries/linux64/<modelIdentifier>.so`` compiled with the system C compiler, and
zips them into the ``.fmu``.

Variables (SI units): inputs ``steering_angle`` (road wheel, rad), ``speed`` (m/s),
``lateral_slope`` (rad), ``longitudinal_slope`` (rad); outputs ``rack_force`` (N),
``aligning_moment`` (N m), ``slip_angle_front`` (rad), ``lateral_speed`` (m/s), ``yaw_rate``
(rad/s). The outputs depend directly on the inputs (the tire forces at the current steering
angle), as the estimator's do: after ``fmi2SetReal`` of the inputs at a communication point
``t``, ``fmi2GetReal`` returns the estimate of the sample at ``t``; ``fmi2DoStep(t, h)`` takes that
sample and advances the bicycle to ``t + h`` with the inputs held. A master that sets the inputs
at each communication point, reads the outputs and steps therefore gets exactly the samples of
:func:`sharedsteer.rackforce.estimate` on the same record (tested with fmpy to 1e-9). The vehicle
is compiled in as constants at export (``--vehicle``, and ``tire`` for RR).

The RR FMU is the rigid-ring estimator with its 3D tandem-cam enveloping over cleats (spec
4.3.2.3, :mod:`sharedsteer.models.enveloping`). The road is a table of parameters (variability
``fixed``, set before ``fmi2ExitInitializationMode``; :func:`rr_parameters`): ``cleat_count`` and
``cleat_<k>_station``, ``_height``, ``_length``, ``_angle`` for a fixed number of slots, with the
export's cleats (``--cleats``) as start values, so a master can load another road without a new
export. The front-axle station is either the extra input ``station`` (``use_station = 1``, the
master's own road coordinate, e.g. CarMaker's) or integrated from the speed and heading with the
CG at 0 at the first sample (``use_station = 0``, the default, as ``estimate`` without a station
column). Extra outputs: the effective road and contact of one front tire (:data:`RR_OUTPUTS`).

The FMI 2.0 types and function signatures used are written here from the FMI 2.0 standard
(Modelica Association, *Functional Mock-up Interface for Model Exchange and Co-Simulation*,
version 2.0, 2014, sec. 2.1.2-2.1.9 and 4.2); no header is copied.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
import types
import uuid
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

from sharedsteer import __version__
from sharedsteer.automation.torque import PIGains, pi_law_step
from sharedsteer.errors import InputError
from sharedsteer.models.enveloping import cleat_arrays
from sharedsteer.models.steering import (TABLE_3_1, SteeringParams, arm_torque, automation_torque, centering_torque,
                                         road_wheel_angle, saturate_motor_torque, steering_step_model)
from sharedsteer.rackforce.estimators import resolve_vehicle
from sharedsteer.rackforce.export_c import c_source, emit_c

ESTIMATORS = {"lt": "linear", "bt": "brush", "rr": "rigid_ring"}
INPUTS = (("steering_angle", "rad", "road-wheel steering angle"), ("speed", "m/s", "forward speed"),
          ("lateral_slope", "rad", "lateral road slope, positive right side lower"),
          ("longitudinal_slope", "rad", "longitudinal road slope, positive uphill"))
OUTPUTS = (("rack_force", "N", "rack force i_p M_zf, positive pushes the road wheels left (eq. 4.17)"),
           ("aligning_moment", "N.m", "front axle aligning moment"),
           ("slip_angle_front", "rad", "front slip angle"),
           ("lateral_speed", "m/s", "lateral speed of the bicycle"),
           ("yaw_rate", "rad/s", "yaw rate of the bicycle"))
_UNITS = {"rad": 'rad="1"', "m/s": 'm="1" s="-1"', "N": 'kg="1" m="1" s="-2"', "N.m": 'kg="1" m="2" s="-2"',
          "rad/s": 'rad="1" s="-1"'}

_FMI2_DECLARATIONS = r"""
/* ---- FMI 2.0 declarations, written from the FMI 2.0 standard (sec. 2.1.2-2.1.9) ---- */
#include <stddef.h>
#include <stdlib.h>
#include <string.h>
typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte;
#define fmi2True 1
#define fmi2False 0
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum { fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated } fmi2StatusKind;
typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
typedef void *(*fmi2CallbackAllocateMemory)(size_t, size_t);
typedef void (*fmi2CallbackFreeMemory)(void *);
typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment, fmi2Status);
typedef struct {
  fmi2CallbackLogger logger;
  fmi2CallbackAllocateMemory allocateMemory;
  fmi2CallbackFreeMemory freeMemory;
  fmi2StepFinished stepFinished;
  fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;
#define FMI2_API __attribute__((visibility("default")))
"""

_FMI2_WRAPPER = r"""
/* ---- FMI 2.0 co-simulation wrapper of the estimator above ---- */
#define N_IN 4
#define N_OUT 5
#define GUID "{guid}"

typedef struct {{
  rf_state s;            /* the samples taken so far */
  double u[N_IN];        /* inputs set for the current communication point */
  double time;           /* the current communication point */
  fmi2CallbackFunctions cb;
  char name[64];
}} rf_fmu;

static void rf_fmu_log(rf_fmu *m, fmi2Status st, const char *msg) {{
  if (m->cb.logger) m->cb.logger(m->cb.componentEnvironment, m->name, st, "error", "%s", msg);
}}

/* the outputs of the sample at the current time with the current inputs (on a copy: not taken) */
static void rf_fmu_outputs(const rf_fmu *m, double out[N_OUT]) {{
  rf_state tmp = m->s;
  rf_step(&tmp, m->time, m->u[0], m->u[1], m->u[2], m->u[3], out);
}}

FMI2_API const char *fmi2GetTypesPlatform(void) {{ return "default"; }}
FMI2_API const char *fmi2GetVersion(void) {{ return "2.0"; }}
FMI2_API fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {{
  (void)c; (void)on; (void)n; (void)cat; return fmi2OK;
}}

FMI2_API fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String location,
                                       const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                                       fmi2Boolean loggingOn) {{
  rf_fmu *m;
  (void)location; (void)visible; (void)loggingOn;
  if (type != fmi2CoSimulation || guid == NULL || strcmp(guid, GUID) != 0) return NULL;
  m = (functions && functions->allocateMemory) ? (rf_fmu *)functions->allocateMemory(1, sizeof(rf_fmu))
                                               : (rf_fmu *)calloc(1, sizeof(rf_fmu));
  if (!m) return NULL;
  memset(m, 0, sizeof(*m));
  if (functions) m->cb = *functions;
  strncpy(m->name, name ? name : "rackforce", sizeof(m->name) - 1);
  rf_init(&m->s);
  return m;
}}

FMI2_API void fmi2FreeInstance(fmi2Component c) {{
  rf_fmu *m = (rf_fmu *)c;
  if (!m) return;
  if (m->cb.freeMemory) m->cb.freeMemory(m); else free(m);
}}

FMI2_API fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol, fmi2Real start,
                                        fmi2Boolean stopDefined, fmi2Real stop) {{
  rf_fmu *m = (rf_fmu *)c;
  (void)tolDefined; (void)tol; (void)stopDefined; (void)stop;
  m->time = start;
  return fmi2OK;
}}
FMI2_API fmi2Status fmi2EnterInitializationMode(fmi2Component c) {{ (void)c; return fmi2OK; }}
FMI2_API fmi2Status fmi2ExitInitializationMode(fmi2Component c) {{ (void)c; return fmi2OK; }}
FMI2_API fmi2Status fmi2Terminate(fmi2Component c) {{ (void)c; return fmi2OK; }}
FMI2_API fmi2Status fmi2Reset(fmi2Component c) {{
  rf_fmu *m = (rf_fmu *)c;
  rf_init(&m->s); memset(m->u, 0, sizeof(m->u)); m->time = 0.0;
  return fmi2OK;
}}

FMI2_API fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {{
  rf_fmu *m = (rf_fmu *)c;
  double out[N_OUT];
  size_t i;
  int have = 0;
  for (i = 0; i < n; ++i) {{
    if (vr[i] < N_IN) value[i] = m->u[vr[i]];
    else if (vr[i] < N_IN + N_OUT) {{
      if (!have) {{ rf_fmu_outputs(m, out); have = 1; }}
      value[i] = out[vr[i] - N_IN];
    }} else {{ rf_fmu_log(m, fmi2Error, "fmi2GetReal: unknown value reference"); return fmi2Error; }}
  }}
  return fmi2OK;
}}

FMI2_API fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {{
  rf_fmu *m = (rf_fmu *)c;
  size_t i;
  for (i = 0; i < n; ++i) {{
    if (vr[i] >= N_IN) {{ rf_fmu_log(m, fmi2Error, "fmi2SetReal: only the four inputs can be set"); return fmi2Error; }}
    m->u[vr[i]] = value[i];
  }}
  return fmi2OK;
}}

FMI2_API fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {{
  rf_fmu *m = (rf_fmu *)c;
  (void)noSetFMUStatePriorToCurrentPoint;
  if (!(h > 0.0)) {{ rf_fmu_log(m, fmi2Error, "fmi2DoStep: the step size must be > 0"); return fmi2Error; }}
  /* take the sample at t with the inputs set for t; the next one advances from it with them held */
  rf_step(&m->s, t, m->u[0], m->u[1], m->u[2], m->u[3], 0);
  m->time = t + h;
  return fmi2OK;
}}

#define RF_UNSUPPORTED(decl) FMI2_API fmi2Status decl {{ return fmi2Error; }}
RF_UNSUPPORTED(fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]))
RF_UNSUPPORTED(fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]))
RF_UNSUPPORTED(fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]))
RF_UNSUPPORTED(fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]))
RF_UNSUPPORTED(fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]))
RF_UNSUPPORTED(fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]))
RF_UNSUPPORTED(fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s))
RF_UNSUPPORTED(fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s))
RF_UNSUPPORTED(fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s))
RF_UNSUPPORTED(fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *size))
RF_UNSUPPORTED(fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t size))
RF_UNSUPPORTED(fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t size, fmi2FMUstate *s))
RF_UNSUPPORTED(fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                            const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[]))
RF_UNSUPPORTED(fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                           const fmi2Integer order[], const fmi2Real value[]))
RF_UNSUPPORTED(fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                            const fmi2Integer order[], fmi2Real value[]))
RF_UNSUPPORTED(fmi2CancelStep(fmi2Component c))
RF_UNSUPPORTED(fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value))
RF_UNSUPPORTED(fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value))
RF_UNSUPPORTED(fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value))
RF_UNSUPPORTED(fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value))
RF_UNSUPPORTED(fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value))
"""


_FMI2_WRAPPER_RR = r"""
/* ---- FMI 2.0 co-simulation wrapper of the rigid-ring estimator above, with its road ---- */
#define N_IN 4                       /* value references 0-3; the station input is VR_STATION */
#define N_OUT 5                      /* value references 4-8; the RR outputs are VR_RR_OUT.. */
#define VR_STATION 9
#define VR_RR_OUT 10
#define N_RR_OUT 5
#define VR_PAR 15                    /* use_station, cleat_count, then station, height, length, angle per cleat */
#define N_PAR (2 + 4 * RF_MAX_CLEATS)
#define GUID "{guid}"
static const double rf_defaults[N_PAR] = {{ {defaults} }};

typedef struct {{
  rf_state s;            /* the samples taken so far */
  rf_cleats road;        /* the cleat table of the parameters, sorted */
  double u[N_IN + 1];    /* inputs set for the current communication point, then the station */
  double p[N_PAR];       /* parameters */
  double time;           /* the current communication point */
  int initialized;
  fmi2CallbackFunctions cb;
  char name[64];
}} rf_fmu;

static void rf_fmu_log(rf_fmu *m, fmi2Status st, const char *msg) {{
  if (m->cb.logger) m->cb.logger(m->cb.componentEnvironment, m->name, st, "error", "%s", msg);
}}

/* the cleat table of the parameters; 0, or a message */
static const char *rf_fmu_road(rf_fmu *m) {{
  double st[RF_MAX_CLEATS], h[RF_MAX_CLEATS], len[RF_MAX_CLEATS], ang[RF_MAX_CLEATS];
  const double count = m->p[1];
  long n, k;
  if (!(count >= 0.0 && count <= RF_MAX_CLEATS && count == floor(count)))
    return "cleat_count must be a whole number from 0 to the FMU's capacity (the number of cleat_k parameters)";
  if (m->p[0] != 0.0 && m->p[0] != 1.0) return "use_station must be 0 or 1";
  n = (long)count;
  for (k = 0; k < n; ++k) {{
    st[k] = m->p[2 + 4 * k]; h[k] = m->p[3 + 4 * k]; len[k] = m->p[4 + 4 * k]; ang[k] = m->p[5 + 4 * k];
  }}
  switch (rf_set_cleats(&m->road, n, st, h, len, ang)) {{
    case 0: return 0;
    case -2: return "a cleat parameter is not finite";
    case -3: return "a cleat height is below 0 m (potholes are not modelled)";
    case -4: return "a cleat length must be > 0 m";
    case -5: return "a cleat angle must be within +-1.5 rad of transverse";
    default: return "the cleat table was refused";
  }}
}}

/* the outputs of the sample at the current time with the current inputs (on a copy: not taken) */
static void rf_fmu_outputs(const rf_fmu *m, double out[N_OUT + N_RR_OUT]) {{
  rf_state tmp = m->s;
  rf_step_road(&tmp, &m->road, m->time, m->u[0], m->u[1], m->u[2], m->u[3], m->u[4], m->p[0] != 0.0, out, out + N_OUT);
}}

FMI2_API const char *fmi2GetTypesPlatform(void) {{ return "default"; }}
FMI2_API const char *fmi2GetVersion(void) {{ return "2.0"; }}
FMI2_API fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {{
  (void)c; (void)on; (void)n; (void)cat; return fmi2OK;
}}

static void rf_fmu_defaults(rf_fmu *m) {{
  memcpy(m->p, rf_defaults, sizeof(rf_defaults));
  memset(m->u, 0, sizeof(m->u));
  rf_fmu_road(m);  /* the export's cleats, valid by construction */
  rf_init(&m->s);
  m->time = 0.0; m->initialized = 0;
}}

FMI2_API fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String location,
                                       const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                                       fmi2Boolean loggingOn) {{
  rf_fmu *m;
  (void)location; (void)visible; (void)loggingOn;
  if (type != fmi2CoSimulation || guid == NULL || strcmp(guid, GUID) != 0) return NULL;
  m = (functions && functions->allocateMemory) ? (rf_fmu *)functions->allocateMemory(1, sizeof(rf_fmu))
                                               : (rf_fmu *)calloc(1, sizeof(rf_fmu));
  if (!m) return NULL;
  memset(m, 0, sizeof(*m));
  if (functions) m->cb = *functions;
  strncpy(m->name, name ? name : "rackforce", sizeof(m->name) - 1);
  rf_fmu_defaults(m);
  return m;
}}

FMI2_API void fmi2FreeInstance(fmi2Component c) {{
  rf_fmu *m = (rf_fmu *)c;
  if (!m) return;
  if (m->cb.freeMemory) m->cb.freeMemory(m); else free(m);
}}

FMI2_API fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol, fmi2Real start,
                                        fmi2Boolean stopDefined, fmi2Real stop) {{
  rf_fmu *m = (rf_fmu *)c;
  (void)tolDefined; (void)tol; (void)stopDefined; (void)stop;
  m->time = start;
  return fmi2OK;
}}
FMI2_API fmi2Status fmi2EnterInitializationMode(fmi2Component c) {{ (void)c; return fmi2OK; }}
FMI2_API fmi2Status fmi2ExitInitializationMode(fmi2Component c) {{
  rf_fmu *m = (rf_fmu *)c;
  const char *why = rf_fmu_road(m);
  if (why) {{ rf_fmu_log(m, fmi2Error, why); return fmi2Error; }}
  m->initialized = 1;
  return fmi2OK;
}}
FMI2_API fmi2Status fmi2Terminate(fmi2Component c) {{ (void)c; return fmi2OK; }}
FMI2_API fmi2Status fmi2Reset(fmi2Component c) {{
  rf_fmu_defaults((rf_fmu *)c);
  return fmi2OK;
}}

FMI2_API fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {{
  rf_fmu *m = (rf_fmu *)c;
  double out[N_OUT + N_RR_OUT];
  size_t i;
  int have = 0;
  for (i = 0; i < n; ++i) {{
    const unsigned int r = vr[i];
    if (r < N_IN) value[i] = m->u[r];
    else if (r == VR_STATION) value[i] = m->u[N_IN];
    else if (r < N_IN + N_OUT || (r >= VR_RR_OUT && r < VR_RR_OUT + N_RR_OUT)) {{
      if (!have) {{ rf_fmu_outputs(m, out); have = 1; }}
      value[i] = r < N_IN + N_OUT ? out[r - N_IN] : out[N_OUT + r - VR_RR_OUT];
    }} else if (r >= VR_PAR && r < VR_PAR + N_PAR) value[i] = m->p[r - VR_PAR];
    else {{ rf_fmu_log(m, fmi2Error, "fmi2GetReal: unknown value reference"); return fmi2Error; }}
  }}
  return fmi2OK;
}}

FMI2_API fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {{
  rf_fmu *m = (rf_fmu *)c;
  size_t i;
  for (i = 0; i < n; ++i) {{
    const unsigned int r = vr[i];
    if (r < N_IN) m->u[r] = value[i];
    else if (r == VR_STATION) m->u[N_IN] = value[i];
    else if (r >= VR_PAR && r < VR_PAR + N_PAR) {{
      if (m->initialized) {{
        rf_fmu_log(m, fmi2Error, "parameters are fixed: set them before fmi2ExitInitializationMode"); return fmi2Error;
      }}
      m->p[r - VR_PAR] = value[i];
    }} else {{ rf_fmu_log(m, fmi2Error, "fmi2SetReal: outputs cannot be set"); return fmi2Error; }}
  }}
  return fmi2OK;
}}

FMI2_API fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {{
  rf_fmu *m = (rf_fmu *)c;
  (void)noSetFMUStatePriorToCurrentPoint;
  if (!(h > 0.0)) {{ rf_fmu_log(m, fmi2Error, "fmi2DoStep: the step size must be > 0"); return fmi2Error; }}
  /* take the sample at t with the inputs set for t; the next one advances from it with them held */
  rf_step_road(&m->s, &m->road, t, m->u[0], m->u[1], m->u[2], m->u[3], m->u[4], m->p[0] != 0.0, 0, 0);
  m->time = t + h;
  return fmi2OK;
}}
"""

RR_INPUT = ("station", "m", "front-axle station along the road (used with use_station = 1)")
RR_OUTPUTS = (("effective_height", "m", "effective road height w under one front tire (enveloping, spec 4.3.2.3)"),
              ("effective_banking", "rad", "effective banking beta_x under one front tire, positive left side higher"),
              ("effective_forward_slope", "rad", "effective forward slope beta_y under one front tire, positive rising"),
              ("radial_deflection", "m", "radial deflection rho_z of one front tire (eq. 4.12)"),
              ("contact_normal_force", "N", "contact-patch normal force F_cN of one front tire (eq. 4.14)"))
CLEAT_FIELDS = (("station", "m", "station of the leading edge at the road centreline (front-axle stations)"),
                ("height", "m", "height, >= 0"), ("length", "m", "length across the cleat, > 0"),
                ("angle", "rad", "angle from the road's transverse direction, 0 = transverse, within +-1.5"))
DEFAULT_FMU_MAX_CLEATS = 16
"""Cleat slots of the RR FMU when the export's road has fewer (chosen: 64 parameters)."""


def rr_parameters(cleats=None, max_cleats=None):
    """``(name, unit, start, description)`` of the RR FMU's parameters (variability ``fixed``).

    ``use_station`` (0: the front-axle station is integrated from the speed and heading with the CG
    at 0 at the first sample, as :func:`~sharedsteer.rackforce.estimate` without a ``station``
    column; 1: it is the input ``station``), ``cleat_count`` and ``cleat_<k>_station``,
    ``_height``, ``_length``, ``_angle`` for ``k = 1 .. max_cleats`` (only the first
    ``cleat_count`` are used, in any order), with the export's cleats as start values.

    Parameters
    ----------
    cleats : sequence of cleats or 4-tuple of arrays, optional
        The road's cleats (:func:`~sharedsteer.models.enveloping.cleat_arrays`); default none.
    max_cleats : int, optional
        Number of cleat slots; default the larger of the number of cleats and
        :data:`DEFAULT_FMU_MAX_CLEATS`.

    Returns
    -------
    tuple of (str, str, float, str)
        One entry per parameter.

    Raises
    ------
    InputError
        For invalid cleats, or ``max_cleats`` below the number of cleats or not a whole number >= 1.

    Examples
    --------
    >>> pars = rr_parameters([dict(station=12.0, height=0.02, length=0.04, angle=0.0)], max_cleats=2)
    >>> [(name, start) for name, _, start, _ in pars[:4]]
    [('use_station', 0.0), ('cleat_count', 1.0), ('cleat_1_station', 12.0), ('cleat_1_height', 0.02)]
    >>> len(pars)   # 2 + 4 per slot
    10
    """
    arrays = cleat_arrays(cleats) if cleats is not None and len(cleats) else None
    n = 0 if arrays is None else int(arrays[0].size)
    cap = max(n, DEFAULT_FMU_MAX_CLEATS) if max_cleats is None else max_cleats
    if isinstance(cap, bool) or int(cap) != cap or cap < 1:
        raise InputError(f"--max-cleats must be a whole number >= 1, got {cap!r}")
    if cap < n:
        raise InputError(f"--max-cleats {cap} is below the road's {n} cleats; give at least {n}")
    pars = [("use_station", "", 0.0, "0: front-axle station integrated from speed and heading (CG at 0 at the first "
                                     "sample); 1: the input station"),
            ("cleat_count", "", float(n), f"number of cleats used, 0 to {int(cap)} (the cleat_k parameters)")]
    for k in range(int(cap)):
        row = (0.0, 0.0, 0.1, 0.0) if k >= n else tuple(float(a[k]) for a in arrays)
        for (field, unit, desc), start in zip(CLEAT_FIELDS, row):
            pars.append((f"cleat_{k + 1}_{field}", unit, start, f"cleat {k + 1}: {desc}"))
    return tuple(pars)


def model_identifier(estimator: str) -> str:
    """``sharedsteer_rackforce_lt``, ``_bt`` or ``_rr`` (the .so and C file name).

    Parameters
    ----------
    estimator : str
        ``lt``, ``bt`` or ``rr``.

    Returns
    -------
    str
        The FMI model identifier.

    Examples
    --------
    >>> model_identifier("bt")
    'sharedsteer_rackforce_bt'
    """
    return f"sharedsteer_rackforce_{estimator}"


def _check_estimator(estimator: str) -> str:
    if estimator not in ESTIMATORS:
        raise InputError(f"--estimator must be lt, bt or rr, got {estimator!r}")
    return ESTIMATORS[estimator]


def fmu_c_source(estimator: str, *, vehicle="midsize_suv", guid: str, tire=None, cleats=None,
                 max_cleats=None) -> str:
    """The single C file of the FMU: the estimator of :func:`export_c.c_source` plus the FMI 2.0 wrapper.

    Parameters
    ----------
    estimator : str
        ``lt``, ``bt`` or ``rr``.
    vehicle : str or VehicleSpec
        The vehicle; default ``midsize_suv``.
    guid : str
        The FMU's GUID (as in its model description).
    tire : str, Path or MagicFormulaTireParams, optional
        The RR model's tire.
    cleats : sequence of cleats, optional
        RR: the road's cleats, the start values of the cleat parameters (:func:`rr_parameters`).
    max_cleats : int, optional
        RR: the number of cleat slots (:func:`rr_parameters`).

    Returns
    -------
    str
        The C source.

    Raises
    ------
    InputError
        For an unknown estimator, cleats given to LT or BT, or invalid cleats.

    Examples
    --------
    >>> "fmi2DoStep" in fmu_c_source("lt", guid="{00000000-0000-0000-0000-000000000000}")
    True
    """
    model = _check_estimator(estimator)
    if model != "rigid_ring":
        if cleats is not None or max_cleats is not None:
            raise InputError("--cleats and --max-cleats apply to --estimator rr only (lt and bt have a point "
                             "contact, spec 4.3.1-4.3.2)")
        return (c_source(model, vehicle=vehicle, tire=tire).replace(
            "#include <math.h>", "#include <math.h>" + _FMI2_DECLARATIONS, 1) + _FMI2_WRAPPER.format(guid=guid))
    pars = rr_parameters(cleats, max_cleats)
    cap = (len(pars) - 2) // 4
    unsupported = _FMI2_WRAPPER[_FMI2_WRAPPER.index("#define RF_UNSUPPORTED"):]
    return (c_source(model, vehicle=vehicle, tire=tire, max_cleats=cap).replace(
        "#include <math.h>", "#include <math.h>" + _FMI2_DECLARATIONS, 1)
        + _FMI2_WRAPPER_RR.format(guid=guid, defaults=", ".join(repr(float(d)) for _, _, d, _ in pars))
        + unsupported.replace("{{", "{").replace("}}", "}"))


def model_description(estimator: str, *, vehicle: str, guid: str, cleats=None, max_cleats=None) -> str:
    """The ``modelDescription.xml`` text (FMI 2.0, co-simulation).

    Value references: the four inputs 0-3, the five outputs 4-8; the RR estimator adds the input
    ``station`` (9), the outputs of :data:`RR_OUTPUTS` (10-14) and the parameters of
    :func:`rr_parameters` (15 on).

    Parameters
    ----------
    estimator : str
        ``lt``, ``bt`` or ``rr``.
    vehicle : str
        The vehicle's name (for the description).
    guid : str
        The FMU's GUID.
    cleats, max_cleats : optional
        RR: as :func:`rr_parameters`.

    Returns
    -------
    str
        The XML.

    Examples
    --------
    >>> xml = model_description("lt", vehicle="midsize_suv", guid="{0}")
    >>> xml.count("<ScalarVariable "), 'causality="output"' in xml   # the inputs and the outputs
    (9, True)
    >>> model_description("rr", vehicle="midsize_suv", guid="{0}", max_cleats=1).count("<ScalarVariable ")
    21
    """
    mid = model_identifier(estimator)
    model = ESTIMATORS[estimator]
    rr = model == "rigid_ring"
    unit_defs = dict(_UNITS, m='m="1"') if rr else _UNITS
    units = "\n".join(f'    <Unit name="{u}"><BaseUnit {b}/></Unit>' for u, b in unit_defs.items())
    inputs = list(INPUTS)
    outputs = list(OUTPUTS)
    rows = []

    def input_row(k, name, unit, desc):
        return (f'    <ScalarVariable name="{name}" valueReference="{k}" causality="input" '
                f'variability="continuous" description={quoteattr(desc)}><Real unit="{unit}" start="0.0"/>'
                f'</ScalarVariable>')

    def output_row(k, name, unit, desc):
        return (f'    <ScalarVariable name="{name}" valueReference="{k}" causality="output" '
                f'variability="continuous" initial="calculated" description={quoteattr(desc)}>'
                f'<Real unit="{unit}"/></ScalarVariable>')

    for k, row in enumerate(INPUTS):
        rows.append(input_row(k, *row))
    for k, row in enumerate(OUTPUTS):
        rows.append(output_row(len(INPUTS) + k, *row))
    out_index = [len(INPUTS) + k + 1 for k in range(len(OUTPUTS))]  # 1-based ScalarVariable indices
    in_index = [k + 1 for k in range(len(INPUTS))]
    if rr:
        rows.append(input_row(len(rows), *RR_INPUT))
        in_index.append(len(rows))
        inputs.append(RR_INPUT)
        for row in RR_OUTPUTS:
            rows.append(output_row(len(rows), *row))
            out_index.append(len(rows))
        outputs += RR_OUTPUTS
        for name, unit, start, desc in rr_parameters(cleats, max_cleats):
            u = f' unit="{unit}"' if unit else ""
            rows.append(f'    <ScalarVariable name="{name}" valueReference="{len(rows)}" causality="parameter" '
                        f'variability="fixed" description={quoteattr(desc)}><Real{u} start="{start!r}"/>'
                        f'</ScalarVariable>')
    deps = " ".join(str(i) for i in in_index)
    kinds = " ".join("dependent" for _ in in_index)
    outs = "\n".join(f'      <Unknown index="{i}" dependencies="{deps}" dependenciesKind="{kinds}"/>'
                     for i in out_index)
    inits = "\n".join(f'      <Unknown index="{i}" dependencies="{deps}"/>' for i in out_index)
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{mid}" guid="{guid}"
  description={quoteattr(f"sharedsteer rack force estimator, {model} tire, vehicle {vehicle} (spec 4.3, eq. 4.17)"
                         + ("; rigid ring with the 3D tandem-cam enveloping over the cleat parameters" if rr else ""))}
  generationTool="sharedsteer {__version__}" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="{mid}" canHandleVariableCommunicationStepSize="true"
    canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="false">
    <SourceFiles><File name="{mid}.c"/></SourceFiles>
  </CoSimulation>
  <UnitDefinitions>
{units}
  </UnitDefinitions>
  <DefaultExperiment startTime="0.0" stepSize="0.004"/>
  <ModelVariables>
{chr(10).join(rows)}
  </ModelVariables>
  <ModelStructure>
    <Outputs>
{outs}
    </Outputs>
    <InitialUnknowns>
{inits}
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


def build_fmu(estimator: str, out, *, vehicle: str = "midsize_suv", tire=None, cleats=None, max_cleats=None,
              compiler: str = "cc",
              flags=("-std=c99", "-O2", "-Wall", "-pedantic", "-fvisibility=hidden")) -> Path:
    """Write ``out`` (an ``.fmu``): model description, C source, linux64 binary built with ``compiler``.

    Parameters
    ----------
    estimator : str
        ``lt``, ``bt`` or ``rr``.
    out : str or Path
        The ``.fmu`` file to write.
    vehicle : str
        The vehicle; default ``midsize_suv``.
    tire : str, Path or MagicFormulaTireParams, optional
        The RR model's tire.
    cleats : sequence of cleats or 4-tuple of arrays, optional
        RR: the road's cleats, compiled in as the start values of the cleat parameters (a master
        can set others before ``fmi2ExitInitializationMode``); see :func:`rr_parameters`.
    max_cleats : int, optional
        RR: the number of cleat parameter slots; default the larger of the number of cleats and
        :data:`DEFAULT_FMU_MAX_CLEATS`.
    compiler : str
        The C compiler; default ``cc``.
    flags : sequence of str
        Compiler flags.

    Returns
    -------
    Path
        The FMU.

    Raises
    ------
    InputError
        For an unknown estimator or vehicle, cleats for LT or BT, invalid cleats, a missing
        compiler or a failed compilation.

    Examples
    --------
    >>> import pathlib, shutil, tempfile, zipfile
    >>> if shutil.which("cc"):   # about 0.5 s
    ...     fmu = build_fmu("lt", pathlib.Path(tempfile.mkdtemp()) / "rackforce_lt.fmu")
    ...     files = sorted(zipfile.ZipFile(fmu).namelist())
    ... else:   # no C compiler on this machine
    ...     files = ["binaries/linux64/sharedsteer_rackforce_lt.so", "modelDescription.xml",
    ...              "sources/sharedsteer_rackforce_lt.c"]
    >>> files
    ['binaries/linux64/sharedsteer_rackforce_lt.so', 'modelDescription.xml', 'sources/sharedsteer_rackforce_lt.c']
    """
    _check_estimator(estimator)
    veh = resolve_vehicle(vehicle)
    key = f"sharedsteer/rackforce/{estimator}/{veh.name}/{tire}"
    if estimator == "rr":  # the parameters (their number and start values) are part of the model
        key += "/" + repr(rr_parameters(cleats, max_cleats))
    guid = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, key)) + "}"
    src = fmu_c_source(estimator, vehicle=veh.name, guid=guid, tire=tire, cleats=cleats, max_cleats=max_cleats)
    return _package(out, model_identifier(estimator), src,
                    model_description(estimator, vehicle=veh.name, guid=guid, cleats=cleats, max_cleats=max_cleats),
                    compiler, flags)


# --- the steering FMU: wheel dynamics, arm and automation impedances, torque laws -----------------
#
# Generated like the estimator: the equations are the .symbolic (CasADi) variants of the model
# functions of sharedsteer.models.steering and sharedsteer.automation.torque, emitted as C by
# export_c.emit_c; only the sequencing (sub-steps, held inputs, the FMI wrapper) is written here.

STEERING_ID = "sharedsteer_steering"
STEERING_INPUTS = (
    ("driver_setpoint", "rad", "theta_H, the driver's steering-wheel angle setpoint (eq. 3.2)"),
    ("driver_setpoint_rate", "rad/s", "dtheta_H/dt"),
    ("automation_setpoint", "rad", "theta_A, the automation's steering-wheel angle setpoint (eq. 3.1, 2.3)"),
    ("road_feedback_torque", "N.m", "road feedback added to the self-centering torque (0: none)"),
)
STEERING_OUTPUTS = (
    ("steering_angle", "rad", "theta_S"),
    ("steering_rate", "rad/s", "dtheta_S/dt"),
    ("driver_torque", "N.m", "tau_H, eq. 3.2"),
    ("automation_torque", "N.m", "tau_A commanded by the torque law (eq. 3.1 or 2.3)"),
    ("motor_torque", "N.m", "automation + road feedback rendered by the motor, saturated"),
    ("road_wheel_angle", "rad", "delta: theta_S (coupled) or theta_A (decoupled) over the steering ratio"),
)


def steering_parameters():
    """``(name, unit, default, description)`` of the steering FMU's parameters (``fixed``).

    Defaults: the Coupled Low scheme of spec Table 3.1 for the impedances, the Haptic Shared
    Control PI gains of Table 2.1 (used with ``torque_law = 1``) and the wheel of
    :class:`~sharedsteer.models.steering.SteeringParams`; ``physics_step`` 1 ms as the engine.

    Returns
    -------
    tuple of (str, str, float, str)
        One entry per parameter.

    Examples
    --------
    >>> params = {name: default for name, _, default, _ in steering_parameters()}
    >>> params["automation_stiffness"], params["physics_step"]   # N m/rad (Coupled Low), s
    (5.96, 0.001)
    """
    w, cl, pi = SteeringParams(), TABLE_3_1["coupled_low"], PIGains()
    return (
        ("torque_law", "", 0.0, "0: proportional automation impedance eq. 3.1 (Chapter 3); 1: PI law eq. 2.3 (Chapter 2)"),
        ("automation_stiffness", "N.m/rad", cl.automation_stiffness, "K_A of eq. 3.1 (Table 3.1, Coupled Low)"),
        ("proportional_gain", "N.m/rad", pi.proportional_gain, "k_p of eq. 2.3 (Table 2.1, HSC, in N m)"),
        ("integral_gain", "N.m/(rad.s)", pi.integral_gain, "k_i of eq. 2.3 (Table 2.1, HSC, in N m)"),
        ("equal_tolerance", "rad", pi.equal_tolerance, "PI reset: |e| within this is 'equal' (one encoder count)"),
        ("equal_samples", "", float(pi.equal_samples), "PI reset after this many equal samples (2.2.3)"),
        ("arm_stiffness", "N.m/rad", cl.arm_stiffness, "K_H of eq. 3.2 (Table 3.1, Coupled Low)"),
        ("arm_damping", "N.m.s/rad", cl.arm_damping, "B_H of eq. 3.2 (Table 3.1, Coupled Low)"),
        ("wheel_inertia", "kg.m2", w.wheel_inertia, "J_S (spec 3.2.5)"),
        ("arm_inertia", "kg.m2", w.arm_inertia, "J_H (spec 3.2.5)"),
        ("centering_stiffness", "N.m/rad", w.centering_stiffness, "K_C of eq. 3.3"),
        ("wheel_damping", "N.m.s/rad", w.wheel_damping, "B_S (chosen 0: eq. 3.4 exactly; the rig's back-EMF is 0.54)"),
        ("wheel_friction", "N.m", w.wheel_friction, "Coulomb friction (chosen 0: eq. 3.4 exactly; the rig's is 0.67)"),
        ("friction_velocity", "rad/s", w.friction_velocity, "regularisation of the friction, -F tanh(w / v)"),
        ("motor_torque_limit", "N.m", w.motor_torque_limit, "motor limit at the wheel (spec 2.2.2)"),
        ("steering_ratio", "", w.steering_ratio, "steering-wheel to road-wheel angle ratio (chosen 16)"),
        ("decoupled", "", 0.0, "1: steer-by-wire, the road wheels follow theta_A (spec 3.2.4)"),
        ("physics_step", "s", 1e-3, "internal fixed step of the wheel; communication steps are multiples of it"),
        ("initial_angle", "rad", 0.0, "theta_S at the start"),
        ("initial_rate", "rad/s", 0.0, "dtheta_S/dt at the start"),
    )


def _steering_functions():
    # lazy: CasADi costs 0.1-0.2 s at import; only the symbolic path needs it
    import casadi as ca

    sym = {n: ca.SX.sym(n) for n in (
        "theta", "omega", "theta_h", "dtheta_h", "theta_a", "road", "integral", "count", "tau_a", "dt", "law",
        "automation_stiffness", "proportional_gain", "integral_gain", "tol", "nsamp", "limit", "k_h", "b_h", "j_s",
        "j_h", "k_c", "b_s", "f_s", "v_f", "decoupled", "ratio")}
    s = types.SimpleNamespace(**sym)
    if_else = ca.if_else
    tau_p = automation_torque.symbolic(s.automation_stiffness, s.theta_a, s.theta)
    tau_pi, integral_pi, count_pi = pi_law_step.symbolic(s.theta_a, s.theta, s.integral, s.count, s.dt,
                                                         s.proportional_gain, s.integral_gain, s.tol, s.nsamp,
                                                         s.limit)
    use_pi = s.law > 0.5
    law = (if_else(use_pi, tau_pi, tau_p), if_else(use_pi, integral_pi, s.integral), if_else(use_pi, count_pi, s.count))
    kern = types.SimpleNamespace(centering_stiffness=s.k_c, motor_torque_limit=s.limit, wheel_inertia=s.j_s,
                                 arm_inertia=s.j_h, wheel_damping=s.b_s, wheel_friction=s.f_s,
                                 friction_velocity=s.v_f)
    new_theta, new_omega = steering_step_model.symbolic(s.theta, s.omega, s.theta_h, s.dtheta_h, s.k_h, s.b_h,
                                                        s.tau_a, s.road, kern, s.dt)
    tau_h = arm_torque.symbolic(s.k_h, s.b_h, s.theta_h, s.dtheta_h, s.theta, s.omega)
    tau_road = centering_torque.symbolic(s.k_c, s.theta) + s.road
    motor = saturate_motor_torque.symbolic(s.tau_a + tau_road, s.limit)
    delta = road_wheel_angle.symbolic(s.decoupled, s.theta, s.theta_a, s.ratio)

    def fn(name, ins, outs):
        return ca.Function(name, [sym[n] for n in ins], [o for _, o in outs], list(ins), [n for n, _ in outs],
                           {"cse": True})

    return (fn("st_law", ("theta_a", "theta", "integral", "count", "dt", "law", "automation_stiffness",
                          "proportional_gain", "integral_gain", "tol", "nsamp", "limit"),
               (("tau_out", law[0]), ("integral_out", law[1]), ("count_out", law[2]))),
            fn("st_step", ("theta", "omega", "theta_h", "dtheta_h", "k_h", "b_h", "tau_a", "road", "j_s", "j_h",
                           "k_c", "b_s", "f_s", "v_f", "limit", "dt"), (("theta_out", new_theta), ("omega_out", new_omega))),
            fn("st_outputs", ("theta", "omega", "theta_h", "dtheta_h", "theta_a", "road", "tau_a", "k_h", "b_h",
                              "k_c", "limit", "decoupled", "ratio"),
               (("driver_torque", tau_h), ("motor_torque", motor), ("road_wheel_angle", delta))))


_STEERING_WRAPPER = r"""
/* ---- steering FMU: held inputs over a communication step, fixed physics sub-steps ---- */
#define N_IN 4
#define N_OUT 6
#define N_PAR {n_par}
#define GUID "{guid}"
enum {{ P_LAW, P_AUTOMATION_STIFFNESS, P_PROPORTIONAL_GAIN, P_INTEGRAL_GAIN, P_TOL, P_NSAMP, P_KH, P_BH, P_JS, P_JH,
       P_KC, P_BS, P_FS, P_VF, P_LIMIT, P_RATIO, P_DEC, P_DT, P_TH0, P_W0 }};
static const double st_defaults[N_PAR] = {{ {defaults} }};

typedef struct {{
  double theta, omega, integral, count;   /* wheel state and PI law state */
  double u[N_IN], p[N_PAR], time;
  int initialized;
  fmi2CallbackFunctions cb;
  char name[64];
}} st_fmu;

static void st_log(st_fmu *m, const char *msg) {{
  if (m->cb.logger) m->cb.logger(m->cb.componentEnvironment, m->name, fmi2Error, "error", "%s", msg);
}}

/* the torque law at the current state; commit = 1 keeps the PI state it updates */
static double st_automation_torque(st_fmu *m, int commit) {{
  double tau, integral, count; const double *p = m->p;
  st_law(m->u[2], m->theta, m->integral, m->count, p[P_DT], p[P_LAW], p[P_AUTOMATION_STIFFNESS],
         p[P_PROPORTIONAL_GAIN], p[P_INTEGRAL_GAIN], p[P_TOL], p[P_NSAMP], p[P_LIMIT], &tau, &integral, &count);
  if (commit) {{ m->integral = integral; m->count = count; }}
  return tau;
}}

static void st_reset_state(st_fmu *m) {{
  m->theta = m->p[P_TH0]; m->omega = m->p[P_W0]; m->integral = 0.0; m->count = 0.0;
}}

FMI2_API const char *fmi2GetTypesPlatform(void) {{ return "default"; }}
FMI2_API const char *fmi2GetVersion(void) {{ return "2.0"; }}
FMI2_API fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {{
  (void)c; (void)on; (void)n; (void)cat; return fmi2OK;
}}
FMI2_API fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String location,
                                       const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                                       fmi2Boolean loggingOn) {{
  st_fmu *m;
  (void)location; (void)visible; (void)loggingOn;
  if (type != fmi2CoSimulation || guid == NULL || strcmp(guid, GUID) != 0) return NULL;
  m = (functions && functions->allocateMemory) ? (st_fmu *)functions->allocateMemory(1, sizeof(st_fmu))
                                               : (st_fmu *)calloc(1, sizeof(st_fmu));
  if (!m) return NULL;
  memset(m, 0, sizeof(*m));
  if (functions) m->cb = *functions;
  strncpy(m->name, name ? name : "steering", sizeof(m->name) - 1);
  memcpy(m->p, st_defaults, sizeof(st_defaults));
  st_reset_state(m);
  return m;
}}
FMI2_API void fmi2FreeInstance(fmi2Component c) {{
  st_fmu *m = (st_fmu *)c;
  if (!m) return;
  if (m->cb.freeMemory) m->cb.freeMemory(m); else free(m);
}}
FMI2_API fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol, fmi2Real start,
                                        fmi2Boolean stopDefined, fmi2Real stop) {{
  st_fmu *m = (st_fmu *)c;
  (void)tolDefined; (void)tol; (void)stopDefined; (void)stop;
  m->time = start;
  return fmi2OK;
}}
FMI2_API fmi2Status fmi2EnterInitializationMode(fmi2Component c) {{ (void)c; return fmi2OK; }}
FMI2_API fmi2Status fmi2ExitInitializationMode(fmi2Component c) {{
  st_fmu *m = (st_fmu *)c;
  if (!(m->p[P_DT] > 0.0)) {{ st_log(m, "physics_step must be > 0"); return fmi2Error; }}
  st_reset_state(m); m->initialized = 1;
  return fmi2OK;
}}
FMI2_API fmi2Status fmi2Terminate(fmi2Component c) {{ (void)c; return fmi2OK; }}
FMI2_API fmi2Status fmi2Reset(fmi2Component c) {{
  st_fmu *m = (st_fmu *)c;
  memcpy(m->p, st_defaults, sizeof(st_defaults)); memset(m->u, 0, sizeof(m->u));
  st_reset_state(m); m->initialized = 0; m->time = 0.0;
  return fmi2OK;
}}
FMI2_API fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {{
  st_fmu *m = (st_fmu *)c;
  size_t i; const double *p = m->p;
  double tau = 0.0, out[3] = {{0.0, 0.0, 0.0}};
  int have = 0;
  for (i = 0; i < n; ++i) {{
    unsigned int r = vr[i];
    if (r < N_IN) value[i] = m->u[r];
    else if (r < N_IN + N_OUT) {{
      if (!have) {{
        tau = st_automation_torque(m, 0);
        st_outputs(m->theta, m->omega, m->u[0], m->u[1], m->u[2], m->u[3], tau, p[P_KH], p[P_BH], p[P_KC],
                   p[P_LIMIT], p[P_DEC], p[P_RATIO], &out[0], &out[1], &out[2]);
        have = 1;
      }}
      switch (r - N_IN) {{
        case 0: value[i] = m->theta; break;
        case 1: value[i] = m->omega; break;
        case 2: value[i] = out[0]; break;
        case 3: value[i] = tau; break;
        case 4: value[i] = out[1]; break;
        default: value[i] = out[2]; break;
      }}
    }} else if (r < N_IN + N_OUT + N_PAR) value[i] = m->p[r - N_IN - N_OUT];
    else {{ st_log(m, "fmi2GetReal: unknown value reference"); return fmi2Error; }}
  }}
  return fmi2OK;
}}
FMI2_API fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {{
  st_fmu *m = (st_fmu *)c;
  size_t i;
  for (i = 0; i < n; ++i) {{
    unsigned int r = vr[i];
    if (r < N_IN) m->u[r] = value[i];
    else if (r >= N_IN + N_OUT && r < N_IN + N_OUT + N_PAR) {{
      if (m->initialized) {{ st_log(m, "parameters are fixed: set them before fmi2ExitInitializationMode"); return fmi2Error; }}
      m->p[r - N_IN - N_OUT] = value[i];
    }} else {{ st_log(m, "fmi2SetReal: outputs cannot be set"); return fmi2Error; }}
  }}
  return fmi2OK;
}}
FMI2_API fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {{
  st_fmu *m = (st_fmu *)c;
  const double *p = m->p, dt = p[P_DT];
  double steps = floor(h / dt + 0.5), tau, th, w;
  long k, n;
  (void)noSetFMUStatePriorToCurrentPoint;
  if (!(h > 0.0) || steps < 1.0 || fabs(steps * dt - h) > 1e-9 * h) {{
    st_log(m, "fmi2DoStep: the communication step must be a whole multiple of physics_step"); return fmi2Error;
  }}
  n = (long)steps;
  for (k = 0; k < n; ++k) {{  /* inputs held over the communication step, torques held over each sub-step */
    tau = st_automation_torque(m, 1);
    st_step(m->theta, m->omega, m->u[0], m->u[1], p[P_KH], p[P_BH], tau, m->u[3], p[P_JS], p[P_JH], p[P_KC],
            p[P_BS], p[P_FS], p[P_VF], p[P_LIMIT], dt, &th, &w);
    m->theta = th; m->omega = w;
  }}
  m->time = t + h;
  return fmi2OK;
}}
"""


def steering_c_source(guid: str) -> str:
    """The C file of the steering FMU (model functions emitted from CasADi, plus the FMI wrapper).

    Parameters
    ----------
    guid : str
        The FMU's GUID.

    Returns
    -------
    str
        The C source.

    Examples
    --------
    >>> steering_c_source("{0}").startswith("/* sharedsteer steering wheel FMU")
    True
    """
    pars = steering_parameters()
    head = ("/* sharedsteer steering wheel FMU (spec eq. 3.1-3.4, 2.3), C99. Generated by\n"
            " * sharedsteer.rackforce.export_fmu from the CasADi variants of sharedsteer.models.steering and\n"
            " * sharedsteer.automation.torque. Only the C standard library. */\n#include <math.h>\n")
    unsupported = _FMI2_WRAPPER[_FMI2_WRAPPER.index("#define RF_UNSUPPORTED"):]
    return (head + _FMI2_DECLARATIONS + "\n".join(emit_c(f) for f in _steering_functions())
            + _STEERING_WRAPPER.format(n_par=len(pars), guid=guid,
                                       defaults=", ".join(repr(float(d)) for _, _, d, _ in pars))
            + unsupported.replace("{{", "{").replace("}}", "}"))


def steering_model_description(guid: str) -> str:
    """``modelDescription.xml`` of the steering FMU.

    Parameters
    ----------
    guid : str
        The FMU's GUID.

    Returns
    -------
    str
        The XML.

    Examples
    --------
    >>> steering_model_description("{0}").count('causality="parameter"') == len(steering_parameters())
    True
    """
    units = dict(_UNITS, **{"N.m/rad": 'kg="1" m="2" s="-2" rad="-1"', "N.m/(rad.s)": 'kg="1" m="2" s="-3" rad="-1"',
                            "N.m.s/rad": 'kg="1" m="2" s="-1" rad="-1"', "kg.m2": 'kg="1" m="2"', "s": 's="1"'})
    rows, k = [], 0
    for name, unit, desc in STEERING_INPUTS:
        rows.append(f'    <ScalarVariable name="{name}" valueReference="{k}" causality="input" variability="continuous" '
                    f'description={quoteattr(desc)}><Real unit="{unit}" start="0.0"/></ScalarVariable>')
        k += 1
    for name, unit, desc in STEERING_OUTPUTS:
        rows.append(f'    <ScalarVariable name="{name}" valueReference="{k}" causality="output" variability="continuous" '
                    f'initial="calculated" description={quoteattr(desc)}><Real unit="{unit}"/></ScalarVariable>')
        k += 1
    for name, unit, default, desc in steering_parameters():
        u = f' unit="{unit}"' if unit else ""
        rows.append(f'    <ScalarVariable name="{name}" valueReference="{k}" causality="parameter" variability="fixed" '
                    f'description={quoteattr(desc)}><Real{u} start="{float(default)!r}"/></ScalarVariable>')
        k += 1
    n_in = len(STEERING_INPUTS)
    # angle and rate are states (no direct feedthrough); the torques and the road-wheel angle depend on inputs
    direct = {"steering_angle": "", "steering_rate": "", "driver_torque": "1 2", "automation_torque": "3",
              "motor_torque": "3 4", "road_wheel_angle": "3"}
    outs = "\n".join(f'      <Unknown index="{n_in + j + 1}" dependencies="{direct[name]}"/>'
                     for j, (name, _, _) in enumerate(STEERING_OUTPUTS))
    unit_rows = "\n".join(f'    <Unit name="{u}"><BaseUnit {b}/></Unit>' for u, b in units.items())
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{STEERING_ID}" guid="{guid}"
  description="sharedsteer steering wheel with arm and automation impedances and the torque laws of spec chapters 2 and 3"
  generationTool="sharedsteer {__version__}" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="{STEERING_ID}" canHandleVariableCommunicationStepSize="true"
    canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="false">
    <SourceFiles><File name="{STEERING_ID}.c"/></SourceFiles>
  </CoSimulation>
  <UnitDefinitions>
{unit_rows}
  </UnitDefinitions>
  <DefaultExperiment startTime="0.0" stepSize="0.001"/>
  <ModelVariables>
{chr(10).join(rows)}
  </ModelVariables>
  <ModelStructure>
    <Outputs>
{outs}
    </Outputs>
    <InitialUnknowns>
{outs}
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


def build_steering_fmu(out, *, compiler: str = "cc",
                       flags=("-std=c99", "-O2", "-Wall", "-pedantic", "-fvisibility=hidden")) -> Path:
    """Write the steering FMU to ``out`` (see :func:`build_fmu` for the layout and the errors).

    Parameters
    ----------
    out : str or Path
        The ``.fmu`` file to write.
    compiler : str
        The C compiler; default ``cc``.
    flags : sequence of str
        Compiler flags.

    Returns
    -------
    Path
        The FMU.

    Examples
    --------
    >>> import pathlib, shutil, tempfile
    >>> if shutil.which("cc"):   # about 0.6 s
    ...     name = build_steering_fmu(pathlib.Path(tempfile.mkdtemp()) / "steering.fmu").name
    ... else:
    ...     name = "steering.fmu"
    >>> name
    'steering.fmu'
    """
    guid = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, "sharedsteer/steering/1")) + "}"
    return _package(out, STEERING_ID, steering_c_source(guid), steering_model_description(guid), compiler, flags)


def _package(out, mid, src, description, compiler, flags) -> Path:
    exe = shutil.which(compiler)
    if exe is None:
        raise InputError(f"C compiler {compiler!r} not found; install one (Debian: apt-get install gcc)")
    out = Path(out)
    if out.suffix != ".fmu":
        raise InputError(f"--out {out}: an FMU file name ends in .fmu")
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        (d / "sources").mkdir()
        (d / "binaries" / "linux64").mkdir(parents=True)
        (d / "sources" / f"{mid}.c").write_text(src)
        lib = d / "binaries" / "linux64" / f"{mid}.so"
        cmd = [exe, *flags, "-shared", "-fPIC", "-o", str(lib), str(d / "sources" / f"{mid}.c"), "-lm"]
        res = subprocess.run(cmd, capture_output=True, text=True)
        if res.returncode != 0:
            first = res.stderr.strip().splitlines()[0] if res.stderr.strip() else f"exit {res.returncode}"
            raise InputError(f"{compiler} failed to compile the FMU source: {first}")
        (d / "modelDescription.xml").write_text(description)
        out.parent.mkdir(parents=True, exist_ok=True)
        with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zf:
            for p in sorted(d.rglob("*")):
                if p.is_file():
                    zf.write(p, p.relative_to(d).as_posix())
    return out
