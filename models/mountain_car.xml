<!-- The track of the mountain car, Wang, Li & Lin (2013), Example 2, Eq. (12).
     Eq. (12)'s hill term -0.0025 cos(3x) is exactly a pendulum: read x as arc length along
     a circle of radius R = 1/3 and take the hinge angle from the bottom phi = 3x + pi/2;
     then R phi'' = -g sin(phi) = -g cos(3x). Units are the paper's: one step is one time
     unit (timestep 1), gravity 0.0025. The car is a 1-unit point mass on an arm of length
     R (inertia about its centre 1e-15, MuJoCo's floor, 1e-14 of m R^2). The engine is a
     motor torque 0.001 F m R: gear = 0.001/3. MuJoCo's Euler integrator (semi-implicit:
     velocity, then position with the new velocity) has Eq. (12)'s order. The valley
     bottom x = -pi/6 is phi = 0; the left wall x = -1.2 is phi = -2.0292 (-116 degrees), the
     goal x = 0.5 is phi = 3.0708 (176 degrees): the track is 292 degrees of the circle. -->
<mujoco model="mountain_car">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="1" integrator="Euler" gravity="0 0 -0.0025">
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
    <light name="key" pos="0 -2 2" dir="0 1 -1"/>
    <camera name="front" pos="0 -1.4 0.03" xyaxes="1 0 0 0 0 1"/>
    <!-- The drawn track: 24 chords of the circle of radius 1/3 around the hinge, at
         phi = 3x + pi/2 for x = -1.2 + k 1.7/24, k = 0..24 (point (R sin phi, 0, -R cos phi)),
         from the left wall x = -1.2 (phi = -2.0292) to the goal x = 0.5 (phi = 3.0708). -->
    <geom name="track_00" type="capsule" fromto="-0.298919 0 0.147507 -0.323306 0 0.081145" size="0.006" rgba="0.35 0.25 0.15 1"/>
    <geom name="track_01" type="capsule" fromto="-0.323306 0 0.081145 -0.333147 0 0.011134" size="0.006" rgba="0.35 0.25 0.15 1"/>
    <geom name="track_02" type="capsule" fromto="-0.333147 0 0.011134 -0.328002 0 -0.059379" size="0.006" rgba="0.35 0.25 0.15 1"/>
    <geom name="track_03" type="capsule" fromto="-0.328002 0 -0.059379 -0.308101 0 -0.127220" size="0.006" rgba="0.35 0.25 0.15 1"/>
    <geom name="track_04" type="capsule" fromto="-0.308101 0 -0.127220 -0.274339 0 -0.189339" size="0.006" rgba="0.35 0.25 0.15 1"/>
    <geom name="track_05" type="capsule" fromto="-0.274339 0 -0.189339 -0.228236 0 -0.242939" size="0.006" rgba="0.35 0.25 0.15 1"/>
    <geom name="track_06" type="capsule" fromto="-0.228236 0 -0.242939 -0.171866 0 -0.285611" size="0.006" rgba="0.35 0.25 0.15 1"/>
    <geom name="track_07" type="capsule" fromto="-0.171866 0 -0.285611 -0.107763 0 -0.315433" size="0.006" rgba="0.35 0.25 0.15 1"/>
    <geom name="track_08" type="capsule" fromto="-0.107763 0 -0.315433 -0.038813 0 -0.331066" size="0.006" rgba="0.35 0.25 0.15 1"/>
    <geom name="track_09" type="capsule" fromto="-0.038813 0 -0.331066 0.031883 0 -0.331805" size="0.006" rgba="0.35 0.25 0.15 1"/>
    <geom name="track_10" type="capsule" fromto="0.031883 0 -0.331805 0.101145 0 -0.317617" size="0.006" rgba="0.35 0.25 0.15 1"/>
    <geom name="track_11" type="capsule" fromto="0.101145 0 -0.317617 0.165857 0 -0.289141" size="0.006" rgba="0.35 0.25 0.15 1"/>
    <geom name="track_12" type="capsule" fromto="0.165857 0 -0.289141 0.223107 0 -0.247657" size="0.006" rgba="0.35 0.25 0.15 1"/>
    <geom name="track_13" type="capsule" fromto="0.223107 0 -0.247657 0.270321 0 -0.195032" size="0.006" rgba="0.35 0.25 0.15 1"/>
    <geom name="track_14" type="capsule" fromto="0.270321 0 -0.195032 0.305374 0 -0.133634" size="0.006" rgba="0.35 0.25 0.15 1"/>
    <geom name="track_15" type="capsule" fromto="0.305374 0 -0.133634 0.326689 0 -0.066223" size="0.006" rgba="0.35 0.25 0.15 1"/>
    <geom name="track_16" type="capsule" fromto="0.326689 0 -0.066223 0.333307 0 0.004167" size="0.006" rgba="0.35 0.25 0.15 1"/>
    <geom name="track_17" type="capsule" fromto="0.333307 0 0.004167 0.324931 0 0.074369" size="0.006" rgba="0.35 0.25 0.15 1"/>
    <geom name="track_18" type="capsule" fromto="0.324931 0 0.074369 0.301938 0 0.141225" size="0.006" rgba="0.35 0.25 0.15 1"/>
    <geom name="track_19" type="capsule" fromto="0.301938 0 0.141225 0.265361 0 0.201729" size="0.006" rgba="0.35 0.25 0.15 1"/>
    <geom name="track_20" type="capsule" fromto="0.265361 0 0.201729 0.216847 0 0.253157" size="0.006" rgba="0.35 0.25 0.15 1"/>
    <geom name="track_21" type="capsule" fromto="0.216847 0 0.253157 0.158577 0 0.293197" size="0.006" rgba="0.35 0.25 0.15 1"/>
    <geom name="track_22" type="capsule" fromto="0.158577 0 0.293197 0.093174 0 0.320046" size="0.006" rgba="0.35 0.25 0.15 1"/>
    <geom name="track_23" type="capsule" fromto="0.093174 0 0.320046 0.023579 0 0.332498" size="0.006" rgba="0.35 0.25 0.15 1"/>
    <geom name="wall_left" type="box" pos="-0.298919 0 0.147507" size="0.012 0.03 0.012" euler="0 2.029204 0" rgba="0.6 0.1 0.1 1"/>
    <geom name="flag_pole" type="capsule" fromto="0.023579 0 0.332498 0.023579 0 0.432498" size="0.003" rgba="0.3 0.3 0.3 1"/>
    <geom name="flag" type="box" pos="0.053579 0 0.412498" size="0.03 0.002 0.02" rgba="0.9 0.8 0.1 1"/>
    <body name="arm" pos="0 0 0">
      <!-- axis -y: phi grows as the car climbs toward +x on the right. -->
      <joint name="hinge" type="hinge" axis="0 -1 0"/>
      <inertial pos="0 0 -0.3333333333333333" mass="1" diaginertia="1e-15 1e-15 1e-15"/>
      <geom name="car" type="box" pos="0 0 -0.3333333333333333" size="0.025 0.02 0.012" rgba="0.2 0.4 0.8 1"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="engine" joint="hinge" gear="0.0003333333333333333"/>
  </actuator>
</mujoco>
