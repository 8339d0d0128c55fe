//! The board's loop on the host, fed frames as the UART would feed it: a
//! Start builds the law or is refused with the law's reason; each state
//! is answered with the torque the same law computes in-process, bit for
//! bit, in f64 and f32; a state of another mesh is not stepped; the
//! watchdog holds once and the next state resumes.

use core::cell::Cell;
use flexloop_control::{Controller, PaperCase};
use flexloop_firmware::{Board, Clock};
use flexloop_link::{Frame, Payload, Precision, Start, State, Status};
use flexloop_plant::{Plant, PlantConfig};

/// A clock the test moves.
struct TestClock(Cell<u64>);
impl Clock for TestClock {
    const TICKS_PER_US: u64 = 25;
    fn ticks(&self) -> u64 {
        let t = self.0.get();
        self.0.set(t + 1);
        t
    }
}

fn start(precision: Precision) -> Start {
    Start {
        config: PaperCase::MassLowStiffHighRobust.config(),
        elements: 2,
        precision,
        watchdog_us: 20_000,
    }
}

/// Paper case 3's plant at rest where the path starts.
fn rested_plant() -> Plant<2, 19, 16> {
    let mut plant = Plant::<2, 19, 16>::new(PaperCase::arm(), PlantConfig::default()).unwrap();
    let law = Controller::<2, 19, 16>::new(start(Precision::F64).config).unwrap();
    plant.rest_at(&law.trajectory().at(0.0).unwrap().q).unwrap();
    plant
}

fn frame(seq: u32, payload: Payload) -> Frame {
    Frame { seq, payload }
}

fn state_frame(k: u64, t: f64, m: &flexloop_control::Measurement<19>) -> Frame {
    frame(
        k as u32 + 1,
        Payload::State(State {
            k,
            t,
            q: m.q.iter().copied().collect(),
            qd: m.qd.iter().copied().collect(),
            tip: m.tip,
            tip_vel: m.tip_vel,
            hold: None,
        }),
    )
}

/// Case 3 through 30 periods on the board against the same law stepped
/// in-process, each law in its own precision, against its own plant.
fn lockstep(precision: Precision) {
    let clock = TestClock(Cell::new(0));
    let mut board = Board::new();
    let mut out = Vec::new();
    board.take(
        frame(0, Payload::Start(start(precision))),
        &clock,
        &mut |f| out.push(f),
    );
    assert_eq!(
        out.pop().unwrap().payload,
        Payload::Status(Status::Ready { ticks_per_us: 25 })
    );
    let cfg = start(precision).config;
    let law = Controller::<2, 19, 16>::new(cfg).unwrap();
    let mut law32: Controller<2, 19, 16, f32> = law.cast();
    let mut law64 = law;
    let mut plant = rested_plant();
    for k in 0..30u64 {
        let m = plant.measurement();
        let t = k as f64 * cfg.period;
        // The state's first byte came 1,000 ticks before its closing 0.
        let began = clock.0.get();
        board.began(began);
        clock.0.set(began + 1_000);
        board.take(state_frame(k, t, &m), &clock, &mut |f| out.push(f));
        let got = match out.pop().map(|f| f.payload) {
            Some(Payload::Torque(tq)) => tq,
            other => panic!("period {k}: {other:?}"),
        };
        // The board's times of it: the test clock ticks once a reading.
        assert_eq!((got.arrived_ticks, got.receive_ticks), (began, 1_000));
        assert!(
            0 < got.law_ticks && got.law_ticks < got.reply_ticks,
            "{got:?}"
        );
        let want = match precision {
            Precision::F64 => law64.step(t, &m),
            Precision::F32 => law32.step(t, &m),
        };
        assert_eq!(got.k, k);
        let bits = |v: [f64; 3]| v.map(f64::to_bits);
        assert_eq!(bits(got.torque), bits(want.torque), "period {k}");
        assert_eq!(got.stage, want.stage as u8);
        assert_eq!(got.flags, want.flags.0);
        plant.step(&got.torque).unwrap();
    }
    assert_eq!(board.counts().stepped, 30);
    assert!(out.is_empty());
}

#[test]
fn the_board_answers_each_state_with_the_laws_torque_in_f64() {
    lockstep(Precision::F64);
}

#[test]
fn the_board_answers_each_state_with_the_laws_torque_in_f32() {
    lockstep(Precision::F32);
}

#[test]
fn a_bad_start_is_refused_with_the_laws_reason_and_a_wrong_state_is_not_stepped() {
    let clock = TestClock(Cell::new(0));
    let mut board = Board::new();
    let mut out = Vec::new();
    let mut s = start(Precision::F64);
    s.config.gains.gp[1] = -1.0;
    board.take(frame(0, Payload::Start(s)), &clock, &mut |f| out.push(f));
    match &out[0].payload {
        Payload::Status(Status::Refused { reason }) => {
            assert!(reason.contains("gp"), "{reason}");
        }
        other => panic!("{other:?}"),
    }
    let mut s = start(Precision::F64);
    s.elements = 8;
    board.take(frame(1, Payload::Start(s)), &clock, &mut |f| out.push(f));
    assert!(
        matches!(&out[1].payload, Payload::Status(Status::Refused { reason }) if reason.contains("NE = 8"))
    );
    // No law: a state is not stepped, and no watchdog runs.
    let m = flexloop_control::Measurement::<19>::zeros();
    board.take(state_frame(0, 0.0, &m), &clock, &mut |f| out.push(f));
    board.idle(&clock, &mut |f| out.push(f));
    assert_eq!(out.len(), 2);
    // A law, then a state of the NE = 1 mesh (11 coordinates).
    board.take(
        frame(2, Payload::Start(start(Precision::F64))),
        &clock,
        &mut |f| out.push(f),
    );
    let short = Frame {
        seq: 3,
        payload: Payload::State(State {
            k: 0,
            t: 0.0,
            q: [0.0; 11].into_iter().collect(),
            qd: [0.0; 11].into_iter().collect(),
            tip: [1.0, 0.0, 0.5],
            tip_vel: [0.0; 3],
            hold: None,
        }),
    };
    board.take(short, &clock, &mut |f| out.push(f));
    assert_eq!(out.len(), 3, "Ready, and nothing for the short state");
    assert_eq!(board.counts().refused, 2);
    assert_eq!(board.counts().stepped, 0);
    // Sequence numbers count the board's frames.
    let seqs: Vec<u32> = out.iter().map(|f| f.seq).collect();
    assert_eq!(seqs, [0, 1, 2]);
}

