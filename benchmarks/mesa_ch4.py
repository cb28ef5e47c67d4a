"""The Chapter 4 task written as a Mesa user would write it, and a benchmark of it against
``endocrine bench --workload ch4-active`` in the same process (docs/performance.md, "Against Mesa").

    pip install -e ".[bench]"          # mesa >= 3
    python benchmarks/mesa_ch4.py [--robots 20] [--mesa-ticks 1000] [--our-ticks 100000]
                                  [--task-ticks 3000] [--replicates 3] [--json OUT]

The task is the one of the ``ch4-active`` workload: the Chapter 4 timer controller
(models/ch4/timer.endo) with Th_A at its maximum, so it never retreats or sleeps; 20 robots in
the 8 m octagon of ``ch4/octagon`` with its 2 m nest to the north and 100 items, a delivered item
put back at a random spot outside the nest (so the swarm forages at the same density for the
whole run). The Mesa version is plain Mesa 3: a ``ContinuousSpace``, one ``mesa.Agent`` per
robot (and one per item, as Mesa's examples do), ``model.step`` with two stages (every robot
senses, then every robot decides and moves, in index order as our engine does), the controller a
Python state machine in the agent. It uses the same numbers as the scenario and the engine:
radius 8.5 cm, 10 cm/s, 90 deg/s turning, 14 cm axle; avoidance from a diffusion vector over
every wall and robot within 50 cm (weight 1 - d / 50 cm, ignored below a length of 0.1); the
turning mechanism of ARGoS's foraging example (no turn within 10 deg, soft turn above 70, hard
turn above 90); a 2 m item camera; pick-up within 5 cm of the body; homing to the nearest point
30 cm inside the nest; deposit when the centre is on the nest floor; moves that would overlap a
wall or a robot refused, sliding 30 then 60 degrees instead; random walk turns with probability
0.02 a tick up to 180 degrees; the table energy of Chapter 4. Its random numbers are Python's
(``model.random``), not our engine's counter-based ones, so the two runs are the same task, not
the same trajectories; the benchmark prints the items each delivers over the same number of
ticks as a check that the Mesa version does the task.

What is timed: our compiled tick loop (``loop_seconds``, as ``endocrine bench`` reports it) and,
apart, our whole ``run_replicate`` (set-up included); Mesa's ``model.step`` calls (not building
the model); wall seconds, and CPU seconds of the thread (``time.thread_time``: the figure that a
shared machine disturbs least). Peak RSS is the process's (``ru_maxrss``) after each part: ours first, then Mesa's.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

# ---- the task's numbers (models/ch4/scenarios/octagon.toml and the scenario defaults) ----------
DT = 0.1                                  # s per tick
RADIUS = 0.085                            # m
SPEED = 10.0                              # cm/s
V_MAX = SPEED * 0.01 * DT                 # m per tick
TURN = math.radians(90.0) * DT            # rad per tick, turning in place
AXLE = 0.14
AVOID_RANGE, CONTACT_RANGE, CAMERA = 0.5, 0.1, 2.0
DELTA, GOAL_WEIGHT = 0.1, 1.0
NO_TURN, SOFT_TURN, HARD_TURN = math.radians(10.0), math.radians(70.0), math.radians(90.0)
TURN_P, MAX_TURN = 0.02, math.radians(180.0)
PICKUP = 0.05                             # m beyond the body
NEST = (-4.0, 2.0, 4.0, 4.0)              # x0, y0, x1, y1; open to the south only
HOME_DEPTH, REST_DEPTH, SETTLE_TICKS = 0.3, 0.5, 300
START = (-1.6, 2.15, 1.6, 3.85)
ITEMS, ITEM_PLACE = 100, (-4.0, -4.0, 4.0, 2.0)
E_FWD, E_TURN, E_STILL, E_CARRY = 8.0, 4.0, 1.0, 2.0
# the timer controller's parameters (models/ch4/timer.endo) as the ch4-active workload sets them
TH_A, TH_S = 100000.0, 1000.0
_R = 4.0 / math.cos(math.pi / 8)          # the octagon, 8 m flat to flat, centred at the origin
OCTAGON = [(_R * math.cos(math.pi / 8 + k * math.pi / 4), _R * math.sin(math.pi / 8 + k * math.pi / 4)) for k in range(8)]
WALLS = [(OCTAGON[k][0], OCTAGON[k][1], OCTAGON[(k + 1) % 8][0], OCTAGON[(k + 1) % 8][1]) for k in range(8)]


def wrap(a):
    while a > math.pi:
        a -= 2 * math.pi
    while a <= -math.pi:
        a += 2 * math.pi
    return a


def seg_point(x1, y1, x2, y2, px, py):
    """(distance, closest x, closest y) from a point to a segment."""
    dx, dy = x2 - x1, y2 - y1
    L = dx * dx + dy * dy
    t = 0.0 if L == 0 else max(0.0, min(1.0, ((px - x1) * dx + (py - y1) * dy) / L))
    cx, cy = x1 + t * dx, y1 + t * dy
    return math.hypot(px - cx, py - cy), cx, cy


def in_octagon(x, y, margin=0.0):
    """Inside the octagon and at least ``margin`` from its walls (it is convex)."""
    for x1, y1, x2, y2 in WALLS:
        if (x2 - x1) * (y - y1) - (y2 - y1) * (x - x1) < 0:     # right of a counter-clockwise edge
            return False
    return all(seg_point(*w, x, y)[0] >= margin for w in WALLS)


def in_nest(x, y):
    return NEST[0] <= x <= NEST[2] and NEST[1] <= y <= NEST[3]


def nest_target(x, y, depth):
    """The nearest point ``depth`` inside the nest from its open (south) side."""
    return min(max(x, NEST[0]), NEST[2]), min(max(y, NEST[1] + depth), NEST[3])


def to_frame(x, y, th, tx, ty):
    ex, ey = tx - x, ty - y
    d = math.hypot(ex, ey)
    if d == 0:
        return 1.0, 0.0, 0.0
    c, s = math.cos(th), math.sin(th)
    return (ex * c + ey * s) / d, (-ex * s + ey * c) / d, d


def import_mesa():
    import mesa
    from mesa.space import ContinuousSpace
    return mesa, ContinuousSpace


def build_model_class():
    """The Mesa classes (built on first use, so that this file imports without Mesa)."""
    mesa, ContinuousSpace = import_mesa()

    class Item(mesa.Agent):
        """A food item: in the space while free, out of it while carried."""

    class Robot(mesa.Agent):
        def __init__(self, model, index):
            super().__init__(model)
            self.index = index
            self.heading = model.random.uniform(-math.pi, math.pi)
            self.state = "search"
            self.avoid_ticks = 0.0
            self.rest_ticks = 0.0
            self.carrying = None
            self.delivered_now = self.avoiding_now = False
            self.turn_left, self.turn_dir, self.turn_mech = 0, 0.0, 0
            self.settle = 0
            self.energy = 0.0

        # -- sensing: the diffusion vector, contact, the nearest visible item --
        def sense(self):
            x, y = self.pos
            c, s = math.cos(self.heading), math.sin(self.heading)
            vx = vy = 0.0
            touch = False
            near = 1e9
            for w in WALLS:
                d, cx, cy = seg_point(*w, x, y)
                d -= RADIUS
                near = min(near, d)
                if d < AVOID_RANGE:
                    touch |= d < CONTACT_RANGE
                    ex, ey = cx - x, cy - y
                    fx, fy = ex * c + ey * s, -ex * s + ey * c
                    L = math.hypot(fx, fy)
                    if L > 0:
                        k = 1.0 - max(d, 0.0) / AVOID_RANGE
                        vx, vy = vx + k * fx / L, vy + k * fy / L
            best, best_d = None, CAMERA
            for a in self.model.space.get_neighbors(self.pos, CAMERA, include_center=False):
                ex, ey = a.pos[0] - x, a.pos[1] - y
                cd = math.hypot(ex, ey)
                if isinstance(a, Item):
                    if cd < best_d:            # the octagon is convex: every item in range is in sight
                        best, best_d = a, cd
                    continue
                if cd >= AVOID_RANGE + 2 * RADIUS:
                    continue
                d = cd - 2 * RADIUS
                touch |= d < CONTACT_RANGE
                near = min(near, d)
                if cd > 0:
                    fx, fy = ex * c + ey * s, -ex * s + ey * c
                    k = 1.0 - max(d, 0.0) / AVOID_RANGE
                    vx, vy = vx + k * fx / cd, vy + k * fy / cd
            self.diff = (vx, vy)
            self.near_obstacle = near
            self.collision = touch
            self.visible = best
            self.at_nest = in_nest(x, y)

        # -- the timer controller (models/ch4/timer.endo with its defaults) --
        def decide(self):
            searching = self.state in ("search", "approach")
            self.avoid_ticks = 0.0 if self.at_nest else self.avoid_ticks + (self.avoiding_now and searching)
            self.rest_ticks += 1
            st, holding, seen = self.state, self.carrying is not None, self.visible is not None
            new = st
            if st == "search":
                new = "retreat" if self.avoid_ticks > TH_A else ("approach" if seen else st)
            elif st == "approach":
                new = ("carry" if holding else "retreat" if self.avoid_ticks > TH_A
                       else "search" if not seen and not holding else st)
            elif st == "carry":
                new = "search" if self.delivered_now else st
            elif st == "retreat":
                new = "rest" if self.at_nest else st
            elif st == "rest":
                new = "search" if self.rest_ticks >= TH_S else st
            if new == "rest" and st != "rest":
                self.rest_ticks = 0.0
            self.state = new

        # -- behaviours --
        def escape(self):
            vx, vy = self.diff
            L = math.hypot(vx, vy)
            return (False, 1.0, 0.0) if L < DELTA else (True, -vx / L, -vy / L)

        def goal_heading(self, gx, gy, v, obstacles):
            vx, vy = self.diff
            if obstacles and vx * vx + vy * vy >= DELTA * DELTA:
                hx, hy = GOAL_WEIGHT * gx - vx, GOAL_WEIGHT * gy - vy
                L = math.hypot(hx, hy)
                if L < 0.2 * GOAL_WEIGHT:              # goal and obstacle cancel: keep left of it
                    Lv = math.hypot(vx, vy)
                    hx, hy, L = vy / Lv, -vx / Lv, 1.0
                self.avoiding_now = abs(wrap(math.atan2(hy, hx) - math.atan2(gy, gx))) > NO_TURN
                return "heading", v * hx / L, v * hy / L
            return "heading", v * gx, v * gy

        def random_walk(self):
            act, ex, ey = self.escape()
            if act:
                self.turn_left = 0
                self.avoiding_now = abs(math.atan2(ey, ex)) > NO_TURN
                return "heading", V_MAX * ex, V_MAX * ey
            if self.turn_left > 0:
                self.turn_left -= 1
                return "direct", 0.0, self.turn_dir
            if self.random.random() < TURN_P:
                ang = self.random.uniform(-MAX_TURN, MAX_TURN)
                self.turn_left = int(abs(ang) / TURN)
                self.turn_dir = TURN if ang > 0 else -TURN
                if self.turn_left > 0:
                    self.turn_left -= 1
                    return "direct", 0.0, self.turn_dir
            return "heading", V_MAX, 0.0

        def approach_item(self):
            it = self.visible
            if it is None or it.pos is None or self.carrying is not None:     # gone: another robot took it
                return "direct", 0.0, 0.0
            gx, gy, d = to_frame(*self.pos, self.heading, *it.pos)
            if d <= RADIUS + PICKUP:
                self.model.space.remove_agent(it)
                self.carrying = it
                return "direct", 0.0, 0.0
            v = min(V_MAX, max(d - RADIUS, 0.25 * V_MAX))
            return self.goal_heading(gx, gy, v, self.near_obstacle < d - RADIUS)

        def go_home(self):
            gx, gy, d = to_frame(*self.pos, self.heading, *nest_target(*self.pos, HOME_DEPTH))
            if d < 0.5 * V_MAX:
                return "direct", 0.0, 0.0
            return self.goal_heading(gx, gy, min(V_MAX, d), True)

        def idle(self):
            x, y = self.pos
            if self.settle < SETTLE_TICKS and in_nest(x, y) and y - NEST[1] < REST_DEPTH:
                self.settle += 1
                gx, gy, d = to_frame(x, y, self.heading, *nest_target(x, y, REST_DEPTH))
                return self.goal_heading(gx, gy, min(V_MAX, max(d, 0.5 * V_MAX)), True)
            self.settle = SETTLE_TICKS
            return "direct", 0.0, 0.0

        def wheels(self, hx, hy):
            """ARGoS's SetWheelSpeedsFromVector: (forward m/tick, turn rad/tick)."""
            ang = math.atan2(hy, hx)
            a = abs(ang)
            base = min(math.hypot(hx, hy), V_MAX)
            if a <= NO_TURN:
                self.turn_mech = 0
            elif a > HARD_TURN:
                self.turn_mech = 2
            elif self.turn_mech == 0 and a > SOFT_TURN:
                self.turn_mech = 1
            if self.turn_mech == 0:
                s1 = s2 = base
            elif self.turn_mech == 1:
                f = (HARD_TURN - a) / HARD_TURN
                s1, s2 = base * f, base * (2 - f)
            else:
                s1, s2 = -V_MAX, V_MAX
            lw, rw = (s1, s2) if ang > 0 else (s2, s1)
            w = (rw - lw) / AXLE
            if abs(w) > a:
                w = math.copysign(a, w)
            return 0.5 * (lw + rw), w

        def free(self, x, y):
            if any(seg_point(*w, x, y)[0] < RADIUS for w in WALLS):
                return False
            return not any(isinstance(a, Robot) and a is not self
                           for a in self.model.space.get_neighbors((x, y), 2 * RADIUS, include_center=True)
                           if (a.pos[0] - x) ** 2 + (a.pos[1] - y) ** 2 < 4 * RADIUS * RADIUS)

        def act(self):
            self.decide()
            self.delivered_now = self.avoiding_now = False
            if self.state != "rest":
                self.settle = 0
            beh = {"search": self.random_walk, "approach": self.approach_item, "carry": self.go_home,
                   "retreat": self.go_home, "rest": self.idle}[self.state]
            mode, a, b = beh()
            v, w = self.wheels(a, b) if mode == "heading" else (a, b)
            self.heading = wrap(self.heading + w)
            moved = False
            if v > 0:
                side = -1.0 if self.diff[1] > 0 else 1.0
                x, y = self.pos
                for k in range(3):
                    ak = k * math.pi / 6
                    step = v * math.cos(ak)
                    nx, ny = x + step * math.cos(self.heading + side * ak), y + step * math.sin(self.heading + side * ak)
                    if self.free(nx, ny):
                        self.model.space.move_agent(self, (nx, ny))
                        moved, v = True, step
                        break
            if self.carrying is not None and in_nest(*self.pos):
                self.model.deliver(self.carrying)
                self.carrying, self.delivered_now = None, True
            e = E_FWD if (moved or v > 0) else (E_TURN if w != 0 else E_STILL)
            self.energy += (e + (E_CARRY if self.carrying is not None else 0.0)) * DT

    class Foraging(mesa.Model):
        """Chapter 4's octagon with 100 items, 20 robots of the timer controller (items put back)."""

        def __init__(self, robots=20, seed=0):
            super().__init__(seed=seed)
            self.space = ContinuousSpace(4.0, 4.0, torus=False, x_min=-4.0, y_min=-4.0)
            self.delivered = 0
            self.robots = []
            while len(self.robots) < robots:
                x, y = self.random.uniform(START[0] + RADIUS, START[2] - RADIUS), self.random.uniform(START[1] + RADIUS, START[3] - RADIUS)
                if all((x - r.pos[0]) ** 2 + (y - r.pos[1]) ** 2 >= (2 * RADIUS + 0.02) ** 2 for r in self.robots):
                    rob = Robot(self, len(self.robots))
                    self.space.place_agent(rob, (x, y))
                    self.robots.append(rob)
            for _ in range(ITEMS):
                self.space.place_agent(Item(self), self.item_spot(ITEM_PLACE))

        def item_spot(self, rect):
            while True:
                x, y = self.random.uniform(rect[0], rect[2]), self.random.uniform(rect[1], rect[3])
                if in_octagon(x, y, 0.02) and not in_nest(x, y):
                    return x, y

        def deliver(self, item):
            self.delivered += 1
            self.space.place_agent(item, self.item_spot((-4.0, -4.0, 4.0, 4.0)))

        def step(self):
            for r in self.robots:
                r.sense()
            for r in self.robots:
                r.act()

    return Foraging


