//! `duration_s`: seconds, or infinity, which JSON cannot hold as a
//! number: written as the string "inf" (read back from TOML's `inf`, a
//! number, or that string), so that a run with no end survives the JSON
//! the processes announce it in.

use serde::{Deserialize, Deserializer, Serializer, de::Error};

pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
    match *v == f64::INFINITY {
        true => s.serialize_str("inf"),
        false => s.serialize_f64(*v),
    }
}

#[derive(Deserialize)]
#[serde(untagged)]
enum Either {
    Number(f64),
    Text(String),
}

pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    match Either::deserialize(d)? {
        Either::Number(v) => Ok(v),
        Either::Text(t) if t == "inf" => Ok(f64::INFINITY),
        Either::Text(t) => Err(D::Error::custom(format!(
            "expected seconds or \"inf\", got \"{t}\""
        ))),
    }
}
