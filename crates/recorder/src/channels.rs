//! The recording's channels: topic, schema name and schema of each, and
//! the JSON of every data message (floats written shortest round-trip, so
//! they read back to the same bits). The data channels are JSON with a
//! JSON Schema; the 3D scene's are Foxglove's own `foxglove.SceneUpdate`
//! in protobuf (its schema from the Foxglove SDK), which Foxglove's 3D
//! panel draws without plugins.

use flexloop_msgs::event_kind as k;
use flexloop_msgs::record::View;
use flexloop_msgs::{
    FIELDS, Kind, PeriodRecord, RunEvent, SOURCE_CONTROLLER, SOURCE_PLANT, TorqueCommand,
};
use serde::Serialize;

/// One stream of the recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Channel {
    /// The plant's record of each period: state, reference, torque applied.
    State,
    /// Each torque the controller published, with its time stamps.
    Torque,
    /// Per-period latency figures (plant and controller).
    Latency,
    /// Mode changes, misses, starts and ends.
    Events,
    /// Each process's configuration at start (JSON text).
    Config,
    /// The recorder's own counts, about once a second and at the end.
    Recorder,
    /// Deadline misses and latency percentiles of each minute of the run
    /// ([`crate::windows`]), as each ends, and the last one at the end.
    Windows,
    /// 3D scene: the arm as it is (links with their deflection, joints,
    /// tip) and the desired tip, at the scene rate.
    SceneArm,
    /// 3D scene: the desired tip path (the helix), whole, at the start
    /// and once a second.
    SceneDesired,
    /// 3D scene: the tip's path so far, whole, ten times a second.
    SceneTipPath,
}

/// How the per-period channels (state, torque, latency) are written; the
/// others are JSON, the 3D scene protobuf, either way.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Encoding {
    /// Protobuf, the schemas in the file ([`crate::proto`]): the default.
    #[default]
    Protobuf,
    /// JSON with JSON Schemas, as recordings were before issue 22.
    Json,
}

impl std::str::FromStr for Encoding {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "protobuf" => Ok(Self::Protobuf),
            "json" => Ok(Self::Json),
            _ => Err(format!("`{s}` is not an encoding: protobuf or json")),
        }
    }
}

/// Every channel, in the order they are declared in a file.
pub const ALL: [Channel; 10] = [
    Channel::State,
    Channel::Torque,
    Channel::Latency,
    Channel::Events,
    Channel::Config,
    Channel::Recorder,
    Channel::Windows,
    Channel::SceneArm,
    Channel::SceneDesired,
    Channel::SceneTipPath,
];

