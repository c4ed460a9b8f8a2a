<!-- The T1 on rough ground: a 20 m x 20 m heightfield (assets/rough_terrain.png, from make_terrain.py)
     spanning -3 cm to +3 cm around z = 0. -->
<mujoco model="booster_t1 rough">
  <include file="t1.xml"/>
  <statistic center="0 0 0.5" extent="1.2"/>
  <visual>
    <headlight diffuse="0.7 0.7 0.7" ambient="0.3 0.3 0.3"/>
    <global azimuth="140" elevation="-20" offwidth="1280" offheight="720"/>
  </visual>
  <asset>
    <hfield name="terrain" file="assets/rough_terrain.png" size="10 10 0.06 0.1"/>
    <material name="ground" rgba="0.55 0.5 0.45 1"/>
  </asset>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="hfield" hfield="terrain" pos="0 0 -0.03" material="ground" priority="1"
      friction="1.0" contype="1" conaffinity="2" condim="3"/>
  </worldbody>
  <keyframe>
    <key name="home" qpos="0 0 0.695 1 0 0 0  -0.2 0 0 0.4 -0.2 0  -0.2 0 0 0.4 -0.2 0"/>
  </keyframe>
</mujoco>
