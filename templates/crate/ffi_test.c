/* {{ header }} */
/*
 * Drives the {{ name }} C ABI through a scripted sequence and prints every status and output word
 * as hex (and the build information as text lines); tests/c_abi.rs compiles it as C99, C11,
 * C++11 and C++17, runs the same sequence through the Rust API and compares bit for bit.
 * Inputs come from an integer generator and single f32 operations (build with
 * -ffp-contract=off), so both sides see the same bits.
 */
#include <stdio.h>
#include <string.h>

#include "{{ name }}.h"

static uint32_t state_word = 0x2545f491u;

static float noise(void) {
    state_word = state_word * 1664525u + 1013904223u;
    return (float)((int32_t)(state_word >> 8) - (1 << 23)) / (float)(1u << 23);
}

static void word(uint32_t w) { printf("%08x\n", (unsigned)w); }

static void status(int32_t s) { word((uint32_t)s); }

static void bits(float f) {
    uint32_t w;
    memcpy(&w, &f, sizeof w);
    word(w);
}

static void output(const {{ name }}_output_t *out) {
    int i;
    for (i = 0; i < {{ upper }}_ROTOR_COUNT; i++) bits(out->rotor_speed[i]);
    for (i = 0; i < {{ upper }}_ROTOR_COUNT; i++) bits(out->throttle[i]);
    for (i = 0; i < {{ upper }}_ROTOR_COUNT; i++) bits(out->u[i]);
    for (i = 0; i < 6; i++) bits(out->wrench[i]);
    for (i = 0; i < 6; i++) bits(out->unallocated[i]);
    word(out->allocation_status);
    word(out->iterations);
    word((uint32_t)out->saturated | (uint32_t)out->limited << 1 | (uint32_t)out->input_fault << 2);
}

static void allocation(const {{ name }}_allocation_t *a) {
    int i;
    for (i = 0; i < {{ upper }}_ROTOR_COUNT; i++) bits(a->u[i]);
    for (i = 0; i < {{ upper }}_ROTOR_COUNT; i++) bits(a->rotor_speed[i]);
    for (i = 0; i < 6; i++) bits(a->achieved[i]);
    for (i = 0; i < 6; i++) bits(a->unallocated[i]);
    word(a->status);
    word(a->iterations);
}

static {{ name }}_state_t noisy_state(void) {
    {{ name }}_state_t s;
    int i;
    for (i = 0; i < 3; i++) s.position[i] = noise() * 0.2f;
    s.position[2] -= 1.0f;
    for (i = 0; i < 3; i++) s.velocity[i] = noise() * 0.5f;
    s.attitude[0] = 1.0f;
    for (i = 1; i < 4; i++) s.attitude[i] = noise() * 0.05f;
    for (i = 0; i < 3; i++) s.angular_velocity[i] = noise() * 0.5f;
    return s;
}

