"""YAML loading, bare-name resolution and `key.sub=value` overrides."""

from __future__ import annotations

import copy
import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ValidationError

from swarm_marl.config.schema import ScenarioConfig, safe_name
from swarm_marl.paths import available_names, resolve_config_path

MAX_ALIASED_NODES = 10_000
"""The most nodes that aliases (`*name`) may repeat in one document, counted expanded (an
alias of a node holding aliases repeats all they repeat). Shipped configs use no aliases;
the limit stops an alias bomb (nested aliases that double at every level) while the
document is read, before it costs memory."""


class YAMLRefusedError(yaml.YAMLError):
    """A YAML document refused before it is built: a recursive alias, aliases that
    repeat more than `MAX_ALIASED_NODES` nodes, or nesting too deep to read."""


class _Loader(yaml.SafeLoader):
    """YAML 1.1's safe loader, reading `1e-4` (no dot) as a float as YAML 1.2 does, and
    refusing recursive aliases and alias bombs (`YAMLRefusedError`)."""

    def __init__(self, stream: Any) -> None:
        super().__init__(stream)
        self._open_anchors: set[str] = set()  # anchors of nodes still being composed
        self._sizes: dict[int, int] = {}  # id(node) -> its node count, aliases expanded
        self._aliased = 0  # nodes repeated by aliases so far

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            line = event.start_mark.line + 1
            if event.anchor in self._open_anchors:
                raise YAMLRefusedError(
                    f"line {line}: alias *{event.anchor} refers to a node that contains it "
                    "(recursive aliases are not allowed)"
                )
            node = super().compose_node(parent, index)  # an undefined alias: PyYAML's error
            self._aliased += self._sizes[id(node)]
            if self._aliased > MAX_ALIASED_NODES:
                raise YAMLRefusedError(
                    f"line {line}: aliases repeat more than {MAX_ALIASED_NODES} nodes (an "
                    "alias bomb?); write the values out instead of aliasing them"
                )
            return node
        anchor = self.peek_event().anchor
        if anchor is not None:
            self._open_anchors.add(anchor)
        node = super().compose_node(parent, index)
        self._open_anchors.discard(anchor)
        children: list[Any] = []
        if isinstance(node, yaml.SequenceNode):
            children = node.value
        elif isinstance(node, yaml.MappingNode):
            children = [part for pair in node.value for part in pair]
        self._sizes[id(node)] = 1 + sum(self._sizes[id(child)] for child in children)
        return node


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def load_yaml_text(text: str) -> Any:
    """Parse YAML (config files and `--set` values) with `_Loader`."""
    try:
        return yaml.load(text, Loader=_Loader)  # a SafeLoader subclass: no arbitrary objects
    except RecursionError:
        raise YAMLRefusedError("nested too deeply to read") from None


class ConfigError(ValueError):
    """A configuration problem; the message names the key and what is allowed."""


def describe_yaml_error(exc: yaml.YAMLError) -> str:
    """A YAML error on one line: `line L, column C: problem` (PyYAML's spans several)."""
    if isinstance(exc, yaml.MarkedYAMLError) and exc.problem:
        mark = exc.problem_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        context = f" ({exc.context})" if exc.context else ""
        return f"{where}{exc.problem}{context}"
    return " ".join(str(exc).split())


def read_yaml(path: Path) -> dict[str, Any]:
    """Read a YAML mapping, with a clear error for anything else."""
    try:
        data = load_yaml_text(path.read_text())
    except YAMLRefusedError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {describe_yaml_error(exc)}") from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot be read ({exc})") from exc
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: top level must be a mapping, got {type(data).__name__}")
    return data


