//! The control law on a drive's processor, emulated: `flexloop-control`
//! and the plant emulator stepped on Cortex-M under QEMU, for
//! `.ci/on-target` and docs/embedding.md.
//!
//! - On bare metal (`thumbv7em-none-eabihf`, run under `qemu-system-arm
//!   -M mps2-an386` for the Cortex-M4F or `-M mps2-an500` for the Cortex-M7
//!   built with `-C target-cpu=cortex-m7`, with `-icount shift=0
//!   -semihosting`): builds the paper's three cases (controller and plant,
//!   NE = 2, as `examples/drive_side.rs`), steps each through stage I and
//!   the switch into stage II, and prints over semihosting the tip path
//!   and the commanded torque at checkpoints, instruction counts per stage
//!   (SysTick at `-icount shift=0`, calibrated with a loop of nops), the
//!   stack each call used and the run's stack high-water mark (the stack is
//!   painted before `main` and scanned). The exit code is 0 when every
//!   step went as expected.
//! - On the host (`cargo run --release -p flexloop-target`): the same run,
//!   printing the same `tip` and `torque` lines (and no counts), for the
//!   comparison `.ci/on-target` makes. Built alone (`-p`), the crates use
//!   the `libm` crate for their float functions, as on the target.
//!
//! Each case runs with the f64 law (`Controller<2, 19, 16>`); case 3, the
//! one with the compensator and the largest stage I, runs a second time
//! with the f32 law (`Controller<2, 19, 16, f32>`, cast from the f64 one,
//! so that its construction is not paid twice) against its own copy of
//! the same f64 plant. Only case 3: the f32 run's cost is its plant (27 M
//! instructions a period on the M4F), and the other two cases exercise no
//! code of the law that case 3 does not. The f32 law's lines carry the
//! case as `f32:3` (`f32:all` for the totals); the f64 law's are as they
//! were.
//!
//! The run is shortened: the controller switches to stage II after
//! [`SWITCH_PERIODS`] periods instead of at the path's end (1 s), and the
//! run stops after [`PERIODS`] periods, because one plant period costs
//! ~29 M instructions on the M4F (soft double precision). The tip path is a
//! regression check between the target and the host, not the paper's.
//!
//! Output, one record a line, fields separated by spaces:
//! `tip CASE K X Y Z XH YH ZH` (the plant's tip after K periods, decimal
//! and the f64 bit patterns in hex), `torque CASE K ...` (the torque
//! commanded at period K), `count WHAT CASE N MEAN MIN MAX` (instructions
//! per call), `stack WHAT CASE BYTES`, `calib ...`, and last `ok` or
//! `fail REASON`.

#![cfg_attr(target_os = "none", no_std, no_main)]

use core::fmt;
use core::hint::black_box;
use flexloop_control::{Command, Controller, Measurement, PaperCase, Real, Stage};

use flexloop_plant::{Plant, PlantConfig};

/// Stage I periods before the switch into stage II.
const SWITCH_PERIODS: usize = 20;
/// Periods stepped per case (stage I, then stage II).
const PERIODS: usize = 25;
/// After how many periods the tip and the torque are printed.
const CHECKPOINTS: [usize; 7] = [0, 1, 5, 10, 19, 20, 25];

type Ctrl<S = f64> = Controller<2, 19, 16, S>;
type Arm = Plant<2, 19, 16>;

/// What the run needs of the machine it runs on.
trait Machine {
    /// Whether [`Machine::ticks`] and [`Machine::stack`] measure anything.
    const MEASURES: bool;
    /// A free-running counter (SysTick on the target).
    fn ticks() -> u64;
    /// Runs `f`, returning the stack it used in bytes (`None`: not measured).
    fn stack<R>(f: impl FnOnce() -> R) -> (R, Option<usize>);
    /// Instructions and ticks of the calibration loop.
    fn calibrate() -> (u64, u64);
    /// Prints one line.
    fn out(args: fmt::Arguments<'_>);
}

macro_rules! say {
    ($m:ty, $($arg:tt)*) => { <$m as Machine>::out(format_args!($($arg)*)) };
}

/// Counts of one kind of call, in ticks.
#[derive(Clone, Copy)]
struct Tally {
    n: u64,
    sum: u64,
    min: u64,
    max: u64,
}

impl Tally {
    const EMPTY: Self = Self {
        n: 0,
        sum: 0,
        min: u64::MAX,
        max: 0,
    };

