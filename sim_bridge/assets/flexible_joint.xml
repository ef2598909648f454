<!-- (b) The flexible joint of eqs 39-40: the motor rotor (its inertia J_m r^2 reflected to the
     link side as actuator armature) and the link J_l are separate hinges joined by a torsional
     spring k (a fixed tendon theta_l - theta_m/r with stiffness k). Backlash is a dead band of
     the spring (tendon springlength "-b/2 b/2"). Horizontal: no gravity. -->
<mujoco model="flexible_joint">
  <include file="motors.xml"/>
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 0"/>
  <worldbody>
    <!-- one fixed base holds both trees, so Pinocchio's MJCF parser builds both joints -->
    <body name="base">
      <body name="rotor">
        <joint name="joint1_motor" type="hinge" axis="0 0 1"/>
        <inertial pos="0 0 0" mass="1e-3" diaginertia="1e-9 1e-9 1e-9"/>
      </body>
      <body name="link1">
        <joint name="joint1" type="hinge" axis="0 0 1" damping="0.001"/>
        <inertial pos="0.1 0 0" mass="0.5" diaginertia="1e-5 0.0016667 0.0016667"/>
        <geom type="capsule" fromto="0 0 0 0.2 0 0" size="0.01" mass="0" contype="0"
              conaffinity="0"/>
      </body>
    </body>
  </worldbody>
  <tendon>
    <fixed name="joint1_spring" stiffness="5000" damping="0" springlength="0 0">
      <joint joint="joint1" coef="1"/>
      <joint joint="joint1_motor" coef="-1"/>
    </fixed>
  </tendon>
  <actuator>
    <dcmotor name="joint1" class="re25" joint="joint1_motor"/>
  </actuator>
  <sensor>
    <actuatorpos name="joint1_encoder" actuator="joint1"/>
    <jointpos name="joint1_load_encoder" joint="joint1"/>
  </sensor>
</mujoco>
