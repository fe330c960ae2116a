/* {{ header }} */
/*
 * C ABI of the rotorgen-generated `{{ name }}` flight controller ({{ rotor_count }} rotors), for C99
 * and later and for C++11 and later.
 *
 * Storage is the caller's: declare a {{ name }}_controller_t (static, or on a stack with
 * {{ upper }}_CONTROLLER_SIZE bytes to spare), call {{ name }}_init once, then {{ name }}_step (or a
 * variant) every {{ upper }}_CONTROL_PERIOD_S seconds. No heap, no globals, no panics; every call
 * is bounded. Units and frames: SI, world NED, body FRD, quaternion [w, x, y, z] rotating body
 * into world. Rotor i of every array is rotor i + 1 of the spec.
 *
 * Every entry point returns a {{ name }}_status_t: {{ upper }}_OK, or why it did not do what it says.
 * A step whose output pointer is valid always writes it: with a null state or setpoint the
 * controller flies its fallback (hover thrust, level at the current heading when the state is
 * known) and returns {{ upper }}_ERROR_NULL_POINTER; with storage that is null, misaligned or was
 * never initialised every rotor is commanded stopped and input_fault is set. Check the status
 * on every call: only {{ upper }}_OK means the output is the controller's answer to valid inputs.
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
/** Call {{ name }}_estimator_update_imu at this period, s (the IMU rate the gains were designed for). */
#define {{ upper }}_IMU_PERIOD_S {{ imu_period }}f
/** Size of {{ name }}_estimator_t, bytes. */
#define {{ upper }}_ESTIMATOR_SIZE {{ estimator_size }}
/** Alignment of {{ name }}_estimator_t, bytes. */
#define {{ upper }}_ESTIMATOR_ALIGN {{ estimator_align }}
/** Size of {{ name }}_controller_t, bytes. */
#define {{ upper }}_CONTROLLER_SIZE {{ size }}
/** Alignment of {{ name }}_controller_t, bytes. */
#define {{ upper }}_CONTROLLER_ALIGN {{ align }}
/** SHA-256 of the spec this library was generated from; {{ name }}_build_info gives the linked one. */
#define {{ upper }}_SPEC_SHA256 "{{ spec_sha256 }}"
/** rotorgen version that generated this header. */
#define {{ upper }}_ROTORGEN_VERSION "{{ rotorgen_version }}"
/** rotorgen-runtime version the library was generated for. */
#define {{ upper }}_RUNTIME_VERSION "{{ runtime_version }}"

/** Return code of every entry point. */
typedef int32_t {{ name }}_status_t;
{%- for c in codes %}
/** {{ c.2 }}. */
#define {{ upper }}_{{ c.0 }} {{ c.1 }}
{%- endfor %}

/** Allocation status codes ({{ name }}_output_t.allocation_status, {{ name }}_allocation_t.status). */
{%- for s in allocation_statuses %}
#define {{ upper }}_ALLOCATION_{{ s.0 }} {{ s.1 }}u
{%- endfor %}

/** Bound states of {{ name }}_active_set_t.state. */
{%- for b in bound_states %}
#define {{ upper }}_BOUND_{{ b.0 }} {{ b.1 }}u
{%- endfor %}

#if defined(__cplusplus)
#define {{ upper }}_ALIGNED(n) alignas(n)
#elif defined(__STDC_VERSION__) && __STDC_VERSION__ >= 201112L
#define {{ upper }}_ALIGNED(n) _Alignas(n)
#elif defined(__GNUC__) || defined(__clang__)
#define {{ upper }}_ALIGNED(n) __attribute__((aligned(n)))
#else
#error "{{ name }}.h needs C11, C++11, or a compiler with GCC's aligned attribute"
#endif

