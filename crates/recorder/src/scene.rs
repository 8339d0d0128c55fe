//! The run drawn for Foxglove's 3D panel: the arm as it is (its links
//! with their deflection), the desired tip path and the tip's path, as
//! Foxglove's well-known `foxglove.SceneUpdate` (protobuf, from the
//! Foxglove SDK), on three channels of their own.
//!
//! Each message is whole: the arm's message holds the whole arm, the
//! paths' messages the whole path. Foxglove shows the last message of each
//! topic at the playhead, so the picture is right after a seek, and a
//! live viewer who connects late gets the desired path within a second.
//!
//! The recorder knows messages, not arms: the geometry comes from an
//! [`ArmGeometry`] built, by a [`GeometryFactory`] the application gives,
//! from the configuration the plant announced (its model and trajectory).

use crate::channels::Channel;
use flexloop_live::Thinner;
use flexloop_msgs::PeriodRecord;
use foxglove::Encode;
use foxglove::messages::{
    Color, LinePrimitive, Point3, Pose, Quaternion, SceneEntity, SceneUpdate, SpherePrimitive,
    TextPrimitive, Timestamp, Vector3, line_primitive,
};
use std::sync::Arc;

/// The frame of every entity: the arm's base frame, z up (gravity acts
/// along -z0), m.
pub const FRAME: &str = "world";

/// How often the tip's path is written, once per this many ns of log
/// time (10 Hz; it grows by one point per arm frame).
pub const TIP_PATH_NS: u64 = 100_000_000;

/// How often the desired path is written again, once per this many ns of
/// log time (and at each plant's start).
pub const DESIRED_NS: u64 = 1_000_000_000;

/// Most points the tip's path keeps: beyond, every other point is dropped
/// and the path samples half as often from then on (a long run stays one
/// bounded message).
pub const TIP_PATH_POINTS: usize = 1000;

/// The arm in one recorded state, in [`FRAME`], m.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ArmShape {
    /// The centreline, from the base up link 1, along link 2 and link 3,
    /// each deflected as the state says, to the tip.
    pub centreline: Vec<[f64; 3]>,
    /// The same line with each point's distance from where the rigid arm
    /// (no deflection) would put it multiplied by `exaggeration`: the true
    /// deflection is millimetres on metre-long links.
    pub exaggerated: Vec<[f64; 3]>,
    /// How many times `exaggerated` magnifies the deflection.
    pub exaggeration: f64,
    /// The three joints (hub 1 at the base, hubs 2 and 3).
    pub joints: [[f64; 3]; 3],
    /// The tip of link 3 (the payload).
    pub tip: [f64; 3],
}

/// What the scene needs to know of the arm.
pub trait ArmGeometry: Send {
    /// The arm's shape in the state `r` records.
    fn shape(&self, r: &PeriodRecord) -> ArmShape;
    /// The desired tip path over the whole trajectory.
    fn desired_path(&self) -> Vec<[f64; 3]>;
}

/// Builds the [`ArmGeometry`] of the arm a plant announced: the argument
/// is the plant's configuration (the `config` object of its
/// `/flexloop/config` message). An error leaves the run without a 3D
/// scene (the recorder says so once); everything else is recorded.
pub type GeometryFactory =
    dyn Fn(&serde_json::Value) -> anyhow::Result<Box<dyn ArmGeometry>> + Send + Sync;

/// The scene's messages, made from what the recorder receives.
pub(crate) struct Scene {
    factory: Arc<GeometryFactory>,
    geometry: Option<Box<dyn ArmGeometry>>,
    desired: Vec<[f64; 3]>,
    /// Arm frames: the first record of each slot of this many ns of log
    /// time.
    frame_ns: u64,
    /// Which records make an arm frame, a tip path, a desired path (the
    /// live view's rule: the first of each slot of log time).
    frames_at: Thinner,
    paths_at: Thinner,
    desired_at: Thinner,
    path: Vec<[f64; 3]>,
    /// One arm frame in `stride` adds a point to the path.
    stride: usize,
    frames: usize,
    /// The last record, and whether its frame was written.
    last: Option<(PeriodRecord, u64, bool)>,
    /// Why there is no scene, once.
    error: Option<String>,
}

impl std::fmt::Debug for Scene {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Scene")
            .field("frame_ns", &self.frame_ns)
            .field("configured", &self.geometry.is_some())
            .finish_non_exhaustive()
    }
}

