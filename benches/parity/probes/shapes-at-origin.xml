<mujoco model="probe">
  <compiler angle="radian" inertiafromgeom="true"/>
  <worldbody>
    <body name="a" pos="0 0 1">
      <joint name="ja" type="hinge" axis="0 1 0" pos="0 0 0"/>
      <geom name="sphoff" type="sphere" pos="0.1 0 0.2" size="0.1"/>
      <body name="b" pos="0 0 -1">
        <joint name="jb" type="hinge" axis="0 1 0" pos="0 0 0"/>
        <geom name="boxo" type="box" pos="0 0 0" size="0.1 0.2 0.3"/>
        <body name="c" pos="0 0 -1">
          <joint name="jc" type="hinge" axis="0 1 0" pos="0 0 0"/>
          <geom name="cylo" type="cylinder" pos="0 0 0" size="0.05 0.2"/>
          <body name="d" pos="0 0 -1">
            <joint name="jd" type="hinge" axis="0 1 0" pos="0 0 0"/>
            <geom name="capo" type="capsule" pos="0 0 0" size="0.05 0.2"/>
            <body name="e" pos="0 0 -1">
              <joint name="je" type="hinge" axis="0 1 0" pos="0 0 0"/>
              <geom name="boxoff" type="box" pos="0.2 0 0.1" size="0.1 0.2 0.3"/>
              <body name="f" pos="0 0 -1">
                <joint name="jf" type="hinge" axis="0 1 0" pos="0 0 0"/>
                <geom name="capft2" type="capsule" fromto="0 0 0 0 0 0.4" size="0.05" density="500"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
