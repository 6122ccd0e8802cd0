"""The planar walker of the DeepMind Control Suite (model loaded from the dm-control package)."""
