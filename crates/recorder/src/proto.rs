//! The per-period channels (state, torque, latency) in protobuf: their
//! schemas, made at start-up from the record's own field list
//! ([`flexloop_msgs::FIELDS`], each field's fixed `proto` number), the
//! messages' encoding, and the way back to the JSON form every reader
//! here takes.
//!
//! The schema a file carries is a serialized `FileDescriptorSet`, as
//! Foxglove and the MCAP libraries' protobuf decoders want it, so they
//! decode the channels with nothing installed. The messages are proto2:
//! a set field is always written (so -0.0 and NaN survive, where proto3
//! would drop a zero), and an unset one (a round trip that was missed) is
//! absent, which the JSON form writes as no key, read as `null`.
//!
//! ```
//! use flexloop_msgs::PeriodRecord;
//! use flexloop_recorder::channels::{Channel, state_json};
//! use flexloop_recorder::proto::Protobuf;
//!
//! let proto = Protobuf::new().unwrap();
//! let r = PeriodRecord { seq: 7, t: 0.007, ..PeriodRecord::default() };
//! let bytes = proto.state(&r);
//! let json = proto.to_json(Channel::State, &bytes).unwrap();
//! let (a, b): (serde_json::Value, serde_json::Value) = (
//!     serde_json::from_slice(&json).unwrap(),
//!     serde_json::from_slice(&state_json(&r)).unwrap(),
//! );
//! assert_eq!(a, b);
//! ```

use crate::channels::{Channel, controller_figures};
use anyhow::{Context, Result, anyhow};
use flexloop_msgs::record::View;
use flexloop_msgs::{FIELDS, Kind, PeriodRecord, TorqueCommand};
use prost::Message;
use prost_reflect::{DescriptorPool, DynamicMessage, MessageDescriptor, SerializeOptions, Value};
use prost_types::field_descriptor_proto::{Label, Type};
use prost_types::{
    DescriptorProto, FieldDescriptorProto, FieldOptions, FileDescriptorProto, FileDescriptorSet,
};

/// The file the schemas are declared in.
const FILE: &str = "flexloop/period.proto";

/// A field of a per-period message: name, number, type, repeated.
type Spec = (String, u32, Type, bool);

/// The state message's fields: the record's state fields by their JSON
/// key, at their fixed numbers.
fn state_fields() -> Vec<Spec> {
    FIELDS
        .iter()
        .filter(|f| f.outputs.state)
        .map(|f| {
            let (ty, repeated) = match f.kind {
                Kind::Int => (Type::Uint64, false),
                Kind::Code => (Type::Uint32, false),
                Kind::Flag => (Type::Bool, false),
                Kind::Num => (Type::Double, false),
                Kind::Joints | Kind::Axes | Kind::Flex => (Type::Double, true),
            };
            (f.key.to_owned(), f.proto, ty, repeated)
        })
        .collect()
}

fn fields(list: &[(&str, Type, bool)]) -> Vec<Spec> {
    list.iter()
        .zip(1..)
        .map(|(&(name, ty, repeated), n)| (name.to_owned(), n, ty, repeated))
        .collect()
}

/// The torque message's fields (as [`crate::channels::torque_json`]'s keys).
fn torque_fields() -> Vec<Spec> {
    fields(&[
        ("seq", Type::Uint64, false),
        ("plant_epoch", Type::Uint64, false),
        ("state_publish_ns", Type::Uint64, false),
        ("receive_ns", Type::Uint64, false),
        ("computed_ns", Type::Uint64, false),
        ("publish_ns", Type::Uint64, false),
        ("torque", Type::Double, true),
        ("stage", Type::Uint32, false),
        ("flags", Type::Uint32, false),
        ("link_sent_ns", Type::Uint64, false),
        ("board_received_ns", Type::Uint64, false),
        ("board_law_ns", Type::Uint64, false),
        ("board_sent_ns", Type::Uint64, false),
        ("link_received_ns", Type::Uint64, false),
    ])
}

/// The latency message's fields (as [`crate::channels::latency_json`]'s).
fn latency_fields() -> Vec<Spec> {
    fields(&[
        ("seq", Type::Uint64, false),
        ("t", Type::Double, false),
        ("plant_wakeup_ns", Type::Uint64, false),
        ("round_trip_ns", Type::Uint64, false),
        ("plant_integration_ns", Type::Uint64, false),
        ("controller_state_latency_ns", Type::Uint64, false),
        ("control_law_ns", Type::Uint64, false),
        ("controller_total_ns", Type::Uint64, false),
    ])
}