def parse_override(text: str) -> tuple[list[str], Any]:
    """Split `"a.b.0.c=value"` into its key path and a YAML-parsed value."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError(f"override {text!r}: expected key.sub=value")
    try:
        value = load_yaml_text(raw) if raw.strip() else None
    except yaml.YAMLError as exc:
        message = describe_yaml_error(exc)
        raise ConfigError(f"override {text!r}: value is not valid YAML: {message}") from exc
    return key.split("."), value


def _set_path(data: dict[str, Any], path: list[str], value: Any, model: type[BaseModel]) -> None:
    """Set `data[path] = value`, checking each key against the schema as it goes."""
    node: Any = data
    node_model: type[BaseModel] | None = model
    dotted = ".".join(path)
    for depth, key in enumerate(path):
        last = depth == len(path) - 1
        if isinstance(node, list):
            if not key.isdigit() or int(key) >= len(node):
                raise ConfigError(
                    f"override {dotted}: index {key!r} out of range 0..{len(node) - 1}"
                )
            if last:
                node[int(key)] = value
            else:
                node = node[int(key)]
            continue
        if node_model is not None and key not in node_model.model_fields:
            allowed = ", ".join(sorted(node_model.model_fields))
            where = ".".join(path[:depth]) or "top level"
            raise ConfigError(
                f"override {dotted}: unknown key {key!r} at {where}; allowed: {allowed}"
            )
        if last:
            node[key] = value
            return
        if not isinstance(node.get(key), (dict, list)):
            node[key] = {}
        node_model = _sub_model(node_model, key)
        node = node[key]


def _sub_model(model: type[BaseModel] | None, key: str) -> type[BaseModel] | None:
    """The schema class of field `key`, when it is a plain nested section."""
    if model is None:
        return None
    annotation = model.model_fields[key].annotation
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    return None  # lists and free-form dicts (strategy params) are checked at validation


def apply_overrides(
    data: Mapping[str, Any], overrides: Iterable[str] | Mapping[str, Any], model: type[BaseModel]
) -> dict[str, Any]:
    """Return a copy of `data` with overrides applied (`"k.s=v"` strings or `{k.s: v}`)."""
    result = copy.deepcopy(dict(data))
    items = overrides.items() if isinstance(overrides, Mapping) else map(parse_override, overrides)
    for key, value in items:
        path = key.split(".") if isinstance(key, str) else key
        _set_path(result, path, value, model)
    return result


def format_validation_error(source: str, exc: ValidationError) -> str:
    """One line per problem: `source: dotted.key: message (got value)`."""
    lines = []
    for err in exc.errors():
        parts = [str(part) for part in err["loc"]]
        value = err["input"]
        context = err.get("ctx") or {}
        if "key" in context:  # a number found inside a field (see `check_finite_numbers`)
            parts.append(str(context["key"]))
            value = context["value"]
        loc = ".".join(parts) or "top level"
        # a whole section as "got" would bury the message (model-level checks)
        shown = err["type"] != "missing" and not isinstance(value, dict)
        got = f" (got {value!r})" if shown else ""
        message = err["msg"].removeprefix("Value error, ")
        lines.append(f"{source}: {loc}: {message}{got}")
    return "\n".join(lines)


def validate_config(model: type[BaseModel], data: Mapping[str, Any], source: str) -> Any:
    """Build `model` from `data`, turning pydantic errors into a readable ConfigError."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(source, exc)) from None


def _deep_merge(base: dict[str, Any], update: Mapping[str, Any]) -> dict[str, Any]:
    """`base` updated by `update`; nested mappings merge, anything else replaces."""
    merged = dict(base)
    for key, value in update.items():
        if isinstance(value, Mapping) and isinstance(merged.get(key), dict):
            merged[key] = _deep_merge(merged[key], value)
        else:
            merged[key] = copy.deepcopy(value)
    return merged


def not_found_message(kind: str, folder: str, name_or_path: str | Path) -> str:
    """Why `name_or_path` names no `kind` file (a folder, a missing file, an unknown name)."""
    text = str(name_or_path)
    names = ", ".join(available_names(folder)) or "(none)"
    path = Path(text).expanduser()
    if path.is_dir():
        return f"{kind} {text!r} is a folder; expected a YAML file or one of: {names}"
    if isinstance(name_or_path, Path) or "/" in text or text.endswith((".yaml", ".yml")):
        return f"no {kind} file at {text!r}; available by name: {names}"
    return f"unknown {kind} {text!r}; available: {names}"


def read_scenario_data(name_or_path: str | Path, _seen: tuple[str, ...] = ()) -> dict[str, Any]:
    """Raw scenario mapping from a file, following `extends: <name or path>` chains."""
    path = resolve_config_path("envs", name_or_path)
    if path is None:
        raise ConfigError(not_found_message("scenario", "envs", name_or_path))
    if str(path) in _seen:
        raise ConfigError(f"{path}: extends chain loops: {' -> '.join(_seen)}")
    data = read_yaml(path)
    data.setdefault("name", safe_name(path.stem))
    base_name = data.pop("extends", None)
    if base_name is None:
        return data
    if not isinstance(base_name, str):
        raise ConfigError(f"{path}: extends must be a scenario name or path, got {base_name!r}")
    base = read_scenario_data(base_name, (*_seen, str(path)))
    base.pop("description", None)
    return _deep_merge(base, data)


def load_scenario(
    scenario: str | Path | Mapping[str, Any] | ScenarioConfig,
    overrides: Iterable[str] | Mapping[str, Any] = (),
) -> ScenarioConfig:
    """Load a scenario by bare name (`paper_s1`), YAML path, mapping or config object.

    A scenario file may start from another with `extends: <name>`; its keys then
    deep-merge over the base (mappings merge, lists and values replace).

    Overrides use dotted keys (`engagement.kill_probability=0.5`, list items by index:
    `commander.spawn.0.count=80`).
    """
    if isinstance(scenario, ScenarioConfig):
        data, source = scenario.model_dump(), scenario.name
    elif isinstance(scenario, Mapping):
        data, source = dict(scenario), str(scenario.get("name", "scenario"))
    else:
        data, source = read_scenario_data(scenario), str(scenario)
    data = apply_overrides(data, overrides, ScenarioConfig)
    return validate_config(ScenarioConfig, data, source)
