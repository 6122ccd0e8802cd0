<!--
  Crazyflie 2.x-class quadrotor, the robot alone (the floor is in scene.xml, which includes this
  file). Sources of every number: README.md beside this file. This file is the only place these
  constants live: MuJoCo simulates it (inside scene.xml), Pinocchio reads it, and the
  controllers take mass and inertia from Pinocchio and rotor geometry from the actuators.

  Frames: world z up, body x forward; the body origin is the centre of mass.
-->
<mujoco model="crazyflie">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>
  <!-- Semi-implicit Euler at 2 ms (500 Hz, the Crazyflie's attitude-loop rate); ten substeps per
       20 ms control period (frame_skip in task.py). Justification and error check: README.md. -->
  <option timestep="0.002" integrator="Euler" gravity="0 0 -9.81"/>
  <default>
    <geom contype="0" conaffinity="0" rgba="0.2 0.2 0.2 1"/>
    <default class="foot">
      <geom type="sphere" size="0.002" contype="1" conaffinity="1" condim="3" friction="1 0.005 0.0001"
            rgba="0.8 0.8 0.8 1"/>
    </default>
  </default>
  <worldbody>
    <body name="cf2" pos="0 0 0">
      <freejoint name="root"/>
      <!-- Mass and principal inertia: Bitcraze datasheet, Landry 2015 (MIT) system identification. -->
      <inertial pos="0 0 0" mass="0.027" diaginertia="2.3951e-5 2.3951e-5 3.2347e-5"/>
      <!-- Visual only (no mass, no contact): PCB and the two arms of the X frame. -->
      <geom name="pcb" type="box" size="0.016 0.016 0.002"/>
      <geom name="arm_a" type="capsule" fromto="-0.028 -0.028 0 0.028 0.028 0" size="0.002"/>
      <geom name="arm_b" type="capsule" fromto="-0.028 0.028 0 0.028 -0.028 0" size="0.002"/>
      <!-- Landing gear: a foot under each motor mount; the only geoms that touch the floor. -->
      <geom name="foot1" class="foot" pos="0.028 -0.028 -0.013"/>
      <geom name="foot2" class="foot" pos="-0.028 -0.028 -0.013"/>
      <geom name="foot3" class="foot" pos="-0.028 0.028 -0.013"/>
      <geom name="foot4" class="foot" pos="0.028 0.028 -0.013"/>
      <!-- Rotor hubs: arm 0.0397 m at 45 degrees, i.e. (+-0.028, +-0.028) m (gym-pybullet-drones
           cf2x). Numbered as the Crazyflie's M1..M4: front right, then clockwise seen from above. -->
      <site name="rotor1" pos="0.028 -0.028 0" size="0.0231" type="cylinder" rgba="1 0 0 0.3"/>
      <site name="rotor2" pos="-0.028 -0.028 0" size="0.0231" type="cylinder" rgba="0 0 1 0.3"/>
      <site name="rotor3" pos="-0.028 0.028 0" size="0.0231" type="cylinder" rgba="1 0 0 0.3"/>
      <site name="rotor4" pos="0.028 0.028 0" size="0.0231" type="cylinder" rgba="0 0 1 0.3"/>
    </body>
  </worldbody>
  <actuator>
    <!-- One thrust per rotor, control = thrust in N along body z. The gear's yaw component is the
         rotor's reaction torque per newton of thrust, km / kf = 7.94e-12 / 3.16e-10 = 0.025127 m;
         its sign is the rotor's spin: rotors 1 and 3 turn one way, 2 and 4 the other.
         ctrlrange: thrust-to-weight 2.25 -> 2.25 * 0.027 kg * 9.81 m/s^2 / 4 = 0.14898 N a rotor
         (0.5959 N in total). -->
    <motor name="m1" site="rotor1" gear="0 0 1 0 0 -0.025127" ctrlrange="0 0.14898"/>
    <motor name="m2" site="rotor2" gear="0 0 1 0 0 0.025127" ctrlrange="0 0.14898"/>
    <motor name="m3" site="rotor3" gear="0 0 1 0 0 -0.025127" ctrlrange="0 0.14898"/>
    <motor name="m4" site="rotor4" gear="0 0 1 0 0 0.025127" ctrlrange="0 0.14898"/>
  </actuator>
</mujoco>
