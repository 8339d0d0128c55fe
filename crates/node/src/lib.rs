#![doc = include_str!("../README.md")]

mod announce;
pub mod config;
mod controller_loop;
pub mod inject;
pub mod outputs;
mod plant_loop;
pub mod record;
pub mod safety;

pub use config::{LoopSettings, RunConfig, build, build_controller, build_plant, reference_helix};
pub use controller_loop::run_controller;
pub use outputs::{
    ControllerCounters, ControllerEnd, ControllerOutput, Event, LoopAllocations, MAX_EVENTS,
    PlantCounters, PlantOutput,
};
pub use plant_loop::run_plant;
pub use record::{Sample, fill_sample};

/// Sleeps for a fault's stall or delay (fault injection only).
fn sleep_ns(ns: u64) {
    if ns > 0 {
        std::thread::sleep(std::time::Duration::from_nanos(ns));
    }
}
