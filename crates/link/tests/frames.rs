//! The link's frames on a line that loses, damages and cuts bytes: every
//! frame handed on is one that was sent, whole; what was lost or damaged
//! is counted; the largest frame fits [`MAX_WIRE`].

use flexloop_control::PaperCase;
use flexloop_link::{
    Counts, Decoder, Frame, LinkError, MAX_COORDS, MAX_WIRE, Payload, Precision, Start, State,
    Status, Torque, encode,
};

/// A tiny deterministic generator (xorshift64*), so failures reproduce.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

fn state(k: u64, coords: usize) -> State {
    let f = |i: usize| (k as f64).mul_add(1e-3, i as f64 * 0.25) - 0.5;
    State {
        k,
        t: k as f64 * 1e-3,
        q: (0..coords).map(f).collect(),
        qd: (0..coords).map(|i| -f(i)).collect(),
        tip: [1.0, f64::MIN_POSITIVE, -0.0],
        tip_vel: [0.0, 1e300, -3.5],
        hold: (k % 2 == 1).then_some([0.5, -0.25, 1e-9]),
    }
}

fn frames(n: u32) -> Vec<Frame> {
    (0..n)
        .map(|seq| {
            let payload = match seq % 4 {
                0 => Payload::State(state(u64::from(seq), 19)),
                1 => Payload::Torque(Torque {
                    k: u64::from(seq),
                    torque: [1.5, -2.25, f64::from(seq)],
                    stage: 1,
                    flags: seq,
                    law_ticks: 12_345,
                    arrived_ticks: u64::from(seq) << 36,
                    receive_ticks: 600_000,
                    reply_ticks: 20_000,
                }),
                2 => Payload::Status(Status::Hold {
                    last_k: u64::from(seq),
                }),
                _ => Payload::State(state(u64::from(seq), MAX_COORDS)),
            };
            Frame { seq, payload }
        })
        .collect()
}

fn wire(f: &Frame) -> Vec<u8> {
    let mut buf = [0u8; MAX_WIRE];
    let n = encode(f, &mut buf).unwrap();
    buf[..n].to_vec()
}

#[test]
fn every_kind_of_frame_comes_back_as_it_went_and_the_largest_fits() {
    let start = Frame {
        seq: 0,
        payload: Payload::Start(Start {
            config: PaperCase::MassLowStiffHighRobust.config(),
            elements: 2,
            precision: Precision::F64,
            watchdog_us: 20_000,
        }),
    };
    let mut all = vec![start];
    all.extend(frames(8));
    all.push(Frame {
        seq: 0,
        payload: Payload::Status(Status::Refused {
            reason: "controller model: a length is not positive"
                .try_into()
                .unwrap(),
        }),
    });
    all.push(Frame {
        seq: 0,
        payload: Payload::Query,
    });
    all.push(Frame {
        seq: 0,
        payload: Payload::Status(Status::Usage {
            stack_bytes: 91_564,
            stack_size: 4 << 20,
            stepped: u64::MAX,
            refused: 1,
            holds: 2,
        }),
    });
    for (i, f) in all.iter_mut().enumerate() {
        f.seq = i as u32;
    }
    let mut rx = Decoder::new();
    for f in &all {
        let bytes = wire(f);
        assert_eq!(*bytes.last().unwrap(), 0, "closed by a 0");
        assert!(!bytes[..bytes.len() - 1].contains(&0), "no 0 inside");
        let got: Vec<Frame> = bytes.iter().filter_map(|&b| rx.push(b)).collect();
        assert_eq!(got, std::slice::from_ref(f));
    }
    // The largest frame: a state of the finest mesh.
    let largest = wire(&Frame {
        seq: u32::MAX,
        payload: Payload::State(state(u64::MAX, MAX_COORDS)),
    });
    assert!(largest.len() <= MAX_WIRE, "{} bytes", largest.len());
    assert!(largest.len() > MAX_WIRE / 2, "MAX_WIRE is not far off");
    let mut small = [0u8; 16];
    assert_eq!(encode(&all[1], &mut small), Err(LinkError::BufferFull));
    assert_eq!(rx.counts().bad + rx.counts().lost, 0);
}

/// 2,000 frames over a line that drops whole frames, flips bits, and
/// inserts or deletes bytes: no frame is ever handed on that was not
/// sent as it is, and sent = handed on + lost.
#[test]
fn a_damaged_line_hands_on_only_whole_frames_and_counts_the_rest() {
    let sent = frames(2000);
    let mut rng = Rng(0x1234_5678_9abc_def1);
    let mut line = Vec::new();
    let (mut dropped, mut damaged) = (0, 0);
    for (i, f) in sent.iter().enumerate() {
        let mut bytes = wire(f);
        let last = i == 0 || i == sent.len() - 1;
        match rng.below(10) {
            0 if !last => {
                dropped += 1;
                continue;
            }
            1 if !last => {
                let at = rng.below(bytes.len() as u64 - 1) as usize;
                bytes[at] ^= 1 << rng.below(8);
                damaged += 1;
            }
            2 if !last => {
                let at = rng.below(bytes.len() as u64 - 1) as usize;
                bytes.remove(at);
                damaged += 1;
            }
            3 if !last => {
                let at = rng.below(bytes.len() as u64 - 1) as usize;
                bytes.insert(at, rng.next() as u8);
                damaged += 1;
            }
            _ => {}
        }
        line.extend(bytes);
    }
    let mut rx = Decoder::new();
    let got: Vec<Frame> = line.iter().filter_map(|&b| rx.push(b)).collect();
    for g in &got {
        assert_eq!(g, &sent[g.seq as usize], "a frame handed on is one sent");
    }
    let c: Counts = rx.counts();
    assert_eq!(c.frames, got.len() as u64);
    assert_eq!(c.frames + c.lost, sent.len() as u64, "{c:?}");
    assert_eq!(c.restarted, 0);
    // Each damaged frame is refused, as one piece or two (a byte turned
    // 0 splits it), and a damaged closing 0 can cost its neighbour too.
    assert!(
        c.bad >= 1 && c.bad <= 2 * damaged,
        "{c:?}, {damaged} damaged"
    );
    let intact = sent.len() as u64 - dropped - damaged;
    assert!(c.frames >= intact - damaged && c.frames <= intact, "{c:?}");
}

#[test]
fn a_run_without_an_end_is_dropped_and_the_next_frame_taken() {
    let mut rx = Decoder::new();
    for _ in 0..(MAX_WIRE + 10) {
        assert!(rx.push(0x55).is_none());
    }
    assert!(rx.push(0).is_none());
    let f = &frames(2)[1];
    let got: Vec<Frame> = wire(f).iter().filter_map(|&b| rx.push(b)).collect();
    assert_eq!(got, std::slice::from_ref(f));
    // Idle 0s between frames are nothing; a sender that starts again from
    // 0 is counted as restarted, not as four billion lost.
    for _ in 0..3 {
        assert!(rx.push(0).is_none());
    }
    let again = Frame {
        seq: 0,
        ..f.clone()
    };
    assert_eq!(wire(&again).iter().filter_map(|&b| rx.push(b)).count(), 1);
    let c = rx.counts();
    assert_eq!(
        (c.overlong, c.bad, c.frames, c.lost, c.restarted),
        (1, 0, 2, 0, 1)
    );
}