/// A message for the recorder to write: channel, log time (ns since
/// 1970), protobuf bytes.
pub(crate) type SceneMessage = (Channel, u64, Vec<u8>);

impl Scene {
    /// A scene drawing the arm at most once per `frame_ns` of log time.
    pub(crate) fn new(factory: Arc<GeometryFactory>, frame_ns: u64) -> Self {
        Self {
            factory,
            geometry: None,
            desired: Vec::new(),
            frame_ns,
            frames_at: Thinner::new(frame_ns),
            paths_at: Thinner::new(TIP_PATH_NS),
            desired_at: Thinner::new(DESIRED_NS),
            path: Vec::new(),
            stride: 1,
            frames: 0,
            last: None,
            error: None,
        }
    }

    /// Why the scene is empty, if the factory refused the plant's
    /// configuration.
    pub(crate) fn error(&self) -> Option<&str> {
        self.error.as_deref()
    }

    /// A plant announced its configuration (at its start): a new arm, a
    /// new path. Returns the desired path's message.
    pub(crate) fn configure(
        &mut self,
        config: &serde_json::Value,
        log_ns: u64,
    ) -> Vec<SceneMessage> {
        match (self.factory)(config) {
            Ok(g) => {
                self.desired = g.desired_path();
                self.geometry = Some(g);
                self.error = None;
            }
            Err(e) => {
                self.geometry = None;
                self.desired.clear();
                self.error = Some(format!("{e:#}"));
            }
        }
        self.path.clear();
        self.stride = 1;
        self.frames = 0;
        self.last = None;
        self.frames_at = Thinner::new(self.frame_ns);
        self.paths_at = Thinner::new(TIP_PATH_NS);
        self.desired_at = Thinner::new(DESIRED_NS);
        // This second's desired path is the one returned here.
        self.desired_at.admit(log_ns);
        if self.geometry.is_none() {
            return Vec::new();
        }
        vec![self.desired_message(log_ns)]
    }

    /// One period's record, logged at `log_ns`: the messages it makes
    /// (none when thinned out, or before a configuration).
    pub(crate) fn record(&mut self, r: &PeriodRecord, log_ns: u64) -> Vec<SceneMessage> {
        let mut out = Vec::new();
        if self.geometry.is_none() {
            return out;
        }
        let drawn = self.frames_at.admit(log_ns);
        self.last = Some((*r, log_ns, drawn));
        if drawn {
            out.extend(self.frame(r, log_ns));
        }
        if self.paths_at.admit(log_ns) {
            out.push(self.path_message(log_ns));
        }
        if self.desired_at.admit(log_ns) {
            out.push(self.desired_message(log_ns));
        }
        out
    }

    /// The end of the recording: the last period's arm (if it was thinned
    /// out) and the whole tip path.
    pub(crate) fn finish(&mut self) -> Vec<SceneMessage> {
        let Some((r, log_ns, drawn)) = self.last.take() else {
            return Vec::new();
        };
        let mut out = Vec::new();
        if !drawn {
            out.extend(self.frame(&r, log_ns));
        }
        out.push(self.path_message(log_ns));
        out
    }

    /// The arm's message, and a point on the tip's path (none before a
    /// configuration).
    fn frame(&mut self, r: &PeriodRecord, log_ns: u64) -> Option<SceneMessage> {
        let shape = self.geometry.as_ref()?.shape(r);
        if self.frames.is_multiple_of(self.stride) {
            self.path.push(shape.tip);
            if self.path.len() >= TIP_PATH_POINTS {
                self.path = self.path.iter().copied().step_by(2).collect();
                self.stride *= 2;
            }
        }
        self.frames += 1;
        let update = arm_update(&shape, &r.tip_des, log_ns);
        Some((Channel::SceneArm, log_ns, encode(&update)))
    }

    fn path_message(&self, log_ns: u64) -> SceneMessage {
        let line = line(&self.path, 0.004, RED);
        let update = one_entity("tip_path", log_ns, vec![line], Vec::new(), Vec::new());
        (Channel::SceneTipPath, log_ns, encode(&update))
    }

    fn desired_message(&self, log_ns: u64) -> SceneMessage {
        let line = line(&self.desired, 0.004, GREEN);
        let update = one_entity("desired_path", log_ns, vec![line], Vec::new(), Vec::new());
        (Channel::SceneDesired, log_ns, encode(&update))
    }
}

