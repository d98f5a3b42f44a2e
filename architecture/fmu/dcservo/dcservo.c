/* The DC servo of plant/reference.py (DCServo) as an FMI 2.0 FMU, for model exchange and
 * co-simulation:
 *
 *     J dω/dt = −b ω + K u,   dθ/dt = ω
 *
 * (θ the shaft angle, ω its speed, u the motor current; J the inertia, b the viscous friction,
 * K the torque constant). Model exchange gives the derivatives to the importer's integrator;
 * co-simulation steps with the exact solution for an input held over the step (zero-order
 * hold), so that its only error is rounding.
 *
 * Value references (modelDescription.xml): 0 theta, 1 omega, 2 der(theta), 3 der(omega),
 * 4 u, 5 inertia, 6 friction, 7 torque_constant.
 *
 * Build: python scripts/build_fmu.py  (compiles this file against the FMI 2.0 headers and
 * zips it with modelDescription.xml as architecture/fmu/dcservo.fmu)
 */

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define GUID "{5c6f1f3e-6a1d-4d0c-9a57-3f6b2b9d7e21}"

enum { VR_THETA, VR_OMEGA, VR_DER_THETA, VR_DER_OMEGA, VR_U, VR_INERTIA, VR_FRICTION, VR_TORQUE_CONSTANT };

typedef enum { INSTANTIATED, INITIALIZATION, EVENT, CONTINUOUS, STEP, TERMINATED, FAILED } Mode;

typedef struct {
    fmi2Real time;
    fmi2Real theta, omega, u;
    fmi2Real inertia, friction, torque_constant;
    fmi2Type type;
    Mode mode;
    char *name;
    fmi2CallbackFunctions cb;
} Servo;

static void defaults(Servo *s) {
    s->time = 0;
    s->theta = 0;
    s->omega = 0;
    s->u = 0;
    s->inertia = 0.01;
    s->friction = 0.1;
    s->torque_constant = 0.05;
    s->mode = INSTANTIATED;
}

static fmi2Status fail(Servo *s, const char *message) {
    if (s->cb.logger) {
        s->cb.logger(s->cb.componentEnvironment, s->name, fmi2Error, "logStatusError", "%s", message);
    }
    return fmi2Error;
}

static fmi2Real der_omega(const Servo *s) {
    return (-s->friction * s->omega + s->torque_constant * s->u) / s->inertia;
}

/* the state after h seconds with u held: ω → ω∞ = K u / b with the rate a = b / J */
static void exact_step(Servo *s, fmi2Real h) {
    const fmi2Real a = s->friction / s->inertia;
    const fmi2Real g = s->torque_constant * s->u / s->inertia;
    if (a > 0) {
        const fmi2Real decay = -expm1(-a * h); /* 1 − e^(−a h) */
        const fmi2Real w_inf = g / a;
        const fmi2Real w0 = s->omega;
        s->omega = w_inf + (w0 - w_inf) * (1 - decay);
        s->theta += w_inf * h + (w0 - w_inf) * decay / a;
    } else { /* no friction: constant acceleration */
        s->theta += s->omega * h + 0.5 * g * h * h;
        s->omega += g * h;
    }
}

/* ------------------------------------------------------------------ common functions */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t n, const fmi2String categories[]) {
    (void)c;
    (void)loggingOn;
    (void)n;
    (void)categories;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible, fmi2Boolean loggingOn) {
    (void)resources;
    (void)visible;
    (void)loggingOn;
    if (!name || !guid || strcmp(guid, GUID) != 0) {
        if (functions && functions->logger) {
            functions->logger(functions->componentEnvironment, name ? name : "?", fmi2Error, "logStatusError",
                              "wrong GUID %s (expected %s)", guid ? guid : "(null)", GUID);
        }
        return NULL;
    }
    Servo *s = calloc(1, sizeof(Servo));
    if (!s) {
        return NULL;
    }
    s->name = malloc(strlen(name) + 1);
    if (!s->name) {
        free(s);
        return NULL;
    }
    strcpy(s->name, name);
    if (functions) {
        s->cb = *functions;
    }
    s->type = type;
    defaults(s);
    return s;
}

void fmi2FreeInstance(fmi2Component c) {
    Servo *s = c;
    if (s) {
        free(s->name);
        free(s);
    }
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    Servo *s = c;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    s->time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Servo *s = c;
    s->mode = INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Servo *s = c;
    if (!(s->inertia > 0) || !isfinite(s->inertia)) {
        s->mode = FAILED;
        return fail(s, "inertia must be a positive number");
    }
    if (!(s->friction >= 0) || !isfinite(s->friction) || !isfinite(s->torque_constant)) {
        s->mode = FAILED;
        return fail(s, "friction must be a number >= 0 and torque_constant a number");
    }
    s->mode = s->type == fmi2ModelExchange ? EVENT : STEP;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    Servo *s = c;
    s->mode = TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    defaults((Servo *)c);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    Servo *s = c;
    for (size_t i = 0; i < nvr; i++) {
        switch (vr[i]) {
            case VR_THETA: value[i] = s->theta; break;
            case VR_OMEGA: value[i] = s->omega; break;
            case VR_DER_THETA: value[i] = s->omega; break;
            case VR_DER_OMEGA: value[i] = der_omega(s); break;
            case VR_U: value[i] = s->u; break;
            case VR_INERTIA: value[i] = s->inertia; break;
            case VR_FRICTION: value[i] = s->friction; break;
            case VR_TORQUE_CONSTANT: value[i] = s->torque_constant; break;
            default: return fail(s, "fmi2GetReal: unknown value reference");
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    Servo *s = c;
    const int before_start = s->mode == INSTANTIATED || s->mode == INITIALIZATION;
    for (size_t i = 0; i < nvr; i++) {
        switch (vr[i]) {
            case VR_U: s->u = value[i]; break;
            case VR_THETA:
            case VR_OMEGA:
            case VR_INERTIA:
            case VR_FRICTION:
            case VR_TORQUE_CONSTANT:
                if (!before_start) {
                    return fail(s, "fmi2SetReal: states and parameters are set before the initialization ends");
                }
                if (vr[i] == VR_THETA) s->theta = value[i];
                if (vr[i] == VR_OMEGA) s->omega = value[i];
                if (vr[i] == VR_INERTIA) s->inertia = value[i];
                if (vr[i] == VR_FRICTION) s->friction = value[i];
                if (vr[i] == VR_TORQUE_CONSTANT) s->torque_constant = value[i];
                break;
            default: return fail(s, "fmi2SetReal: this variable cannot be set");
        }
    }
    return fmi2OK;
}

/* no integer, boolean or string variables */
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    (void)vr;
    (void)value;
    return nvr ? fail(c, "no integer variables") : fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    (void)vr;
    (void)value;
    return nvr ? fail(c, "no boolean variables") : fmi2OK;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)vr;
    (void)value;
    return nvr ? fail(c, "no string variables") : fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    (void)vr;
    (void)value;
    return nvr ? fail(c, "no integer variables") : fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    (void)vr;
    (void)value;
    return nvr ? fail(c, "no boolean variables") : fmi2OK;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)vr;
    (void)value;
    return nvr ? fail(c, "no string variables") : fmi2OK;
}

