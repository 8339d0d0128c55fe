//! The controller's footprint, for docs/embedding.md.
//!
//! - On bare metal (`cargo build --release --target thumbv7em-none-eabihf
//!   -p flexloop-footprint`, then `llvm-size` on the binary): a minimal
//!   `no_std`, `no_main` program that builds paper case 3's controller
//!   (NE = 2) from a configuration it cannot see at compile time and steps
//!   it forever. Its `.text` is the code `Controller::new` and
//!   `Controller::step` pull in, with libm and the soft double-precision
//!   routines the Cortex-M4F needs.
//! - On the host (`cargo run --release -p flexloop-footprint`): prints
//!   `size_of` the controller for NE = 1, 2, 4, 8 and the stack that `new`
//!   and `step` use, measured by painting the stack (see `stack`).

#![cfg_attr(target_os = "none", no_std, no_main)]

use flexloop_control::{Controller, PaperCase};

#[cfg(target_os = "none")]
mod bare_metal {
    use super::*;
    use core::hint::black_box;
    use flexloop_control::Measurement;

    #[panic_handler]
    fn panic(_: &core::panic::PanicInfo) -> ! {
        loop {
            core::hint::spin_loop();
        }
    }

    /// The entry point (no runtime): the linker's default entry symbol.
    #[allow(unsafe_code)] // `no_mangle` only: the symbol the linker starts at.
    #[unsafe(no_mangle)]
    pub extern "C" fn _start() -> ! {
        // black_box: the configuration and the measurements are opaque, as
        // if read from flash and sensors, so nothing is folded away.
        let cfg = black_box(PaperCase::MassLowStiffHighRobust.config());
        let Ok(mut ctrl) = Controller::<2, 19, 16>::new(cfg) else {
            loop {
                core::hint::spin_loop();
            }
        };
        let mut t = 0.0;
        loop {
            let m = black_box(Measurement::<19>::zeros());
            black_box(ctrl.step(t, &m).torque);
            t += 1e-3;
        }
    }
}

#[cfg(not(target_os = "none"))]
mod stack {
    //! Stack painting: fill the stack below the current frame with a
    //! pattern, run the code, then find the deepest word it overwrote.
    //! The painted memory lies below the stack pointer of this thread,
    //! inside its mapped stack: outside Rust's memory model, which is why
    //! this is a measuring tool and not a test.

    use std::hint::black_box;

    const PATTERN: u64 = 0xA5A5_5A5A_C3C3_3C3C;
    /// Words painted below the start address (1 MiB; `new` with the
    /// compensator needs 0.3-0.6 MiB, docs/embedding.md).
    const PAINT_WORDS: usize = 128 * 1024;
    /// Left unpainted right below the start, for `paint`'s own frame.
    const GAP: usize = 1024;

    /// An address in a frame one call below the caller's.
    #[inline(never)]
    fn here() -> usize {
        let x = 0u8;
        black_box(&x) as *const u8 as usize
    }

    #[inline(never)]
    #[allow(unsafe_code)]
    fn paint(top: usize) {
        let base = (top - GAP - PAINT_WORDS * 8) & !7;
        for i in 0..PAINT_WORDS {
            // SAFETY: inside this thread's stack (spawned with 8 MiB),
            // below every live frame (GAP leaves room for this one).
            unsafe { core::ptr::write_volatile((base + i * 8) as *mut u64, PATTERN) };
        }
    }

    /// Bytes between `top` and the deepest overwritten word.
    #[inline(never)]
    #[allow(unsafe_code)]
    fn deepest(top: usize) -> usize {
        let base = (top - GAP - PAINT_WORDS * 8) & !7;
        for i in 0..PAINT_WORDS {
            let a = base + i * 8;
            // SAFETY: the words `paint` wrote; only read.
            if unsafe { core::ptr::read_volatile(a as *const u64) } != PATTERN {
                assert!(i > 0, "the painted area was too small");
                return top - a;
            }
        }
        0
    }

