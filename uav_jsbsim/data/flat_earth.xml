<?xml version="1.0"?>
<!--
  "As flat as JSBSim allows": a non-rotating spherical planet with a very large
  radius and point-mass gravity. GM is chosen so that surface gravity equals
  standard gravity g0 = 9.80665 m/s^2 (GM = g0 R^2). At R = 1e9 m the gravity
  direction tilts by 5e-6 rad over 5 km, the curvature drop is 1.3 cm over 5 km
  and gravity changes by 2e-6 per km of altitude: below what a 20 s
  cross-validation can see. The Python twin reads R and GM from this file.
  Values are in FT because JSBSim's M->FT factor is rounded (5 ft at 1e9 m).
-->
<planet name="uav_jsbsim_flat">
  <semimajor_axis unit="FT"> 3280839895.013123 </semimajor_axis>  <!-- 1e9 m -->
  <semiminor_axis unit="FT"> 3280839895.013123 </semiminor_axis>
  <rotation_rate unit="RAD/SEC"> 0.0 </rotation_rate>
  <GM unit="FT3/SEC2"> 3.46318576404286e+20 </GM>  <!-- 9.80665e18 m^3/s^2 -->
  <J2> 0.0 </J2>
</planet>
