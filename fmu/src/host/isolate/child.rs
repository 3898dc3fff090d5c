//! The child's side of [`super`]: the FMU loaded in this process, driven
//! by the host's requests on standard input.

use std::io::{BufReader, BufWriter};
use std::marker::PhantomData;
use std::path::Path;

use super::super::{Error, Fmu, Instance, InstanceOptions, Refs, StepOutcome};
use super::wire::{self, In, Op, Out};

/// The child's side: opens the FMU at `fmu`, instantiates it as `name`
/// (Co-Simulation) and answers requests on standard input until it ends.
/// Standard output carries the replies only: what the FMU prints there goes
/// to standard error. Returns when the host closes the pipe.
pub fn serve(fmu: &Path, name: &str, logging_on: bool) -> Result<(), Error> {
    let (input, output) = protocol_streams()?;
    let mut input = BufReader::new(input);
    let mut output = BufWriter::new(output);
    let send = |w: &mut BufWriter<std::fs::File>, out: Out| {
        wire::send(w, &out.0).map_err(|e| Error::Isolated(format!("the host's pipe: {e}")))
    };
    let instance = Fmu::open(fmu).and_then(|f| {
        let id = f.description().co_simulation.model_identifier.clone();
        f.instantiate_with(
            &id,
            &InstanceOptions {
                logging_on,
                visible: false,
                // FMI 2.0 only (the isolated child serves FMI 2.0 CS).
                early_return: false,
            },
        )
    });
    let _ = name;
    let mut inst = match instance {
        Ok(i) => {
            send(&mut output, {
                let mut o = Out::default();
                o.u8(0);
                o
            })?;
            i
        }
        Err(e) => return send(&mut output, Out::error(&e)),
    };
    while let Some(body) =
        wire::recv(&mut input).map_err(|e| Error::Isolated(format!("the host's pipe: {e}")))?
    {
        let reply = match answer(&mut inst, &body) {
            Ok(out) => out,
            Err(e) => Out::error(&e),
        };
        send(&mut output, reply)?;
    }
    Ok(())
}

/// Standard input, and standard output moved to a new descriptor for the
/// replies (descriptor 1 then writes to standard error).
#[cfg(unix)]
fn protocol_streams() -> Result<(std::fs::File, std::fs::File), Error> {
    use std::os::fd::FromRawFd;
    // SAFETY: dup and dup2 on the process's own standard descriptors; the
    // new descriptors are owned by the Files made from them, once each.
    unsafe {
        let out = libc::dup(1);
        let input = libc::dup(0);
        if out < 0 || input < 0 || libc::dup2(2, 1) < 0 {
            return Err(Error::Isolated(format!(
                "cannot set up the pipes: {}",
                std::io::Error::last_os_error()
            )));
        }
        Ok((
            std::fs::File::from_raw_fd(input),
            std::fs::File::from_raw_fd(out),
        ))
    }
}

#[cfg(not(unix))]
fn protocol_streams() -> Result<(std::fs::File, std::fs::File), Error> {
    Err(Error::Unsupported("isolation on this platform"))
}

/// Runs one request on the instance.
fn answer(inst: &mut Instance, body: &[u8]) -> Result<Out, Error> {
    let garbled = |e: std::io::Error| Error::Isolated(format!("a garbled request: {e}"));
    let mut i = In(body);
    let op = Op::from_byte(i.u8().map_err(garbled)?)
        .ok_or_else(|| Error::Isolated("an unknown request".into()))?;
    let mut out = Out::default();
    out.u8(0);
    match op {
        Op::SetupExperiment => {
            let has_tol = i.u8().map_err(garbled)? != 0;
            let tol = i.f64().map_err(garbled)?;
            let start = i.f64().map_err(garbled)?;
            let has_stop = i.u8().map_err(garbled)? != 0;
            let stop = i.f64().map_err(garbled)?;
            inst.setup_experiment(has_tol.then_some(tol), start, has_stop.then_some(stop))?;
        }
        Op::SetValueStr => {
            let name = i.str().map_err(garbled)?;
            let text = i.str().map_err(garbled)?;
            inst.set_value_str(&name, &text)?;
        }
        Op::EnterInit => inst.enter_initialization_mode()?,
        Op::ExitInit => inst.exit_initialization_mode()?,
        Op::Terminate => inst.terminate()?,
        Op::Reset => inst.reset()?,
        Op::SetReal => {
            let vrs = i.u32s().map_err(garbled)?;
            let v = i.f64s().map_err(garbled)?;
            inst.set_real_vrs(&vrs, &v)?;
        }
        Op::SetInteger => {
            let vrs = i.u32s().map_err(garbled)?;
            let v = i.i32s().map_err(garbled)?;
            inst.set_integer_vrs(&vrs, &v)?;
        }
        Op::SetBoolean => {
            let vrs = i.u32s().map_err(garbled)?;
            let v = i.i32s().map_err(garbled)?;
            inst.set_boolean_vrs(&vrs, &v)?;
        }
        Op::GetReal => {
            let refs = child_refs(inst, i.u32s().map_err(garbled)?);
            let mut v = vec![0.0; refs.len()];
            inst.get_real(&refs, &mut v)?;
            out.f64s(&v);
        }
        Op::GetInteger => {
            let refs = child_refs(inst, i.u32s().map_err(garbled)?);
            let mut v = vec![0; refs.len()];
            inst.get_integer(&refs, &mut v)?;
            out.i32s(&v);
        }
        Op::GetBoolean => {
            let refs = child_refs(inst, i.u32s().map_err(garbled)?);
            let mut v = vec![false; refs.len()];
            inst.get_boolean(&refs, &mut v)?;
            out.i32s(&v.iter().map(|&b| i32::from(b)).collect::<Vec<_>>());
        }
        Op::DoStep => {
            let t = i.f64().map_err(garbled)?;
            let h = i.f64().map_err(garbled)?;
            match inst.do_step(t, h)? {
                StepOutcome::Done => out.u8(0).f64(t + h),
                StepOutcome::Discarded => out.u8(1).f64(t),
                StepOutcome::Terminated {
                    last_successful_time,
                }
                | StepOutcome::ReturnedEarly {
                    last_successful_time,
                } => out.u8(2).f64(last_successful_time),
            };
        }
        Op::LastLog => {
            out.strs(&inst.last_log());
        }
    }
    Ok(out)
}

/// Value references of the child's instance (read by value reference).
fn child_refs<T>(inst: &Instance, vrs: Vec<u32>) -> Refs<T> {
    Refs {
        names: vec![String::new(); vrs.len()],
        vrs,
        fmu: inst.fmu().id(),
        _t: PhantomData,
        elements: None,
    }
}
