//! The scripted sequence both builds of a generated crate run: the Cortex-M4 image under QEMU
//! and the host reference. Inputs come from an integer generator and exact f32 arithmetic, so
//! both see bit-identical inputs; every output is reported as raw bits through the platform.
//!
//! The measured calls sit between `begin` and `end` so the instruction counter can attribute
//! them. Phases, in order:
//! 1. nominal: hover, closed loop: the controller flies a rigid body (the rotors' wrench
//!    through `EFFECTIVENESS`, no motor lag, no gyroscopic term) from the hover trim, measured
//!    with small noise, as a vehicle in calm air is (an open-loop state sequence would feed
//!    the disturbance observers motion no wrench explains and measure their bounds instead);
//! 2. saturated: a far setpoint, large attitude and rate errors, and rotor 1 failing half-way
//!    (the allocator's active-set path, the limits of every loop);
//! 3. allocate: the allocator alone on random demands inside and far outside what the rotors
//!    can give, with random single failures;
//! 4. IMU update: the estimator on noisy gyro and accelerometer samples of a hovering vehicle
//!    (with magnetometer and barometer samples between the measured calls);
//! 5. fix update: GNSS fixes (every other one with velocity) after ten IMU updates each, so
//!    every fix is replayed against a full history.

use airframe::{
    AllocationStatus, CONTROL_PERIOD_S, Controller, EFFECTIVENESS, Estimator, INERTIA_INVERSE,
    PositionFix, ROTOR_COUNT, Setpoint, State, U_MAX, VEHICLE_LIMITS,
};

/// Calls measured in each phase.
pub const CALLS_PER_PHASE: u32 = 300;

/// What the sequence needs from the machine it runs on.
pub trait Platform {
    /// Reports one output word.
    fn emit(&mut self, word: u32);
    /// Just before a measured call.
    fn begin(&mut self);
    /// Just after a measured call.
    fn end(&mut self);
    /// Marks the unused stack below the caller, so `stack_used` can find the deepest use.
    fn paint_stack(&mut self);
    /// Bytes of stack used below the `paint_stack` caller since it ran (0 where unknown).
    fn stack_used(&mut self) -> u32;
}

struct Noise(u32);

impl Noise {
    /// Uniform in [-1, 1), exactly representable.
    fn next(&mut self) -> f32 {
        self.0 = self.0.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
        ((self.0 >> 8) as i32 - (1 << 23)) as f32 / (1u32 << 23) as f32
    }
    fn vec3(&mut self, scale: f32) -> [f32; 3] {
        [self.next() * scale, self.next() * scale, self.next() * scale]
    }
}

/// The rigid body the nominal phase flies (world NED, body FRD, as `State`).
struct Body {
    position: [f32; 3],
    velocity: [f32; 3],
    attitude: [f32; 4],
    angular_velocity: [f32; 3],
}

impl Body {
    /// The state with an estimator's small noise: 2 mm, 1 cm/s, 0.5 mrad, 5 mrad/s.
    fn measured(&self, noise: &mut Noise) -> State {
        let [w, x, y, z] = self.attitude;
        let (qx, qy, qz) = (
            noise.next() * 2.5e-4,
            noise.next() * 2.5e-4,
            noise.next() * 2.5e-4,
        );
        State {
            position: add(&self.position, &noise.vec3(0.002)),
            velocity: add(&self.velocity, &noise.vec3(0.01)),
            attitude: [w, x + qx, y + qy, z + qz],
            angular_velocity: add(&self.angular_velocity, &noise.vec3(0.005)),
        }
    }

