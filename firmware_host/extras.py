"""Optional parts of gaitd and the pip extra that brings each (pyproject.toml).

The robot needs none of them: ``gaitd run`` and the kinematic ``gaitd sim`` work on the
base install (``pip install gaitd``). The physics twin (``gaitd sim --physics``, ``tune``,
``bench``) needs MuJoCo, extra ``sim``; figures (``plot``, ``bench``) need matplotlib,
extra ``plot``; ``tune --executor ray`` needs Ray, extra ``cluster``.
"""

from __future__ import annotations

import importlib.util

# gaitd foxglove serves Foxglove with foxglove-sdk; gaitd tune --executor ray runs on Ray.
EXTRA_OF: dict[str, str] = {"mujoco": "sim", "matplotlib": "plot", "foxglove": "live",
                            "ray": "cluster"}
VERB_NEEDS: dict[str, tuple[str, ...]] = {
    "plot": ("matplotlib",),
    "tune": ("mujoco", "matplotlib"),  # the twin's episodes, the fitness plot (Fig. 16)
    "bench": ("mujoco", "matplotlib"),  # the twin's runs, the report's figures
}
"""What a verb imports it cannot run without (``gaitd sim`` needs MuJoCo only with
``--physics``: it asks :func:`require` itself)."""


class MissingExtraError(RuntimeError):
    """Optional packages are not installed; the message says how to install them."""

    def __init__(self, modules: str | tuple[str, ...], needed_for: str) -> None:
        names = (modules,) if isinstance(modules, str) else modules
        extras = ",".join(EXTRA_OF[m] for m in names)
        which = " and ".join(names)
        verb = "is" if len(names) == 1 else "are"
        super().__init__(
            f"{needed_for} needs {which}, which {verb} not installed: pip install 'gaitd[{extras}]'"
        )
        self.modules = names


def missing_extra(err: ModuleNotFoundError, needed_for: str) -> MissingExtraError | None:
    """The :class:`MissingExtraError` an import failure means, or None if ``err`` is about a
    package that is not one of the extras (a real bug, to be raised as it is)."""
    top = (err.name or "").partition(".")[0]
    return MissingExtraError(top, needed_for) if top in EXTRA_OF else None


def require(*modules: str, needed_for: str) -> None:
    """Raise :class:`MissingExtraError` naming every one of ``modules`` that cannot be
    imported (checked without importing them, before a child process would fail on one)."""
    missing = tuple(m for m in modules if importlib.util.find_spec(m) is None)
    if missing:
        raise MissingExtraError(missing, needed_for)


def require_for_verb(verb: str) -> None:
    """:func:`require` what ``verb`` needs (:data:`VERB_NEEDS`), before it is imported."""
    require(*VERB_NEEDS.get(verb, ()), needed_for=f"gaitd {verb}")
