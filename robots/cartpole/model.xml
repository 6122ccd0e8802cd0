<!--
  Cart-pole with the physical constants of gymnasium's CartPole (Barto, Sutton & Anderson 1983;
  gymnasium/envs/classic_control/cartpole.py). Sources of every number: README.md beside this file.
  This file is the only place these constants live: MuJoCo simulates it and Pinocchio reads it.
-->
<mujoco model="cartpole">
  <compiler angle="radian" autolimits="true"/>
  <!-- Semi-implicit Euler at 10 ms, two substeps per 20 ms control period (frame skip in task.py). -->
  <option timestep="0.01" integrator="Euler" gravity="0 0 -9.8">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <body name="cart">
      <joint name="slider" type="slide" axis="1 0 0"/>
      <inertial pos="0 0 0" mass="1.0" diaginertia="0.01 0.01 0.01"/>
      <geom name="cart" type="box" size="0.2 0.15 0.1" contype="0" conaffinity="0" mass="0"/>
      <body name="pole">
        <!-- theta > 0 when the pole leans towards +x, as in gymnasium. -->
        <joint name="hinge" type="hinge" axis="0 1 0"/>
        <!-- Uniform rod: length 2 * 0.5 m, mass 0.1 kg, I_com = m (2l)^2 / 12. -->
        <inertial pos="0 0 0.5" mass="0.1" diaginertia="0.00833333333333 0.00833333333333 1e-6"/>
        <geom name="pole" type="capsule" fromto="0 0 0 0 0 1.0" size="0.02" contype="0" conaffinity="0" mass="0"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <!-- A unit control is the gymnasium force magnitude, 10 N, on the cart. -->
    <motor name="push" joint="slider" gear="10" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
