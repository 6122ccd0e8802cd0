<!--
  ${cls}: an inverted pendulum on a hinge, driven by one torque motor, over a floor and lit.
  Every number here is a placeholder of the template: replace each one with the robot's own
  and say where it comes from in README.md. This file is the only place they live.
-->
<mujoco model="${name}">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.01" integrator="Euler" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>
  <visual>
    <headlight ambient="0.3 0.3 0.3" diffuse="0.6 0.6 0.6"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.2 0.3 0.4" rgb2="0.3 0.4 0.5" width="256" height="256"/>
    <material name="grid" texture="grid" texrepeat="4 4"/>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.6 0.8 1.0" rgb2="0.1 0.2 0.3" width="256" height="256"/>
  </asset>
  <worldbody>
    <!-- Without a floor, a light or a skybox a rendered frame is the robot on black. -->
    <light name="top" pos="0 -1 3" dir="0 0.3 -1"/>
    <geom name="floor" type="plane" pos="0 0 -0.1" size="2 2 0.1" material="grid" contype="0" conaffinity="0"/>
    <body name="pole">
      <joint name="hinge" type="hinge" axis="0 1 0" damping="0.01"/>
      <!-- A uniform rod of 1 m and 1 kg: I_com = m L^2 / 12. -->
      <inertial pos="0 0 0.5" mass="1.0" diaginertia="0.0833333 0.0833333 1e-6"/>
      <geom name="pole" type="capsule" fromto="0 0 0 0 0 1" size="0.03" mass="0" contype="0" conaffinity="0" rgba="0.8 0.3 0.2 1"/>
    </body>
  </worldbody>
  <!-- One actuator per action component: the task's ActionSpec has as many entries. -->
  <actuator>
    <motor name="torque" joint="hinge" gear="10" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
