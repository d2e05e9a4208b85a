"""Where the shipped configuration folders (`envs/`, `agents/`, `curricula/`) live.

In a source checkout they sit at the repository root; in an installed wheel they are
copied to `swarm_marl/_shipped/` (see `pyproject.toml`). A bare name such as
`paper_s1` resolves to `<folder>/paper_s1.yaml`; anything with a suffix or a path
separator is taken as a path.
"""

from __future__ import annotations

from pathlib import Path

CONFIG_FOLDERS = ("envs", "agents", "curricula")
_PACKAGE_DIR = Path(__file__).resolve().parent


def config_dirs(folder: str) -> list[Path]:
    """Existing directories holding the shipped `folder`, wheel copy first."""
    if folder not in CONFIG_FOLDERS:
        raise ValueError(f"unknown config folder {folder!r}; expected one of {CONFIG_FOLDERS}")
    candidates = [_PACKAGE_DIR / "_shipped" / folder, _PACKAGE_DIR.parent / folder]
    return [path for path in candidates if path.is_dir()]


def available_names(folder: str) -> list[str]:
    """Bare names of the YAML files shipped in `folder`, sorted."""
    names = {path.stem for d in config_dirs(folder) for path in d.glob("*.yaml")}
    return sorted(names)


def resolve_config_path(folder: str, name_or_path: str | Path) -> Path | None:
    """Path of a bare name in `folder`, or the given path if it exists; else None."""
    text = str(name_or_path)
    looks_like_path = (
        isinstance(name_or_path, Path) or "/" in text or text.endswith((".yaml", ".yml"))
    )
    if looks_like_path:
        path = Path(text).expanduser()
        return path if path.is_file() else None
    for directory in config_dirs(folder):
        path = directory / f"{text}.yaml"
        if path.is_file():
            return path
    return None
