//! `flexloop export ros2`: a recording read front to back, once, into a
//! rosbag2 directory ([`Bag`]), holding one message at a time.
//!
//! Every period's state becomes `/joint_states` (measured joints, the
//! torque applied as effort), `/flexloop/joint_states_desired` (the
//! reference), and the tip and desired tip as points; every
//! [`TfOptions::rate_hz`]-th of a second of the plant's clock, `/tf`
//! places each URDF link, the flexible links bent as the state says; the
//! plant's announced scenario gives `/robot_description` (the URDF,
//! latched) and `/tf_static`; the run's events become `/diagnostics`.
//! Each message is stamped, in its header and as its log time, with the
//! recording's log time: the plant's clock mapped to the wall clock at the
//! run's start.

use super::bag::{Bag, Qos, TopicId};
use super::frames::{ArmFrames, arm_frames};
use super::msgs::{self, Header, Time, Type};
use super::urdf;
use crate::scenario::Scenario;
use anyhow::{Context, Result, anyhow, bail};
use flexloop_recorder::{Channel, Reader, printable};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// The display rate of `/tf` when none is given, Hz.
pub const DEFAULT_TF_RATE_HZ: f64 = 50.0;

/// The highest `/tf` rate accepted, Hz (the loop's own rate is the
/// finest there is; beyond a display's rate it only grows the bag).
pub const MAX_TF_RATE_HZ: f64 = 1000.0;

/// What to export.
#[derive(Debug, Clone)]
pub struct TfOptions {
    /// `/tf` messages per second of the plant's clock.
    pub rate_hz: f64,
}

impl Default for TfOptions {
    fn default() -> Self {
        Self {
            rate_hz: DEFAULT_TF_RATE_HZ,
        }
    }
}

/// What an export wrote, and what it found.
#[derive(Debug, Clone)]
pub struct Exported {
    /// The bag's directory.
    pub dir: PathBuf,
    /// Messages per topic, in the order declared.
    pub counts: Vec<(&'static str, u64)>,
    /// What the reader of the bag should know (an unfinished recording,
    /// no announced scenario, a damaged file); one line each.
    pub notes: Vec<String>,
    /// Where a damaged recording stopped the export (the bag holds what
    /// came before it).
    pub damage: Option<String>,
}

/// The export's topics.
pub const TOPICS: [(&str, Type, Qos); 8] = [
    ("/robot_description", Type::String, Qos::Latched),
    ("/tf_static", Type::TfMessage, Qos::Latched),
    ("/joint_states", Type::JointState, Qos::Stream),
    (
        "/flexloop/joint_states_desired",
        Type::JointState,
        Qos::Stream,
    ),
    ("/tf", Type::TfMessage, Qos::Stream),
    ("/flexloop/tip", Type::PointStamped, Qos::Stream),
    ("/flexloop/tip_desired", Type::PointStamped, Qos::Stream),
    ("/diagnostics", Type::DiagnosticArray, Qos::Stream),
];

/// The frame the arm stands in: `/tf_static` places `base_link` in it.
pub const WORLD: &str = "world";

struct Writer {
    bag: Bag,
    ids: Vec<TopicId>,
    frames: Option<Box<dyn ArmFrames>>,
    tf_every_s: f64,
    /// The plant's time of the next `/tf`, and the epoch it counts in.
    next_tf: Option<(u64, f64)>,
    described: bool,
    states: u64,
}

fn header(ns: u64, frame: &str) -> Header {
    Header {
        stamp: Time::from_ns(ns),
        frame_id: frame.into(),
    }
}

fn point(p: [f64; 3]) -> msgs::Point {
    msgs::Point {
        x: p[0],
        y: p[1],
        z: p[2],
    }
}

fn transform(
    parent: &str,
    child: &str,
    ns: u64,
    pose: &nalgebra::Isometry3<f64>,
) -> msgs::TransformStamped {
    let t = pose.translation.vector;
    let r = pose.rotation;
    msgs::TransformStamped {
        header: header(ns, parent),
        child_frame_id: child.into(),
        transform: msgs::Transform {
            translation: msgs::Vector3 {
                x: t.x,
                y: t.y,
                z: t.z,
            },
            rotation: msgs::Quaternion {
                x: r.i,
                y: r.j,
                z: r.k,
                w: r.w,
            },
        },
    }
}

/// The level of a run event: a miss, a rejection, a gap or safe mode is
/// a warning; everything else is news.
fn level(kind: &str) -> u8 {
    match kind {
        "safe_mode" => msgs::ERROR,
        "deadline_miss" | "state_gap" | "state_rejected" => msgs::WARN,
        _ => msgs::OK,
    }
}

impl Writer {
    fn write<T: serde::Serialize>(&mut self, topic: usize, ns: u64, m: &T) -> Result<()> {
        self.bag.write(self.ids[topic], ns, &msgs::encode(m))
    }

