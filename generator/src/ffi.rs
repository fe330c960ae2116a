//! The generated crate's C ABI, a sibling crate in `ffi/` (so the controller itself keeps
//! `forbid(unsafe_code)`): `extern "C"` entry points over caller-owned storage, plain C
//! structs mirroring `State`, `Setpoint` and `Output`, a C header, and a test that compiles a
//! C program against the header and the static library and compares it with the Rust API.

use proc_macro2::TokenStream;
use quote::{format_ident, quote};

use super::Facts;
use super::literal::Emit;

/// Steps the C test runs (allocations: a quarter of that).
pub const C_TEST_STEPS: usize = 400;

/// Alignment the header promises for controller storage (at least the controller's).
pub fn storage_align(f: &Facts) -> usize {
    f.controller_align.max(8)
}

/// Return codes of every C entry point, in the header's order: `(suffix, value, meaning)`.
pub const STATUS_CODES: [(&str, i32, &str); 6] = [
    ("OK", 0, "the call did what it says"),
    (
        "ERROR_NULL_POINTER",
        1,
        "a pointer argument was null: an output that is not null still holds the documented fallback",
    ),
    (
        "ERROR_MISALIGNED",
        2,
        "controller storage not aligned to _CONTROLLER_ALIGN: nothing was read or written there",
    ),
    (
        "ERROR_NOT_INITIALISED",
        3,
        "controller storage never initialised by _init (or overwritten): nothing was run",
    ),
    (
        "INPUT_FAULT",
        4,
        "an input was not finite: the output is the controller's safe fallback (an estimator leaves its estimate as it was)",
    ),
    (
        "REJECTED",
        5,
        "an estimator sample was finite but not used: beyond the innovation gate, older than the history, or for a sensor the spec does not have",
    ),
];

/// The word `_init` writes after the controller and every other entry point checks: the first
/// 32 bits of the spec's hash, so storage initialised for another airframe is refused too.
pub fn storage_magic(f: &Facts) -> u32 {
    u32::from_str_radix(f.hash.get(..8).unwrap_or("0"), 16).unwrap_or(0) | 1
}

