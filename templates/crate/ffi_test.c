/* {{ header }} */
/*
 * Drives the {{ name }} C ABI through a scripted sequence and prints every output word as
 * hex; tests/c_abi.rs runs the same sequence through the Rust API and compares bit for bit.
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

static void bits(float f) {
    uint32_t w;
    memcpy(&w, &f, sizeof w);
    word(w);
}

int main(void) {
    static {{ name }}_controller_t controller; /* caller-owned storage */
    {{ name }}_init(&controller);
    {{ name }}_setpoint_t setpoint = {{ "{{" }}0.0f, 0.0f, -1.0f}, {0.0f}, {0.0f}, 0.0f, 0.0f};
    for (int k = 0; k < {{ steps }}; k++) {
        if (k == {{ steps }} / 2) {
            {{ name }}_set_failed_rotors(&controller, 1u);
            setpoint.position[0] = 5.0f;
            setpoint.yaw = 1.0f;
        }
        if (k == 3 * {{ steps }} / 4) {
            {{ name }}_reset(&controller);
        }
        {{ name }}_state_t s;
        for (int i = 0; i < 3; i++) s.position[i] = noise() * 0.2f;
        s.position[2] -= 1.0f;
        for (int i = 0; i < 3; i++) s.velocity[i] = noise() * 0.5f;
        s.attitude[0] = 1.0f;
        for (int i = 1; i < 4; i++) s.attitude[i] = noise() * 0.05f;
        for (int i = 0; i < 3; i++) s.angular_velocity[i] = noise() * 0.5f;
        {{ name }}_output_t out;
        {{ name }}_step(&controller, &s, &setpoint, &out);
        for (int i = 0; i < {{ upper }}_ROTOR_COUNT; i++) bits(out.rotor_speed[i]);
        for (int i = 0; i < {{ upper }}_ROTOR_COUNT; i++) bits(out.throttle[i]);
        for (int i = 0; i < 6; i++) bits(out.unallocated[i]);
        word(out.allocation_status);
        word(out.iterations);
        word((uint32_t)out.saturated | (uint32_t)out.limited << 1 | (uint32_t)out.input_fault << 2);
    }
    for (int k = 0; k < {{ steps }} / 4; k++) {
        float wrench[6];
        for (int i = 0; i < 6; i++) wrench[i] = noise() * 10.0f;
        wrench[2] -= 15.0f;
        {{ name }}_allocation_t a;
        {{ name }}_allocate(wrench, (uint32_t)k % 3u == 0u ? 2u : 0u, &a);
        for (int i = 0; i < {{ upper }}_ROTOR_COUNT; i++) bits(a.u[i]);
        for (int i = 0; i < 6; i++) bits(a.achieved[i]);
        word(a.status);
        word(a.iterations);
    }
    return 0;
}