    /// The plant's announcement: the URDF and the static frame, once,
    /// and the frames of its arm.
    fn config(&mut self, v: &Value, ns: u64, notes: &mut Vec<String>) -> Result<()> {
        if self.described {
            return Ok(());
        }
        let scenario = v["config"]
            .get("scenario")
            .ok_or_else(|| anyhow!("the plant did not announce its scenario"))
            .and_then(|s| {
                serde_json::from_value::<Scenario>(s.clone())
                    .context("the plant's announced scenario does not read")
            });
        let scenario = match scenario {
            Ok(s) => s,
            Err(e) => {
                notes.push(format!(
                    "{e:#}: no /robot_description, /tf_static or /tf in the bag"
                ));
                self.described = true;
                return Ok(());
            }
        };
        let cfg = scenario.to_config()?;
        self.frames = Some(arm_frames(cfg.plant, cfg.plant_elements)?);
        let data = urdf::urdf(&scenario)?;
        self.write(0, ns, &msgs::StringMsg { data })?;
        let identity = nalgebra::Isometry3::identity();
        let fixed = msgs::TfMessage {
            transforms: vec![transform(WORLD, urdf::BASE, ns, &identity)],
        };
        self.write(1, ns, &fixed)?;
        self.described = true;
        Ok(())
    }

    fn state(&mut self, v: &Value, ns: u64) -> Result<()> {
        let r = crate::report::sample_of(v);
        self.states += 1;
        let names: Vec<String> = urdf::JOINTS.iter().map(|s| s.to_string()).collect();
        let measured = msgs::JointState {
            header: header(ns, ""),
            name: names.clone(),
            position: r.q.to_vec(),
            velocity: r.qd.to_vec(),
            effort: r.torque.to_vec(),
        };
        self.write(2, ns, &measured)?;
        let desired = msgs::JointState {
            header: header(ns, ""),
            name: names,
            position: r.q_des.to_vec(),
            velocity: r.qd_des.to_vec(),
            effort: Vec::new(),
        };
        self.write(3, ns, &desired)?;
        let base = urdf::BASE;
        let tip = msgs::PointStamped {
            header: header(ns, base),
            point: point(r.tip),
        };
        self.write(5, ns, &tip)?;
        let tip_des = msgs::PointStamped {
            header: header(ns, base),
            point: point(r.tip_des),
        };
        self.write(6, ns, &tip_des)?;
        // /tf at the display rate of the plant's clock, from each plant's
        // (epoch's) first state.
        let due = match self.next_tf {
            // 1 ns of slack: t and the grid are sums of rounded steps.
            Some((epoch, next)) if epoch == r.epoch => r.t >= next - 1e-9,
            _ => true,
        };
        if let (true, Some(frames)) = (due, &self.frames) {
            let transforms = frames
                .joint_poses(&r)
                .iter()
                .map(|j| transform(&j.parent, &j.child, ns, &j.pose))
                .collect();
            self.write(4, ns, &msgs::TfMessage { transforms })?;
            let last = match self.next_tf {
                Some((epoch, next)) if epoch == r.epoch => next,
                _ => r.t,
            };
            // The next one at the next multiple of the interval, so a
            // late state does not shift the grid.
            let steps = ((r.t - last + 1e-9) / self.tf_every_s).floor().max(0.0) + 1.0;
            self.next_tf = Some((r.epoch, last + steps * self.tf_every_s));
        }
        Ok(())
    }