    fn add(&mut self, ticks: u64) {
        self.n += 1;
        self.sum += ticks;
        self.min = self.min.min(ticks);
        self.max = self.max.max(ticks);
    }

    fn merge(&mut self, o: &Self) {
        self.n += o.n;
        self.sum += o.sum;
        self.min = self.min.min(o.min);
        self.max = self.max.max(o.max);
    }
}

/// Ticks to instructions, with the calibration and the overhead of one
/// measurement (two counter reads), in ticks x 1000.
struct Scale {
    instr: u64,
    ticks: u64,
    overhead_milli: u64,
}

impl Scale {
    fn instructions_milli(&self, ticks_milli: u64) -> u64 {
        ticks_milli.saturating_sub(self.overhead_milli) * self.instr / self.ticks / 1000
    }

    fn report<M: Machine>(&self, what: &str, case: &str, t: &Tally) {
        if !M::MEASURES || t.n == 0 {
            return;
        }
        say!(
            M,
            "count {what} {case} {} {} {} {}",
            t.n,
            self.instructions_milli(t.sum * 1000 / t.n),
            self.instructions_milli(t.min * 1000),
            self.instructions_milli(t.max * 1000)
        );
    }
}

fn stack_line<M: Machine>(what: &str, case: &str, s: Option<usize>) {
    if let Some(b) = s {
        say!(M, "stack {what} {case} {b}");
    }
}

// The calls measured, each in a function of its own (never inlined) so that
// a profiler on the host (callgrind) sees the same boundaries.

#[inline(never)]
fn controller_new(case: PaperCase) -> Option<Ctrl> {
    let mut cfg = black_box(case.config());
    cfg.switch_time = Some(SWITCH_PERIODS as f64 * cfg.period);
    Ctrl::new(cfg).ok()
}

#[inline(never)]
fn plant_new() -> Option<Arm> {
    Arm::new(black_box(PaperCase::arm()), PlantConfig::default()).ok()
}

// The two stages' wrappers differ by a constant, or the compiler merges
// them into one function (and callgrind could not tell them apart).

#[inline(never)]
fn controller_cast(c: &Ctrl) -> Ctrl<f32> {
    black_box(c).cast()
}

#[inline(never)]
fn step_stage_i<S: Real>(c: &mut Ctrl<S>, t: f64, m: &Measurement<19>) -> Command {
    black_box(1u8);
    c.step(t, m)
}

#[inline(never)]
fn step_stage_ii<S: Real>(c: &mut Ctrl<S>, t: f64, m: &Measurement<19>) -> Command {
    black_box(2u8);
    c.step(t, m)
}

#[inline(never)]
fn plant_period(p: &mut Arm, torque: &[f64; 3]) -> bool {
    p.step(torque).is_ok()
}

/// Runs `f` between two counter reads.
fn timed<M: Machine, R>(f: impl FnOnce() -> R) -> (R, u64) {
    let t0 = M::ticks();
    let r = f();
    let t1 = M::ticks();
    (r, t1.wrapping_sub(t0))
}

fn line<M: Machine>(kind: &str, case: &str, k: usize, v: &[f64; 3]) {
    say!(
        M,
        "{kind} {case} {k} {:e} {:e} {:e} {:016x} {:016x} {:016x}",
        v[0],
        v[1],
        v[2],
        v[0].to_bits(),
        v[1].to_bits(),
        v[2].to_bits()
    );
}

/// The whole run; `Err` names what went wrong.
fn run<M: Machine>() -> Result<(), &'static str> {
    let (instr, ticks) = M::calibrate();
    let mut empty = Tally::EMPTY;
    for _ in 0..100 {
        empty.add(timed::<M, _>(|| ()).1);
    }
    let scale = Scale {
        instr: instr.max(1),
        ticks: ticks.max(1),
        overhead_milli: empty.sum * 1000 / empty.n,
    };
    if M::MEASURES {
        say!(
            M,
            "calib {instr} instructions {ticks} ticks; measurement overhead {}.{:03} ticks",
            scale.overhead_milli / 1000,
            scale.overhead_milli % 1000
        );
    }
    say!(
        M,
        "run NE=2 periods={PERIODS} switch_after={SWITCH_PERIODS} period=1e-3"
    );
    say!(
        M,
        "size Controller {} B, Controller<f32> {} B, Plant {} B",
        size_of::<Ctrl>(),
        size_of::<Ctrl<f32>>(),
        size_of::<Arm>()
    );

