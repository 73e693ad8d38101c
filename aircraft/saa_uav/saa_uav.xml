<?xml version="1.0"?>
<!--
  saa_uav: a small fixed-wing UAV of the visual sense-and-avoid thesis's class,
  written for saa-hil. Not a model of any one airframe; its numbers come from:

  [1] Zsedrovits, T., "Visual Sense-and-Avoid for Small Size Unmanned Aerial
      Vehicles", PhD thesis, Pazmany Peter Catholic University, section 7.1.1:
      the Orca test aircraft, upper wing, 1.85 m length, 3.2 m span, ~10 kg.
      -> span, length, mass.
  [2] Beard, R.W., McLain, T.W., "Small Unmanned Aircraft: Theory and Practice",
      Princeton University Press, 2012, chapter 4 and appendix E, with the
      revised Aerosonde parameter set the authors publish with the book
      (aerosonde_parameters): all non-dimensional stability and control
      derivatives below (C_L_0 0.23, C_L_alpha 5.61, C_L_q 7.95, C_L_delta_e 0.13,
      C_D_0 0.043, e 0.9, C_m_0 0.0135, C_m_alpha -2.74, C_m_q -38.21,
      C_m_delta_e -0.99, C_Y_beta -0.98, C_Y_delta_a 0.075, C_Y_delta_r 0.19,
      C_ell_beta -0.13, C_ell_p -0.51, C_ell_r 0.25, C_ell_delta_a 0.17,
      C_ell_delta_r 0.0024, C_n_beta 0.073, C_n_p -0.069, C_n_r -0.095,
      C_n_delta_a -0.011, C_n_delta_r -0.069) and the inertias, scaled to [1]'s
      mass and span (I_xx ~ m b^2, I_yy ~ m l^2, I_zz ~ m (b^2 + l^2)/2).
  [3] JSBSim 1.3.3 data: engine/APC_18x8E.xml (APC 18x8E propeller, C_T and
      C_P from APC's published PER3 performance data), fitted as quadratics in
      the advance ratio for the quasi-steady motor + propeller model of the
      throttle channel. (Engines/saa_uav_motor.xml says why JSBSim's own
      propeller integration is not used for a propeller this small.)

  Choices of ours (not from the sources): wing area 0.96 m^2 (0.30 m chord on
  the 3.2 m span of [1], aspect ratio 10.7), the motor (380 rpm/V, 0.03 ohm,
  10S battery), a lift curve that is linear up to
  10 deg and stalls at ~12 deg with C_L,max 1.25 (typical of foam airframes of
  this size; [2]'s sigmoid blend stalls later), a flat-plate drag rise beyond
  the stall, I_xz = 0, servo lag of 40 ms and surface limits of +-25 deg.
  The reference point of the moments is the CG, so [2]'s derivatives apply as
  given.

  Sign conventions (JSBSim's, the same as [2]): positive elevator = trailing
  edge down = nose-down moment; positive aileron = right roll; positive rudder =
  trailing edge left = nose-left moment. The IMU sits at the CG (EYEPOINT).
  Structural frame: x aft from the nose, y right, z up, metres.
-->
<fdm_config name="saa_uav" version="2.0" release="BETA"
            xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
            xsi:noNamespaceSchemaLocation="http://jsbsim.sourceforge.net/JSBSim.xsd">

  <fileheader>
    <author>saa-hil</author>
    <filecreationdate>2026-12-13</filecreationdate>
    <version>1</version>
    <description>Small fixed-wing UAV, 10 kg, 3.2 m span, cruise 25-35 m/s (see the comment above for sources)</description>
  </fileheader>

  <metrics>
    <wingarea unit="M2"> 0.96 </wingarea>
    <wingspan unit="M"> 3.2 </wingspan>
    <chord unit="M"> 0.30 </chord>
    <htailarea unit="M2"> 0.18 </htailarea>
    <htailarm unit="M"> 1.05 </htailarm>
    <vtailarea unit="M2"> 0.09 </vtailarea>
    <vtailarm unit="M"> 1.05 </vtailarm>
    <location name="AERORP" unit="M"> <x> 0.55 </x> <y> 0 </y> <z> 0 </z> </location>
    <location name="EYEPOINT" unit="M"> <x> 0.55 </x> <y> 0 </y> <z> 0 </z> </location>
    <location name="VRP" unit="M"> <x> 0.55 </x> <y> 0 </y> <z> 0 </z> </location>
  </metrics>

  <mass_balance>
    <ixx unit="KG*M2"> 0.75 </ixx>
    <iyy unit="KG*M2"> 0.89 </iyy>
    <izz unit="KG*M2"> 1.58 </izz>
    <ixz unit="KG*M2"> 0 </ixz>
    <emptywt unit="KG"> 10.0 </emptywt>
    <location name="CG" unit="M"> <x> 0.55 </x> <y> 0 </y> <z> 0 </z> </location>
  </mass_balance>

  <ground_reactions>
    <!-- Skids under the fuselage: the model is meant for flight, not for the runway. -->
    <contact type="STRUCTURE" name="NOSE_SKID">
      <location unit="M"> <x> 0.15 </x> <y> 0 </y> <z> -0.15 </z> </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 3000 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 300 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="LEFT_SKID">
      <location unit="M"> <x> 0.75 </x> <y> -0.25 </y> <z> -0.15 </z> </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 3000 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 300 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="RIGHT_SKID">
      <location unit="M"> <x> 0.75 </x> <y> 0.25 </y> <z> -0.15 </z> </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 3000 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 300 </damping_coeff>
    </contact>
  </ground_reactions>

  <external_reactions>
    <!-- A launch catapult: the simulator sets the magnitude (lbf) for the
         stroke and 0 after it. It pushes at the CG along the rail, 10 deg
         nose-up from the body x axis (BODY frame: x forward, z down). -->
    <force name="catapult" frame="BODY">
      <location unit="M"> <x> 0.55 </x> <y> 0 </y> <z> 0 </z> </location>
      <direction> <x> 0.9848 </x> <y> 0 </y> <z> -0.1736 </z> </direction>
    </force>
  </external_reactions>

  <propulsion>
    <engine file="saa_uav_motor">
      <thruster file="direct">
        <location unit="M"> <x> 0.0 </x> <y> 0 </y> <z> 0 </z> </location>
        <orient unit="DEG"> <roll> 0 </roll> <pitch> 0 </pitch> <yaw> 0 </yaw> </orient>
      </thruster>
    </engine>
  </propulsion>

  <flight_control name="saa_uav">
    <channel name="Throttle">
      <!--
        Quasi-steady brushless motor + propeller (Beard and McLain [2], 2nd
        printing, section 4.3: torque balance K_Q (V_in - K_V Omega)/R - K_Q i_0
        = rho D^5 C_Q(J) Omega^2 / (4 pi^2), solved for Omega in closed form).
        Propeller: APC 18x8E [3], D = 0.4572 m, C_T and C_P = 2 pi C_Q fitted
        by least squares as quadratics in J to JSBSim's APC_18x8E.xml tables
        (max error 0.0014 in C_T, 0.0004 in C_P):
          C_T = 0.084397 - 0.081392 J - 0.110893 J^2
          C_Q = 0.0039157 + 0.0040314 J - 0.016397 J^2
        Motor (ours): 380 rpm/V (K_V = K_Q = 0.025130 V s/rad), R = 0.03 ohm,
        i_0 = 1.5 A, 10S battery at 37.0 V; V_in = 37.0 V x throttle command.
        Output: thrust / 200 N, the throttle position of saa_uav_motor.xml.
      -->
      <fcs_function name="fcs/prop-va-mps">
        <function>
          <max> <value> 0 </value> <product> <property>velocities/u-aero-fps</property> <value> 0.3048 </value> </product> </max>
        </function>
      </fcs_function>
      <fcs_function name="fcs/prop-rho-kgm3">
        <function> <product> <property>atmosphere/rho-slugs_ft3</property> <value> 515.3788 </value> </product> </function>
      </fcs_function>
      <fcs_function name="fcs/motor-vin-v">
        <function>
          <product>
            <value> 37.0 </value>
            <max> <value> 0 </value> <min> <value> 1 </value> <property>fcs/throttle-cmd-norm[0]</property> </min> </max>
          </product>
        </function>
      </fcs_function>
      <!-- a = rho D^5 C_Q0 / (4 pi^2) -->
      <fcs_function name="fcs/motor-quad-a">
        <function>
          <product> <property>fcs/prop-rho-kgm3</property> <value> 1.98144e-6 </value> </product>
        </function>
      </fcs_function>
      <!-- b = rho D^4 C_Q1 Va / (2 pi) + K_Q K_V / R -->
      <fcs_function name="fcs/motor-quad-b">
        <function>
          <sum>
            <product> <property>fcs/prop-rho-kgm3</property> <property>fcs/prop-va-mps</property> <value> 2.80350e-5 </value> </product>
            <value> 0.0210501 </value>
          </sum>
        </function>
      </fcs_function>
      <!-- c = rho D^3 C_Q2 Va^2 - K_Q V_in / R + K_Q i_0 -->
      <fcs_function name="fcs/motor-quad-c">
        <function>
          <sum>
            <product> <value> -1.56705e-3 </value> <property>fcs/prop-rho-kgm3</property> <property>fcs/prop-va-mps</property> <property>fcs/prop-va-mps</property> </product>
            <product> <value> -0.837658 </value> <property>fcs/motor-vin-v</property> </product>
            <value> 0.0376946 </value>
          </sum>
        </function>
      </fcs_function>
      <fcs_function name="fcs/motor-omega-rad_sec">
        <function>
          <max>
            <value> 0 </value>
            <quotient>
              <sum>
                <product> <value> -1 </value> <property>fcs/motor-quad-b</property> </product>
                <sqrt>
                  <max>
                    <value> 0 </value>
                    <difference>
                      <product> <property>fcs/motor-quad-b</property> <property>fcs/motor-quad-b</property> </product>
                      <product> <value> 4 </value> <property>fcs/motor-quad-a</property> <property>fcs/motor-quad-c</property> </product>
                    </difference>
                  </max>
                </sqrt>
              </sum>
              <product> <value> 2 </value> <property>fcs/motor-quad-a</property> </product>
            </quotient>
          </max>
        </function>
      </fcs_function>
      <!-- T = rho D^2 C_T2 Va^2 + rho D^3 C_T1 Va Omega / (2 pi) + rho D^4 C_T0 Omega^2 / (4 pi^2) -->
      <fcs_function name="fcs/prop-thrust-n">
        <function>
          <product>
            <property>fcs/prop-rho-kgm3</property>
            <sum>
              <product> <value> -0.0231802 </value> <property>fcs/prop-va-mps</property> <property>fcs/prop-va-mps</property> </product>
              <product> <value> -1.23800e-3 </value> <property>fcs/prop-va-mps</property> <property>fcs/motor-omega-rad_sec</property> </product>
              <product> <value> 9.34097e-5 </value> <property>fcs/motor-omega-rad_sec</property> <property>fcs/motor-omega-rad_sec</property> </product>
            </sum>
          </product>
        </function>
      </fcs_function>
      <fcs_function name="fcs/throttle-thrust-fraction">
        <function>
          <max> <value> 0 </value> <quotient> <property>fcs/prop-thrust-n</property> <value> 200 </value> </quotient> </max>
        </function>
        <output>fcs/throttle-pos-norm[0]</output>
      </fcs_function>
      <fcs_function name="fcs/motor-rpm">
        <function> <product> <property>fcs/motor-omega-rad_sec</property> <value> 9.5493 </value> </product> </function>
      </fcs_function>
    </channel>
    <channel name="Pitch">
      <summer name="fcs/pitch-trim-sum">
        <input>fcs/elevator-cmd-norm</input>
        <input>fcs/pitch-trim-cmd-norm</input>
        <clipto> <min> -1 </min> <max> 1 </max> </clipto>
      </summer>
      <aerosurface_scale name="fcs/elevator-demand-rad">
        <input>fcs/pitch-trim-sum</input>
        <range> <min> -0.4363 </min> <max> 0.4363 </max> </range>
      </aerosurface_scale>
      <actuator name="fcs/elevator-servo">
        <input>fcs/elevator-demand-rad</input>
        <lag> 25 </lag>
        <rate_limit> 10.5 </rate_limit>
        <clipto> <min> -0.4363 </min> <max> 0.4363 </max> </clipto>
        <output>fcs/elevator-pos-rad</output>
      </actuator>
    </channel>
    <channel name="Roll">
      <summer name="fcs/roll-trim-sum">
        <input>fcs/aileron-cmd-norm</input>
        <input>fcs/roll-trim-cmd-norm</input>
        <clipto> <min> -1 </min> <max> 1 </max> </clipto>
      </summer>
      <aerosurface_scale name="fcs/aileron-demand-rad">
        <input>fcs/roll-trim-sum</input>
        <range> <min> -0.4363 </min> <max> 0.4363 </max> </range>
      </aerosurface_scale>
      <actuator name="fcs/aileron-servo">
        <input>fcs/aileron-demand-rad</input>
        <lag> 25 </lag>
        <rate_limit> 10.5 </rate_limit>
        <clipto> <min> -0.4363 </min> <max> 0.4363 </max> </clipto>
        <output>fcs/left-aileron-pos-rad</output>
      </actuator>
    </channel>
    <channel name="Yaw">
      <summer name="fcs/yaw-trim-sum">
        <input>fcs/rudder-cmd-norm</input>
        <input>fcs/yaw-trim-cmd-norm</input>
        <clipto> <min> -1 </min> <max> 1 </max> </clipto>
      </summer>
      <aerosurface_scale name="fcs/rudder-demand-rad">
        <input>fcs/yaw-trim-sum</input>
        <range> <min> -0.4363 </min> <max> 0.4363 </max> </range>
      </aerosurface_scale>
      <actuator name="fcs/rudder-servo">
        <input>fcs/rudder-demand-rad</input>
        <lag> 25 </lag>
        <rate_limit> 10.5 </rate_limit>
        <clipto> <min> -0.4363 </min> <max> 0.4363 </max> </clipto>
        <output>fcs/rudder-pos-rad</output>
      </actuator>
    </channel>
  </flight_control>

  <aerodynamics>
    <!-- The rate-damping terms scale with c/(2V) and b/(2V), which blow up
         near rest (on the ground, a catapult's first instants): below 5 m/s
         (16.4 ft/s) they are left out (the ifthen in each). Inline, not a
         function of its own: a function here would be evaluated before this
         step's aero/ci2vel and lag it by a step. -->
    <function name="aero/function/kCDi">
      <description>Induced drag factor 1/(pi e AR), e = 0.9 [2], AR = 10.67</description>
      <value> 0.03315 </value>
    </function>

    <function name="aero/coefficient/CL-basic">
      <description>Lift coefficient from alpha: C_L_0 + C_L_alpha alpha [2] below the stall</description>
      <table>
        <independentVar lookup="row">aero/alpha-deg</independentVar>
        <tableData>
          -180   0.00
          -150   0.55
          -135   0.80
          -90    0.00
          -45   -0.80
          -30   -0.70
          -15   -0.70
          -12   -0.80
          -10   -0.7492
           0     0.23
           10    1.2091
           12    1.25
           15    1.05
           20    0.95
           30    0.90
           45    0.80
           90    0.00
           135  -0.80
           150  -0.55
           180   0.00
        </tableData>
      </table>
    </function>

    <function name="aero/coefficient/CL-total">
      <description>C_L with the pitch-rate and elevator terms [2]</description>
      <sum>
        <property>aero/coefficient/CL-basic</property>
        <product> <value> 7.95 </value> <ifthen> <lt> <property>velocities/vt-fps</property> <value> 16.4 </value> </lt> <value> 0 </value> <property>aero/ci2vel</property> </ifthen> <property>velocities/q-aero-rad_sec</property> </product>
        <product> <value> 0.13 </value> <property>fcs/elevator-pos-rad</property> </product>
      </sum>
    </function>

    <axis name="LIFT">
      <function name="aero/force/Lift">
        <description>Lift</description>
        <product>
          <property>aero/qbar-area</property>
          <property>aero/coefficient/CL-total</property>
        </product>
      </function>
    </axis>

    <axis name="DRAG">
      <function name="aero/force/Drag_parasite">
        <description>Parasite drag, C_D_0 = 0.043 [2] rising to a flat plate beyond the stall</description>
        <product>
          <property>aero/qbar-area</property>
          <table>
            <independentVar lookup="row">aero/alpha-deg</independentVar>
            <tableData>
              -180  0.10
              -90   1.20
              -30   0.55
              -15   0.12
              -10   0.043
               10   0.043
               15   0.12
               30   0.55
               90   1.20
               180  0.10
            </tableData>
          </table>
        </product>
      </function>
      <function name="aero/force/Drag_induced">
        <description>Induced drag k C_L^2</description>
        <product>
          <property>aero/qbar-area</property>
          <property>aero/function/kCDi</property>
          <property>aero/coefficient/CL-total</property>
          <property>aero/coefficient/CL-total</property>
        </product>
      </function>
      <function name="aero/force/Drag_beta">
        <description>Sideslip drag</description>
        <product>
          <property>aero/qbar-area</property>
          <value> 0.17 </value>
          <property>aero/beta-rad</property>
          <property>aero/beta-rad</property>
        </product>
      </function>
      <function name="aero/force/Drag_elevator">
        <description>Elevator drag, C_D_delta_e = 0.0135 [2]</description>
        <product>
          <property>aero/qbar-area</property>
          <value> 0.0135 </value>
          <abs><property>fcs/elevator-pos-rad</property></abs>
        </product>
      </function>
    </axis>

    <axis name="SIDE">
      <function name="aero/force/Side">
        <description>Side force: C_Y_beta, C_Y_delta_a, C_Y_delta_r [2]</description>
        <product>
          <property>aero/qbar-area</property>
          <sum>
            <product> <value> -0.98 </value> <property>aero/beta-rad</property> </product>
            <product> <value> 0.075 </value> <property>fcs/left-aileron-pos-rad</property> </product>
            <product> <value> 0.19 </value> <property>fcs/rudder-pos-rad</property> </product>
          </sum>
        </product>
      </function>
    </axis>

    <axis name="ROLL">
      <function name="aero/moment/Roll">
        <description>Rolling moment: C_ell_beta, C_ell_p, C_ell_r, C_ell_delta_a, C_ell_delta_r [2]</description>
        <product>
          <property>aero/qbar-area</property>
          <property>metrics/bw-ft</property>
          <sum>
            <product> <value> -0.13 </value> <property>aero/beta-rad</property> </product>
            <product> <value> -0.51 </value> <ifthen> <lt> <property>velocities/vt-fps</property> <value> 16.4 </value> </lt> <value> 0 </value> <property>aero/bi2vel</property> </ifthen> <property>velocities/p-aero-rad_sec</property> </product>
            <product> <value> 0.25 </value> <ifthen> <lt> <property>velocities/vt-fps</property> <value> 16.4 </value> </lt> <value> 0 </value> <property>aero/bi2vel</property> </ifthen> <property>velocities/r-aero-rad_sec</property> </product>
            <product> <value> 0.17 </value> <property>fcs/left-aileron-pos-rad</property> </product>
            <product> <value> 0.0024 </value> <property>fcs/rudder-pos-rad</property> </product>
          </sum>
        </product>
      </function>
    </axis>

    <axis name="PITCH">
      <function name="aero/moment/Pitch">
        <description>Pitching moment: C_m_0, C_m_alpha, C_m_q, C_m_delta_e [2]</description>
        <product>
          <property>aero/qbar-area</property>
          <property>metrics/cbarw-ft</property>
          <sum>
            <value> 0.0135 </value>
            <product> <value> -2.74 </value> <property>aero/alpha-rad</property> </product>
            <product> <value> -38.21 </value> <ifthen> <lt> <property>velocities/vt-fps</property> <value> 16.4 </value> </lt> <value> 0 </value> <property>aero/ci2vel</property> </ifthen> <property>velocities/q-aero-rad_sec</property> </product>
            <product> <value> -0.99 </value> <property>fcs/elevator-pos-rad</property> </product>
          </sum>
        </product>
      </function>
    </axis>

    <axis name="YAW">
      <function name="aero/moment/Yaw">
        <description>Yawing moment: C_n_beta, C_n_p, C_n_r, C_n_delta_a, C_n_delta_r [2]</description>
        <product>
          <property>aero/qbar-area</property>
          <property>metrics/bw-ft</property>
          <sum>
            <product> <value> 0.073 </value> <property>aero/beta-rad</property> </product>
            <product> <value> -0.069 </value> <ifthen> <lt> <property>velocities/vt-fps</property> <value> 16.4 </value> </lt> <value> 0 </value> <property>aero/bi2vel</property> </ifthen> <property>velocities/p-aero-rad_sec</property> </product>
            <product> <value> -0.095 </value> <ifthen> <lt> <property>velocities/vt-fps</property> <value> 16.4 </value> </lt> <value> 0 </value> <property>aero/bi2vel</property> </ifthen> <property>velocities/r-aero-rad_sec</property> </product>
            <product> <value> -0.011 </value> <property>fcs/left-aileron-pos-rad</property> </product>
            <product> <value> -0.069 </value> <property>fcs/rudder-pos-rad</property> </product>
          </sum>
        </product>
      </function>
    </axis>
  </aerodynamics>
</fdm_config>
