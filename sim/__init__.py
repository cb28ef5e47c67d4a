"""sim: the 2D swarm simulator that hosts compiled .endo controllers.

Not built yet: it arrives with the simulator issue. It will use only the public
compiled-controller interface of :mod:`endocrine`.
"""