impl Channel {
    /// The MCAP topic.
    pub fn topic(self) -> &'static str {
        match self {
            Channel::State => "/flexloop/state",
            Channel::Torque => "/flexloop/torque",
            Channel::Latency => "/flexloop/latency",
            Channel::Events => "/flexloop/events",
            Channel::Config => "/flexloop/config",
            Channel::Recorder => "/flexloop/recorder",
            Channel::Windows => "/flexloop/latency_windows",
            Channel::SceneArm => "/flexloop/scene/arm",
            Channel::SceneDesired => "/flexloop/scene/desired",
            Channel::SceneTipPath => "/flexloop/scene/tip_path",
        }
    }

    /// The schema's name (Foxglove's own for the 3D panel).
    pub fn schema_name(self) -> &'static str {
        match self {
            Channel::State => "flexloop.State",
            Channel::Torque => "flexloop.Torque",
            Channel::Latency => "flexloop.Latency",
            Channel::Events => "flexloop.Event",
            Channel::Config => "flexloop.Config",
            Channel::Recorder => "flexloop.RecorderStatus",
            Channel::Windows => "flexloop.LatencyWindow",
            Channel::SceneArm | Channel::SceneDesired | Channel::SceneTipPath => {
                "foxglove.SceneUpdate"
            }
        }
    }

    /// The channel of a topic.
    pub fn of_topic(topic: &str) -> Option<Self> {
        ALL.into_iter().find(|c| c.topic() == topic)
    }

    /// Whether its messages are JSON (the data channels) rather than
    /// protobuf (the 3D scene).
    pub fn is_json(self) -> bool {
        !self.is_scene()
    }

    /// Whether it is one of the 3D scene's channels.
    pub fn is_scene(self) -> bool {
        matches!(
            self,
            Channel::SceneArm | Channel::SceneDesired | Channel::SceneTipPath
        )
    }

    /// The messages' encoding as MCAP and Foxglove name it: `json` or
    /// `protobuf`.
    pub fn message_encoding(self) -> &'static str {
        if self.is_json() { "json" } else { "protobuf" }
    }

    /// The schema's encoding: `jsonschema` or `protobuf`.
    pub fn schema_encoding(self) -> &'static str {
        if self.is_json() {
            "jsonschema"
        } else {
            "protobuf"
        }
    }

    /// Whether its messages are protobuf when the per-period channels are
    /// written in `encoding`.
    pub fn is_protobuf_in(self, encoding: Encoding) -> bool {
        self.is_scene() || (encoding == Encoding::Protobuf && crate::proto::Protobuf::carries(self))
    }

    /// How a file declares it when the per-period channels are written in
    /// `encoding`: its messages' encoding, its schema's encoding and the
    /// schema's bytes.
    ///
    /// # Errors
    /// The protobuf schemas cannot be made (a bug a test guards).
    pub fn declaration(
        self,
        encoding: Encoding,
    ) -> anyhow::Result<(&'static str, &'static str, Vec<u8>)> {
        if self.is_scene() || !self.is_protobuf_in(encoding) {
            return Ok((
                self.message_encoding(),
                self.schema_encoding(),
                self.schema_data(),
            ));
        }
        let schema = crate::proto::Protobuf::shared()?.schema().to_vec();
        Ok(("protobuf", "protobuf", schema))
    }

    /// The schema's bytes: the JSON Schema of a data channel, or the
    /// Foxglove SDK's protobuf descriptor of `foxglove.SceneUpdate`.
    pub fn schema_data(self) -> Vec<u8> {
        if self.is_json() {
            return self.json_schema().into_bytes();
        }
        <foxglove::messages::SceneUpdate as foxglove::Encode>::get_schema()
            .map(|s| s.data.into_owned())
            .unwrap_or_default()
    }

    /// The JSON Schema (draft 2020-12) of a data channel's messages (empty
    /// for the scene's channels, which are protobuf).
    pub fn json_schema(self) -> String {
        let num = r#"{"type":"number"}"#;
        let int = r#"{"type":"integer"}"#;
        let v3 = r#"{"type":"array","items":{"type":"number"},"minItems":3,"maxItems":3}"#;
        let vn = r#"{"type":"array","items":{"type":"number"}}"#;
        let txt = r#"{"type":"string"}"#;
        let props: Vec<(&str, &str)> = match self {
            // The record's own field list.
            Channel::State => FIELDS
                .iter()
                .filter(|f| f.outputs.state)
                .map(|f| {
                    let schema = match f.kind {
                        Kind::Int | Kind::Code => int,
                        Kind::Flag => r#"{"type":"boolean"}"#,
                        Kind::Num => num,
                        Kind::Joints | Kind::Axes => v3,
                        Kind::Flex => vn,
                    };
                    (f.key, schema)
                })
                .collect(),
            Channel::Torque => vec![
                ("seq", int),
                ("plant_epoch", int),
                ("state_publish_ns", int),
                ("receive_ns", int),
                ("computed_ns", int),
                ("publish_ns", int),
                ("torque", v3),
                ("stage", int),
                ("flags", int),
                ("link_sent_ns", int),
                ("board_received_ns", int),
                ("board_law_ns", int),
                ("board_sent_ns", int),
                ("link_received_ns", int),
            ],
            Channel::Latency => vec![
                ("seq", int),
                ("t", num),
                ("plant_wakeup_ns", int),
                ("round_trip_ns", r#"{"type":["integer","null"]}"#),
                ("plant_integration_ns", int),
                (
                    "controller_state_latency_ns",
                    r#"{"type":["integer","null"]}"#,
                ),
                ("control_law_ns", r#"{"type":["integer","null"]}"#),
                ("controller_total_ns", r#"{"type":["integer","null"]}"#),
            ],
            Channel::Events => vec![
                ("seq", int),
                ("source", txt),
                ("kind", txt),
                ("cycle", int),
                ("t", num),
                ("value", num),
                ("text", txt),
            ],
            Channel::Config => vec![("source", txt), ("config", r#"{"type":"object"}"#)],
            Channel::Recorder => vec![
                ("records", int),
                ("records_lost", int),
                ("torques", int),
                ("torque_gaps", int),
                ("torques_lost", int),
                ("events", int),
                ("events_lost", int),
                ("messages_not_written", int),
                ("write_error", r#"{"type":["string","null"]}"#),
            ],
            Channel::Windows => vec![
                ("window", int),
                ("t_start", num),
                ("periods", int),
                ("misses", int),
                ("answered", int),
                ("wakeup_p99_us", num),
                ("wakeup_max_us", num),
                ("round_trip_p50_us", num),
                ("round_trip_p99_us", num),
                ("round_trip_max_us", num),
            ],
            Channel::SceneArm | Channel::SceneDesired | Channel::SceneTipPath => {
                return String::new();
            }
        };
        let body: Vec<String> = props.iter().map(|(n, t)| format!("\"{n}\":{t}")).collect();
        format!(
            r#"{{"$schema":"https://json-schema.org/draft/2020-12/schema","title":"{}","type":"object","properties":{{{}}}}}"#,
            self.schema_name(),
            body.join(",")
        )
    }
}

/// A period record as its state message: every field the record's list
/// sends to the state channel, by its key (a flag as a boolean, the
/// flexible coordinates in use only).
struct StateMessage<'a>(&'a PeriodRecord);

impl Serialize for StateMessage<'_> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let r = self.0;
        let mut m = s.serialize_map(None)?;
        for f in FIELDS.iter().filter(|f| f.outputs.state) {
            match f.view(r) {
                View::U32(v) if f.kind == Kind::Flag => m.serialize_entry(f.key, &(v != 0))?,
                View::U32(v) => m.serialize_entry(f.key, &v)?,
                View::U64(v) => m.serialize_entry(f.key, &v)?,
                View::F64(v) => m.serialize_entry(f.key, &v)?,
                View::F64s(_) => m.serialize_entry(f.key, f.floats(r))?,
            }
        }
        m.end()
    }
}

/// The state message of a period record.
pub fn state_json(r: &PeriodRecord) -> Vec<u8> {
    serde_json::to_vec(&StateMessage(r)).unwrap_or_default()
}

/// The torque message.
pub fn torque_json(c: &TorqueCommand) -> Vec<u8> {
    serde_json::to_vec(&serde_json::json!({
        "seq": c.seq,
        "plant_epoch": c.plant_epoch,
        "state_publish_ns": c.state_publish_ns,
        "receive_ns": c.receive_ns,
        "computed_ns": c.computed_ns,
        "publish_ns": c.publish_ns,
        "torque": c.torque,
        "stage": c.stage,
        "flags": c.flags,
        "link_sent_ns": c.link_sent_ns,
        "board_received_ns": c.board_received_ns,
        "board_law_ns": c.board_law_ns,
        "board_sent_ns": c.board_sent_ns,
        "link_received_ns": c.link_received_ns,
    }))
    .unwrap_or_default()
}

/// The controller's three figures from its torque's time stamps: state
/// latency, control law, total (receive to publish), ns.
pub fn controller_figures(c: &TorqueCommand) -> [u64; 3] {
    [
        c.receive_ns.saturating_sub(c.state_publish_ns),
        c.computed_ns.saturating_sub(c.receive_ns),
        c.publish_ns.saturating_sub(c.receive_ns),
    ]
}

/// The latency message of period `r`, with the controller's figures from
/// its torque if it was seen.
pub fn latency_json(r: &PeriodRecord, c: Option<&TorqueCommand>) -> Vec<u8> {
    let f = c.map(controller_figures);
    serde_json::to_vec(&serde_json::json!({
        "seq": r.seq,
        "t": r.t,
        "plant_wakeup_ns": r.wakeup_ns,
        "round_trip_ns": (r.round_trip_ns != u64::MAX).then_some(r.round_trip_ns),
        "plant_integration_ns": r.integration_ns,
        "controller_state_latency_ns": f.map(|f| f[0]),
        "control_law_ns": f.map(|f| f[1]),
        "controller_total_ns": f.map(|f| f[2]),
    }))
    .unwrap_or_default()
}

/// The latency window message: a [`crate::windows::WindowRow`] by its
/// field names.
pub fn window_json(row: &crate::windows::WindowRow) -> Vec<u8> {
    serde_json::to_vec(row).unwrap_or_default()
}

/// `plant` or `controller`.
pub fn source_name(source: u32) -> &'static str {
    match source {
        SOURCE_PLANT => "plant",
        SOURCE_CONTROLLER => "controller",
        _ => "unknown",
    }
}

/// The kind of an event, as written.
pub fn kind_name(kind: u32) -> &'static str {
    match kind {
        k::CONFIG => "config",
        k::SAFE_MODE => "safe_mode",
        k::RESUME => "resume",
        k::RESUMED => "resumed",
        k::DEADLINE_MISS => "deadline_miss",
        k::STARTED => "started",
        k::ENDED => "ended",
        k::STATE_GAP => "state_gap",
        k::STATE_REJECTED => "state_rejected",
        k::STAGE => "stage",
        k::NEW_PLANT => "new_plant",
        _ => "unknown",
    }
}

/// The event message.
pub fn event_json(e: &RunEvent) -> Vec<u8> {
    serde_json::to_vec(&serde_json::json!({
        "seq": e.seq,
        "source": source_name(e.source),
        "kind": kind_name(e.kind),
        "cycle": e.cycle,
        "t": e.t,
        "value": e.value,
        "text": e.text(),
    }))
    .unwrap_or_default()
}

/// The configuration message of `source` (its announced text, parsed).
pub fn config_json(source: u32, config: &serde_json::Value) -> Vec<u8> {
    serde_json::to_vec(&serde_json::json!({"source": source_name(source), "config": config}))
        .unwrap_or_default()
}