#[test]
fn the_watchdog_holds_once_and_the_next_state_resumes_and_the_usage_counts_it() {
    let clock = TestClock(Cell::new(0));
    let mut board = Board::new();
    let mut out = Vec::new();
    board.take(
        frame(0, Payload::Start(start(Precision::F64))),
        &clock,
        &mut |f| out.push(f),
    );
    let plant = rested_plant();
    board.take(
        state_frame(0, 0.0, &plant.measurement()),
        &clock,
        &mut |f| out.push(f),
    );
    assert!(matches!(out.last().unwrap().payload, Payload::Torque(_)));
    // Just within the watchdog's 20 ms: nothing.
    clock.0.set(clock.0.get() + 20_000 * 25 - 10);
    board.idle(&clock, &mut |f| out.push(f));
    assert_eq!(out.len(), 2);
    // Past it: one hold, said once.
    clock.0.set(clock.0.get() + 100);
    for _ in 0..5 {
        board.idle(&clock, &mut |f| out.push(f));
    }
    assert_eq!(out.len(), 3);
    assert_eq!(out[2].payload, Payload::Status(Status::Hold { last_k: 0 }));
    board.take(
        state_frame(1, 1e-3, &plant.measurement()),
        &clock,
        &mut |f| out.push(f),
    );
    assert_eq!(out[3].payload, Payload::Status(Status::Resumed { k: 1 }));
    assert!(matches!(out[4].payload, Payload::Torque(t) if t.k == 1));
    assert_eq!(board.counts().holds, 1);
    // A Query is its glue's to answer (the stack is the glue's to read):
    // the board takes it without a word, and its usage says what it did,
    // numbered as its next frame.
    board.take(frame(5, Payload::Query), &clock, &mut |f| out.push(f));
    assert_eq!(out.len(), 5);
    board.usage(1234, 4096, &mut |f| out.push(f));
    assert_eq!(
        out[5].payload,
        Payload::Status(Status::Usage {
            stack_bytes: 1234,
            stack_size: 4096,
            stepped: 2,
            refused: 0,
            holds: 1,
        })
    );
    assert_eq!(out[5].seq, out[4].seq + 1);
}

/// After the plant's safe-mode stop the state carries the hold point: the
/// board answers with the law's hold, as the host's task does.
#[test]
fn a_state_with_a_hold_point_is_answered_with_the_laws_hold() {
    let clock = TestClock(Cell::new(0));
    let mut board = Board::new();
    let mut out = Vec::new();
    board.take(
        frame(0, Payload::Start(start(Precision::F64))),
        &clock,
        &mut |f| out.push(f),
    );
    let cfg = start(Precision::F64).config;
    let law = Controller::<2, 19, 16>::new(cfg).unwrap();
    let plant = rested_plant();
    let mut host = law;
    let m = plant.measurement();
    let hold_q = [0.1, -0.2, 0.3];
    let mut f = state_frame(5, 5e-3, &m);
    if let Payload::State(s) = &mut f.payload {
        s.hold = Some(hold_q);
    }
    board.take(f, &clock, &mut |f| out.push(f));
    let want = host.hold(&hold_q, &m);
    match out.last().unwrap().payload {
        Payload::Torque(t) => {
            assert_eq!(t.torque.map(f64::to_bits), want.torque.map(f64::to_bits));
        }
        ref other => panic!("{other:?}"),
    }
}

/// A state sent again (its torque was lost on the way) is answered with
/// the same torque, and the law is not stepped twice.
#[test]
fn a_repeated_state_gets_the_same_torque_unstepped() {
    let clock = TestClock(Cell::new(0));
    let mut board = Board::new();
    let mut out = Vec::new();
    board.take(
        frame(0, Payload::Start(start(Precision::F64))),
        &clock,
        &mut |f| out.push(f),
    );
    let plant = rested_plant();
    let m = plant.measurement();
    board.began(100);
    clock.0.set(200);
    board.take(state_frame(0, 0.0, &m), &clock, &mut |f| out.push(f));
    board.began(clock.ticks());
    board.take(state_frame(0, 0.0, &m), &clock, &mut |f| out.push(f));
    let torques: Vec<_> = out
        .iter()
        .filter_map(|f| match f.payload {
            Payload::Torque(t) => Some(t),
            _ => None,
        })
        .collect();
    assert_eq!(torques.len(), 2);
    let [first, again] = [torques[0], torques[1]];
    assert_eq!(
        first.torque.map(f64::to_bits),
        again.torque.map(f64::to_bits)
    );
    // The answer again carries the repeated state's times, and the law's
    // cost of the one step.
    assert_eq!((first.arrived_ticks, first.receive_ticks), (100, 100));
    assert!(again.arrived_ticks > first.arrived_ticks + u64::from(first.reply_ticks));
    assert_eq!(again.law_ticks, first.law_ticks);
    assert_eq!((board.counts().stepped, board.counts().repeated), (1, 1));
}
