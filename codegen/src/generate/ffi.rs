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

/// The tokens of `ffi/src/lib.rs`.
pub fn lib_rs(f: &Facts) -> TokenStream {
    let krate = format_ident!("{}", f.name);
    let size = f.controller_size.emit();
    let align = storage_align(f).emit();
    let align_lit = proc_macro2::Literal::usize_unsuffixed(storage_align(f));
    let fname = |s: &str| format_ident!("{}_{}", f.name, s);
    let (init, reset, failed, step, allocate) = (
        fname("init"),
        fname("reset"),
        fname("set_failed_rotors"),
        fname("step"),
        fname("allocate"),
    );
    let doc = format!(
        " C ABI of the `{name}` controller: the entry points and structs of\n \
         `include/{name}.h`. Build it as a static library (`cargo build -p {name}_ffi`) and link\n \
         it into C or C++ firmware.",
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

        use #krate::{AllocationStatus, Controller, ROTOR_COUNT, Setpoint, State};

        /// Bytes of caller-owned storage a controller needs (`_CONTROLLER_SIZE` in the header).
        pub const CONTROLLER_SIZE: usize = #size;
        /// Alignment of that storage (`_CONTROLLER_ALIGN`).
        pub const CONTROLLER_ALIGN: usize = #align;

        // The header's size and alignment hold for the target being built, or it does not build.
        const _: () = assert!(core::mem::size_of::<Controller>() <= CONTROLLER_SIZE);
        const _: () = assert!(core::mem::align_of::<Controller>() <= CONTROLLER_ALIGN);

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
            /// A non-finite input.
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

        /// The header's code for an allocation status.
        pub fn status_code(s: AllocationStatus) -> u32 {
            match s {
                AllocationStatus::Unconstrained => 0,
                AllocationStatus::Optimal => 1,
                AllocationStatus::IterationLimit => 2,
                AllocationStatus::InvalidDemand => 3,
            }
        }

        /// The controller in `storage`, if it is not null.
        ///
        /// # Safety
        /// `storage` is null or points to storage initialised by the `_init` entry point and
        /// not accessed elsewhere during the call.
        unsafe fn controller<'a>(storage: *mut CController) -> Option<&'a mut Controller> {
            // SAFETY: the caller guarantees initialised, exclusive storage; size and alignment
            // are checked at compile time above.
            unsafe { storage.cast::<Controller>().as_mut() }
        }

        /// Initialises the controller in `storage` (`_init`).
        ///
        /// # Safety
        /// `storage` is null or valid for writes of `CONTROLLER_SIZE` bytes aligned to
        /// `CONTROLLER_ALIGN`.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn #init(storage: *mut CController) {
            if storage.is_null() {
                return;
            }
            // SAFETY: non-null, and the caller guarantees size and alignment (checked against
            // the controller at compile time).
            unsafe { storage.cast::<Controller>().write(Controller::new()) }
        }

        /// Empties the integrators, keeps the failure mask (`_reset`).
        ///
        /// # Safety
        /// As for [`controller`].
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn #reset(storage: *mut CController) {
            // SAFETY: forwarded from the caller.
            if let Some(c) = unsafe { controller(storage) } {
                c.reset();
            }
        }

        /// Rotors to treat as stopped: bit `i` = rotor `i + 1` (`_set_failed_rotors`).
        ///
        /// # Safety
        /// As for [`controller`].
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn #failed(storage: *mut CController, mask: u32) {
            // SAFETY: forwarded from the caller.
            if let Some(c) = unsafe { controller(storage) } {
                c.set_failed_rotors(mask);
            }
        }

        /// One control period (`_step`).
        ///
        /// # Safety
        /// As for [`controller`]; `state` and `setpoint` null or valid for reads, `output` null
        /// or valid for writes.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn #step(
            storage: *mut CController,
            state: *const CState,
            setpoint: *const CSetpoint,
            output: *mut COutput,
        ) {
            // SAFETY: forwarded from the caller.
            let pointers = unsafe {
                (controller(storage), state.as_ref(), setpoint.as_ref(), output.as_mut())
            };
            let (Some(c), Some(s), Some(sp), Some(out)) = pointers else {
                return;
            };
            let state = State {
                position: s.position,
                velocity: s.velocity,
                attitude: s.attitude,
                angular_velocity: s.angular_velocity,
            };
            let setpoint = Setpoint {
                position: sp.position,
                velocity: sp.velocity,
                acceleration: sp.acceleration,
                yaw: sp.yaw,
                yaw_rate: sp.yaw_rate,
            };
            let o = c.step(&state, &setpoint);
            *out = COutput {
                rotor_speed: o.rotor_speed,
                throttle: o.throttle,
                u: o.u,
                wrench: o.wrench,
                unallocated: o.status.unallocated,
                allocation_status: status_code(o.status.allocation),
                iterations: o.status.iterations,
                saturated: u8::from(o.status.saturated),
                limited: u8::from(o.status.limited),
                input_fault: u8::from(o.status.input_fault),
                reserved: 0,
            };
        }

        /// The allocator alone (`_allocate`).
        ///
        /// # Safety
        /// `wrench` null or valid for reading 6 floats; `allocation` null or valid for writes.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn #allocate(
            wrench: *const [f32; 6],
            failed_mask: u32,
            allocation: *mut CAllocation,
        ) {
            // SAFETY: forwarded from the caller.
            let pointers = unsafe { (wrench.as_ref(), allocation.as_mut()) };
            let (Some(w), Some(out)) = pointers else {
                return;
            };
            let a = #krate::allocate(w, failed_mask);
            *out = CAllocation {
                u: a.u,
                rotor_speed: a.rotor_speed,
                achieved: a.achieved,
                unallocated: a.unallocated,
                status: status_code(a.status),
                iterations: a.iterations,
            };
        }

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

