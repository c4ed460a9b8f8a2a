<!-- Booster T1 for locomotion, written for mjx_morl.
     Masses, inertias, body offsets, joint axes and ranges: the T1 figures (Menagerie booster_t1, Apache-2.0).
     Torque limits: Booster Gym's URDF efforts. Only the 12 leg joints move; head, arms and waist are
     welded in the home pose and fused into Trunk by the compiler (fusestatic), so MJX sees 13 bodies.
     Primitive geoms only; only the 8 foot spheres collide (with the floor), for MJX speed. -->
<mujoco model="booster_t1">
  <compiler angle="radian" autolimits="true" fusestatic="true"/>
  <option timestep="0.002" iterations="3" ls_iterations="5" integrator="Euler">
    <flag eulerdamp="disable"/>
  </option>

  <default>
    <default class="t1">
      <geom contype="0" conaffinity="0" group="2" rgba="0.7 0.7 0.75 1"/>
      <joint armature="0.005" damping="0.0"/>
      <site size="0.01" group="5" rgba="1 0 0 1"/>
      <default class="foot_sphere">
        <geom type="sphere" size="0.01" contype="2" conaffinity="1" condim="3" group="3" friction="0.1"/>
      </default>
      <default class="hip_pitch"><joint axis="0 1 0" range="-1.8 1.57"/><motor ctrlrange="-45 45"/></default>
      <default class="hip_roll"><joint axis="1 0 0"/><motor ctrlrange="-30 30"/></default>
      <default class="hip_yaw"><joint axis="0 0 1" range="-1 1"/><motor ctrlrange="-30 30"/></default>
      <default class="knee"><joint axis="0 1 0" range="0 2.34"/><motor ctrlrange="-60 60"/></default>
      <default class="ankle_pitch"><joint axis="0 1 0" range="-0.87 0.35"/><motor ctrlrange="-24 24"/></default>
      <default class="ankle_roll"><joint axis="1 0 0" range="-0.44 0.44"/><motor ctrlrange="-15 15"/></default>
    </default>
  </default>

  <worldbody>
    <body name="Trunk" pos="0 0 0.7" childclass="t1">
      <freejoint name="root"/>
      <inertial pos="0.0551365 -1.42058e-06 0.105062" quat="0.99996 1.40561e-05 -0.00899532 -1.39249e-05"
        mass="11.7" diaginertia="0.0915404 0.0767787 0.0556055"/>
      <site name="imu"/>
      <geom type="box" size="0.075 0.1 0.15" pos="0.06 0 0.12"/>
      <body name="H1" pos="0.0625 0 0.243">
        <inertial pos="-0.000508 -0.001403 0.057432" quat="0.763881 -0.0132172 0.00173419 0.645219" mass="0.44391"
          diaginertia="0.000241549 0.00022351 0.000149941"/>
        <body name="H2" pos="0 0 0.06185">
          <inertial pos="0.007802 0.001262 0.098631" quat="0.988453 0.106172 -0.0745686 -0.0782786" mass="0.631019"
            diaginertia="0.00203553 0.00192467 0.00172381"/>
          <geom type="sphere" size="0.08" pos="0.01 0 0.11"/>
        </body>
      </body>
      <!-- Arms welded at shoulder roll -/+1.4 and elbow yaw -/+0.4 (the standing pose), baked into the body quats. -->
      <body name="AL1" pos="0.0575 0.1063 0.219" quat="1 0 0.000440565 0">
        <inertial pos="-0.000677 0.044974 0" quat="0.50423 0.495734 -0.50423 0.495734" mass="0.53"
          diaginertia="0.001367 0.00129329 0.000292711"/>
        <body name="AL2" pos="0 0.047 0" quat="0.764842 -0.644218 0 0">
          <inertial pos="0.003862 0.037976 0" quat="0.487991 0.511727 -0.487991 0.511727" mass="0.16"
            diaginertia="0.000401 0.00034538 0.00017662"/>
          <body name="AL3" pos="0.00025 0.0605 0">
            <inertial pos="0 0.085353 -9.9e-05" quat="0.70641 0.707803 0 0" mass="1.02"
              diaginertia="0.012869 0.012798 0.000620953"/>
            <geom type="cylinder" size="0.03 0.075" pos="0 0.05 0" quat="0.707105 0.707108 0 0"/>
            <body name="left_hand_link" pos="0 0.1471 0" quat="0.980067 0 0 -0.198669">
              <inertial pos="-0.000108 0.109573 0.000591" quat="0.707866 0.706347 -5.22939e-05 -0.000214913"
                mass="0.327214" diaginertia="0.008159 0.00813104 0.000214962"/>
              <geom type="cylinder" size="0.03 0.0875" pos="0 0.13 0" quat="0.707105 0.707108 0 0"/>
            </body>
          </body>
        </body>
      </body>
      <body name="AR1" pos="0.0575 -0.1063 0.219" quat="1 0 0.000440565 0">
        <inertial pos="-0.000677 -0.044974 0" quat="0.50423 0.495734 -0.50423 0.495734" mass="0.53"
          diaginertia="0.001367 0.00129329 0.000292711"/>
        <body name="AR2" pos="0 -0.047 0" quat="0.764842 0.644218 0 0">
          <inertial pos="0.003862 -0.037976 0" quat="0.511727 0.487991 -0.511727 0.487991" mass="0.16"
            diaginertia="0.000401 0.00034538 0.00017662"/>
          <body name="AR3" pos="0.00025 -0.0605 0">
            <inertial pos="0 -0.085353 -9.9e-05" quat="0.707803 0.70641 0 0" mass="1.02"
              diaginertia="0.012869 0.012798 0.000620953"/>
            <geom type="cylinder" size="0.03 0.075" pos="0 -0.05 0" quat="0.707105 0.707108 0 0"/>
            <body name="right_hand_link" pos="0 -0.1471 0" quat="0.980067 0 0 0.198669">
              <inertial pos="-0.000108 -0.109573 0.000591" quat="0.706347 0.707866 0.000214913 5.22939e-05"
                mass="0.327214" diaginertia="0.008159 0.00813104 0.000214962"/>
              <geom type="cylinder" size="0.03 0.0875" pos="0 -0.13 0" quat="0.707105 0.707108 0 0"/>
            </body>
          </body>
        </body>
      </body>
      <body name="Waist" pos="0.0625 0 -0.1155">
        <inertial pos="0.002284 3e-06 0.007301" quat="0.983649 0.000360386 -0.180076 0.00269791" mass="2.581"
          diaginertia="0.00536742 0.005299 0.00474258"/>
        <body name="Hip_Pitch_Left" pos="0 0.106 0">
          <inertial pos="0.000534 -0.007296 -0.018083" quat="0.975141 0.2211 0.0145808 0.0017406" mass="1.021"
            diaginertia="0.00180547 0.00145926 0.00125327"/>
          <joint name="Left_Hip_Pitch" class="hip_pitch"/>
          <body name="Hip_Roll_Left" pos="0 0 -0.02">
            <inertial pos="0.001101 2.4e-05 -0.05375" quat="0.707081 -0.00599604 -0.00599604 0.707081" mass="0.385"
              diaginertia="0.001743 0.00151729 0.000514712"/>
            <joint name="Left_Hip_Roll" class="hip_roll" range="-0.2 1.57"/>
            <body name="Hip_Yaw_Left" pos="0 0 -0.081854">
              <inertial pos="-0.007233 0.000206 -0.089184" quat="0.696808 -0.033953 -0.0315708 0.715758" mass="2.166"
                diaginertia="0.0257334 0.0253024 0.00259215"/>
              <joint name="Left_Hip_Yaw" class="hip_yaw"/>
              <geom type="cylinder" size="0.05 0.08"/>
              <body name="Shank_Left" pos="-0.014 0 -0.134">
                <inertial pos="-0.006012 0.000259 -0.124318" quat="0.997573 0.00144024 -0.023949 0.0653706" mass="1.73"
                  diaginertia="0.0346951 0.0345375 0.00185844"/>
                <joint name="Left_Knee_Pitch" class="knee"/>
                <geom type="cylinder" size="0.05 0.075" pos="0 0 -0.12"/>
                <body name="Ankle_Cross_Left" pos="0 0 -0.28">
                  <inertial pos="-0.003722 0 -0.007981" quat="0.443136 0.551027 0.551027 0.443136" mass="0.073"
                    diaginertia="2.9e-05 2.56589e-05 1.13411e-05"/>
                  <joint name="Left_Ankle_Pitch" class="ankle_pitch"/>
                  <body name="left_foot_link" pos="0 0.00025 -0.012">
                    <inertial pos="-0.000249 0 -0.00914" quat="0 0.620755 0 0.784005" mass="0.685"
                      diaginertia="0.00269786 0.002385 0.00218714"/>
                    <joint name="Left_Ankle_Roll" class="ankle_roll"/>
                    <geom type="box" size="0.1115 0.05 0.015" pos="0.01 0 -0.015"/>
                    <site name="left_foot"/>
                    <geom name="left_foot_1" class="foot_sphere" pos="0.1015 0.04 -0.02"/>
                    <geom name="left_foot_2" class="foot_sphere" pos="0.1015 -0.04 -0.02"/>
                    <geom name="left_foot_3" class="foot_sphere" pos="-0.1015 0.04 -0.02"/>
                    <geom name="left_foot_4" class="foot_sphere" pos="-0.1015 -0.04 -0.02"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
        <body name="Hip_Pitch_Right" pos="0 -0.106 0">
          <inertial pos="0.000534 0.007514 -0.018082" quat="0.973446 -0.228403 0.0147148 -0.00419349" mass="1.021"
            diaginertia="0.00180552 0.0014632 0.00124928"/>
          <joint name="Right_Hip_Pitch" class="hip_pitch"/>
          <body name="Hip_Roll_Right" pos="0 0 -0.02">
            <inertial pos="0.001099 2.4e-05 -0.053748" quat="0.707081 -0.00599604 -0.00599604 0.707081" mass="0.385"
              diaginertia="0.001743 0.00151729 0.000514712"/>
            <joint name="Right_Hip_Roll" class="hip_roll" range="-1.57 0.2"/>
            <body name="Hip_Yaw_Right" pos="0 0 -0.081854">
              <inertial pos="-0.007191 -0.000149 -0.08922" quat="0.714468 -0.0315638 -0.0336391 0.698146" mass="2.17"
                diaginertia="0.0257623 0.0253298 0.00259389"/>
              <joint name="Right_Hip_Yaw" class="hip_yaw"/>
              <geom type="cylinder" size="0.05 0.08"/>
              <body name="Shank_Right" pos="-0.014 0 -0.134">
                <inertial pos="-0.005741 -0.000541 -0.122602" quat="0.99926 -0.000580963 -0.023461 -0.0304754" mass="1.79"
                  diaginertia="0.0351717 0.0349574 0.00196589"/>
                <joint name="Right_Knee_Pitch" class="knee"/>
                <geom type="cylinder" size="0.05 0.075" pos="0 0 -0.12"/>
                <body name="Ankle_Cross_Right" pos="0 0 -0.28">
                  <inertial pos="-0.003722 0 -0.007981" quat="0.443136 0.551027 0.551027 0.443136" mass="0.073"
                    diaginertia="2.9e-05 2.56589e-05 1.13411e-05"/>
                  <joint name="Right_Ankle_Pitch" class="ankle_pitch"/>
                  <body name="right_foot_link" pos="0 -0.00025 -0.012">
                    <inertial pos="-0.000248 0 -0.00914" quat="0 0.620755 0 0.784005" mass="0.685"
                      diaginertia="0.00269786 0.002385 0.00218714"/>
                    <joint name="Right_Ankle_Roll" class="ankle_roll"/>
                    <geom type="box" size="0.1115 0.05 0.015" pos="0.01 0 -0.015"/>
                    <site name="right_foot"/>
                    <geom name="right_foot_1" class="foot_sphere" pos="0.1015 0.04 -0.02"/>
                    <geom name="right_foot_2" class="foot_sphere" pos="0.1015 -0.04 -0.02"/>
                    <geom name="right_foot_3" class="foot_sphere" pos="-0.1015 0.04 -0.02"/>
                    <geom name="right_foot_4" class="foot_sphere" pos="-0.1015 -0.04 -0.02"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="Left_Hip_Pitch" joint="Left_Hip_Pitch" class="hip_pitch"/>
    <motor name="Left_Hip_Roll" joint="Left_Hip_Roll" class="hip_roll"/>
    <motor name="Left_Hip_Yaw" joint="Left_Hip_Yaw" class="hip_yaw"/>
    <motor name="Left_Knee_Pitch" joint="Left_Knee_Pitch" class="knee"/>
    <motor name="Left_Ankle_Pitch" joint="Left_Ankle_Pitch" class="ankle_pitch"/>
    <motor name="Left_Ankle_Roll" joint="Left_Ankle_Roll" class="ankle_roll"/>
    <motor name="Right_Hip_Pitch" joint="Right_Hip_Pitch" class="hip_pitch"/>
    <motor name="Right_Hip_Roll" joint="Right_Hip_Roll" class="hip_roll"/>
    <motor name="Right_Hip_Yaw" joint="Right_Hip_Yaw" class="hip_yaw"/>
    <motor name="Right_Knee_Pitch" joint="Right_Knee_Pitch" class="knee"/>
    <motor name="Right_Ankle_Pitch" joint="Right_Ankle_Pitch" class="ankle_pitch"/>
    <motor name="Right_Ankle_Roll" joint="Right_Ankle_Roll" class="ankle_roll"/>
  </actuator>
</mujoco>