fn message(name: &str, specs: &[Spec]) -> DescriptorProto {
    DescriptorProto {
        name: Some(name.to_owned()),
        field: specs
            .iter()
            .map(|(field, number, ty, repeated)| FieldDescriptorProto {
                name: Some(field.clone()),
                number: Some(*number as i32),
                label: Some(if *repeated {
                    Label::Repeated
                } else {
                    Label::Optional
                } as i32),
                r#type: Some(*ty as i32),
                options: repeated.then(|| FieldOptions {
                    packed: Some(true),
                    ..FieldOptions::default()
                }),
                ..FieldDescriptorProto::default()
            })
            .collect(),
        ..DescriptorProto::default()
    }
}

/// The three messages' descriptors and the schema bytes a file carries.
#[derive(Debug, Clone)]
pub struct Protobuf {
    state: MessageDescriptor,
    torque: MessageDescriptor,
    latency: MessageDescriptor,
    schema: Vec<u8>,
}

impl Protobuf {
    /// Builds the schemas.
    ///
    /// # Errors
    /// Descriptors prost-reflect refuses (a field list that is not a
    /// valid message: a test keeps it valid).
    pub fn new() -> Result<Self> {
        let set = FileDescriptorSet {
            file: vec![FileDescriptorProto {
                name: Some(FILE.to_owned()),
                package: Some("flexloop".to_owned()),
                message_type: vec![
                    message("State", &state_fields()),
                    message("Torque", &torque_fields()),
                    message("Latency", &latency_fields()),
                ],
                syntax: Some("proto2".to_owned()),
                ..FileDescriptorProto::default()
            }],
        };
        let schema = set.encode_to_vec();
        let pool = DescriptorPool::from_file_descriptor_set(set)
            .context("the per-period channels' protobuf schema")?;
        let get = |c: Channel| {
            pool.get_message_by_name(c.schema_name())
                .ok_or_else(|| anyhow!("no message {} in the schema", c.schema_name()))
        };
        Ok(Self {
            state: get(Channel::State)?,
            torque: get(Channel::Torque)?,
            latency: get(Channel::Latency)?,
            schema,
        })
    }

