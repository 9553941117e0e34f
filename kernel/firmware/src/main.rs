//! Runs the scene image embedded at build time (`DEBRISFLOW_IMAGE`, see build.rs) on a
//! Cortex-M4F through the kernel's `image::run` — a thin wrapper over `drive::run`, the
//! time loop `debrisflow run` uses on the host — and prints over semihosting the final digest, steps, volume and the footprint:
//! static state, stack high-water mark (painted stack), flash, and SysTick ticks, which
//! under `qemu -icount shift=0` count instructions (calibrated against a loop of known
//! length). Exit code 0 on success, 1 on a kernel error, via semihosting.

#![no_std]
#![no_main]

use core::sync::atomic::{AtomicU32, Ordering};
use cortex_m::peripheral::syst::SystClkSource;
use cortex_m_rt::{entry, exception};
use cortex_m_semihosting::{debug, hprintln};
use debrisflow_kernel::dem::{ContactList, DEFAULT_CONTACTS};
use debrisflow_kernel::image::{self, Image, Numerics, RunStorage};
use debrisflow_kernel::real::Real;

// Unused for f64 images and with DEBRISFLOW_LIBM_SQRT.
#[allow(dead_code)]
mod fpu;
mod sizes {
    include!(concat!(env!("OUT_DIR"), "/sizes.rs"));
}
use sizes::R;

/// The scene image, in flash.
static IMAGE: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/scene.img"));

/// The image's fluid numerics (an unknown word stops the build).
const NUMERICS: Numerics = match Numerics::from_word(sizes::NUMERICS) {
    Some(n) => n,
    None => panic!("the image's fluid numerics word is unknown to this kernel"),
};

/// Buffer lengths, from the kernel's own const sizing function.
const S: RunStorage = image::storage(
    sizes::NODES,
    sizes::TRIANGLES,
    sizes::EDGES,
    sizes::PARTICLES,
    NUMERICS,
);

// All kernel state lives in these statics (.bss), sized at compile time.
static mut REALS: [R; S.reals] = [R::ZERO; S.reals];
static mut WORDS: [u32; S.words] = [0; S.words];
static mut CONTACTS: [ContactList<R, DEFAULT_CONTACTS>; S.contact_lists] =
    [const { ContactList::new() }; S.contact_lists];

/// SysTick wraps (each 2^24 ticks).
static WRAPS: AtomicU32 = AtomicU32::new(0);
const RELOAD: u32 = 0x00ff_ffff;
const PAINT: u32 = 0xdead_beef;

extern "C" {
    static __sheap: u32;
    static _stack_start: u32;
    static __sdata: u32;
    static __edata: u32;
    static __sidata: u32;
}

#[exception]
fn SysTick() {
    WRAPS.fetch_add(1, Ordering::Relaxed);
}

/// Ticks since SysTick started (monotonic, wrap-safe).
fn ticks() -> u64 {
    loop {
        let w0 = WRAPS.load(Ordering::Relaxed);
        let v = cortex_m::peripheral::SYST::get_current();
        let w1 = WRAPS.load(Ordering::Relaxed);
        if w0 == w1 {
            return w0 as u64 * (RELOAD as u64 + 1) + (RELOAD - v) as u64;
        }
    }
}

/// A loop of exactly `2 n` instructions (`subs`, `bne`).
fn calibration_loop(n: u32) {
    unsafe {
        core::arch::asm!(
            "2:",
            "subs {0}, {0}, #1",
            "bne 2b",
            inout(reg) n => _,
            options(nomem, nostack)
        );
    }
}

fn sym(s: &u32) -> usize {
    s as *const u32 as usize
}

#[entry]
fn main() -> ! {
    // Paint the free RAM between the statics and the current stack pointer.
    let heap = sym(unsafe { &__sheap });
    let top = sym(unsafe { &_stack_start });
    let sp = cortex_m::register::msp::read() as usize;
    let mut a = heap;
    while a + 4 <= sp - 64 {
        unsafe { core::ptr::write_volatile(a as *mut u32, PAINT) };
        a += 4;
    }

    let mut cp = cortex_m::Peripherals::take().unwrap();
    cp.SYST.set_clock_source(SystClkSource::Core);
    cp.SYST.set_reload(RELOAD);
    cp.SYST.clear_current();
    cp.SYST.enable_interrupt();
    cp.SYST.enable_counter();

    while cortex_m::peripheral::SYST::get_current() == 0 {}
    let c0 = ticks();
    calibration_loop(5_000_000);
    let cal = ticks() - c0;

    let result = {
        // SAFETY: main runs once, nothing else touches these statics.
        let (reals, words, contacts) = unsafe {
            (
                &mut *core::ptr::addr_of_mut!(REALS),
                &mut *core::ptr::addr_of_mut!(WORDS),
                &mut *core::ptr::addr_of_mut!(CONTACTS),
            )
        };
        let t0 = ticks();
        let r = Image::parse(IMAGE)
            .and_then(|img| image::run::<R>(&img, reals, words, contacts, |_, _| {}));
        (r, ticks() - t0)
    };

    let mut used = heap;
    while used < sp && unsafe { core::ptr::read_volatile(used as *const u32) } == PAINT {
        used += 4;
    }
    let stack_hw = top - used;
    let data = sym(unsafe { &__edata }) - sym(unsafe { &__sdata });
    let statics = heap - 0x2000_0000;
    let flash = sym(unsafe { &__sidata }) + data;

    hprintln!("precision {} sqrt {}", R::NAME, sizes::SQRT);
    hprintln!(
        "elements {} nodes {} particles {}",
        sizes::TRIANGLES,
        sizes::NODES,
        sizes::PARTICLES
    );
    hprintln!(
        "ram_static {} state {} stack_hw {} flash {} image {}",
        statics,
        S.bytes::<R, DEFAULT_CONTACTS>(),
        stack_hw,
        flash,
        IMAGE.len()
    );
    hprintln!("calibration_ticks {} for 10000000 instructions", cal);
    match result {
        (Ok(r), run_ticks) => {
            hprintln!("run_ticks {}", run_ticks);
            hprintln!(
                "digest {:016x} steps {} t {} volume {:e} volume_bits {:016x}",
                r.digest,
                r.steps,
                r.t,
                r.volume,
                r.volume.to_bits()
            );
            debug::exit(debug::EXIT_SUCCESS);
        }
        (Err(e), _) => {
            hprintln!("error {}", e);
            debug::exit(debug::EXIT_FAILURE);
        }
    }
    loop {
        cortex_m::asm::wfi();
    }
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    hprintln!("panic: {}", info);
    debug::exit(debug::EXIT_FAILURE);
    loop {}
}
