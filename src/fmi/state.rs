//! FMU state snapshots and their serialized form.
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
//! The payload is a fixed sequence of f64 (IEEE-754 bits), u64, i64 and u8
//! fields written by [`Encoder`] and read back by [`Decoder`], in the order of
//! `FmuState::encode`. A blob from another FMU, another layout version, or
//! one truncated or altered anywhere is refused.

use crate::bearing::{BearingParams, DampingLaw, InputRamp, Inputs, State};
use crate::simulation::Snapshot;
use crate::solver::{Bdf, Rk4, Rosenbrock, Solver, Stats, BDF_MAX_ORDER};

use super::core::Phase;
use super::element::ElementState;
use super::instance::Config;
use super::variables::GUID;

const MAGIC: &[u8; 8] = b"SABBFMU2";
/// Bump when the payload layout changes.
pub const LAYOUT_VERSION: u32 = 2;

/// A captured FMU state of either FMU, as the ABI hands it out.
#[derive(Clone, Debug, PartialEq)]
pub enum SavedState {
    Shaft(FmuState),
    Element(ElementState),
}

impl SavedState {
    /// The serialized form, with header and checksum.
    pub fn serialize(&self) -> Vec<u8> {
        match self {
            SavedState::Shaft(s) => s.serialize(),
            SavedState::Element(s) => s.serialize(),
        }
    }
}

/// Everything that makes up a sabb instance's state, as `fmi2GetFMUstate` captures it.
#[derive(Clone, Debug, PartialEq)]
pub struct FmuState {
    pub phase: Phase,
    pub config: Config,
    pub inputs: Inputs,
    pub rates: Inputs,
    pub last_successful_time: f64,
    pub simulation: Option<Snapshot>,
}

pub(crate) struct Encoder(pub(crate) Vec<u8>);