/// The tokens of `ffi/tests/c_abi.rs`.
pub fn c_abi_test(f: &Facts) -> TokenStream {
    let krate = format_ident!("{}", f.name);
    let lib = format!("lib{}_ffi.a", f.name);
    let steps = C_TEST_STEPS;
    quote! {
        //! Compiles `tests/c_abi.c` with the system C compiler against `include/` and this
        //! crate's static library, runs it, and compares every output word with the same
        //! sequence run through the Rust API: bit for bit.

        use std::path::PathBuf;
        use std::process::Command;

        use #krate::{Controller, ROTOR_COUNT, Setpoint, State};

        struct Noise(u32);

        impl Noise {
            fn next(&mut self) -> f32 {
                self.0 = self.0.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                ((self.0 >> 8) as i32 - (1 << 23)) as f32 / (1u32 << 23) as f32
            }
        }

        fn code(s: #krate::AllocationStatus) -> u32 {
            match s {
                #krate::AllocationStatus::Unconstrained => 0,
                #krate::AllocationStatus::Optimal => 1,
                #krate::AllocationStatus::IterationLimit => 2,
                #krate::AllocationStatus::InvalidDemand => 3,
            }
        }

        /// The C program's sequence through the Rust API.
        fn rust_words() -> Vec<u32> {
            let mut words = Vec::new();
            let mut noise = Noise(0x2545_f491);
            let mut controller = Controller::new();
            let mut setpoint = Setpoint { position: [0.0, 0.0, -1.0], ..Setpoint::default() };
            for k in 0..#steps {
                if k == #steps / 2 {
                    controller.set_failed_rotors(1);
                    setpoint.position[0] = 5.0;
                    setpoint.yaw = 1.0;
                }
                if k == 3 * #steps / 4 {
                    controller.reset();
                }
                let mut position = [0.0f32; 3];
                for p in position.iter_mut() {
                    *p = noise.next() * 0.2;
                }
                position[2] -= 1.0;
                let mut velocity = [0.0f32; 3];
                for v in velocity.iter_mut() {
                    *v = noise.next() * 0.5;
                }
                let mut attitude = [1.0f32, 0.0, 0.0, 0.0];
                for q in attitude.iter_mut().skip(1) {
                    *q = noise.next() * 0.05;
                }
                let mut angular_velocity = [0.0f32; 3];
                for w in angular_velocity.iter_mut() {
                    *w = noise.next() * 0.5;
                }
                let state = State { position, velocity, attitude, angular_velocity };
                let o = controller.step(&state, &setpoint);
                words.extend(o.rotor_speed.iter().map(|x| x.to_bits()));
                words.extend(o.throttle.iter().map(|x| x.to_bits()));
                words.extend(o.status.unallocated.iter().map(|x| x.to_bits()));
                words.push(code(o.status.allocation));
                words.push(o.status.iterations);
                words.push(
                    u32::from(o.status.saturated)
                        | u32::from(o.status.limited) << 1
                        | u32::from(o.status.input_fault) << 2,
                );
            }
            for k in 0..#steps / 4 {
                let mut wrench = [0.0f32; 6];
                for w in wrench.iter_mut() {
                    *w = noise.next() * 10.0;
                }
                wrench[2] -= 15.0;
                let mask = if k % 3 == 0 { 2 } else { 0 };
                let a = #krate::allocate(&wrench, mask);
                words.extend(a.u.iter().map(|x| x.to_bits()));
                words.extend(a.achieved.iter().map(|x| x.to_bits()));
                words.push(code(a.status));
                words.push(a.iterations);
            }
            assert_eq!(
                words.len(),
                #steps * (2 * ROTOR_COUNT + 9) + #steps / 4 * (ROTOR_COUNT + 8)
            );
            words
        }

        #[test]
        fn a_c_program_through_the_header_and_static_library_matches_the_rust_api_bit_for_bit() {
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
            let program = out_dir.join(concat!(env!("CARGO_PKG_NAME"), "-c-abi"));
            let cc = std::env::var("CC").unwrap_or_else(|_| "cc".to_string());
            let status = Command::new(&cc)
                .args(["-std=c11", "-O1", "-ffp-contract=off", "-Wall", "-Werror", "-I"])
                .arg(manifest.join("include"))
                .arg(manifest.join("tests/c_abi.c"))
                .arg(&lib)
                .args(["-lpthread", "-ldl", "-lm", "-o"])
                .arg(&program)
                .status()
                .expect("the system C compiler runs");
            assert!(status.success(), "{cc} failed");
            let run = Command::new(&program).output().expect("the C program runs");
            assert!(run.status.success());
            let c_words: Vec<u32> = String::from_utf8_lossy(&run.stdout)
                .lines()
                .map(|l| u32::from_str_radix(l, 16).expect("hex word"))
                .collect();
            let rust = rust_words();
            assert_eq!(c_words.len(), rust.len(), "word count");
            for (i, (c, r)) in c_words.iter().zip(&rust).enumerate() {
                assert_eq!(c, r, "word {i}: C {c:08x}, Rust {r:08x}");
            }
        }
    }
}
