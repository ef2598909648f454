<!-- (a0) A bare DC motor: rotor on a hinge, gear 1, no load. Used to check eqs 11-17. -->
<mujoco model="dc_motor">
  <include file="motors.xml"/>
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 0"/>
  <worldbody>
    <body name="rotor">
      <joint name="motor" type="hinge" axis="0 0 1"/>
      <!-- negligible shaft body: the rotor inertia is the actuator armature -->
      <inertial pos="0 0 0" mass="1e-6" diaginertia="1e-12 1e-12 1e-12"/>
    </body>
  </worldbody>
  <actuator>
    <dcmotor name="motor" class="re25" joint="motor" gear="1"/>
  </actuator>
  <sensor>
    <actuatorpos name="motor_encoder" actuator="motor"/>
  </sensor>
</mujoco>
