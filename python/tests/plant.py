"""A plant FMU stepped by fmpy, for the tests that drive a qimpc.Controller
themselves (as a user's own simulator would)."""

import fmpy
from fmpy.fmi2 import FMU2Slave


class FmpyPlant:
    """``fmu`` as an fmpy FMU2Slave: ``x()`` reads the states, ``step(u)``
    sets the controls and advances one ``dt``."""

    def __init__(self, fmu, states, controls, dt, start_time=0.0):
        md = fmpy.read_model_description(str(fmu))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        self.x_refs = [vr[s] for s in states]
        self.u_refs = [vr[c] for c in controls]
        self.dt, self.t = dt, start_time
        self.slave = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(str(fmu)),
                               modelIdentifier=md.coSimulation.modelIdentifier, instanceName="plant")
        self.slave.instantiate()
        self.slave.setupExperiment(startTime=start_time)
        self.slave.enterInitializationMode()
        self.slave.exitInitializationMode()

    def x(self):
        return self.slave.getReal(self.x_refs)

    def step(self, u):
        self.slave.setReal(self.u_refs, [float(v) for v in u])
        self.slave.doStep(currentCommunicationPoint=self.t, communicationStepSize=self.dt)
        self.t += self.dt
        return self.x()

    def close(self):
        self.slave.terminate()
        self.slave.freeInstance()
