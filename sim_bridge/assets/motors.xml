<!-- Shared DC-motor classes (CHECKLIST section 3: Maxon RE 25, 12 V). Included by every robot. -->
<mujoco>
  <default>
    <default class="re25">
      <!-- R [ohm]; Kt Ke [N.m/A, V.s/rad]; L [H]; rotor inertia J_m [kg.m^2]; V_max [V] -->
      <dcmotor resistance="2.18" motorconst="0.0234 0.02346" inductance="0.000238 0"
               armature="1.03e-6" ctrlrange="-12 12" gear="100"/>
    </default>
  </default>
</mujoco>
