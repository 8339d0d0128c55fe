//! The controller's loop on a thread, over real iceoryx2 services (a
//! unique instance), fed by this test acting as the plant: genuine states
//! of a plant run with corrupt and foreign ones between them. Every
//! genuine state is answered, no torque answers any other, and the
//! controller ends at the genuine plant's goodbye. No test asserts a
//! latency: each hostile state is waited for (its refusal event) before
//! the next state goes out, so that none overwrites another in the
//! controller's buffer.

mod common;
use common::case3;

use flexloop_ipc::{
    AwaitedTorque, PlantPorts, Recorded, RecorderPorts, WakeStrategy, monotonic_ns,
};
use flexloop_msgs::{
    PLANT_DONE, PlantState, RunEvent, SOURCE_CONTROLLER, TorqueCommand, event_kind,
};
use flexloop_node::inject::FaultSpec;
use flexloop_node::task::{Start, plant_task};
use flexloop_node::{ControllerEnd, LoopSettings, run_controller};
use flexloop_rt::RtRequest;
use std::time::{Duration, Instant};

const PERIOD: f64 = 1e-3;
/// States sent, fewer than the run's periods: the goodbye ends it.
const CYCLES: usize = 40;

fn settings(instance: &str) -> LoopSettings {
    LoopSettings {
        instance: instance.to_owned(),
        deadline_ns: 500_000,
        wake: WakeStrategy::Event,
        lockstep: true,
        liveness_ns: 20_000_000_000,
        rt: RtRequest::none(),
        inject: FaultSpec::default(),
        wait_for_plant: false,
        announce: String::new(),
        pil: None,
        null_law: false,
    }
}

/// The plant's side of the test: its ports, a recorder's (to see the
/// controller's torques and events), the plant run's epoch.
struct FakePlant {
    ports: PlantPorts,
    seen: RecorderPorts,
    epoch: u64,
    torques: Vec<TorqueCommand>,
    refusals: Vec<u32>,
}

impl FakePlant {
    /// Drains what the controller published so far.
    fn drain(&mut self) {
        let (torques, refusals) = (&mut self.torques, &mut self.refusals);
        self.seen
            .drain(|r| match r {
                Recorded::Torque(t) => torques.push(t),
                Recorded::Event(RunEvent {
                    source: SOURCE_CONTROLLER,
                    kind: event_kind::STATE_REJECTED,
                    value,
                    ..
                }) => refusals.push(value as u32),
                _ => {}
            })
            .unwrap();
    }

    /// Publishes `st` now and waits for its torque.
    fn genuine(&mut self, st: &mut PlantState) -> TorqueCommand {
        let deadline = Instant::now() + Duration::from_secs(20);
        loop {
            st.publish_ns = monotonic_ns();
            self.ports.publish_state(st).unwrap();
            let want = AwaitedTorque {
                seq: st.seq,
                epoch: self.epoch,
                last_accepted: st.seq.checked_sub(1),
            };
            let slice = monotonic_ns() + 10_000_000;
            let w = self
                .ports
                .wait_torque(want, Some(slice), WakeStrategy::Event)
                .unwrap();
            if let Some(t) = w.torque {
                return t;
            }
            // The handshake: state 0 again until the controller is there.
            assert!(
                st.seq == 0 && Instant::now() < deadline,
                "state {} not answered",
                st.seq
            );
        }
    }

    /// Publishes `st` and waits until the controller has refused it.
    fn hostile(&mut self, st: &PlantState) {
        let before = self.refusals.len();
        self.ports.publish_state(st).unwrap();
        let deadline = Instant::now() + Duration::from_secs(20);
        while self.refusals.len() == before {
            assert!(Instant::now() < deadline, "not refused: {st:?}");
            std::thread::sleep(Duration::from_millis(1));
            self.drain();
        }
    }
}