# ---- the benchmark ---------------------------------------------------------------------------
def ours(robots: int, timing_ticks: int, task_ticks: int, replicates: int) -> dict:
    import endocrine  # noqa: F401
    from endocrine.lab.sim_commands import workload
    from endocrine.sim.runner import Simulation
    from endocrine.sim.scenario import scaled
    ctl, sc = workload("ch4-active")
    sc = scaled(sc, robots)
    Simulation(ctl, sc, robots=robots, ticks=5).run_replicate(0, 0)        # load the compiled engine
    sim = Simulation(ctl, sc, robots=robots, ticks=timing_ticks)
    loops, walls, cpus = [], [], []
    for k in range(replicates):
        t0, c0 = time.perf_counter(), time.thread_time()
        r = sim.run_replicate(k, 1)
        walls.append(time.perf_counter() - t0)
        cpus.append(time.thread_time() - c0)
        loops.append(r.loop_seconds)
        assert r.stop_tick == timing_ticks
    task = Simulation(ctl, sc, robots=robots, ticks=task_ticks)
    delivered = [task.run_replicate(k, 1).delivered for k in range(replicates)]
    rt = robots * timing_ticks
    return {"robot_ticks": rt, "loop_seconds": loops, "replicate_seconds": walls, "replicate_cpu_seconds": cpus,
            "robot_ticks_per_s": rt / min(loops), "robot_ticks_per_s_whole_replicate": rt / min(walls),
            "robot_ticks_per_cpu_s": rt / min(cpus),
            "delivered": delivered, "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def with_mesa(robots: int, timing_ticks: int, task_ticks: int, replicates: int) -> dict:
    rss_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    Foraging = build_model_class()
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    secs, cpus, delivered = [], [], []
    for k in range(replicates):
        m = Foraging(robots, seed=1 + k)
        t0, c0 = time.perf_counter(), time.thread_time()
        for _ in range(timing_ticks):
            m.step()
        secs.append(time.perf_counter() - t0)
        cpus.append(time.thread_time() - c0)
        for _ in range(task_ticks - timing_ticks):
            m.step()
        delivered.append(m.delivered)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    rt = robots * timing_ticks
    import mesa
    return {"mesa": mesa.__version__, "robot_ticks": rt, "step_seconds": secs, "step_cpu_seconds": cpus,
            "robot_ticks_per_s": rt / min(secs), "robot_ticks_per_cpu_s": rt / min(cpus),
            "delivered": delivered, "peak_rss_mib": rss / 1024, "import_rss_growth_mib": (rss0 - rss_before) / 1024,
            "rss_growth_mib": (rss - rss0) / 1024}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=20)
    ap.add_argument("--our-ticks", type=int, default=100_000, help="ticks per timed replicate of ours")
    ap.add_argument("--mesa-ticks", type=int, default=1_000, help="ticks per timed Mesa run")
    ap.add_argument("--task-ticks", type=int, default=3_000, help="ticks of the runs whose deliveries are compared")
    ap.add_argument("--replicates", type=int, default=3)
    ap.add_argument("--json", type=Path, default=None)
    a = ap.parse_args(argv)
    if a.task_ticks < a.mesa_ticks:
        ap.error("--task-ticks must be at least --mesa-ticks (the timed Mesa run is the start of the task run)")
    o = ours(a.robots, a.our_ticks, a.task_ticks, a.replicates)
    print(f"endocrine: {o['robot_ticks_per_s']:.3e} robot-ticks/s (compiled loop, best of {a.replicates} x "
          f"{a.our_ticks} ticks), {o['robot_ticks_per_s_whole_replicate']:.3e} with each replicate's set-up; "
          f"peak RSS {o['peak_rss_mib']:.0f} MiB", flush=True)
    m = with_mesa(a.robots, a.mesa_ticks, a.task_ticks, a.replicates)
    print(f"Mesa {m['mesa']}: {m['robot_ticks_per_s']:.3e} robot-ticks/s (model.step, best of {a.replicates} x "
          f"{a.mesa_ticks} ticks); peak RSS {m['peak_rss_mib']:.0f} MiB (importing Mesa +{m['import_rss_growth_mib']:.0f} "
          f"MiB, its runs +{m['rss_growth_mib']:.0f} MiB)")
    ratio = o["robot_ticks_per_s"] / m["robot_ticks_per_s"]
    ratio_whole = o["robot_ticks_per_s_whole_replicate"] / m["robot_ticks_per_s"]
    ratio_cpu = o["robot_ticks_per_cpu_s"] / m["robot_ticks_per_cpu_s"]
    print(f"ratio endocrine / Mesa: {ratio:.0f}x (compiled loop, wall), {ratio_whole:.0f}x (whole replicates, wall), "
          f"{ratio_cpu:.0f}x (per CPU-second: endocrine {o['robot_ticks_per_cpu_s']:.3e}, Mesa "
          f"{m['robot_ticks_per_cpu_s']:.3e})")
    print(f"items delivered in {a.task_ticks} ticks ({a.task_ticks * DT:.0f} s), per replicate: "
          f"endocrine {o['delivered']}, Mesa {m['delivered']}")
    out = {"machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
           "load_average": os.getloadavg(), "python": platform.python_version(),
           "date": time.strftime("%Y-%m-%d %H:%M"), "robots": a.robots, "ours": o, "mesa": m,
           "ratio": ratio, "ratio_whole_replicate": ratio_whole, "ratio_cpu": ratio_cpu}
    if a.json:
        a.json.write_text(json.dumps(out, indent=1))
    return out


if __name__ == "__main__":
    main()