/* no FMU state, serialization or directional derivatives (modelDescription.xml says so) */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    (void)state;
    return fail(c, "fmi2GetFMUstate is not supported");
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    (void)state;
    return fail(c, "fmi2SetFMUstate is not supported");
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    (void)state;
    return fail(c, "fmi2FreeFMUstate is not supported");
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    (void)state;
    (void)size;
    return fail(c, "fmi2SerializedFMUstateSize is not supported");
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    (void)state;
    (void)bytes;
    (void)size;
    return fail(c, "fmi2SerializeFMUstate is not supported");
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {
    (void)bytes;
    (void)size;
    (void)state;
    return fail(c, "fmi2DeSerializeFMUstate is not supported");
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference unknown[], size_t nUnknown,
                                        const fmi2ValueReference known[], size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    (void)unknown;
    (void)nUnknown;
    (void)known;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    return fail(c, "fmi2GetDirectionalDerivative is not supported");
}

/* ------------------------------------------------------------------ model exchange */

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    ((Servo *)c)->mode = EVENT;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    (void)c;
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = fmi2False;
    info->nextEventTime = 0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    ((Servo *)c)->mode = CONTINUOUS;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    (void)c;
    (void)noSetFMUStatePriorToCurrentPoint;
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    ((Servo *)c)->time = time;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    Servo *s = c;
    if (nx != 2) {
        return fail(s, "fmi2SetContinuousStates: the servo has 2 states");
    }
    s->theta = x[0];
    s->omega = x[1];
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx) {
    Servo *s = c;
    if (nx != 2) {
        return fail(s, "fmi2GetDerivatives: the servo has 2 states");
    }
    dx[0] = s->omega;
    dx[1] = der_omega(s);
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t nz) {
    (void)z;
    return nz ? fail(c, "fmi2GetEventIndicators: the servo has no event indicators") : fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    Servo *s = c;
    if (nx != 2) {
        return fail(s, "fmi2GetContinuousStates: the servo has 2 states");
    }
    x[0] = s->theta;
    x[1] = s->omega;
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real nominal[], size_t nx) {
    if (nx != 2) {
        return fail(c, "fmi2GetNominalsOfContinuousStates: the servo has 2 states");
    }
    nominal[0] = 1;
    nominal[1] = 1;
    return fmi2OK;
}

/* ------------------------------------------------------------------ co-simulation */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return fail(c, "fmi2SetRealInputDerivatives is not supported (inputs are held over a step)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return fail(c, "fmi2GetRealOutputDerivatives is not supported");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Servo *s = c;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (s->mode != STEP) {
        return fail(s, "fmi2DoStep: not in step mode");
    }
    if (!(h > 0)) {
        return fail(s, "fmi2DoStep: the communication step must be positive");
    }
    if (fabs(t - s->time) > 1e-9 * fmax(1.0, fabs(t))) {
        char message[120];
        snprintf(message, sizeof message, "fmi2DoStep: the step starts at t = %.17g, not at the FMU's time %.17g", t, s->time);
        return fail(s, message);
    }
    if (!isfinite(s->u)) {
        return fail(s, "fmi2DoStep: the input u is not finite");
    }
    exact_step(s, h);
    s->time = t + h;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) { return fail(c, "fmi2CancelStep: steps are not asynchronous"); }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind kind, fmi2Status *value) {
    (void)kind;
    (void)value;
    return fail(c, "fmi2GetStatus: steps are not asynchronous");
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind kind, fmi2Real *value) {
    Servo *s = c;
    if (kind == fmi2LastSuccessfulTime) {
        *value = s->time;
        return fmi2OK;
    }
    return fail(s, "fmi2GetRealStatus: only fmi2LastSuccessfulTime");
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind kind, fmi2Integer *value) {
    (void)kind;
    (void)value;
    return fail(c, "fmi2GetIntegerStatus is not supported");
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind kind, fmi2Boolean *value) {
    Servo *s = c;
    if (kind == fmi2Terminated) {
        *value = fmi2False;
        return fmi2OK;
    }
    return fail(s, "fmi2GetBooleanStatus: only fmi2Terminated");
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind kind, fmi2String *value) {
    (void)kind;
    (void)value;
    return fail(c, "fmi2GetStringStatus is not supported");
}
