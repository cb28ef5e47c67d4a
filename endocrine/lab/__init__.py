"""The workbench above the compiler and the simulator: the Python API, the CLI, experiments,
``reproduce``, ``tune``, statistics, figures, reporters, readings and the live viewer. It may
import every layer below it (:mod:`endocrine.lang`, :mod:`endocrine.backend`,
:mod:`endocrine.sim`); nothing below imports it. See docs/architecture.md.
"""
