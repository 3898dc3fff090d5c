//! The binary protocol between the host and an isolated FMU's process:
//! frames of a little-endian `u32` length and a body; a request body is an
//! [`Op`] byte and its arguments, a reply body a status byte (0 ok, 1
//! error) and the results or the error.

use std::io::{self, Read, Write};

use crate::abi::fmi2Status;

use super::super::Error;

/// The largest frame accepted (256 MiB: a million values and more).
const MAX_FRAME: u32 = 256 << 20;

/// The calls the host makes of an isolated FMI 2.0 Co-Simulation instance.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Op {
    SetupExperiment = 1,
    SetValueStr,
    EnterInit,
    ExitInit,
    Terminate,
    Reset,
    SetReal,
    SetInteger,
    SetBoolean,
    GetReal,
    GetInteger,
    GetBoolean,
    DoStep,
    LastLog,
}

impl Op {
    /// The operation of byte `b`.
    pub fn from_byte(b: u8) -> Option<Self> {
        use Op::*;
        [
            SetupExperiment,
            SetValueStr,
            EnterInit,
            ExitInit,
            Terminate,
            Reset,
            SetReal,
            SetInteger,
            SetBoolean,
            GetReal,
            GetInteger,
            GetBoolean,
            DoStep,
            LastLog,
        ]
        .into_iter()
        .find(|o| *o as u8 == b)
    }

    /// The FMI function the operation calls (for a crash's message).
    pub fn function(self) -> &'static str {
        match self {
            Op::SetupExperiment => "fmi2SetupExperiment",
            Op::SetValueStr => "fmi2Set*",
            Op::EnterInit => "fmi2EnterInitializationMode",
            Op::ExitInit => "fmi2ExitInitializationMode",
            Op::Terminate => "fmi2Terminate",
            Op::Reset => "fmi2Reset",
            Op::SetReal => "fmi2SetReal",
            Op::SetInteger => "fmi2SetInteger",
            Op::SetBoolean => "fmi2SetBoolean",
            Op::GetReal => "fmi2GetReal",
            Op::GetInteger => "fmi2GetInteger",
            Op::GetBoolean => "fmi2GetBoolean",
            Op::DoStep => "fmi2DoStep",
            Op::LastLog => "the FMU's log",
        }
    }
}

/// The FMI 2.0 function names an [`Error::Call`] may carry, to give the
/// error back its `&'static str` on the host's side.
const FUNCTIONS: [&str; 22] = [
    "fmi2Instantiate",
    "fmi2SetDebugLogging",
    "fmi2SetupExperiment",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2Terminate",
    "fmi2Reset",
    "fmi2Set*",
    "fmi2Get*",
    "fmi2SetReal",
    "fmi2SetInteger",
    "fmi2SetBoolean",
    "fmi2SetString",
    "fmi2GetReal",
    "fmi2GetInteger",
    "fmi2GetBoolean",
    "fmi2GetString",
    "fmi2DoStep",
    "fmi2GetBooleanStatus",
    "fmi2GetRealStatus",
    "fmi2FreeInstance",
    "fmi2CancelStep",
];

fn static_name(name: &str) -> &'static str {
    FUNCTIONS
        .iter()
        .find(|f| **f == name)
        .copied()
        .unwrap_or("an FMI 2.0 function")
}

/// A body being written.
#[derive(Debug, Default)]
pub struct Out(pub Vec<u8>);

impl Out {
    pub fn u8(&mut self, v: u8) -> &mut Self {
        self.0.push(v);
        self
    }
    pub fn u32(&mut self, v: u32) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    pub fn f64(&mut self, v: f64) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    pub fn str(&mut self, s: &str) -> &mut Self {
        self.u32(s.len() as u32);
        self.0.extend_from_slice(s.as_bytes());
        self
    }
    pub fn u32s(&mut self, v: &[u32]) -> &mut Self {
        self.u32(v.len() as u32);
        v.iter().for_each(|x| {
            self.u32(*x);
        });
        self
    }
    pub fn i32s(&mut self, v: &[i32]) -> &mut Self {
        self.u32(v.len() as u32);
        v.iter().for_each(|x| {
            self.u32(*x as u32);
        });
        self
    }
    pub fn f64s(&mut self, v: &[f64]) -> &mut Self {
        self.u32(v.len() as u32);
        v.iter().for_each(|x| {
            self.f64(*x);
        });
        self
    }
    pub fn strs(&mut self, v: &[String]) -> &mut Self {
        self.u32(v.len() as u32);
        v.iter().for_each(|x| {
            self.str(x);
        });
        self
    }

    /// An error reply.
    pub fn error(e: &Error) -> Self {
        let mut o = Out::default();
        o.u8(1);
        match e {
            Error::Call {
                function,
                status,
                log,
            } => o.u8(1).str(function).u32(*status as u32).strs(log),
            Error::UnknownVariable(name) => o.u8(2).str(name),
            Error::BadValue { name, message } => o.u8(3).str(name).str(message),
            Error::NotSettable { name, reason } => o.u8(4).str(name).str(reason),
            Error::Instantiate { instance, log } => o.u8(5).str(instance).strs(log),
            other => o.u8(0).str(&other.to_string()),
        };
        o
    }
}

/// A body being read.
pub struct In<'a>(pub &'a [u8]);

