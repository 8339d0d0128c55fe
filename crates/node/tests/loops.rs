//! Both loops in one test process, each on a thread of its own, over real
//! iceoryx2 services (unique instance names): after the handshake neither
//! allocates, a lockstep run equals the plant and controller stepped in
//! turn with no transport, and the PM QoS request is held while the loops
//! run and released when they end. No test asserts a latency.

use flexloop_control::Command;
use flexloop_ipc::WakeStrategy;
use flexloop_model::Measurement;
use flexloop_node::inject::FaultSpec;
use flexloop_node::task::{Law, Lockstep, Start};
use flexloop_node::{
    ControllerEnd, ControllerOutput, LoopSettings, PeriodRecord, PlantOutput, RunConfig,
    build_controller, build_plant, fill_record, run_controller, run_plant,
};
use flexloop_plant::Integrator;
use flexloop_rt::{CountingAllocator, RtRequest};
use std::sync::Mutex;

mod common;
use common::case3;

#[global_allocator]
static A: CountingAllocator = CountingAllocator;

/// One test at a time: each holds the system-wide CPU latency request.
static SERIAL: Mutex<()> = Mutex::new(());

fn settings(tag: &str, lockstep: bool) -> LoopSettings {
    LoopSettings {
        instance: format!("node-test-{}-{tag}", std::process::id()),
        deadline_ns: 500_000,
        wake: WakeStrategy::Event,
        lockstep,
        liveness_ns: 5_000_000_000,
        rt: RtRequest {
            cpu_latency_us: Some(0),
            ..RtRequest::none()
        },
        inject: FaultSpec::default(),
        wait_for_plant: false,
        announce: String::new(),
        pil: None,
        null_law: false,
    }
}

/// Runs the controller on a thread and the plant on this one; `during` is
/// called on a third thread until the plant is done.
fn run_both(
    cfg: &RunConfig,
    set: &LoopSettings,
    during: impl FnMut() + Send,
) -> (PlantOutput, Vec<PeriodRecord>, ControllerOutput) {
    let done = std::sync::atomic::AtomicBool::new(false);
    std::thread::scope(|s| {
        let ctrl = s.spawn(|| run_controller(cfg, set));
        let mut during = during;
        let done = &done;
        let watcher = s.spawn(move || {
            while !done.load(std::sync::atomic::Ordering::Relaxed) {
                during();
                std::thread::sleep(std::time::Duration::from_millis(5));
            }
        });
        let mut records = Vec::with_capacity(cfg.cycles);
        let plant = run_plant(cfg, set, &mut records);
        done.store(true, std::sync::atomic::Ordering::Relaxed);
        watcher.join().unwrap();
        let ctrl = ctrl.join().unwrap();
        let plant = plant.expect("plant loop");
        assert_eq!(plant.periods, records.len());
        (plant, records, ctrl.expect("controller loop"))
    })
}

/// A loop's record without what only its runtime fills in (the epoch,
/// the timing, the missed flag): the task's part, which offline runs
/// record too.
fn task_part(r: &PeriodRecord) -> PeriodRecord {
    PeriodRecord {
        epoch: 0,
        release_ns: 0,
        state_publish_ns: 0,
        wakeup_ns: 0,
        round_trip_ns: 0,
        integration_ns: 0,
        missed: 0,
        ..*r
    }
}

/// The reference: the same plant and controller stepped in turn, with the
/// plant's actuator limits, recorded as the loop records.
/// The controller at its mesh senses the plant at its own nodes.
fn stepped_in_turn<
    const CNE: usize,
    const CD: usize,
    const CN: usize,
    const PNE: usize,
    const PD: usize,
    const PN: usize,
>(
    cfg: &RunConfig,
) -> Vec<PeriodRecord> {
    let (mut ctrl, map) = build_controller::<CNE, CD, CN>(cfg).unwrap();
    let mut plant = build_plant::<PNE, PD, PN>(cfg, ctrl.trajectory()).unwrap();
    let mut out = vec![PeriodRecord::default(); cfg.cycles];
    let mut mc = Measurement::<CD>::zeros();
    for (k, rec) in out.iter_mut().enumerate() {
        let t = k as f64 * cfg.period;
        let m = plant.measurement();
        map.measurement(&m.q, &m.qd, m.tip, m.tip_vel, &mut mc)
            .unwrap();
        let cmd = ctrl.step(t, &mc);
        let torque = cfg.safety.clamp(&cmd.torque);
        let r = ctrl.trajectory().at(t).unwrap();
        fill_record::<PNE, PD, PN>(k as u64, t, &m, &r, &Command { torque, ..cmd }, rec);
        plant.step(&torque).unwrap();
    }
    out
}