    fn event(&mut self, v: &Value, ns: u64) -> Result<()> {
        let text = |k: &str| match &v[k] {
            Value::String(s) => s.clone(),
            Value::Null => String::new(),
            other => other.to_string(),
        };
        let kind = text("kind");
        let source = text("source");
        let message = match text("text") {
            t if t.is_empty() => kind.clone(),
            t => t,
        };
        let values = ["kind", "seq", "cycle", "t", "value"]
            .into_iter()
            .map(|k| msgs::KeyValue {
                key: k.into(),
                value: text(k),
            })
            .collect();
        let m = msgs::DiagnosticArray {
            header: header(ns, ""),
            status: vec![msgs::DiagnosticStatus {
                level: level(&kind),
                name: format!("flexloop/{source}"),
                message,
                hardware_id: source,
                values,
            }],
        };
        self.write(7, ns, &m)
    }
}

/// Exports the recording at `recording` (a file, a directory of pieces,
/// or a run's directory) into a new rosbag2 directory `out`.
///
/// # Errors
/// `out` exists; the recording does not open or holds no flexloop state;
/// a file cannot be written. A damaged recording is exported up to the
/// damage and reported in [`Exported::damage`], not as an error.
pub fn export(recording: &Path, out: &Path, tf: &TfOptions) -> Result<Exported> {
    if !(tf.rate_hz > 0.0 && tf.rate_hz <= MAX_TF_RATE_HZ) {
        bail!(
            "--tf-rate must be above 0 and at most {MAX_TF_RATE_HZ} Hz, not {}",
            tf.rate_hz
        );
    }
    let mut reader = Reader::open(recording)?;
    let mut bag = Bag::create(out)?;
    let mut ids = Vec::new();
    for (name, kind, qos) in TOPICS {
        ids.push(bag.topic(name, kind, qos)?);
    }
    let mut w = Writer {
        bag,
        ids,
        frames: None,
        tf_every_s: 1.0 / tf.rate_hz,
        next_tf: None,
        described: false,
        states: 0,
    };
    let mut notes = Vec::new();
    let mut failure = None;
    for m in reader.by_ref() {
        let m = match m {
            Ok(m) => m,
            Err(e) => {
                failure = Some(printable(&format!("{e:#}")));
                break;
            }
        };
        if !matches!(
            m.channel,
            Channel::State | Channel::Config | Channel::Events
        ) {
            continue;
        }
        let v: Value = match serde_json::from_slice(&m.data) {
            Ok(v) => v,
            Err(e) => {
                failure = Some(format!(
                    "a message on {} is not JSON: {e}",
                    m.channel.topic()
                ));
                break;
            }
        };
        match m.channel {
            Channel::Config if v["source"] == "plant" => w.config(&v, m.log_time, &mut notes)?,
            Channel::State => w.state(&v, m.log_time)?,
            Channel::Events => w.event(&v, m.log_time)?,
            _ => {}
        }
    }
    let info = reader.info().clone();
    let damage = info.damaged.as_ref().map(ToString::to_string).or(failure);
    if w.states == 0 {
        let dir = out.display().to_string();
        // Nothing to keep.
        w.bag.abandon();
        match damage {
            Some(d) => bail!("{d}; no state before it: {dir} not written"),
            None => bail!(
                "{} holds no flexloop state messages (not a flexloop recording, or one of no period); {dir} not written",
                recording.display()
            ),
        }
    }
    if !w.described {
        notes.push(
            "the recording holds no plant configuration (it begins mid-run without one): no /robot_description, /tf_static or /tf in the bag".into(),
        );
    }
    if !info.finished && info.damaged.is_none() {
        notes.push(match &info.cut_off {
            Some(why) => format!(
                "the recording is unfinished ({why}): exported the {} states it holds",
                w.states
            ),
            None => format!(
                "the recording is unfinished (its recorder did not close it): exported the {} states it holds",
                w.states
            ),
        });
    }
    if info.sequence_gaps > 0 {
        notes.push(format!(
            "{} messages are missing from the recording (its sequence numbers skip)",
            info.sequence_gaps
        ));
    }
    let counts = TOPICS
        .iter()
        .zip(&w.ids)
        .map(|((name, ..), id)| (*name, w.bag.count(*id)))
        .collect();
    let dir = w.bag.finish()?;
    Ok(Exported {
        dir,
        counts,
        notes,
        damage,
    })
}
