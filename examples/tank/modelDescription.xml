<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="tank"
  guid="{3f6b2a1e-5c0d-4e8a-9b7f-7a2c1f0e0001}"
  description="A leaky tank, dx/dt = u - k x, written by hand in C"
  generationTool="hand-written C (qimpc examples/tank)"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">
  <CoSimulation
    modelIdentifier="tank"
    canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"/>
  <UnitDefinitions>
    <Unit name="m3"><BaseUnit m="3"/></Unit>
    <Unit name="m3/s"><BaseUnit m="3" s="-1"/></Unit>
    <Unit name="1/s"><BaseUnit s="-1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusError"/>
    <Category name="logAll"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="20" stepSize="0.1"/>
  <ModelVariables>
    <!-- 1 -->
    <ScalarVariable name="x" valueReference="0" causality="output" variability="continuous"
      initial="calculated" description="volume in the tank">
      <Real unit="m3"/>
    </ScalarVariable>
    <!-- 2 -->
    <ScalarVariable name="u" valueReference="1" causality="input" variability="continuous"
      description="inflow">
      <Real unit="m3/s" start="0" min="0" max="2"/>
    </ScalarVariable>
    <!-- 3 -->
    <ScalarVariable name="k" valueReference="2" causality="parameter" variability="fixed"
      initial="exact" description="outflow rate">
      <Real unit="1/s" start="0.5" min="0"/>
    </ScalarVariable>
    <!-- 4 -->
    <ScalarVariable name="x_start" valueReference="3" causality="parameter" variability="fixed"
      initial="exact" description="volume at the start">
      <Real unit="m3" start="0.5" min="0"/>
    </ScalarVariable>
    <!-- 5 -->
    <ScalarVariable name="dt" valueReference="4" causality="parameter" variability="fixed"
      initial="exact" description="Euler substep">
      <Real unit="s" start="0.01" min="0"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="1"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="1"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
