"""The cart-pole: gymnasium's CartPole physics as a MuJoCo model."""
