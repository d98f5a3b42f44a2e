/* Faulty: x' = -x + u, with failures on purpose for simparc's tests (written against the
   Reference FMUs' framework): the initialization fails when fail_init != 0, the derivatives
   return Error from t = fail_at on and NaN from t = nan_at on. */

#include <math.h>

#include "config.h"
#include "model.h"


Status setStartValues(ModelInstance *comp) {
    ASSERT_NOT_NULL2(comp);

    M(x) = 1.0;
    M(u) = 0.0;
    M(fail_at) = 1e30;
    M(nan_at) = 1e30;
    M(fail_init) = 0.0;

    comp->isDirtyValues = true;

    return OK;
}

Status calculateValues(ModelInstance *comp) {
    ASSERT_NOT_NULL2(comp);

    if (M(fail_init) != 0 && comp->state == InitializationMode) {
        logError(comp, "fail_init is set: the initialization fails on purpose");
        return Error;
    }

    M(der_x) = comp->time >= M(nan_at) ? NAN : -M(x) + M(u);

    comp->isDirtyValues = false;

    return OK;
}

Status getFloat64(ModelInstance* comp, ValueReference vr, double values[], size_t nValues, size_t* index) {
    ASSERT_NOT_NULL2(comp);
    ASSERT_NOT_NULL2(values);
    ASSERT_NOT_NULL2(index);

    switch (vr) {
        case vr_time:
            ASSERT_NVALUES(1);
            values[(*index)++] = comp->time;
            return OK;
        case vr_x:
            ASSERT_NVALUES(1);
            values[(*index)++] = M(x);
            return OK;
        case vr_der_x:
            ASSERT_NVALUES(1);
            values[(*index)++] = M(der_x);
            return OK;
        case vr_u:
            ASSERT_NVALUES(1);
            values[(*index)++] = M(u);
            return OK;
        case vr_fail_at:
            ASSERT_NVALUES(1);
            values[(*index)++] = M(fail_at);
            return OK;
        case vr_nan_at:
            ASSERT_NVALUES(1);
            values[(*index)++] = M(nan_at);
            return OK;
        case vr_fail_init:
            ASSERT_NVALUES(1);
            values[(*index)++] = M(fail_init);
            return OK;
        default:
            logError(comp, "Get Float64 is not allowed for value reference %u.", vr);
            return Error;
    }
}

Status setFloat64(ModelInstance* comp, ValueReference vr, const double values[], size_t nValues, size_t* index) {
    ASSERT_NOT_NULL2(comp);
    ASSERT_NOT_NULL2(values);
    ASSERT_NOT_NULL2(index);

    ASSERT_NVALUES(1);

    switch (vr) {
        case vr_x:
            M(x) = values[(*index)++];
            break;
        case vr_u:
            M(u) = values[(*index)++];
            break;
        case vr_fail_at:
            M(fail_at) = values[(*index)++];
            break;
        case vr_nan_at:
            M(nan_at) = values[(*index)++];
            break;
        case vr_fail_init:
            M(fail_init) = values[(*index)++];
            break;
        default:
            logError(comp, "Set Float64 is not allowed for value reference %u.", vr);
            return Error;
    }

    comp->isDirtyValues = true;

    return OK;
}

size_t getNumberOfContinuousStates(ModelInstance* comp) {
    UNUSED(comp);
    return MAX_CONTINUOUS_STATES;
}

Status getContinuousStates(ModelInstance *comp, double x[], size_t nx) {
    ASSERT_NOT_NULL2(comp);
    ASSERT_NOT_NULL2(x);
    ASSERT_SIZE_T(nx, MAX_CONTINUOUS_STATES);

    x[0] = M(x);

    return OK;
}

Status getNominalsOfContinuousStates(ModelInstance* comp, double nominals[], size_t nx) {
    ASSERT_NOT_NULL2(comp);
    ASSERT_NOT_NULL2(nominals);
    ASSERT_SIZE_T(nx, MAX_CONTINUOUS_STATES);

    nominals[0] = 1.0;

    return OK;
}

Status setContinuousStates(ModelInstance *comp, const double x[], size_t nx) {
    ASSERT_NOT_NULL2(comp);
    ASSERT_NOT_NULL2(x);
    ASSERT_SIZE_T(nx, MAX_CONTINUOUS_STATES);

    M(x) = x[0];

    comp->isDirtyValues = true;

    return OK;
}

Status getDerivatives(ModelInstance *comp, double dx[], size_t nx) {
    ASSERT_NOT_NULL2(comp);
    ASSERT_NOT_NULL2(dx);
    ASSERT_SIZE_T(nx, MAX_CONTINUOUS_STATES);

    if (comp->time >= M(fail_at)) {
        logError(comp, "the derivatives fail on purpose at t = %g", comp->time);
        return Error;
    }

    const Status status = calculateValues(comp);
    if (status != OK) {
        return status;
    }

    dx[0] = M(der_x);

    return OK;
}
