<mujoco model="probe">
  <compiler angle="radian" inertiafromgeom="true"/>
  <worldbody>
    <body name="a" pos="0 0 1">
      <joint name="ja" type="hinge" axis="0 1 0" pos="0 0 0" stiffness="100" damping="0"/>
      <geom name="c1" type="capsule" fromto="0 0 0 0 0 0.4" size="0.05"/>
      <geom name="c2" type="capsule" fromto="0 0 0 0.4 0 0" size="0.05"/>
      <body name="b" pos="0.5 0 0">
        <joint name="jb" type="hinge" axis="0 1 0" pos="0 0 0"/>
        <geom name="s" type="sphere" pos="0.1 0 0" size="0.05"/>
        <inertial pos="0.3 0 0" mass="2" diaginertia="0.1 0.2 0.3"/>
      </body>
    </body>
  </worldbody>
</mujoco>