#[test]
fn lockstep_loops_allocate_nothing_and_equal_the_two_stepped_in_turn() {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let cfg = case3(1200);
    let (plant, records, ctrl) = run_both(&cfg, &settings("lockstep", true), || {});
    assert_eq!(plant.allocations.total, 0, "{:?}", plant.allocations);
    assert_eq!(ctrl.allocations.total, 0, "{:?}", ctrl.allocations);
    assert_eq!(ctrl.ended, ControllerEnd::Finished);
    assert_eq!(ctrl.counters.answered, 1200);
    assert_eq!(plant.counters.deadline_misses, 0);
    // Stage I and the switch into stage II at 1 s are both in the run.
    assert!(records.iter().any(|s| s.stage == 2));
    let reference = stepped_in_turn::<2, 19, 16, 2, 19, 16>(&cfg);
    for (k, (a, b)) in records.iter().zip(&reference).enumerate() {
        assert_eq!(task_part(a), *b, "period {k} differs");
    }
    assert_eq!(records.len(), reference.len());
}

#[test]
fn unequal_meshes_in_lockstep_allocate_nothing_and_equal_the_two_stepped_in_turn() {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    // The plant at NE = 8 with generalized-alpha, the controller at NE = 2:
    // the plant publishes 67 coordinates, the controller reads its 19.
    let cfg = RunConfig {
        plant_elements: 8,
        integrator: Integrator::generalized_alpha(),
        ..case3(300)
    };
    let (plant, records, ctrl) = run_both(&cfg, &settings("meshes", true), || {});
    assert_eq!(plant.allocations.total, 0, "{:?}", plant.allocations);
    assert_eq!(ctrl.allocations.total, 0, "{:?}", ctrl.allocations);
    assert_eq!(ctrl.counters.answered, 300);
    let reference = stepped_in_turn::<2, 19, 16, 8, 67, 64>(&cfg);
    assert_eq!(records.len(), reference.len());
    for (k, (a, b)) in records.iter().zip(&reference).enumerate() {
        assert_eq!(task_part(a), *b, "period {k} differs");
    }
    // The record is the plant's: 64 flexible coordinates.
    assert_eq!(records[0].n_flex, 64);
}

/// Paper case 3 (mass -25 %, stiffness +25 %, robust) on actuators too
/// weak for it: the guard limits, rejects (beyond 1.5 times the limit) and
/// enters safe mode.
fn guarded(cycles: usize) -> RunConfig {
    let mut cfg = case3(cycles);
    cfg.controller.torque_limit = [2000.0; 3];
    cfg.safety.torque_limit = [60.0; 3];
    cfg.safety.reject_factor = 1.5;
    cfg
}

#[test]
fn lockstep_loops_whose_guard_acts_equal_the_tasks_stepped_in_turn() {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let cfg = guarded(600);
    let (plant, records, ctrl) = run_both(&cfg, &settings("guarded", true), || {});
    assert_eq!(plant.allocations.total, 0, "{:?}", plant.allocations);
    assert_eq!(ctrl.allocations.total, 0, "{:?}", ctrl.allocations);
    let g = plant.counters.guard;
    assert!(g.rejected_torques > 0 && g.limited_torques > 0, "{g:?}");
    assert!(g.safe_mode_entries >= 1, "{g:?}");
    let mut run = Lockstep::new(&cfg, Start::StaticDeflection, Law::F64).unwrap();
    let mut rec = PeriodRecord::default();
    for (k, a) in records.iter().enumerate() {
        run.settle(k as u64, &mut rec);
        assert_eq!(task_part(a), rec, "period {k} differs");
        run.advance().unwrap();
    }
    assert_eq!(records.len(), 600);
    assert_eq!(run.plant().guard_counts(), g);
}

