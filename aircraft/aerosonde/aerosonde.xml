<?xml version="1.0"?>
<!--
  Aerosonde-class small UAV for uav_jsbsim.

  This file is the single source of truth for the airframe: JSBSim loads it,
  and the Python twin (uav_jsbsim.model.params) parses the same numbers from
  it. Every model coefficient is a named property declared with
  <property value="..."> so that (1) the twin can read it, and (2) a run can
  perturb it at run time (robustness / Monte Carlo studies).

  Model form and numbers: Beard & McLain, "Small Unmanned Aircraft" (2012),
  chapter 4, with McLain's motor/propeller addendum (mavsim_python
  aerosonde_parameters.py). SI units in the attributes; JSBSim converts.

  Reference point: the CG, the aerodynamic reference point and the thrust line
  all sit at the structural origin, so JSBSim adds no moment-transfer terms
  that the textbook model does not have.

  Sign conventions (Beard & McLain): positive elevator gives a nose-down
  pitching moment (Cm_de < 0); positive aileron gives a positive (right-wing-
  down) rolling moment (Cl_da > 0); positive rudder gives a negative yawing
  moment (Cn_dr < 0).
-->
<fdm_config name="aerosonde" version="2.0" release="BETA"
            xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
            xsi:noNamespaceSchemaLocation="http://jsbsim.sourceforge.net/JSBSim.xsd">

  <fileheader>
    <author>uav_jsbsim developers</author>
    <description>Aerosonde-class UAV, Beard and McLain coefficient set, quasi-static motor/propeller model</description>
    <version>1.0</version>
  </fileheader>

  <metrics>
    <wingarea unit="M2"> 0.55 </wingarea>
    <wingspan unit="M"> 2.8956 </wingspan>
    <chord unit="M"> 0.18994 </chord>
    <location name="AERORP" unit="M"> <x> 0 </x> <y> 0 </y> <z> 0 </z> </location>
    <location name="EYEPOINT" unit="M"> <x> 0 </x> <y> 0 </y> <z> 0 </z> </location>
    <location name="VRP" unit="M"> <x> 0 </x> <y> 0 </y> <z> 0 </z> </location>
  </metrics>

  <!-- negated_crossproduct_inertia="false": ixz is given with the textbook
       sign, inertia tensor [[Jx,0,-Jxz],[0,Jy,0],[-Jxz,0,Jz]]. -->
  <!-- Inertias are written in SLUG*FT2 because JSBSim's built-in KG*M2
       conversion is off by ~1e-4; these are the exact conversions
       (1 slug ft^2 = 1.3558179483314004 kg m^2) of
       Jx = 0.8244, Jy = 1.135, Jz = 1.759, Jxz = 0.1204 kg m^2. -->
  <mass_balance negated_crossproduct_inertia="false">
    <ixx unit="SLUG*FT2"> 0.6080462358641776 </ixx>
    <iyy unit="SLUG*FT2"> 0.8371330394296962 </iyy>
    <izz unit="SLUG*FT2"> 1.2973718205787097 </izz>
    <ixz unit="SLUG*FT2"> 0.08880248277298275 </ixz>
    <emptywt unit="KG"> 11.0 </emptywt>
    <location name="CG" unit="M"> <x> 0 </x> <y> 0 </y> <z> 0 </z> </location>
  </mass_balance>

  <!-- The vehicle starts and stays in the air; terrain contact is detected by
       the Python runner, not by gear. -->
  <ground_reactions/>

  <propulsion/>

  <flight_control name="uav_fcs">
    <!-- Commands (rad, and 0..1 for throttle) written by Python; limits applied
         here so that JSBSim and the twin clip identically. -->
    <property value="0.0">fcs/aileron-cmd-rad</property>
    <property value="0.0">fcs/elevator-cmd-rad</property>
    <property value="0.0">fcs/rudder-cmd-rad</property>
    <property value="0.0">fcs/throttle-cmd</property>
    <!-- The rotational gusts of the formation's shared turbulence field (body axes, rad/s),
         written by the harness before every step; 0 otherwise. JSBSim's own
         atmosphere/[pqr]-turb-rad_sec are read-only, so the damping terms below read
         the body rates relative to the air as velocities/[pqr]-aero-rad_sec minus these. -->
    <property value="0.0">atmosphere/field-p-rad_sec</property>
    <property value="0.0">atmosphere/field-q-rad_sec</property>
    <property value="0.0">atmosphere/field-r-rad_sec</property>
    <channel name="surfaces">
      <pure_gain name="fcs/aileron-pos-rad">
        <input>fcs/aileron-cmd-rad</input>
        <gain>1.0</gain>
        <clipto> <min> -0.5236 </min> <max> 0.5236 </max> </clipto>
      </pure_gain>
      <pure_gain name="fcs/elevator-pos-rad">
        <input>fcs/elevator-cmd-rad</input>
        <gain>1.0</gain>
        <clipto> <min> -0.5236 </min> <max> 0.5236 </max> </clipto>
      </pure_gain>
      <pure_gain name="fcs/rudder-pos-rad">
        <input>fcs/rudder-cmd-rad</input>
        <gain>1.0</gain>
        <clipto> <min> -0.5236 </min> <max> 0.5236 </max> </clipto>
      </pure_gain>
      <pure_gain name="fcs/throttle-pos">
        <input>fcs/throttle-cmd</input>
        <gain>1.0</gain>
        <clipto> <min> 0.0 </min> <max> 1.0 </max> </clipto>
      </pure_gain>
    </channel>
  </flight_control>

  <aerodynamics>
    <!-- ===== Body rates relative to the air (rad/s) ===== -->
    <!-- JSBSim's velocities/[pqr]-aero-rad_sec already take out its own turbulence
         rates; these also take out the shared field's (the twin's p - p_g, q - q_g, r - r_g). -->
    <function name="aero/p-air-rad_sec">
      <difference> <property>velocities/p-aero-rad_sec</property> <property>atmosphere/field-p-rad_sec</property> </difference>
    </function>
    <function name="aero/q-air-rad_sec">
      <difference> <property>velocities/q-aero-rad_sec</property> <property>atmosphere/field-q-rad_sec</property> </difference>
    </function>
    <function name="aero/r-air-rad_sec">
      <difference> <property>velocities/r-aero-rad_sec</property> <property>atmosphere/field-r-rad_sec</property> </difference>
    </function>
    <!-- ===== Coefficients (dimensionless unless noted) ===== -->
    <property value="0.23">aero/coef/CL0</property>
    <property value="5.61">aero/coef/CL_alpha</property>
    <property value="7.95">aero/coef/CL_q</property>
    <property value="0.13">aero/coef/CL_de</property>
    <property value="0.043">aero/coef/CD0</property>
    <property value="0.03">aero/coef/CD_alpha</property>
    <property value="0.0">aero/coef/CD_q</property>
    <property value="0.0135">aero/coef/CD_de</property>
    <property value="0.0">aero/coef/CD_p</property>
    <property value="0.0135">aero/coef/Cm0</property>
    <property value="-2.74">aero/coef/Cm_alpha</property>
    <property value="-38.21">aero/coef/Cm_q</property>
    <property value="-0.99">aero/coef/Cm_de</property>
    <property value="50.0">aero/coef/M_stall</property>
    <property value="0.47">aero/coef/alpha0_stall_rad</property>
    <property value="0.16">aero/coef/epsilon_stall</property>
    <property value="0.9">aero/coef/e_oswald</property>
    <property value="0.0">aero/coef/CY0</property>
    <property value="-0.98">aero/coef/CY_beta</property>
    <property value="0.0">aero/coef/CY_p</property>
    <property value="0.0">aero/coef/CY_r</property>
    <property value="0.075">aero/coef/CY_da</property>
    <property value="0.19">aero/coef/CY_dr</property>
    <property value="0.0">aero/coef/Cl0</property>
    <property value="-0.13">aero/coef/Cl_beta</property>
    <property value="-0.51">aero/coef/Cl_p</property>
    <property value="0.25">aero/coef/Cl_r</property>
    <property value="0.17">aero/coef/Cl_da</property>
    <property value="0.0024">aero/coef/Cl_dr</property>
    <property value="0.0">aero/coef/Cn0</property>
    <property value="0.073">aero/coef/Cn_beta</property>
    <property value="0.069">aero/coef/Cn_p</property>
    <property value="-0.095">aero/coef/Cn_r</property>
    <property value="-0.011">aero/coef/Cn_da</property>
    <property value="-0.069">aero/coef/Cn_dr</property>

    <!-- ===== Motor and propeller (SI) ===== -->
    <property value="0.508">propulsion/prop/D_m</property>
    <property value="0.06585721783102">propulsion/motor/KV_V_s_rad</property>  <!-- (1/145)*60/(2 pi) -->
    <property value="0.06585721783102">propulsion/motor/KQ_N_m_A</property>
    <property value="0.042">propulsion/motor/R_ohm</property>
    <property value="1.5">propulsion/motor/i0_A</property>
    <property value="44.4">propulsion/motor/V_max_V</property>
    <property value="-0.01664">propulsion/prop/C_Q2</property>
    <property value="0.004970">propulsion/prop/C_Q1</property>
    <property value="0.005230">propulsion/prop/C_Q0</property>
    <property value="-0.1079">propulsion/prop/C_T2</property>
    <property value="-0.06044">propulsion/prop/C_T1</property>
    <property value="0.09357">propulsion/prop/C_T0</property>

    <!-- ===== Intermediate quantities ===== -->
    <!-- SI air density and airspeed for the propeller model. Exact factors:
         1 slug/ft^3 = 515.378818 kg/m^3, 1 ft = 0.3048 m. -->
    <function name="aero/uav/rho-kg_m3">
      <product> <property>atmosphere/rho-slugs_ft3</property> <value>515.3788183931961</value> </product>
    </function>
    <function name="aero/uav/va-m_s">
      <product> <property>velocities/vt-fps</property> <value>0.3048</value> </product>
    </function>

    <!-- Stall blending sigma(alpha) -->
    <function name="aero/uav/sigma">
      <quotient>
        <sum>
          <value>1.0</value>
          <exp> <product> <value>-1.0</value> <property>aero/coef/M_stall</property>
                <difference> <property>aero/alpha-rad</property> <property>aero/coef/alpha0_stall_rad</property> </difference>
          </product> </exp>
          <exp> <product> <property>aero/coef/M_stall</property>
                <sum> <property>aero/alpha-rad</property> <property>aero/coef/alpha0_stall_rad</property> </sum>
          </product> </exp>
        </sum>
        <product>
          <sum> <value>1.0</value>
            <exp> <product> <value>-1.0</value> <property>aero/coef/M_stall</property>
                  <difference> <property>aero/alpha-rad</property> <property>aero/coef/alpha0_stall_rad</property> </difference>
            </product> </exp>
          </sum>
          <sum> <value>1.0</value>
            <exp> <product> <property>aero/coef/M_stall</property>
                  <sum> <property>aero/alpha-rad</property> <property>aero/coef/alpha0_stall_rad</property> </sum>
            </product> </exp>
          </sum>
        </product>
      </quotient>
    </function>

    <!-- Linear lift CL0 + CL_alpha alpha (also used by the drag polar) -->
    <function name="aero/uav/CL-lin">
      <sum> <property>aero/coef/CL0</property>
        <product> <property>aero/coef/CL_alpha</property> <property>aero/alpha-rad</property> </product>
      </sum>
    </function>

    <!-- CL(alpha) = (1 - sigma) CL_lin + sigma 2 sign(alpha) sin^2(alpha) cos(alpha) -->
    <function name="aero/uav/CL-alpha">
      <sum>
        <product>
          <difference> <value>1.0</value> <property>aero/uav/sigma</property> </difference>
          <property>aero/uav/CL-lin</property>
        </product>
        <product>
          <property>aero/uav/sigma</property> <value>2.0</value>
          <sign> <property>aero/alpha-rad</property> </sign>
          <pow> <sin> <property>aero/alpha-rad</property> </sin> <value>2.0</value> </pow>
          <cos> <property>aero/alpha-rad</property> </cos>
        </product>
      </sum>
    </function>

    <!-- CD(alpha) = CD_p + CL_lin^2 / (pi e AR), AR = b^2/S -->
    <function name="aero/uav/CD-alpha">
      <sum>
        <property>aero/coef/CD_p</property>
        <quotient>
          <pow> <property>aero/uav/CL-lin</property> <value>2.0</value> </pow>
          <product> <pi/> <property>aero/coef/e_oswald</property>
            <quotient> <pow> <property>metrics/bw-ft</property> <value>2.0</value> </pow> <property>metrics/Sw-sqft</property> </quotient>
          </product>
        </quotient>
      </sum>
    </function>

    <!-- Total lift and drag coefficients with rate and elevator terms -->
    <function name="aero/uav/CL-total">
      <sum>
        <property>aero/uav/CL-alpha</property>
        <product> <property>aero/coef/CL_q</property> <property>aero/ci2vel</property> <property>aero/q-air-rad_sec</property> </product>
        <product> <property>aero/coef/CL_de</property> <property>fcs/elevator-pos-rad</property> </product>
      </sum>
    </function>
    <function name="aero/uav/CD-total">
      <sum>
        <property>aero/uav/CD-alpha</property>
        <product> <property>aero/coef/CD_q</property> <property>aero/ci2vel</property> <property>aero/q-air-rad_sec</property> </product>
        <product> <property>aero/coef/CD_de</property> <property>fcs/elevator-pos-rad</property> </product>
      </sum>
    </function>

    <!-- Motor/propeller: shaft speed from the motor-propeller torque balance
         a W^2 + b W + c = 0 (positive root), then thrust and torque. -->
    <function name="propulsion/uav/qa">
      <quotient>
        <product> <property>aero/uav/rho-kg_m3</property>
          <pow> <property>propulsion/prop/D_m</property> <value>5.0</value> </pow>
          <property>propulsion/prop/C_Q0</property> </product>
        <pow> <product> <value>2.0</value> <pi/> </product> <value>2.0</value> </pow>
      </quotient>
    </function>
    <function name="propulsion/uav/qb">
      <sum>
        <quotient>
          <product> <property>aero/uav/rho-kg_m3</property>
            <pow> <property>propulsion/prop/D_m</property> <value>4.0</value> </pow>
            <property>propulsion/prop/C_Q1</property> <property>aero/uav/va-m_s</property> </product>
          <product> <value>2.0</value> <pi/> </product>
        </quotient>
        <quotient>
          <product> <property>propulsion/motor/KQ_N_m_A</property> <property>propulsion/motor/KV_V_s_rad</property> </product>
          <property>propulsion/motor/R_ohm</property>
        </quotient>
      </sum>
    </function>
    <function name="propulsion/uav/qc">
      <sum>
        <product> <property>aero/uav/rho-kg_m3</property>
          <pow> <property>propulsion/prop/D_m</property> <value>3.0</value> </pow>
          <property>propulsion/prop/C_Q2</property>
          <pow> <property>aero/uav/va-m_s</property> <value>2.0</value> </pow> </product>
        <quotient>
          <product> <value>-1.0</value> <property>propulsion/motor/KQ_N_m_A</property>
            <property>propulsion/motor/V_max_V</property> <property>fcs/throttle-pos</property> </product>
          <property>propulsion/motor/R_ohm</property>
        </quotient>
        <product> <property>propulsion/motor/KQ_N_m_A</property> <property>propulsion/motor/i0_A</property> </product>
      </sum>
    </function>
    <function name="propulsion/uav/omega-rad_s">
      <quotient>
        <sum>
          <product> <value>-1.0</value> <property>propulsion/uav/qb</property> </product>
          <sqrt> <difference>
            <pow> <property>propulsion/uav/qb</property> <value>2.0</value> </pow>
            <product> <value>4.0</value> <property>propulsion/uav/qa</property> <property>propulsion/uav/qc</property> </product>
          </difference> </sqrt>
        </sum>
        <product> <value>2.0</value> <property>propulsion/uav/qa</property> </product>
      </quotient>
    </function>
    <function name="propulsion/uav/J">
      <quotient>
        <product> <value>2.0</value> <pi/> <property>aero/uav/va-m_s</property> </product>
        <product> <property>propulsion/uav/omega-rad_s</property> <property>propulsion/prop/D_m</property> </product>
      </quotient>
    </function>
    <function name="propulsion/uav/thrust-N">
      <product>
        <property>aero/uav/rho-kg_m3</property>
        <pow> <quotient> <property>propulsion/uav/omega-rad_s</property> <product> <value>2.0</value> <pi/> </product> </quotient> <value>2.0</value> </pow>
        <pow> <property>propulsion/prop/D_m</property> <value>4.0</value> </pow>
        <sum>
          <product> <property>propulsion/prop/C_T2</property> <pow> <property>propulsion/uav/J</property> <value>2.0</value> </pow> </product>
          <product> <property>propulsion/prop/C_T1</property> <property>propulsion/uav/J</property> </product>
          <property>propulsion/prop/C_T0</property>
        </sum>
      </product>
    </function>
    <function name="propulsion/uav/torque-N_m">
      <product>
        <property>aero/uav/rho-kg_m3</property>
        <pow> <quotient> <property>propulsion/uav/omega-rad_s</property> <product> <value>2.0</value> <pi/> </product> </quotient> <value>2.0</value> </pow>
        <pow> <property>propulsion/prop/D_m</property> <value>5.0</value> </pow>
        <sum>
          <product> <property>propulsion/prop/C_Q2</property> <pow> <property>propulsion/uav/J</property> <value>2.0</value> </pow> </product>
          <product> <property>propulsion/prop/C_Q1</property> <property>propulsion/uav/J</property> </product>
          <property>propulsion/prop/C_Q0</property>
        </sum>
      </product>
    </function>

    <!-- ===== Body-axis forces (lbf) and moments about the CG (lbf ft) ===== -->
    <axis name="X">
      <function name="aero/force/X_aero">
        <description>fx = qS (-cos(alpha) CD + sin(alpha) CL)</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property>
          <sum>
            <product> <value>-1.0</value> <cos> <property>aero/alpha-rad</property> </cos> <property>aero/uav/CD-total</property> </product>
            <product> <sin> <property>aero/alpha-rad</property> </sin> <property>aero/uav/CL-total</property> </product>
          </sum>
        </product>
      </function>
      <!-- Propeller thrust along body x. N to lbf: 1 lbf = 4.4482216152605 N. -->
      <function name="aero/force/X_thrust">
        <quotient> <property>propulsion/uav/thrust-N</property> <value>4.4482216152605</value> </quotient>
      </function>
    </axis>

    <axis name="Y">
      <function name="aero/force/Y_aero">
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property>
          <sum>
            <property>aero/coef/CY0</property>
            <product> <property>aero/coef/CY_beta</property> <property>aero/beta-rad</property> </product>
            <product> <property>aero/coef/CY_p</property> <property>aero/bi2vel</property> <property>aero/p-air-rad_sec</property> </product>
            <product> <property>aero/coef/CY_r</property> <property>aero/bi2vel</property> <property>aero/r-air-rad_sec</property> </product>
            <product> <property>aero/coef/CY_da</property> <property>fcs/aileron-pos-rad</property> </product>
            <product> <property>aero/coef/CY_dr</property> <property>fcs/rudder-pos-rad</property> </product>
          </sum>
        </product>
      </function>
    </axis>

    <axis name="Z">
      <function name="aero/force/Z_aero">
        <description>fz = qS (-sin(alpha) CD - cos(alpha) CL)</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property>
          <sum>
            <product> <value>-1.0</value> <sin> <property>aero/alpha-rad</property> </sin> <property>aero/uav/CD-total</property> </product>
            <product> <value>-1.0</value> <cos> <property>aero/alpha-rad</property> </cos> <property>aero/uav/CL-total</property> </product>
          </sum>
        </product>
      </function>
    </axis>

    <axis name="ROLL">
      <function name="aero/moment/roll_aero">
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property> <property>metrics/bw-ft</property>
          <sum>
            <property>aero/coef/Cl0</property>
            <product> <property>aero/coef/Cl_beta</property> <property>aero/beta-rad</property> </product>
            <product> <property>aero/coef/Cl_p</property> <property>aero/bi2vel</property> <property>aero/p-air-rad_sec</property> </product>
            <product> <property>aero/coef/Cl_r</property> <property>aero/bi2vel</property> <property>aero/r-air-rad_sec</property> </product>
            <product> <property>aero/coef/Cl_da</property> <property>fcs/aileron-pos-rad</property> </product>
            <product> <property>aero/coef/Cl_dr</property> <property>fcs/rudder-pos-rad</property> </product>
          </sum>
        </product>
      </function>
      <!-- Propeller reaction torque -Q_p. N m to lbf ft: 1 lbf ft = 1.3558179483314004 N m. -->
      <function name="aero/moment/roll_prop">
        <quotient> <property>propulsion/uav/torque-N_m</property> <value>-1.3558179483314004</value> </quotient>
      </function>
    </axis>

    <axis name="PITCH">
      <function name="aero/moment/pitch_aero">
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property> <property>metrics/cbarw-ft</property>
          <sum>
            <property>aero/coef/Cm0</property>
            <product> <property>aero/coef/Cm_alpha</property> <property>aero/alpha-rad</property> </product>
            <product> <property>aero/coef/Cm_q</property> <property>aero/ci2vel</property> <property>aero/q-air-rad_sec</property> </product>
            <product> <property>aero/coef/Cm_de</property> <property>fcs/elevator-pos-rad</property> </product>
          </sum>
        </product>
      </function>
    </axis>

    <axis name="YAW">
      <function name="aero/moment/yaw_aero">
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property> <property>metrics/bw-ft</property>
          <sum>
            <property>aero/coef/Cn0</property>
            <product> <property>aero/coef/Cn_beta</property> <property>aero/beta-rad</property> </product>
            <product> <property>aero/coef/Cn_p</property> <property>aero/bi2vel</property> <property>aero/p-air-rad_sec</property> </product>
            <product> <property>aero/coef/Cn_r</property> <property>aero/bi2vel</property> <property>aero/r-air-rad_sec</property> </product>
            <product> <property>aero/coef/Cn_da</property> <property>fcs/aileron-pos-rad</property> </product>
            <product> <property>aero/coef/Cn_dr</property> <property>fcs/rudder-pos-rad</property> </product>
          </sum>
        </product>
      </function>
    </axis>
  </aerodynamics>

</fdm_config>
