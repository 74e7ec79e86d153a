<!-- Cart-pole of Wang, Li & Lin (2013), Example 3, Eqs. (13)-(16).
     A cart on a frictionless slide joint (1.0 kg) and a pole on a hinge (0.1 kg, centre of
     mass 0.5 m above the pivot, inertia about its centre m l^2 / 3, so 4/3 m l^2 about the
     pivot). Masses and inertias are set by <inertial>, never from the geoms, which are drawn
     only (no contacts). With these, MuJoCo's accelerations equal Eqs. (14) and (16).
     The hinge angle is the paper's theta: 0 upright, positive tilting toward +x. -->
<mujoco model="cartpole">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="0.02" integrator="Euler" gravity="0 0 -9.8">
    <flag contact="disable"/>
  </option>
  <visual>
    <global offwidth="960" offheight="540"/>
  </visual>
  <default>
    <joint damping="0" armature="0" frictionloss="0"/>
    <geom contype="0" conaffinity="0"/>
  </default>
  <worldbody>
    <light name="key" pos="0 -3 5" dir="0 0.5 -1"/>
    <camera name="side" pos="0 -6 1.5" xyaxes="1 0 0 0 0.2 1"/>
    <geom name="floor" type="plane" size="5 2 0.1" pos="0 0 0" rgba="0.85 0.85 0.8 1"/>
    <geom name="rail" type="capsule" fromto="-2.4 0 1 2.4 0 1" size="0.02" rgba="0.4 0.4 0.4 1"/>
    <geom name="stop_left" type="box" pos="-2.45 0 1" size="0.03 0.1 0.12" rgba="0.7 0.1 0.1 1"/>
    <geom name="stop_right" type="box" pos="2.45 0 1" size="0.03 0.1 0.12" rgba="0.7 0.1 0.1 1"/>
    <body name="cart" pos="0 0 1">
      <joint name="slider" type="slide" axis="1 0 0"/>
      <inertial pos="0 0 0" mass="1.0" diaginertia="0.01 0.01 0.01"/>
      <geom name="cart" type="box" size="0.2 0.12 0.08" rgba="0.2 0.35 0.7 1"/>
      <body name="pole" pos="0 0 0">
        <joint name="hinge" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 0.5" mass="0.1" diaginertia="0.008333333333333333 0.008333333333333333 1e-6"/>
        <geom name="pole" type="capsule" fromto="0 0 0 0 0 1" size="0.025" rgba="0.85 0.55 0.15 1"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="force" joint="slider" gear="1"/>
  </actuator>
</mujoco>