    /// The schemas, built once for the process.
    ///
    /// # Errors
    /// As [`Self::new`].
    pub fn shared() -> Result<&'static Self> {
        static SHARED: std::sync::OnceLock<Result<Protobuf, String>> = std::sync::OnceLock::new();
        SHARED
            .get_or_init(|| Self::new().map_err(|e| format!("{e:#}")))
            .as_ref()
            .map_err(|e| anyhow!("{e}"))
    }

    /// Whether `channel`'s messages can be protobuf (the per-period ones).
    pub fn carries(channel: Channel) -> bool {
        matches!(channel, Channel::State | Channel::Torque | Channel::Latency)
    }

    /// The schema bytes (one `FileDescriptorSet` for the three messages).
    pub fn schema(&self) -> &[u8] {
        &self.schema
    }

    fn descriptor(&self, channel: Channel) -> Option<&MessageDescriptor> {
        match channel {
            Channel::State => Some(&self.state),
            Channel::Torque => Some(&self.torque),
            Channel::Latency => Some(&self.latency),
            _ => None,
        }
    }

    /// The state message of a period record.
    pub fn state(&self, r: &PeriodRecord) -> Vec<u8> {
        let mut m = DynamicMessage::new(self.state.clone());
        for f in FIELDS.iter().filter(|f| f.outputs.state) {
            let v = match f.view(r) {
                View::U32(v) if f.kind == Kind::Flag => Value::Bool(v != 0),
                View::U32(v) => Value::U32(v),
                View::U64(v) => Value::U64(v),
                View::F64(v) => Value::F64(v),
                View::F64s(_) => floats(f.floats(r)),
            };
            m.set_field_by_number(f.proto, v);
        }
        m.encode_to_vec()
    }

    /// The torque message.
    pub fn torque(&self, c: &TorqueCommand) -> Vec<u8> {
        let mut m = DynamicMessage::new(self.torque.clone());
        let u = |v: u64| Value::U64(v);
        let values = [
            u(c.seq),
            u(c.plant_epoch),
            u(c.state_publish_ns),
            u(c.receive_ns),
            u(c.computed_ns),
            u(c.publish_ns),
            floats(&c.torque),
            Value::U32(c.stage),
            Value::U32(c.flags),
            u(c.link_sent_ns),
            u(c.board_received_ns),
            u(c.board_law_ns),
            u(c.board_sent_ns),
            u(c.link_received_ns),
        ];
        for (n, v) in (1..).zip(values) {
            m.set_field_by_number(n, v);
        }
        m.encode_to_vec()
    }

    /// The latency message of period `r`, with the controller's figures
    /// from its torque if it was seen (absent otherwise, as a missed
    /// period's round trip is).
    pub fn latency(&self, r: &PeriodRecord, c: Option<&TorqueCommand>) -> Vec<u8> {
        let mut m = DynamicMessage::new(self.latency.clone());
        let f = c.map(controller_figures);
        let values = [
            Some(Value::U64(r.seq)),
            Some(Value::F64(r.t)),
            Some(Value::U64(r.wakeup_ns)),
            (r.round_trip_ns != u64::MAX).then_some(Value::U64(r.round_trip_ns)),
            Some(Value::U64(r.integration_ns)),
            f.map(|f| Value::U64(f[0])),
            f.map(|f| Value::U64(f[1])),
            f.map(|f| Value::U64(f[2])),
        ];
        for (n, v) in (1..).zip(values) {
            if let Some(v) = v {
                m.set_field_by_number(n, v);
            }
        }
        m.encode_to_vec()
    }

    /// A protobuf message of `channel` as the JSON the channel's JSON form
    /// has (the same keys and values; NaN and infinities as the strings
    /// protobuf's JSON mapping gives them, which the readers take as NaN,
    /// as they take JSON's `null`).
    ///
    /// # Errors
    /// A channel with no protobuf form, or bytes that are not its message.
    pub fn to_json(&self, channel: Channel, bytes: &[u8]) -> Result<Vec<u8>> {
        let desc = self
            .descriptor(channel)
            .ok_or_else(|| anyhow!("{} has no protobuf form", channel.topic()))?;
        json_of(desc, bytes)
    }
}

/// The JSON form of a message of type `desc` (from any file's schema).
///
/// # Errors
/// Bytes that are not such a message.
pub fn json_of(desc: &MessageDescriptor, bytes: &[u8]) -> Result<Vec<u8>> {
    let m = DynamicMessage::decode(desc.clone(), bytes)
        .map_err(|e| anyhow!("not a {} message: {e}", desc.full_name()))?;
    let options = SerializeOptions::new()
        .stringify_64_bit_integers(false)
        .use_proto_field_name(true)
        .skip_default_fields(false);
    let mut out = serde_json::Serializer::new(Vec::with_capacity(bytes.len() * 2));
    m.serialize_with_options(&mut out, &options)
        .map_err(|e| anyhow!("{}: {e}", desc.full_name()))?;
    Ok(out.into_inner())
}

/// The message named `name` in a file's schema bytes (a serialized
/// `FileDescriptorSet`).
///
/// # Errors
/// Bytes that are no descriptor set, or one without that message.
pub fn descriptor_of(schema: &[u8], name: &str) -> Result<MessageDescriptor> {
    // prost-reflect 0.16 panics (an index into the files it has not
    // added yet, while labelling the error) on a file whose syntax is
    // neither proto2 nor proto3: a one-bit flip of "proto3" in a damaged
    // file. Such a schema is refused here first.
    let set = prost_types::FileDescriptorSet::decode(schema)
        .map_err(|e| anyhow!("schema {name}: {e}"))?;
    if let Some(f) = set
        .file
        .iter()
        .find(|f| !matches!(f.syntax.as_deref(), None | Some("proto2" | "proto3")))
    {
        return Err(anyhow!(
            "schema {name}: syntax {:?} of {:?} is neither proto2 nor proto3",
            f.syntax(),
            f.name()
        ));
    }
    let pool = DescriptorPool::decode(schema).map_err(|e| anyhow!("schema {name}: {e}"))?;
    pool.get_message_by_name(name)
        .ok_or_else(|| anyhow!("schema {name}: no such message in it"))
}

