//! Every message and key expression of the biomim bus.
//!
//! The protocol crate knows nothing but serde: no zenoh, no tokio. Services build and parse their
//! keys only through [`keys`], and put only [`Envelope`]d JSON on the wire, so that `zenoh get …
//! --decoder json` and any third-party client (eclipse-zenoh, zenoh-cli) can read every payload.
//!
//! Wire format: `{"schema": 1, "kind": "<message kind>", "body": {...}}`. [`decode`] rejects a
//! payload that is not JSON, has another schema version, another kind, or a body that fails the
//! message's own [`Message::validate`] (NaN, out-of-range numbers, wrong sizes). The key table is in
//! `protocol/README.md`.
//!
//! One exception, by default: the walking lockstep's two keys carry a binary frame
//! ([`lockstep`]; the same fields, checked alike), because there every µs of encoding counts
//! against the in-process loop. `--lockstep-codec json` puts JSON there too.

pub mod ga;
pub mod keys;
pub mod lockstep;
pub mod physics;
pub mod som;
pub mod status;
pub mod tops;

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

/// Version of every payload on the bus. Bump it when a message changes shape.
pub const SCHEMA_VERSION: u32 = 1;

/// The JSON media type every payload is published with.
pub const ENCODING_JSON: &str = "application/json";

/// Why a payload was rejected. The `Display` text is what services log and count.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ProtocolError {
    #[error("payload is not valid JSON for {kind}: {detail}")]
    Json { kind: &'static str, detail: String },
    #[error("schema version {found} is not the supported version {expected}")]
    Schema { found: u32, expected: u32 },
    #[error("message kind `{found}` where `{expected}` was expected")]
    Kind { found: String, expected: &'static str },
    #[error("payload is not a valid lockstep frame for {kind}: {detail}")]
    Frame { kind: &'static str, detail: String },
    #[error("invalid {kind}: {detail}")]
    Invalid { kind: &'static str, detail: String },
}

/// A message type of the bus.
pub trait Message: Serialize + DeserializeOwned {
    /// The `kind` field of the envelope, e.g. `ga.eval_batch`.
    const KIND: &'static str;
    /// Checks values serde cannot: finiteness, ranges, sizes.
    fn validate(&self) -> Result<(), String> {
        Ok(())
    }
}

/// The envelope around every payload.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Envelope<T> {
    pub schema: u32,
    pub kind: String,
    pub body: T,
}

/// Serialises a message into its enveloped JSON bytes.
pub fn encode<T: Message>(msg: &T) -> Vec<u8> {
    #[derive(Serialize)]
    struct Out<'a, T> {
        schema: u32,
        kind: &'static str,
        body: &'a T,
    }
    // Serialising plain data structs into a Vec cannot fail (no maps with non-string keys, no
    // custom serialisers); a failure here is a programming error in this crate.
    serde_json::to_vec(&Out { schema: SCHEMA_VERSION, kind: T::KIND, body: msg }).expect("protocol messages always serialise")
}

/// Parses and checks an enveloped payload.
pub fn decode<T: Message>(bytes: &[u8]) -> Result<T, ProtocolError> {
    #[derive(Deserialize)]
    struct Head {
        schema: u32,
        kind: String,
    }
    let head: Head = serde_json::from_slice(bytes).map_err(|e| ProtocolError::Json { kind: T::KIND, detail: e.to_string() })?;
    if head.schema != SCHEMA_VERSION {
        return Err(ProtocolError::Schema { found: head.schema, expected: SCHEMA_VERSION });
    }
    if head.kind != T::KIND {
        return Err(ProtocolError::Kind { found: head.kind, expected: T::KIND });
    }
    let env: Envelope<T> = serde_json::from_slice(bytes).map_err(|e| ProtocolError::Json { kind: T::KIND, detail: e.to_string() })?;
    env.body.validate().map_err(|detail| ProtocolError::Invalid { kind: T::KIND, detail })?;
    Ok(env.body)
}

/// Checks that every number is finite; `what` names the field in the error.
pub fn check_finite(what: &str, xs: &[f64]) -> Result<(), String> {
    match xs.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(format!("{what}[{i}] is not finite")),
        None => Ok(()),
    }
}

/// Checks that an identifier can be a single key-expression chunk: non-empty, at most 64 bytes of
/// `[A-Za-z0-9_.-]`. Run ids and instance names go into keys, so they must not hold `/`, `*`, `$`.
pub fn check_id(what: &str, id: &str) -> Result<(), String> {
    if id.is_empty() || id.len() > 64 {
        return Err(format!("{what} `{id}` must be 1..=64 characters"));
    }
    if let Some(c) = id.chars().find(|c| !(c.is_ascii_alphanumeric() || "_.-".contains(*c))) {
        return Err(format!("{what} `{id}` holds `{c}`; only [A-Za-z0-9_.-] are allowed"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::status::Status;

    fn status() -> Status {
        Status {
            service: "ga-worker".into(),
            instance: "w1".into(),
            version: "0.1.0".into(),
            run_id: None,
            uptime_s: 1.5,
            handled: 3,
            rejected: 1,
            last_rejection: Some("bad".into()),
            work: "idle".into(),
        }
    }

    #[test]
    fn round_trip() {
        let s = status();
        let bytes = encode(&s);
        let back: Status = decode(&bytes).unwrap();
        assert_eq!(back.instance, "w1");
        assert_eq!(back.handled, 3);
    }

    #[test]
    fn rejects_garbage_schema_and_kind() {
        assert!(matches!(decode::<Status>(b"not json"), Err(ProtocolError::Json { .. })));
        let wrong = br#"{"schema":99,"kind":"status","body":{}}"#;
        assert_eq!(decode::<Status>(wrong), Err(ProtocolError::Schema { found: 99, expected: SCHEMA_VERSION }));
        let kind = br#"{"schema":1,"kind":"ga.eval_batch","body":{}}"#;
        assert!(matches!(decode::<Status>(kind), Err(ProtocolError::Kind { .. })));
    }

    #[test]
    fn ids() {
        assert!(check_id("run id", "2026-12-13T00-00-00Z-paper").is_ok());
        assert!(check_id("run id", "a/b").is_err());
        assert!(check_id("run id", "").is_err());
        assert!(check_id("run id", "*").is_err());
    }
}