impl Encoder {
    pub(crate) fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_bits().to_le_bytes());
    }
    pub(crate) fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn i64(&mut self, v: i64) {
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
    pub(crate) fn optional(&mut self, v: Option<f64>) {
        self.u8(v.is_some() as u8);
        self.f64(v.unwrap_or(0.0));
    }
    pub(crate) fn inputs(&mut self, u: &Inputs) {
        self.vector3(&u.force);
        self.f64(u.omega_s);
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

pub(crate) struct Decoder<'a> {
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
    pub(crate) fn i64(&mut self) -> Result<i64, DecodeError> {
        Ok(i64::from_le_bytes(self.array()?))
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
    pub(crate) fn optional(&mut self) -> Result<Option<f64>, DecodeError> {
        let present = self.u8()?;
        let v = self.f64()?;
        match present {
            0 => Ok(None),
            1 => Ok(Some(v)),
            _ => Err("a flag in the serialized state is neither 0 nor 1"),
        }
    }
    pub(crate) fn inputs(&mut self) -> Result<Inputs, DecodeError> {
        Ok(Inputs { force: self.vector3()?, omega_s: self.f64()? })
    }
}

impl FmuState {
    /// The serialized form, with header and checksum.
    pub fn serialize(&self) -> Vec<u8> {
        let mut payload = Encoder(Vec::with_capacity(512));
        self.encode(&mut payload);
        frame(GUID, &payload.0)
    }

    /// Reads a serialized state, refusing anything that is not exactly one of ours.
    pub fn deserialize(bytes: &[u8]) -> Result<Self, DecodeError> {
        let mut payload = Decoder { bytes: unframe(GUID, bytes)? };
        let state = Self::decode(&mut payload)?;
        if !payload.bytes.is_empty() {
            return Err("the serialized state has trailing bytes");
        }
        Ok(state)
    }

    fn encode(&self, e: &mut Encoder) {
        e.u8(self.phase as u8);
        let c = &self.config;
        let p = &c.params;
        for v in [p.d_b, p.f_ir, p.f_or, p.alpha_0, p.mass, p.k_contact, p.sigma, p.e, p.g, p.p_n, p.p_irw] {
            e.f64(v);
        }
        e.f64(p.theta0_irw);
        e.f64(p.p_orw);
        e.f64(p.theta0_orw);
        e.f64(p.psi_0);
        e.f64(p.theta0_s);
        e.u64(p.n_b as u64);
        e.u64(p.n_irw as u64);
        e.u64(p.n_orw as u64);
        e.i64(p.damping_law.code() as i64);
        e.i64(c.solver_kind as i64);
        e.f64(c.rk4_step);
        e.f64(c.max_step);
        e.optional(c.tolerance);
        e.f64(c.default_tolerance);
        e.f64(c.start_time);
        e.optional(c.stop_time);
        e.inputs(&self.inputs);
        e.inputs(&self.rates);
        e.f64(self.last_successful_time);
        match &self.simulation {
            None => e.u8(0),
            Some(s) => {
                e.u8(1);
                e.f64(s.time);
                e.state(&s.state);
                e.f64(s.inputs.t0);
                e.inputs(&s.inputs.value);
                e.inputs(&s.inputs.rate);
                match &s.solver {
                    Solver::Rosenbrock(r) => {
                        e.u8(0);
                        e.f64(r.rtol);
                        e.state(&r.atol);
                        e.f64(r.max_step);
                        e.f64(r.next_step);
                        e.f64(r.accepted_step);
                        e.f64(r.accepted_error);
                    }
                    Solver::Rk4(r) => {
                        e.u8(1);
                        e.f64(r.step);
                    }
                    Solver::Bdf(b) => {
                        e.u8(2);
                        e.f64(b.rtol);
                        e.state(&b.atol);
                        e.f64(b.max_step);
                        for row in &b.differences {
                            e.state(row);
                        }
                        e.u64(b.order as u64);
                        e.f64(b.h);
                        e.u64(b.equal_steps as u64);
                        for column in b.jacobian.column_iter() {
                            e.state(&column.into_owned());
                        }
                        e.u8(b.jacobian_is_current as u8);
                    }
                }
                for v in [
                    s.stats.accepted_steps,
                    s.stats.rejected_steps,
                    s.stats.rhs_evaluations,
                    s.stats.jacobian_evaluations,
                ] {
                    e.u64(v);
                }
            }
        }
    }

    fn decode(d: &mut Decoder) -> Result<Self, DecodeError> {
        let phase = Phase::from_code(d.u8()?).ok_or("the serialized state has an unknown phase")?;
        let mut f = [0.0; 11];
        for v in f.iter_mut() {
            *v = d.f64()?;
        }
        let theta0_irw = d.f64()?;
        let p_orw = d.f64()?;
        let theta0_orw = d.f64()?;
        let psi_0 = d.f64()?;
        let theta0_s = d.f64()?;
        let n_b = d.usize()?;
        let n_irw = d.usize()?;
        let n_orw = d.usize()?;
        let damping_law = i32::try_from(d.i64()?)
            .ok()
            .and_then(DampingLaw::from_code)
            .ok_or("the serialized state has an unknown damping law")?;
        let params = BearingParams {
            d_b: f[0],
            f_ir: f[1],
            f_or: f[2],
            alpha_0: f[3],
            mass: f[4],
            k_contact: f[5],
            sigma: f[6],
            e: f[7],
            g: f[8],
            p_n: f[9],
            p_irw: f[10],
            n_b,
            n_irw,
            theta0_irw,
            p_orw,
            n_orw,
            theta0_orw,
            psi_0,
            theta0_s,
            damping_law,
        };
        let solver_kind = i32::try_from(d.i64()?).map_err(|_| "the serialized solver kind is out of range")?;
        let config = Config {
            params,
            solver_kind,
            rk4_step: d.f64()?,
            max_step: d.f64()?,
            tolerance: d.optional()?,
            default_tolerance: d.f64()?,
            start_time: d.f64()?,
            stop_time: d.optional()?,
        };
        let inputs = d.inputs()?;
        let rates = d.inputs()?;
        let last_successful_time = d.f64()?;
        let simulation = match d.u8()? {
            0 => None,
            1 => {
                let time = d.f64()?;
                let state = d.state()?;
                let inputs = InputRamp { t0: d.f64()?, value: d.inputs()?, rate: d.inputs()? };
                let solver = match d.u8()? {
                    0 => Solver::Rosenbrock(Rosenbrock {
                        rtol: d.f64()?,
                        atol: d.state()?,
                        max_step: d.f64()?,
                        next_step: d.f64()?,
                        accepted_step: d.f64()?,
                        accepted_error: d.f64()?,
                    }),
                    1 => Solver::Rk4(Rk4 { step: d.f64()? }),
                    2 => {
                        let mut b = Bdf::new(d.f64()?, State::zeros());
                        b.atol = d.state()?;
                        b.max_step = d.f64()?;
                        for row in b.differences.iter_mut() {
                            *row = d.state()?;
                        }
                        b.order = usize::try_from(d.u64()?).map_err(|_| "the serialized BDF order is out of range")?;
                        if b.order > BDF_MAX_ORDER {
                            return Err("the serialized BDF order is out of range");
                        }
                        b.h = d.f64()?;
                        b.equal_steps =
                            usize::try_from(d.u64()?).map_err(|_| "the serialized BDF step count is out of range")?;
                        for m in 0..b.jacobian.ncols() {
                            let column = d.state()?;
                            b.jacobian.set_column(m, &column);
                        }
                        b.jacobian_is_current = match d.u8()? {
                            0 => false,
                            1 => true,
                            _ => return Err("a flag in the serialized state is neither 0 nor 1"),
                        };
                        Solver::Bdf(b)
                    }
                    _ => return Err("the serialized state has an unknown solver"),
                };
                let stats = Stats {
                    accepted_steps: d.u64()?,
                    rejected_steps: d.u64()?,
                    rhs_evaluations: d.u64()?,
                    jacobian_evaluations: d.u64()?,
                };
                Some(Snapshot { time, state, inputs, solver, stats })
            }
            _ => return Err("a flag in the serialized state is neither 0 nor 1"),
        };
        Ok(Self { phase, config, inputs, rates, last_successful_time, simulation })
    }
}
