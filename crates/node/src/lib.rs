#![doc = include_str!("../README.md")]

mod announce;
pub mod config;
mod controller_loop;
pub mod inject;
pub mod judge;
pub mod outputs;
mod plant_loop;
pub mod record;
pub mod safety;
pub mod sink;
pub mod task;

pub use config::{LoopSettings, RunConfig, build_controller, build_plant, reference_helix};
pub use controller_loop::{LINK_HOPS, run_controller};
pub use flexloop_msgs::PeriodRecord;
pub use outputs::{
    ControllerCounters, ControllerEnd, ControllerOutput, Event, LoopAllocations, MAX_EVENTS,
    PlantCounters, PlantOutput,
};
pub use plant_loop::run_plant;
pub use record::fill_record;
pub use sink::{Discard, RecordSink};

/// Sleeps for a fault's stall or delay (fault injection only).
fn sleep_ns(ns: u64) {
    if ns > 0 {
        std::thread::sleep(std::time::Duration::from_nanos(ns));
    }
}
