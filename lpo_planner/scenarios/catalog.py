"""Where scenario files are found, and the scenarios by name.

The scenario folders are, in order: the folders of ``LPO_PLANNER_SCENARIO_PATH`` (separated by
the path separator, ``:`` on Linux), then ``config/scenarios`` of the source tree, else
``share/lpo_planner/config/scenarios`` of the install prefix. A scenario is named by its file's
stem; where two folders hold the same name, the first wins, so a user folder can replace a
shipped scenario.
"""

from __future__ import annotations

import functools
import os
import sys
from pathlib import Path

import yaml

from lpo_planner.scenarios.spec import ScenarioFileError, ScenarioSpec, read_scenario_file

SCENARIO_PATH_ENV = "LPO_PLANNER_SCENARIO_PATH"


def shipped_scenarios_dir() -> Path:
    """``config/scenarios`` of the source tree, else of the install prefix's share folder."""
    source = Path(__file__).resolve().parents[2] / "config" / "scenarios"
    installed = Path(sys.prefix) / "share" / "lpo_planner" / "config" / "scenarios"
    return source if source.is_dir() or not installed.is_dir() else installed


def scenario_dirs() -> list[Path]:
    """The folders searched for ``<name>.yaml``, first match first."""
    extra = [Path(p) for p in os.environ.get(SCENARIO_PATH_ENV, "").split(os.pathsep) if p]
    return [*extra, shipped_scenarios_dir()]


def scenario_files() -> dict[str, Path]:
    """Every scenario's file, by name (the first folder holding a name wins)."""
    found: dict[str, Path] = {}
    for folder in scenario_dirs():
        for path in sorted(folder.glob("*.yaml")) if folder.is_dir() else ():
            found.setdefault(path.stem, path)
    return found


def _seed_stream(path: Path) -> int | None:
    """A file's ``seed_stream`` without checking the rest (the names are listed at import, which
    must not fail on a broken file: reading it names the problem); None where unreadable."""
    try:
        raw = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError):
        return None
    value = raw.get("seed_stream") if isinstance(raw, dict) else None
    return value if isinstance(value, int) and not isinstance(value, bool) else None


@functools.lru_cache(maxsize=8)
def _streams(files: tuple[tuple[str, Path, int], ...]) -> dict[str, int | None]:
    return {name: _seed_stream(path) for name, path, _ in files}


def _catalog() -> dict[str, int | None]:
    """Seed stream by scenario name, read again only when a file changes."""
    files = scenario_files()
    return _streams(tuple((n, p, p.stat().st_mtime_ns) for n, p in files.items()))


def scenario_names() -> tuple[str, ...]:
    """Every scenario name, ordered by seed stream (unreadable files last, by name)."""
    streams = _catalog()
    return tuple(sorted(streams, key=lambda n: (streams[n] is None, streams[n] or 0, n)))


@functools.lru_cache(maxsize=None)
def _spec_at(path: Path, mtime_ns: int) -> ScenarioSpec:
    return read_scenario_file(path)


def scenario_spec(name: str) -> ScenarioSpec:
    """The checked file of scenario ``name``.

    Raises:
        ValueError: no scenario of that name (the message lists the known ones).
        ScenarioFileError: the file breaks the format, or shares its seed stream with another
            scenario (their scenes would coincide).
    """
    files = scenario_files()
    if name not in files:
        raise ValueError(f"unknown scenario {name!r}; known: {', '.join(scenario_names())}")
    path = files[name]
    spec = _spec_at(path, path.stat().st_mtime_ns)
    for other, stream in _catalog().items():
        if other != name and stream == spec.seed_stream:
            raise ScenarioFileError(path, "seed_stream", f"{spec.seed_stream} is also {other}'s")
    return spec
