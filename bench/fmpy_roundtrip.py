"""Time one co-simulation round trip on the room FMU in fmpy, side by side
with the Rust host's criterion benchmark (fmu/benches/roundtrip.rs).

The loop is the same: setReal(P1..P3), doStep(t, 0.1), getReal(T1..T3), on
an FMU2Slave instance (fmpy's lowest-level Python API).

    cargo xtask fmus
    cargo bench -p fmu --bench roundtrip
    .venv/bin/python bench/fmpy_roundtrip.py [models/room.fmu] [--steps N]

Prints seconds per step for fmpy and, when criterion's estimate is found
under target/criterion, for the Rust host and the ratio.
"""
import argparse
import json
import os
import shutil
import time

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def fmpy_seconds_per_step(path, steps):
    md = read_model_description(path)
    unzipdir = extract(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    p = [vr[n] for n in ("P1", "P2", "P3")]
    temps = [vr[n] for n in ("T1", "T2", "T3")]
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    h, t = 0.1, 0.0
    u = [6.0, 6.0, 6.0]
    best = float("inf")
    for _ in range(5):  # best of 5 batches, as criterion reports a central estimate
        start = time.perf_counter()
        for _ in range(steps):
            fmu.setReal(p, u)
            fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            x = fmu.getReal(temps)
            t += h
        best = min(best, (time.perf_counter() - start) / steps)
    fmu.terminate()
    fmu.freeInstance()
    shutil.rmtree(unzipdir, ignore_errors=True)
    return best, x


def rust_seconds_per_step():
    est = os.path.join(ROOT, "target", "criterion", "room set+doStep+get", "new", "estimates.json")
    if not os.path.isfile(est):
        return None
    with open(est) as f:
        return json.load(f)["mean"]["point_estimate"] * 1e-9


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("fmu", nargs="?", default=os.path.join(ROOT, "models", "room.fmu"))
    ap.add_argument("--steps", type=int, default=20000)
    args = ap.parse_args()
    py, x = fmpy_seconds_per_step(args.fmu, args.steps)
    print(f"fmpy      {py:.3e} s/step  (T = {x[0]:.6f})")
    rust = rust_seconds_per_step()
    if rust is None:
        print("rust host: no criterion estimate; run `cargo bench -p fmu --bench roundtrip`")
    else:
        print(f"rust host {rust:.3e} s/step")
        print(f"ratio     {py / rust:.1f}x fewer seconds per step in the Rust host")


if __name__ == "__main__":
    main()
