"""The comparison of `experiments/same_weights.py` (weights trained at several commits)."""

from __future__ import annotations

import torch

from tests.conftest import experiment_script


def _run(folder, weights: dict[str, torch.Tensor], returns: list[float]):
    folder.mkdir()
    torch.save({"actor": weights}, folder / "policy.pt")
    lines = [
        "frames,key,value",
        *(f"{8192 * (i + 1)},eval/return,{v}" for i, v in enumerate(returns)),
    ]
    (folder / "metrics.csv").write_text("\n".join(lines) + "\n")
    return folder


def test_runs_are_compared_tensor_by_tensor_with_the_first(tmp_path):
    script = experiment_script("same_weights")
    weights = {"w": torch.arange(4.0), "mask": torch.tensor([True, False])}
    moved = {"w": torch.arange(4.0) + torch.tensor([0, 0, 0, 0.5]), "mask": weights["mask"]}
    flipped = {"w": weights["w"], "mask": torch.tensor([True, True])}
    runs = {
        ("A", "a" * 40): _run(tmp_path / "a", weights, [48.0, 32.5]),
        ("B", "b" * 40): _run(
            tmp_path / "b", {k: v.clone() for k, v in weights.items()}, [48.0, 32.5]
        ),
        ("C", "c" * 40): _run(tmp_path / "c", moved, [48.0, 32.0]),
        ("D", "d" * 40): _run(tmp_path / "d", flipped, [48.0]),
    }
    rows = {row["commit"]: row for row in script.compare(runs)}
    assert rows["B"]["bit_identical"] and rows["B"]["max_abs_weight_difference"] == 0.0
    assert rows["B"]["resolved"] == "bbbbbbb" and rows["B"]["frames"] == 16384
    assert not rows["C"]["bit_identical"]
    assert rows["C"]["max_abs_weight_difference"] == 0.5
    assert rows["C"]["eval_returns"] == "48.000 32.000"
    assert not rows["D"]["bit_identical"] and rows["D"]["max_abs_weight_difference"] == 1.0