#[test]
fn meshes_that_do_not_divide_and_the_coupled_hub_with_generalized_alpha_are_refused() {
    let cfg = RunConfig {
        plant_elements: 2,
        controller_elements: 8,
        ..case3(10)
    };
    let e = format!("{:#}", cfg.validate().unwrap_err());
    assert!(
        e.contains("plant.elements") && e.contains("controller.elements"),
        "{e}"
    );
    let mut cfg = RunConfig {
        integrator: Integrator::generalized_alpha(),
        ..case3(10)
    };
    cfg.plant.hub3 = flexloop_model::Hub3::Coupled;
    let e = format!("{:#}", cfg.validate().unwrap_err());
    assert!(
        e.contains("plant.integrator") && e.contains("plant.hub3"),
        "{e}"
    );
    assert!(
        run_plant(
            &cfg,
            &settings("refused", true),
            &mut flexloop_node::Discard
        )
        .is_err()
    );
}

#[test]
fn real_time_loops_allocate_nothing_and_hold_the_cpu_latency_request() {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let before = flexloop_rt::read_cpu_latency_us();
    let cfg = case3(400);
    let mut lowest: Option<u32> = None;
    let (plant, records, ctrl) = run_both(&cfg, &settings("rt", false), || {
        if let Ok(v) = flexloop_rt::read_cpu_latency_us() {
            lowest = Some(lowest.map_or(v, |l| l.min(v)));
        }
    });
    assert_eq!(plant.allocations.total, 0, "{:?}", plant.allocations);
    assert_eq!(ctrl.allocations.total, 0, "{:?}", ctrl.allocations);
    assert_eq!(records.len(), 400);
    // Every period was answered in time or counted as a miss.
    assert_eq!(
        plant.counters.deadline_misses + plant.histograms[1].count(),
        400
    );
    let after = flexloop_rt::read_cpu_latency_us();
    match (&before, lowest, &after) {
        (Ok(b), Some(low), Ok(a)) => {
            assert!(
                plant.rt.cpu_latency.to_string().contains("held at 0"),
                "{}",
                plant.rt.cpu_latency
            );
            assert_eq!(low, 0, "the request was not in force while the loops ran");
            if *b > 0 {
                assert_eq!(a, b, "the request outlived the loops");
            } else {
                eprintln!("another process holds the CPU latency at 0: release not observable");
            }
        }
        _ => eprintln!(
            "skipped the PM QoS read-back: /dev/cpu_dma_latency cannot be read here ({before:?})"
        ),
    }
}

#[test]
fn the_timed_wait_allocates_nothing_plans_after_learning_and_lockstep_still_equals_the_tasks() {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let timed = |tag, lockstep| LoopSettings {
        wake: WakeStrategy::Timed,
        ..settings(tag, lockstep)
    };
    // Real time: every accepted state and every torque was taken one way
    // or another, the first ones while learning, none by allocating.
    let cfg = case3(400);
    let (plant, records, ctrl) = run_both(&cfg, &timed("timed-rt", false), || {});
    assert_eq!(plant.allocations.total, 0, "{:?}", plant.allocations);
    assert_eq!(ctrl.allocations.total, 0, "{:?}", ctrl.allocations);
    assert_eq!(records.len(), 400);
    let answered = plant.histograms[1].count();
    assert_eq!(plant.counters.deadline_misses + answered, 400);
    let sum = |c: flexloop_ipc::WakeCounts| c.on_time + c.ready + c.early + c.late + c.unplanned;
    let (c, p) = (ctrl.wait.counts(), plant.wait.counts());
    assert_eq!(
        sum(c),
        ctrl.counters.answered + ctrl.counters.rejected_states
    );
    assert_eq!(c.unplanned, u64::from(flexloop_ipc::timed::WARMUP), "{c:?}");
    assert_eq!(sum(p), answered, "{p:?}");
    // The plant's release timer leads: every timed release (all but the
    // handshake's) woke either early, spinning to it, or late.
    let lead = plant.release_lead.expect("a timed loop's timer leads");
    assert_eq!(lead.early + lead.late_wakeups, 399, "{lead:?}");
    assert!(lead.lead_ns() <= flexloop_rt::max_lead_ns(1_000_000));
    // Lockstep: the same records as the tasks stepped in turn.
    let cfg = case3(600);
    let (_, records, ctrl) = run_both(&cfg, &timed("timed-lockstep", true), || {});
    assert_eq!(ctrl.allocations.total, 0, "{:?}", ctrl.allocations);
    let reference = stepped_in_turn::<2, 19, 16, 2, 19, 16>(&cfg);
    assert_eq!(records.len(), reference.len());
    for (k, (a, b)) in records.iter().zip(&reference).enumerate() {
        assert_eq!(task_part(a), *b, "period {k} differs");
    }
}
