<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="3.0"
  modelName="Faulty"
  description="x' = -x + u, failing on purpose (a test model of simparc)"
  generationTool="simparc tests"
  instantiationToken="{3F0A6E52-96C1-4C55-9D7B-6E1A2C8B0F11}">

  <ModelExchange modelIdentifier="Faulty"/>

  <CoSimulation
    modelIdentifier="Faulty"
    canHandleVariableCommunicationStepSize="true"
    fixedInternalStepSize="1e-3"/>

  <DefaultExperiment startTime="0" stopTime="10"/>

  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="x" valueReference="1" causality="output" variability="continuous" initial="exact" start="1"/>
    <Float64 name="der(x)" valueReference="2" causality="local" variability="continuous" initial="calculated" derivative="1"/>
    <Float64 name="u" valueReference="3" causality="input" variability="continuous" start="0"/>
    <Float64 name="fail_at" valueReference="4" causality="parameter" variability="fixed" initial="exact" start="1e30"/>
    <Float64 name="nan_at" valueReference="5" causality="parameter" variability="fixed" initial="exact" start="1e30"/>
    <Float64 name="fail_init" valueReference="6" causality="parameter" variability="fixed" initial="exact" start="0"/>
  </ModelVariables>

  <ModelStructure>
    <Output valueReference="1"/>
    <ContinuousStateDerivative valueReference="2"/>
    <InitialUnknown valueReference="2"/>
  </ModelStructure>

</fmiModelDescription>
