<!-- One pan-tilt camera unit. The frame of the attachment site is the home pose: +x looks at the
     arena centre (horizontally), +z is world up. `pan` turns about z (+ = counter-clockwise seen
     from above, i.e. left in the image); `tilt` is the elevation of the optical axis (+ = up,
     negative looks down). The camera sits on both hinge axes, so its position never moves.
     Joint ranges, actuator ctrlrange and fovy are set from the configuration by build_arena. -->
<mujoco model="rig">
  <compiler angle="radian" autolimits="true"/>
  <default>
    <default class="rig">
      <joint type="hinge" armature="0.01" damping="0" limited="true"/>
      <geom contype="0" conaffinity="0" group="1" mass="0.05"/>
      <position kp="500" dampratio="1" ctrllimited="true"/>
      <default class="pan">
        <joint axis="0 0 1"/>
      </default>
      <default class="tilt">
        <joint axis="0 -1 0"/>
      </default>
    </default>
  </default>
  <asset>
    <material name="housing" rgba="0.15 0.15 0.18 1"/>
    <material name="bracket" rgba="0.55 0.55 0.6 1"/>
  </asset>
  <worldbody>
    <body name="pan_link" childclass="rig">
      <joint name="pan" class="pan" range="-1.5708 1.5708"/>
      <geom name="post" type="cylinder" size="0.12 0.6" pos="0 0 0.9" material="bracket"/>
      <body name="tilt_link">
        <joint name="tilt" class="tilt" range="-1.4835 -0.2618"/>
        <geom name="housing" type="box" size="0.5 0.25 0.25" pos="-0.75 0 0" material="housing"/>
        <camera name="cam" xyaxes="0 -1 0 0 0 1" fovy="33.75"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="pan" joint="pan" class="rig" ctrlrange="-1.5708 1.5708"/>
    <position name="tilt" joint="tilt" class="rig" ctrlrange="-1.4835 -0.2618"/>
  </actuator>
</mujoco>
