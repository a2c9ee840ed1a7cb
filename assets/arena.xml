<!-- The arena scene: ground with a 5 m grid, a low boundary curb, lights, sky, an overview camera.
     Rigs (assets/rig.xml) and targets are attached by amot_mj.sim.arena.build_arena.
     Only builtin textures, so a compiled scene is self-contained XML. Units: metres, radians. -->
<mujoco model="arena">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" integrator="implicitfast" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>
  <statistic extent="100" center="50 50 20"/>
  <visual>
    <map znear="0.001" zfar="10"/>
    <quality shadowsize="0" offsamples="0"/>
    <global offwidth="1920" offheight="1080" azimuth="-120" elevation="-35"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0 0 0"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.30 0.36 0.40" rgb2="0.24 0.30 0.34"
             width="256" height="256" mark="edge" markrgb="0.75 0.78 0.80"/>
    <material name="grid" texture="grid" texrepeat="10 10" reflectance="0"/>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.68 0.85" rgb2="0.95 0.95 0.98"
             width="64" height="64"/>
    <material name="curb" rgba="0.85 0.75 0.35 1"/>
    <material name="target" rgba="0.9 0.9 0.9 1"/>
  </asset>
  <default>
    <default class="curb">
      <geom type="box" material="curb" contype="0" conaffinity="0" group="0"/>
    </default>
    <default class="target">
      <geom type="capsule" material="target" contype="0" conaffinity="0" group="2" mass="1"/>
    </default>
  </default>
  <worldbody>
    <light name="sun" directional="true" pos="50 50 200" dir="-0.3 -0.2 -1" diffuse="0.6 0.6 0.6"
           castshadow="false"/>
    <geom name="floor" type="plane" size="50 50 0.1" pos="50 50 0" material="grid" contype="0"
          conaffinity="0"/>
    <geom name="curb_s" class="curb" pos="50 -0.25 0.25" size="50.5 0.25 0.25"/>
    <geom name="curb_n" class="curb" pos="50 100.25 0.25" size="50.5 0.25 0.25"/>
    <geom name="curb_w" class="curb" pos="-0.25 50 0.25" size="0.25 50.5 0.25"/>
    <geom name="curb_e" class="curb" pos="100.25 50 0.25" size="0.25 50.5 0.25"/>
  </worldbody>
</mujoco>
