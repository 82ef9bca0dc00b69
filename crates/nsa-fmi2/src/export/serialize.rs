//! The byte format of serialized FMU states, and the little writer/reader that models use
//! for their payload.
//!
//! Layout (all integers little endian):
//!
//! ```text
//! magic "NSAFMI2S" (8) | format version u32 | GUID length u32 | GUID bytes
//! | instance part (FMI state u8, time, start time, stop-time flag u8 + f64, last DoStep status u8)
//! | payload length u64 | payload (the model's own bytes)
//! | checksum: first 8 bytes of SHA-256 of everything before
//! ```
//!
//! Reals are stored as their IEEE-754 bits, so a restore is bitwise exact.

use sha2::{Digest, Sha256};

/// The first eight bytes of every state this layer writes.
pub const MAGIC: &[u8; 8] = b"NSAFMI2S";
/// The current format version.
pub const FORMAT_VERSION: u32 = 1;

/// Why a byte string is not a state this instance can restore.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StateError {
    #[error("{0} bytes is too short for a serialized FMU state of this layer")]
    TooShort(usize),
    #[error("the bytes do not start with the magic 'NSAFMI2S': not an FMU state of nsa-fmi2")]
    BadMagic,
    #[error("format version {found} is not supported (this FMU reads version {expected})")]
    Version { found: u32, expected: u32 },
    #[error("the state belongs to the model with GUID {found}, not to this one ({expected})")]
    WrongModel { found: String, expected: String },
    #[error("checksum mismatch: the bytes are corrupted")]
    Checksum,
    #[error("truncated: needed {needed} more bytes at offset {offset}")]
    Truncated { offset: usize, needed: usize },
    #[error("invalid value at offset {offset}: {what}")]
    Invalid { offset: usize, what: String },
    #[error("{0} trailing bytes after the payload")]
    Trailing(usize),
}

/// Appends values to a state payload.
#[derive(Debug, Default, Clone)]
pub struct StateWriter {
    buf: Vec<u8>,
}

impl StateWriter {
    pub fn new() -> Self {
        Self::default()
    }
    pub fn f64(&mut self, v: f64) {
        self.buf.extend_from_slice(&v.to_bits().to_le_bytes());
    }
    pub fn f64s(&mut self, v: &[f64]) {
        for x in v {
            self.f64(*x);
        }
    }
    pub fn u64(&mut self, v: u64) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn u32(&mut self, v: u32) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn i32(&mut self, v: i32) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    pub fn bool(&mut self, v: bool) {
        self.buf.push(u8::from(v));
    }
    pub fn bytes(&mut self, v: &[u8]) {
        self.buf.extend_from_slice(v);
    }
    pub fn into_bytes(self) -> Vec<u8> {
        self.buf
    }
    pub fn len(&self) -> usize {
        self.buf.len()
    }
    pub fn is_empty(&self) -> bool {
        self.buf.is_empty()
    }
}

