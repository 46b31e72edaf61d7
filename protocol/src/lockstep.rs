//! The lockstep frame: the walker's state to the CPG controller and its targets back, as
//! fixed-layout little-endian binary instead of JSON (issue 3's bus benchmark).
//!
//! Why a second codec on one channel: a lockstep tick is a round trip in which every µs counts
//! against the in-process loop, and JSON both ways cost about 17–37 µs per tick in-process
//! (`biomim bench walk`'s "through JSON" loop) against a physics tick of about 90 µs. The frame
//! carries the same fields as the JSON messages, f64 bits exactly (serde_json's reading of a
//! printed f64 is not always exact: see the tests), so a walk over the bus is the in-process
//! walk bit for bit; it is checked by the same [`Message::validate`], and is used only on the two
//! lockstep keys ([`crate::physics::controller_tick`], [`crate::physics::controller_targets`]).
//! Telemetry (`physics::walker_state`) stays JSON for dashboards and `zenoh subscribe`. The
//! simulator picks the codec of its ticks ([`LockstepCodec`]); the controller answers in the
//! codec of the tick; the simulator reads answers in either codec (a third-party controller may
//! answer in JSON, `tests/python/rogue_controller.py`), and a rejection
//! ([`crate::physics::TickRejected`]) is always JSON.
//!
//! Layout (every number little-endian):
//!
//! ```text
//! magic     4 bytes  "BMLS"
//! version   u8       1, or 2 (FRAME_VERSION_ROTATION) when the message has hip rotation
//! kind      u8       1 = physics.walker_state, 2 = physics.joint_targets
//! run_id    u8 length, then that many bytes of UTF-8
//! tick      u64
//! -- kind 1, the state (without `bodies`: the poses are for drawing) --
//! time_s f64; angles, velocities, torques: each a vector (u8 count, then f64s);
//! feet: 2 × (u8 flags: bit 0 heel, bit 1 toe; heel_force f64; toe_force f64);
//! pelvis_pos 3 f64; pelvis_rot 4 f64 (x, y, z, w); pelvis_vel 3 f64; trunk_tilt f64;
//! ankles 6 f64 (right x y z, left x y z); pelvis_height_m f64; weight_n f64;
//! applied_targets vector; abduction vector; version 2 only: rotation vector
//! -- kind 2, the targets --
//! targets vector; neurons vector; abduction vector; version 2 only: rotation vector
//! ```
//!
//! A message without hip rotation (every walker before `hip_rotation`, and the default one) is
//! written as version 1, byte for byte the frame of before; with it, as version 2. Readers take
//! both.
//!
//! Vectors carry their count so that a wrong size is reported as JSON's would be (by `validate`),
//! not misread. Trailing bytes are an error.

use crate::physics::{FootSense, JointTargets, WalkerState};
use crate::{Message, ProtocolError};

pub const MAGIC: [u8; 4] = *b"BMLS";
pub const FRAME_VERSION: u8 = 1;
/// The version of a frame that carries hip rotation (one more vector at its end).
pub const FRAME_VERSION_ROTATION: u8 = 2;
/// The media type lockstep frames are published with.
pub const ENCODING_LOCKSTEP: &str = "application/x-biomim-lockstep";
const KIND_STATE: u8 = 1;
const KIND_TARGETS: u8 = 2;

/// How the simulator encodes its ticks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LockstepCodec {
    /// The binary frame of this module (the default: the fast one).
    #[default]
    Binary,
    /// Enveloped JSON, as every other payload of the bus (readable with `zenoh subscribe`).
    Json,
}

impl LockstepCodec {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Binary => "binary",
            Self::Json => "json",
        }
    }
}

impl std::str::FromStr for LockstepCodec {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "binary" => Ok(Self::Binary),
            "json" => Ok(Self::Json),
            other => Err(format!("lockstep codec `{other}`: expected `binary` or `json`")),
        }
    }
}

/// Whether a payload is a lockstep frame (else it is read as JSON).
pub fn is_frame(bytes: &[u8]) -> bool {
    bytes.starts_with(&MAGIC)
}