fn short() -> io::Error {
    io::Error::new(io::ErrorKind::InvalidData, "a short message")
}

impl In<'_> {
    fn take(&mut self, n: usize) -> io::Result<&[u8]> {
        if self.0.len() < n {
            return Err(short());
        }
        let (a, b) = self.0.split_at(n);
        self.0 = b;
        Ok(a)
    }
    pub fn u8(&mut self) -> io::Result<u8> {
        Ok(self.take(1)?[0])
    }
    pub fn u32(&mut self) -> io::Result<u32> {
        Ok(u32::from_le_bytes(
            self.take(4)?.try_into().map_err(|_| short())?,
        ))
    }
    pub fn f64(&mut self) -> io::Result<f64> {
        Ok(f64::from_le_bytes(
            self.take(8)?.try_into().map_err(|_| short())?,
        ))
    }
    fn len(&mut self, each: usize) -> io::Result<usize> {
        let n = self.u32()? as usize;
        if n.saturating_mul(each) > self.0.len() {
            return Err(short());
        }
        Ok(n)
    }
    pub fn str(&mut self) -> io::Result<String> {
        let n = self.len(1)?;
        String::from_utf8(self.take(n)?.to_vec())
            .map_err(|_| io::Error::new(io::ErrorKind::InvalidData, "not UTF-8"))
    }
    pub fn u32s(&mut self) -> io::Result<Vec<u32>> {
        let n = self.len(4)?;
        (0..n).map(|_| self.u32()).collect()
    }
    pub fn i32s(&mut self) -> io::Result<Vec<i32>> {
        let n = self.len(4)?;
        (0..n).map(|_| Ok(self.u32()? as i32)).collect()
    }
    pub fn f64s(&mut self) -> io::Result<Vec<f64>> {
        let n = self.len(8)?;
        (0..n).map(|_| self.f64()).collect()
    }
    pub fn strs(&mut self) -> io::Result<Vec<String>> {
        let n = self.len(4)?;
        (0..n).map(|_| self.str()).collect()
    }

    /// The error of an error reply (after its status byte).
    pub fn error(&mut self) -> io::Result<Error> {
        Ok(match self.u8()? {
            1 => {
                let function = static_name(&self.str()?);
                let raw = self.u32()? as i32;
                Error::Call {
                    function,
                    status: fmi2Status::from_raw(raw).unwrap_or(fmi2Status::fmi2Error),
                    log: self.strs()?,
                }
            }
            2 => Error::UnknownVariable(self.str()?),
            3 => Error::BadValue {
                name: self.str()?,
                message: self.str()?,
            },
            4 => Error::NotSettable {
                name: self.str()?,
                reason: self.str()?,
            },
            5 => Error::Instantiate {
                instance: self.str()?,
                log: self.strs()?,
            },
            _ => Error::Isolated(self.str()?),
        })
    }
}

/// Writes one frame.
pub fn send(w: &mut impl Write, body: &[u8]) -> io::Result<()> {
    let n = u32::try_from(body.len())
        .ok()
        .filter(|n| *n <= MAX_FRAME)
        .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidData, "a message over 256 MiB"))?;
    w.write_all(&n.to_le_bytes())?;
    w.write_all(body)?;
    w.flush()
}

/// Reads one frame; `Ok(None)` at the end of the stream.
pub fn recv(r: &mut impl Read) -> io::Result<Option<Vec<u8>>> {
    let mut len = [0u8; 4];
    match r.read_exact(&mut len) {
        Ok(()) => {}
        Err(e) if e.kind() == io::ErrorKind::UnexpectedEof => return Ok(None),
        Err(e) => return Err(e),
    }
    let n = u32::from_le_bytes(len);
    if n > MAX_FRAME {
        return Err(io::Error::new(
            io::ErrorKind::InvalidData,
            "a message over 256 MiB",
        ));
    }
    let mut body = vec![0u8; n as usize];
    r.read_exact(&mut body)?;
    Ok(Some(body))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_and_errors_round_trip() {
        let mut o = Out::default();
        o.u8(7)
            .f64(-0.5)
            .u32s(&[1, 2])
            .i32s(&[-3])
            .f64s(&[f64::NAN])
            .str("é")
            .strs(&["a".into()]);
        let mut i = In(&o.0);
        assert_eq!(i.u8().unwrap(), 7);
        assert_eq!(i.f64().unwrap(), -0.5);
        assert_eq!(i.u32s().unwrap(), [1, 2]);
        assert_eq!(i.i32s().unwrap(), [-3]);
        assert!(i.f64s().unwrap()[0].is_nan());
        assert_eq!(i.str().unwrap(), "é");
        assert_eq!(i.strs().unwrap(), ["a"]);
        assert!(i.u8().is_err(), "nothing is left");
        let e = Error::Call {
            function: "fmi2DoStep",
            status: fmi2Status::fmi2Fatal,
            log: vec!["x".into()],
        };
        let o = Out::error(&e);
        let mut i = In(&o.0[1..]);
        assert_eq!(i.error().unwrap().to_string(), e.to_string());
        // A length beyond the body is refused before anything is allocated.
        let mut o = Out::default();
        o.u32(u32::MAX);
        assert!(In(&o.0).f64s().is_err());
    }
}
