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


def test_the_script_replaces_only_the_given_environments_rows():
    """scripts/env_baselines.py --env ID --doc: the other rows and their footer stay (narrowed to the rows they still
    describe), the new rows go in ALL_ENV_IDS order with a footer of their own; a rerun of the same --env replaces
    its part again."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "scripts" / "env_baselines.py"
    spec = importlib.util.spec_from_file_location("env_baselines", path)
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    row = {"mean_return": 1.0, "std_return": 0.0, "max_return": 4000.0, "success_rate": 1.0, "fell": 0.0,
           "mean_length_s": 4.0}
    old = script.table([{**row, "env": "cubli_mj/CubliBalance-v0", "controller": "linear"},
                        {**row, "env": "cubli_mj/KugleBalance-v0", "controller": "smc"}]) + "\n\nwhole-table note."
    new = [{**row, "env": "cubli_mj/CubliJumpUp-v0", "controller": "jump-up"}]
    merged = script.merged_block(old, new, "Rows of `cubli_mj/CubliJumpUp-v0`: jump note.",
                                 {"cubli_mj/CubliJumpUp-v0"})
    lines = merged.splitlines()
    assert [ln.split("`")[1] for ln in lines[2:5]] == ["cubli_mj/CubliBalance-v0", "cubli_mj/KugleBalance-v0",
                                                       "cubli_mj/CubliJumpUp-v0"]
    assert lines[6] == ("Rows of `cubli_mj/CubliBalance-v0`, `cubli_mj/KugleBalance-v0`: (a run of every id the "
                        "script then had) whole-table note.") and lines[8].endswith("jump note.")
    again = script.merged_block(merged, new, "Rows of `cubli_mj/CubliJumpUp-v0`: second.", {"cubli_mj/CubliJumpUp-v0"})
    assert again == merged.replace("jump note.", "second.")
    kugle = script.merged_block(again, [], "Rows of `cubli_mj/KugleBalance-v0`: k.", {"cubli_mj/KugleBalance-v0"})
    assert "smc" not in kugle and "Rows of `cubli_mj/CubliBalance-v0`: (a run" in kugle


def test_the_docs_table_has_every_controller_on_every_environment():
    """docs/envs.md's baselines: a row for every shipped controller of each registered id's robot, or the footer
    says it does not apply there."""
    import re
    from pathlib import Path

    import cubli_mj
    from cubli_mj.envs import ALL_ENV_IDS, get_task

    docs = (Path(__file__).resolve().parents[1] / "docs" / "envs.md").read_text()
    block = docs[docs.index("<!-- baselines -->"):docs.index("<!-- /baselines -->")]
    rows = set(re.findall(r"^\| `([^`]+)` \| `([^`]+)` \|", block, re.M))
    left_out = set((e, c) for c, e in re.findall(r"`([^`]+)` on `([^`]+)`", block))
    assert left_out == {("cubli_mj/CubliJumpUp-v0", "edge-lqr")} and not rows & left_out
    assert rows | left_out == {(e, c) for e in ALL_ENV_IDS for c in cubli_mj.list_controllers(get_task(e).robot)}
