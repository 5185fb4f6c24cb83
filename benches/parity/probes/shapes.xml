<mujoco model="probe">
  <compiler angle="radian" inertiafromgeom="true"/>
  <worldbody>
    <body name="a" pos="0 0 1">
      <joint name="ja" type="hinge" axis="0 1 0" pos="0 0 0"/>
      <geom name="capft" type="capsule" fromto="0 0 0 0.3 0 0.4" size="0.05"/>
      <body name="b" pos="0 0 -1">
        <joint name="jb" type="hinge" axis="0 1 0" pos="0 0 0"/>
        <geom name="cappos" type="capsule" pos="0.1 0 0" axisangle="0 1 0 0.7" size="0.05 0.2"/>
        <body name="c" pos="0 0 -1">
          <joint name="jc" type="hinge" axis="0 1 0" pos="0 0 0"/>
          <geom name="box" type="box" pos="0 0 0" axisangle="0 1 0 0.5" size="0.1 0.2 0.3"/>
          <body name="d" pos="0 0 -1">
            <joint name="jd" type="hinge" axis="0 1 0" pos="0 0 0"/>
            <geom name="sph" type="sphere" pos="0 0 0" size="0.1"/>
            <body name="e" pos="0 0 -1">
              <joint name="je" type="hinge" axis="0 1 0" pos="0 0 0"/>
              <geom name="cylft" type="cylinder" fromto="0 0 0 0.3 0 0.4" size="0.05"/>
              <body name="f" pos="0 0 -1">
                <joint name="jf" type="hinge" axis="0 1 0" pos="0 0 0"/>
                <geom name="cylpos" type="cylinder" pos="0 0 0" axisangle="0 1 0 0.7" size="0.05 0.2"/>
                <body name="g" pos="0 0 -1">
                  <joint name="jg" type="hinge" axis="0 1 0" pos="0 0 0"/>
                  <geom name="two1" type="capsule" fromto="0 0 0 0 0 0.4" size="0.05"/>
                  <geom name="two2" type="sphere" pos="0.3 0 0" size="0.08"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