/** Caller-owned controller storage; initialise with {{ name }}_init. */
typedef struct {
    {{ upper }}_ALIGNED({{ align }}) unsigned char opaque[{{ size }}];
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

/** An attitude to hold instead of a position (stabilised flight), for {{ name }}_step_attitude. */
typedef struct {
    float angles[3]; /* Z-Y-X Euler roll, pitch, yaw, rad, body FRD to world NED */
    float thrust;    /* collective, N, held within the thrust limits */
} {{ name }}_attitude_setpoint_t;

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
    uint8_t input_fault;        /* a non-finite or missing input: the output is the fallback */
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

/** Warm-start state of {{ name }}_allocate_warm; {{ name }}_active_set_init is the cold start. */
typedef struct {
    uint8_t state[{{ rotor_count }}]; /* {{ upper }}_BOUND_*; any other value counts as free */
    float unconstrained[{{ rotor_count }}]; /* u / u_scale unconstrained, of the call that left state; NaN: unknown */
} {{ name }}_active_set_t;

/** What the linked library was generated from (static strings, NUL-terminated). */
typedef struct {
    const char *spec_sha256;
    const char *rotorgen_version;
    const char *runtime_version;
    uint32_t rotor_count;
} {{ name }}_build_info_t;

/** Caller-owned estimator storage; initialise with {{ name }}_estimator_init. */
typedef struct {
    {{ upper }}_ALIGNED({{ estimator_align }}) unsigned char opaque[{{ estimator_size }}];
} {{ name }}_estimator_t;

/** A fix from the position source. */
typedef struct {
    float position[3];    /* world NED, m */
    float velocity[3];    /* world NED, m/s; read when has_velocity is not 0 (GNSS) */
    float attitude[4];    /* quaternion w, x, y, z, body FRD -> world NED; read when has_attitude is not 0 (motion capture) */
    float age_s;          /* how long ago the fix was taken, s */
    uint8_t has_velocity;
    uint8_t has_attitude;
    uint8_t reserved[2];
} {{ name }}_position_fix_t;

/** What the estimate rests on. */
typedef struct {
    uint32_t flags;            /* bit 0 aligned, 1 gyro bias converged, 2 heading aided, 3 attitude aided (motion capture), 4 position aided, 5 dead reckoning */
    float dead_reckoning_s;    /* time since the last accepted fix, s */
    uint32_t accepted_fixes;
    uint32_t gated_fixes;      /* rejected by the innovation gate or for their age */
    uint32_t rejected_samples; /* not finite or unusable, any sensor */
    uint32_t resets;           /* filters started again */
} {{ name }}_estimator_status_t;

/** Initialises (or re-initialises) the controller in caller storage. */
{{ name }}_status_t {{ name }}_init({{ name }}_controller_t *controller);
/** Empties the integrators, keeps the failure mask. */
{{ name }}_status_t {{ name }}_reset({{ name }}_controller_t *controller);
/** Rotors to treat as stopped from the next step: bit i = rotor i + 1. */
{{ name }}_status_t {{ name }}_set_failed_rotors({{ name }}_controller_t *controller, uint32_t mask);
/** The failure mask in force, into *mask. */
{{ name }}_status_t {{ name }}_failed_rotors({{ name }}_controller_t *controller, uint32_t *mask);
/** One control period; the jerk feedforward is estimated from successive acceleration setpoints. */
{{ name }}_status_t {{ name }}_step({{ name }}_controller_t *controller, const {{ name }}_state_t *state,
                    const {{ name }}_setpoint_t *setpoint, {{ name }}_output_t *output);
/** One control period with the jerk feedforward given (m/s^3, world NED). */
{{ name }}_status_t {{ name }}_step_with_jerk({{ name }}_controller_t *controller, const {{ name }}_state_t *state,
                    const {{ name }}_setpoint_t *setpoint, const float jerk[3],
                    {{ name }}_output_t *output);
/** One control period with measured rotor speeds (rad/s): the speed loop, when the spec has one. */
{{ name }}_status_t {{ name }}_step_with_rotor_speeds({{ name }}_controller_t *controller,
                    const {{ name }}_state_t *state, const {{ name }}_setpoint_t *setpoint,
                    const float rotor_speed[{{ rotor_count }}], {{ name }}_output_t *output);
/** One control period holding an attitude and a thrust; position and velocity are not read. */
{{ name }}_status_t {{ name }}_step_attitude({{ name }}_controller_t *controller,
                    const {{ name }}_state_t *state, const {{ name }}_attitude_setpoint_t *setpoint,
                    {{ name }}_output_t *output);
/** The cold start for {{ name }}_allocate_warm. */
{{ name }}_status_t {{ name }}_active_set_init({{ name }}_active_set_t *warm);
/** The allocator alone: wrench (Fx, Fy, Fz, Mx, My, Mz) within the speed limits, cold start. */
{{ name }}_status_t {{ name }}_allocate(const float wrench[6], uint32_t failed_mask,
                        {{ name }}_allocation_t *allocation);
/** The allocator warm-started from (and updating) *warm; a null warm is a cold start. */
{{ name }}_status_t {{ name }}_allocate_warm(const float wrench[6], uint32_t failed_mask,
                        {{ name }}_active_set_t *warm, {{ name }}_allocation_t *allocation);
/*
 * The estimator: call {{ name }}_estimator_update_imu every {{ upper }}_IMU_PERIOD_S with the gyro
 * (rad/s) and accelerometer (specific force, m/s^2: 0, 0, -g level at rest), body FRD; the other
 * updates whenever their sensor has a sample; then {{ name }}_estimator_state gives the state
 * {{ name }}_step takes. A sample that is not finite returns {{ upper }}_INPUT_FAULT and leaves
 * the estimate as it was; one that is finite but not used returns {{ upper }}_REJECTED.
 */
/** Initialises (or re-initialises) the estimator in caller storage. */
{{ name }}_status_t {{ name }}_estimator_init({{ name }}_estimator_t *estimator);
/** Starts the estimator again: not aligned, at the origin. */
{{ name }}_status_t {{ name }}_estimator_reset({{ name }}_estimator_t *estimator);
/** One IMU sample over dt seconds. */
{{ name }}_status_t {{ name }}_estimator_update_imu({{ name }}_estimator_t *estimator, const float gyro[3],
                    const float accel[3], float dt);
/** One magnetometer sample, body FRD, any unit. */
{{ name }}_status_t {{ name }}_estimator_update_mag({{ name }}_estimator_t *estimator, const float field[3]);
/** One fix from the position source (its latency in age_s). */
{{ name }}_status_t {{ name }}_estimator_update_position({{ name }}_estimator_t *estimator,
                    const {{ name }}_position_fix_t *fix);
/** One barometric height, m above any fixed datum, up positive. */
{{ name }}_status_t {{ name }}_estimator_update_baro({{ name }}_estimator_t *estimator, float height_m);
/** The estimate as the state {{ name }}_step takes (all NaN with no usable estimator). */
{{ name }}_status_t {{ name }}_estimator_state({{ name }}_estimator_t *estimator, {{ name }}_state_t *state);
/** What the estimate rests on (all zero with no usable estimator). */
{{ name }}_status_t {{ name }}_estimator_status({{ name }}_estimator_t *estimator,
                    {{ name }}_estimator_status_t *status);
/** The spec hash and versions the linked library was generated from. */
{{ name }}_status_t {{ name }}_build_info({{ name }}_build_info_t *info);

#ifdef __cplusplus
}
#endif

#endif /* {{ upper }}_H */
