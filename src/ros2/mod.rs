//! A run for ROS 2 tools: the arm as a URDF ([`urdf`]), and a recording
//! exported to a rosbag2 directory ([`export`]) that `ros2 bag play`,
//! RViz and Foxglove read: joint states, the reference, `/tf` with the
//! flexible links bent, the URDF as `/robot_description`, the tip, and the
//! run's events as diagnostics (docs/recording.md, "Replaying a run in
//! ROS 2").
//!
//! ```no_run
//! let out = flexloop::ros2::export::export(
//!     "results/default/run.mcap".as_ref(),
//!     "results/default-ros2".as_ref(),
//!     &flexloop::ros2::export::TfOptions::default(),
//! )?;
//! for (topic, n) in &out.counts {
//!     println!("{topic}: {n} messages");
//! }
//! # Ok::<(), anyhow::Error>(())
//! ```

pub mod bag;
pub mod export;
pub mod frames;
pub mod msgs;
pub mod urdf;
