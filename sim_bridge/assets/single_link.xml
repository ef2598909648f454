<!-- (a) One motor-driven link (0.5 kg, 0.2 m: J_l = 6.7e-3 kg.m^2) in a vertical x-z plane.
     Gravity is on in the file; the plant turns it off when the scenario says gravity: false. -->
<mujoco model="single_link">
  <include file="motors.xml"/>
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81"/>
  <worldbody>
    <body name="link1">
      <joint name="joint1" type="hinge" axis="0 -1 0" damping="0.001"/>
      <!-- uniform rod along +x: m l^2 / 3 about the joint -->
      <inertial pos="0.1 0 0" mass="0.5" diaginertia="1e-5 0.0016667 0.0016667"/>
      <geom type="capsule" fromto="0 0 0 0.2 0 0" size="0.01" mass="0" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    <dcmotor name="joint1" class="re25" joint="joint1"/>
  </actuator>
  <sensor>
    <actuatorpos name="joint1_encoder" actuator="joint1"/>
  </sensor>
</mujoco>