/// The tokens of `ffi/src/lib.rs`.
pub fn lib_rs(f: &Facts) -> TokenStream {
    let krate = format_ident!("{}", f.name);
    let size = f.controller_size.emit();
    let align = storage_align(f).emit();
    let align_lit = proc_macro2::Literal::usize_unsuffixed(storage_align(f));
    let magic = proc_macro2::Literal::u32_suffixed(storage_magic(f));
    let fname = |s: &str| format_ident!("{}_{}", f.name, s);
    let (init, reset, set_failed, failed, step, step_jerk, step_speeds) = (
        fname("init"),
        fname("reset"),
        fname("set_failed_rotors"),
        fname("failed_rotors"),
        fname("step"),
        fname("step_with_jerk"),
        fname("step_with_rotor_speeds"),
    );
    let step_attitude = fname("step_attitude");
    let (allocate, allocate_warm, active_init, build_info) = (
        fname("allocate"),
        fname("allocate_warm"),
        fname("active_set_init"),
        fname("build_info"),
    );
    let estimator_abi = estimator_abi(f);
    let codes = STATUS_CODES.iter().map(|(name, value, meaning)| {
        let ident = format_ident!("{}", name);
        let doc = format!(" `_{name}`: {meaning}.");
        quote!(#[doc = #doc] pub const #ident: i32 = #value;)
    });
    let doc = format!(
        " C ABI of the `{name}` controller: the entry points and structs of\n \
         `include/{name}.h`. Build it as a static library (`cargo build -p {name}_ffi`) and link\n \
         it into C or C++ firmware. Every entry point returns a status code (`OK`, or why it\n \
         did not do what it says) and checks its pointers first.",
        name = f.name
    );
    let doc_lines = doc.lines().map(|l| l.to_string());
    quote! {
        #(#![doc = #doc_lines])*
        #![cfg_attr(target_os = "none", no_std)]
        #![deny(missing_docs)]
        #![deny(unsafe_op_in_unsafe_fn)]
        #![deny(clippy::unwrap_used)]
        #![deny(clippy::expect_used)]
        #![deny(clippy::panic)]
        #![deny(clippy::indexing_slicing)]

        use #krate::{
            Allocation, AllocationStatus, ActiveSet, AttitudeSetpoint, BoundState, Controller,
            Output, ROTOR_COUNT, Setpoint, State,
        };

        /// Bytes of caller-owned storage a controller needs (`_CONTROLLER_SIZE` in the header).
        pub const CONTROLLER_SIZE: usize = #size;
        /// Alignment of that storage (`_CONTROLLER_ALIGN`).
        pub const CONTROLLER_ALIGN: usize = #align;

        #(#codes)*

        /// What `_init` writes after the controller (the first bits of the spec's hash).
        const MAGIC: u32 = #magic;

        /// The layout of controller storage: the controller, then the word that says `_init`
        /// ran for this airframe.
        #[repr(C)]
        struct Slot {
            controller: Controller,
            magic: u32,
        }

        // The header's size and alignment hold for the target being built, or it does not build.
        const _: () = assert!(core::mem::size_of::<Slot>() <= CONTROLLER_SIZE);
        const _: () = assert!(core::mem::align_of::<Slot>() <= CONTROLLER_ALIGN);

        /// Caller-owned controller storage (`_controller_t`).
        #[repr(C, align(#align_lit))]
        pub struct CController {
            opaque: [u8; CONTROLLER_SIZE],
        }

        /// `_state_t`: the measured state (see `State`).
        #[repr(C)]
        #[derive(Debug, Clone, Copy)]
        pub struct CState {
            /// World NED, m.
            pub position: [f32; 3],
            /// World NED, m/s.
            pub velocity: [f32; 3],
            /// Quaternion `[w, x, y, z]`, body FRD to world NED.
            pub attitude: [f32; 4],
            /// Body FRD, rad/s.
            pub angular_velocity: [f32; 3],
        }

        /// `_setpoint_t` (see `Setpoint`).
        #[repr(C)]
        #[derive(Debug, Clone, Copy)]
        pub struct CSetpoint {
            /// World NED, m.
            pub position: [f32; 3],
            /// m/s.
            pub velocity: [f32; 3],
            /// m/s^2.
            pub acceleration: [f32; 3],
            /// rad.
            pub yaw: f32,
            /// rad/s.
            pub yaw_rate: f32,
        }

        /// `_attitude_setpoint_t` (see `AttitudeSetpoint`).
        #[repr(C)]
        #[derive(Debug, Clone, Copy)]
        pub struct CAttitudeSetpoint {
            /// Z-Y-X Euler roll, pitch, yaw, rad.
            pub angles: [f32; 3],
            /// Collective thrust, N.
            pub thrust: f32,
        }

        /// `_output_t` (see `Output`).
        #[repr(C)]
        #[derive(Debug, Clone, Copy)]
        pub struct COutput {
            /// rad/s.
            pub rotor_speed: [f32; ROTOR_COUNT],
            /// 0 to 1.
            pub throttle: [f32; ROTOR_COUNT],
            /// `w^2`, rad^2/s^2.
            pub u: [f32; ROTOR_COUNT],
            /// Wrench asked of the allocator.
            pub wrench: [f32; 6],
            /// The part of it not produced.
            pub unallocated: [f32; 6],
            /// `_ALLOCATION_*`.
            pub allocation_status: u32,
            /// Allocation subproblem solves.
            pub iterations: u32,
            /// Some working rotor at a bound.
            pub saturated: u8,
            /// A position-loop limit was active.
            pub limited: u8,
            /// A non-finite input, a null input pointer or unusable storage.
            pub input_fault: u8,
            /// Padding.
            pub reserved: u8,
        }

        /// `_allocation_t`.
        #[repr(C)]
        #[derive(Debug, Clone, Copy)]
        pub struct CAllocation {
            /// `w^2`, rad^2/s^2.
            pub u: [f32; ROTOR_COUNT],
            /// rad/s.
            pub rotor_speed: [f32; ROTOR_COUNT],
            /// Wrench produced.
            pub achieved: [f32; 6],
            /// Demand minus achieved.
            pub unallocated: [f32; 6],
            /// `_ALLOCATION_*`.
            pub status: u32,
            /// Subproblem solves.
            pub iterations: u32,
        }

        /// `_active_set_t`: each rotor's bound state at the last allocation (`_BOUND_*`), for
        /// warm starts, and the unconstrained optimum it was found for. Any content is valid:
        /// an unknown state counts as free, and a set whose optimum is NaN or far from the next
        /// call's is not trusted (a cold start).
        #[repr(C)]
        #[derive(Debug, Clone, Copy)]
        pub struct CActiveSet {
            /// Per rotor: 0 free, 1 at the lower bound, 2 at the upper bound, 3 fixed.
            pub state: [u8; ROTOR_COUNT],
            /// Per rotor: the normalised unconstrained command (`u / u_scale`) of the call that
            /// left `state`; NaN when unknown.
            pub unconstrained: [f32; ROTOR_COUNT],
        }

        /// `_build_info_t`: what this library was generated from.
        #[repr(C)]
        #[derive(Debug, Clone, Copy)]
        pub struct CBuildInfo {
            /// SHA-256 of the spec, hex, NUL-terminated.
            pub spec_sha256: *const core::ffi::c_char,
            /// rotorgen's version, NUL-terminated.
            pub rotorgen_version: *const core::ffi::c_char,
            /// `rotorgen-runtime`'s version, NUL-terminated.
            pub runtime_version: *const core::ffi::c_char,
            /// Number of rotors.
            pub rotor_count: u32,
        }

        /// `text` with a terminating NUL, at compile time (`L` is `text.len() + 1`).
        #[allow(clippy::indexing_slicing)] // const-evaluated: an index error fails the build
        const fn c_text<const L: usize>(text: &str) -> [u8; L] {
            let bytes = text.as_bytes();
            let mut out = [0u8; L];
            let mut i = 0;
            while i < bytes.len() && i + 1 < L {
                out[i] = bytes[i];
                i += 1;
            }
            out
        }

        static SPEC_SHA256: [u8; #krate::SPEC_SHA256.len() + 1] = c_text(#krate::SPEC_SHA256);
        static ROTORGEN_VERSION: [u8; #krate::ROTORGEN_VERSION.len() + 1] =
            c_text(#krate::ROTORGEN_VERSION);
        static RUNTIME_VERSION: [u8; #krate::RUNTIME_VERSION.len() + 1] =
            c_text(#krate::RUNTIME_VERSION);

        /// A state no step can use: what a null `state` pointer is flown as (the fallback).
        const NO_STATE: State = State {
            position: [f32::NAN; 3],
            velocity: [f32::NAN; 3],
            attitude: [f32::NAN; 4],
            angular_velocity: [f32::NAN; 3],
        };

        /// A setpoint no step can use: what a null setpoint, jerk or rotor-speed pointer is
        /// flown as (the fallback: level at the current heading on hover thrust).
        const NO_SETPOINT: Setpoint = Setpoint {
            position: [f32::NAN; 3],
            velocity: [f32::NAN; 3],
            acceleration: [f32::NAN; 3],
            yaw: f32::NAN,
            yaw_rate: f32::NAN,
        };

        /// An attitude command no step can use: what a null attitude setpoint is flown as.
        const NO_ATTITUDE: AttitudeSetpoint = AttitudeSetpoint { angles: [f32::NAN; 3], thrust: f32::NAN };

        /// The output written when no controller can run (null, misaligned or uninitialised
        /// storage): every rotor stopped, flagged as a fault.
        const STOPPED: COutput = COutput {
            rotor_speed: [0.0; ROTOR_COUNT],
            throttle: [0.0; ROTOR_COUNT],
            u: [0.0; ROTOR_COUNT],
            wrench: [0.0; 6],
            unallocated: [0.0; 6],
            allocation_status: AllocationStatus::InvalidDemand.code(),
            iterations: 0,
            saturated: 0,
            limited: 0,
            input_fault: 1,
            reserved: 0,
        };

        /// The controller in `storage`, or the status code that says why there is none.
        ///
        /// # Safety
        /// `storage` is null or valid for reads and writes of `CONTROLLER_SIZE` bytes, not
        /// accessed elsewhere during the call.
        unsafe fn controller<'a>(storage: *mut CController) -> Result<&'a mut Controller, i32> {
            if storage.is_null() {
                return Err(ERROR_NULL_POINTER);
            }
            if !storage.is_aligned() {
                return Err(ERROR_MISALIGNED);
            }
            let slot = storage.cast::<Slot>();
            // SAFETY: non-null, aligned, and valid for reads of the slot (the caller's
            // guarantee, sizes checked at compile time); the bytes come from foreign code, so
            // any value may be read as a u32.
            let magic = unsafe { core::ptr::addr_of!((*slot).magic).read() };
            if magic != MAGIC {
                return Err(ERROR_NOT_INITIALISED);
            }
            // SAFETY: the magic word says `_init` wrote a controller here.
            Ok(unsafe { &mut (*slot).controller })
        }

        fn c_output(o: &Output) -> COutput {
            COutput {
                rotor_speed: o.rotor_speed,
                throttle: o.throttle,
                u: o.u,
                wrench: o.wrench,
                unallocated: o.status.unallocated,
                allocation_status: o.status.allocation.code(),
                iterations: o.status.iterations,
                saturated: u8::from(o.status.saturated),
                limited: u8::from(o.status.limited),
                input_fault: u8::from(o.status.input_fault),
                reserved: 0,
            }
        }

        fn c_allocation(a: &Allocation) -> CAllocation {
            CAllocation {
                u: a.u,
                rotor_speed: a.rotor_speed,
                achieved: a.achieved,
                unallocated: a.unallocated,
                status: a.status.code(),
                iterations: a.iterations,
            }
        }

        fn state_of(s: &CState) -> State {
            State {
                position: s.position,
                velocity: s.velocity,
                attitude: s.attitude,
                angular_velocity: s.angular_velocity,
            }
        }

        fn attitude_of(sp: &CAttitudeSetpoint) -> AttitudeSetpoint {
            AttitudeSetpoint { angles: sp.angles, thrust: sp.thrust }
        }

        fn setpoint_of(sp: &CSetpoint) -> Setpoint {
            Setpoint {
                position: sp.position,
                velocity: sp.velocity,
                acceleration: sp.acceleration,
                yaw: sp.yaw,
                yaw_rate: sp.yaw_rate,
            }
        }

        /// The shared body of the step entry points: checks the pointers, flies `fly` (with the
        /// fallback inputs for missing ones) and writes the output.
        ///
        /// # Safety
        /// `storage` null or valid for reads and writes of `CONTROLLER_SIZE` bytes and not accessed
        /// elsewhere during the call; `state` and `setpoint` null or valid for reads, `output` null
        /// or valid for writes.
        unsafe fn step_through(
            storage: *mut CController,
            state: *const CState,
            setpoint: *const CSetpoint,
            extra_missing: bool,
            output: *mut COutput,
            fly: impl FnOnce(&mut Controller, &State, &Setpoint) -> Output,
        ) -> i32 {
            // SAFETY: forwarded from the caller.
            unsafe {
                command_through(storage, state, setpoint, setpoint_of, NO_SETPOINT, extra_missing, output, fly)
            }
        }

        /// [`step_through`] for any command type `C` (read from `T` by `convert`, `missing`
        /// for a null pointer).
        ///
        /// # Safety
        /// As for [`step_through`].
        #[allow(clippy::too_many_arguments)]
        unsafe fn command_through<T, C>(
            storage: *mut CController,
            state: *const CState,
            setpoint: *const T,
            convert: fn(&T) -> C,
            missing: C,
            extra_missing: bool,
            output: *mut COutput,
            fly: impl FnOnce(&mut Controller, &State, &C) -> Output,
        ) -> i32 {
            // SAFETY: forwarded from the caller.
            let Some(out) = (unsafe { output.as_mut() }) else {
                return ERROR_NULL_POINTER;
            };
            // SAFETY: forwarded from the caller.
            let c = match unsafe { controller(storage) } {
                Ok(c) => c,
                Err(code) => {
                    *out = STOPPED;
                    return code;
                }
            };
            // SAFETY: forwarded from the caller.
            let (s, sp) = unsafe { (state.as_ref(), setpoint.as_ref()) };
            let state = s.map_or(NO_STATE, state_of);
            let setpoint = match sp {
                Some(sp) if !extra_missing => convert(sp),
                _ => missing,
            };
            let o = fly(c, &state, &setpoint);
            *out = c_output(&o);
            if s.is_none() || sp.is_none() || extra_missing {
                ERROR_NULL_POINTER
            } else if o.status.input_fault {
                INPUT_FAULT
            } else {
                OK
            }
        }

        /// Initialises (or re-initialises) the controller in `storage` (`_init`).
        ///
        /// # Safety
        /// `storage` is null or valid for writes of `CONTROLLER_SIZE` bytes.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn #init(storage: *mut CController) -> i32 {
            if storage.is_null() {
                return ERROR_NULL_POINTER;
            }
            if !storage.is_aligned() {
                return ERROR_MISALIGNED;
            }
            let slot = Slot { controller: Controller::new(), magic: MAGIC };
            // SAFETY: non-null and aligned; the caller guarantees the size (checked against
            // the slot at compile time).
            unsafe { storage.cast::<Slot>().write(slot) }
            OK
        }

        /// Empties the integrators, keeps the failure mask (`_reset`).
        ///
        /// # Safety
        /// `storage` null or valid for reads and writes of `CONTROLLER_SIZE` bytes and not accessed
        /// elsewhere during the call.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn #reset(storage: *mut CController) -> i32 {
            // SAFETY: forwarded from the caller.
            match unsafe { controller(storage) } {
                Ok(c) => {
                    c.reset();
                    OK
                }
                Err(code) => code,
            }
        }

        /// Rotors to treat as stopped: bit `i` = rotor `i + 1` (`_set_failed_rotors`).
        ///
        /// # Safety
        /// `storage` null or valid for reads and writes of `CONTROLLER_SIZE` bytes and not accessed
        /// elsewhere during the call.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn #set_failed(storage: *mut CController, mask: u32) -> i32 {
            // SAFETY: forwarded from the caller.
            match unsafe { controller(storage) } {
                Ok(c) => {
                    c.set_failed_rotors(mask);
                    OK
                }
                Err(code) => code,
            }
        }

        /// The failure mask in force, into `mask` (`_failed_rotors`).
        ///
        /// # Safety
        /// `storage` null or valid for reads and writes of `CONTROLLER_SIZE` bytes and not accessed
        /// elsewhere during the call; `mask` null or valid for writes.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn #failed(storage: *mut CController, mask: *mut u32) -> i32 {
            // SAFETY: forwarded from the caller.
            let Some(mask) = (unsafe { mask.as_mut() }) else {
                return ERROR_NULL_POINTER;
            };
            // SAFETY: forwarded from the caller.
            match unsafe { controller(storage) } {
                Ok(c) => {
                    *mask = c.failed_rotors();
                    OK
                }
                Err(code) => code,
            }
        }

        /// One control period (`_step`). A null `state` or `setpoint` flies the fallback
        /// (hover thrust; level at the current heading when the state is known) and returns
        /// `ERROR_NULL_POINTER`; unusable storage writes every rotor stopped.
        ///
        /// # Safety
        /// `storage` null or valid for reads and writes of `CONTROLLER_SIZE` bytes and not accessed
        /// elsewhere during the call; `state` and `setpoint` null or valid for reads, `output` null
        /// or valid for writes.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn #step(
            storage: *mut CController,
            state: *const CState,
            setpoint: *const CSetpoint,
            output: *mut COutput,
        ) -> i32 {
            // SAFETY: forwarded from the caller.
            unsafe {
                step_through(storage, state, setpoint, false, output, |c, s, sp| c.step(s, sp))
            }
        }

        /// One control period holding an attitude and a collective thrust instead of a position
        /// (`_step_attitude`; see `Controller::step_attitude`): position and velocity are not
        /// read.
        ///
        /// # Safety
        /// As for the step, with `setpoint` an attitude setpoint.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn #step_attitude(
            storage: *mut CController,
            state: *const CState,
            setpoint: *const CAttitudeSetpoint,
            output: *mut COutput,
        ) -> i32 {
            // SAFETY: forwarded from the caller.
            unsafe {
                command_through(storage, state, setpoint, attitude_of, NO_ATTITUDE, false, output, |c, s, sp| {
                    c.step_attitude(s, sp)
                })
            }
        }

        /// `_step` with the jerk feedforward given, m/s^3 world NED (`_step_with_jerk`).
        ///
        /// # Safety
        /// As for the step; `jerk` null or valid for reading 3 floats.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn #step_jerk(
            storage: *mut CController,
            state: *const CState,
            setpoint: *const CSetpoint,
            jerk: *const [f32; 3],
            output: *mut COutput,
        ) -> i32 {
            // SAFETY: forwarded from the caller.
            let jerk = unsafe { jerk.as_ref() };
            let j = jerk.copied().unwrap_or([f32::NAN; 3]);
            // SAFETY: forwarded from the caller.
            unsafe {
                step_through(storage, state, setpoint, jerk.is_none(), output, |c, s, sp| {
                    c.step_with_jerk(s, sp, &j)
                })
            }
        }

        /// `_step` for firmware that measures rotor speeds, rad/s (`_step_with_rotor_speeds`).
        ///
        /// # Safety
        /// As for the step; `rotor_speed` null or valid for reading `ROTOR_COUNT` floats.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn #step_speeds(
            storage: *mut CController,
            state: *const CState,
            setpoint: *const CSetpoint,
            rotor_speed: *const [f32; ROTOR_COUNT],
            output: *mut COutput,
        ) -> i32 {
            // SAFETY: forwarded from the caller.
            let speeds = unsafe { rotor_speed.as_ref() };
            let w = speeds.copied().unwrap_or([f32::NAN; ROTOR_COUNT]);
            // SAFETY: forwarded from the caller.
            unsafe {
                step_through(storage, state, setpoint, speeds.is_none(), output, |c, s, sp| {
                    c.step_with_rotor_speeds(s, sp, &w)
                })
            }
        }

        /// Every rotor free: the cold start (`_active_set_init`).
        ///
        /// # Safety
        /// `warm` null or valid for writes.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn #active_init(warm: *mut CActiveSet) -> i32 {
            // SAFETY: forwarded from the caller.
            match unsafe { warm.as_mut() } {
                Some(w) => {
                    *w = CActiveSet {
                        state: [0; ROTOR_COUNT],
                        unconstrained: [f32::NAN; ROTOR_COUNT],
                    };
                    OK
                }
                None => ERROR_NULL_POINTER,
            }
        }

        fn allocation_code(a: &Allocation, missing: bool) -> i32 {
            if missing {
                ERROR_NULL_POINTER
            } else if a.status == AllocationStatus::InvalidDemand {
                INPUT_FAULT
            } else {
                OK
            }
        }

        /// The allocator alone, from a cold start (`_allocate`). A null `wrench` allocates the
        /// fallback (the preferred command within the bounds).
        ///
        /// # Safety
        /// `wrench` null or valid for reading 6 floats; `allocation` null or valid for writes.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn #allocate(
            wrench: *const [f32; 6],
            failed_mask: u32,
            allocation: *mut CAllocation,
        ) -> i32 {
            // SAFETY: forwarded from the caller.
            let (w, out) = unsafe { (wrench.as_ref(), allocation.as_mut()) };
            let Some(out) = out else {
                return ERROR_NULL_POINTER;
            };
            let a = #krate::allocate(&w.copied().unwrap_or([f32::NAN; 6]), failed_mask);
            *out = c_allocation(&a);
            allocation_code(&a, w.is_none())
        }

        /// The allocator warm-started from (and updating) `warm` (`_allocate_warm`). A null
        /// `warm` allocates from a cold start; a null `wrench` allocates the fallback.
        ///
        /// # Safety
        /// `wrench` null or valid for reading 6 floats; `warm` null or valid for reads and
        /// writes; `allocation` null or valid for writes.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn #allocate_warm(
            wrench: *const [f32; 6],
            failed_mask: u32,
            warm: *mut CActiveSet,
            allocation: *mut CAllocation,
        ) -> i32 {
            // SAFETY: forwarded from the caller.
            let (w, warm, out) = unsafe { (wrench.as_ref(), warm.as_mut(), allocation.as_mut()) };
            let Some(out) = out else {
                return ERROR_NULL_POINTER;
            };
            let mut active = ActiveSet::new();
            if let Some(c) = &warm {
                for (s, code) in active.state.iter_mut().zip(c.state) {
                    *s = BoundState::from_code(code);
                }
                active.unconstrained = c.unconstrained;
            }
            let demand = w.copied().unwrap_or([f32::NAN; 6]);
            let a = #krate::allocate_warm(&demand, failed_mask, &mut active);
            let missing = w.is_none() || warm.is_none();
            if let Some(c) = warm {
                for (code, s) in c.state.iter_mut().zip(active.state) {
                    *code = s.code();
                }
                c.unconstrained = active.unconstrained;
            }
            *out = c_allocation(&a);
            allocation_code(&a, missing)
        }

        /// What this library was generated from (`_build_info`): the spec's hash and the
        /// versions, to compare with the header's macros at start-up.
        ///
        /// # Safety
        /// `info` null or valid for writes.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn #build_info(info: *mut CBuildInfo) -> i32 {
            // SAFETY: forwarded from the caller.
            let Some(info) = (unsafe { info.as_mut() }) else {
                return ERROR_NULL_POINTER;
            };
            *info = CBuildInfo {
                spec_sha256: SPEC_SHA256.as_ptr().cast(),
                rotorgen_version: ROTORGEN_VERSION.as_ptr().cast(),
                runtime_version: RUNTIME_VERSION.as_ptr().cast(),
                rotor_count: ROTOR_COUNT as u32,
            };
            OK
        }

        #estimator_abi

        /// On a bare-metal target the library brings its own handler; no path reaches it (the
        /// controller has no panicking paths: `scripts/m4-check.sh` links it with a handler
        /// that does not exist).
        #[cfg(all(target_os = "none", not(test)))]
        #[panic_handler]
        fn panic(_: &core::panic::PanicInfo) -> ! {
            loop {}
        }
    }
}

