//! The serialized form of FMU states, shared by both FMUs (each writes its own payload:
//! sabb's in `sabb/config.rs`, the element's in `element.rs`, after the driver's part).
//!
//! The serialized layout is versioned, pointer-free and little-endian:
//!
//! | bytes | content |
//! |---|---|
//! | 8 | magic `SABBFMU2` |
//! | 4 | layout version (u32) |
//! | 4 | length of the GUID (u32), then the GUID's bytes |
//! | 8 | payload length (u64), then the payload |
//! | 4 | CRC-32 (IEEE) of everything before it |
//!
//! The payload is a fixed sequence of f64 (IEEE-754 bits), u64 and u8
//! fields written by [`Encoder`] and read back by [`Decoder`], in the order of
//! each FMU's encoder (an integrator writes its own part through the [`Sink`] and
//! [`Source`] the codec implements). A blob from another FMU, another layout version, or
//! one truncated or altered anywhere is refused.

use crate::bearing::{BearingParams, Inputs, State};
use crate::solver::{RestoreError, Sink, Source};

use super::variables::{Causality, VariableInfo};

const MAGIC: &[u8; 8] = b"SABBFMU2";
/// Bump when the payload layout changes. (The bearing parameters' part follows each
/// FMU's variable table, so a new parameter needs no bump: a blob of the old table
/// comes with the old GUID and is refused by that.)
pub const LAYOUT_VERSION: u32 = 6;

/// The bearing parameters among the parameters of `table`, in its order: the part of
/// both FMUs' states that holds them, so that a parameter added to the table is saved
/// and restored with no edit here.
fn bearing_parameters(table: &'static [VariableInfo]) -> impl Iterator<Item = &'static VariableInfo> {
    let defaults = BearingParams::default();
    table.iter().filter(move |v| v.causality == Causality::Parameter && defaults.get(v.name).is_some())
}

/// Writes the bearing parameters of `table` (see [`decode_params`]).
pub(crate) fn encode_params(e: &mut Encoder, p: &BearingParams, table: &'static [VariableInfo]) {
    for v in bearing_parameters(table) {
        e.f64(p.get(v.name).unwrap_or(f64::NAN));
    }
}

/// Reads what [`encode_params`] wrote, refusing a value that the parameter cannot hold
/// (an integer that is not whole, a code with no meaning).
pub(crate) fn decode_params(d: &mut Decoder, table: &'static [VariableInfo]) -> Result<BearingParams, DecodeError> {
    let mut p = BearingParams::default();
    for v in bearing_parameters(table) {
        let x = d.f64()?;
        p.set(v.name, x);
        if p.get(v.name) != Some(x) {
            return Err("a parameter in the serialized state holds a value it cannot take");
        }
    }
    Ok(p)
}

pub struct Encoder(pub(crate) Vec<u8>);

impl Encoder {
    pub(crate) fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_bits().to_le_bytes());
    }
    pub(crate) fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn u8(&mut self, v: u8) {
        self.0.push(v);
    }
    pub(crate) fn vector3(&mut self, v: &nalgebra::Vector3<f64>) {
        v.iter().for_each(|x| self.f64(*x));
    }
    pub(crate) fn state(&mut self, v: &State) {
        v.iter().for_each(|x| self.f64(*x));
    }
    pub(crate) fn flag(&mut self, v: bool) {
        self.u8(v as u8);
    }
    pub(crate) fn optional(&mut self, v: Option<f64>) {
        self.flag(v.is_some());
        self.f64(v.unwrap_or(0.0));
    }
    pub(crate) fn inputs(&mut self, u: &Inputs) {
        self.vector3(&u.force);
        self.f64(u.omega_s);
    }
}

/// An integrator's numbers as f64, its counts as u64.
impl Sink for Encoder {
    fn number(&mut self, x: f64) {
        self.f64(x);
    }
    fn count(&mut self, n: u64) {
        self.u64(n);
    }
}

impl Source for Decoder<'_> {
    fn number(&mut self) -> Result<f64, RestoreError> {
        self.f64()
    }
    fn count(&mut self) -> Result<u64, RestoreError> {
        self.u64()
    }
}

