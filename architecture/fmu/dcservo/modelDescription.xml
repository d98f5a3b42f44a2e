<?xml version="1.0" encoding="UTF-8"?>
<!-- The DC servo of plant/reference.py (DCServo) as an FMI 2.0 FMU: J dω/dt = −b ω + K u,
     dθ/dt = ω. Built by `python scripts/build_fmu.py` with dcservo.c. -->
<fmiModelDescription
  fmiVersion="2.0"
  modelName="dcservo"
  description="A DC motor with its load, current-driven: J dω/dt = −b ω + K u, dθ/dt = ω"
  generationTool="simparc scripts/build_fmu.py"
  guid="{5c6f1f3e-6a1d-4d0c-9a57-3f6b2b9d7e21}"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">

  <ModelExchange
    modelIdentifier="dcservo"
    canNotUseMemoryManagementFunctions="true"/>

  <CoSimulation
    modelIdentifier="dcservo"
    canHandleVariableCommunicationStepSize="true"
    canNotUseMemoryManagementFunctions="true"/>

  <UnitDefinitions>
    <Unit name="rad">
      <BaseUnit rad="1"/>
      <DisplayUnit name="deg" factor="57.29577951308232"/>
    </Unit>
    <Unit name="rad/s">
      <BaseUnit rad="1" s="-1"/>
      <DisplayUnit name="rpm" factor="9.549296585513721"/>
    </Unit>
    <Unit name="rad/s2">
      <BaseUnit rad="1" s="-2"/>
    </Unit>
    <Unit name="A">
      <BaseUnit A="1"/>
    </Unit>
    <Unit name="kg.m2">
      <BaseUnit kg="1" m="2"/>
    </Unit>
    <Unit name="N.m.s/rad">
      <BaseUnit kg="1" m="2" s="-1" rad="-1"/>
    </Unit>
    <Unit name="N.m/A">
      <BaseUnit kg="1" m="2" s="-2" A="-1"/>
    </Unit>
  </UnitDefinitions>

  <DefaultExperiment startTime="0" stopTime="2"/>

  <ModelVariables>
    <!-- index 1 -->
    <ScalarVariable name="theta" valueReference="0" description="shaft angle" causality="output" variability="continuous" initial="exact">
      <Real unit="rad" start="0"/>
    </ScalarVariable>
    <!-- index 2 -->
    <ScalarVariable name="omega" valueReference="1" description="shaft speed" causality="output" variability="continuous" initial="exact">
      <Real unit="rad/s" start="0"/>
    </ScalarVariable>
    <!-- index 3 -->
    <ScalarVariable name="der(theta)" valueReference="2" causality="local" variability="continuous" initial="calculated">
      <Real unit="rad/s" derivative="1"/>
    </ScalarVariable>
    <!-- index 4 -->
    <ScalarVariable name="der(omega)" valueReference="3" causality="local" variability="continuous" initial="calculated">
      <Real unit="rad/s2" derivative="2"/>
    </ScalarVariable>
    <!-- index 5 -->
    <ScalarVariable name="u" valueReference="4" description="motor current" causality="input" variability="continuous">
      <Real unit="A" start="0"/>
    </ScalarVariable>
    <!-- index 6 -->
    <ScalarVariable name="inertia" valueReference="5" description="J, of the rotor and its load (> 0)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg.m2" start="0.01" min="0"/>
    </ScalarVariable>
    <!-- index 7 -->
    <ScalarVariable name="friction" valueReference="6" description="b, viscous friction (>= 0)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="N.m.s/rad" start="0.1" min="0"/>
    </ScalarVariable>
    <!-- index 8 -->
    <ScalarVariable name="torque_constant" valueReference="7" description="K, torque per ampere" causality="parameter" variability="fixed" initial="exact">
      <Real unit="N.m/A" start="0.05"/>
    </ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <Outputs>
      <Unknown index="1" dependencies=""/>
      <Unknown index="2" dependencies=""/>
    </Outputs>
    <Derivatives>
      <Unknown index="3" dependencies="2" dependenciesKind="constant"/>
      <Unknown index="4" dependencies="2 5" dependenciesKind="dependent dependent"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="3" dependencies="2"/>
      <Unknown index="4" dependencies="2 5 6 7 8"/>
    </InitialUnknowns>
  </ModelStructure>

</fmiModelDescription>
