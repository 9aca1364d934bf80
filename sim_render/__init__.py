"""sim_render: the pybullet warehouse world, LED towers, cameras, lighting/reflection/sensor effects, ground truth."""
