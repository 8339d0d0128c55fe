//! The one record of a control period, from the plant to every file: the
//! struct the plant fills and publishes, and its field list, from which
//! every writer and reader is derived (the recording's JSON and JSON
//! Schema, trajectory.csv's columns, the report's reader, Python's arrays,
//! a protobuf schema). Both come from one table (the `period_record!`
//! macro): a field added there is in all of them.

use crate::MAX_FLEX;
use iceoryx2::prelude::ZeroCopySend;

/// How a field's values are stored, written and read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A count or time, `u64` (JSON integer).
    Int,
    /// A small code, `u32` below 256 (JSON integer; `uint8` in Python).
    Code,
    /// A flag, `u32` 0 or 1 (JSON boolean).
    Flag,
    /// A float, `f64` (JSON number, `null` for NaN).
    Num,
    /// Three floats per joint (columns `name1..3`).
    Joints,
    /// Three floats per axis (columns `name_x, _y, _z`).
    Axes,
    /// The flexible coordinates or their rates: `n_flex` floats in use
    /// (columns `name1..n`).
    Flex,
}

/// Where a field goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Outputs {
    /// In the recording's state message (and so read back by a report).
    pub state: bool,
    /// In trajectory.csv.
    pub csv: bool,
    /// In the arrays a Python simulation returns.
    pub python: bool,
}

/// State message, trajectory.csv and Python: the trajectory itself.
pub const TRAJECTORY: Outputs = Outputs {
    state: true,
    csv: true,
    python: true,
};
/// State message and Python, not the CSV (values the CSV's columns
/// already determine: paper Fig. 4's deflections).
pub const FIGURE: Outputs = Outputs {
    state: true,
    csv: false,
    python: true,
};
/// The state message alone: what only a run of the processes has.
pub const STATE: Outputs = Outputs {
    state: true,
    csv: false,
    python: false,
};
/// None of them: the latency channel's figures (written with the
/// controller's, in a message of their own) and the record's own
/// bookkeeping.
pub const INTERNAL: Outputs = Outputs {
    state: false,
    csv: false,
    python: false,
};

/// A field's value, read.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum View<'a> {
    /// [`Kind::Int`].
    U64(u64),
    /// [`Kind::Code`] or [`Kind::Flag`].
    U32(u32),
    /// [`Kind::Num`].
    F64(f64),
    /// [`Kind::Joints`], [`Kind::Axes`], or [`Kind::Flex`] (all of the
    /// array: the first `n_flex` are in use).
    F64s(&'a [f64]),
}

/// A field's storage, to write.
#[derive(Debug, PartialEq)]
pub enum Slot<'a> {
    /// [`Kind::Int`].
    U64(&'a mut u64),
    /// [`Kind::Code`] or [`Kind::Flag`].
    U32(&'a mut u32),
    /// [`Kind::Num`].
    F64(&'a mut f64),
    /// The arrays.
    F64s(&'a mut [f64]),
}

/// Storage types of the record's fields.
trait Stored {
    fn view(&self) -> View<'_>;
    fn slot(&mut self) -> Slot<'_>;
}

impl Stored for u64 {
    fn view(&self) -> View<'_> {
        View::U64(*self)
    }
    fn slot(&mut self) -> Slot<'_> {
        Slot::U64(self)
    }
}

impl Stored for u32 {
    fn view(&self) -> View<'_> {
        View::U32(*self)
    }
    fn slot(&mut self) -> Slot<'_> {
        Slot::U32(self)
    }
}

impl Stored for f64 {
    fn view(&self) -> View<'_> {
        View::F64(*self)
    }
    fn slot(&mut self) -> Slot<'_> {
        Slot::F64(self)
    }
}

impl<const L: usize> Stored for [f64; L] {
    fn view(&self) -> View<'_> {
        View::F64s(self)
    }
    fn slot(&mut self) -> Slot<'_> {
        Slot::F64s(self)
    }
}

