//! Untrusted FMUs out of process (`simulate --isolate`): the FMU is loaded
//! in a child process ([`serve`], run by a hidden subcommand of the host's
//! own binary) that the host drives over a pipe with the small binary
//! protocol of `wire`. A crash of the FMU (a signal, an abort, a stack
//! overflow, an `exit()`) ends the child only; the host turns it into
//! [`Error::Crashed`], naming the FMU, the call and the signal, and keeps
//! what it recorded so far.
//!
//! Covered: FMI 2.0 Co-Simulation, the calls `simulate` makes (setup,
//! start values, initialization, inputs, outputs, steps, terminate). FMU
//! states are not (an isolated instance answers [`Error::Unsupported`]).
//! A call that never returns (a hang) is not covered.

mod child;
mod wire;

pub use child::serve;

use std::io::{BufReader, BufWriter};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};

use crate::desc::{ModelDescription, Value, VarType};

use super::{CoSimulation, Error, InstanceOptions, Refs, SavedState, StepOutcome};
use wire::{In, Op, Out};

/// An FMI 2.0 Co-Simulation instance in a child process.
pub struct IsolatedInstance {
    child: Child,
    /// The requests' pipe (`None` once closed, which ends the child).
    to: Option<BufWriter<ChildStdin>>,
    from: BufReader<ChildStdout>,
    md: ModelDescription,
    label: String,
    name: String,
    id: u64,
    stepping: bool,
    /// Set once the child is gone: every later call fails with it.
    dead: Option<String>,
}

impl std::fmt::Debug for IsolatedInstance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("IsolatedInstance")
            .field("fmu", &self.label)
            .field("pid", &self.child.id())
            .finish()
    }
}

/// The name of signal `s` (`SIGSEGV`, ...), where it is a common one.
fn signal_name(s: i32) -> String {
    let name = match s {
        4 => "SIGILL",
        6 => "SIGABRT",
        7 => "SIGBUS",
        8 => "SIGFPE",
        9 => "SIGKILL",
        11 => "SIGSEGV",
        13 => "SIGPIPE",
        15 => "SIGTERM",
        _ => return format!("signal {s}"),
    };
    format!("{name}, signal {s}")
}

impl IsolatedInstance {
    /// Starts `program args... <fmu> <name> [--logging]` (a process that
    /// runs [`serve`]) and instantiates the FMI 2.0 Co-Simulation FMU at
    /// `fmu` (archive or folder) there. The description is read here,
    /// without loading the FMU's library into this process.
    pub fn spawn(
        program: &Path,
        args: &[&str],
        fmu: &Path,
        name: &str,
        options: &InstanceOptions,
    ) -> Result<Self, Error> {
        let md = ModelDescription::read(fmu)?;
        if md.is_fmi3() || !md.has_co_simulation {
            return Err(Error::Unsupported(
                "isolation of anything but FMI 2.0 Co-Simulation",
            ));
        }
        let mut cmd = Command::new(program);
        cmd.args(args).arg(fmu).arg(name);
        if options.logging_on {
            cmd.arg("--logging");
        }
        let mut child = cmd
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .map_err(|e| Error::Io {
                path: PathBuf::from(program),
                source: e,
            })?;
        let (Some(to), Some(from)) = (child.stdin.take(), child.stdout.take()) else {
            return Err(Error::Isolated("the child process has no pipes".into()));
        };
        let mut inst = Self {
            child,
            to: Some(BufWriter::new(to)),
            from: BufReader::new(from),
            md,
            label: fmu.display().to_string(),
            name: name.to_string(),
            id: super::archive::next_id(),
            stepping: false,
            dead: None,
        };
        // The child's first reply: instantiated, or why not.
        inst.reply("fmi2Instantiate")?;
        Ok(inst)
    }

    /// The child's process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// How the child ended, once its pipe closed.
    fn ended(&mut self, function: &'static str) -> Error {
        let how = match self.child.wait() {
            Ok(status) => {
                #[cfg(unix)]
                {
                    use std::os::unix::process::ExitStatusExt;
                    match (status.signal(), status.code()) {
                        (Some(s), _) => format!("killed by {}", signal_name(s)),
                        (None, Some(c)) => format!("its process exited with status {c}"),
                        _ => "its process ended".to_string(),
                    }
                }
                #[cfg(not(unix))]
                {
                    format!("its process ended with {status}")
                }
            }
            Err(e) => format!("its process is lost ({e})"),
        };
        self.dead = Some(how.clone());
        Error::Crashed {
            fmu: self.label.clone(),
            function,
            how,
        }
    }

