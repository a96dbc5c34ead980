"""Optional parts of gaitd and the pip extra that brings each (pyproject.toml).

The robot needs none of them: ``gaitd run`` and the kinematic ``gaitd sim`` work on the
base install. The physics twin (``gaitd sim --physics``, ``tune``, ``bench``) needs
MuJoCo, figures (``plot``, ``bench``) need matplotlib.
"""

from __future__ import annotations

import importlib.util

EXTRA_OF: dict[str, str] = {"mujoco": "twin", "matplotlib": "figures"}

# gaitd foxglove, the live view (issue 14), serves Foxglove with foxglove-sdk.
EXTRA_OF["foxglove"] = "live"


class MissingExtraError(RuntimeError):
    """An optional package is not installed; the message says how to install it."""

    def __init__(self, module: str, needed_for: str) -> None:
        extra = EXTRA_OF[module]
        super().__init__(
            f"{needed_for} needs {module}, which is not installed: "
            f"pip install 'gaitd[{extra}]'"
        )
        self.module = module


def missing_extra(err: ModuleNotFoundError, needed_for: str) -> MissingExtraError | None:
    """The :class:`MissingExtraError` an import failure means, or None if ``err`` is about a
    package that is not one of the extras (a real bug, to be raised as it is)."""
    top = (err.name or "").partition(".")[0]
    return MissingExtraError(top, needed_for) if top in EXTRA_OF else None


def require(module: str, needed_for: str) -> None:
    """Raise :class:`MissingExtraError` unless ``module`` can be imported (checked without
    importing it, before a child process would fail on it)."""
    if importlib.util.find_spec(module) is None:
        raise MissingExtraError(module, needed_for)
