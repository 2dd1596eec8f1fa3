"""The 6-DOF reaction-wheel pendulum of Bobrow & Pereira da Silva (ABCM 2015): parameters (plant.py), MJCF and
URDF builders, the paper's Euler-angle model and a Newton-Euler cross-check model, state conventions,
cross-checks and the paper's experiments."""
