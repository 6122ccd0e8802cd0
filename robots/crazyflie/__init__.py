"""The Crazyflie 2.x-class quadrotor and its landing task."""
