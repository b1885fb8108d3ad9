"""The simulated BARD world: world files, pymunk physics, IR model, SimRobot."""