/// Reads values back from a state payload; every read checks the length.
#[derive(Debug, Clone)]
pub struct StateReader<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> StateReader<'a> {
    pub fn new(buf: &'a [u8]) -> Self {
        Self { buf, pos: 0 }
    }
    pub fn take(&mut self, n: usize) -> Result<&'a [u8], StateError> {
        let rest = self.buf.len() - self.pos;
        if rest < n {
            return Err(StateError::Truncated {
                offset: self.pos,
                needed: n - rest,
            });
        }
        let s = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }
    fn arr<const N: usize>(&mut self) -> Result<[u8; N], StateError> {
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(N)?);
        Ok(a)
    }
    pub fn f64(&mut self) -> Result<f64, StateError> {
        Ok(f64::from_bits(u64::from_le_bytes(self.arr()?)))
    }
    pub fn f64s<const N: usize>(&mut self) -> Result<[f64; N], StateError> {
        let mut a = [0.0; N];
        for x in &mut a {
            *x = self.f64()?;
        }
        Ok(a)
    }
    pub fn u64(&mut self) -> Result<u64, StateError> {
        Ok(u64::from_le_bytes(self.arr()?))
    }
    pub fn u32(&mut self) -> Result<u32, StateError> {
        Ok(u32::from_le_bytes(self.arr()?))
    }
    pub fn i32(&mut self) -> Result<i32, StateError> {
        Ok(i32::from_le_bytes(self.arr()?))
    }
    pub fn u8(&mut self) -> Result<u8, StateError> {
        Ok(self.arr::<1>()?[0])
    }
    pub fn bool(&mut self) -> Result<bool, StateError> {
        let at = self.pos;
        match self.u8()? {
            0 => Ok(false),
            1 => Ok(true),
            b => Err(StateError::Invalid {
                offset: at,
                what: format!("boolean byte {b}"),
            }),
        }
    }
    pub fn position(&self) -> usize {
        self.pos
    }
    /// Fails unless every byte was read.
    pub fn finish(&self) -> Result<(), StateError> {
        match self.buf.len() - self.pos {
            0 => Ok(()),
            n => Err(StateError::Trailing(n)),
        }
    }
}

/// The instance-level part of a state (besides the model payload).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InstancePart {
    pub fmi_state: u8,
    pub time: f64,
    pub start_time: f64,
    pub stop_time: Option<f64>,
    pub last_step_status: u8,
}

/// Frames `payload` with the header, the instance part and the checksum.
pub fn frame(guid: &str, inst: &InstancePart, payload: &[u8]) -> Vec<u8> {
    let mut w = StateWriter::new();
    w.bytes(MAGIC);
    w.u32(FORMAT_VERSION);
    w.u32(guid.len() as u32);
    w.bytes(guid.as_bytes());
    w.u8(inst.fmi_state);
    w.f64(inst.time);
    w.f64(inst.start_time);
    w.bool(inst.stop_time.is_some());
    w.f64(inst.stop_time.unwrap_or(0.0));
    w.u8(inst.last_step_status);
    w.u64(payload.len() as u64);
    w.bytes(payload);
    let mut bytes = w.into_bytes();
    let sum = Sha256::digest(&bytes);
    bytes.extend_from_slice(&sum[..8]);
    bytes
}

/// Checks the framing of `bytes` (magic, version, GUID, checksum) and returns the instance
/// part and the model payload.
pub fn unframe<'a>(guid: &str, bytes: &'a [u8]) -> Result<(InstancePart, &'a [u8]), StateError> {
    if bytes.len() < MAGIC.len() + 4 + 4 + 8 {
        return Err(StateError::TooShort(bytes.len()));
    }
    if &bytes[..8] != MAGIC {
        return Err(StateError::BadMagic);
    }
    let (body, sum) = bytes.split_at(bytes.len() - 8);
    let mut r = StateReader::new(body);
    r.take(8)?;
    let version = r.u32()?;
    if version != FORMAT_VERSION {
        return Err(StateError::Version {
            found: version,
            expected: FORMAT_VERSION,
        });
    }
    let glen = r.u32()? as usize;
    let g = r.take(glen)?;
    if g != guid.as_bytes() {
        return Err(StateError::WrongModel {
            found: String::from_utf8_lossy(g).into_owned(),
            expected: guid.to_string(),
        });
    }
    if Sha256::digest(body)[..8] != *sum {
        return Err(StateError::Checksum);
    }
    let fmi_state = r.u8()?;
    let time = r.f64()?;
    let start_time = r.f64()?;
    let has_stop = r.bool()?;
    let stop = r.f64()?;
    let last_step_status = r.u8()?;
    let n = r.u64()? as usize;
    let payload = r.take(n)?;
    r.finish()?;
    Ok((
        InstancePart {
            fmi_state,
            time,
            start_time,
            stop_time: has_stop.then_some(stop),
            last_step_status,
        },
        payload,
    ))
}