    let ((arm, t), s) = M::stack(|| timed::<M, _>(plant_new));
    let arm = arm.ok_or("Plant::new refused the arm")?;
    let mut one = Tally::EMPTY;
    one.add(t);
    scale.report::<M>("plant_new", "-", &one);
    stack_line::<M>("plant_new", "-", s);
    say!(M, "plant substeps {}", arm.substeps());

    let mut f64_law = Totals::default();
    let mut f32_law = Totals::default();
    let mut casts = Tally::EMPTY;
    let mut st_cast = None;
    for case in PaperCase::ALL {
        let cs = ["1", "2", "3"][case.number() as usize - 1];
        let ((ctrl, t), s) = M::stack(|| timed::<M, _>(|| controller_new(case)));
        let mut ctrl = ctrl.ok_or("Controller::new refused a paper case")?;
        let mut new = Tally::EMPTY;
        new.add(t);
        f64_law.new.merge(&new);
        scale.report::<M>("controller_new", cs, &new);
        stack_line::<M>("controller_new", cs, s);
        if case == PaperCase::MassLowStiffHighRobust {
            let ((mut single, t), s) = M::stack(|| timed::<M, _>(|| controller_cast(&ctrl)));
            casts.add(t);
            st_cast = st_cast.max(s);
            run_case::<M, f32>(&scale, &mut single, &arm, "f32:3", &mut f32_law)?;
        }
        run_case::<M, f64>(&scale, &mut ctrl, &arm, cs, &mut f64_law)?;
    }
    f64_law.report::<M>(&scale, "all");
    f32_law.report::<M>(&scale, "f32:all");
    scale.report::<M>("controller_cast", "f32:all", &casts);
    stack_line::<M>("controller_cast", "f32:all", st_cast);
    Ok(())
}

/// The counts and stack of one law over the three cases.
#[derive(Default)]
struct Totals {
    new: Tally,
    stage_i: Tally,
    stage_ii: Tally,
    plant: Tally,
    st_i: Option<usize>,
    st_ii: Option<usize>,
    st_plant: Option<usize>,
}

impl Default for Tally {
    fn default() -> Self {
        Self::EMPTY
    }
}

impl Totals {
    fn report<M: Machine>(&self, scale: &Scale, label: &str) {
        scale.report::<M>("controller_new", label, &self.new);
        scale.report::<M>("step_stage_i", label, &self.stage_i);
        scale.report::<M>("step_stage_ii", label, &self.stage_ii);
        scale.report::<M>("plant_period", label, &self.plant);
        stack_line::<M>("step_stage_i", label, self.st_i);
        stack_line::<M>("step_stage_ii", label, self.st_ii);
        stack_line::<M>("plant_period", label, self.st_plant);
    }
}

