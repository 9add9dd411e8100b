<mujoco model="shadow_ur10e">
  <compiler angle="radian" meshdir="meshes"/>

  <size nuser_jnt="1" nuser_tendon="1" nuser_actuator="1"/>

  <default>
    <default class="ur10e/main">
      <default class="ur10e/ur10e">
        <joint range="-6.28319 6.28319" armature="0.2" damping="2"/>
        <geom type="capsule" conaffinity="0" group="5" friction="0.8" rgba="0.62 0.66 0.72 1"/>
        <default class="ur10e/ur10e_wrist">
          <joint armature="0.05" damping="0.5"/>
        </default>
      </default>
    </default>
    <default class="robot0:main">
      <default class="robot0:asset_class">
        <joint margin="0.01" armature="0.001" damping="0.1" frictionloss="0.001" limited="true"/>
        <geom friction="1 0.005 0.001" margin="0.0005"/>
        <site rgba="0.4 0.9 0.4 1"/>
        <general ctrllimited="true" forcelimited="true"/>
      </default>
      <default class="robot0:D_Touch">
        <site size="0.009 0.004 0.013" type="box" group="4" rgba="0.8 0.8 0.8 0.15"/>
      </default>
      <default class="robot0:DC_Hand">
        <geom conaffinity="0" group="4" material="MatColl"/>
      </default>
      <default class="robot0:D_Vizual">
        <geom type="mesh" contype="0" conaffinity="0" group="1" material="MatViz"/>
      </default>
      <default class="robot0:free">
        <joint type="free"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="robot0:MatColl" specular="1" shininess="0.3" reflectance="0.5" rgba="0.4 0.5 0.6 1"/>
    <material name="robot0:MatViz" specular="0.75" shininess="0.1" reflectance="0.5" rgba="0.93 0.93 0.93 1"/>
    <mesh name="robot0:forearm" content_type="model/stl" file="forearm_electric.stl"/>
    <mesh name="robot0:forearm_cvx" content_type="model/stl" file="forearm_electric_cvx.stl"/>
    <mesh name="robot0:wrist" content_type="model/stl" file="wrist.stl" scale="0.001 0.001 0.001"/>
    <mesh name="robot0:palm" content_type="model/stl" file="palm.stl" scale="0.001 0.001 0.001"/>
    <mesh name="robot0:knuckle" content_type="model/stl" file="knuckle.stl" scale="0.001 0.001 0.001"/>
    <mesh name="robot0:F3" content_type="model/stl" file="F3.stl" scale="0.001 0.001 0.001"/>
    <mesh name="robot0:F2" content_type="model/stl" file="F2.stl" scale="0.001 0.001 0.001"/>
    <mesh name="robot0:F1" content_type="model/stl" file="F1.stl" scale="0.001 0.001 0.001"/>
    <mesh name="robot0:lfmetacarpal" content_type="model/stl" file="lfmetacarpal.stl" scale="0.001 0.001 0.001"/>
    <mesh name="robot0:TH3_z" content_type="model/stl" file="TH3_z.stl" scale="0.001 0.001 0.001"/>
    <mesh name="robot0:TH2_z" content_type="model/stl" file="TH2_z.stl" scale="0.001 0.001 0.001"/>
    <mesh name="robot0:TH1_z" content_type="model/stl" file="TH1_z.stl" scale="0.001 0.001 0.001"/>
  </asset>

  <worldbody>
    <geom name="ur10e/pedestal" size="0.1 0.1 0.375" pos="-0.75 0 -0.375" type="box" group="5" rgba="0.3 0.3 0.33 1"/>
    <frame pos="-0.75 0 0" quat="0 0 0 1">
      <body name="ur10e/base" childclass="ur10e/ur10e" gravcomp="1">
        <inertial pos="0 0 0.04" mass="4" diaginertia="0.0061 0.0061 0.0045"/>
        <geom name="ur10e/base" size="0.095 0.045" pos="0 0 0.045" type="cylinder" rgba="0.25 0.27 0.3 1"/>
        <body name="ur10e/shoulder_link" pos="0 0 0.1807" quat="0.707107 0.707107 0 0" gravcomp="1">
          <inertial pos="0.021 0 0.027" mass="7.369" diaginertia="0.0349 0.0207 0.0349"/>
          <joint name="ur10e/shoulder_pan_joint" pos="0 -0.1807 0" axis="0 1 0"/>
          <geom name="ur10e/shoulder_column" size="0.075 0.045" pos="0 -0.045 0" quat="0.707107 0.707107 0 0"/>
          <geom name="ur10e/shoulder_housing" size="0.075 0.118" pos="0 0 0.058" quat="0 1 0 0"/>
          <body name="ur10e/upper_arm_link" pos="-0.6127 0 0" gravcomp="1">
            <inertial pos="0.38 0 0.158" mass="13.051" diaginertia="0.0235 0.42 0.42"/>
            <joint name="ur10e/shoulder_lift_joint" pos="0.6127 0 0"/>
            <geom name="ur10e/upper_arm_tube" size="0.06 0.30635" pos="0.30635 0 0.176" quat="0.707107 0 0.707107 0"/>
            <geom name="ur10e/elbow_housing" size="0.06 0.0685" pos="0 0 0.1075" quat="0 1 0 0"/>
            <body name="ur10e/forearm_link" pos="-0.57155 0 0" gravcomp="1">
              <inertial pos="0.24 0 0.068" mass="3.989" diaginertia="0.00404 0.1106 0.1106"/>
              <joint name="ur10e/elbow_joint" range="-3.14159 3.14159" pos="0.57155 0 0"/>
              <geom name="ur10e/forearm_tube" size="0.045 0.285775" pos="0.285775 0 0.039" quat="0.707107 0 0.707107 0"/>
              <geom name="ur10e/wrist_1_housing" size="0.045 0.0675" pos="0 0 0.1065" quat="0 1 0 0"/>
              <body name="ur10e/wrist_1_link" pos="0 0 0.17415" quat="0.707107 0.707107 0 0" gravcomp="1">
                <inertial pos="0 0.007 0.018" mass="2.1" diaginertia="0.0036 0.0036 0.0021"/>
                <joint name="ur10e/wrist_1_joint" class="ur10e/ur10e_wrist" pos="0 -0.17415 0" axis="0 1 0"/>
                <geom name="ur10e/wrist_2_housing" size="0.045 0.0475" pos="0 0 0.0275" quat="0 1 0 0"/>
                <body name="ur10e/wrist_2_link" pos="0 0 0.11985" quat="0.707107 -0.707107 0 0" gravcomp="1">
                  <inertial pos="0 0.007 0.018" mass="1.98" diaginertia="0.0034 0.0034 0.002"/>
                  <joint name="ur10e/wrist_2_joint" class="ur10e/ur10e_wrist" pos="0 0.11985 0" axis="0 -1 0"/>
                  <geom name="ur10e/wrist_3_housing" size="0.045 0.0575" pos="0 0 0.0125" quat="0 1 0 0"/>
                  <body name="ur10e/wrist_3_link" pos="0 0 0.11655" gravcomp="1">
                    <inertial pos="0 0 -0.026" mass="0.615" diaginertia="0.00039 0.00039 0.00062"/>
                    <joint name="ur10e/wrist_3_joint" class="ur10e/ur10e_wrist" pos="0 0 -0.11655"/>
                    <geom name="ur10e/flange" size="0.045 0.015" pos="0 0 -0.015" quat="0 1 0 0" type="cylinder" rgba="0.25 0.27 0.3 1"/>
                    <site name="ur10e/flange" size="0.01" group="5"/>
                    <body name="robot0:hand mount" childclass="main" gravcomp="1">
                      <inertial pos="0 0 0" mass="0.1" diaginertia="0.001 0.001 0.001"/>
                      <body name="robot0:forearm" childclass="robot0:asset_class" pos="0 0.01 0" gravcomp="1">
                        <inertial pos="0.001 -0.002 0.29" quat="0.982037 -0.0160006 0 -0.188007" mass="4" diaginertia="0.01 0.01 0.0075"/>
                        <geom name="robot0:V_forearm" class="robot0:D_Vizual" pos="0 0.01 0.04" quat="0.707388 0 0 0.706825" material="robot0:MatViz" mesh="robot0:forearm"/>
                        <geom name="robot0:C_forearm" class="robot0:DC_Hand" pos="0 0.01 0.04" quat="0.707388 0 0 0.706825" type="mesh" rgba="0.4 0.5 0.6 0.7" material="robot0:MatColl" mesh="robot0:forearm_cvx"/>
                        <body name="robot0:wrist" pos="0 0 0.256" gravcomp="1">
                          <inertial pos="0.003 0 0.016" quat="0.504234 0.49623 0.49523 0.504234" mass="0.3" diaginertia="0.001 0.001 0.001"/>
                          <joint name="robot0:WRJ1" range="-0.489 0.14" armature="0.005" damping="0.5" axis="0 1 0" user="1123"/>
                          <geom name="robot0:V_wrist" class="robot0:D_Vizual" quat="1 0 0 0" material="robot0:MatViz" mesh="robot0:wrist"/>
                          <geom name="robot0:C_wrist" class="robot0:DC_Hand" size="0.015 0.01" quat="0.707107 0.707107 0 0" type="capsule" rgba="0.4 0.5 0.6 0.1" material="robot0:MatColl"/>
                          <body name="robot0:palm" pos="0 0 0.034" gravcomp="1">
                            <inertial pos="0.006 0 0.036" quat="0.715833 0.0439898 0.0749825 0.692839" mass="0.3" diaginertia="0.001 0.001 0.001"/>
                            <joint name="robot0:WRJ0" range="-0.698 0.489" armature="0.005" damping="0.5" axis="1 0 0" user="1122"/>
                            <geom name="robot0:V_palm" class="robot0:D_Vizual" quat="1 0 0 0" material="robot0:MatViz" mesh="robot0:palm"/>
                            <geom name="robot0:C_palm0" class="robot0:DC_Hand" size="0.032 0.0111 0.049" pos="0.011 0 0.038" type="box" rgba="0.4 0.5 0.6 0.1" material="robot0:MatColl"/>
                            <geom name="robot0:C_palm1" class="robot0:DC_Hand" size="0.011 0.0111 0.025" pos="-0.032 0 0.014" type="box" rgba="0.4 0.5 0.6 0.1" material="robot0:MatColl"/>
                            <body name="robot0:ffknuckle" pos="0.033 0 0.095" gravcomp="1">
                              <inertial pos="0 0 0" quat="0.520062 0.854102 0.00600072 -0.00300036" mass="0.008" diaginertia="1e-05 1e-05 1e-05"/>
                              <joint name="robot0:FFJ3" range="-0.349 0.349" axis="0 1 0" user="1103"/>
                              <geom name="robot0:V_ffknuckle" class="robot0:D_Vizual" quat="1 0 0 0" material="robot0:MatViz" mesh="robot0:knuckle"/>
                              <body name="robot0:ffproximal" gravcomp="1">
                                <inertial pos="0 0 0.023" quat="0.707095 -0.00400054 0.00400054 0.707095" mass="0.014" diaginertia="1e-05 1e-05 1e-05"/>
                                <joint name="robot0:FFJ2" range="0 1.571" axis="1 0 0" user="1102"/>
                                <geom name="robot0:V_ffproximal" class="robot0:D_Vizual" quat="1 0 0 0" material="robot0:MatViz" mesh="robot0:F3"/>
                                <geom name="robot0:C_ffproximal" class="robot0:DC_Hand" size="0.01 0.0225" pos="0 0 0.0225" type="capsule" material="robot0:MatColl"/>
                                <body name="robot0:ffmiddle" pos="0 0 0.045" gravcomp="1">
                                  <inertial pos="0 0 0.011" quat="0.707107 0 0 0.707107" mass="0.012" diaginertia="1e-05 1e-05 1e-05"/>
                                  <joint name="robot0:FFJ1" range="0 1.571" axis="1 0 0" user="1101"/>
                                  <geom name="robot0:V_ffmiddle" class="robot0:D_Vizual" quat="1 0 0 0" material="robot0:MatViz" mesh="robot0:F2"/>
                                  <geom name="robot0:C_ffmiddle" class="robot0:DC_Hand" size="0.00805 0.0125" pos="0 0 0.0125" type="capsule" material="robot0:MatColl"/>
                                  <body name="robot0:ffdistal" pos="0 0 0.025" gravcomp="1">
                                    <inertial pos="0 0 0.015" quat="0.7071 -0.00300043 0.00300043 0.7071" mass="0.01" diaginertia="1e-05 1e-05 1e-05"/>
                                    <joint name="robot0:FFJ0" range="0 1.571" axis="1 0 0" user="1100"/>
                                    <geom name="robot0:V_ffdistal" class="robot0:D_Vizual" pos="0 0 0.001" quat="1 0 0 0" material="robot0:MatViz" mesh="robot0:F1"/>
                                    <geom name="robot0:C_ffdistal" class="robot0:DC_Hand" size="0.00705 0.012" pos="0 0 0.012" type="capsule" condim="4" material="robot0:MatColl"/>
                                    <site name="robot0:S_fftip" pos="0 0 0.026" group="3"/>
                                    <site name="robot0:Tch_fftip" class="robot0:D_Touch" pos="0 -0.004 0.018"/>
                                  </body>
                                </body>
                              </body>
                            </body>
                            <body name="robot0:mfknuckle" pos="0.011 0 0.099" gravcomp="1">
                              <inertial pos="0 0 0" quat="0.520062 0.854102 0.00600072 -0.00300036" mass="0.008" diaginertia="1e-05 1e-05 1e-05"/>
                              <joint name="robot0:MFJ3" range="-0.349 0.349" axis="0 1 0" user="1107"/>
                              <geom name="robot0:V_mfknuckle" class="robot0:D_Vizual" quat="1 0 0 0" material="robot0:MatViz" mesh="robot0:knuckle"/>
                              <body name="robot0:mfproximal" gravcomp="1">
                                <inertial pos="0 0 0.023" quat="0.707095 -0.00400054 0.00400054 0.707095" mass="0.014" diaginertia="1e-05 1e-05 1e-05"/>
                                <joint name="robot0:MFJ2" range="0 1.571" axis="1 0 0" user="1106"/>
                                <geom name="robot0:V_mfproximal" class="robot0:D_Vizual" quat="1 0 0 0" material="robot0:MatViz" mesh="robot0:F3"/>
                                <geom name="robot0:C_mfproximal" class="robot0:DC_Hand" size="0.01 0.0225" pos="0 0 0.0225" type="capsule" material="robot0:MatColl"/>
                                <body name="robot0:mfmiddle" pos="0 0 0.045" gravcomp="1">
                                  <inertial pos="0 0 0.012" quat="0.707107 0 0 0.707107" mass="0.012" diaginertia="1e-05 1e-05 1e-05"/>
                                  <joint name="robot0:MFJ1" range="0 1.571" axis="1 0 0" user="1105"/>
                                  <geom name="robot0:V_mfmiddle" class="robot0:D_Vizual" quat="1 0 0 0" material="robot0:MatViz" mesh="robot0:F2"/>
                                  <geom name="robot0:C_mfmiddle" class="robot0:DC_Hand" size="0.00805 0.0125" pos="0 0 0.0125" type="capsule" material="robot0:MatColl"/>
                                  <body name="robot0:mfdistal" pos="0 0 0.025" gravcomp="1">
                                    <inertial pos="0 0 0.015" quat="0.7071 -0.00300043 0.00300043 0.7071" mass="0.01" diaginertia="1e-05 1e-05 1e-05"/>
                                    <joint name="robot0:MFJ0" range="0 1.571" axis="1 0 0" user="1104"/>
                                    <geom name="robot0:V_mfdistal" class="robot0:D_Vizual" quat="1 0 0 0" material="robot0:MatViz" mesh="robot0:F1"/>
                                    <geom name="robot0:C_mfdistal" class="robot0:DC_Hand" size="0.00705 0.012" pos="0 0 0.012" type="capsule" condim="4" material="robot0:MatColl"/>
                                    <site name="robot0:S_mftip" pos="0 0 0.026" group="3"/>
                                    <site name="robot0:Tch_mftip" class="robot0:D_Touch" pos="0 -0.004 0.018"/>
                                  </body>
                                </body>
                              </body>
                            </body>
                            <body name="robot0:rfknuckle" pos="-0.011 0 0.095" gravcomp="1">
                              <inertial pos="0 0 0" quat="0.520062 0.854102 0.00600072 -0.00300036" mass="0.008" diaginertia="1e-05 1e-05 1e-05"/>
                              <joint name="robot0:RFJ3" range="-0.349 0.349" axis="0 1 0" user="1111"/>
                              <geom name="robot0:V_rfknuckle" class="robot0:D_Vizual" quat="1 0 0 0" material="robot0:MatViz" mesh="robot0:knuckle"/>
                              <body name="robot0:rfproximal" gravcomp="1">
                                <inertial pos="0 0 0.023" quat="0.707095 -0.00400054 0.00400054 0.707095" mass="0.014" diaginertia="1e-05 1e-05 1e-05"/>
                                <joint name="robot0:RFJ2" range="0 1.571" axis="1 0 0" user="1110"/>
                                <geom name="robot0:V_rfproximal" class="robot0:D_Vizual" quat="1 0 0 0" material="robot0:MatViz" mesh="robot0:F3"/>
                                <geom name="robot0:C_rfproximal" class="robot0:DC_Hand" size="0.01 0.0225" pos="0 0 0.0225" type="capsule" material="robot0:MatColl"/>
                                <body name="robot0:rfmiddle" pos="0 0 0.045" gravcomp="1">
                                  <inertial pos="0 0 0.012" quat="0.707107 0 0 0.707107" mass="0.012" diaginertia="1e-05 1e-05 1e-05"/>
                                  <joint name="robot0:RFJ1" range="0 1.571" axis="1 0 0" user="1109"/>
                                  <geom name="robot0:V_rfmiddle" class="robot0:D_Vizual" quat="1 0 0 0" material="robot0:MatViz" mesh="robot0:F2"/>
                                  <geom name="robot0:C_rfmiddle" class="robot0:DC_Hand" size="0.00805 0.0125" pos="0 0 0.0125" type="capsule" material="robot0:MatColl"/>
                                  <body name="robot0:rfdistal" pos="0 0 0.025" gravcomp="1">
                                    <inertial pos="0 0 0.015" quat="0.7071 -0.00300043 0.00300043 0.7071" mass="0.01" diaginertia="1e-05 1e-05 1e-05"/>
                                    <joint name="robot0:RFJ0" range="0 1.571" axis="1 0 0" user="1108"/>
                                    <geom name="robot0:V_rfdistal" class="robot0:D_Vizual" pos="0 0 0.001" quat="1 0 0 0" material="robot0:MatViz" mesh="robot0:F1"/>
                                    <geom name="robot0:C_rfdistal" class="robot0:DC_Hand" size="0.00705 0.012" pos="0 0 0.012" type="capsule" condim="4" material="robot0:MatColl"/>
                                    <site name="robot0:S_rftip" pos="0 0 0.026" group="3"/>
                                    <site name="robot0:Tch_rftip" class="robot0:D_Touch" pos="0 -0.004 0.018"/>
                                  </body>
                                </body>
                              </body>
                            </body>
                            <body name="robot0:lfmetacarpal" pos="-0.017 0 0.044" gravcomp="1">
                              <inertial pos="-0.014 0.001 0.014" quat="0.709167 -0.0920216 -0.0630148 0.696164" mass="0.075" diaginertia="1e-05 1e-05 1e-05"/>
                              <joint name="robot0:LFJ4" range="0 0.785" axis="0.570977 0 0.820966" user="1116"/>
                              <geom name="robot0:V_lfmetacarpal" class="robot0:D_Vizual" pos="-0.016 0 -0.023" quat="1 0 0 0" material="robot0:MatViz" mesh="robot0:lfmetacarpal"/>
                              <geom name="robot0:C_lfmetacarpal" class="robot0:DC_Hand" size="0.0095 0.0111 0.025" pos="-0.0165 0 0.01" type="box" rgba="0.4 0.5 0.6 0.2" material="robot0:MatColl"/>
                              <body name="robot0:lfknuckle" pos="-0.017 0 0.044" gravcomp="1">
                                <inertial pos="0 0 0" quat="0.520062 0.854102 0.00600072 -0.00300036" mass="0.008" diaginertia="1e-05 1e-05 1e-05"/>
                                <joint name="robot0:LFJ3" range="-0.349 0.349" axis="0 1 0" user="1115"/>
                                <geom name="robot0:V_lfknuckle" class="robot0:D_Vizual" quat="1 0 0 0" material="robot0:MatViz" mesh="robot0:knuckle"/>
                                <body name="robot0:lfproximal" gravcomp="1">
                                  <inertial pos="0 0 0.023" quat="0.707095 -0.00400054 0.00400054 0.707095" mass="0.014" diaginertia="1e-05 1e-05 1e-05"/>
                                  <joint name="robot0:LFJ2" range="0 1.571" axis="1 0 0" user="1114"/>
                                  <geom name="robot0:V_lfproximal" class="robot0:D_Vizual" quat="1 0 0 0" material="robot0:MatViz" mesh="robot0:F3"/>
                                  <geom name="robot0:C_lfproximal" class="robot0:DC_Hand" size="0.01 0.0225" pos="0 0 0.0225" type="capsule" material="robot0:MatColl"/>
                                  <body name="robot0:lfmiddle" pos="0 0 0.045" gravcomp="1">
                                    <inertial pos="0 0 0.012" quat="0.707107 0 0 0.707107" mass="0.012" diaginertia="1e-05 1e-05 1e-05"/>
                                    <joint name="robot0:LFJ1" range="0 1.571" axis="1 0 0" user="1113"/>
                                    <geom name="robot0:V_lfmiddle" class="robot0:D_Vizual" quat="1 0 0 0" material="robot0:MatViz" mesh="robot0:F2"/>
                                    <geom name="robot0:C_lfmiddle" class="robot0:DC_Hand" size="0.00805 0.0125" pos="0 0 0.0125" type="capsule" material="robot0:MatColl"/>
                                    <body name="robot0:lfdistal" pos="0 0 0.025" gravcomp="1">
                                      <inertial pos="0 0 0.015" quat="0.7071 -0.00300043 0.00300043 0.7071" mass="0.01" diaginertia="1e-05 1e-05 1e-05"/>
                                      <joint name="robot0:LFJ0" range="0 1.571" axis="1 0 0" user="1112"/>
                                      <geom name="robot0:V_lfdistal" class="robot0:D_Vizual" pos="0 0 0.001" quat="1 0 0 0" material="robot0:MatViz" mesh="robot0:F1"/>
                                      <geom name="robot0:C_lfdistal" class="robot0:DC_Hand" size="0.00705 0.012" pos="0 0 0.012" type="capsule" condim="4" material="robot0:MatColl"/>
                                      <site name="robot0:S_lftip" pos="0 0 0.026" group="3"/>
                                      <site name="robot0:Tch_lftip" class="robot0:D_Touch" pos="0 -0.004 0.018"/>
                                    </body>
                                  </body>
                                </body>
                              </body>
                            </body>
                            <body name="robot0:thbase" pos="0.034 -0.009 0.029" quat="0.923956 0 0.382499 0" gravcomp="1">
                              <inertial pos="0 0 0" mass="0.01" diaginertia="1e-05 1e-05 1e-05"/>
                              <joint name="robot0:THJ4" range="-1.047 1.047" axis="0 0 -1" user="1121"/>
                              <geom name="robot0:V_thbase" size="0.001 0.001 0.001" type="box" group="1"/>
                              <body name="robot0:thproximal" gravcomp="1">
                                <inertial pos="0 0 0.017" quat="0.981604 0 0.000999597 0.190923" mass="0.016" diaginertia="1e-05 1e-05 1e-05"/>
                                <joint name="robot0:THJ3" range="0 1.222" axis="1 0 0" user="1120"/>
                                <geom name="robot0:V_thproximal" class="robot0:D_Vizual" quat="1 0 0 0" material="robot0:MatViz" mesh="robot0:TH3_z"/>
                                <geom name="robot0:C_thproximal" class="robot0:DC_Hand" size="0.013 0.019" pos="0 0 0.019" type="capsule" rgba="0.4 0.5 0.6 0.1" material="robot0:MatColl"/>
                                <body name="robot0:thhub" pos="0 0 0.038" gravcomp="1">
                                  <inertial pos="0 0 0" mass="0.002" diaginertia="1e-05 1e-05 1e-05"/>
                                  <joint name="robot0:THJ2" range="-0.209 0.209" axis="1 0 0" user="1119"/>
                                  <geom name="robot0:V_thhub" size="0.001 0.001 0.001" type="box" group="1"/>
                                  <body name="robot0:thmiddle" gravcomp="1">
                                    <inertial pos="0 0 0.016" quat="0.999971 -0.000999971 -0.00699979 0.00299991" mass="0.016" diaginertia="1e-05 1e-05 1e-05"/>
                                    <joint name="robot0:THJ1" range="-0.524 0.524" axis="0 1 0" user="1118"/>
                                    <geom name="robot0:V_thmiddle" class="robot0:D_Vizual" material="robot0:MatViz" mesh="robot0:TH2_z"/>
                                    <geom name="robot0:C_thmiddle" class="robot0:DC_Hand" size="0.011 0.016" pos="0 0 0.016" type="capsule" material="robot0:MatColl"/>
                                    <body name="robot0:thdistal" pos="0 0 0.032" gravcomp="1">
                                      <inertial pos="0 0 0.016" quat="0.99887 -0.00499935 -0.0469939 0.00499935" mass="0.016" diaginertia="1e-05 1e-05 1e-05"/>
                                      <joint name="robot0:THJ0" range="-1.571 0" axis="0 1 0" user="1117"/>
                                      <geom name="robot0:V_thdistal" class="robot0:D_Vizual" material="robot0:MatViz" mesh="robot0:TH1_z"/>
                                      <geom name="robot0:C_thdistal" class="robot0:DC_Hand" size="0.00918 0.013" pos="0 0 0.013" type="capsule" condim="4" material="robot0:MatColl"/>
                                      <site name="robot0:S_thtip" pos="0 0 0.0275" group="3"/>
                                      <site name="robot0:Tch_thtip" class="robot0:D_Touch" size="0.005 0.011 0.016" pos="-0.005 0 0.02"/>
                                    </body>
                                  </body>
                                </body>
                              </body>
                            </body>
                          </body>
                        </body>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </frame>
  </worldbody>

  <contact>
    <pair geom1="robot0:C_ffdistal" geom2="robot0:C_thdistal" condim="1"/>
    <pair geom1="robot0:C_ffmiddle" geom2="robot0:C_thdistal" condim="1"/>
    <pair geom1="robot0:C_ffproximal" geom2="robot0:C_thdistal" condim="1"/>
    <pair geom1="robot0:C_mfproximal" geom2="robot0:C_thdistal" condim="1"/>
    <pair geom1="robot0:C_mfdistal" geom2="robot0:C_thdistal" condim="1"/>
    <pair geom1="robot0:C_rfdistal" geom2="robot0:C_thdistal" condim="1"/>
    <pair geom1="robot0:C_lfdistal" geom2="robot0:C_thdistal" condim="1"/>
    <pair geom1="robot0:C_palm0" geom2="robot0:C_thdistal" condim="1"/>
    <pair geom1="robot0:C_ffdistal" geom2="robot0:C_mfdistal" condim="1"/>
    <pair geom1="robot0:C_mfdistal" geom2="robot0:C_rfdistal" condim="1"/>
    <pair geom1="robot0:C_rfdistal" geom2="robot0:C_lfdistal" condim="1"/>
    <pair geom1="robot0:C_ffproximal" geom2="robot0:C_mfproximal" condim="1"/>
    <pair geom1="robot0:C_mfproximal" geom2="robot0:C_rfproximal" condim="1"/>
    <pair geom1="robot0:C_rfproximal" geom2="robot0:C_lfproximal" condim="1"/>
    <pair geom1="robot0:C_rfdistal" geom2="robot0:C_lfdistal" condim="1"/>
    <pair geom1="robot0:C_mfdistal" geom2="robot0:C_lfdistal" condim="1"/>
    <pair geom1="robot0:C_rfmiddle" geom2="robot0:C_lfdistal" condim="1"/>
    <pair geom1="robot0:C_rfdistal" geom2="robot0:C_lfmiddle" condim="1"/>
    <pair geom1="robot0:C_rfmiddle" geom2="robot0:C_lfmiddle" condim="1"/>
  </contact>

  <tendon>
    <fixed name="robot0:T_WRJ1r" limited="true" range="-0.032 0.032" springlength="0" user="1236">
      <joint joint="robot0:WRJ1" coef="0.0325"/>
    </fixed>
    <fixed name="robot0:T_WRJ1l" limited="true" range="-0.032 0.032" springlength="0" user="1237">
      <joint joint="robot0:WRJ1" coef="-0.0325"/>
    </fixed>
    <fixed name="robot0:T_WRJ0u" limited="true" range="-0.032 0.032" springlength="0" user="1236">
      <joint joint="robot0:WRJ0" coef="0.0175"/>
    </fixed>
    <fixed name="robot0:T_WRJ0d" limited="true" range="-0.032 0.032" springlength="0" user="1237">
      <joint joint="robot0:WRJ0" coef="-0.0175"/>
    </fixed>
    <fixed name="robot0:T_FFJ3r" limited="true" range="-0.018 0.018" springlength="0" user="1204">
      <joint joint="robot0:FFJ3" coef="0.01"/>
    </fixed>
    <fixed name="robot0:T_FFJ3l" limited="true" range="-0.018 0.018" springlength="0" user="1205">
      <joint joint="robot0:FFJ3" coef="-0.01"/>
    </fixed>
    <fixed name="robot0:T_FFJ2u" limited="true" range="-0.007 0.03" springlength="0" user="1202">
      <joint joint="robot0:FFJ2" coef="0.01"/>
    </fixed>
    <fixed name="robot0:T_FFJ2d" limited="true" range="-0.03 0.007" springlength="0" user="1203">
      <joint joint="robot0:FFJ2" coef="-0.01"/>
    </fixed>
    <fixed name="robot0:T_FFJ1c" limited="true" range="-0.001 0.001" springlength="0">
      <joint joint="robot0:FFJ0" coef="0.00705"/>
      <joint joint="robot0:FFJ1" coef="-0.00805"/>
    </fixed>
    <fixed name="robot0:T_FFJ1u" limited="true" range="-0.007 0.03" springlength="0" user="1200">
      <joint joint="robot0:FFJ0" coef="0.00705"/>
      <joint joint="robot0:FFJ1" coef="0.00805"/>
    </fixed>
    <fixed name="robot0:T_FFJ1d" limited="true" range="-0.03 0.007" springlength="0" user="1201">
      <joint joint="robot0:FFJ0" coef="-0.00705"/>
      <joint joint="robot0:FFJ1" coef="-0.00805"/>
    </fixed>
    <fixed name="robot0:T_MFJ3r" limited="true" range="-0.018 0.018" springlength="0" user="1210">
      <joint joint="robot0:MFJ3" coef="0.01"/>
    </fixed>
    <fixed name="robot0:T_MFJ3l" limited="true" range="-0.018 0.018" springlength="0" user="1211">
      <joint joint="robot0:MFJ3" coef="-0.01"/>
    </fixed>
    <fixed name="robot0:T_MFJ2u" limited="true" range="-0.007 0.03" springlength="0" user="1208">
      <joint joint="robot0:MFJ2" coef="0.01"/>
    </fixed>
    <fixed name="robot0:T_MFJ2d" limited="true" range="-0.03 0.007" springlength="0" user="1209">
      <joint joint="robot0:MFJ2" coef="-0.01"/>
    </fixed>
    <fixed name="robot0:T_MFJ1c" limited="true" range="-0.001 0.001" springlength="0">
      <joint joint="robot0:MFJ0" coef="0.00705"/>
      <joint joint="robot0:MFJ1" coef="-0.00805"/>
    </fixed>
    <fixed name="robot0:T_MFJ1u" limited="true" range="-0.007 0.03" springlength="0" user="1206">
      <joint joint="robot0:MFJ0" coef="0.00705"/>
      <joint joint="robot0:MFJ1" coef="0.00805"/>
    </fixed>
    <fixed name="robot0:T_MFJ1d" limited="true" range="-0.03 0.007" springlength="0" user="1207">
      <joint joint="robot0:MFJ0" coef="-0.00705"/>
      <joint joint="robot0:MFJ1" coef="-0.00805"/>
    </fixed>
    <fixed name="robot0:T_RFJ3r" limited="true" range="-0.018 0.018" springlength="0" user="1216">
      <joint joint="robot0:RFJ3" coef="0.01"/>
    </fixed>
    <fixed name="robot0:T_RFJ3l" limited="true" range="-0.018 0.018" springlength="0" user="1217">
      <joint joint="robot0:RFJ3" coef="-0.01"/>
    </fixed>
    <fixed name="robot0:T_RFJ2u" limited="true" range="-0.007 0.03" springlength="0" user="1214">
      <joint joint="robot0:RFJ2" coef="0.01"/>
    </fixed>
    <fixed name="robot0:T_RFJ2d" limited="true" range="-0.03 0.007" springlength="0" user="1215">
      <joint joint="robot0:RFJ2" coef="-0.01"/>
    </fixed>
    <fixed name="robot0:T_RFJ1c" limited="true" range="-0.001 0.001" springlength="0">
      <joint joint="robot0:RFJ0" coef="0.00705"/>
      <joint joint="robot0:RFJ1" coef="-0.00805"/>
    </fixed>
    <fixed name="robot0:T_RFJ1u" limited="true" range="-0.007 0.03" springlength="0" user="1212">
      <joint joint="robot0:RFJ0" coef="0.00705"/>
      <joint joint="robot0:RFJ1" coef="0.00805"/>
    </fixed>
    <fixed name="robot0:T_RFJ1d" limited="true" range="-0.03 0.007" springlength="0" user="1213">
      <joint joint="robot0:RFJ0" coef="-0.00705"/>
      <joint joint="robot0:RFJ1" coef="-0.00805"/>
    </fixed>
    <fixed name="robot0:T_LFJ4u" limited="true" range="-0.007 0.03" springlength="0" user="1224">
      <joint joint="robot0:LFJ4" coef="0.01"/>
    </fixed>
    <fixed name="robot0:T_LFJ4d" limited="true" range="-0.03 0.007" springlength="0" user="1225">
      <joint joint="robot0:LFJ4" coef="-0.01"/>
    </fixed>
    <fixed name="robot0:T_LFJ3r" limited="true" range="-0.018 0.018" springlength="0" user="1222">
      <joint joint="robot0:LFJ3" coef="0.01"/>
    </fixed>
    <fixed name="robot0:T_LFJ3l" limited="true" range="-0.018 0.018" springlength="0" user="1223">
      <joint joint="robot0:LFJ3" coef="-0.01"/>
    </fixed>
    <fixed name="robot0:T_LFJ2u" limited="true" range="-0.007 0.03" springlength="0" user="1220">
      <joint joint="robot0:LFJ2" coef="0.01"/>
    </fixed>
    <fixed name="robot0:T_LFJ2d" limited="true" range="-0.03 0.007" springlength="0" user="1221">
      <joint joint="robot0:LFJ2" coef="-0.01"/>
    </fixed>
    <fixed name="robot0:T_LFJ1c" limited="true" range="-0.001 0.001" springlength="0">
      <joint joint="robot0:LFJ0" coef="0.00705"/>
      <joint joint="robot0:LFJ1" coef="-0.00805"/>
    </fixed>
    <fixed name="robot0:T_LFJ1u" limited="true" range="-0.007 0.03" springlength="0" user="1218">
      <joint joint="robot0:LFJ0" coef="0.00705"/>
      <joint joint="robot0:LFJ1" coef="0.00805"/>
    </fixed>
    <fixed name="robot0:T_LFJ1d" limited="true" range="-0.03 0.007" springlength="0" user="1219">
      <joint joint="robot0:LFJ0" coef="-0.00705"/>
      <joint joint="robot0:LFJ1" coef="-0.00805"/>
    </fixed>
    <fixed name="robot0:T_THJ4a" limited="true" range="-0.018 0.018" springlength="0" user="1234">
      <joint joint="robot0:THJ4" coef="0.01636"/>
    </fixed>
    <fixed name="robot0:T_THJ4c" limited="true" range="-0.018 0.018" springlength="0" user="1235">
      <joint joint="robot0:THJ4" coef="-0.01636"/>
    </fixed>
    <fixed name="robot0:T_THJ3u" limited="true" range="-0.007 0.03" springlength="0" user="1232">
      <joint joint="robot0:THJ3" coef="0.01"/>
    </fixed>
    <fixed name="robot0:T_THJ3d" limited="true" range="-0.03 0.007" springlength="0" user="1233">
      <joint joint="robot0:THJ3" coef="-0.01"/>
    </fixed>
    <fixed name="robot0:T_THJ2u" limited="true" range="-0.018 0.018" springlength="0" user="1230">
      <joint joint="robot0:THJ2" coef="0.011"/>
    </fixed>
    <fixed name="robot0:T_THJ2d" limited="true" range="-0.018 0.018" springlength="0" user="1231">
      <joint joint="robot0:THJ2" coef="-0.011"/>
    </fixed>
    <fixed name="robot0:T_THJ1r" limited="true" range="-0.018 0.018" springlength="0" user="1228">
      <joint joint="robot0:THJ1" coef="0.011"/>
    </fixed>
    <fixed name="robot0:T_THJ1l" limited="true" range="-0.018 0.018" springlength="0" user="1229">
      <joint joint="robot0:THJ1" coef="-0.011"/>
    </fixed>
    <fixed name="robot0:T_THJ0r" limited="true" range="-0.03 0.007" springlength="0" user="1226">
      <joint joint="robot0:THJ0" coef="0.009"/>
    </fixed>
    <fixed name="robot0:T_THJ0l" limited="true" range="-0.007 0.03" springlength="0" user="1227">
      <joint joint="robot0:THJ0" coef="-0.009"/>
    </fixed>
  </tendon>

  <actuator>
    <general name="ur10e/shoulder_pan" joint="ur10e/shoulder_pan_joint" ctrlrange="-6.28319 6.28319" ctrllimited="true" forcelimited="true" forcerange="-330 330" input="pos" biastype="affine" gainprm="8000" biasprm="0 -8000 -783.144"/>
    <general name="ur10e/shoulder_lift" joint="ur10e/shoulder_lift_joint" ctrlrange="-6.28319 6.28319" ctrllimited="true" forcelimited="true" forcerange="-330 330" input="pos" biastype="affine" gainprm="8000" biasprm="0 -8000 -288.055"/>
    <general name="ur10e/elbow" joint="ur10e/elbow_joint" ctrlrange="-3.14159 3.14159" ctrllimited="true" forcelimited="true" forcerange="-150 150" input="pos" biastype="affine" gainprm="8000" biasprm="0 -8000 -132.421"/>
    <general name="ur10e/wrist_1" joint="ur10e/wrist_1_joint" ctrlrange="-6.28319 6.28319" ctrllimited="true" forcelimited="true" forcerange="-56 56" input="pos" biastype="affine" gainprm="1500" biasprm="0 -1500 -24.301"/>
    <general name="ur10e/wrist_2" joint="ur10e/wrist_2_joint" ctrlrange="-6.28319 6.28319" ctrllimited="true" forcelimited="true" forcerange="-56 56" input="pos" biastype="affine" gainprm="1500" biasprm="0 -1500 -54.8179"/>
    <general name="ur10e/wrist_3" joint="ur10e/wrist_3_joint" ctrlrange="-6.28319 6.28319" ctrllimited="true" forcelimited="true" forcerange="-56 56" input="pos" biastype="affine" gainprm="1500" biasprm="0 -1500 -19.041"/>
    <general name="robot0:A_WRJ1" class="robot0:asset_class" joint="robot0:WRJ1" ctrlrange="-0.489 0.14" forcerange="-23.925 23.925" input="pos" biastype="affine" gainprm="25" biasprm="0 -25" user="2038"/>
    <general name="robot0:A_WRJ0" class="robot0:asset_class" joint="robot0:WRJ0" ctrlrange="-0.698 0.489" forcerange="-10.875 10.875" input="pos" biastype="affine" gainprm="25" biasprm="0 -25" user="2036"/>
    <general name="robot0:A_FFJ3" class="robot0:asset_class" joint="robot0:FFJ3" ctrlrange="-0.349 0.349" forcerange="-4.5 4.5" input="pos" biastype="affine" gainprm="5" biasprm="0 -5" user="2004"/>
    <general name="robot0:A_FFJ2" class="robot0:asset_class" joint="robot0:FFJ2" ctrlrange="0 1.571" forcerange="-4.5 4.5" input="pos" biastype="affine" gainprm="5" biasprm="0 -5" user="2002"/>
    <general name="robot0:A_FFJ1" class="robot0:asset_class" joint="robot0:FFJ1" ctrlrange="0 1.571" forcerange="-3.6225 3.6225" input="pos" biastype="affine" gainprm="5" biasprm="0 -5" user="2000"/>
    <general name="robot0:A_MFJ3" class="robot0:asset_class" joint="robot0:MFJ3" ctrlrange="-0.349 0.349" forcerange="-4.5 4.5" input="pos" biastype="affine" gainprm="5" biasprm="0 -5" user="2010"/>
    <general name="robot0:A_MFJ2" class="robot0:asset_class" joint="robot0:MFJ2" ctrlrange="0 1.571" forcerange="-4.5 4.5" input="pos" biastype="affine" gainprm="5" biasprm="0 -5" user="2008"/>
    <general name="robot0:A_MFJ1" class="robot0:asset_class" joint="robot0:MFJ1" ctrlrange="0 1.571" forcerange="-3.6225 3.6225" input="pos" biastype="affine" gainprm="5" biasprm="0 -5" user="2006"/>
    <general name="robot0:A_RFJ3" class="robot0:asset_class" joint="robot0:RFJ3" ctrlrange="-0.349 0.349" forcerange="-4.5 4.5" input="pos" biastype="affine" gainprm="5" biasprm="0 -5" user="2016"/>
    <general name="robot0:A_RFJ2" class="robot0:asset_class" joint="robot0:RFJ2" ctrlrange="0 1.571" forcerange="-4.5 4.5" input="pos" biastype="affine" gainprm="5" biasprm="0 -5" user="2014"/>
    <general name="robot0:A_RFJ1" class="robot0:asset_class" joint="robot0:RFJ1" ctrlrange="0 1.571" forcerange="-3.6225 3.6225" input="pos" biastype="affine" gainprm="5" biasprm="0 -5" user="2012"/>
    <general name="robot0:A_LFJ4" class="robot0:asset_class" joint="robot0:LFJ4" ctrlrange="0 0.785" forcerange="-4.5 4.5" input="pos" biastype="affine" gainprm="5" biasprm="0 -5" user="2024"/>
    <general name="robot0:A_LFJ3" class="robot0:asset_class" joint="robot0:LFJ3" ctrlrange="-0.349 0.349" forcerange="-4.5 4.5" input="pos" biastype="affine" gainprm="5" biasprm="0 -5" user="2022"/>
    <general name="robot0:A_LFJ2" class="robot0:asset_class" joint="robot0:LFJ2" ctrlrange="0 1.571" forcerange="-4.5 4.5" input="pos" biastype="affine" gainprm="5" biasprm="0 -5" user="2020"/>
    <general name="robot0:A_LFJ1" class="robot0:asset_class" joint="robot0:LFJ1" ctrlrange="0 1.571" forcerange="-3.6225 3.6225" input="pos" biastype="affine" gainprm="5" biasprm="0 -5" user="2018"/>
    <general name="robot0:A_THJ4" class="robot0:asset_class" joint="robot0:THJ4" ctrlrange="-1.047 1.047" forcerange="-11.861 11.861" input="pos" biastype="affine" gainprm="5" biasprm="0 -5" user="2034"/>
    <general name="robot0:A_THJ3" class="robot0:asset_class" joint="robot0:THJ3" ctrlrange="0 1.222" forcerange="-7.25 7.25" input="pos" biastype="affine" gainprm="5" biasprm="0 -5" user="2032"/>
    <general name="robot0:A_THJ2" class="robot0:asset_class" joint="robot0:THJ2" ctrlrange="-0.209 0.209" forcerange="-4.95 4.95" input="pos" biastype="affine" gainprm="5" biasprm="0 -5" user="2030"/>
    <general name="robot0:A_THJ1" class="robot0:asset_class" joint="robot0:THJ1" ctrlrange="-0.524 0.524" forcerange="-4.95 4.95" input="pos" biastype="affine" gainprm="5" biasprm="0 -5" user="2028"/>
    <general name="robot0:A_THJ0" class="robot0:asset_class" joint="robot0:THJ0" ctrlrange="-1.571 0" forcerange="-4.05 4.05" input="pos" biastype="affine" gainprm="5" biasprm="0 -5" user="2026"/>
  </actuator>

  <sensor>
    <jointpos joint="robot0:WRJ1" name="robot0:Sjp_WRJ1"/>
    <jointpos joint="robot0:WRJ0" name="robot0:Sjp_WRJ0"/>
    <jointpos joint="robot0:FFJ3" name="robot0:Sjp_FFJ3"/>
    <jointpos joint="robot0:FFJ2" name="robot0:Sjp_FFJ2"/>
    <jointpos joint="robot0:FFJ1" name="robot0:Sjp_FFJ1"/>
    <jointpos joint="robot0:FFJ0" name="robot0:Sjp_FFJ0"/>
    <jointpos joint="robot0:MFJ3" name="robot0:Sjp_MFJ3"/>
    <jointpos joint="robot0:MFJ2" name="robot0:Sjp_MFJ2"/>
    <jointpos joint="robot0:MFJ1" name="robot0:Sjp_MFJ1"/>
    <jointpos joint="robot0:MFJ0" name="robot0:Sjp_MFJ0"/>
    <jointpos joint="robot0:RFJ3" name="robot0:Sjp_RFJ3"/>
    <jointpos joint="robot0:RFJ2" name="robot0:Sjp_RFJ2"/>
    <jointpos joint="robot0:RFJ1" name="robot0:Sjp_RFJ1"/>
    <jointpos joint="robot0:RFJ0" name="robot0:Sjp_RFJ0"/>
    <jointpos joint="robot0:LFJ4" name="robot0:Sjp_LFJ4"/>
    <jointpos joint="robot0:LFJ3" name="robot0:Sjp_LFJ3"/>
    <jointpos joint="robot0:LFJ2" name="robot0:Sjp_LFJ2"/>
    <jointpos joint="robot0:LFJ1" name="robot0:Sjp_LFJ1"/>
    <jointpos joint="robot0:LFJ0" name="robot0:Sjp_LFJ0"/>
    <jointpos joint="robot0:THJ4" name="robot0:Sjp_THJ4"/>
    <jointpos joint="robot0:THJ3" name="robot0:Sjp_THJ3"/>
    <jointpos joint="robot0:THJ2" name="robot0:Sjp_THJ2"/>
    <jointpos joint="robot0:THJ1" name="robot0:Sjp_THJ1"/>
    <jointpos joint="robot0:THJ0" name="robot0:Sjp_THJ0"/>
    <touch site="robot0:Tch_fftip" name="robot0:ST_Tch_fftip"/>
    <touch site="robot0:Tch_mftip" name="robot0:ST_Tch_mftip"/>
    <touch site="robot0:Tch_rftip" name="robot0:ST_Tch_rftip"/>
    <touch site="robot0:Tch_lftip" name="robot0:ST_Tch_lftip"/>
    <touch site="robot0:Tch_thtip" name="robot0:ST_Tch_thtip"/>
  </sensor>
</mujoco>
