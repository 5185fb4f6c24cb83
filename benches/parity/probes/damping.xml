<mujoco model="probe">
  <compiler angle="radian" inertiafromgeom="true"/>
  <default><geom density="500"/></default>
  <worldbody>
    <body name="a" pos="0 0 1">
      <joint name="ja" type="hinge" axis="0 1 0" pos="0 0 0" damping="3" armature="2"/>
      <geom name="c1" type="capsule" fromto="0 0 0 0 0 0.4" size="0.05"/>
    </body>
  </worldbody>
</mujoco>