/// Steps one case's controller (scalar `S`) against a copy of the plant,
/// through stage I and the switch into stage II; prints the checkpoints
/// and the case's counts under `label`, and adds them to `all`.
fn run_case<M: Machine, S: Real>(
    scale: &Scale,
    ctrl: &mut Ctrl<S>,
    arm: &Arm,
    label: &str,
    all: &mut Totals,
) -> Result<(), &'static str> {
    let mut plant = arm.clone();
    let start = ctrl.trajectory().at(0.0).ok_or("no reference at t = 0")?.q;
    plant.rest_at(&start).map_err(|_| "no rest at the start")?;

    let (mut ti, mut tii, mut tp) = (Tally::EMPTY, Tally::EMPTY, Tally::EMPTY);
    let mut last = [0.0; 3];
    for k in 0..=PERIODS {
        let m = plant.measurement();
        if CHECKPOINTS.contains(&k) {
            line::<M>("tip", label, k, &m.tip);
            if k > 0 {
                line::<M>("torque", label, k - 1, &last);
            }
        }
        if k == PERIODS {
            break;
        }
        let t = k as f64 * ctrl.config().period;
        let stage = ctrl.stage(t);
        let expect = if k < SWITCH_PERIODS {
            Stage::Tracking
        } else {
            Stage::Impedance
        };
        if stage != expect {
            return Err("the stage is not the one expected at this period");
        }
        let probe = k == 0 || k == SWITCH_PERIODS;
        let step = || match stage {
            Stage::Tracking => step_stage_i(ctrl, t, &m),
            Stage::Impedance => step_stage_ii(ctrl, t, &m),
        };
        let ((cmd, dt), s) = if probe {
            M::stack(|| timed::<M, _>(step))
        } else {
            (timed::<M, _>(step), None)
        };
        match stage {
            Stage::Tracking => {
                ti.add(dt);
                all.st_i = all.st_i.max(s);
            }
            Stage::Impedance => {
                tii.add(dt);
                all.st_ii = all.st_ii.max(s);
            }
        }
        if !cmd.flags.is_clear() {
            return Err("a step raised a flag");
        }
        last = cmd.torque;
        let ((ok, dt), s) = if k == 0 {
            M::stack(|| timed::<M, _>(|| plant_period(&mut plant, &cmd.torque)))
        } else {
            (
                timed::<M, _>(|| plant_period(&mut plant, &cmd.torque)),
                None,
            )
        };
        if !ok {
            return Err("the plant refused a step");
        }
        tp.add(dt);
        all.st_plant = all.st_plant.max(s);
    }
    scale.report::<M>("step_stage_i", label, &ti);
    scale.report::<M>("step_stage_ii", label, &tii);
    scale.report::<M>("plant_period", label, &tp);
    all.stage_i.merge(&ti);
    all.stage_ii.merge(&tii);
    all.plant.merge(&tp);
    Ok(())
}

/// Runs and reports; the process's exit code.
fn main_code<M: Machine>() -> i32 {
    match run::<M>() {
        Ok(()) => {
            say!(M, "ok");
            0
        }
        Err(e) => {
            say!(M, "fail {e}");
            1
        }
    }
}

#[cfg(not(target_os = "none"))]
struct Host;

#[cfg(not(target_os = "none"))]
impl Machine for Host {
    const MEASURES: bool = false;
    fn ticks() -> u64 {
        0
    }
    fn stack<R>(f: impl FnOnce() -> R) -> (R, Option<usize>) {
        (f(), None)
    }
    fn calibrate() -> (u64, u64) {
        (1, 1)
    }
    fn out(args: fmt::Arguments<'_>) {
        println!("{args}");
    }
}

#[cfg(not(target_os = "none"))]
fn main() {
    std::process::exit(main_code::<Host>());
}

#[cfg(target_os = "none")]
#[allow(unsafe_code)] // memory-mapped registers, linker symbols, inline asm
mod bare_metal {
    //! The Cortex-M side: SysTick as the counter, stack painting, nops.
    //!
    //! Under `-icount shift=0` QEMU advances its virtual clock 1 ns per
    //! instruction; SysTick on the processor clock (25 MHz on QEMU's mps2
    //! boards) then ticks once per 40 instructions. The calibration loop
    //! checks that ratio on every run. QEMU does not emulate the DWT
    //! cycle counter (its registers read as zero), hence SysTick.

