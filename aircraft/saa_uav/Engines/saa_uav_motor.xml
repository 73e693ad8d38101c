<?xml version="1.0"?>
<!--
  Thrust carrier for saa_uav: an electric "engine" with a direct thruster, so
  that JSBSim's thrust equals this engine's power input and the throttle
  position is the thrust as a fraction of 200 N.

  Why not a motor + propeller pair (e.g. JSBSim's Zenoah_G-26A + APC_18x8E)?
  JSBSim integrates propeller RPM explicitly, and its trim marches the engines
  to steady state with 0.5 s steps (FGPropulsion::GetSteadyState): an 18-inch
  propeller's inertia (1.3e-3 kg m^2) makes that iteration diverge, and from
  rest FGElectric's torque P/omega produces NaNs. The thrust is instead computed
  algebraically in the aircraft's throttle channel (saa_uav.xml) from a
  brushless motor model and the APC 18x8E data, which converges in trim and at
  any step size.

  Power: 200 N = 44.9618 lbf; thrust_lbf = P_W / 745.7 * 550 * throttle_pos.
-->
<electric_engine name="saa_uav_motor">
  <power unit="WATTS"> 60.9603 </power>
</electric_engine>