/// `payload` with the header (magic, layout version, the FMU's GUID, length) and the
/// checksum of the module's table around it.
pub(crate) fn frame(guid: &str, payload: &[u8]) -> Vec<u8> {
    let mut out = Encoder(Vec::with_capacity(payload.len() + 64));
    out.0.extend_from_slice(MAGIC);
    out.0.extend_from_slice(&LAYOUT_VERSION.to_le_bytes());
    out.0.extend_from_slice(&(guid.len() as u32).to_le_bytes());
    out.0.extend_from_slice(guid.as_bytes());
    out.u64(payload.len() as u64);
    out.0.extend_from_slice(payload);
    let crc = crc32fast::hash(&out.0);
    out.0.extend_from_slice(&crc.to_le_bytes());
    out.0
}

/// The payload of a serialized state of the FMU with `guid`, or why it is refused.
pub(crate) fn unframe<'a>(guid: &str, bytes: &'a [u8]) -> Result<&'a [u8], DecodeError> {
    if bytes.len() < MAGIC.len() + 4 + 4 {
        return Err("the serialized state is truncated");
    }
    if &bytes[..8] != MAGIC {
        return Err("the bytes are not a serialized state of this FMU (bad magic)");
    }
    let (body, crc) = bytes.split_at(bytes.len() - 4);
    let mut d = Decoder { bytes: &bytes[8..] };
    let version = u32::from_le_bytes(d.array()?);
    if version != LAYOUT_VERSION {
        return Err("the serialized state has another layout version");
    }
    let guid_len = u32::from_le_bytes(d.array()?) as usize;
    if d.take(guid_len)? != guid.as_bytes() {
        return Err("the serialized state comes from an FMU with another GUID");
    }
    let payload_len = d.usize()?;
    if d.bytes.len() != payload_len.checked_add(4).ok_or("the payload length is out of range")? {
        return Err("the serialized state has the wrong length (truncated or padded)");
    }
    if crc32fast::hash(body) != u32::from_le_bytes([crc[0], crc[1], crc[2], crc[3]]) {
        return Err("the serialized state fails its checksum (corrupted)");
    }
    Ok(&d.bytes[..payload_len])
}

/// Why a serialized state was refused.
pub type DecodeError = &'static str;

pub struct Decoder<'a> {
    pub(crate) bytes: &'a [u8],
}

impl<'a> Decoder<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], DecodeError> {
        if self.bytes.len() < n {
            return Err("the serialized state is truncated");
        }
        let (head, tail) = self.bytes.split_at(n);
        self.bytes = tail;
        Ok(head)
    }
    fn array<const N: usize>(&mut self) -> Result<[u8; N], DecodeError> {
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(N)?);
        Ok(a)
    }
    pub(crate) fn f64(&mut self) -> Result<f64, DecodeError> {
        Ok(f64::from_bits(u64::from_le_bytes(self.array()?)))
    }
    pub(crate) fn u64(&mut self) -> Result<u64, DecodeError> {
        Ok(u64::from_le_bytes(self.array()?))
    }
    pub(crate) fn u8(&mut self) -> Result<u8, DecodeError> {
        Ok(self.take(1)?[0])
    }
    pub(crate) fn usize(&mut self) -> Result<usize, DecodeError> {
        usize::try_from(self.u64()?).map_err(|_| "a count in the serialized state is out of range")
    }
    pub(crate) fn vector3(&mut self) -> Result<nalgebra::Vector3<f64>, DecodeError> {
        Ok(nalgebra::Vector3::new(self.f64()?, self.f64()?, self.f64()?))
    }
    pub(crate) fn state(&mut self) -> Result<State, DecodeError> {
        let mut s = State::zeros();
        for x in s.iter_mut() {
            *x = self.f64()?;
        }
        Ok(s)
    }
    pub(crate) fn flag(&mut self) -> Result<bool, DecodeError> {
        match self.u8()? {
            0 => Ok(false),
            1 => Ok(true),
            _ => Err("a flag in the serialized state is neither 0 nor 1"),
        }
    }
    pub(crate) fn optional(&mut self) -> Result<Option<f64>, DecodeError> {
        let present = self.flag();
        let v = self.f64()?;
        Ok(present?.then_some(v))
    }
    pub(crate) fn inputs(&mut self) -> Result<Inputs, DecodeError> {
        Ok(Inputs { force: self.vector3()?, omega_s: self.f64()? })
    }
}
