//! A bare-metal Cortex-M4F image (QEMU `mps2-an386`) that runs the scripted sequence on a
//! generated controller crate and prints each output word over semihosting.
//!
//! The panic handler calls a symbol that is defined nowhere: if any panicking path survived
//! optimisation, this image does not link. That is the no-panic check.

#![no_std]
#![no_main]

mod sequence;

use core::arch::{asm, global_asm};

unsafe extern "C" {
    /// Deliberately undefined (see the module docs).
    fn rotorgen_panicking_path_survived_optimisation() -> !;
    static _stack_top: u32;
    static _stack_limit: u32;
    static mut _sbss: u32;
    static _ebss: u32;
    static mut _sdata: u32;
    static _edata: u32;
    static _sidata: u32;
}

#[cfg(not(feature = "find-panics"))]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    unsafe { rotorgen_panicking_path_survived_optimisation() }
}

/// With `--features find-panics` the image links anyway, so the callers of the panic machinery
/// can be found with `arm-none-eabi-objdump -d`.
#[cfg(feature = "find-panics")]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    exit(false)
}

// Vector table: initial stack pointer, reset, and every fault to `fault`.
global_asm!(
    ".section .vector_table, \"a\"",
    ".word _stack_top",
    ".word reset",
    ".rept 14",
    ".word fault",
    ".endr",
);

const SYS_WRITE0: u32 = 0x04;
const SYS_EXIT: u32 = 0x18;
const ADP_STOPPED_APPLICATION_EXIT: usize = 0x20026;
const ADP_STOPPED_RUNTIME_ERROR: usize = 0x20023;
const STACK_PAINT: u32 = 0xA5A5_A5A5;

fn semihost(op: u32, arg: usize) {
    unsafe {
        asm!("bkpt 0xab", inout("r0") op => _, in("r1") arg, options(nostack));
    }
}

fn exit(ok: bool) -> ! {
    let reason = if ok {
        ADP_STOPPED_APPLICATION_EXIT
    } else {
        ADP_STOPPED_RUNTIME_ERROR
    };
    loop {
        semihost(SYS_EXIT, reason);
    }
}

#[unsafe(no_mangle)]
extern "C" fn fault() -> ! {
    exit(false)
}

/// Reset: enable the FPU before any floating-point instruction, set up RAM, run.
#[unsafe(no_mangle)]
unsafe extern "C" fn reset() -> ! {
    unsafe {
        let cpacr = 0xE000_ED88 as *mut u32;
        cpacr.write_volatile(cpacr.read_volatile() | (0xF << 20));
        asm!("dsb", "isb");
        let mut p = &raw mut _sbss;
        while p.cast_const() < &raw const _ebss {
            p.write_volatile(0);
            p = p.add(1);
        }
        let (mut d, mut s) = (&raw mut _sdata, &raw const _sidata);
        while d.cast_const() < &raw const _edata {
            d.write_volatile(s.read());
            d = d.add(1);
            s = s.add(1);
        }
    }
    main()
}

/// Markers the instruction-counting plugin watches; distinct bodies so no pass merges them.
#[unsafe(no_mangle)]
#[inline(never)]
extern "C" fn rotorgen_mark_begin() {
    core::hint::black_box(1u32);
}

/// See [`rotorgen_mark_begin`].
#[unsafe(no_mangle)]
#[inline(never)]
extern "C" fn rotorgen_mark_end() {
    core::hint::black_box(2u32);
}

struct M4 {
    painted_from: usize,
}

fn stack_pointer() -> usize {
    let sp: usize;
    unsafe { asm!("mov {}, sp", out(reg) sp, options(nomem, nostack)) };
    sp
}

impl sequence::Platform for M4 {
    fn emit(&mut self, word: u32) {
        let mut line = [0u8; 10];
        for (i, c) in line.iter_mut().take(8).enumerate() {
            let nibble = (word >> (28 - 4 * i)) & 0xF;
            *c = b"0123456789abcdef"[nibble as usize];
        }
        line[8] = b'\n';
        semihost(SYS_WRITE0, line.as_ptr() as usize);
    }
    fn begin(&mut self) {
        rotorgen_mark_begin();
    }
    fn end(&mut self) {
        rotorgen_mark_end();
    }
    fn paint_stack(&mut self) {
        // Leave 256 bytes for this call's own frame.
        let top = stack_pointer() - 256;
        let mut p = (&raw const _stack_limit) as usize;
        while p < top {
            unsafe { (p as *mut u32).write_volatile(STACK_PAINT) };
            p += 4;
        }
        self.painted_from = top;
    }
    fn stack_used(&mut self) -> u32 {
        let mut p = (&raw const _stack_limit) as usize;
        while p < self.painted_from && unsafe { (p as *const u32).read_volatile() } == STACK_PAINT
        {
            p += 4;
        }
        // Used below the painted top, plus the 256 bytes left unpainted (an upper bound).
        (self.painted_from - p + 256) as u32
    }
}

#[inline(never)]
fn main() -> ! {
    let mut platform = M4 { painted_from: 0 };
    sequence::run(&mut platform);
    exit(true)
}