const fn rgba(r: f64, g: f64, b: f64, a: f64) -> Color {
    Color { r, g, b, a }
}

const STEEL: Color = rgba(0.27, 0.51, 0.71, 1.0);
const ORANGE: Color = rgba(1.0, 0.55, 0.0, 0.8);
const GREY: Color = rgba(0.35, 0.35, 0.35, 1.0);
const RED: Color = rgba(0.85, 0.15, 0.15, 1.0);
const GREEN: Color = rgba(0.2, 0.75, 0.2, 1.0);

/// The arm entity: its centreline and the exaggerated one, the joints, the
/// tip and the desired tip.
fn arm_update(shape: &ArmShape, tip_des: &[f64; 3], log_ns: u64) -> SceneUpdate {
    let lines = vec![
        line(&shape.centreline, 0.015, STEEL),
        line(&shape.exaggerated, 0.006, ORANGE),
    ];
    let mut spheres: Vec<SpherePrimitive> =
        shape.joints.iter().map(|j| sphere(j, 0.05, GREY)).collect();
    spheres.push(sphere(&shape.tip, 0.035, RED));
    spheres.push(sphere(tip_des, 0.03, GREEN));
    let label_at = shape.exaggerated.last().copied().unwrap_or(shape.tip);
    let texts = vec![TextPrimitive {
        pose: Some(pose(&label_at)),
        billboard: true,
        font_size: 12.0,
        scale_invariant: true,
        color: Some(ORANGE),
        text: format!("deflection x{}", shape.exaggeration),
    }];
    one_entity("arm", log_ns, lines, spheres, texts)
}

fn one_entity(
    id: &str,
    log_ns: u64,
    lines: Vec<LinePrimitive>,
    spheres: Vec<SpherePrimitive>,
    texts: Vec<TextPrimitive>,
) -> SceneUpdate {
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![SceneEntity {
            timestamp: Some(timestamp(log_ns)),
            frame_id: FRAME.into(),
            id: id.into(),
            // No lifetime: shown until the next message replaces it.
            lifetime: None,
            frame_locked: false,
            lines,
            spheres,
            texts,
            ..SceneEntity::default()
        }],
    }
}

fn timestamp(ns: u64) -> Timestamp {
    let sec = u32::try_from(ns / 1_000_000_000).unwrap_or(u32::MAX);
    Timestamp::new(sec, (ns % 1_000_000_000) as u32)
}

fn point(p: &[f64; 3]) -> Point3 {
    Point3 {
        x: p[0],
        y: p[1],
        z: p[2],
    }
}

fn pose(p: &[f64; 3]) -> Pose {
    Pose {
        position: Some(Vector3 {
            x: p[0],
            y: p[1],
            z: p[2],
        }),
        orientation: Some(Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }),
    }
}

fn line(points: &[[f64; 3]], thickness: f64, color: Color) -> LinePrimitive {
    LinePrimitive {
        r#type: line_primitive::Type::LineStrip as i32,
        pose: Some(pose(&[0.0; 3])),
        thickness,
        scale_invariant: false,
        points: points.iter().map(point).collect(),
        color: Some(color),
        colors: Vec::new(),
        indices: Vec::new(),
    }
}

fn sphere(p: &[f64; 3], diameter: f64, color: Color) -> SpherePrimitive {
    SpherePrimitive {
        pose: Some(pose(p)),
        size: Some(Vector3 {
            x: diameter,
            y: diameter,
            z: diameter,
        }),
        color: Some(color),
    }
}