    use super::{Machine, main_code};
    use core::arch::asm;
    use core::fmt;
    use core::ptr::{read_volatile, write_volatile};
    use core::sync::atomic::{AtomicU32, Ordering};
    use cortex_m_rt::{entry, exception};

    const SYST_CSR: *mut u32 = 0xE000_E010 as *mut u32;
    const SYST_RVR: *mut u32 = 0xE000_E014 as *mut u32;
    const SYST_CVR: *mut u32 = 0xE000_E018 as *mut u32;
    /// SCB ICSR; bit 26 PENDSTSET: a SysTick wrap not yet counted.
    const SCB_ICSR: *const u32 = 0xE000_ED04 as *const u32;
    const RELOAD: u32 = 0x00FF_FFFF;
    const DEMCR: *mut u32 = 0xE000_EDFC as *mut u32;
    const DWT_CTRL: *mut u32 = 0xE000_1000 as *mut u32;
    const DWT_CYCCNT: *const u32 = 0xE000_1004 as *const u32;

    /// SysTick wraps (one per 2^24 ticks), counted by its exception.
    static WRAPS: AtomicU32 = AtomicU32::new(0);

    #[exception]
    fn SysTick() {
        WRAPS.fetch_add(1, Ordering::Relaxed);
    }

    unsafe extern "C" {
        /// The stack's lowest address (cortex-m-rt's link.x: after .bss).
        static _stack_end: u32;
        /// The stack's top (the end of RAM).
        static _stack_start: u32;
    }

    /// What cortex-m-rt's `paint-stack` and [`paint`] fill the stack with.
    const PAINT: u32 = cortex_m_rt::STACK_PAINT_VALUE;
    /// Left unpainted below the current frame, for the painter's own frame.
    const GAP: usize = 256;
    /// Painted below that for one call's measurement.
    const WINDOW: usize = 512 * 1024;
    /// The deepest the stack has been since start-up, as an address.
    static LOWEST: AtomicU32 = AtomicU32::new(u32::MAX);

    fn stack_end() -> usize {
        (&raw const _stack_end) as usize
    }

    fn stack_start() -> usize {
        (&raw const _stack_start) as usize
    }

    #[inline(always)]
    fn sp() -> usize {
        let sp: usize;
        // SAFETY: reads the stack pointer, no other effect.
        unsafe { asm!("mov {}, sp", out(reg) sp, options(nomem, nostack, preserves_flags)) };
        sp
    }

    /// The lowest word in [from, to) that is not paint (`to` if none).
    #[inline(never)]
    fn lowest_scrubbed(from: usize, to: usize) -> usize {
        let mut a = from;
        while a < to {
            // SAFETY: a word of the stack region, aligned; below every
            // live frame or a live word read as plain data.
            if unsafe { read_volatile(a as *const u32) } != PAINT {
                return a;
            }
            a += 4;
        }
        to
    }

    /// Notes the deepest point since the last paint, before repainting.
    fn note_high_water(below: usize) {
        let low = lowest_scrubbed(stack_end(), below) as u32;
        LOWEST.fetch_min(low, Ordering::Relaxed);
    }

    #[inline(never)]
    fn paint(from: usize, to: usize) {
        let mut a = from;
        while a < to {
            // SAFETY: below the current frame by GAP at least (the
            // caller's `to`), inside the stack region: no live data.
            unsafe { write_volatile(a as *mut u32, PAINT) };
            a += 4;
        }
    }

    fn read_ticks() -> u64 {
        loop {
            let w1 = WRAPS.load(Ordering::SeqCst);
            // SAFETY: SysTick's registers, always mapped on Cortex-M.
            let cvr = unsafe { read_volatile(SYST_CVR) };
            let pending = unsafe { read_volatile(SCB_ICSR) } & (1 << 26) != 0;
            let w2 = WRAPS.load(Ordering::SeqCst);
            if w1 == w2 {
                // A wrap whose exception is still pending: the counter has
                // reloaded (it reads high) but WRAPS does not count it yet.
                let extra = u64::from(pending && cvr > RELOAD / 2);
                return (u64::from(w1) + extra) * (u64::from(RELOAD) + 1) + u64::from(RELOAD - cvr);
            }
        }
    }

