"""MountainCar: gymnasium's own environments behind the task interface (no rigid-body model)."""
