<!--
  The paper's cell (IROS 2022, "Hardware Configuration"), drawn with primitive geoms because the
  official UR5e meshes cannot be downloaded on a closed network. Lengths in metres.

  UR5e: each body's frame IS a frame of the published standard DH table
    d1 0.1625, a2 -0.425, a3 -0.3922, d4 0.1333, d5 0.0997, d6 0.0996, alpha = (pi/2, 0, 0, pi/2, -pi/2, 0):
  joint i turns about the z axis of body i, and body i+1 sits at pos="a_i 0 d_i" quat=Rx(alpha_i) inside it.
  tests/test_sim_arm.py checks MuJoCo's forward kinematics of this file against the DH product.
  Limits (UR5e data sheet): +-360 deg every joint except the elbow (+-180 deg); 180 deg/s every joint.

  Geom groups (tsnvae_lite/sim/scene.py renders by group):
    0 bench, hub, arm, gripper body   1 gel pad   2 finger housings   3 the plug
  The gel camera sees only group 3, so it looks through its own pad and housing at the plug.

  The arm is kinematic (no contacts, no dynamics): every geom here has contype=conaffinity=0.
  Contact physics of the insertion lives in tsnvae_lite/sim/insertion.py, a focused model.
  Textures (wood bench, hub label) are generated in code, see scene.py.
