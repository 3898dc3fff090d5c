//! fmpy on the five packaged FMUs: `fmpy validate` (XSD, variable names,
//! model structure, start values, units) must find no problem, and fmpy
//! must read the same GUID the library checks and simulate the default
//! experiment. (fmpy's simulations against the Rust integration are in
//! each plant's own test file.)

use qimpc_integration::raw::Fmi2;
use qimpc_integration::{PLANTS, fmu_file, python};

#[test]
fn fmpy_validate_finds_no_problems() {
    for id in PLANTS {
        let fmu = fmu_file(id);
        let out = python(
            "import sys; sys.argv = ['fmpy', 'validate', sys.argv[1]]; \
             from fmpy.cli import main; main()",
            &[fmu.to_str().unwrap()],
        );
        assert_eq!(out.trim(), "No problems found.", "{id}: {out}");
    }
}

#[test]
fn fmpy_reads_the_guid_and_runs_the_default_experiment() {
    let script = r#"
import sys, fmpy
md = fmpy.read_model_description(sys.argv[1], validate=True)
res = fmpy.simulate_fmu(sys.argv[1], validate=True)
print(md.guid, md.coSimulation.modelIdentifier, len(res), res['time'][-1], md.defaultExperiment.stopTime)
"#;
    for id in PLANTS {
        let out = python(script, &[fmu_file(id).to_str().unwrap()]);
        let last = out.lines().last().unwrap_or_default();
        let words: Vec<&str> = last.split(' ').collect();
        assert_eq!(words.len(), 5, "{id}: {out}");
        assert_eq!(words[0], Fmi2::plant(id).guid, "{id}");
        assert_eq!(words[1], id);
        let stop: f64 = words[4].parse().unwrap();
        assert_eq!(
            words[3].parse::<f64>().unwrap(),
            stop,
            "{id}: ran to the stop time"
        );
        assert!(words[2].parse::<usize>().unwrap() > 10, "{id}: {out}");
    }
}

#[test]
fn fmpy_saves_serializes_and_restores_fmu_states() {
    let script = r#"
import sys, shutil, fmpy
from fmpy.fmi2 import FMU2Slave
path = sys.argv[1]
md = fmpy.read_model_description(path)
unzipdir = fmpy.extract(path)
fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                modelIdentifier=md.coSimulation.modelIdentifier, instanceName='a')
vrs = [v.valueReference for v in md.modelVariables if v.causality == 'output']
inputs = [v.valueReference for v in md.modelVariables if v.causality == 'input']
h = float(md.defaultExperiment.stepSize)
fmu.instantiate()
fmu.setupExperiment(startTime=0.0)
fmu.enterInitializationMode()
fmu.exitInitializationMode()
t = 0.0
for k in range(3):
    fmu.setReal(inputs, [0.1 * (k + 1)] * len(inputs))
    fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
    t += h
state = fmu.getFMUstate()
blob = fmu.serializeFMUstate(state)
fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
first = fmu.getReal(vrs)
restored = fmu.deSerializeFMUstate(blob)
fmu.setFMUstate(restored)
fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
second = fmu.getReal(vrs)
fmu.freeFMUstate(state)
fmu.freeFMUstate(restored)
fmu.terminate()
fmu.freeInstance()
shutil.rmtree(unzipdir, ignore_errors=True)
print('SIZE', len(blob))
print('FIRST', ' '.join(repr(v) for v in first))
print('SECOND', ' '.join(repr(v) for v in second))
"#;
    for id in PLANTS {
        let out = python(script, &[fmu_file(id).to_str().unwrap()]);
        let line = |tag: &str| {
            out.lines()
                .find_map(|l| l.strip_prefix(tag))
                .unwrap_or_else(|| panic!("{id}: no {tag} in {out}"))
                .trim()
                .to_string()
        };
        let size: usize = line("SIZE").parse().unwrap();
        assert!(size > 40, "{id}: {size} bytes");
        let first = line("FIRST");
        assert!(!first.is_empty());
        assert_eq!(first, line("SECOND"), "{id}: restored from fmpy's bytes");
    }
}