fn floats(v: &[f64]) -> Value {
    Value::List(v.iter().map(|x| Value::F64(*x)).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::channels::{latency_json, state_json, torque_json};
    use serde_json::Value as Json;

    fn json(bytes: &[u8]) -> Json {
        serde_json::from_slice(bytes).unwrap()
    }

    /// A record with every kind of value, -0.0 among them.
    fn record() -> PeriodRecord {
        let mut r = PeriodRecord {
            seq: u64::MAX - 1,
            epoch: 3,
            t: 12.345,
            missed: 1,
            wakeup_ns: 17_000,
            round_trip_ns: 55_000,
            ..PeriodRecord::default()
        };
        r.q[1] = -0.0;
        r.q[2] = 1.0 / 3.0;
        r.n_flex = 5;
        r.qf[4] = -1e-300;
        r
    }

    #[test]
    fn each_message_reads_back_as_its_json_form_bit_for_bit() {
        let p = Protobuf::new().unwrap();
        let r = record();
        let from_proto = json(&p.to_json(Channel::State, &p.state(&r)).unwrap());
        assert_eq!(from_proto, json(&state_json(&r)));
        // -0.0 kept: JSON's equality would not tell.
        assert!(from_proto["q"][1].as_f64().unwrap().is_sign_negative());
        assert_eq!(from_proto["q_f"].as_array().unwrap().len(), 5);
        let c = TorqueCommand {
            seq: 9,
            plant_epoch: 3,
            receive_ns: 100,
            computed_ns: 250,
            publish_ns: 300,
            torque: [1.5, -0.0, 1e9],
            stage: 2,
            link_sent_ns: 260,
            board_received_ns: 270,
            board_law_ns: 5,
            board_sent_ns: 280,
            link_received_ns: 290,
            ..TorqueCommand::default()
        };
        let t = json(&p.to_json(Channel::Torque, &p.torque(&c)).unwrap());
        assert_eq!(t, json(&torque_json(&c)));
        for (rt, torque) in [(55_000, Some(&c)), (u64::MAX, None)] {
            let r = PeriodRecord {
                round_trip_ns: rt,
                ..record()
            };
            let l = json(&p.to_json(Channel::Latency, &p.latency(&r, torque)).unwrap());
            let mut want = json(&latency_json(&r, torque));
            // JSON writes null for what protobuf leaves out.
            want.as_object_mut().unwrap().retain(|_, v| !v.is_null());
            assert_eq!(l, want);
        }
    }

    #[test]
    fn nan_reads_back_as_not_a_number_and_the_schema_is_the_files_own() {
        let p = Protobuf::new().unwrap();
        let mut r = record();
        r.t = f64::NAN;
        let desc = descriptor_of(p.schema(), "flexloop.State").unwrap();
        let back = json(&json_of(&desc, &p.state(&r)).unwrap());
        assert_eq!(back["t"], "NaN");
        assert!(descriptor_of(p.schema(), "flexloop.Nothing").is_err());
        assert!(descriptor_of(b"\xff\xff\xff", "flexloop.State").is_err());
        // "proto2" one bit off ("proto6") (what made prost-reflect panic).
        let mut bytes = p.schema().to_vec();
        let at = bytes.windows(6).position(|w| w == b"proto2").unwrap();
        bytes[at + 5] ^= 4;
        let e = descriptor_of(&bytes, "flexloop.State").unwrap_err();
        assert!(e.to_string().contains("neither proto2 nor proto3"), "{e}");
    }

    #[test]
    fn damaged_messages_are_errors_not_panics() {
        let p = Protobuf::new().unwrap();
        let good = p.state(&record());
        for cut in [1, good.len() / 2, good.len() - 1] {
            // A cut message may still parse (protobuf has no end marker);
            // it must not panic.
            let _ = p.to_json(Channel::State, &good[..cut]);
        }
        assert!(p.to_json(Channel::State, &[0xff; 16]).is_err());
        assert!(p.to_json(Channel::Events, &good).is_err());
    }

    #[test]
    fn a_full_state_message_is_smaller_than_its_json_form() {
        // 8 bytes a double against JSON's 17 significant digits; what the
        // file's compression makes of either is measured, not tested
        // (docs/performance.md).
        let p = Protobuf::new().unwrap();
        let mut r = record();
        r.n_flex = flexloop_msgs::MAX_FLEX as u32;
        for (i, v) in r.qf.iter_mut().enumerate() {
            *v = (i as f64).sin() * 1e-3;
        }
        let (proto, json) = (p.state(&r).len(), state_json(&r).len());
        assert!(proto < json, "{proto} B against {json} B");
    }
}