-->
<mujoco model="tsnvae_lite_cell">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" gravity="0 0 0"/>
  <!-- extent fixes the depth range: znear = 3 mm (the gel camera is 20 mm from its gel), zfar = 3 m. -->
  <statistic extent="1" center="-0.45 -0.13 0.1"/>
  <visual>
    <!-- No shadow maps and no multisampling: each doubles a 64x64 frame's cost on a CPU renderer (llvmpipe);
         textures are still mip-mapped and filtered, which carries the sub-pixel detail. -->
    <quality shadowsize="0" offsamples="0" numslices="16" numstacks="8"/>
    <map znear="0.003" zfar="3"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.45 0.45 0.45" specular="0.05 0.05 0.05"/>
    <global offwidth="640" offheight="480"/>
  </visual>

  <default>
    <geom contype="0" conaffinity="0" group="0"/>
    <joint type="hinge" axis="0 0 1" range="-6.2832 6.2832" damping="0"/>
    <default class="ur_link"><geom rgba="0.78 0.79 0.80 1"/></default>
    <default class="ur_cap"><geom rgba="0.47 0.62 0.76 1"/></default>
    <default class="ur_ring"><geom rgba="0.15 0.15 0.16 1"/></default>
    <default class="gripper"><geom rgba="0.22 0.22 0.24 1"/></default>
    <default class="housing"><geom group="2" rgba="0.30 0.30 0.32 1"/></default>
    <default class="plug"><geom group="3"/></default>
  </default>

  <worldbody>
    <light name="sun" directional="true" pos="0 0 2" dir="0.2 0.3 -1" castshadow="false" diffuse="0.5 0.5 0.5"/>
    <!-- Viewpoints for the notebooks: the whole cell, and the hand over the hub. -->
    <camera name="overview" pos="-1.05 -0.95 0.75" xyaxes="0.74741 -0.66436 0 0.27602 0.31052 0.90961" fovy="45"/>
    <camera name="closeup" pos="-0.33 -0.30 0.13" xyaxes="0.81697 0.57668 0 -0.20694 0.29317 0.93340" fovy="40"/>

    <!-- Lab bench: plain top, a wooden board (generated grain) under the hub for visual detail. -->
    <geom name="bench" type="box" pos="-0.3 0 -0.02" size="0.6 0.5 0.02" rgba="0.55 0.56 0.58 1"/>
    <geom name="board" type="box" pos="-0.45 -0.13 0.0015" size="0.2 0.2 0.0015" material="wood"/>

    <!-- 7-port USB hub: ports 13.5 mm apart along X, openings 5.12 x 12.5 mm (USB-A receptacle). -->
    <body name="hub" pos="-0.45 -0.13 0.003">
      <geom name="hub_body" type="box" pos="0 0 0.0085" size="0.056 0.016 0.0085" material="hub_label"/>
      <!-- Port openings drawn 0.1 mm proud of the top; the centre one is the target. -->
      <geom name="port_-3" type="box" pos="-0.0405 0 0.0171" size="0.00256 0.00625 0.0001" rgba="0.02 0.02 0.02 1"/>
      <geom name="port_-2" type="box" pos="-0.027 0 0.0171" size="0.00256 0.00625 0.0001" rgba="0.02 0.02 0.02 1"/>
      <geom name="port_-1" type="box" pos="-0.0135 0 0.0171" size="0.00256 0.00625 0.0001" rgba="0.02 0.02 0.02 1"/>
      <geom name="port_0" type="box" pos="0 0 0.0171" size="0.00256 0.00625 0.0001" rgba="0.02 0.02 0.02 1"/>
      <geom name="port_1" type="box" pos="0.0135 0 0.0171" size="0.00256 0.00625 0.0001" rgba="0.02 0.02 0.02 1"/>
      <geom name="port_2" type="box" pos="0.027 0 0.0171" size="0.00256 0.00625 0.0001" rgba="0.02 0.02 0.02 1"/>
      <geom name="port_3" type="box" pos="0.0405 0 0.0171" size="0.00256 0.00625 0.0001" rgba="0.02 0.02 0.02 1"/>
      <!-- The tongue inside each receptacle, as seen from above (USB-A: offset to one side). -->
      <geom type="box" pos="-0.0405 0.001 0.0172" size="0.00090 0.0055 0.0001" rgba="0.12 0.25 0.75 1"/>
      <geom type="box" pos="-0.027 0.001 0.0172" size="0.00090 0.0055 0.0001" rgba="0.12 0.25 0.75 1"/>
      <geom type="box" pos="-0.0135 0.001 0.0172" size="0.00090 0.0055 0.0001" rgba="0.12 0.25 0.75 1"/>
      <geom type="box" pos="0 0.001 0.0172" size="0.00090 0.0055 0.0001" rgba="0.12 0.25 0.75 1"/>
      <geom type="box" pos="0.0135 0.001 0.0172" size="0.00090 0.0055 0.0001" rgba="0.12 0.25 0.75 1"/>
      <geom type="box" pos="0.027 0.001 0.0172" size="0.00090 0.0055 0.0001" rgba="0.12 0.25 0.75 1"/>
      <geom type="box" pos="0.0405 0.001 0.0172" size="0.00090 0.0055 0.0001" rgba="0.12 0.25 0.75 1"/>
      <!-- One power LED at the +X end: a feature that does not repeat. -->
      <geom name="led" type="box" pos="0.051 0.010 0.0171" size="0.0015 0.0015 0.0002" rgba="0.2 0.9 1.0 1" material="led"/>
      <!-- The socket's axis at the top face: insertion positions are measured to this site. -->
      <site name="socket" pos="0 0 0.017" size="0.001" rgba="1 0 0 0"/>
    </body>

    <!-- UR5e base on the bench. -->
    <body name="base" pos="0 0 0">
      <geom class="ur_cap" type="cylinder" pos="0 0 0.045" size="0.075 0.045"/>
      <geom class="ur_ring" type="cylinder" pos="0 0 0.093" size="0.062 0.004"/>
      <body name="shoulder_link">
        <joint name="shoulder_pan" />
        <geom class="ur_cap" type="cylinder" pos="0 0 0.13" size="0.06 0.035"/>
        <geom class="ur_cap" type="cylinder" fromto="0 0.065 0.1625 0 -0.07 0.1625" size="0.06"/>
        <body name="upper_arm_link" pos="0 0 0.1625" quat="0.70710678 0.70710678 0 0">
          <joint name="shoulder_lift"/>
          <geom class="ur_link" type="capsule" fromto="-0.05 0 0.138 -0.375 0 0.138" size="0.046"/>
          <geom class="ur_cap" type="cylinder" fromto="0 0 0.08 0 0 0.185" size="0.06"/>
          <geom class="ur_cap" type="cylinder" fromto="-0.425 0 -0.02 -0.425 0 0.18" size="0.05"/>
          <body name="forearm_link" pos="-0.425 0 0">
            <joint name="elbow" range="-3.1416 3.1416"/>
            <geom class="ur_link" type="capsule" fromto="-0.05 0 0.007 -0.35 0 0.007" size="0.037"/>
            <geom class="ur_cap" type="cylinder" fromto="-0.3922 0 -0.02 -0.3922 0 0.11" size="0.04"/>
            <body name="wrist_1_link" pos="-0.3922 0 0">
              <joint name="wrist_1"/>
              <geom class="ur_cap" type="cylinder" fromto="0 0 0.09 0 0 0.1333" size="0.038"/>
              <geom class="ur_cap" type="cylinder" fromto="0 0.04 0.1333 0 -0.07 0.1333" size="0.038"/>
              <body name="wrist_2_link" pos="0 0 0.1333" quat="0.70710678 0.70710678 0 0">
                <joint name="wrist_2"/>
                <geom class="ur_cap" type="cylinder" fromto="0 -0.04 0.0997 0 0.06 0.0997" size="0.038"/>
                <geom class="ur_ring" type="cylinder" fromto="0 0 0.07 0 0 0.075" size="0.039"/>
                <body name="wrist_3_link" pos="0 0 0.0997" quat="0.70710678 -0.70710678 0 0">
                  <joint name="wrist_3"/>
                  <geom class="ur_ring" type="cylinder" fromto="0 0 0.065 0 0 0.0996" size="0.0315"/>
                  <!-- The tool flange (DH frame 6): x_f, y_f, z_f with z_f out of the flange. -->
                  <body name="flange" pos="0 0 0.0996">
                    <site name="flange" size="0.002" rgba="0 0 0 0"/>
                    <!-- Gripper in the spirit of the ROBOTIS RH-P12-RN(A): coupling, body, two fingers. -->
                    <geom class="gripper" type="cylinder" pos="0 0 0.006" size="0.0315 0.006"/>
                    <geom class="gripper" name="gripper_body" type="box" pos="0 0 0.062" size="0.035 0.046 0.05"/>
                    <!-- RealSense D435i on the tool mount (90 x 25 x 25 mm). Its colour camera sits 65 mm out
                         from the flange axis and 40 mm to the plain finger's side, 95 mm down the axis, and looks at
                         the point under the plug (42 deg from the vertical). Looking past the fingers diagonally
                         with a 56 deg square field (sim/camera.py says why not 42), it sees the hub over the whole
                         +-25 mm workspace, and the grain of the board (45% of the unmasked frame or more) all the time. -->
                    <body name="wrist_camera_mount" pos="-0.0764 -0.047 0.0801">
                      <geom type="box" size="0.0125 0.045 0.0125" rgba="0.12 0.12 0.13 1"/>
                    </body>
                    <camera name="wrist" pos="-0.065 -0.04 0.095" xyaxes="-0.524097 0.851658 0 0.633693 0.389965 -0.668102" fovy="56"/>
                    <!-- Pad finger (+y_f side): pivots at its knuckle, the grasp sets its angle (scene.py).
                         Its frame's origin is on the gel's free surface plane; the gel centre is 33 mm below. -->
                    <body name="pad_finger" pos="0 0.003 0.112">
                      <geom class="housing" type="box" pos="0 0.0155 0.0235" size="0.014 0.0125 0.0235"/>
                      <!-- 3 mm gel: the free surface at y = 0, the backing at y = 3 mm. Field 24 x 24 mm. -->
                      <geom name="gel" type="box" pos="0 0.0015 0.033" size="0.012 0.0015 0.012" group="1"
                            rgba="0.80 0.80 0.82 1"/>
                      <site name="gel_centre" pos="0 0 0.033" size="0.001" rgba="0 0 0 0"/>
                      <!-- Camera inside the finger, 20 mm behind the gel surface, looking through the gel. -->
                      <camera name="gel" pos="0 0.020 0.033" xyaxes="1 0 0 0 0 -1" fovy="61.93"/>
                    </body>
                    <!-- The other finger (-y_f side), a rubber-padded plate. -->
                    <body name="plain_finger" pos="0 -0.0035 0.112">
                      <geom class="housing" type="box" pos="0 -0.005 0.0235" size="0.014 0.005 0.0235"/>
                    </body>
                    <!-- The plug: its frame is at the shell's tip on its axis, z_p up; scene.py sets its pose
                         from the grasp. Thin axis along y_f (world X), 12 mm side along x_f (world Y). -->
                    <body name="plug" pos="0 0 0.169" quat="0 1 0 0">
                      <site name="plug_tip" size="0.001" rgba="0 0 0 0"/>
                      <geom class="plug" name="plug_shell" type="box" pos="0 0 0.006" size="0.006 0.00225 0.006"
                            rgba="0.72 0.73 0.75 1"/>
                      <geom class="plug" name="plug_body" type="box" pos="0 0 0.023" size="0.008 0.004 0.011"
                            rgba="0.08 0.08 0.09 1"/>
                      <!-- Embossed logo (0.4 mm relief) on the face the gel touches: gives the tactile image a
                           non-symmetric feature. -->
                      <geom class="plug" type="box" pos="-0.003 -0.0042 0.024" size="0.0006 0.0002 0.0045" rgba="0.2 0.2 0.2 1"/>
                      <geom class="plug" type="box" pos="0.003 -0.0042 0.028" size="0.0013 0.0002 0.0013" rgba="0.2 0.2 0.2 1"/>
                      <geom class="plug" type="box" pos="0.001 -0.0042 0.017" size="0.0035 0.0002 0.0006" rgba="0.2 0.2 0.2 1"/>
                      <geom class="plug" type="cylinder" fromto="0 0 0.034 0 0 0.056" size="0.0025" rgba="0.05 0.05 0.05 1"/>
                    </body>
                    <!-- The tool centre point: where the plug's tip is for a perfect grasp. -->
                    <site name="tcp" pos="0 0 0.169" quat="0 1 0 0" size="0.001" rgba="0 0 0 0"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