fn head(out: &mut Vec<u8>, kind: u8, run_id: &str, tick: u64, rotation: &[f64]) {
    out.extend_from_slice(&MAGIC);
    out.push(if rotation.is_empty() { FRAME_VERSION } else { FRAME_VERSION_ROTATION });
    out.push(kind);
    // Run ids are at most 64 bytes (`check_id`); a longer one is cut here and then fails the
    // decoder's `validate` on the far side, which names it.
    let id = &run_id.as_bytes()[..run_id.len().min(255)];
    out.push(id.len() as u8);
    out.extend_from_slice(id);
    out.extend_from_slice(&tick.to_le_bytes());
}

fn f64s(out: &mut Vec<u8>, xs: &[f64]) {
    for x in xs {
        out.extend_from_slice(&x.to_le_bytes());
    }
}

fn vector(out: &mut Vec<u8>, xs: &[f64]) {
    // A count over 255 cannot be written; no message of this channel has one (the largest is
    // the 18 neurons), and `validate` on the far side rejects the cut vector by its size.
    let n = xs.len().min(255);
    out.push(n as u8);
    f64s(out, &xs[..n]);
}

/// The state as a frame, without its `bodies` (drawing only; they go out as telemetry).
pub fn encode_state(s: &WalkerState) -> Vec<u8> {
    let mut out = Vec::with_capacity(512);
    head(&mut out, KIND_STATE, &s.run_id, s.tick, &s.rotation);
    f64s(&mut out, &[s.time_s]);
    vector(&mut out, &s.angles);
    vector(&mut out, &s.velocities);
    vector(&mut out, &s.torques);
    for f in &s.feet {
        out.push(u8::from(f.heel) | (u8::from(f.toe) << 1));
        f64s(&mut out, &[f.heel_force, f.toe_force]);
    }
    f64s(&mut out, &s.pelvis_pos);
    f64s(&mut out, &s.pelvis_rot);
    f64s(&mut out, &s.pelvis_vel);
    f64s(&mut out, &[s.trunk_tilt]);
    f64s(&mut out, &s.ankles[0]);
    f64s(&mut out, &s.ankles[1]);
    f64s(&mut out, &[s.pelvis_height_m, s.weight_n]);
    vector(&mut out, &s.applied_targets);
    vector(&mut out, &s.abduction);
    if !s.rotation.is_empty() {
        vector(&mut out, &s.rotation);
    }
    out
}

/// The targets as a frame.
pub fn encode_targets(t: &JointTargets) -> Vec<u8> {
    let mut out = Vec::with_capacity(64 + 8 * (t.targets.len() + t.neurons.len() + t.abduction.len() + t.rotation.len()));
    head(&mut out, KIND_TARGETS, &t.run_id, t.tick, &t.rotation);
    vector(&mut out, &t.targets);
    vector(&mut out, &t.neurons);
    vector(&mut out, &t.abduction);
    if !t.rotation.is_empty() {
        vector(&mut out, &t.rotation);
    }
    out
}

/// Reads a frame front to back; every error names the field it stopped at.
struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
    kind: &'static str,
}

impl<'a> Reader<'a> {
    fn err(&self, detail: String) -> ProtocolError {
        ProtocolError::Frame { kind: self.kind, detail }
    }
    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], ProtocolError> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len());
        let Some(end) = end else {
            return Err(self.err(format!("{what}: the frame ends at byte {} of the {} needed", self.bytes.len(), self.at + n)));
        };
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn u8(&mut self, what: &str) -> Result<u8, ProtocolError> {
        Ok(self.take(1, what)?[0])
    }
    fn f64(&mut self, what: &str) -> Result<f64, ProtocolError> {
        let b = self.take(8, what)?;
        Ok(f64::from_le_bytes(b.try_into().expect("8 bytes")))
    }
    fn array<const N: usize>(&mut self, what: &str) -> Result<[f64; N], ProtocolError> {
        let mut a = [0.0; N];
        for x in &mut a {
            *x = self.f64(what)?;
        }
        Ok(a)
    }
    fn vector(&mut self, what: &str) -> Result<Vec<f64>, ProtocolError> {
        let n = self.u8(what)? as usize;
        (0..n).map(|_| self.f64(what)).collect()
    }
    /// Magic, version, kind, run id and tick; whether the frame carries hip rotation.
    fn head(&mut self, kind: u8) -> Result<(String, u64, bool), ProtocolError> {
        if self.take(4, "magic")? != MAGIC {
            return Err(self.err("it does not start with the magic bytes BMLS".into()));
        }
        let v = self.u8("version")?;
        if v != FRAME_VERSION && v != FRAME_VERSION_ROTATION {
            return Err(self.err(format!("frame version {v} is not a supported version ({FRAME_VERSION}, or {FRAME_VERSION_ROTATION} with hip rotation)")));
        }
        let k = self.u8("kind")?;
        if k != kind {
            return Err(self.err(format!("frame kind {k} where {kind} was expected")));
        }
        let n = self.u8("run_id length")? as usize;
        let id = self.take(n, "run_id")?;
        let run_id = std::str::from_utf8(id).map_err(|e| self.err(format!("run_id is not UTF-8: {e}")))?.to_string();
        let tick = u64::from_le_bytes(self.take(8, "tick")?.try_into().expect("8 bytes"));
        Ok((run_id, tick, v == FRAME_VERSION_ROTATION))
    }
    fn end<T: Message>(self, msg: T) -> Result<T, ProtocolError> {
        if self.at != self.bytes.len() {
            return Err(self.err(format!("{} bytes after the end of the frame", self.bytes.len() - self.at)));
        }
        msg.validate().map_err(|detail| ProtocolError::Invalid { kind: T::KIND, detail })?;
        Ok(msg)
    }
}

