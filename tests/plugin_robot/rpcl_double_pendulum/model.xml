<!--
  Double pendulum on two hinges about y, both driven by torque motors, upright at q = 0.
  Two uniform rods of 0.5 m and 0.5 kg (I_com = m L^2 / 12 = 0.0104167 kg m^2), joint damping
  0.01 N m s/rad; numbers chosen for this test robot, not taken from a real machine.
-->
<mujoco model="double_pendulum">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" integrator="Euler" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>
  <default>
    <joint damping="0.01"/>
    <geom contype="0" conaffinity="0" mass="0" type="capsule" size="0.02"/>
  </default>
  <worldbody>
    <body name="upper">
      <joint name="shoulder" type="hinge" axis="0 1 0"/>
      <inertial pos="0 0 0.25" mass="0.5" diaginertia="0.0104167 0.0104167 1e-5"/>
      <geom name="upper" fromto="0 0 0 0 0 0.5" rgba="0.8 0.3 0.2 1"/>
      <body name="lower" pos="0 0 0.5">
        <joint name="elbow" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 0.25" mass="0.5" diaginertia="0.0104167 0.0104167 1e-5"/>
        <geom name="lower" fromto="0 0 0 0 0 0.5" rgba="0.2 0.4 0.8 1"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="shoulder_motor" joint="shoulder" gear="5" ctrlrange="-1 1"/>
    <motor name="elbow_motor" joint="elbow" gear="2" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
