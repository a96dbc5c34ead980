"""The package import graph has no cycle (issue 13): modules can be read bottom-up.

The graph is grimp's (the library import-linter runs on), over every module of the five
rooms of docs/design.md §1, with the imports under ``if TYPE_CHECKING:`` counted: a
module that needs another's types only to annotate is still coupled to it.
"""

from __future__ import annotations

import graphlib

import grimp

ROOMS = ("firmware_host", "calibration", "sim_stub", "drivers", "controllers")


def find_cycle(imports: dict[str, set[str]]) -> list[str] | None:
    """One import cycle of the graph ``imports`` (module -> modules it imports) as
    ``[a, ..., a]``, or None if it has none (the standard library's topological sort)."""
    try:
        graphlib.TopologicalSorter(imports).prepare()
    except graphlib.CycleError as err:
        cycle: list[str] = err.args[1]
        return cycle
    return None


def test_cycle_finder_finds_a_cycle_and_passes_a_tree() -> None:
    cycle = find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}})
    assert cycle is not None and cycle[0] == cycle[-1] and set(cycle) == {"a", "b", "c"}
    assert find_cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) is None


def test_the_package_import_graph_has_no_cycle() -> None:
    graph = grimp.build_graph(*ROOMS)
    imports = {m: graph.find_modules_directly_imported_by(m) for m in graph.modules}
    cycle = find_cycle(imports)
    assert cycle is None, "import cycle: " + " -> ".join(cycle or ())