    /// Runs `f` and returns its result and the stack it used, in bytes
    /// (to ~100 bytes; under GAP = 1 KiB reads as 0).
    #[inline(never)]
    pub fn used<R>(f: impl FnOnce() -> R) -> (R, usize) {
        let top = here();
        paint(top);
        let r = black_box(call(f));
        (r, deepest(top))
    }

    /// Not inlined, so that `f`'s frame starts one call below `used`'s,
    /// where `here` measured, and not inside `used`'s own frame.
    #[inline(never)]
    fn call<R>(f: impl FnOnce() -> R) -> R {
        f()
    }
}

#[cfg(not(target_os = "none"))]
fn report<const NE: usize, const D: usize, const N: usize>() {
    use flexloop_model::FlexArm;
    use start::measurement_at_start;

    let mut line = format!(
        "NE = {NE} (D = {D}): size_of Controller {:>6} B; stack",
        size_of::<Controller<NE, D, N>>()
    );
    for case in [PaperCase::ExactModel, PaperCase::MassLowStiffHighRobust] {
        let cfg = case.config();
        let (ctrl, new_stack) = stack::used(|| Controller::<NE, D, N>::new(cfg));
        let mut ctrl = match ctrl {
            Ok(c) => c,
            Err(e) => panic!("NE = {NE}: {e}"),
        };
        let arm = match FlexArm::<NE, D, N>::new(cfg.model) {
            Ok(a) => a,
            Err(e) => panic!("NE = {NE}: {e}"),
        };
        let mut m = measurement_at_start(&arm, &ctrl);
        m.qd[0] = 1.0; // moving, so every term is exercised
        let mut step_stack = 0;
        // Stage I, then stage II.
        for t in [0.0, 0.25, 0.5, 0.75, 0.999, 1.0, 2.0] {
            let (_, s) = stack::used(|| ctrl.step(t, &m));
            step_stack = step_stack.max(s);
        }
        line += &format!(
            ", case {}: new {new_stack:>6} B, step {step_stack:>5} B",
            case.number()
        );
    }
    println!("{line}");
}

#[cfg(not(target_os = "none"))]
mod start {
    //! The arm at rest at the start of the helix, in the controller's model.
    use flexloop_control::{Controller, Measurement};
    use flexloop_model::FlexArm;
    use nalgebra::SVector;

    pub fn measurement_at_start<const NE: usize, const D: usize, const N: usize>(
        arm: &FlexArm<NE, D, N>,
        ctrl: &Controller<NE, D, N>,
    ) -> Measurement<D> {
        let Some(start) = ctrl.trajectory().at(0.0) else {
            panic!("no start")
        };
        let Some(qf) = arm.static_deflection(&start.q) else {
            panic!("no static deflection")
        };
        let mut m = Measurement::<D>::zeros();
        m.q[..3].copy_from_slice(start.q.as_slice());
        m.q[3..].copy_from_slice(qf.as_slice());
        arm.measure(&SVector::from(m.q), &SVector::zeros())
    }
}

#[cfg(not(target_os = "none"))]
fn main() {
    // A fresh thread with a known 8 MiB stack to paint.
    let run = std::thread::Builder::new().stack_size(8 << 20).spawn(|| {
        // The method's check: a 64 KiB local array must read as 64 KiB
        // and a bit (the frames around it).
        let (_, known) = stack::used(|| {
            let a = [7u8; 64 << 10];
            std::hint::black_box(&a);
        });
        println!("method check: a 65536 B local array reads as {known} B");
        println!("case 1: no compensator; case 3: robust compensator (needs lambda_min(K))");
        report::<1, 11, 8>();
        report::<2, 19, 16>();
        report::<4, 35, 32>();
        report::<8, 67, 64>();
    });
    match run.map(|h| h.join()) {
        Ok(Ok(())) => {}
        _ => std::process::exit(1),
    }
}
