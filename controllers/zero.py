"""The ``none`` controller: zero torque on every motor (open loop)."""


class ZeroTorque:
    name = "none"

    def __init__(self, n_motors: int):
        self._out = [0.0] * n_motors

    def reset(self) -> None:
        pass

    def __call__(self, t, *state):  # any state layout: (qpos, qvel), or a robot's model state
        return self._out
