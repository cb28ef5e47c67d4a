"""sim: a fast, deterministic 2D swarm simulator that hosts compiled .endo controllers.

It uses only the public compiled-controller interface of :mod:`endocrine`
(``Controller.layout``, ``Controller.kernel``, ``Controller.param_vector``, ``Controller.init``).
See docs/simulator.md.
"""
