"""Control laws and estimators, plain Python/numpy (no MuJoCo import): each sees the time and a state in the
robot's documented layout and returns motor torques, so the same code could drive hardware."""
