<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="linear"
  guid="{8c4e810f-3df3-4a00-8276-176fa3c9f1e0}"
  description="qcbench's linear state feedback Fa = sat(-(k1 x1 + k2 x2 + k3 x3 + k4 x4)), operation for operation"
  generationTool="hand-written (qcbench examples/fmu/linear)"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">
  <CoSimulation
    modelIdentifier="linear"
    canHandleVariableCommunicationStepSize="true"
    canNotUseMemoryManagementFunctions="true"
    canGetAndSetFMUstate="false"
    canSerializeFMUstate="false"
    providesDirectionalDerivative="false"/>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.001"/>
  <ModelVariables>
    <ScalarVariable name="x1" valueReference="0" causality="input" variability="continuous" description="tyre deflection estimate, m"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="x2" valueReference="1" causality="input" variability="continuous" description="suspension deflection estimate, m"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="x3" valueReference="2" causality="input" variability="continuous" description="unsprung velocity estimate, m/s"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="x4" valueReference="3" causality="input" variability="continuous" description="sprung velocity estimate, m/s"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="k1" valueReference="4" causality="parameter" variability="fixed" initial="exact"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="k2" valueReference="5" causality="parameter" variability="fixed" initial="exact"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="k3" valueReference="6" causality="parameter" variability="fixed" initial="exact"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="k4" valueReference="7" causality="parameter" variability="fixed" initial="exact"><Real start="2500"/></ScalarVariable>
    <ScalarVariable name="fa_max" valueReference="8" causality="parameter" variability="fixed" initial="exact" description="actuator limit, N"><Real start="2100"/></ScalarVariable>
    <ScalarVariable name="fa" valueReference="9" causality="output" variability="continuous" initial="calculated" description="commanded force after saturation, N"><Real/></ScalarVariable>
    <ScalarVariable name="fa_raw" valueReference="10" causality="output" variability="continuous" initial="calculated" description="commanded force before saturation, N"><Real/></ScalarVariable>
    <ScalarVariable name="saturated" valueReference="11" causality="output" variability="discrete" initial="calculated" description="1 when |fa_raw| > fa_max"><Integer/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="10" dependencies="1 2 3 4"/>
      <Unknown index="11" dependencies="1 2 3 4"/>
      <Unknown index="12" dependencies="1 2 3 4"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="10" dependencies="1 2 3 4 5 6 7 8 9"/>
      <Unknown index="11" dependencies="1 2 3 4 5 6 7 8"/>
      <Unknown index="12" dependencies="1 2 3 4 5 6 7 8 9"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
