/* {{ header }} */
/*
 * C ABI of the rotorgen-generated `{{ name }}` flight controller ({{ rotor_count }} rotors).
 *
 * Storage is the caller's: declare a {{ name }}_controller_t (static, or on a stack with
 * {{ upper }}_CONTROLLER_SIZE bytes to spare), call {{ name }}_init once, then {{ name }}_step every
 * {{ upper }}_CONTROL_PERIOD_S seconds. No heap, no globals, no panics; every call is bounded.
 * Units and frames: SI, world NED, body FRD, quaternion [w, x, y, z] rotating body into world.
 * Rotor i of every array is rotor i + 1 of the spec. Null pointers make a call do nothing.
 */
#ifndef {{ upper }}_H
#define {{ upper }}_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/** Number of rotors. */
#define {{ upper }}_ROTOR_COUNT {{ rotor_count }}
/** Call {{ name }}_step at this period, s. */
#define {{ upper }}_CONTROL_PERIOD_S {{ period }}f
/** Size of {{ name }}_controller_t, bytes. */
#define {{ upper }}_CONTROLLER_SIZE {{ size }}
/** Alignment of {{ name }}_controller_t, bytes. */
#define {{ upper }}_CONTROLLER_ALIGN {{ align }}

/** Allocation status codes ({{ name }}_output_t.allocation_status, {{ name }}_allocation_t.status). */
#define {{ upper }}_ALLOCATION_UNCONSTRAINED 0u
#define {{ upper }}_ALLOCATION_OPTIMAL 1u
#define {{ upper }}_ALLOCATION_ITERATION_LIMIT 2u
#define {{ upper }}_ALLOCATION_INVALID_DEMAND 3u

/** Caller-owned controller storage; initialise with {{ name }}_init. */
typedef struct {
    _Alignas({{ align }}) unsigned char opaque[{{ size }}];
} {{ name }}_controller_t;

/** Measured state. */
typedef struct {
    float position[3];         /* world NED, m */
    float velocity[3];         /* world NED, m/s */
    float attitude[4];         /* quaternion w, x, y, z: body FRD -> world NED */
    float angular_velocity[3]; /* body FRD, rad/s */
} {{ name }}_state_t;

/** What the vehicle should do. */
typedef struct {
    float position[3];     /* world NED, m */
    float velocity[3];     /* feedforward, m/s */
    float acceleration[3]; /* feedforward, m/s^2 */
    float yaw;             /* rad */
    float yaw_rate;        /* rad/s */
} {{ name }}_setpoint_t;

/** One step's commands and status. */
typedef struct {
    float rotor_speed[{{ rotor_count }}]; /* rad/s, 0 for stopped rotors */
    float throttle[{{ rotor_count }}];    /* 0..1, from the motor map */
    float u[{{ rotor_count }}];           /* w^2, rad^2/s^2 */
    float wrench[6];      /* asked of the allocator: Fx, Fy, Fz (N), Mx, My, Mz (N m), body */
    float unallocated[6]; /* the part of it the rotors could not give */
    uint32_t allocation_status; /* {{ upper }}_ALLOCATION_* */
    uint32_t iterations;        /* allocation subproblem solves */
    uint8_t saturated;          /* some working rotor at a speed or rate bound */
    uint8_t limited;            /* a position-loop limit was active */
    uint8_t input_fault;        /* a non-finite input: the output is the safe fallback */
    uint8_t reserved;
} {{ name }}_output_t;

/** Result of {{ name }}_allocate. */
typedef struct {
    float u[{{ rotor_count }}];           /* w^2, rad^2/s^2, within the bounds */
    float rotor_speed[{{ rotor_count }}]; /* rad/s */
    float achieved[6];    /* wrench the commands produce */
    float unallocated[6]; /* demand minus achieved */
    uint32_t status;      /* {{ upper }}_ALLOCATION_* */
    uint32_t iterations;
} {{ name }}_allocation_t;

/** Initialises (or re-initialises) the controller in caller storage. */
void {{ name }}_init({{ name }}_controller_t *controller);
/** Empties the integrators, keeps the failure mask. */
void {{ name }}_reset({{ name }}_controller_t *controller);
/** Rotors to treat as stopped from the next step: bit i = rotor i + 1. */
void {{ name }}_set_failed_rotors({{ name }}_controller_t *controller, uint32_t mask);
/** One control period. */
void {{ name }}_step({{ name }}_controller_t *controller, const {{ name }}_state_t *state,
                    const {{ name }}_setpoint_t *setpoint, {{ name }}_output_t *output);
/** The allocator alone: wrench (Fx, Fy, Fz, Mx, My, Mz) within the speed limits. */
void {{ name }}_allocate(const float wrench[6], uint32_t failed_mask,
                        {{ name }}_allocation_t *allocation);

#ifdef __cplusplus
}
#endif

#endif /* {{ upper }}_H */