    /// Reads one reply; its results after the status byte.
    fn reply(&mut self, function: &'static str) -> Result<Vec<u8>, Error> {
        match wire::recv(&mut self.from) {
            Ok(Some(body)) => match body.first() {
                Some(0) => Ok(body[1..].to_vec()),
                Some(1) => Err(In(&body[1..]).error().unwrap_or_else(|e| {
                    Error::Isolated(format!("a garbled error from the child: {e}"))
                })),
                _ => Err(Error::Isolated("a garbled reply from the child".into())),
            },
            Ok(None) | Err(_) => Err(self.ended(function)),
        }
    }

    /// Sends one request and reads its reply.
    fn call(&mut self, op: Op, args: impl FnOnce(&mut Out)) -> Result<Vec<u8>, Error> {
        if let Some(how) = &self.dead {
            return Err(Error::Crashed {
                fmu: self.label.clone(),
                function: op.function(),
                how: how.clone(),
            });
        }
        let mut out = Out::default();
        out.u8(op as u8);
        args(&mut out);
        let sent = match self.to.as_mut() {
            Some(to) => wire::send(to, &out.0).is_ok(),
            None => false,
        };
        if !sent {
            return Err(self.ended(op.function()));
        }
        self.reply(op.function())
    }

    fn decode<T>(r: std::io::Result<T>) -> Result<T, Error> {
        r.map_err(|e| Error::Isolated(format!("a garbled reply from the child: {e}")))
    }

    fn own<T>(&self, refs: &Refs<T>) -> Result<(), Error> {
        if refs.fmu != self.id {
            return Err(Error::Foreign("value-reference handle"));
        }
        Ok(())
    }

    fn check_len(function: &'static str, expected: usize, given: usize) -> Result<(), Error> {
        if expected != given {
            return Err(Error::Length {
                function,
                expected,
                given,
            });
        }
        Ok(())
    }
}

impl Drop for IsolatedInstance {
    fn drop(&mut self) {
        // Closing the pipe ends the child (which frees the instance there).
        self.to = None;
        finish(&mut self.child);
    }
}