/// One field of [`PeriodRecord`], as every writer and reader sees it.
#[derive(Debug, Clone, Copy)]
pub struct Field {
    /// The struct field's name.
    pub name: &'static str,
    /// Its key in the state message (JSON).
    pub key: &'static str,
    /// Its column in trajectory.csv (the prefix of its columns for an
    /// array), and its key in Python's arrays.
    pub column: &'static str,
    /// How it is stored and written.
    pub kind: Kind,
    /// Where it goes.
    pub outputs: Outputs,
    /// Its number in the protobuf schema ([`proto_schema`]); fixed once
    /// given, never reused.
    pub proto: u32,
    /// What it is (the struct field's documentation).
    pub doc: &'static str,
    view: fn(&PeriodRecord) -> View<'_>,
    slot: fn(&mut PeriodRecord) -> Slot<'_>,
}

impl Field {
    /// Its value in `r`.
    pub fn view<'a>(&self, r: &'a PeriodRecord) -> View<'a> {
        (self.view)(r)
    }

    /// Its storage in `r`.
    pub fn slot<'a>(&self, r: &'a mut PeriodRecord) -> Slot<'a> {
        (self.slot)(r)
    }

    /// Its floats in `r` (the ones in use for [`Kind::Flex`]); empty for
    /// a scalar.
    pub fn floats<'a>(&self, r: &'a PeriodRecord) -> &'a [f64] {
        match self.view(r) {
            View::F64s(v) if self.kind == Kind::Flex => &v[..r.n_flex()],
            View::F64s(v) => v,
            _ => &[],
        }
    }

    /// Its columns in trajectory.csv for records of `n_flex` flexible
    /// coordinates.
    pub fn columns(&self, n_flex: usize) -> Vec<String> {
        let c = self.column;
        match self.kind {
            Kind::Joints => (1..=3).map(|i| format!("{c}{i}")).collect(),
            Kind::Axes => ["x", "y", "z"].iter().map(|a| format!("{c}_{a}")).collect(),
            Kind::Flex => (1..=n_flex).map(|i| format!("{c}{i}")).collect(),
            _ => vec![c.to_string()],
        }
    }
}