    /// One period `dt` (s) with the rotors at `speed` (rad/s): forward Euler, exact f32.
    fn advance(&mut self, speed: &[f32; ROTOR_COUNT], dt: f32) {
        let mut wrench = [0.0f32; 6];
        for (row, w) in EFFECTIVENESS.iter().zip(wrench.iter_mut()) {
            for (b, s) in row.iter().zip(speed.iter()) {
                *w += b * s * s;
            }
        }
        let [fx, fy, fz, mx, my, mz] = wrench;
        let [qw, qx, qy, qz] = self.attitude;
        // Body to world: the columns of R(q) applied to the body force.
        let world = [
            (1.0 - 2.0 * (qy * qy + qz * qz)) * fx
                + 2.0 * (qx * qy - qw * qz) * fy
                + 2.0 * (qx * qz + qw * qy) * fz,
            2.0 * (qx * qy + qw * qz) * fx
                + (1.0 - 2.0 * (qx * qx + qz * qz)) * fy
                + 2.0 * (qy * qz - qw * qx) * fz,
            2.0 * (qx * qz - qw * qy) * fx
                + 2.0 * (qy * qz + qw * qx) * fy
                + (1.0 - 2.0 * (qx * qx + qy * qy)) * fz,
        ];
        let m = VEHICLE_LIMITS.mass;
        for k in 0..3 {
            self.position[k] += dt * self.velocity[k];
            self.velocity[k] += dt * world[k] / m;
        }
        self.velocity[2] += dt * VEHICLE_LIMITS.gravity;
        let torque = [mx, my, mz];
        let [wx, wy, wz] = self.angular_velocity;
        for (k, row) in INERTIA_INVERSE.iter().enumerate() {
            self.angular_velocity[k] +=
                dt * (row[0] * torque[0] + row[1] * torque[1] + row[2] * torque[2]);
        }
        // q' = q (0, w) / 2; the controller normalises what it is given.
        self.attitude = [
            qw + 0.5 * dt * (-qx * wx - qy * wy - qz * wz),
            qx + 0.5 * dt * (qw * wx + qy * wz - qz * wy),
            qy + 0.5 * dt * (qw * wy - qx * wz + qz * wx),
            qz + 0.5 * dt * (qw * wz + qx * wy - qy * wx),
        ];
    }
}