/// The estimator's half of `ffi/src/lib.rs`: storage, the fix and status structs, and the
/// `_estimator_*` entry points.
fn estimator_abi(f: &Facts) -> TokenStream {
    let krate = format_ident!("{}", f.name);
    let size = f.estimator_size.emit();
    let align = f.estimator_align.max(8).emit();
    let align_lit = proc_macro2::Literal::usize_unsuffixed(f.estimator_align.max(8));
    let magic = proc_macro2::Literal::u32_suffixed(storage_magic(f) ^ 0x4553_5400);
    let fname = |s: &str| format_ident!("{}_estimator_{}", f.name, s);
    let (init, reset, imu, mag, position, baro, state, status) = (
        fname("init"),
        fname("reset"),
        fname("update_imu"),
        fname("update_mag"),
        fname("update_position"),
        fname("update_baro"),
        fname("state"),
        fname("status"),
    );
    quote! {
        /// Bytes of caller-owned storage an estimator needs (`_ESTIMATOR_SIZE`).
        pub const ESTIMATOR_SIZE: usize = #size;
        /// Alignment of that storage (`_ESTIMATOR_ALIGN`).
        pub const ESTIMATOR_ALIGN: usize = #align;

        /// What `_estimator_init` writes after the estimator.
        const ESTIMATOR_MAGIC: u32 = #magic;

        /// The layout of estimator storage: the estimator, then its initialisation word.
        #[repr(C)]
        struct EstimatorSlot {
            estimator: #krate::Estimator,
            magic: u32,
        }

        const _: () = assert!(core::mem::size_of::<EstimatorSlot>() <= ESTIMATOR_SIZE);
        const _: () = assert!(core::mem::align_of::<EstimatorSlot>() <= ESTIMATOR_ALIGN);

        /// Caller-owned estimator storage (`_estimator_t`).
        #[repr(C, align(#align_lit))]
        pub struct CEstimator {
            opaque: [u8; ESTIMATOR_SIZE],
        }

        /// `_position_fix_t`: a fix from the position source.
        #[repr(C)]
        #[derive(Debug, Clone, Copy)]
        pub struct CPositionFix {
            /// World NED, m.
            pub position: [f32; 3],
            /// World NED, m/s (read when `has_velocity` is not 0).
            pub velocity: [f32; 3],
            /// Quaternion `[w, x, y, z]`, body FRD to world NED (read when `has_attitude` is
            /// not 0).
            pub attitude: [f32; 4],
            /// How long ago the fix was taken, s.
            pub age_s: f32,
            /// The fix carries a velocity.
            pub has_velocity: u8,
            /// The fix carries an attitude.
            pub has_attitude: u8,
            /// Padding.
            pub reserved: [u8; 2],
        }

        /// `_estimator_status_t` (see `EstimatorStatus`).
        #[repr(C)]
        #[derive(Debug, Clone, Copy)]
        pub struct CEstimatorStatus {
            /// `EstimatorStatus::flags`: bit 0 aligned, 1 bias converged, 2 heading aided, 3
            /// attitude aided, 4 position aided, 5 dead reckoning.
            pub flags: u32,
            /// Time since the last accepted fix, s.
            pub dead_reckoning_s: f32,
            /// Fixes accepted.
            pub accepted_fixes: u32,
            /// Fixes rejected by the gate or for their age.
            pub gated_fixes: u32,
            /// Samples rejected as not finite or unusable.
            pub rejected_samples: u32,
            /// Filters started again.
            pub resets: u32,
        }

        /// The estimator in `storage`, or the status code that says why there is none.
        ///
        /// # Safety
        /// `storage` is null or valid for reads and writes of `ESTIMATOR_SIZE` bytes, not
        /// accessed elsewhere during the call.
        unsafe fn estimator<'a>(storage: *mut CEstimator) -> Result<&'a mut #krate::Estimator, i32> {
            if storage.is_null() {
                return Err(ERROR_NULL_POINTER);
            }
            if !storage.is_aligned() {
                return Err(ERROR_MISALIGNED);
            }
            let slot = storage.cast::<EstimatorSlot>();
            // SAFETY: non-null, aligned and valid for reads of the slot (the caller's
            // guarantee, sizes checked at compile time); any bytes are a valid u32.
            let magic = unsafe { core::ptr::addr_of!((*slot).magic).read() };
            if magic != ESTIMATOR_MAGIC {
                return Err(ERROR_NOT_INITIALISED);
            }
            // SAFETY: the magic word says `_estimator_init` wrote an estimator here.
            Ok(unsafe { &mut (*slot).estimator })
        }

        /// Three floats from a pointer that may be null.
        ///
        /// # Safety
        /// `v` null or valid for reads of three floats.
        unsafe fn vec3(v: *const f32) -> Option<[f32; 3]> {
            if v.is_null() {
                return None;
            }
            // SAFETY: non-null and valid for three floats (the caller's guarantee).
            Some(unsafe { [v.read(), v.add(1).read(), v.add(2).read()] })
        }

        /// `OK` for a used sample, else `INPUT_FAULT` when `finite` is false and `REJECTED`
        /// when it is true.
        fn sample_code(used: bool, finite: bool) -> i32 {
            match (used, finite) {
                (true, _) => OK,
                (false, false) => INPUT_FAULT,
                (false, true) => REJECTED,
            }
        }

        /// Initialises (or re-initialises) the estimator in `storage` (`_estimator_init`).
        ///
        /// # Safety
        /// `storage` is null or valid for writes of `ESTIMATOR_SIZE` bytes.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn #init(storage: *mut CEstimator) -> i32 {
            if storage.is_null() {
                return ERROR_NULL_POINTER;
            }
            if !storage.is_aligned() {
                return ERROR_MISALIGNED;
            }
            let slot = EstimatorSlot { estimator: #krate::Estimator::new(), magic: ESTIMATOR_MAGIC };
            // SAFETY: non-null and aligned; the caller guarantees the size (checked against
            // the slot at compile time).
            unsafe { storage.cast::<EstimatorSlot>().write(slot) }
            OK
        }

        /// Starts the estimator again: not aligned, at the origin (`_estimator_reset`).
        ///
        /// # Safety
        /// As `_estimator_init`, and storage not accessed elsewhere during the call.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn #reset(storage: *mut CEstimator) -> i32 {
            // SAFETY: forwarded from the caller.
            match unsafe { estimator(storage) } {
                Ok(e) => {
                    e.reset();
                    OK
                }
                Err(code) => code,
            }
        }

        /// One IMU sample: gyro (rad/s) and specific force (m/s^2), body FRD, over `dt` s
        /// (`_estimator_update_imu`).
        ///
        /// # Safety
        /// `storage` as for `_estimator_reset`; `gyro` and `accel` null or valid for reads of
        /// three floats.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn #imu(storage: *mut CEstimator, gyro: *const f32, accel: *const f32, dt: f32) -> i32 {
            // SAFETY: forwarded from the caller.
            let e = match unsafe { estimator(storage) } {
                Ok(e) => e,
                Err(code) => return code,
            };
            // SAFETY: forwarded from the caller.
            let (Some(gyro), Some(accel)) = (unsafe { vec3(gyro) }, unsafe { vec3(accel) }) else {
                return ERROR_NULL_POINTER;
            };
            sample_code(e.update_imu(&gyro, &accel, dt), false)
        }

        /// One magnetometer sample, body FRD, any unit (`_estimator_update_mag`).
        ///
        /// # Safety
        /// `storage` as for `_estimator_reset`; `field` null or valid for reads of three floats.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn #mag(storage: *mut CEstimator, field: *const f32) -> i32 {
            // SAFETY: forwarded from the caller.
            let e = match unsafe { estimator(storage) } {
                Ok(e) => e,
                Err(code) => return code,
            };
            // SAFETY: forwarded from the caller.
            let Some(field) = (unsafe { vec3(field) }) else {
                return ERROR_NULL_POINTER;
            };
            sample_code(e.update_mag(&field), field.iter().all(|x| x.is_finite()))
        }

        /// A fix from the position source (`_estimator_update_position`).
        ///
        /// # Safety
        /// `storage` as for `_estimator_reset`; `fix` null or valid for reads.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn #position(storage: *mut CEstimator, fix: *const CPositionFix) -> i32 {
            // SAFETY: forwarded from the caller.
            let e = match unsafe { estimator(storage) } {
                Ok(e) => e,
                Err(code) => return code,
            };
            // SAFETY: forwarded from the caller.
            let Some(fix) = (unsafe { fix.as_ref() }) else {
                return ERROR_NULL_POINTER;
            };
            let fix = #krate::PositionFix {
                position: fix.position,
                velocity: (fix.has_velocity != 0).then_some(fix.velocity),
                attitude: (fix.has_attitude != 0).then_some(fix.attitude),
                age_s: fix.age_s,
            };
            match e.update_position(&fix) {
                #krate::FixOutcome::Accepted => OK,
                #krate::FixOutcome::Invalid => INPUT_FAULT,
                #krate::FixOutcome::Gated | #krate::FixOutcome::TooOld => REJECTED,
            }
        }

        /// A barometric height, m above any fixed datum, up positive (`_estimator_update_baro`).
        ///
        /// # Safety
        /// `storage` as for `_estimator_reset`.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn #baro(storage: *mut CEstimator, height_m: f32) -> i32 {
            // SAFETY: forwarded from the caller.
            match unsafe { estimator(storage) } {
                Ok(e) => sample_code(e.update_baro(height_m), height_m.is_finite()),
                Err(code) => code,
            }
        }

        /// The estimate, as the `_state_t` `_step` takes (`_estimator_state`). With no usable
        /// estimator the state written is all NaN, which `_step` flies as an input fault.
        ///
        /// # Safety
        /// `storage` as for `_estimator_reset`; `state` null or valid for writes.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn #state(storage: *mut CEstimator, state: *mut CState) -> i32 {
            // SAFETY: forwarded from the caller.
            let Some(out) = (unsafe { state.as_mut() }) else {
                return ERROR_NULL_POINTER;
            };
            // SAFETY: forwarded from the caller.
            match unsafe { estimator(storage) } {
                Ok(e) => {
                    let s = e.state();
                    *out = CState {
                        position: s.position,
                        velocity: s.velocity,
                        attitude: s.attitude,
                        angular_velocity: s.angular_velocity,
                    };
                    OK
                }
                Err(code) => {
                    *out = CState {
                        position: NO_STATE.position,
                        velocity: NO_STATE.velocity,
                        attitude: NO_STATE.attitude,
                        angular_velocity: NO_STATE.angular_velocity,
                    };
                    code
                }
            }
        }

        /// What the estimate rests on (`_estimator_status`); all zero with no usable estimator.
        ///
        /// # Safety
        /// `storage` as for `_estimator_reset`; `status` null or valid for writes.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn #status(storage: *mut CEstimator, status: *mut CEstimatorStatus) -> i32 {
            // SAFETY: forwarded from the caller.
            let Some(out) = (unsafe { status.as_mut() }) else {
                return ERROR_NULL_POINTER;
            };
            // SAFETY: forwarded from the caller.
            let (code, s) = match unsafe { estimator(storage) } {
                Ok(e) => (OK, e.status()),
                Err(code) => (code, #krate::EstimatorStatus::default()),
            };
            *out = CEstimatorStatus {
                flags: s.flags(),
                dead_reckoning_s: s.dead_reckoning_s,
                accepted_fixes: s.accepted_fixes,
                gated_fixes: s.gated_fixes,
                rejected_samples: s.rejected_samples,
                resets: s.resets,
            };
            code
        }
    }
}

