#ifndef config_h
#define config_h

// Faulty: x' = -x + u, failing on purpose (a test model of simparc, not a Reference FMU)

#define MODEL_IDENTIFIER Faulty
#define INSTANTIATION_TOKEN "{3F0A6E52-96C1-4C55-9D7B-6E1A2C8B0F11}"

#define CO_SIMULATION
#define MODEL_EXCHANGE

#define MAX_CONTINUOUS_STATES 1

#define SET_FLOAT64

#define FIXED_SOLVER_STEP 1e-3
#define DEFAULT_STOP_TIME 10

typedef enum {
    vr_time, vr_x, vr_der_x, vr_u, vr_fail_at, vr_nan_at, vr_fail_init
} ValueReference;

typedef struct {

    double x;
    double der_x;
    double u;
    double fail_at;
    double nan_at;
    double fail_init;

} ModelData;

#endif /* config_h */
