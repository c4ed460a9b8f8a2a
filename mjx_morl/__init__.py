"""mjx_morl: preference-conditioned multi-objective RL for T1 humanoid locomotion on MuJoCo MJX."""
