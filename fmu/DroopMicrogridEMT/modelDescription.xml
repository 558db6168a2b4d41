<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="DroopMicrogridEMT"
  guid="{b3dae884-b6da-5abd-bdbd-e97c40b0ce81}"
  description="Standalone microgrid: 1 droop-controlled fuel cell (F) and 1 battery (B); averaged inverters with LC filters, inner voltage and current loops and P-f, Q-V droop, RL lines to the PCC, curtailable PV, load (droopmpc)"
  generationTool="droopmpc (model.c; config.h and this file from plant/generate.py)"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">
  <CoSimulation
    modelIdentifier="DroopMicrogridEMT"
    canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"
    canNotUseMemoryManagementFunctions="false">
    <SourceFiles>
      <File name="model.c"/>
      <File name="rosenbrock.c"/>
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
    <Unit name="rad/s2"><BaseUnit rad="1" s="-2"/></Unit>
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
    <!-- index 26 --><ScalarVariable name="rtol" valueReference="117" causality="parameter" variability="fixed" initial="exact" description="Relative tolerance of the internal Rosenbrock 2(3) solver; a tolerance given to fmi2SetupExperiment sets it too (same range), unless this parameter is set itself">
      <Real unit="1" min="1e-12" max="0.01" start="1e-06"/>
    </ScalarVariable>
    <!-- index 27 --><ScalarVariable name="atol" valueReference="118" causality="parameter" variability="fixed" initial="exact" description="Absolute tolerance of the internal solver">
      <Real unit="1" min="1e-14" max="0.01" start="1e-08"/>
    </ScalarVariable>
    <!-- index 28 --><ScalarVariable name="h_max" valueReference="119" causality="parameter" variability="fixed" initial="exact" description="Largest internal step of the solver">
      <Real unit="s" min="0.0001" max="1800" start="1.0"/>
    </ScalarVariable>
    <!-- index 29 --><ScalarVariable name="T_ramp" valueReference="120" causality="parameter" variability="fixed" initial="exact" description="Ramp time of every reference change (setpoints, gains); 0 steps them">
      <Real unit="s" min="0" max="1800" start="0.0"/>
    </ScalarVariable>
    <!-- index 30 --><ScalarVariable name="omega_n" valueReference="121" causality="parameter" variability="fixed" initial="exact" description="Nominal angular frequency omega_d, the frame of the droop law">
      <Real unit="rad/s" min="1" max="10000" start="314.1592653589793"/>
    </ScalarVariable>
    <!-- index 31 --><ScalarVariable name="r_f" valueReference="122" causality="parameter" variability="fixed" initial="exact" description="Filter inductor resistance">
      <Real unit="pu" min="0" max="1" start="0.006925207756232688"/>
    </ScalarVariable>
    <!-- index 32 --><ScalarVariable name="x_f" valueReference="123" causality="parameter" variability="fixed" initial="exact" description="Filter inductor reactance at omega_n">
      <Real unit="pu" min="1e-06" max="1" start="0.02937084544561095"/>
    </ScalarVariable>
    <!-- index 33 --><ScalarVariable name="b_f" valueReference="124" causality="parameter" variability="fixed" initial="exact" description="Filter capacitor susceptance at omega_n">
      <Real unit="pu" min="1e-06" max="10" start="0.22682298958918307"/>
    </ScalarVariable>
    <!-- index 34 --><ScalarVariable name="r_c" valueReference="125" causality="parameter" variability="fixed" initial="exact" description="Coupling inductor resistance">
      <Real unit="pu" min="0" max="1" start="0.002077562326869806"/>
    </ScalarVariable>
    <!-- index 35 --><ScalarVariable name="x_c" valueReference="126" causality="parameter" variability="fixed" initial="exact" description="Coupling inductor reactance at omega_n">
      <Real unit="pu" min="1e-06" max="1" start="0.007614663634047283"/>
    </ScalarVariable>
    <!-- index 36 --><ScalarVariable name="r_line" valueReference="127" causality="parameter" variability="fixed" initial="exact" description="Resistance of each unit's line to the PCC">
      <Real unit="pu" min="0" max="1" start="0.01592797783933518"/>
    </ScalarVariable>
    <!-- index 37 --><ScalarVariable name="x_line" valueReference="128" causality="parameter" variability="fixed" initial="exact" description="Reactance of each unit's line to the PCC at omega_n">
      <Real unit="pu" min="1e-06" max="1" start="0.006925207756232688"/>
    </ScalarVariable>
    <!-- index 38 --><ScalarVariable name="r_v" valueReference="129" causality="parameter" variability="fixed" initial="exact" description="Virtual resistance of the voltage control">
      <Real unit="pu" min="0" max="1" start="0.0"/>
    </ScalarVariable>
    <!-- index 39 --><ScalarVariable name="K_pv" valueReference="130" causality="parameter" variability="fixed" initial="exact" description="Voltage controller proportional gain">
      <Real unit="1" min="1e-06" max="1000" start="0.722"/>
    </ScalarVariable>
    <!-- index 40 --><ScalarVariable name="K_iv" valueReference="131" causality="parameter" variability="fixed" initial="exact" description="Voltage controller integral gain">
      <Real unit="1/s" min="1e-06" max="1e+07" start="5631.599999999999"/>
    </ScalarVariable>
    <!-- index 41 --><ScalarVariable name="K_pc" valueReference="132" causality="parameter" variability="fixed" initial="exact" description="Current controller proportional gain">
      <Real unit="1" min="1e-06" max="1000" start="0.7271468144044322"/>
    </ScalarVariable>
    <!-- index 42 --><ScalarVariable name="K_ic" valueReference="133" causality="parameter" variability="fixed" initial="exact" description="Current controller integral gain">
      <Real unit="1/s" min="1e-06" max="1e+07" start="1108.03324099723"/>
    </ScalarVariable>
    <!-- index 43 --><ScalarVariable name="F_ff" valueReference="134" causality="parameter" variability="fixed" initial="exact" description="Output current feed-forward of the voltage controller (Pogaku et al.: 0.75; with the virtual reactance it destabilises a mode near 1.5 krad/s, docs/plant.md)">
      <Real unit="1" min="0" max="1" start="0.0"/>
    </ScalarVariable>
    <!-- index 44 --><ScalarVariable name="n_q" valueReference="135" causality="parameter" variability="fixed" initial="exact" description="Q-V droop gain: the voltage reference falls by n_q per pu of filtered reactive power">
      <Real unit="1" min="0" max="1" start="0.034210526315789476"/>
    </ScalarVariable>
    <!-- index 45 --><ScalarVariable name="b_pcc" valueReference="136" causality="parameter" variability="fixed" initial="exact" description="Capacitor susceptance at the PCC (the PV inverter's filter capacitor)">
      <Real unit="pu" min="0.0001" max="10" start="0.22682298958918307"/>
    </ScalarVariable>
    <!-- index 46 --><ScalarVariable name="tau_i_PV" valueReference="137" causality="parameter" variability="fixed" initial="exact" description="PV current loop time constant (the inverter's L_f / K_pc)">
      <Real unit="s" min="1e-06" max="1" start="0.00012857142857142858"/>
    </ScalarVariable>
    <!-- index 47 --><ScalarVariable name="k_p_pll" valueReference="138" causality="parameter" variability="fixed" initial="exact" description="PLL proportional gain (rad/s per pu of q-axis voltage)">
      <Real unit="rad/s" min="0" max="10000" start="26.389378290154266"/>
    </ScalarVariable>
    <!-- index 48 --><ScalarVariable name="k_i_pll" valueReference="139" causality="parameter" variability="fixed" initial="exact" description="PLL integral gain (rad/s^2 per pu of q-axis voltage)">
      <Real unit="rad/s2" min="0.001" max="1e+06" start="1473.406954533613"/>
    </ScalarVariable>
    <!-- index 49 --><ScalarVariable name="tan_phi_L" valueReference="140" causality="parameter" variability="fixed" initial="exact" description="Load reactive power per active power, Q_L / P_L (> 0 inductive)">
      <Real unit="1" min="-1" max="1" start="0.0"/>
    </ScalarVariable>
    <!-- index 50 --><ScalarVariable name="load_Z" valueReference="141" causality="parameter" variability="fixed" initial="exact" description="Load model: 0 constant power, 1 constant impedance at V_0 (a blend in between)">
      <Real unit="1" min="0" max="1" start="0.0"/>
    </ScalarVariable>
    <!-- index 51 --><ScalarVariable name="tau_L" valueReference="142" causality="parameter" variability="fixed" initial="exact" description="Time constant of a constant-power load's power control: it draws P_L / V_f^2 times the voltage, V_f^2 the squared PCC voltage through this lag">
      <Real unit="s" min="0.0001" max="10" start="0.02"/>
    </ScalarVariable>
    <!-- index 52 --><ScalarVariable name="p_F" valueReference="200" causality="output" variability="continuous" initial="calculated" description="FC F power injected at the PCC">
      <Real unit="pu"/>
    </ScalarVariable>
    <!-- index 53 --><ScalarVariable name="p_B" valueReference="201" causality="output" variability="continuous" initial="calculated" description="Battery B power injected at the PCC (> 0 discharging)">
      <Real unit="pu"/>
    </ScalarVariable>
    <!-- index 54 --><ScalarVariable name="p_PV" valueReference="202" causality="output" variability="continuous" initial="calculated" description="PV power injected at the PCC (after extra curtailment)">
      <Real unit="pu"/>
    </ScalarVariable>
    <!-- index 55 --><ScalarVariable name="pm_F" valueReference="203" causality="output" variability="continuous" initial="calculated" description="FC F measured (filtered) power p_F^m">
      <Real unit="pu"/>
    </ScalarVariable>
    <!-- index 56 --><ScalarVariable name="pm_B" valueReference="204" causality="output" variability="continuous" initial="calculated" description="Battery B measured (filtered) power p_B^m">
      <Real unit="pu"/>
    </ScalarVariable>
    <!-- index 57 --><ScalarVariable name="mu" valueReference="205" causality="output" variability="continuous" initial="calculated" description="Frequency deviation mu = omega_d - omega at the PCC">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- index 58 --><ScalarVariable name="mu_F" valueReference="206" causality="output" variability="continuous" initial="calculated" description="Frequency deviation of FC F (0 when off)">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- index 59 --><ScalarVariable name="mu_B" valueReference="207" causality="output" variability="continuous" initial="calculated" description="Frequency deviation of battery B">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- index 60 --><ScalarVariable name="x_B" valueReference="208" causality="output" variability="continuous" initial="calculated" description="Energy of battery B (state of charge)">
      <Real unit="pu.h"/>
    </ScalarVariable>
    <!-- index 61 --><ScalarVariable name="E_F" valueReference="209" causality="output" variability="continuous" initial="calculated" description="FC F energy since start">
      <Real unit="pu.h"/>
    </ScalarVariable>
    <!-- index 62 --><ScalarVariable name="E_B" valueReference="210" causality="output" variability="continuous" initial="calculated" description="Battery B energy delivered since start (> 0 discharged)">
      <Real unit="pu.h"/>
    </ScalarVariable>
    <!-- index 63 --><ScalarVariable name="E_PV" valueReference="211" causality="output" variability="continuous" initial="calculated" description="PV energy injected since start">
      <Real unit="pu.h"/>
    </ScalarVariable>
    <!-- index 64 --><ScalarVariable name="E_L" valueReference="212" causality="output" variability="continuous" initial="calculated" description="Load energy demanded since start">
      <Real unit="pu.h"/>
    </ScalarVariable>
    <!-- index 65 --><ScalarVariable name="E_shed" valueReference="213" causality="output" variability="continuous" initial="calculated" description="Load energy shed since start">
      <Real unit="pu.h"/>
    </ScalarVariable>
    <!-- index 66 --><ScalarVariable name="E_curt" valueReference="214" causality="output" variability="continuous" initial="calculated" description="Extra PV energy curtailed by the plant since start">
      <Real unit="pu.h"/>
    </ScalarVariable>
    <!-- index 67 --><ScalarVariable name="p_shed" valueReference="215" causality="output" variability="continuous" initial="calculated" description="Load shed because no unit could take it">
      <Real unit="pu"/>
    </ScalarVariable>
    <!-- index 68 --><ScalarVariable name="p_curt" valueReference="216" causality="output" variability="continuous" initial="calculated" description="PV power curtailed beyond u_PV because no unit could absorb it">
      <Real unit="pu"/>
    </ScalarVariable>
    <!-- index 69 --><ScalarVariable name="theta_0" valueReference="217" causality="output" variability="continuous" initial="calculated" description="PCC voltage angle in the frame rotating at omega_d">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- index 70 --><ScalarVariable name="lim_F" valueReference="230" causality="output" variability="discrete" initial="calculated" description="FC F power limiter active">
      <Boolean/>
    </ScalarVariable>
    <!-- index 71 --><ScalarVariable name="lim_B" valueReference="231" causality="output" variability="discrete" initial="calculated" description="Battery B power or energy limiter active">
      <Boolean/>
    </ScalarVariable>
    <!-- index 72 --><ScalarVariable name="lim_soc_B" valueReference="232" causality="output" variability="discrete" initial="calculated" description="Energy of battery B within x_band of x_min_B or x_max_B">
      <Boolean/>
    </ScalarVariable>
    <!-- index 73 --><ScalarVariable name="shedding" valueReference="233" causality="output" variability="discrete" initial="calculated" description="Load shedding or extra curtailment active">
      <Boolean/>
    </ScalarVariable>
    <!-- index 74 --><ScalarVariable name="n_steps" valueReference="240" causality="output" variability="discrete" initial="calculated" description="Accepted internal solver steps since start">
      <Integer/>
    </ScalarVariable>
    <!-- index 75 --><ScalarVariable name="u_ref_F" valueReference="218" causality="output" variability="continuous" initial="calculated" description="FC F power reference the droop follows (ramped u_F)">
      <Real unit="pu"/>
    </ScalarVariable>
    <!-- index 76 --><ScalarVariable name="u_ref_B" valueReference="219" causality="output" variability="continuous" initial="calculated" description="Battery B power reference the droop follows (ramped u_B)">
      <Real unit="pu"/>
    </ScalarVariable>
    <!-- index 77 --><ScalarVariable name="u_ref_PV" valueReference="220" causality="output" variability="continuous" initial="calculated" description="PV curtailment limit the PV control follows (ramped u_PV)">
      <Real unit="pu"/>
    </ScalarVariable>
    <!-- index 78 --><ScalarVariable name="chi_ref_F" valueReference="221" causality="output" variability="continuous" initial="calculated" description="FC F droop gain in use (ramped chi_F)">
      <Real unit="rad/(s.pu)"/>
    </ScalarVariable>
    <!-- index 79 --><ScalarVariable name="chi_ref_B" valueReference="222" causality="output" variability="continuous" initial="calculated" description="Battery B droop gain in use (ramped chi_B)">
      <Real unit="rad/(s.pu)"/>
    </ScalarVariable>
    <!-- index 80 --><ScalarVariable name="q_F" valueReference="300" causality="output" variability="continuous" initial="calculated" description="FC F reactive power at its terminals (> 0 delivered)">
      <Real unit="pu"/>
    </ScalarVariable>
    <!-- index 81 --><ScalarVariable name="q_B" valueReference="301" causality="output" variability="continuous" initial="calculated" description="Battery B reactive power at its terminals (> 0 delivered)">
      <Real unit="pu"/>
    </ScalarVariable>
    <!-- index 82 --><ScalarVariable name="qm_F" valueReference="302" causality="output" variability="continuous" initial="calculated" description="FC F measured (filtered) reactive power, the Q-V droop's input">
      <Real unit="pu"/>
    </ScalarVariable>
    <!-- index 83 --><ScalarVariable name="qm_B" valueReference="303" causality="output" variability="continuous" initial="calculated" description="Battery B measured (filtered) reactive power, the Q-V droop's input">
      <Real unit="pu"/>
    </ScalarVariable>
    <!-- index 84 --><ScalarVariable name="v_F" valueReference="304" causality="output" variability="continuous" initial="calculated" description="FC F terminal (filter capacitor) voltage magnitude">
      <Real unit="pu"/>
    </ScalarVariable>
    <!-- index 85 --><ScalarVariable name="v_B" valueReference="305" causality="output" variability="continuous" initial="calculated" description="Battery B terminal (filter capacitor) voltage magnitude">
      <Real unit="pu"/>
    </ScalarVariable>
    <!-- index 86 --><ScalarVariable name="i_F" valueReference="306" causality="output" variability="continuous" initial="calculated" description="FC F output current magnitude">
      <Real unit="pu"/>
    </ScalarVariable>
    <!-- index 87 --><ScalarVariable name="i_B" valueReference="307" causality="output" variability="continuous" initial="calculated" description="Battery B output current magnitude">
      <Real unit="pu"/>
    </ScalarVariable>
    <!-- index 88 --><ScalarVariable name="V_pcc" valueReference="308" causality="output" variability="continuous" initial="calculated" description="PCC voltage magnitude">
      <Real unit="pu"/>
    </ScalarVariable>
    <!-- index 89 --><ScalarVariable name="q_PV" valueReference="309" causality="output" variability="continuous" initial="calculated" description="PV reactive power injected at the PCC">
      <Real unit="pu"/>
    </ScalarVariable>
    <!-- index 90 --><ScalarVariable name="p_load" valueReference="310" causality="output" variability="continuous" initial="calculated" description="Active power the load draws at the PCC voltage">
      <Real unit="pu"/>
    </ScalarVariable>
    <!-- index 91 --><ScalarVariable name="q_load" valueReference="311" causality="output" variability="continuous" initial="calculated" description="Reactive power the load draws at the PCC voltage">
      <Real unit="pu"/>
    </ScalarVariable>
    <!-- index 92 --><ScalarVariable name="mu_pll" valueReference="312" causality="output" variability="continuous" initial="calculated" description="Frequency deviation omega_d - omega the PV unit's PLL measures">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- index 93 --><ScalarVariable name="E_load" valueReference="313" causality="output" variability="continuous" initial="calculated" description="Load energy drawn since start">
      <Real unit="pu.h"/>
    </ScalarVariable>
    <!-- index 94 --><ScalarVariable name="E_loss" valueReference="314" causality="output" variability="continuous" initial="calculated" description="Energy lost in the lines and coupling inductors since start">
      <Real unit="pu.h"/>
    </ScalarVariable>
    <!-- index 95 --><ScalarVariable name="W_net" valueReference="315" causality="output" variability="continuous" initial="calculated" description="Energy stored in the network (line and coupling inductors, PCC capacitor)">
      <Real unit="pu.h"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="52" dependencies=""/>
      <Unknown index="53" dependencies=""/>
      <Unknown index="54" dependencies=""/>
      <Unknown index="55" dependencies=""/>
      <Unknown index="56" dependencies=""/>
      <Unknown index="57" dependencies=""/>
      <Unknown index="58" dependencies=""/>
      <Unknown index="59" dependencies=""/>
      <Unknown index="60" dependencies=""/>
      <Unknown index="61" dependencies=""/>
      <Unknown index="62" dependencies=""/>
      <Unknown index="63" dependencies=""/>
      <Unknown index="64" dependencies=""/>
      <Unknown index="65" dependencies=""/>
      <Unknown index="66" dependencies=""/>
      <Unknown index="67" dependencies=""/>
      <Unknown index="68" dependencies=""/>
      <Unknown index="69" dependencies=""/>
      <Unknown index="70" dependencies=""/>
      <Unknown index="71" dependencies=""/>
      <Unknown index="72" dependencies=""/>
      <Unknown index="73" dependencies=""/>
      <Unknown index="74" dependencies=""/>
      <Unknown index="75" dependencies=""/>
      <Unknown index="76" dependencies=""/>
      <Unknown index="77" dependencies=""/>
      <Unknown index="78" dependencies=""/>
      <Unknown index="79" dependencies=""/>
      <Unknown index="80" dependencies=""/>
      <Unknown index="81" dependencies=""/>
      <Unknown index="82" dependencies=""/>
      <Unknown index="83" dependencies=""/>
      <Unknown index="84" dependencies=""/>
      <Unknown index="85" dependencies=""/>
      <Unknown index="86" dependencies=""/>
      <Unknown index="87" dependencies=""/>
      <Unknown index="88" dependencies=""/>
      <Unknown index="89" dependencies=""/>
      <Unknown index="90" dependencies=""/>
      <Unknown index="91" dependencies=""/>
      <Unknown index="92" dependencies=""/>
      <Unknown index="93" dependencies=""/>
      <Unknown index="94" dependencies=""/>
      <Unknown index="95" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="52"/>
      <Unknown index="53"/>
      <Unknown index="54"/>
      <Unknown index="55"/>
      <Unknown index="56"/>
      <Unknown index="57"/>
      <Unknown index="58"/>
      <Unknown index="59"/>
      <Unknown index="60"/>
      <Unknown index="61"/>
      <Unknown index="62"/>
      <Unknown index="63"/>
      <Unknown index="64"/>
      <Unknown index="65"/>
      <Unknown index="66"/>
      <Unknown index="67"/>
      <Unknown index="68"/>
      <Unknown index="69"/>
      <Unknown index="70"/>
      <Unknown index="71"/>
      <Unknown index="72"/>
      <Unknown index="73"/>
      <Unknown index="74"/>
      <Unknown index="75"/>
      <Unknown index="76"/>
      <Unknown index="77"/>
      <Unknown index="78"/>
      <Unknown index="79"/>
      <Unknown index="80"/>
      <Unknown index="81"/>
      <Unknown index="82"/>
      <Unknown index="83"/>
      <Unknown index="84"/>
      <Unknown index="85"/>
      <Unknown index="86"/>
      <Unknown index="87"/>
      <Unknown index="88"/>
      <Unknown index="89"/>
      <Unknown index="90"/>
      <Unknown index="91"/>
      <Unknown index="92"/>
      <Unknown index="93"/>
      <Unknown index="94"/>
      <Unknown index="95"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