/// `st` as period `seq` (its time made to match), published at `now`.
fn like(st: &PlantState, seq: u64, now: u64) -> PlantState {
    let mut s = *st;
    s.seq = seq;
    s.t = seq as f64 * PERIOD;
    s.publish_ns = now;
    s
}

#[test]
fn corrupt_and_foreign_states_leave_the_controller_serving_the_real_plant() {
    let instance = format!("node-judged-{}", std::process::id());
    let cfg = case3(1000);
    let set = settings(&instance);
    let mut task = plant_task(&cfg, Start::StaticDeflection).unwrap();
    let mut plant = FakePlant {
        ports: PlantPorts::create(&instance).unwrap(),
        seen: RecorderPorts::create(&instance).unwrap(),
        epoch: monotonic_ns(),
        torques: Vec::new(),
        refusals: Vec::new(),
    };
    let state = |task: &mut Box<dyn flexloop_node::task::PlantTask>, k: u64, epoch: u64| {
        let mut st = PlantState {
            epoch,
            ..PlantState::default()
        };
        task.state(k, &mut st);
        st
    };
    let out = std::thread::scope(|s| {
        let ctrl = s.spawn(|| run_controller(&cfg, &set));
        let epoch = plant.epoch;
        for k in 0..CYCLES as u64 {
            let mut st = state(&mut task, k, epoch);
            let t = plant.genuine(&mut st);
            assert_eq!((t.plant_epoch, t.seq), (epoch, k));
            if k == 10 {
                let now = monotonic_ns();
                let like = |seq: u64| like(&st, seq, now);
                // A huge period number, its time made to match.
                plant.hostile(&like(1 << 40));
                // The largest: seq + 1 would overflow.
                plant.hostile(&like(u64::MAX));
                // A huge one with the done flag: not the end.
                plant.hostile(&PlantState {
                    flags: PLANT_DONE,
                    ..like(1 << 40)
                });
                // An older plant run, at its handshake, and its goodbye.
                let old = PlantState {
                    epoch: epoch - 1,
                    ..like(0)
                };
                plant.hostile(&old);
                plant.hostile(&PlantState {
                    flags: PLANT_DONE,
                    ..old
                });
                // A newer one, mid-run, while this plant is alive.
                plant.hostile(&PlantState {
                    epoch: now - 1,
                    ..like(5)
                });
                // A period number whose time does not match.
                plant.hostile(&PlantState {
                    seq: k + 1_000,
                    ..st
                });
                // A publish time in the future.
                plant.hostile(&PlantState {
                    publish_ns: u64::MAX,
                    ..like(k + 1)
                });
            }
        }
        // The genuine goodbye ends it.
        let mut bye = state(&mut task, CYCLES as u64, epoch);
        bye.flags |= PLANT_DONE;
        bye.publish_ns = monotonic_ns();
        plant.ports.publish_state(&bye).unwrap();
        ctrl.join().unwrap().expect("controller loop")
    });
    plant.drain();
    assert_eq!(out.ended, ControllerEnd::Finished);
    let n = &out.counters;
    assert_eq!(n.answered, CYCLES as u64);
    assert_eq!(n.plants_seen, 1);
    assert_eq!(n.gaps, 0);
    assert_eq!(n.rejected_states, 8);
    let r = n.refused;
    assert_eq!(
        (r.jump, r.old_epoch, r.unannounced_epoch, r.time, r.clock),
        (3, 2, 1, 1, 1),
        "{r:?}"
    );
    assert_eq!(
        n.last_state.map(|(e, k, _)| (e, k)),
        Some((plant.epoch, CYCLES as u64 - 1))
    );
    // Every torque answers a genuine state, each once.
    let answered: Vec<(u64, u64)> = plant
        .torques
        .iter()
        .map(|t| (t.plant_epoch, t.seq))
        .collect();
    let genuine: Vec<(u64, u64)> = (0..CYCLES as u64).map(|k| (plant.epoch, k)).collect();
    assert_eq!(answered, genuine);
}