    struct Board;

    impl Machine for Board {
        const MEASURES: bool = true;

        fn ticks() -> u64 {
            read_ticks()
        }

        #[inline(never)]
        fn stack<R>(f: impl FnOnce() -> R) -> (R, Option<usize>) {
            let top = sp();
            let to = (top - GAP) & !3;
            let from = to.saturating_sub(WINDOW).max(stack_end());
            note_high_water(to);
            paint(from, to);
            let r = call(f);
            let low = lowest_scrubbed(from, to);
            // Scrubbed down to the window's floor: more than it measures,
            // reported as usize::MAX, which no budget admits. Nothing
            // scrubbed: at most GAP, reported as GAP.
            let used = if low == from { usize::MAX } else { top - low };
            (r, Some(used))
        }

        fn calibrate() -> (u64, u64) {
            // The DWT cycle counter, enabled as on hardware (DEMCR.TRCENA,
            // DWT_CTRL.CYCCNTENA), read around the same loop: reported, so
            // that every run shows whether the emulator counts with it.
            // SAFETY: DEMCR and the DWT, architected on ARMv7-M.
            let c0 = unsafe {
                write_volatile(DEMCR, read_volatile(DEMCR) | (1 << 24));
                write_volatile(DWT_CTRL, read_volatile(DWT_CTRL) | 1);
                read_volatile(DWT_CYCCNT)
            };
            let t0 = read_ticks();
            nops();
            let t1 = read_ticks();
            // SAFETY: as above.
            let (c1, ctrl) = unsafe { (read_volatile(DWT_CYCCNT), read_volatile(DWT_CTRL)) };
            semihosting::println!(
                "dwt DWT_CTRL {ctrl:#010x}; CYCCNT advanced {} over the nop loop",
                c1.wrapping_sub(c0)
            );
            (NOP_LOOP_INSTRUCTIONS, t1 - t0)
        }

        fn out(args: fmt::Arguments<'_>) {
            semihosting::println!("{args}");
        }
    }

    /// Not inlined, so that `f`'s frame starts below `stack`'s.
    #[inline(never)]
    fn call<R>(f: impl FnOnce() -> R) -> R {
        f()
    }

    /// 1000 iterations of 1000 nops, a subtract and a branch.
    const NOP_LOOP_INSTRUCTIONS: u64 = 1000 * (1000 + 2);

    #[inline(never)]
    fn nops() {
        // SAFETY: nops and a counted loop on a scratch register.
        unsafe {
            asm!(
                "2:",
                ".rept 1000",
                "nop",
                ".endr",
                "subs {n}, {n}, #1",
                "bne 2b",
                n = inout(reg) 1000u32 => _,
                options(nomem, nostack),
            );
        }
    }

    #[entry]
    fn main() -> ! {
        // SAFETY: SysTick's registers: reload, clear, then enable on the
        // processor clock with its exception (counts wraps).
        unsafe {
            write_volatile(SYST_RVR, RELOAD);
            write_volatile(SYST_CVR, 0);
            write_volatile(SYST_CSR, 0b111);
        }
        semihosting::println!(
            "board stack {:#010x}..{:#010x} ({} B)",
            stack_end(),
            stack_start(),
            stack_start() - stack_end()
        );
        let code = main_code::<Board>();
        note_high_water(sp() - GAP);
        let low = LOWEST.load(Ordering::Relaxed) as usize;
        semihosting::println!("stack high_water - {}", stack_start() - low);
        // The whole run's cost, in ticks (40 instructions each, see calib).
        semihosting::println!("total {} ticks", read_ticks());
        semihosting::process::exit(code)
    }
}
