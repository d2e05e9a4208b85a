"""The configuration folders ship inside the wheel and resolve by bare name."""

import tomllib
from pathlib import Path

from swarm_marl.paths import CONFIG_FOLDERS, available_names, resolve_config_path

ROOT = Path(__file__).resolve().parents[1]


def test_every_config_folder_is_force_included_in_the_wheel():
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    include = pyproject["tool"]["hatch"]["build"]["targets"]["wheel"]["force-include"]
    for folder in CONFIG_FOLDERS:
        assert include[folder] == f"swarm_marl/_shipped/{folder}"
        assert (ROOT / folder).is_dir()


def test_console_script_points_at_the_cli():
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert pyproject["project"]["scripts"]["swarm-marl"] == "swarm_marl.cli:main"


def test_bare_names_and_paths_resolve():
    assert "paper_s1" in available_names("envs")
    assert resolve_config_path("envs", "paper_s1").name == "paper_s1.yaml"
    assert resolve_config_path("envs", ROOT / "envs" / "paper_s2.yaml").is_file()
    assert resolve_config_path("envs", "missing_scenario") is None
