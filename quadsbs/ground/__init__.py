"""The controller's view of the ground: the blind plane estimate, footholds from a height map, and the
wait for a late touch-down. The simulated ground itself is ``quadsbs.sim.terrain``."""
