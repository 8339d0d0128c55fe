//! The work of a period, apart from what runs it (copper-rs's split of
//! task and runtime): the plant's task (plant, guard, reference: a torque
//! or none in, the period's record out) and the controller's (mesh map,
//! plausibility, law, hold: a state in, a torque or none out). Each is
//! built once from the run's configuration, the one place where meshes
//! and scalars are dispatched, and has no I/O, clock or allocation.
//!
//! The runtimes drive them: the offline simulation (`flexloop::sim`),
//! the plant's and the controller's real-time loops, and
//! [`Lockstep`], the two stepped in turn in one thread. They share
//! every computation of a period, guard included, so a lockstep run of
//! the processes equals the offline one by construction.
//!
//! [`pil`]'s controller task is the exception that proves the split: its
//! law runs on an emulated board over a serial link (processor in the
//! loop), behind the same [`ControllerTask`].

mod controller;
mod lockstep;
pub mod pil;
mod plant;

pub use controller::{ControllerTask, Law, controller_task, state_is_plausible};
pub use lockstep::{Lockstep, Stepped, answer_of};
pub use plant::{PlantTask, Settled, Start, plant_task};