/// The tokens of `ffi/tests/c_abi.rs`.
pub fn c_abi_test(f: &Facts) -> TokenStream {
    let krate = format_ident!("{}", f.name);
    let ffi = format_ident!("{}_ffi", f.name);
    let (init, step) = (
        format_ident!("{}_init", f.name),
        format_ident!("{}_step", f.name),
    );
    let lib = format!("lib{}_ffi.a", f.name);
    let steps = C_TEST_STEPS;
    quote! {
        //! Compiles `tests/c_abi.c` against `include/` and this crate's static library as C99,
        //! C11, C++11 and C++17, runs each, and compares every line it prints with the same
        //! sequence run through the Rust API (and, for what a call cannot use, with what the
        //! header documents): bit for bit.

        use std::path::{Path, PathBuf};
        use std::process::Command;

        use #krate::{Allocation, BoundState, Controller, Output, ROTOR_COUNT, Setpoint, State};

        struct Noise(u32);

        impl Noise {
            fn next(&mut self) -> f32 {
                self.0 = self.0.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                ((self.0 >> 8) as i32 - (1 << 23)) as f32 / (1u32 << 23) as f32
            }

            fn state(&mut self) -> State {
                let mut position = [0.0f32; 3];
                for p in position.iter_mut() {
                    *p = self.next() * 0.2;
                }
                position[2] -= 1.0;
                let mut velocity = [0.0f32; 3];
                for v in velocity.iter_mut() {
                    *v = self.next() * 0.5;
                }
                let mut attitude = [1.0f32, 0.0, 0.0, 0.0];
                for q in attitude.iter_mut().skip(1) {
                    *q = self.next() * 0.05;
                }
                let mut angular_velocity = [0.0f32; 3];
                for w in angular_velocity.iter_mut() {
                    *w = self.next() * 0.5;
                }
                State { position, velocity, attitude, angular_velocity }
            }
        }

        const OK: u32 = 0;
        const NULL_POINTER: u32 = 1;
        const NOT_INITIALISED: u32 = 3;
        const INPUT_FAULT: u32 = 4;
        const REJECTED: u32 = 5;

        fn estimator_status_flags(out: &mut Lines, s: &#krate::EstimatorStatus) {
            out.word(s.flags());
        }

        const NO_SETPOINT: Setpoint = Setpoint {
            position: [f32::NAN; 3],
            velocity: [f32::NAN; 3],
            acceleration: [f32::NAN; 3],
            yaw: f32::NAN,
            yaw_rate: f32::NAN,
        };

        fn code(s: #krate::AllocationStatus) -> u32 {
            match s {
                #krate::AllocationStatus::Unconstrained => 0,
                #krate::AllocationStatus::Optimal => 1,
                #krate::AllocationStatus::IterationLimit => 2,
                #krate::AllocationStatus::InvalidDemand => 3,
            }
        }

        fn bound(s: BoundState) -> u32 {
            match s {
                BoundState::Free => 0,
                BoundState::Lower => 1,
                BoundState::Upper => 2,
                BoundState::Fixed => 3,
            }
        }

        /// What the C program prints, line by line.
        #[derive(Default)]
        struct Lines(Vec<String>);

        impl Lines {
            fn word(&mut self, w: u32) {
                self.0.push(format!("{w:08x}"));
            }

            fn floats(&mut self, v: &[f32]) {
                for x in v {
                    self.word(x.to_bits());
                }
            }

            fn output(&mut self, o: &Output) {
                self.floats(&o.rotor_speed);
                self.floats(&o.throttle);
                self.floats(&o.u);
                self.floats(&o.wrench);
                self.floats(&o.status.unallocated);
                self.word(code(o.status.allocation));
                self.word(o.status.iterations);
                self.word(
                    u32::from(o.status.saturated)
                        | u32::from(o.status.limited) << 1
                        | u32::from(o.status.input_fault) << 2,
                );
            }

            /// The documented output of a step that has no usable controller.
            fn stopped(&mut self) {
                self.floats(&[0.0; ROTOR_COUNT]);
                self.floats(&[0.0; ROTOR_COUNT]);
                self.floats(&[0.0; ROTOR_COUNT]);
                self.floats(&[0.0; 12]);
                self.word(3);
                self.word(0);
                self.word(1 << 2);
            }

            fn allocation(&mut self, a: &Allocation) {
                self.floats(&a.u);
                self.floats(&a.rotor_speed);
                self.floats(&a.achieved);
                self.floats(&a.unallocated);
                self.word(code(a.status));
                self.word(a.iterations);
            }
        }

        fn fault_code(o: &Output) -> u32 {
            if o.status.input_fault { INPUT_FAULT } else { OK }
        }

        /// The C program's sequence through the Rust API.
        fn rust_lines() -> Vec<String> {
            let mut out = Lines::default();
            let mut noise = Noise(0x2545_f491);
            let mut controller = Controller::new();
            let mut setpoint = Setpoint { position: [0.0, 0.0, -1.0], ..Setpoint::default() };
            let mut last_speed = [0.0f32; ROTOR_COUNT];
            out.word(OK);
            for k in 0..#steps {
                if k == #steps / 2 {
                    controller.set_failed_rotors(1);
                    out.word(OK);
                    out.word(OK);
                    out.word(controller.failed_rotors());
                    setpoint.position[0] = 5.0;
                    setpoint.yaw = 1.0;
                }
                if k == 3 * #steps / 4 {
                    controller.reset();
                    out.word(OK);
                }
                let state = noise.state();
                let o = match k % 3 {
                    0 => controller.step(&state, &setpoint),
                    1 => {
                        let jerk = [noise.next() * 2.0, noise.next() * 2.0, noise.next() * 2.0];
                        controller.step_with_jerk(&state, &setpoint, &jerk)
                    }
                    _ => {
                        let mut measured = [0.0f32; ROTOR_COUNT];
                        for (m, w) in measured.iter_mut().zip(&last_speed) {
                            *m = w + noise.next() * 10.0;
                        }
                        controller.step_with_rotor_speeds(&state, &setpoint, &measured)
                    }
                };
                out.word(fault_code(&o));
                out.output(&o);
                last_speed = o.rotor_speed;
            }
            for _ in 0..#steps / 4 {
                let state = noise.state();
                let angles = [noise.next() * 0.3, noise.next() * 0.3, noise.next() * 0.3];
                let thrust = 12.0 + noise.next() * 4.0;
                let o = controller.step_attitude(&state, &#krate::AttitudeSetpoint { angles, thrust });
                out.word(fault_code(&o));
                out.output(&o);
            }
            out.word(OK);
            let mut warm = #krate::ActiveSet::new();
            let mut wrench = [0.0f32; 6];
            for k in 0..#steps / 4 {
                for w in wrench.iter_mut() {
                    *w = noise.next() * 10.0;
                }
                wrench[2] -= 15.0;
                let mask = if k % 3 == 0 { 2 } else { 0 };
                let a = if k % 2 == 0 {
                    #krate::allocate(&wrench, mask)
                } else {
                    #krate::allocate_warm(&wrench, mask, &mut warm)
                };
                out.word(if a.status == #krate::AllocationStatus::InvalidDemand { INPUT_FAULT } else { OK });
                if k % 2 == 1 {
                    for s in warm.state {
                        out.word(bound(s));
                    }
                }
                out.allocation(&a);
            }

            // What each entry point does with what it cannot use, as the header says.
            let state = noise.state();
            for _ in 0..5 {
                out.word(NULL_POINTER); // init, reset, set_failed_rotors, failed_rotors, step
            }
            let no_state = State {
                position: [f32::NAN; 3],
                velocity: [f32::NAN; 3],
                attitude: [f32::NAN; 4],
                angular_velocity: [f32::NAN; 3],
            };
            out.word(NULL_POINTER);
            out.output(&controller.step(&no_state, &setpoint));
            out.word(NULL_POINTER);
            out.output(&controller.step(&state, &NO_SETPOINT));
            out.word(NULL_POINTER);
            out.output(&controller.step_with_jerk(&state, &NO_SETPOINT, &[f32::NAN; 3]));
            out.word(NULL_POINTER);
            out.output(&controller.step_with_rotor_speeds(&state, &NO_SETPOINT, &[f32::NAN; ROTOR_COUNT]));
            out.word(NULL_POINTER);
            out.output(&controller.step_attitude(
                &state,
                &#krate::AttitudeSetpoint { angles: [f32::NAN; 3], thrust: f32::NAN },
            ));
            out.word(NULL_POINTER);
            out.stopped();
            out.word(NOT_INITIALISED);
            out.stopped();
            let mut faulty = state;
            faulty.velocity = [f32::from_bits(u32::MAX); 3];
            let o = controller.step(&faulty, &setpoint);
            assert!(o.status.input_fault, "a NaN velocity is an input fault");
            out.word(INPUT_FAULT);
            out.output(&o);
            out.word(NULL_POINTER);
            out.allocation(&#krate::allocate(&[f32::NAN; 6], 0));
            out.word(NULL_POINTER);
            out.word(NULL_POINTER);
            out.allocation(&#krate::allocate(&wrench, 0));
            out.word(NULL_POINTER);
            out.word(NULL_POINTER);

            // The estimator's sequence.
            let mut e = #krate::Estimator::new();
            let sample = |used: bool, finite: bool| match (used, finite) {
                (true, _) => OK,
                (false, false) => INPUT_FAULT,
                (false, true) => REJECTED,
            };
            let estimator_status = |out: &mut Lines, s: &#krate::EstimatorStatus| {
                out.word(s.flags());
                out.word(s.dead_reckoning_s.to_bits());
                out.word(s.accepted_fixes);
                out.word(s.gated_fixes);
                out.word(s.rejected_samples);
                out.word(s.resets);
            };
            out.word(OK);
            let mut accel = [0.0f32; 3];
            for k in 0..#steps {
                let gyro = [noise.next() * 0.1, noise.next() * 0.1, noise.next() * 0.1];
                accel = [noise.next() * 0.2, noise.next() * 0.2, noise.next() * 0.2];
                accel[2] -= 9.8;
                out.word(sample(e.update_imu(&gyro, &accel, 0.001), false));
                if k % 10 == 0 {
                    let field = [0.5 + noise.next() * 0.01, noise.next() * 0.01, 0.8];
                    out.word(sample(e.update_mag(&field), true));
                }
                if k % 20 == 0 {
                    out.word(sample(e.update_baro(noise.next() * 0.3), true));
                }
                if k % 50 == 0 {
                    let position = [noise.next() * 0.5, noise.next() * 0.5, noise.next() * 0.5];
                    let velocity = [noise.next() * 0.1, noise.next() * 0.1, noise.next() * 0.1];
                    let attitude = [1.0, noise.next() * 0.01, noise.next() * 0.01, noise.next() * 0.01];
                    let fix = #krate::PositionFix {
                        position,
                        velocity: (k % 100 == 0).then_some(velocity),
                        attitude: (k % 150 == 0).then_some(attitude),
                        age_s: 0.01,
                    };
                    out.word(match e.update_position(&fix) {
                        #krate::FixOutcome::Accepted => OK,
                        #krate::FixOutcome::Invalid => INPUT_FAULT,
                        _ => REJECTED,
                    });
                    let s = e.state();
                    out.word(OK);
                    out.floats(&s.position);
                    out.floats(&s.velocity);
                    out.floats(&s.attitude);
                    out.floats(&s.angular_velocity);
                    out.word(OK);
                    estimator_status(&mut out, &e.status());
                }
            }
            let nan_gyro = [f32::from_bits(u32::MAX), 0.0, 0.0];
            assert!(!e.update_imu(&nan_gyro, &accel, 0.001), "a NaN gyro is rejected");
            out.word(INPUT_FAULT);
            out.word(NULL_POINTER); // update_imu without a gyro
            out.word(NULL_POINTER); // update_position without a fix
            out.word(NULL_POINTER); // state without an output
            out.word(NULL_POINTER); // status without storage: all zero
            out.word(0);
            out.word(NOT_INITIALISED);
            out.floats(&[f32::NAN; 3]);
            out.word(NULL_POINTER); // init without storage
            e.reset();
            out.word(OK);
            out.word(OK);
            estimator_status_flags(&mut out, &e.status());

            out.word(OK);
            out.word(ROTOR_COUNT as u32);
            for text in [
                #krate::SPEC_SHA256,
                #krate::ROTORGEN_VERSION,
                #krate::RUNTIME_VERSION,
                #krate::SPEC_SHA256,
            ] {
                out.0.push(format!("text {text}"));
            }
            out.0
        }

        /// Compiles and runs the C program with `compiler` in `standard`, returning its lines.
        fn c_lines(compiler: &str, standard: &str, cplusplus: bool, lib: &Path, out_dir: &Path) -> Vec<String> {
            let manifest = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
            let program = out_dir.join(format!("{}-c-abi-{standard}", env!("CARGO_PKG_NAME")));
            let mut cc = Command::new(compiler);
            cc.arg(format!("-std={standard}"))
                .args(["-O1", "-ffp-contract=off", "-Wall", "-Wextra", "-Werror", "-I"])
                .arg(manifest.join("include"));
            if cplusplus {
                cc.args(["-x", "c++"]);
            }
            cc.arg(manifest.join("tests/c_abi.c"));
            if cplusplus {
                cc.args(["-x", "none"]);
            }
            let status = cc
                .arg(lib)
                .args(["-lpthread", "-ldl", "-lm", "-o"])
                .arg(&program)
                .status()
                .expect("the system C/C++ compiler runs");
            assert!(status.success(), "{compiler} -std={standard} failed");
            let run = Command::new(&program).output().expect("the C program runs");
            assert!(run.status.success(), "the {standard} program failed");
            String::from_utf8_lossy(&run.stdout).lines().map(str::to_string).collect()
        }

        #[test]
        fn c_and_cpp_programs_through_the_header_and_static_library_match_the_rust_api_bit_for_bit() {
            let manifest = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
            // `cargo test` links tests against the rlib only; build the static library the C
            // program links, in a target directory of its own.
            let out_dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
            let target = out_dir.join("c-abi-target");
            let status = Command::new(env!("CARGO"))
                .args(["build", "-q", "--lib", "--manifest-path"])
                .arg(manifest.join("Cargo.toml"))
                .arg("--target-dir")
                .arg(&target)
                .status()
                .expect("cargo runs");
            assert!(status.success(), "building the static library failed");
            let lib = target.join("debug").join(#lib);
            assert!(lib.is_file(), "static library {} not built", lib.display());
            let cc = std::env::var("CC").unwrap_or_else(|_| "cc".to_string());
            let cxx = std::env::var("CXX").unwrap_or_else(|_| "c++".to_string());
            let rust = rust_lines();
            for (compiler, standard, cplusplus) in [
                (&cc, "c99", false),
                (&cc, "c11", false),
                (&cxx, "c++11", true),
                (&cxx, "c++17", true),
            ] {
                let c = c_lines(compiler, standard, cplusplus, &lib, &out_dir);
                assert_eq!(c.len(), rust.len(), "{standard}: line count");
                for (i, (c, r)) in c.iter().zip(&rust).enumerate() {
                    assert_eq!(c, r, "{standard}, line {i}: C {c}, Rust {r}");
                }
            }
        }

        #[test]
        fn misaligned_storage_is_refused_without_being_touched() {
            use #ffi::{CController, COutput, CONTROLLER_ALIGN, CONTROLLER_SIZE, ERROR_MISALIGNED};
            #[repr(C, align(64))]
            struct Buffer([u8; CONTROLLER_SIZE + 64]);
            let mut buffer = Buffer([0xa5; CONTROLLER_SIZE + 64]);
            const { assert!(CONTROLLER_ALIGN > 1 && CONTROLLER_ALIGN <= 64) };
            let storage = buffer.0.as_mut_ptr().wrapping_add(1).cast::<CController>();
            // SAFETY: the pointer is valid for CONTROLLER_SIZE bytes; only its alignment is
            // wrong, which is what the entry points must refuse before touching it.
            let (init, step) = unsafe {
                let mut out = std::mem::MaybeUninit::<COutput>::zeroed().assume_init();
                let init = #ffi::#init(storage);
                let step = #ffi::#step(storage, std::ptr::null(), std::ptr::null(), &mut out);
                assert_eq!(out.input_fault, 1);
                assert!(out.throttle.iter().all(|t| *t == 0.0));
                (init, step)
            };
            assert_eq!((init, step), (ERROR_MISALIGNED, ERROR_MISALIGNED));
            assert!(buffer.0.iter().all(|b| *b == 0xa5), "misaligned storage was written");
        }
    }
}
