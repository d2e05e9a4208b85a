"""`experiments/make_results_pages.py`: result files in, markdown pages out."""

from __future__ import annotations

import csv

from tests.conftest import experiment_script

HEADER = ["commander", "return", "return_ci95_low", "return_ci95_high", "leak_pct", "episodes"]
META = ["command", "conditions", "cpu_model", "cores", "torch", "platform", "source"]


def _write(path, rows):
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(HEADER + META)
        writer.writerows(rows)


def test_a_tiny_csv_becomes_a_table_with_its_hardware(tmp_path):
    pages = experiment_script("make_results_pages")
    machine = ["Example CPU 9000", "8", "2.13.0+cpu", "Linux-x86_64"]
    _write(
        tmp_path / "toy" / "duel.csv",
        [
            ["td3", "45.10", "44.1", "46.0", "3.1", "32", "swarm-marl eval RUN", "", *machine, "s"],
            ["random", "-7.5", "", "", "55", "32", "swarm-marl eval RUN", "", *machine, "s"],
        ],
    )
    assert pages.main(["--results", str(tmp_path)]) == 0
    page = (tmp_path / "toy.md").read_text()
    assert "| commander | return | leaked |" in page
    assert "| td3 | 45.10 [44.1, 46.0] | 3.1% |" in page  # as stored, not reformatted
    assert "| random | -7.5 | 55% |" in page
    assert "**Every row:** episodes 32." in page
    assert "**Hardware:** Example CPU 9000, 8 cores, torch 2.13.0+cpu, Linux-x86\\_64\n" in page
    assert "**Command:** `swarm-marl eval RUN`" in page
    assert "[`duel.csv`](toy/duel.csv)" in page
    assert "[toy](toy.md)" in (tmp_path / "index.md").read_text().lower()
    assert pages.main(["--results", str(tmp_path), "--check"]) == 0
    _write(
        tmp_path / "toy" / "duel.csv", [["td3", "1.0", "", "", "0", "4", "c", "", *machine, "s"]]
    )
    assert pages.main(["--results", str(tmp_path), "--check"]) == 1  # the page is stale


def test_transcribed_rows_say_the_hardware_is_as_stated(tmp_path):
    pages = experiment_script("make_results_pages")
    stated = ["not stated", "2", "2.13.0 (CPU build)", "not stated"]
    _write(tmp_path / "old" / "t.csv", [["h", "46.1", "", "", "2.6", "32", "c", "", *stated, "x"]])
    pages.main(["--results", str(tmp_path)])
    page = (tmp_path / "old.md").read_text()
    assert "**Hardware:** CPU model not stated, 2 cores, torch 2.13.0 (CPU build)\n" in page


def test_measured_results_record_their_hardware_and_command(tmp_path):
    result_files = experiment_script("result_files")
    path = result_files.write_results(
        tmp_path / "m" / "m.csv", [{"x": {"mean": 1.23456, "ci95": [1, 2]}}]
    )
    (row,) = csv.DictReader(path.open())
    assert (row["x_mean"], row["x_ci95_low"], row["x_ci95_high"]) == ("1.23456", "1", "2")
    assert row["cores"] and row["torch"] and row["cpu_model"] and row["command"]
    assert row["source"] == "measured"
    experiment_script("make_results_pages").main(["--results", str(tmp_path)])
    assert (
        f"{row['cpu_model']}, {row['cores']} cores, torch {row['torch']}"
        in (tmp_path / "m.md").read_text()
    )


def test_the_results_pages_are_generated_from_the_result_files():
    pages = experiment_script("make_results_pages")
    assert pages.main(["--check"]) == 0, "run python experiments/make_results_pages.py"