/// Declares [`PeriodRecord`] and [`FIELDS`] from one table: each entry
/// is the struct field (its docs, name, type) and how it is written.
macro_rules! period_record {
    ($(
        $(#[doc = $doc:literal])*
        $name:ident: $ty:ty = $kind:ident, $key:literal, $column:literal, $outputs:ident, $proto:literal;
    )*) => {
        /// What the plant records for period k: the measurement it
        /// published as state k, the reference, the torque it applied and
        /// who set it, and the period's timing. The plant's own record
        /// (offline, in the loop), published once the period is over
        /// (after its integration step) for the recorder, and what every
        /// file of a run is written from ([`FIELDS`]).
        #[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
        #[repr(C)]
        #[type_name("flexloop::PeriodRecord::v2")]
        pub struct PeriodRecord {
            $( $(#[doc = $doc])* pub $name: $ty, )*
        }

        /// Every field of [`PeriodRecord`], in the order of trajectory.csv's
        /// columns and the state message's keys.
        pub const FIELDS: &[Field] = &[ $(
            Field {
                name: stringify!($name),
                key: $key,
                column: $column,
                kind: Kind::$kind,
                outputs: $outputs,
                proto: $proto,
                doc: concat!($($doc),*),
                view: |r| Stored::view(&r.$name),
                slot: |r| Stored::slot(&mut r.$name),
            },
        )* ];
    };
}

period_record! {
    /// Simulated time k T, s.
    t: f64 = Num, "t", "t_s", TRAJECTORY, 1;
    /// Joint angles q_r, rad.
    q: [f64; 3] = Joints, "q", "q", TRAJECTORY, 2;
    /// Joint rates, rad/s.
    qd: [f64; 3] = Joints, "qd", "qd", TRAJECTORY, 3;
    /// Flexible coordinates; the first `n_flex` are in use.
    qf: [f64; MAX_FLEX] = Flex, "q_f", "qf", TRAJECTORY, 4;
    /// Their rates.
    qfd: [f64; MAX_FLEX] = Flex, "qd_f", "qfd", TRAJECTORY, 5;
    /// Measured (deformed) tip position z_n, m.
    tip: [f64; 3] = Axes, "tip", "tip", TRAJECTORY, 6;
    /// Measured tip velocity, m/s.
    tip_vel: [f64; 3] = Axes, "tip_vel", "tip_vel", TRAJECTORY, 7;
    /// Desired tip position z_n^d(t) (the helix; its end point after T), m.
    tip_des: [f64; 3] = Axes, "tip_des", "tip_des", TRAJECTORY, 8;
    /// Desired tip velocity, m/s.
    tip_vel_des: [f64; 3] = Axes, "tip_vel_des", "tip_vel_des", TRAJECTORY, 9;
    /// Desired joint angles q_r^d(t), rad.
    q_des: [f64; 3] = Joints, "q_des", "q_des", TRAJECTORY, 10;
    /// Desired joint rates, rad/s.
    qd_des: [f64; 3] = Joints, "qd_des", "qd_des", TRAJECTORY, 11;
    /// Joint torques applied over the period that starts at `t`, N m.
    torque: [f64; 3] = Joints, "torque", "torque", TRAJECTORY, 12;
    /// Controller stage of the last accepted torque: 1 tracking (eq.
    /// 3/12), 2 impedance (eq. 5).
    stage: u32 = Code, "stage", "stage", TRAJECTORY, 13;
    /// Who set the torque: 0 the controller, 1 the plant's safe mode, 2
    /// the controller's, slewed in after safe mode (`flexloop_node::safety`).
    plant_mode: u32 = Code, "plant_mode", "plant_mode", TRAJECTORY, 14;
    /// In-plane deflection v at link 2's tip (paper Fig. 4, "Y-direction,
    /// tip of flexible link 1"), m.
    link2_tip_v: f64 = Num, "link2_tip_v", "link2_tip_v", FIGURE, 15;
    /// Its rate, m/s.
    link2_tip_v_rate: f64 = Num, "link2_tip_v_rate", "link2_tip_v_rate", FIGURE, 16;
    /// Tip slope v' of link 3 (paper Fig. 4, "rotation about Z, tip of
    /// flexible link 2"), rad.
    link3_tip_slope: f64 = Num, "link3_tip_slope", "link3_tip_slope", FIGURE, 17;
    /// Its rate, rad/s.
    link3_tip_slope_rate: f64 = Num, "link3_tip_slope_rate", "link3_tip_slope_rate", FIGURE, 18;
    /// Period number k.
    seq: u64 = Int, "seq", "seq", STATE, 19;
    /// The plant run's epoch (`PlantState::epoch`).
    epoch: u64 = Int, "epoch", "epoch", STATE, 20;
    /// Scheduled release of period k, CLOCK_MONOTONIC ns.
    release_ns: u64 = Int, "release_ns", "release_ns", STATE, 21;
    /// When state k was published, ns.
    state_publish_ns: u64 = Int, "state_publish_ns", "state_publish_ns", STATE, 22;
    /// How late the plant woke for the release (0 in lockstep, offline
    /// and in the handshake), ns.
    wakeup_ns: u64 = Int, "plant_wakeup_ns", "plant_wakeup_ns", INTERNAL, 23;
    /// State publish to torque receive, ns; [`u64::MAX`] when the torque
    /// missed the deadline.
    round_trip_ns: u64 = Int, "round_trip_ns", "round_trip_ns", INTERNAL, 24;
    /// The period's integration step, ns.
    integration_ns: u64 = Int, "plant_integration_ns", "plant_integration_ns", INTERNAL, 25;
    /// 1 if the torque missed the deadline (the last one was held).
    missed: u32 = Flag, "missed", "missed", STATE, 26;
    /// Flexible coordinates in use (8 NE).
    n_flex: u32 = Code, "n_flex", "n_flex", INTERNAL, 27;
}

impl PeriodRecord {
    /// Flexible coordinates in use, as a length (at most [`MAX_FLEX`]).
    pub fn n_flex(&self) -> usize {
        (self.n_flex as usize).min(MAX_FLEX)
    }
}

impl Default for PeriodRecord {
    fn default() -> Self {
        Self {
            t: 0.0,
            q: [0.0; 3],
            qd: [0.0; 3],
            qf: [0.0; MAX_FLEX],
            qfd: [0.0; MAX_FLEX],
            tip: [0.0; 3],
            tip_vel: [0.0; 3],
            tip_des: [0.0; 3],
            tip_vel_des: [0.0; 3],
            q_des: [0.0; 3],
            qd_des: [0.0; 3],
            torque: [0.0; 3],
            stage: 1,
            plant_mode: 0,
            link2_tip_v: 0.0,
            link2_tip_v_rate: 0.0,
            link3_tip_slope: 0.0,
            link3_tip_slope_rate: 0.0,
            seq: 0,
            epoch: 0,
            release_ns: 0,
            state_publish_ns: 0,
            wakeup_ns: 0,
            round_trip_ns: 0,
            integration_ns: 0,
            missed: 0,
            n_flex: 0,
        }
    }
}

/// The field of `name` (the struct field's name).
pub fn field(name: &str) -> Option<&'static Field> {
    FIELDS.iter().find(|f| f.name == name)
}

/// The record as a protobuf (proto3) message, field numbers from
/// [`FIELDS`]: every field, arrays as packed `repeated double`.
pub fn proto_schema() -> String {
    let mut s = String::from("syntax = \"proto3\";\npackage flexloop;\n\nmessage PeriodRecord {\n");
    for f in FIELDS {
        let ty = match f.kind {
            Kind::Int => "uint64",
            Kind::Code | Kind::Flag => "uint32",
            Kind::Num => "double",
            Kind::Joints | Kind::Axes | Kind::Flex => "repeated double",
        };
        let doc = f.doc.split_whitespace().collect::<Vec<_>>().join(" ");
        s += &format!("  // {doc}\n  {ty} {} = {};\n", f.name, f.proto);
    }
    s + "}\n"
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_field_is_listed_once_with_a_unique_key_column_and_number() {
        // The list is generated with the struct: their sizes agree, so no
        // field is missing from it.
        let bytes: usize = FIELDS
            .iter()
            .map(|f| match f.kind {
                Kind::Int | Kind::Num => 8,
                Kind::Code | Kind::Flag => 4,
                Kind::Joints | Kind::Axes => 24,
                Kind::Flex => 8 * MAX_FLEX,
            })
            .sum();
        assert_eq!(bytes, core::mem::size_of::<PeriodRecord>());
        for (i, a) in FIELDS.iter().enumerate() {
            for b in &FIELDS[i + 1..] {
                assert_ne!(a.name, b.name);
                assert_ne!(a.key, b.key, "{} and {}", a.name, b.name);
                assert_ne!(a.column, b.column, "{} and {}", a.name, b.name);
                assert_ne!(a.proto, b.proto, "{} and {}", a.name, b.name);
            }
            assert!(!a.doc.is_empty(), "{} has no doc", a.name);
        }
    }

    #[test]
    fn a_field_reads_and_writes_its_own_storage() {
        let mut r = PeriodRecord {
            n_flex: 2,
            ..PeriodRecord::default()
        };
        let t = field("t").unwrap();
        if let Slot::F64(v) = t.slot(&mut r) {
            *v = 0.25;
        }
        assert_eq!(r.t, 0.25);
        let qf = field("qf").unwrap();
        if let Slot::F64s(v) = qf.slot(&mut r) {
            v[..3].copy_from_slice(&[1.0, 2.0, 3.0]);
        }
        assert_eq!(qf.floats(&r), &[1.0, 2.0], "only the coordinates in use");
        assert_eq!(field("stage").unwrap().view(&r), View::U32(1));
        assert_eq!(
            field("tip").unwrap().columns(2),
            ["tip_x", "tip_y", "tip_z"]
        );
        assert_eq!(qf.columns(2), ["qf1", "qf2"]);
    }

    #[test]
    fn the_protobuf_schema_has_every_field_by_its_number() {
        let p = proto_schema();
        for f in FIELDS {
            assert!(p.contains(&format!(" {} = {};", f.name, f.proto)), "{p}");
        }
        assert!(p.contains("repeated double qf = 4;"));
    }
}