fn add(a: &[f32; 3], b: &[f32; 3]) -> [f32; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn emit_output<P: Platform>(p: &mut P, out: &airframe::Output) {
    for w in out.rotor_speed.iter().chain(out.throttle.iter()) {
        p.emit(w.to_bits());
    }
    p.emit(out.status.iterations);
    p.emit(u32::from(out.status.saturated) | u32::from(out.status.input_fault) << 1);
}

fn status_code(s: AllocationStatus) -> u32 {
    match s {
        AllocationStatus::Unconstrained => 0,
        AllocationStatus::Optimal => 1,
        AllocationStatus::IterationLimit => 2,
        AllocationStatus::InvalidDemand => 3,
    }
}

// One wrapper per phase, so callgrind can attribute each on the host.

// Distinct bodies (the black_box) keep the optimiser from merging the two wrappers.

#[inline(never)]
fn measured_nominal_step(c: &mut Controller, state: &State, sp: &Setpoint) -> airframe::Output {
    core::hint::black_box(1u8);
    step(c, state, sp)
}

#[inline(never)]
fn measured_saturated_step(c: &mut Controller, state: &State, sp: &Setpoint) -> airframe::Output {
    core::hint::black_box(2u8);
    step(c, state, sp)
}

#[inline(never)]
fn measured_allocate(wrench: &[f32; 6], mask: u32) -> airframe::Allocation {
    allocation(wrench, mask)
}

#[inline(never)]
fn measured_imu_update(e: &mut Estimator, gyro: &[f32; 3], accel: &[f32; 3]) -> bool {
    imu_update(e, gyro, accel)
}

#[inline(never)]
fn measured_fix_update(e: &mut Estimator, fix: &PositionFix) -> u32 {
    fix_update(e, fix)
}

#[cfg(not(any(feature = "baseline", feature = "no-estimator")))]
#[inline(always)]
fn imu_update(e: &mut Estimator, gyro: &[f32; 3], accel: &[f32; 3]) -> bool {
    e.update_imu(gyro, accel, airframe::IMU_PERIOD_S)
}

#[cfg(not(any(feature = "baseline", feature = "no-estimator")))]
#[inline(always)]
fn fix_update(e: &mut Estimator, fix: &PositionFix) -> u32 {
    e.update_position(fix) as u32
}

// Not inlined (in every image alike): one copy, as a vehicle's loop has, not one per phase.
#[cfg(not(any(feature = "baseline", feature = "no-estimator")))]
#[inline(never)]
fn between_updates(e: &mut Estimator, field: &[f32; 3], height: f32) -> State {
    e.update_mag(field);
    e.update_baro(height);
    e.state()
}

// Images without the estimator (flash of everything but it) answer without it.

#[cfg(any(feature = "baseline", feature = "no-estimator"))]
#[inline(always)]
fn imu_update(_: &mut Estimator, gyro: &[f32; 3], _: &[f32; 3]) -> bool {
    gyro[0] > 0.0
}

#[cfg(any(feature = "baseline", feature = "no-estimator"))]
#[inline(always)]
fn fix_update(_: &mut Estimator, fix: &PositionFix) -> u32 {
    fix.position[0].to_bits()
}

#[cfg(any(feature = "baseline", feature = "no-estimator"))]
#[inline(never)]
fn between_updates(_: &mut Estimator, field: &[f32; 3], height: f32) -> State {
    State {
        position: [height; 3],
        velocity: *field,
        attitude: [1.0, 0.0, 0.0, 0.0],
        angular_velocity: [0.0; 3],
    }
}

fn emit_state<P: Platform>(p: &mut P, s: &State) {
    for w in s
        .position
        .iter()
        .chain(&s.velocity)
        .chain(&s.attitude)
        .chain(&s.angular_velocity)
    {
        p.emit(w.to_bits());
    }
}

#[cfg(not(feature = "baseline"))]
#[inline(always)]
fn step(c: &mut Controller, state: &State, sp: &Setpoint) -> airframe::Output {
    c.step(state, sp)
}

#[cfg(not(feature = "baseline"))]
#[inline(always)]
fn allocation(wrench: &[f32; 6], mask: u32) -> airframe::Allocation {
    airframe::allocate(wrench, mask)
}

// The baseline image (flash of everything but the controller) answers without it.

#[cfg(feature = "baseline")]
#[inline(always)]
fn step(_: &mut Controller, state: &State, _: &Setpoint) -> airframe::Output {
    airframe::Output {
        rotor_speed: [state.position[0]; ROTOR_COUNT],
        throttle: [0.0; ROTOR_COUNT],
        u: [0.0; ROTOR_COUNT],
        wrench: [0.0; 6],
        status: airframe::Status {
            allocation: AllocationStatus::Unconstrained,
            iterations: 0,
            saturated: false,
            unallocated: [0.0; 6],
            limited: false,
            input_fault: false,
        },
    }
}

#[cfg(feature = "baseline")]
#[inline(always)]
fn allocation(wrench: &[f32; 6], _: u32) -> airframe::Allocation {
    airframe::Allocation {
        u: [wrench[0]; ROTOR_COUNT],
        rotor_speed: [0.0; ROTOR_COUNT],
        achieved: [0.0; 6],
        unallocated: [0.0; 6],
        active: airframe::ActiveSet::new(),
        status: AllocationStatus::Unconstrained,
        iterations: 0,
    }
}

/// Runs the whole sequence.
pub fn run<P: Platform>(p: &mut P) {
    p.emit(ROTOR_COUNT as u32);
    p.emit(core::mem::size_of::<Controller>() as u32);
    // Empty intervals first: the counter's own overhead, subtracted from every measurement.
    for _ in 0..3 {
        p.begin();
        p.end();
    }
    let mut noise = Noise(0x2545_f491);
    let mut controller = Controller::new();
    p.paint_stack();
    let hold = Setpoint {
        position: [0.0, 0.0, -1.0],
        ..Setpoint::default()
    };
    // Hover, closed loop, from 5 cm and 2 degrees off the setpoint.
    let mut body = Body {
        position: [0.05, -0.05, -1.02],
        velocity: [0.0; 3],
        attitude: [0.9998, 0.0087, 0.0087, 0.0],
        angular_velocity: [0.0; 3],
    };
    for _ in 0..CALLS_PER_PHASE {
        let measured = body.measured(&mut noise);
        p.begin();
        let out = measured_nominal_step(&mut controller, &measured, &hold);
        p.end();
        emit_output(p, &out);
        body.advance(&out.rotor_speed, CONTROL_PERIOD_S);
    }
    let far = Setpoint {
        position: [5.0, -5.0, -6.0],
        velocity: [2.0, -2.0, -1.0],
        acceleration: [3.0, 0.0, -2.0],
        yaw: 3.0,
        yaw_rate: 1.0,
    };
    for k in 0..CALLS_PER_PHASE {
        if k == CALLS_PER_PHASE / 2 {
            controller.set_failed_rotors(1);
        }
        let state = State {
            position: noise.vec3(1.0),
            velocity: noise.vec3(3.0),
            attitude: [0.8, 0.4 + noise.next() * 0.2, -0.3, noise.next() * 0.3],
            angular_velocity: noise.vec3(4.0),
        };
        p.begin();
        let out = measured_saturated_step(&mut controller, &state, &far);
        p.end();
        emit_output(p, &out);
    }
    for _ in 0..CALLS_PER_PHASE {
        // B u for u anywhere from 0 to 1.5 u_max: demands the rotors can and cannot give.
        let mut wrench = [0.0f32; 6];
        for (row, w) in EFFECTIVENESS.iter().zip(wrench.iter_mut()) {
            *w = 0.0;
            for (b, u_max) in row.iter().zip(U_MAX.iter()) {
                *w += b * u_max * (0.75 + 0.75 * noise.next());
            }
        }
        let pick = (noise.next() * 0.5 + 0.5) * (ROTOR_COUNT as f32 + 1.0);
        let mask = if pick >= 1.0 && (pick as u32) <= ROTOR_COUNT as u32 && ROTOR_COUNT < 32 {
            1u32 << (pick as u32 - 1)
        } else {
            0
        };
        p.begin();
        let a = measured_allocate(&wrench, mask);
        p.end();
        for u in a.u.iter() {
            p.emit(u.to_bits());
        }
        p.emit(a.iterations);
        p.emit(status_code(a.status));
    }
    let mut estimator = Estimator::new();
    let imu = |noise: &mut Noise| {
        let gyro = noise.vec3(0.01);
        let mut accel = noise.vec3(0.05);
        accel[2] -= 9.80665;
        (gyro, accel)
    };
    let field = |noise: &mut Noise| [0.45 + noise.next() * 0.01, noise.next() * 0.01, 0.89];
    for _ in 0..CALLS_PER_PHASE {
        let (gyro, accel) = imu(&mut noise);
        p.begin();
        let used = measured_imu_update(&mut estimator, &gyro, &accel);
        p.end();
        p.emit(u32::from(used));
        let f = field(&mut noise);
        let state = between_updates(&mut estimator, &f, noise.next() * 0.3);
        emit_state(p, &state);
    }
    for k in 0..CALLS_PER_PHASE {
        for _ in 0..10 {
            let (gyro, accel) = imu(&mut noise);
            imu_update(&mut estimator, &gyro, &accel);
        }
        let fix = PositionFix {
            position: noise.vec3(0.5),
            velocity: (k % 2 == 0).then(|| noise.vec3(0.1)),
            attitude: None,
            age_s: 0.1,
        };
        p.begin();
        let outcome = measured_fix_update(&mut estimator, &fix);
        p.end();
        p.emit(outcome);
        let f = field(&mut noise);
        let state = between_updates(&mut estimator, &f, noise.next() * 0.3);
        emit_state(p, &state);
    }
    p.emit(core::mem::size_of::<Estimator>() as u32);
    let used = p.stack_used();
    p.emit(used);
}