/// Parses and checks a state frame (its `bodies` empty).
pub fn decode_state(bytes: &[u8]) -> Result<WalkerState, ProtocolError> {
    let mut r = Reader { bytes, at: 0, kind: WalkerState::KIND };
    let (run_id, tick, has_rotation) = r.head(KIND_STATE)?;
    let time_s = r.f64("time_s")?;
    let angles = r.vector("angles")?;
    let velocities = r.vector("velocities")?;
    let torques = r.vector("torques")?;
    let mut feet = [FootSense::default(); 2];
    for f in &mut feet {
        let flags = r.u8("foot flags")?;
        if flags > 3 {
            return Err(r.err(format!("foot flags {flags} (bit 0 heel, bit 1 toe; nothing else)")));
        }
        *f = FootSense { heel: flags & 1 != 0, toe: flags & 2 != 0, heel_force: r.f64("heel_force")?, toe_force: r.f64("toe_force")? };
    }
    let pelvis_pos = r.array("pelvis_pos")?;
    let pelvis_rot = r.array("pelvis_rot")?;
    let pelvis_vel = r.array("pelvis_vel")?;
    let trunk_tilt = r.f64("trunk_tilt")?;
    let ankles = [r.array("ankles")?, r.array("ankles")?];
    let pelvis_height_m = r.f64("pelvis_height_m")?;
    let weight_n = r.f64("weight_n")?;
    let applied_targets = r.vector("applied_targets")?;
    let abduction = r.vector("abduction")?;
    let rotation = if has_rotation { r.vector("rotation")? } else { Vec::new() };
    let msg = WalkerState {
        run_id,
        tick,
        time_s,
        angles,
        velocities,
        torques,
        feet,
        pelvis_pos,
        pelvis_rot,
        pelvis_vel,
        trunk_tilt,
        ankles,
        pelvis_height_m,
        weight_n,
        bodies: Vec::new(),
        applied_targets,
        abduction,
        rotation,
    };
    r.end(msg)
}

/// Parses and checks a targets frame.
pub fn decode_targets(bytes: &[u8]) -> Result<JointTargets, ProtocolError> {
    let mut r = Reader { bytes, at: 0, kind: JointTargets::KIND };
    let (run_id, tick, has_rotation) = r.head(KIND_TARGETS)?;
    let targets = r.vector("targets")?;
    let neurons = r.vector("neurons")?;
    let abduction = r.vector("abduction")?;
    let rotation = if has_rotation { r.vector("rotation")? } else { Vec::new() };
    r.end(JointTargets { run_id, tick, targets, neurons, abduction, rotation })
}

/// A state in the given codec (JSON without `bodies`, as the frame).
pub fn encode_state_as(codec: LockstepCodec, s: &WalkerState) -> Vec<u8> {
    match codec {
        LockstepCodec::Binary => encode_state(s),
        LockstepCodec::Json if s.bodies.is_empty() => crate::encode(s),
        LockstepCodec::Json => crate::encode(&WalkerState { bodies: Vec::new(), ..s.clone() }),
    }
}