/// The protobuf bytes (into a vector, which grows: encoding cannot fail).
fn encode(update: &SceneUpdate) -> Vec<u8> {
    let mut buf = Vec::with_capacity(update.encoded_len().unwrap_or(256));
    match update.encode(&mut buf) {
        Ok(()) => buf,
        Err(_) => Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use foxglove::Decode;

    /// A straight arm along x whose tip sits at the record's q (so that
    /// each frame can be told apart).
    struct Stick;

    impl ArmGeometry for Stick {
        fn shape(&self, r: &PeriodRecord) -> ArmShape {
            ArmShape {
                centreline: vec![[0.0; 3], r.q],
                exaggerated: vec![[0.0; 3], r.q],
                exaggeration: 10.0,
                joints: [[0.0; 3]; 3],
                tip: r.q,
            }
        }
        fn desired_path(&self) -> Vec<[f64; 3]> {
            vec![[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
        }
    }

    fn stick(_: &serde_json::Value) -> anyhow::Result<Box<dyn ArmGeometry>> {
        Ok(Box::new(Stick))
    }

    fn refuse(_: &serde_json::Value) -> anyhow::Result<Box<dyn ArmGeometry>> {
        anyhow::bail!("no arm here")
    }

    fn record(k: u64) -> PeriodRecord {
        let mut r = PeriodRecord {
            seq: k,
            ..PeriodRecord::default()
        };
        r.q = [k as f64, 0.0, 0.0];
        r
    }

    fn decode(m: &SceneMessage) -> SceneEntity {
        let u = SceneUpdate::decode(m.2.as_slice()).unwrap();
        assert_eq!(u.entities.len(), 1);
        u.entities.into_iter().next().unwrap()
    }

    /// 1 s of a 1 kHz run at 50 Hz: 50 arm frames, one per 20 ms slot,
    /// the first record of each; the tip path ten times, growing.
    #[test]
    fn frames_are_thinned_by_log_time_and_paths_are_whole() {
        let mut s = Scene::new(Arc::new(stick), 20_000_000);
        let start = 7_000_000_000;
        let first = s.configure(&serde_json::json!({}), start);
        assert_eq!(first.len(), 1);
        assert_eq!(first[0].0, Channel::SceneDesired);
        assert_eq!(decode(&first[0]).lines[0].points.len(), 2);
        let mut arms = Vec::new();
        let mut paths = Vec::new();
        for k in 0..1000 {
            for m in s.record(&record(k), start + k * 1_000_000) {
                match m.0 {
                    Channel::SceneArm => arms.push(decode(&m)),
                    Channel::SceneTipPath => paths.push(decode(&m)),
                    c => panic!("{c:?} within the first second"),
                }
            }
        }
        assert_eq!(arms.len(), 50);
        let tips: Vec<f64> = arms
            .iter()
            .map(|e| e.spheres[3].pose.unwrap().position.unwrap().x)
            .collect();
        assert_eq!(tips, (0..50).map(|i| (i * 20) as f64).collect::<Vec<_>>());
        assert_eq!(paths.len(), 10);
        let lens: Vec<usize> = paths.iter().map(|e| e.lines[0].points.len()).collect();
        assert_eq!(lens, (0..10).map(|i| 5 * i + 1).collect::<Vec<_>>());
        assert!(arms.iter().all(|e| e.id == "arm" && e.frame_id == FRAME));
        // The next second starts with the desired path again.
        let next = s.record(&record(1000), start + 1_000_000_000);
        assert!(next.iter().any(|m| m.0 == Channel::SceneDesired));
        // The end: the last record's arm (thinned out until then) and
        // the whole path, whose last point is that tip.
        s.record(&record(1001), start + 1_001_000_000);
        let end = s.finish();
        assert_eq!(end.len(), 2);
        assert_eq!(
            decode(&end[0]).spheres[3].pose.unwrap().position.unwrap().x,
            1001.0
        );
        let path = decode(&end[1]).lines[0].points.clone();
        assert_eq!(path.last().unwrap().x, 1001.0);
    }

    #[test]
    fn a_long_run_keeps_a_bounded_path_from_its_start() {
        let mut s = Scene::new(Arc::new(stick), 1_000_000);
        s.configure(&serde_json::json!({}), 0);
        for k in 0..10 * TIP_PATH_POINTS as u64 {
            s.record(&record(k), k * 1_000_000);
        }
        let end = s.finish();
        let path = &decode(end.last().unwrap()).lines[0].points;
        assert!(path.len() < TIP_PATH_POINTS, "{}", path.len());
        assert_eq!(path[0].x, 0.0, "it still starts at the start");
        assert!(path.last().unwrap().x > 9.0 * TIP_PATH_POINTS as f64);
    }

    #[test]
    fn a_refused_configuration_leaves_no_scene_and_says_why() {
        let mut s = Scene::new(Arc::new(refuse), 20_000_000);
        assert!(s.configure(&serde_json::json!({}), 0).is_empty());
        assert_eq!(s.error(), Some("no arm here"));
        assert!(s.record(&record(0), 0).is_empty());
        assert!(s.finish().is_empty());
    }
}
