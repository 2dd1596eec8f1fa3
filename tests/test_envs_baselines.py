"""The shipped controllers as policies (cubli_mj/envs/baselines.py): the velocity LQR given the episode's command
tracks it (a success), zero torque falls."""

from __future__ import annotations

from cubli_mj.envs.baselines import evaluate


def test_velocity_lqr_tracks_the_command_and_zero_torque_falls():
    tracked = evaluate("cubli_mj/KugleVelocity-v0", "velocity-lqr", episodes=1, seed=2)
    assert tracked["success_rate"] == 1.0 and tracked["fell"] == 0.0 and abs(tracked["mean_length_s"] - 5.0) < 1e-9
    assert 0.9 * tracked["max_return"] < tracked["mean_return"] <= tracked["max_return"]
    held = evaluate("cubli_mj/KugleVelocity-v0", "smc", episodes=1, seed=2)  # balances, holds the ball still
    assert held["fell"] == 0.0 and held["success_rate"] == 0.0 and held["mean_return"] < tracked["mean_return"]
    fallen = evaluate("cubli_mj/CubliBalance-v0", "none", episodes=2, seed=0)
    assert fallen["fell"] == 1.0 and fallen["success_rate"] == 0.0 and fallen["mean_length_s"] < 5.0
