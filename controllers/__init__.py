"""Pure locomotion math: GD-CPG network, duty warp, mappings, feedback, presets.

Nothing in this package performs I/O or reads a clock (docs/design.md §1); every function is
handed ``dt``, the command and the attitude, which is what makes replay exact.
"""
