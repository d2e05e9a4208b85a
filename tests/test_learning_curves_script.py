"""The figure of `experiments/learning_curves.py`: one panel per variant."""

from __future__ import annotations

from tests.conftest import experiment_script


def _points(variant: str, stage: int, returns: list[float]) -> list[dict]:
    return [
        {"variant": variant, "seed": 0, "stage": stage, "train_seconds": 60.0 * (i + 1),
         "eval_return": value}
        for i, value in enumerate(returns)
    ]  # fmt: skip


def test_every_variant_gets_a_panel_with_its_paper_s1_stage(tmp_path):
    script = experiment_script("learning_curves")
    s1_only = next(iter(script.CURRICULA))  # paper_s1 is its stage 0
    curves = [
        *_points(script.DEFAULT, 0, [49.0]),  # the easy stage: not drawn
        *_points(script.DEFAULT, 1, [44.0, 45.0]),
        *_points(s1_only, 0, [43.0, 44.0, 46.0]),
    ]
    path = tmp_path / "curves.png"
    figure = script.plot(curves, path, heuristic=45.5)
    assert path.stat().st_size > 0
    default_panel, s1_panel = (axis for axis in figure.axes if axis.get_visible())
    assert default_panel.get_title() == script.DEFAULT
    assert [list(line.get_ydata()) for line in default_panel.lines[:1]] == [[44.0, 45.0]]
    own = [list(line.get_ydata()) for line in s1_panel.lines if line.get_color() != "0.75"]
    assert [43.0, 44.0, 46.0] in own  # its own seed, drawn from stage 0
    assert any(list(line.get_ydata()) == [45.5, 45.5] for line in s1_panel.lines)
