"""FMI 2.0 co-simulation FMU of the LT/BT rack force estimators: standard C, no Python at run time.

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
is compiled in as constants at export (``--vehicle``).

The FMI 2.0 types and function signatures used are written here from the FMI 2.0 standard
(Modelica Association, *Functional Mock-up Interface for Model Exchange and Co-Simulation*,
version 2.0, 2014, sec. 2.1.2-2.1.9 and 4.2); no header is copied.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
import uuid
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

from sharedsteer.errors import InputError

ESTIMATORS = {"lt": "linear", "bt": "brush"}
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


def model_identifier(estimator: str) -> str:
    """``sharedsteer_rackforce_lt`` or ``sharedsteer_rackforce_bt`` (the .so and C file name)."""
    return f"sharedsteer_rackforce_{estimator}"


def _check_estimator(estimator: str) -> str:
    if estimator == "rr":
        raise InputError("--estimator rr: the rigid ring estimator has no C export yet (only lt and bt do, "
                         "sharedsteer.rackforce.export_c); use lt or bt, or the Python StreamingEstimator")
    if estimator not in ESTIMATORS:
        raise InputError(f"--estimator must be lt or bt, got {estimator!r}")
    return ESTIMATORS[estimator]


def fmu_c_source(estimator: str, *, vehicle="midsize_suv", guid: str) -> str:
    """The single C file of the FMU: the estimator of :func:`export_c.c_source` plus the FMI 2.0 wrapper."""
    from sharedsteer.rackforce.export_c import c_source

    model = _check_estimator(estimator)
    return (c_source(model, vehicle=vehicle).replace("#include <math.h>", "#include <math.h>" + _FMI2_DECLARATIONS, 1)
            + _FMI2_WRAPPER.format(guid=guid))


def model_description(estimator: str, *, vehicle: str, guid: str) -> str:
    """The ``modelDescription.xml`` text (FMI 2.0, co-simulation)."""
    mid = model_identifier(estimator)
    model = ESTIMATORS[estimator]
    units = "\n".join(f'    <Unit name="{u}"><BaseUnit {b}/></Unit>' for u, b in _UNITS.items())
    rows = []
    for k, (name, unit, desc) in enumerate(INPUTS):
        rows.append(f'    <ScalarVariable name="{name}" valueReference="{k}" causality="input" '
                    f'variability="continuous" description={quoteattr(desc)}><Real unit="{unit}" start="0.0"/>'
                    f'</ScalarVariable>')
    for k, (name, unit, desc) in enumerate(OUTPUTS):
        rows.append(f'    <ScalarVariable name="{name}" valueReference="{len(INPUTS) + k}" causality="output" '
                    f'variability="continuous" initial="calculated" description={quoteattr(desc)}>'
                    f'<Real unit="{unit}"/></ScalarVariable>')
    deps = " ".join(str(i + 1) for i in range(len(INPUTS)))
    kinds = " ".join("dependent" for _ in INPUTS)
    outs = "\n".join(f'      <Unknown index="{len(INPUTS) + k + 1}" dependencies="{deps}" dependenciesKind="{kinds}"/>'
                     for k in range(len(OUTPUTS)))
    inits = "\n".join(f'      <Unknown index="{len(INPUTS) + k + 1}" dependencies="{deps}"/>' for k in range(len(OUTPUTS)))
    from sharedsteer import __version__

    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{mid}" guid="{guid}"
  description={quoteattr(f"sharedsteer rack force estimator, {model} tire, vehicle {vehicle} (spec 4.3, eq. 4.17)")}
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


def build_fmu(estimator: str, out, *, vehicle: str = "midsize_suv", compiler: str = "cc",
              flags=("-std=c99", "-O2", "-Wall", "-pedantic", "-fvisibility=hidden")) -> Path:
    """Write ``out`` (an ``.fmu``): model description, C source, linux64 binary built with ``compiler``.

    Raises
    ------
    InputError
        For an unknown estimator or vehicle, a missing compiler or a failed compilation.
    """
    from sharedsteer.rackforce.estimators import resolve_vehicle

    _check_estimator(estimator)
    veh = resolve_vehicle(vehicle)
    exe = shutil.which(compiler)
    if exe is None:
        raise InputError(f"C compiler {compiler!r} not found; install one (Debian: apt-get install gcc)")
    out = Path(out)
    if out.suffix != ".fmu":
        raise InputError(f"--out {out}: an FMU file name ends in .fmu")
    guid = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, f"sharedsteer/rackforce/{estimator}/{veh.name}")) + "}"
    mid = model_identifier(estimator)
    src = fmu_c_source(estimator, vehicle=veh.name, guid=guid)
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
        (d / "modelDescription.xml").write_text(model_description(estimator, vehicle=veh.name, guid=guid))
        out.parent.mkdir(parents=True, exist_ok=True)
        with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zf:
            for p in sorted(d.rglob("*")):
                if p.is_file():
                    zf.write(p, p.relative_to(d).as_posix())
    return out
