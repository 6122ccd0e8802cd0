<!--
  The Crazyflie's world: the drone (model.xml, every physical constant) over a floor, with a
  light. The floor is placed so that the feet touch it when the body origin is at z = 0: a
  drone standing on the floor has state position (x, y, 0), as the paper's start
  (-1.2, 0.2, 0) m. Its contact parameters are the defaults of model.xml.
-->
<mujoco model="crazyflie scene">
  <include file="model.xml"/>
  <worldbody>
    <!-- Foot bottoms are 0.015 m below the centre of mass (0.013 + foot radius 0.002). -->
    <geom name="floor" type="plane" pos="0 0 -0.015" size="4 4 0.1" contype="1" conaffinity="1"
          rgba="0.6 0.6 0.6 1"/>
    <light name="top" pos="0 0 3" dir="0 0 -1" directional="true"/>
  </worldbody>
</mujoco>
