"""RPCL: reward and policy concurrent learning with a stereo utility (Tao & Cao).

Importing the package registers a gymnasium environment ``rpcl/<Robot>-v0`` for every
robot in the ``rpcl.robots`` entry-point group.
"""

from rpcl.envs import RobotEnv, register_envs

__version__ = "0.1.0"
__all__ = ["RobotEnv", "__version__", "register_envs"]

register_envs()
