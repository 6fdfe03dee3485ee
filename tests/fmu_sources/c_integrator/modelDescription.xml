<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="c_integrator" guid="{8c4e810f-3df3-4a00-8276-176fa3c9f000}"
  description="y' = k u, a foreign FMU written in C" generationTool="hand-written" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="c_integrator" canHandleVariableCommunicationStepSize="true" canNotUseMemoryManagementFunctions="true"/>
  <UnitDefinitions><Unit name="1"/><Unit name="1/s"/><Unit name="s"/></UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.001"/>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input" variability="continuous"><Real start="0" unit="1"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="1" causality="output" variability="continuous" initial="calculated"><Real unit="1"/></ScalarVariable>
    <ScalarVariable name="k" valueReference="2" causality="parameter" variability="fixed" initial="exact"><Real start="1" unit="1/s"/></ScalarVariable>
    <ScalarVariable name="y0" valueReference="3" causality="parameter" variability="fixed" initial="exact"><Real start="0" unit="1"/></ScalarVariable>
    <ScalarVariable name="discard_at" valueReference="4" causality="parameter" variability="fixed" initial="exact" description="doStep returns discard from this time on"><Real start="1e300" unit="s"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="2" dependencies=""/></Outputs>
    <InitialUnknowns><Unknown index="2" dependencies="4"/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
