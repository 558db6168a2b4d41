<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="DroopMicrogrid"
  guid="{7b474af3-b126-5cf6-be67-336c6f293e43}"
  description="Standalone microgrid: 1 droop-controlled fuel cell (F) and 1 battery (B), curtailable PV, load (droopmpc)"
  generationTool="droopmpc (model.c; config.h and this file from plant/generate.py)"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">
  <CoSimulation
    modelIdentifier="DroopMicrogrid"
    canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"
    canNotUseMemoryManagementFunctions="false">
    <SourceFiles>
      <File name="model.c"/>
      <File name="solver.c"/>
      <File name="solver_common.c"/>
      <File name="ramps.c"/>
      <File name="uptime.c"/>
      <File name="fmi2Functions.c"/>
    </SourceFiles>
  </CoSimulation>
  <UnitDefinitions>
    <Unit name="1"></Unit>
    <Unit name="1/s"><BaseUnit s="-1"/></Unit>
    <Unit name="pu"></Unit>
    <Unit name="pu.h"></Unit>
    <Unit name="rad"><BaseUnit rad="1"/></Unit>
    <Unit name="rad/(s.pu)"></Unit>
    <Unit name="rad/s"><BaseUnit rad="1" s="-1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusError" description="Every call that returns fmi2Error says why"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="3600" stepSize="1"/>
  <ModelVariables>
    <!-- index 1 --><ScalarVariable name="u_F" valueReference="1" causality="input" variability="continuous" description="FC F power setpoint u_F (eq. (7a))">
      <Real unit="pu" min="-10" max="10" start="0.0"/>
    </ScalarVariable>
    <!-- index 2 --><ScalarVariable name="u_B" valueReference="2" causality="input" variability="continuous" description="Battery B power setpoint u_B (eq. (7a)); > 0 discharges">
      <Real unit="pu" min="-10" max="10" start="0.0"/>
    </ScalarVariable>
    <!-- index 3 --><ScalarVariable name="u_PV" valueReference="3" causality="input" variability="continuous" description="PV curtailment setpoint u_PV (eq. (2))">
      <Real unit="pu" min="0" max="100" start="0.0"/>
    </ScalarVariable>
    <!-- index 4 --><ScalarVariable name="chi_F" valueReference="4" causality="input" variability="continuous" description="FC F droop gain chi_F (eq. (7a))">
      <Real unit="rad/(s.pu)" min="0" max="100" start="0.5"/>
    </ScalarVariable>
    <!-- index 5 --><ScalarVariable name="chi_B" valueReference="5" causality="input" variability="continuous" description="Battery B droop gain chi_B (eq. (7a))">
      <Real unit="rad/(s.pu)" min="1e-06" max="100" start="0.5"/>
    </ScalarVariable>
    <!-- index 6 --><ScalarVariable name="w_PV" valueReference="6" causality="input" variability="continuous" description="Available PV power w_PV">
      <Real unit="pu" min="0" max="100" start="0.0"/>
    </ScalarVariable>
    <!-- index 7 --><ScalarVariable name="w_L" valueReference="7" causality="input" variability="continuous" description="Load demand w_L (consumption, >= 0)">
      <Real unit="pu" min="0" max="100" start="0.0"/>
    </ScalarVariable>
    <!-- index 8 --><ScalarVariable name="delta_F" valueReference="8" causality="input" variability="discrete" description="FC F on (true) or disconnected (false)">
      <Boolean start="false"/>
    </ScalarVariable>
    <!-- index 9 --><ScalarVariable name="tau_F" valueReference="100" causality="parameter" variability="fixed" initial="exact" description="FC F power measurement filter time constant (eq. (7b))">
      <Real unit="s" min="0.001" max="100" start="0.5"/>
    </ScalarVariable>
    <!-- index 10 --><ScalarVariable name="tau_B" valueReference="101" causality="parameter" variability="fixed" initial="exact" description="Battery B power measurement filter time constant (eq. (7b))">
      <Real unit="s" min="0.001" max="100" start="0.5"/>
    </ScalarVariable>
    <!-- index 11 --><ScalarVariable name="X_F" valueReference="102" causality="parameter" variability="fixed" initial="exact" description="FC F coupling reactance to the PCC">
      <Real unit="pu" min="0.001" max="10" start="0.1"/>
    </ScalarVariable>
    <!-- index 12 --><ScalarVariable name="X_B" valueReference="103" causality="parameter" variability="fixed" initial="exact" description="Battery B coupling reactance to the PCC">
      <Real unit="pu" min="0.001" max="10" start="0.1"/>
    </ScalarVariable>
    <!-- index 13 --><ScalarVariable name="V_F" valueReference="104" causality="parameter" variability="fixed" initial="exact" description="FC F voltage magnitude">
      <Real unit="pu" min="0.5" max="1.5" start="1.0"/>
    </ScalarVariable>
    <!-- index 14 --><ScalarVariable name="V_B" valueReference="105" causality="parameter" variability="fixed" initial="exact" description="Battery B voltage magnitude">
      <Real unit="pu" min="0.5" max="1.5" start="1.0"/>
    </ScalarVariable>
    <!-- index 15 --><ScalarVariable name="p_min_F" valueReference="106" causality="parameter" variability="fixed" initial="exact" description="FC F minimum power when on (eq. (5a))">
      <Real unit="pu" min="0" max="100" start="0.2"/>
    </ScalarVariable>
    <!-- index 16 --><ScalarVariable name="p_min_B" valueReference="107" causality="parameter" variability="fixed" initial="exact" description="Battery B minimum power (charging limit, eq. (4a))">
      <Real unit="pu" min="-100" max="0" start="-1.0"/>
    </ScalarVariable>
    <!-- index 17 --><ScalarVariable name="p_max_F" valueReference="108" causality="parameter" variability="fixed" initial="exact" description="FC F maximum power (eq. (5a))">
      <Real unit="pu" min="0" max="100" start="2.0"/>
    </ScalarVariable>
    <!-- index 18 --><ScalarVariable name="p_max_B" valueReference="109" causality="parameter" variability="fixed" initial="exact" description="Battery B maximum power (discharging limit, eq. (4a))">
      <Real unit="pu" min="0" max="100" start="1.0"/>
    </ScalarVariable>
    <!-- index 19 --><ScalarVariable name="x_0_B" valueReference="110" causality="parameter" variability="fixed" initial="exact" description="Initial energy of Battery B, x_B(0)">
      <Real unit="pu.h" min="0" max="1000" start="0.3"/>
    </ScalarVariable>
    <!-- index 20 --><ScalarVariable name="x_min_B" valueReference="111" causality="parameter" variability="fixed" initial="exact" description="Minimum energy of Battery B (eq. (3b))">
      <Real unit="pu.h" min="0" max="1000" start="0.2"/>
    </ScalarVariable>
    <!-- index 21 --><ScalarVariable name="x_max_B" valueReference="112" causality="parameter" variability="fixed" initial="exact" description="Maximum energy of Battery B (eq. (3b))">
      <Real unit="pu.h" min="0" max="1000" start="3.0"/>
    </ScalarVariable>
    <!-- index 22 --><ScalarVariable name="tau_PV" valueReference="113" causality="parameter" variability="fixed" initial="exact" description="PV current-control lag time constant">
      <Real unit="s" min="0.001" max="100" start="1.0"/>
    </ScalarVariable>
    <!-- index 23 --><ScalarVariable name="V_0" valueReference="114" causality="parameter" variability="fixed" initial="exact" description="PCC voltage magnitude">
      <Real unit="pu" min="0.5" max="1.5" start="1.0"/>
    </ScalarVariable>
    <!-- index 24 --><ScalarVariable name="x_band" valueReference="115" causality="parameter" variability="fixed" initial="exact" description="Width of the SoC band over which a battery's power limit ramps to zero">
      <Real unit="pu.h" min="1e-06" max="1" start="0.01"/>
    </ScalarVariable>
    <!-- index 25 --><ScalarVariable name="k_lim" valueReference="116" causality="parameter" variability="fixed" initial="exact" description="Integral gain of the units' power limiters (stable iff k_lim tau_i &lt; 1)">
      <Real unit="1/s" min="0.001" max="1000" start="0.5"/>
    </ScalarVariable>
    <!-- index 26 --><ScalarVariable name="rtol" valueReference="117" causality="parameter" variability="fixed" initial="exact" description="Relative tolerance of the internal Dormand-Prince 5(4) solver; a tolerance given to fmi2SetupExperiment sets it too (same range), unless this parameter is set itself">
      <Real unit="1" min="1e-14" max="0.01" start="1e-08"/>
    </ScalarVariable>
    <!-- index 27 --><ScalarVariable name="atol" valueReference="118" causality="parameter" variability="fixed" initial="exact" description="Absolute tolerance of the internal solver">
      <Real unit="1" min="1e-16" max="0.01" start="1e-10"/>
    </ScalarVariable>
    <!-- index 28 --><ScalarVariable name="h_max" valueReference="119" causality="parameter" variability="fixed" initial="exact" description="Largest internal step of the solver">
      <Real unit="s" min="0.0001" max="1800" start="1.0"/>
    </ScalarVariable>
    <!-- index 29 --><ScalarVariable name="T_ramp" valueReference="120" causality="parameter" variability="fixed" initial="exact" description="Ramp time of every reference change (setpoints, gains); 0 steps them">
      <Real unit="s" min="0" max="1800" start="0.0"/>
    </ScalarVariable>
    <!-- index 30 --><ScalarVariable name="p_F" valueReference="200" causality="output" variability="continuous" initial="calculated" description="FC F power injected at the PCC">
      <Real unit="pu"/>
    </ScalarVariable>
    <!-- index 31 --><ScalarVariable name="p_B" valueReference="201" causality="output" variability="continuous" initial="calculated" description="Battery B power injected at the PCC (> 0 discharging)">
      <Real unit="pu"/>
    </ScalarVariable>
    <!-- index 32 --><ScalarVariable name="p_PV" valueReference="202" causality="output" variability="continuous" initial="calculated" description="PV power injected at the PCC (after extra curtailment)">
      <Real unit="pu"/>
    </ScalarVariable>
    <!-- index 33 --><ScalarVariable name="pm_F" valueReference="203" causality="output" variability="continuous" initial="calculated" description="FC F measured (filtered) power p_F^m">
      <Real unit="pu"/>
    </ScalarVariable>
    <!-- index 34 --><ScalarVariable name="pm_B" valueReference="204" causality="output" variability="continuous" initial="calculated" description="Battery B measured (filtered) power p_B^m">
      <Real unit="pu"/>
    </ScalarVariable>
    <!-- index 35 --><ScalarVariable name="mu" valueReference="205" causality="output" variability="continuous" initial="calculated" description="Frequency deviation mu = omega_d - omega at the PCC">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- index 36 --><ScalarVariable name="mu_F" valueReference="206" causality="output" variability="continuous" initial="calculated" description="Frequency deviation of FC F (0 when off)">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- index 37 --><ScalarVariable name="mu_B" valueReference="207" causality="output" variability="continuous" initial="calculated" description="Frequency deviation of battery B">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- index 38 --><ScalarVariable name="x_B" valueReference="208" causality="output" variability="continuous" initial="calculated" description="Energy of battery B (state of charge)">
      <Real unit="pu.h"/>
    </ScalarVariable>
    <!-- index 39 --><ScalarVariable name="E_F" valueReference="209" causality="output" variability="continuous" initial="calculated" description="FC F energy since start">
      <Real unit="pu.h"/>
    </ScalarVariable>
    <!-- index 40 --><ScalarVariable name="E_B" valueReference="210" causality="output" variability="continuous" initial="calculated" description="Battery B energy delivered since start (> 0 discharged)">
      <Real unit="pu.h"/>
    </ScalarVariable>
    <!-- index 41 --><ScalarVariable name="E_PV" valueReference="211" causality="output" variability="continuous" initial="calculated" description="PV energy injected since start">
      <Real unit="pu.h"/>
    </ScalarVariable>
    <!-- index 42 --><ScalarVariable name="E_L" valueReference="212" causality="output" variability="continuous" initial="calculated" description="Load energy demanded since start">
      <Real unit="pu.h"/>
    </ScalarVariable>
    <!-- index 43 --><ScalarVariable name="E_shed" valueReference="213" causality="output" variability="continuous" initial="calculated" description="Load energy shed since start">
      <Real unit="pu.h"/>
    </ScalarVariable>
    <!-- index 44 --><ScalarVariable name="E_curt" valueReference="214" causality="output" variability="continuous" initial="calculated" description="Extra PV energy curtailed by the plant since start">
      <Real unit="pu.h"/>
    </ScalarVariable>
    <!-- index 45 --><ScalarVariable name="p_shed" valueReference="215" causality="output" variability="continuous" initial="calculated" description="Load shed because no unit could take it">
      <Real unit="pu"/>
    </ScalarVariable>
    <!-- index 46 --><ScalarVariable name="p_curt" valueReference="216" causality="output" variability="continuous" initial="calculated" description="PV power curtailed beyond u_PV because no unit could absorb it">
      <Real unit="pu"/>
    </ScalarVariable>
    <!-- index 47 --><ScalarVariable name="theta_0" valueReference="217" causality="output" variability="continuous" initial="calculated" description="PCC voltage angle in the frame rotating at omega_d">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- index 48 --><ScalarVariable name="lim_F" valueReference="230" causality="output" variability="discrete" initial="calculated" description="FC F power limiter active">
      <Boolean/>
    </ScalarVariable>
    <!-- index 49 --><ScalarVariable name="lim_B" valueReference="231" causality="output" variability="discrete" initial="calculated" description="Battery B power or energy limiter active">
      <Boolean/>
    </ScalarVariable>
    <!-- index 50 --><ScalarVariable name="lim_soc_B" valueReference="232" causality="output" variability="discrete" initial="calculated" description="Energy of battery B within x_band of x_min_B or x_max_B">
      <Boolean/>
    </ScalarVariable>
    <!-- index 51 --><ScalarVariable name="shedding" valueReference="233" causality="output" variability="discrete" initial="calculated" description="Load shedding or extra curtailment active">
      <Boolean/>
    </ScalarVariable>
    <!-- index 52 --><ScalarVariable name="n_steps" valueReference="240" causality="output" variability="discrete" initial="calculated" description="Accepted internal solver steps since start">
      <Integer/>
    </ScalarVariable>
    <!-- index 53 --><ScalarVariable name="u_ref_F" valueReference="218" causality="output" variability="continuous" initial="calculated" description="FC F power reference the droop follows (ramped u_F)">
      <Real unit="pu"/>
    </ScalarVariable>
    <!-- index 54 --><ScalarVariable name="u_ref_B" valueReference="219" causality="output" variability="continuous" initial="calculated" description="Battery B power reference the droop follows (ramped u_B)">
      <Real unit="pu"/>
    </ScalarVariable>
    <!-- index 55 --><ScalarVariable name="u_ref_PV" valueReference="220" causality="output" variability="continuous" initial="calculated" description="PV curtailment limit the PV control follows (ramped u_PV)">
      <Real unit="pu"/>
    </ScalarVariable>
    <!-- index 56 --><ScalarVariable name="chi_ref_F" valueReference="221" causality="output" variability="continuous" initial="calculated" description="FC F droop gain in use (ramped chi_F)">
      <Real unit="rad/(s.pu)"/>
    </ScalarVariable>
    <!-- index 57 --><ScalarVariable name="chi_ref_B" valueReference="222" causality="output" variability="continuous" initial="calculated" description="Battery B droop gain in use (ramped chi_B)">
      <Real unit="rad/(s.pu)"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="30" dependencies=""/>
      <Unknown index="31" dependencies=""/>
      <Unknown index="32" dependencies=""/>
      <Unknown index="33" dependencies=""/>
      <Unknown index="34" dependencies=""/>
      <Unknown index="35" dependencies=""/>
      <Unknown index="36" dependencies=""/>
      <Unknown index="37" dependencies=""/>
      <Unknown index="38" dependencies=""/>
      <Unknown index="39" dependencies=""/>
      <Unknown index="40" dependencies=""/>
      <Unknown index="41" dependencies=""/>
      <Unknown index="42" dependencies=""/>
      <Unknown index="43" dependencies=""/>
      <Unknown index="44" dependencies=""/>
      <Unknown index="45" dependencies=""/>
      <Unknown index="46" dependencies=""/>
      <Unknown index="47" dependencies=""/>
      <Unknown index="48" dependencies=""/>
      <Unknown index="49" dependencies=""/>
      <Unknown index="50" dependencies=""/>
      <Unknown index="51" dependencies=""/>
      <Unknown index="52" dependencies=""/>
      <Unknown index="53" dependencies=""/>
      <Unknown index="54" dependencies=""/>
      <Unknown index="55" dependencies=""/>
      <Unknown index="56" dependencies=""/>
      <Unknown index="57" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="30"/>
      <Unknown index="31"/>
      <Unknown index="32"/>
      <Unknown index="33"/>
      <Unknown index="34"/>
      <Unknown index="35"/>
      <Unknown index="36"/>
      <Unknown index="37"/>
      <Unknown index="38"/>
      <Unknown index="39"/>
      <Unknown index="40"/>
      <Unknown index="41"/>
      <Unknown index="42"/>
      <Unknown index="43"/>
      <Unknown index="44"/>
      <Unknown index="45"/>
      <Unknown index="46"/>
      <Unknown index="47"/>
      <Unknown index="48"/>
      <Unknown index="49"/>
      <Unknown index="50"/>
      <Unknown index="51"/>
      <Unknown index="52"/>
      <Unknown index="53"/>
      <Unknown index="54"/>
      <Unknown index="55"/>
      <Unknown index="56"/>
      <Unknown index="57"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
