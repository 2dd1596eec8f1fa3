"""The wheel brakes of the Cubli on a floor: a friction brake per wheel, commanded by the controller and applied at
every dynamics evaluation (the torque law is ``plant.BrakeSettings``: ``[brake]`` of ``models/cubli.toml``).

A brake is not a motor: the motor's 0.5 N m would take 0.13 s to stop a wheel at 525 rad/s, while a jump needs the
wheel's momentum handed to the cube in milliseconds (docs/cubli-contact.md). So the brake is its own torque on the
wheel's hinge, opposing the wheel's rate relative to the structure, limited to T_b, and engaged over t_e; as a
joint torque its reaction acts on the structure, as the motor's does. It is evaluated at each RK4 stage with that
stage's wheel rate and time (the callback runs where the runner's constraints run, after the controller), so the
stick's stiffness is integrated as the physics is, not held over a step.

The command is the controller's: a controller that brakes has an attribute ``brake``, three numbers in [0, 1] (0
released, 1 applied) it sets at each control tick (``controllers/cubli/jump.py``); the runner's zero-order hold
then holds them as it holds the motor torques. The robot spec installs the brakes only for such a controller.
"""

from __future__ import annotations

from cubli_mj.params import ParamError
from cubli_mj.robots.cubli_contact.plant import BrakeSettings

#: the wheels' hinge joints, in the order of the brake commands
WHEEL_JOINTS = ("wheel_1", "wheel_2", "wheel_3")


class WheelBrakes:
    """The three brakes of a run: ``(m, d)`` writes their torques into ``d.qfrc_applied`` at the wheels' degrees of
    freedom; ``record(d, out)`` writes the same torques (MuJoCo's joint-space layout, nv entries) for the run's
    trajectory; ``reset()`` releases them (the runner calls it at the start of each run)."""

    def __init__(self, settings: BrakeSettings, model, source):
        self.settings = settings
        self.source = source  # what has the command: an object with an attribute ``brake`` (3 numbers in [0, 1])
        self.dofs = [int(model.jnt_dofadr[model.joint(name).id]) for name in WHEEL_JOINTS]
        self.command = [0.0, 0.0, 0.0]
        self.engaged = [0.0, 0.0, 0.0]  # the engagement when the command last changed
        self.since = [0.0, 0.0, 0.0]  # when it changed [s]

    @property
    def native(self):
        """A fleet steps its runs on MuJoCo's threads and needs a constraint as native code; the brakes are Python
        (per RK4 stage, per run), so a fleet of a braking controller is refused here, in one line."""
        raise ParamError("the wheel brakes run in Python at every RK4 stage, which a fleet's threads cannot call: run "
                         "a braking controller (jump-up) on the single path, cubli_mj.make")

    def reset(self) -> None:
        self.command[:] = [0.0, 0.0, 0.0]
        self.engaged[:] = [0.0, 0.0, 0.0]
        self.since[:] = [0.0, 0.0, 0.0]

    def engagement(self, k: int, t: float) -> float:
        """Brake ``k``'s engagement at the time ``t`` under its current command."""
        return self.settings.engagement(self.engaged[k], self.command[k], t - self.since[k])

    def _update(self, t: float) -> None:
        command = self.source.brake
        for k in range(3):
            c = float(command[k])
            if c != self.command[k]:
                self.engaged[k] = self.engagement(k, t)
                self.command[k], self.since[k] = c, t

    def torques(self, t: float, qvel) -> list[float]:
        """The three brake torques [N m] at the time ``t`` with the wheel rates of ``qvel``."""
        s = self.settings
        return [s.torque(self.engagement(k, t), qvel[dof]) for k, dof in enumerate(self.dofs)]

    def __call__(self, m, d) -> None:
        t = d.time
        self._update(t)
        qvel, qfrc = d.qvel, d.qfrc_applied
        for k, dof in enumerate(self.dofs):
            qfrc[dof] = self.settings.torque(self.engagement(k, t), qvel[dof])

    def record(self, d, out) -> None:
        """The torques in force at ``d``'s time and state into ``out`` (nv; zero but at the wheels)."""
        out[:] = 0.0
        for dof, tau in zip(self.dofs, self.torques(d.time, d.qvel)):
            out[dof] = tau
