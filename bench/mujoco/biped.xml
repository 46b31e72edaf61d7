<mujoco model="biomim_biped">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.0025" gravity="0 -9.81 0" integrator="implicitfast"/>
  <default>
    <geom friction="0.9 0.005 0.0001" condim="3" contype="2" conaffinity="1"/>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 1" zaxis="-0.0 1.0 0.0" friction="0.9 0.005 0.0001" contype="1" conaffinity="1"/>
    <body name="pelvis" pos="0.0 0.9775 0.0">
      <freejoint name="root"/>
      <geom name="pelvis" type="box" size="0.08 0.05 0.167125" mass="4.819"/>
      <body name="waist_1" pos="0.0 0.05 0.0">
        <joint name="waist_tilt" type="hinge" axis="0 0 1" range="-0.5235987755982988 0.5235987755982988" limited="true"/>
        <inertial pos="0 0 0" mass="3.0" diaginertia="0.05 0.05 0.05"/>
        <geom name="waist_1" type="box" size="0.03 0.03 0.03" mass="3.0"/>
        <body name="waist_2" pos="0 0 0">
          <joint name="waist_obliquity" type="hinge" axis="1 0 0" range="-0.3490658503988659 0.3490658503988659" limited="true"/>
          <inertial pos="0 0 0" mass="3.0" diaginertia="0.05 0.05 0.05"/>
          <geom name="waist_2" type="box" size="0.03 0.03 0.03" mass="3.0"/>
          <body name="upper_body" pos="0 0 0">
            <joint name="waist_rotation" type="hinge" axis="0 1 0" range="-0.5235987755982988 0.5235987755982988" limited="true"/>
            <geom name="upper_body" type="box" pos="0.0 0.25 0.0" size="0.1 0.25 0.15" mass="28.376999999999995"/>
          </body>
        </body>
      </body>
      <body name="hip_yaw_r" pos="0.0 -0.05 -0.167125">
        <joint name="hip_rot_r" type="hinge" axis="0.0 1.0 0.0" range="-0.6981317007977318 0.6981317007977318" limited="true"/>
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.05 0.05 0.05"/>
        <geom name="hip_yaw_r" type="box" size="0.03 0.03 0.03" mass="0.5" contype="0" conaffinity="0"/>
      <body name="hip_r" pos="0 0 0">
        <joint name="hip_abd_r" type="hinge" axis="1.0 0.0 0.0" range="-0.5235987755982988 0.7853981633974483" limited="true"/>
        <inertial pos="0 0 0" mass="1.0" diaginertia="0.05 0.05 0.05"/>
        <geom name="hip_r" type="box" size="0.03 0.03 0.03" mass="1.0" contype="0" conaffinity="0"/>
      <body name="thigh_r" pos="0 0 0">
        <joint name="hip_r" type="hinge" axis="0 0 1" range="-0.5235987755982988 2.0943951023931953" limited="true"/>
        <geom name="thigh_r" type="capsule" fromto="0.0 -0.06 0.0 0.0 -0.36874999999999997 0.0" size="0.06" mass="9.912"/>
        <body name="shank_r" pos="0.0 -0.42874999999999996 0.0">
          <joint name="knee_r" type="hinge" axis="0 0 -1" range="0.0 2.443460952792061" limited="true"/>
          <geom name="shank_r" type="capsule" fromto="0.0 -0.045 0.0 0.0 -0.3855 0.0" size="0.045" mass="3.0309999999999997"/>
          <body name="foot_r" pos="0.0 -0.4305 0.0">
            <joint name="ankle_r" type="hinge" axis="0 0 1" range="-0.8726646259971648 0.5235987755982988" limited="true"/>
            <geom name="heel_r" type="box" pos="-0.023250000000000003 -0.034125 0.0" size="0.043250000000000004 0.034125 0.05" mass="0.31185526315789475"/>
            <geom name="toe_r" type="box" pos="0.10975 -0.034125 0.0" size="0.08975 0.034125 0.05" mass="0.6471447368421053"/>
          </body>
        </body>
      </body>
      </body>
      </body>
      <body name="hip_yaw_l" pos="0.0 -0.05 0.167125">
        <joint name="hip_rot_l" type="hinge" axis="0.0 -1.0 0.0" range="-0.6981317007977318 0.6981317007977318" limited="true"/>
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.05 0.05 0.05"/>
        <geom name="hip_yaw_l" type="box" size="0.03 0.03 0.03" mass="0.5" contype="0" conaffinity="0"/>
      <body name="hip_l" pos="0 0 0">
        <joint name="hip_abd_l" type="hinge" axis="-1.0 0.0 0.0" range="-0.5235987755982988 0.7853981633974483" limited="true"/>
        <inertial pos="0 0 0" mass="1.0" diaginertia="0.05 0.05 0.05"/>
        <geom name="hip_l" type="box" size="0.03 0.03 0.03" mass="1.0" contype="0" conaffinity="0"/>
      <body name="thigh_l" pos="0 0 0">
        <joint name="hip_l" type="hinge" axis="0 0 1" range="-0.5235987755982988 2.0943951023931953" limited="true"/>
        <geom name="thigh_l" type="capsule" fromto="0.0 -0.06 0.0 0.0 -0.36874999999999997 0.0" size="0.06" mass="9.912"/>
        <body name="shank_l" pos="0.0 -0.42874999999999996 0.0">
          <joint name="knee_l" type="hinge" axis="0 0 -1" range="0.0 2.443460952792061" limited="true"/>
          <geom name="shank_l" type="capsule" fromto="0.0 -0.045 0.0 0.0 -0.3855 0.0" size="0.045" mass="3.0309999999999997"/>
          <body name="foot_l" pos="0.0 -0.4305 0.0">
            <joint name="ankle_l" type="hinge" axis="0 0 1" range="-0.8726646259971648 0.5235987755982988" limited="true"/>
            <geom name="heel_l" type="box" pos="-0.023250000000000003 -0.034125 0.0" size="0.043250000000000004 0.034125 0.05" mass="0.31185526315789475"/>
            <geom name="toe_l" type="box" pos="0.10975 -0.034125 0.0" size="0.08975 0.034125 0.05" mass="0.6471447368421053"/>
          </body>
        </body>
      </body>
      </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <general name="hip_r" joint="hip_r" gear="1" gaintype="fixed" biastype="affine" gainprm="800.0" biasprm="0 -800.0 -40.0" ctrlrange="-0.5235987755982988 2.0943951023931953" ctrllimited="true" forcerange="-200.0 200.0" forcelimited="true"/>
    <general name="knee_r" joint="knee_r" gear="1" gaintype="fixed" biastype="affine" gainprm="800.0" biasprm="0 -800.0 -40.0" ctrlrange="0.0 2.443460952792061" ctrllimited="true" forcerange="-200.0 200.0" forcelimited="true"/>
    <general name="ankle_r" joint="ankle_r" gear="1" gaintype="fixed" biastype="affine" gainprm="1000.0" biasprm="0 -1000.0 -50.0" ctrlrange="-0.8726646259971648 0.5235987755982988" ctrllimited="true" forcerange="-250.0 250.0" forcelimited="true"/>
    <general name="hip_l" joint="hip_l" gear="1" gaintype="fixed" biastype="affine" gainprm="800.0" biasprm="0 -800.0 -40.0" ctrlrange="-0.5235987755982988 2.0943951023931953" ctrllimited="true" forcerange="-200.0 200.0" forcelimited="true"/>
    <general name="knee_l" joint="knee_l" gear="1" gaintype="fixed" biastype="affine" gainprm="800.0" biasprm="0 -800.0 -40.0" ctrlrange="0.0 2.443460952792061" ctrllimited="true" forcerange="-200.0 200.0" forcelimited="true"/>
    <general name="ankle_l" joint="ankle_l" gear="1" gaintype="fixed" biastype="affine" gainprm="1000.0" biasprm="0 -1000.0 -50.0" ctrlrange="-0.8726646259971648 0.5235987755982988" ctrllimited="true" forcerange="-250.0 250.0" forcelimited="true"/>
    <general name="waist_tilt" joint="waist_tilt" gear="1" gaintype="fixed" biastype="affine" gainprm="1200.0" biasprm="0 -1200.0 -200.0" ctrlrange="-0.5235987755982988 0.5235987755982988" ctrllimited="true" forcerange="-300.0 300.0" forcelimited="true"/>
    <general name="waist_obliquity" joint="waist_obliquity" gear="1" gaintype="fixed" biastype="affine" gainprm="1200.0" biasprm="0 -1200.0 -200.0" ctrlrange="-0.3490658503988659 0.3490658503988659" ctrllimited="true" forcerange="-300.0 300.0" forcelimited="true"/>
    <general name="waist_rotation" joint="waist_rotation" gear="1" gaintype="fixed" biastype="affine" gainprm="1200.0" biasprm="0 -1200.0 -200.0" ctrlrange="-0.5235987755982988 0.5235987755982988" ctrllimited="true" forcerange="-300.0 300.0" forcelimited="true"/>
    <general name="hip_abd_r" joint="hip_abd_r" gear="1" gaintype="fixed" biastype="affine" gainprm="800.0" biasprm="0 -800.0 -40.0" ctrlrange="-0.5235987755982988 0.7853981633974483" ctrllimited="true" forcerange="-200.0 200.0" forcelimited="true"/>
    <general name="hip_abd_l" joint="hip_abd_l" gear="1" gaintype="fixed" biastype="affine" gainprm="800.0" biasprm="0 -800.0 -40.0" ctrlrange="-0.5235987755982988 0.7853981633974483" ctrllimited="true" forcerange="-200.0 200.0" forcelimited="true"/>
    <general name="hip_rot_r" joint="hip_rot_r" gear="1" gaintype="fixed" biastype="affine" gainprm="3000.0" biasprm="0 -3000.0 -150.0" ctrlrange="-0.6981317007977318 0.6981317007977318" ctrllimited="true" forcerange="-300.0 300.0" forcelimited="true"/>
    <general name="hip_rot_l" joint="hip_rot_l" gear="1" gaintype="fixed" biastype="affine" gainprm="3000.0" biasprm="0 -3000.0 -150.0" ctrlrange="-0.6981317007977318 0.6981317007977318" ctrllimited="true" forcerange="-300.0 300.0" forcelimited="true"/>
  </actuator>
</mujoco>