/// Waits a second for `child` to end, then kills it.
fn finish(child: &mut Child) {
    for _ in 0..100 {
        if matches!(child.try_wait(), Ok(Some(_))) {
            return;
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    let _ = child.kill();
    let _ = child.wait();
}

impl CoSimulation for IsolatedInstance {
    fn name(&self) -> &str {
        &self.name
    }
    fn description(&self) -> &ModelDescription {
        &self.md
    }
    fn last_log(&self) -> Vec<String> {
        vec![]
    }
    fn real_refs(&self, names: &[&str]) -> Result<Refs<f64>, Error> {
        super::archive::refs_in(&self.md, self.id, names, &[VarType::Real], "Real")
    }
    fn integer_refs(&self, names: &[&str]) -> Result<Refs<i32>, Error> {
        super::archive::refs_in(
            &self.md,
            self.id,
            names,
            &[VarType::Integer, VarType::Enumeration],
            "Integer",
        )
    }
    fn boolean_refs(&self, names: &[&str]) -> Result<Refs<bool>, Error> {
        super::archive::refs_in(&self.md, self.id, names, &[VarType::Boolean], "Boolean")
    }
    fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Result<(), Error> {
        self.call(Op::SetupExperiment, |o| {
            o.u8(tolerance.is_some() as u8)
                .f64(tolerance.unwrap_or(0.0))
                .f64(start_time)
                .u8(stop_time.is_some() as u8)
                .f64(stop_time.unwrap_or(0.0));
        })
        .map(drop)
    }
    fn enter_initialization_mode(&mut self) -> Result<(), Error> {
        self.call(Op::EnterInit, |_| {}).map(drop)
    }
    fn exit_initialization_mode(&mut self) -> Result<(), Error> {
        self.call(Op::ExitInit, |_| {})?;
        self.stepping = true;
        Ok(())
    }
    fn terminate(&mut self) -> Result<(), Error> {
        self.call(Op::Terminate, |_| {})?;
        self.stepping = false;
        Ok(())
    }
    fn reset(&mut self) -> Result<(), Error> {
        self.call(Op::Reset, |_| {})?;
        self.stepping = false;
        Ok(())
    }
    fn is_stepping(&self) -> bool {
        self.stepping
    }
    fn set_value(&mut self, name: &str, value: &Value) -> Result<(), Error> {
        let text = match value {
            Value::Real(x) => format!("{x:?}"),
            Value::Integer(x) => x.to_string(),
            Value::Boolean(b) => b.to_string(),
            Value::String(s) => s.clone(),
        };
        self.set_value_str(name, &text)
    }
    fn set_value_str(&mut self, name: &str, text: &str) -> Result<(), Error> {
        self.call(Op::SetValueStr, |o| {
            o.str(name).str(text);
        })
        .map(drop)
    }
    fn get_value(&mut self, _name: &str) -> Result<Value, Error> {
        Err(Error::Unsupported(
            "reading values by name of an isolated FMU",
        ))
    }
    fn set_real(&mut self, refs: &Refs<f64>, values: &[f64]) -> Result<(), Error> {
        self.own(refs)?;
        Self::check_len("fmi2SetReal", refs.len(), values.len())?;
        self.set_real_vrs(&refs.vrs, values)
    }
    fn get_real(&mut self, refs: &Refs<f64>, out: &mut [f64]) -> Result<(), Error> {
        self.own(refs)?;
        Self::check_len("fmi2GetReal", refs.len(), out.len())?;
        let body = self.call(Op::GetReal, |o| {
            o.u32s(&refs.vrs);
        })?;
        let v = Self::decode(In(&body).f64s())?;
        Self::check_len("fmi2GetReal", out.len(), v.len())?;
        out.copy_from_slice(&v);
        Ok(())
    }
    fn get_integer(&mut self, refs: &Refs<i32>, out: &mut [i32]) -> Result<(), Error> {
        self.own(refs)?;
        Self::check_len("fmi2GetInteger", refs.len(), out.len())?;
        let body = self.call(Op::GetInteger, |o| {
            o.u32s(&refs.vrs);
        })?;
        let v = Self::decode(In(&body).i32s())?;
        Self::check_len("fmi2GetInteger", out.len(), v.len())?;
        out.copy_from_slice(&v);
        Ok(())
    }
    fn get_boolean(&mut self, refs: &Refs<bool>, out: &mut [bool]) -> Result<(), Error> {
        self.own(refs)?;
        Self::check_len("fmi2GetBoolean", refs.len(), out.len())?;
        let body = self.call(Op::GetBoolean, |o| {
            o.u32s(&refs.vrs);
        })?;
        let v = Self::decode(In(&body).i32s())?;
        Self::check_len("fmi2GetBoolean", out.len(), v.len())?;
        for (o, x) in out.iter_mut().zip(v) {
            *o = x != 0;
        }
        Ok(())
    }
    fn set_real_vrs(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), Error> {
        Self::check_len("fmi2SetReal", vrs.len(), values.len())?;
        self.call(Op::SetReal, |o| {
            o.u32s(vrs).f64s(values);
        })
        .map(drop)
    }
    fn set_integer_vrs(&mut self, vrs: &[u32], values: &[i32]) -> Result<(), Error> {
        Self::check_len("fmi2SetInteger", vrs.len(), values.len())?;
        self.call(Op::SetInteger, |o| {
            o.u32s(vrs).i32s(values);
        })
        .map(drop)
    }
    fn set_boolean_vrs(&mut self, vrs: &[u32], values: &[i32]) -> Result<(), Error> {
        Self::check_len("fmi2SetBoolean", vrs.len(), values.len())?;
        self.call(Op::SetBoolean, |o| {
            o.u32s(vrs).i32s(values);
        })
        .map(drop)
    }
    fn do_step(&mut self, t: f64, h: f64) -> Result<StepOutcome, Error> {
        let body = self.call(Op::DoStep, |o| {
            o.f64(t).f64(h);
        })?;
        let mut i = In(&body);
        let kind = Self::decode(i.u8())?;
        let time = Self::decode(i.f64())?;
        Ok(match kind {
            0 => StepOutcome::Done,
            1 => StepOutcome::Discarded,
            _ => StepOutcome::Terminated {
                last_successful_time: time,
            },
        })
    }
    fn can_handle_variable_step(&self) -> bool {
        self.md
            .co_simulation
            .can_handle_variable_communication_step_size
    }
    fn get_state(&mut self) -> Result<SavedState, Error> {
        Err(Error::Unsupported("FMU states of an isolated FMU"))
    }
    fn set_state(&mut self, _state: &SavedState) -> Result<(), Error> {
        Err(Error::Unsupported("FMU states of an isolated FMU"))
    }
    fn serialize_state(&mut self, _state: &SavedState) -> Result<Vec<u8>, Error> {
        Err(Error::Unsupported("FMU states of an isolated FMU"))
    }
    fn deserialize_state(&mut self, _bytes: &[u8]) -> Result<SavedState, Error> {
        Err(Error::Unsupported("FMU states of an isolated FMU"))
    }
}