/// A state in either codec, told apart by the frame's magic bytes (JSON starts with `{`).
pub fn decode_state_any(bytes: &[u8]) -> Result<(WalkerState, LockstepCodec), ProtocolError> {
    if is_frame(bytes) {
        decode_state(bytes).map(|s| (s, LockstepCodec::Binary))
    } else {
        crate::decode(bytes).map(|s| (s, LockstepCodec::Json))
    }
}

/// Targets in either codec, told apart as [`decode_state_any`] does.
pub fn decode_targets_any(bytes: &[u8]) -> Result<JointTargets, ProtocolError> {
    if is_frame(bytes) {
        decode_targets(bytes)
    } else {
        crate::decode(bytes)
    }
}

/// Targets in the given codec.
pub fn encode_targets_as(codec: LockstepCodec, t: &JointTargets) -> Vec<u8> {
    match codec {
        LockstepCodec::Binary => encode_targets(t),
        LockstepCodec::Json => crate::encode(t),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::Body;

    fn state() -> WalkerState {
        WalkerState {
            run_id: "r-1".into(),
            tick: 1234,
            time_s: 12.34,
            angles: (0..9).map(|i| 0.1 * i as f64 - 0.3).collect(),
            // Values JSON prints long: the frame must carry their bits exactly.
            velocities: (0..9).map(|i| std::f64::consts::PI / (i as f64 + 3.0)).collect(),
            torques: (0..9).map(|i| -1e-300 * i as f64).collect(),
            feet: [FootSense { heel: true, toe: false, heel_force: 412.5, toe_force: 0.0 }, FootSense { heel: false, toe: true, heel_force: 0.0, toe_force: 1e-9 }],
            pelvis_pos: [1.0, 0.93, -0.01],
            pelvis_rot: [0.0, 0.1, 0.0, 0.995],
            pelvis_vel: [1.3, 0.0, 0.02],
            trunk_tilt: 0.05,
            ankles: [[0.9, 0.08, -0.1], [1.2, 0.1, 0.1]],
            pelvis_height_m: 0.93,
            weight_n: 686.7,
            bodies: vec![],
            applied_targets: vec![0.2; 9],
            abduction: vec![0.01, -0.02],
            rotation: vec![],
        }
    }

    fn targets() -> JointTargets {
        JointTargets {
            run_id: "r-1".into(),
            tick: 1234,
            targets: vec![0.1, -0.2, 0.3, 0.4, -0.5, 0.6, 0.0, 0.0, 0.0],
            neurons: (0..18).map(|i| i as f64 / 7.0).collect(),
            abduction: vec![],
            rotation: vec![],
        }
    }

    /// Without hip rotation a frame is version 1, the frame of before the joint existed; with
    /// it, version 2 carrying the rotation vector at its end, round trip bit for bit. A version
    /// 1 frame with bytes after it is still refused (no silent rotation).
    #[test]
    fn hip_rotation_travels_in_version_2_frames_only() {
        let (s, t) = (state(), targets());
        assert_eq!(encode_state(&s)[4], FRAME_VERSION);
        assert_eq!(encode_targets(&t)[4], FRAME_VERSION);
        let s2 = WalkerState { rotation: vec![0.05, -std::f64::consts::FRAC_1_SQRT_2 / 10.0], ..s.clone() };
        let t2 = JointTargets { rotation: vec![-0.1, 1.0 / 3.0], ..t.clone() };
        let (fs, ft) = (encode_state(&s2), encode_targets(&t2));
        assert_eq!((fs[4], ft[4]), (FRAME_VERSION_ROTATION, FRAME_VERSION_ROTATION));
        assert_eq!(fs.len(), encode_state(&s).len() + 1 + 16);
        assert_eq!(decode_state(&fs).unwrap(), s2);
        assert_eq!(decode_targets(&ft).unwrap(), t2);
        // The version byte says what follows: a v1 frame with a rotation vector appended, or a
        // v2 frame without one, is an error that names it.
        let mut v1_plus = encode_targets(&t);
        v1_plus.extend_from_slice(&ft[encode_targets(&t).len()..]);
        assert!(decode_targets(&v1_plus).unwrap_err().to_string().contains("17 bytes after the end"));
        let mut v2_short = encode_targets(&t);
        v2_short[4] = FRAME_VERSION_ROTATION;
        assert!(decode_targets(&v2_short).unwrap_err().to_string().contains("rotation"));
        let bad = JointTargets { rotation: vec![0.1], ..t };
        assert!(decode_targets(&encode_targets(&bad)).unwrap_err().to_string().contains("1 rotation targets"));
    }

    #[test]
    fn frames_round_trip_bit_for_bit() {
        let s = state();
        assert_eq!(decode_state(&encode_state(&s)).unwrap(), s);
        let t = targets();
        assert_eq!(decode_targets(&encode_targets(&t)).unwrap(), t);
        assert_eq!(decode_targets_any(&encode_targets_as(LockstepCodec::Binary, &t)).unwrap(), t);
        let j = decode_targets_any(&encode_targets_as(LockstepCodec::Json, &t)).unwrap();
        assert_eq!((j.tick, j.targets.len(), j.neurons.len()), (t.tick, 9, 18));
        let (b, codec) = decode_state_any(&encode_state_as(LockstepCodec::Binary, &s)).unwrap();
        assert_eq!((b, codec), (s.clone(), LockstepCodec::Binary));
        // JSON is told apart and read too, but serde_json (without its `float_roundtrip`
        // feature) is not exact: this very state came back with -0.19999999999999998 read as
        // -0.2 and -3e-300 as -2.9999999999999996e-300. Hence the frame.
        let (j, codec) = decode_state_any(&encode_state_as(LockstepCodec::Json, &s)).unwrap();
        assert_eq!(codec, LockstepCodec::Json);
        assert_eq!((j.run_id.as_str(), j.tick, j.feet), (s.run_id.as_str(), s.tick, s.feet));
        assert!(j.angles.iter().zip(&s.angles).all(|(a, b)| (a - b).abs() <= 1e-15));
    }

    #[test]
    fn bodies_are_left_out_in_both_codecs() {
        let mut s = state();
        s.bodies = vec![Body { name: "pelvis".into(), pos: [0.0; 3], rot: [0.0, 0.0, 0.0, 1.0], half_size: [0.1; 3] }];
        for codec in [LockstepCodec::Binary, LockstepCodec::Json] {
            let (back, _) = decode_state_any(&encode_state_as(codec, &s)).unwrap();
            assert!(back.bodies.is_empty(), "{codec:?}");
            assert_eq!(back.tick, s.tick);
        }
    }

    #[test]
    fn bad_frames_are_named() {
        let good = encode_targets(&targets());
        // Cut anywhere: an error naming what is missing, never a panic.
        for n in 0..good.len() {
            let e = decode_targets(&good[..n]).unwrap_err().to_string();
            assert!(e.contains("lockstep frame") && e.contains("physics.joint_targets"), "{n}: {e}");
        }
        let mut long = good.clone();
        long.push(0);
        assert!(decode_targets(&long).unwrap_err().to_string().contains("1 bytes after the end"));
        let mut v3 = good.clone();
        v3[4] = 3;
        assert!(decode_targets(&v3).unwrap_err().to_string().contains("frame version 3"));
        // A state frame where targets are expected.
        assert!(decode_targets(&encode_state(&state())).unwrap_err().to_string().contains("frame kind 1 where 2"));
        assert!(decode_targets(b"\x00not json").unwrap_err().to_string().contains("magic"));
        // NaN and wrong sizes fail `validate`, as in JSON.
        let mut t = targets();
        t.targets[8] = f64::NAN;
        let e = decode_targets(&encode_targets(&t)).unwrap_err().to_string();
        assert!(e.contains("targets[8] is not finite"), "{e}");
        t.targets = vec![0.1; 5];
        let e = decode_targets(&encode_targets(&t)).unwrap_err().to_string();
        assert!(e.contains("5 targets"), "{e}");
        let mut s = state();
        s.feet[0].heel_force = -1.0;
        assert!(decode_state(&encode_state(&s)).unwrap_err().to_string().contains("negative"));
        let mut flags = encode_state(&state());
        let at = 4 + 1 + 1 + 1 + 3 + 8 + 8 + 3 * (1 + 9 * 8);
        assert_eq!(flags[at], 1, "the right foot's flags sit there");
        flags[at] = 9;
        assert!(decode_state(&flags).unwrap_err().to_string().contains("foot flags 9"));
    }

    #[test]
    fn codec_names_parse() {
        assert_eq!("binary".parse::<LockstepCodec>(), Ok(LockstepCodec::Binary));
        assert_eq!("json".parse::<LockstepCodec>(), Ok(LockstepCodec::Json));
        assert!("xml".parse::<LockstepCodec>().unwrap_err().contains("`xml`"));
    }
}
