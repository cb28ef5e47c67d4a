"""A Mesa model whose agents are run by a compiled .endo controller (the Chapter 4 sleep system).

    pip install mesa && python examples/mesa_sleep.py

Mesa owns the world (a continuous space, agents moving); the controller owns the hormones and
the state machine. Each Mesa step computes every agent's inputs, calls ``ctl.step`` once for
all agents, and lets each agent act on its state's behaviour. The inputs of every tick are
kept (``model.inputs_log``) so that the tests can replay them through the reference
interpreter and compare the hormones.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import mesa
import numpy as np
from mesa.space import ContinuousSpace

import endocrine

MODEL = Path(__file__).resolve().parent.parent / "models" / "ch4" / "sleep.endo"
NEST_Y = 8.0          # the nest: y >= 8 in a 10 x 10 space
SPEED = 0.05          # per step


class Robot(mesa.Agent):
    def __init__(self, model, index):
        super().__init__(model)
        self.index = index
        self.heading = model.random.uniform(-math.pi, math.pi)
        self.carrying = False
        self.delivered_now = False

    def act(self, behaviour: str):
        """Move according to the behaviour the controller chose."""
        x, y = self.pos
        self.delivered_now = False
        if behaviour == "idle":
            return
        if behaviour == "go_home":
            self.heading = math.atan2(NEST_Y + 1 - y, 0.0) if y < NEST_Y + 1 else self.heading
            if y >= NEST_Y and self.carrying:
                self.carrying, self.delivered_now = False, True
        elif behaviour in ("random_walk", "approach_item"):
            if self.model.random.random() < 0.05:
                self.heading += self.model.random.uniform(-math.pi, math.pi)
            if behaviour == "approach_item" and self.model.random.random() < 0.1:
                self.carrying = True        # a toy world: items are found by chance
        nx = min(max(x + SPEED * math.cos(self.heading), 0.0), 9.999)
        ny = min(max(y + SPEED * math.sin(self.heading), 0.0), 9.999)
        if (nx, ny) != (x + SPEED * math.cos(self.heading), y + SPEED * math.sin(self.heading)):
            self.heading += math.pi / 2     # bounced off the boundary
        self.model.space.move_agent(self, (nx, ny))


class Foraging(mesa.Model):
    def __init__(self, n=20, seed=1, target="numba"):
        super().__init__(seed=seed)
        self.space = ContinuousSpace(10, 10, torus=False)
        self.ctl = endocrine.compile_model(MODEL, target=target)
        self.state = self.ctl.init(n_robots=n, seed=seed)
        self.robots = []
        for i in range(n):
            a = Robot(self, i)
            self.space.place_agent(a, (self.random.uniform(0, 10), self.random.uniform(NEST_Y, 10)))
            self.robots.append(a)
        self.inputs_log = []

    def sense(self) -> dict[str, np.ndarray]:
        pos = np.array([a.pos for a in self.robots])
        d = np.hypot(pos[:, None, 0] - pos[None, :, 0], pos[:, None, 1] - pos[None, :, 1])
        np.fill_diagonal(d, np.inf)
        near = d.min(axis=1) < 0.5
        wall = (pos < 0.5).any(axis=1) | (pos > 9.5).any(axis=1)
        return {
            "avoiding": near | wall,
            "item_visible": np.array([self.random.random() < 0.02 for _ in self.robots]),
            "holding": np.array([a.carrying for a in self.robots]),
            "delivered": np.array([a.delivered_now for a in self.robots]),
            "at_nest": pos[:, 1] >= NEST_Y,
            "collision": (d.min(axis=1) < 0.1) | (pos < 0.1).any(axis=1) | (pos > 9.9).any(axis=1),
        }

    def step(self):
        inputs = self.sense()
        self.inputs_log.append(inputs)
        out = self.ctl.step(self.state, inputs)
        for a, s in zip(self.robots, out["state"]):
            a.act(self.ctl.layout.behaviours[s])


def main(ticks=300):
    model = Foraging()
    for _ in range(ticks):
        model.step()
    names = model.ctl.layout.states
    counts = {s: int(np.sum(model.state.state == k)) for k, s in enumerate(names)}
    print(f"after {ticks} steps: {counts}")
    print("mean hormones:", {h: round(float(model.state.hormone(h).mean()), 4) for h in ("avoidance", "hunger", "sleep")})
    return model


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 300)
