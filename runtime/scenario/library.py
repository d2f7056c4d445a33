"""The scenarios shipped with quadpath, by name: ``scenarios/*.toml`` in the repository, the
``quadpath.scenarios`` package data once installed. A name is accepted wherever a file is."""

from __future__ import annotations

from pathlib import Path as FilePath

from quadpath.scenario.reader import ScenarioError

__all__ = ["builtin_names", "default_scenario_path", "example_scenario_paths", "resolve_scenario"]


def _scenario_dir() -> FilePath:
    """The shipped scenarios: package data (quadpath/scenarios) or the repository's scenarios/."""
    package = FilePath(__file__).resolve().parent.parent
    for candidate in (package / "scenarios", package.parent / "scenarios"):
        if (candidate / "default.toml").is_file():
            return candidate
    raise ScenarioError(
        "default scenario not found: expected scenarios/default.toml next to the quadpath package"
    )


def default_scenario_path() -> FilePath:
    """Path of the shipped ``default.toml`` (observer controller, climbing helix, 0.5 m offset)."""
    return _scenario_dir() / "default.toml"


def example_scenario_paths() -> list[FilePath]:
    """All shipped example scenarios, sorted by name."""
    return sorted(_scenario_dir().glob("*.toml"))


def builtin_names() -> list[str]:
    """Names of the shipped scenarios (file names without .toml)."""
    return [f.stem for f in example_scenario_paths()]


def resolve_scenario(name_or_file: str | FilePath) -> FilePath:
    """A scenario file from a path or a built-in name (``circle``, ``default`` ...). An existing
    file wins over a built-in name; a name that is neither raises :class:`ScenarioError`."""
    file = FilePath(name_or_file)
    if file.exists() or file.suffix == ".toml" or len(file.parts) > 1:
        return file
    shipped = _scenario_dir() / f"{file.name}.toml"
    if shipped.is_file():
        return shipped
    raise ScenarioError(
        f"{name_or_file}: no such scenario file or built-in scenario (built-in: "
        f"{', '.join(builtin_names())}; see quadpath scenarios)"
    )
