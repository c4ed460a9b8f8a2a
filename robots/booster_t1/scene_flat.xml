<!-- The T1 on a flat floor. The floor has priority, so its friction (randomized by the env) is the contact friction. -->
<mujoco model="booster_t1 flat">
  <include file="t1.xml"/>
  <statistic center="0 0 0.5" extent="1.2"/>
  <visual>
    <headlight diffuse="0.7 0.7 0.7" ambient="0.3 0.3 0.3"/>
    <global azimuth="140" elevation="-20" offwidth="1280" offheight="720"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.85 0.85 0.85" rgb2="0.7 0.7 0.7" width="256" height="256"/>
    <material name="grid" texture="grid" texrepeat="1 1" texuniform="true"/>
  </asset>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="grid" priority="1" friction="1.0"
      contype="1" conaffinity="2" condim="3"/>
  </worldbody>
  <keyframe>
    <key name="home" qpos="0 0 0.665 1 0 0 0  -0.2 0 0 0.4 -0.2 0  -0.2 0 0 0.4 -0.2 0"/>
  </keyframe>
</mujoco>