int main(void) {
    /* Caller-owned storage; the second is never initialised (zeroed, as a static is). */
    static {{ name }}_controller_t controller, never_initialised;
    {{ name }}_setpoint_t setpoint = {{ "{{" }}0.0f, 0.0f, -1.0f}, {0.0f}, {0.0f}, 0.0f, 0.0f};
    {{ name }}_output_t out;
    {{ name }}_allocation_t a;
    {{ name }}_active_set_t warm;
    {{ name }}_build_info_t info;
    float last_speed[{{ upper }}_ROTOR_COUNT] = {0.0f};
    float wrench[6];
    uint32_t mask = 0xffffffffu;
    int i, k;

    status({{ name }}_init(&controller));
    for (k = 0; k < {{ steps }}; k++) {
        {{ name }}_state_t s;
        if (k == {{ steps }} / 2) {
            status({{ name }}_set_failed_rotors(&controller, 1u));
            status({{ name }}_failed_rotors(&controller, &mask));
            word(mask);
            setpoint.position[0] = 5.0f;
            setpoint.yaw = 1.0f;
        }
        if (k == 3 * {{ steps }} / 4) {
            status({{ name }}_reset(&controller));
        }
        s = noisy_state();
        if (k % 3 == 0) {
            status({{ name }}_step(&controller, &s, &setpoint, &out));
        } else if (k % 3 == 1) {
            float jerk[3];
            for (i = 0; i < 3; i++) jerk[i] = noise() * 2.0f;
            status({{ name }}_step_with_jerk(&controller, &s, &setpoint, jerk, &out));
        } else {
            float measured[{{ upper }}_ROTOR_COUNT];
            for (i = 0; i < {{ upper }}_ROTOR_COUNT; i++) measured[i] = last_speed[i] + noise() * 10.0f;
            status({{ name }}_step_with_rotor_speeds(&controller, &s, &setpoint, measured, &out));
        }
        output(&out);
        for (i = 0; i < {{ upper }}_ROTOR_COUNT; i++) last_speed[i] = out.rotor_speed[i];
    }
    for (k = 0; k < {{ steps }} / 4; k++) {
        {{ name }}_state_t s = noisy_state();
        {{ name }}_attitude_setpoint_t hold;
        for (i = 0; i < 3; i++) hold.angles[i] = noise() * 0.3f;
        hold.thrust = 12.0f + noise() * 4.0f;
        status({{ name }}_step_attitude(&controller, &s, &hold, &out));
        output(&out);
    }

    status({{ name }}_active_set_init(&warm));
    for (k = 0; k < {{ steps }} / 4; k++) {
        for (i = 0; i < 6; i++) wrench[i] = noise() * 10.0f;
        wrench[2] -= 15.0f;
        if (k % 2 == 0) {
            status({{ name }}_allocate(wrench, (uint32_t)k % 3u == 0u ? 2u : 0u, &a));
        } else {
            status({{ name }}_allocate_warm(wrench, (uint32_t)k % 3u == 0u ? 2u : 0u, &warm, &a));
            for (i = 0; i < {{ upper }}_ROTOR_COUNT; i++) word(warm.state[i]);
        }
        allocation(&a);
    }

    /* What every entry point does with what it cannot use. */
    {
        {{ name }}_state_t s = noisy_state();
        status({{ name }}_init(NULL));
        status({{ name }}_reset(NULL));
        status({{ name }}_set_failed_rotors(NULL, 1u));
        status({{ name }}_failed_rotors(&controller, NULL));
        status({{ name }}_step(&controller, &s, &setpoint, NULL));
        status({{ name }}_step(&controller, NULL, &setpoint, &out));
        output(&out);
        status({{ name }}_step(&controller, &s, NULL, &out));
        output(&out);
        status({{ name }}_step_with_jerk(&controller, &s, &setpoint, NULL, &out));
        output(&out);
        status({{ name }}_step_with_rotor_speeds(&controller, &s, &setpoint, NULL, &out));
        output(&out);
        status({{ name }}_step_attitude(&controller, &s, NULL, &out));
        output(&out);
        status({{ name }}_step(NULL, &s, &setpoint, &out));
        output(&out);
        status({{ name }}_step(&never_initialised, &s, &setpoint, &out));
        output(&out);
        memset(&s.velocity, 0xff, sizeof s.velocity); /* NaN bit patterns */
        status({{ name }}_step(&controller, &s, &setpoint, &out));
        output(&out);
        status({{ name }}_allocate(NULL, 0u, &a));
        allocation(&a);
        status({{ name }}_allocate(wrench, 0u, NULL));
        status({{ name }}_allocate_warm(wrench, 0u, NULL, &a));
        allocation(&a);
        status({{ name }}_active_set_init(NULL));
        status({{ name }}_build_info(NULL));
    }

    /* The estimator: a scripted sequence of samples, then what it does with what it cannot use. */
    {
        static {{ name }}_estimator_t estimator, never_estimated;
        {{ name }}_state_t s;
        {{ name }}_estimator_status_t st;
        {{ name }}_position_fix_t fix;
        float gyro[3], accel[3], field[3];
        memset(&fix, 0, sizeof fix);
        status({{ name }}_estimator_init(&estimator));
        for (k = 0; k < {{ steps }}; k++) {
            for (i = 0; i < 3; i++) gyro[i] = noise() * 0.1f;
            for (i = 0; i < 3; i++) accel[i] = noise() * 0.2f;
            accel[2] -= 9.8f;
            status({{ name }}_estimator_update_imu(&estimator, gyro, accel, 0.001f));
            if (k % 10 == 0) {
                field[0] = 0.5f + noise() * 0.01f;
                field[1] = noise() * 0.01f;
                field[2] = 0.8f;
                status({{ name }}_estimator_update_mag(&estimator, field));
            }
            if (k % 20 == 0) status({{ name }}_estimator_update_baro(&estimator, noise() * 0.3f));
            if (k % 50 == 0) {
                for (i = 0; i < 3; i++) fix.position[i] = noise() * 0.5f;
                for (i = 0; i < 3; i++) fix.velocity[i] = noise() * 0.1f;
                fix.attitude[0] = 1.0f;
                for (i = 1; i < 4; i++) fix.attitude[i] = noise() * 0.01f;
                fix.age_s = 0.01f;
                fix.has_velocity = (uint8_t)(k % 100 == 0);
                fix.has_attitude = (uint8_t)(k % 150 == 0);
                status({{ name }}_estimator_update_position(&estimator, &fix));
                status({{ name }}_estimator_state(&estimator, &s));
                for (i = 0; i < 3; i++) bits(s.position[i]);
                for (i = 0; i < 3; i++) bits(s.velocity[i]);
                for (i = 0; i < 4; i++) bits(s.attitude[i]);
                for (i = 0; i < 3; i++) bits(s.angular_velocity[i]);
                status({{ name }}_estimator_status(&estimator, &st));
                word(st.flags);
                bits(st.dead_reckoning_s);
                word(st.accepted_fixes);
                word(st.gated_fixes);
                word(st.rejected_samples);
                word(st.resets);
            }
        }
        memset(&gyro[0], 0xff, sizeof gyro[0]); /* a NaN bit pattern */
        status({{ name }}_estimator_update_imu(&estimator, gyro, accel, 0.001f));
        status({{ name }}_estimator_update_imu(&estimator, NULL, accel, 0.001f));
        status({{ name }}_estimator_update_position(&estimator, NULL));
        status({{ name }}_estimator_state(&estimator, NULL));
        status({{ name }}_estimator_status(NULL, &st));
        word(st.flags);
        status({{ name }}_estimator_state(&never_estimated, &s));
        for (i = 0; i < 3; i++) bits(s.position[i]);
        status({{ name }}_estimator_init(NULL));
        status({{ name }}_estimator_reset(&estimator));
        status({{ name }}_estimator_status(&estimator, &st));
        word(st.flags);
    }

    status({{ name }}_build_info(&info));
    word(info.rotor_count);
    printf("text %s\n", info.spec_sha256);
    printf("text %s\n", info.rotorgen_version);
    printf("text %s\n", info.runtime_version);
    printf("text %s\n", {{ upper }}_SPEC_SHA256);
    return 0;
}
