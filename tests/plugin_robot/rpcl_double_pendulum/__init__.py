"""A double pendulum balanced upright: the harness's test of a robot defined outside robots/."""
