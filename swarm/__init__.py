"""swarm: the lab — simulated hardware, the 2-D world, episode runner, scenarios, PettingZoo env, experiments."""
