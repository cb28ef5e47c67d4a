"""Running a compiled controller in a scenario: replicates, threads, results.

The simulator depends only on the compiled-controller interface (:mod:`endocrine.backend.runtime`):
the model's layout (input, output, state and behaviour names), its kernel with the documented
signature, its parameter vector and its initial state. The kernel is handed to the engine's
tick loop as a first-class function, so the loop is compiled once for every model.
"""
from __future__ import annotations

import math
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from endocrine.lang.ir import bearing_sign_only, reads_bearing, reads_messages
from endocrine.backend.runtime import Controller, replicate_seed, robot_seeds
from endocrine.sim import engine as E
from endocrine.sim.engine import data as D
from endocrine.sim.engine.geometry import seg_point
from endocrine.sim.scenario import Scenario, point_in_polygon

class ScenarioMismatch(ValueError):
    """The scenario cannot serve the model (a missing input, behaviour, output or family)."""


def runner_module(ctl: Controller):
    """Compile (or load from the cache) the model's kernel for the simulator; the tick loop
    itself is compiled once for every model (:mod:`endocrine.sim.engine.loop`)."""
    if ctl.target != "numba":
        raise ValueError("the simulator runs compiled (numba) controllers; got target " + repr(ctl.target))
    return ctl.kernel


def engine_is_compiled() -> bool:
    """Whether this engine version's compiled code is in the cache (else the first run compiles
    it, once: about two minutes on a 2-core machine)."""
    from endocrine.sim.engine._cache import engine_cache_dir
    d = engine_cache_dir()
    return d.is_dir() and any(d.glob("loop._run-*.nbi"))


def robot_seeds_for(seed: int, n: int, k: int) -> np.ndarray:
    """Controller seeds of replicate k's robots (``endocrine.backend.runtime.robot_seeds``, the one derivation)."""
    return robot_seeds(seed, n, 1, first=k)


#: the largest swarm whose robot-to-robot lines of sight are shared through an n x n table
#: (4 MiB at 2048 robots); larger swarms test each pair from both ends
LOS_PAIR_MAX = 2048


def _convex(poly) -> bool:
    """Is the polygon convex (no segment between two points inside it crosses an edge)? Every
    turn the same way, and once round in all: a star turns the same way but twice round.

    >>> _convex([(0, 0), (1, 0), (1, 1), (0, 1)]), _convex([(0, 0), (2, 0), (1, 0.5), (2, 1), (0, 1)])
    (True, False)
    >>> _convex([(0, 3), (1.8, -2.4), (-2.9, 1), (2.9, 1), (-1.8, -2.4)])      # a pentagram
    False
    """
    m = len(poly)
    signs, turned = set(), 0.0
    for a in range(m):
        (x1, y1), (x2, y2), (x3, y3) = poly[a], poly[(a + 1) % m], poly[(a + 2) % m]
        c = (x2 - x1) * (y3 - y2) - (y2 - y1) * (x3 - x2)
        if c != 0:
            signs.add(c > 0)
        turned += math.atan2(c, (x2 - x1) * (x3 - x2) + (y2 - y1) * (y3 - y2))
    return m >= 3 and len(signs) == 1 and abs(abs(turned) - 2 * math.pi) < 1e-6


@dataclass
class ReplicateResult:
    replicate: int
    seed: int
    samples: np.ndarray          # (n_samples, metrics + states)
    stop_tick: int
    delivered: int
    energy: float
    mapped: int
    messages_dropped: bool = False
    trace: np.ndarray | None = None
    paths: np.ndarray | None = None
    items0: np.ndarray | None = None     # item positions at the start
    items_left: np.ndarray | None = None  # item state at the end (0 free, 1 carried, 2 delivered)
    loop_seconds: float = 0.0            # wall time of the compiled tick loop alone
    jam: dict = field(default_factory=dict)  # blocked time, carrying at the end, distance, time per state
    reporters: np.ndarray | None = None  # (n_samples, reporters): the declared reporters (sim.reporters)


@dataclass
class Simulation:
    ctl: Controller
    scenario: Scenario
    robots: int | None = None
    ticks: int | None = None
    families: dict = field(default_factory=dict)

    def __post_init__(self):
        sc = self.scenario
        L = self.ctl.layout
        self.n_robots = self.robots or sc.robots.count
        self.n_ticks = self.ticks or sc.ticks
        self.check_compatible()
        areas = sc.areas
        self.families = {f: len(areas) for f in L.families if f == "area"} if areas else {}
        for f in self.ctl.model.families:
            if f.members is not None:
                self.families.pop(f.name, None)
        self.uses_messages = bool(L.E) or reads_messages(self.ctl.model)
        #: the engine computes the messages' bearings (an atan2 each) only for a model that reads them,
        #: and only their sign where that is all the model looks at (D.MSGS_BEARING_SIGN)
        self.uses_bearing = reads_bearing(self.ctl.model)
        self.bearing_sign_only = self.uses_bearing and bearing_sign_only(self.ctl.model)
        #: the declared reporters (a :class:`sim.reporters.ReporterSet`), or None
        self.reporters = None
        self._static()

    @property
    def message_mode(self) -> int:
        """What the engine's messages compute for this model: 0 (none), ``D.MSGS`` (all),
        ``D.MSGS_NO_BEARING`` or ``D.MSGS_BEARING_SIGN``."""
        if not self.uses_messages:
            return 0
        if not self.uses_bearing:
            return D.MSGS_NO_BEARING
        return D.MSGS_BEARING_SIGN if self.bearing_sign_only else D.MSGS

    # -- can this scenario serve the model? --
    def check_compatible(self):
        """The model is checked through the host profile ``endocrine check`` uses (declared once in
        :mod:`endocrine.sim.host`), then against what this scenario has (areas, an item target, messages)."""
        sc, L, m = self.scenario, self.ctl.layout, self.ctl.model
        from endocrine.sim.host import offers, profile_names
        if m.host not in profile_names():
            raise ScenarioMismatch(f"model '{m.name}' is written for host '{m.host}'; the simulator provides "
                                   f"the hosts {', '.join(profile_names())}")
        tick_s = D.TICK_S
        if getattr(m, "tick_s", None) is not None and abs(m.tick_s - tick_s) > 1e-12:
            raise ScenarioMismatch(f"model '{m.name}' declares a tick of {m.tick_s:g} s; the simulator's tick is "
                                   f"{tick_s:g} s (write 'tick {tick_s:g} s', or durations in ticks)")
        offer = offers(m.host)
        problems = []
        for s in L.inputs:
            if s.name not in offer["inputs"]:
                problems.append(f"input '{s.name}': host '{m.host}' provides {', '.join(sorted(offer['inputs']))}")
            elif s.name in ("floor", "in_area") and not sc.areas:
                problems.append(f"input '{s.name}': scenario '{sc.name}' has no foraging areas")
            elif s.name in ("demand", "area_demand") and sc.demand.target_items <= 0:
                problems.append(f"input 'demand': scenario '{sc.name}' sets no item target ([demand] target_items)")
        for o in L.outputs:
            if o.name not in offer["outputs"]:
                problems.append(f"output '{o.name}': host '{m.host}' takes {', '.join(sorted(offer['outputs']))}")
            elif o.name == "target_area" and not sc.areas:
                problems.append(f"output 'target_area': scenario '{sc.name}' has no foraging areas")
        for st, b in zip(L.states, L.behaviours):
            if b not in offer["behaviours"]:
                problems.append(f"behaviour '{b}' (state '{st}'): host '{m.host}' runs "
                                f"{', '.join(sorted(offer['behaviours']))}")
            elif b == "go_to_area" and not sc.areas:
                problems.append(f"behaviour 'go_to_area' (state '{st}'): scenario '{sc.name}' has no foraging areas")
        for f in m.families:
            if f.members is None and (f.name != "area" or not sc.areas):
                problems.append(f"family '{f.name}': scenario '{sc.name}' defines "
                                + ("no foraging areas" if f.name == "area" else "only the family 'area'"))
        if (L.E or reads_messages(m)) and not sc.has_messages:
            problems.append(f"messages: scenario '{sc.name}' has no range-and-bearing ([sensors] rab = 0)")
        if problems:
            raise ScenarioMismatch(f"scenario '{sc.name}' cannot run model '{m.name}':\n  " + "\n  ".join(problems))

    # -- the static world --
    def _static(self):
        sc = self.scenario
        walls, groups, names = [], [], {}
        pts = sc.boundary.points()
        for a in range(len(pts)):
            (x1, y1), (x2, y2) = pts[a], pts[(a + 1) % len(pts)]
            walls.append((x1, y1, x2, y2))
            groups.append(D.WALL_BOUNDARY)
        for w in sc.walls:
            g = names.setdefault(w.name, len(names)) if w.name else D.WALL_UNNAMED
            ps = list(w.points) + ([w.points[0]] if w.closed else [])
            for (x1, y1), (x2, y2) in zip(ps, ps[1:]):
                walls.append((x1, y1, x2, y2))
                groups.append(g)
        self.wall_groups = names
        xs = [p[0] for p in pts] + [c for w in walls for c in (w[0], w[2])]
        ys = [p[1] for p in pts] + [c for w in walls for c in (w[1], w[3])]
        bbox = (min(xs) - 0.5, min(ys) - 0.5, max(xs) + 0.5, max(ys) + 0.5)
        floors = sorted({r.floor for r in sc.regions} | {"nest"})
        self.floors = floors
        areas = sc.areas
        types = list(sc.robots.types) or ["default"]
        self.types = types
        ff = np.ones((len(types), len(floors)))
        for t, name in enumerate(types):
            rt = sc.robots.types.get(name)
            if rt is None:
                continue
            for f, sp in rt.floor_speed.items():
                ff[t, floors.index(f)] = sp / sc.robots.speed
            for f, k in rt.floor_factor.items():
                ff[t, floors.index(f)] = k
        area_floors = [floors.index(a.floor) for a in areas]
        # the floor a wheel type "suits": where that type is the fastest of the types (spec
        # section 3, revised Decision), not where the robot itself is fastest
        best = np.zeros((len(types), len(floors)), dtype=np.bool_)
        for f in range(len(floors)):
            top = ff[:, f].max()
            for t in range(len(types)):
                best[t, f] = len(types) > 1 and ff[t, f] >= top - 1e-12
        nests = [r for r in sc.regions if r.kind == "nest"]
        nest_rect = nests[0].rect if nests else (0.0, 0.0, 0.0, 0.0)
        self.boundary = pts
        inner = [w for w, g in zip(walls, groups) if g != D.WALL_BOUNDARY]
        self.nest_open = self._open_sides(nest_rect, inner) if nests else (False, False, False, False)
        regs = sc.regions
        r, s, en, av = sc.robots, sc.sensors, sc.energy, sc.avoidance
        vmax_tick = 0.01 * D.TICK_S * max([r.speed * float(ff.max())] + [60.0])
        fcell = max(s.avoid_range + 2 * r.radius, 2 * r.radius + 2 * vmax_tick)
        ccell = max(s.rab, fcell)
        # the camera searches rings of these cells outward: half its range measured fastest (2026-12-17:
        # Chapter 4-6 arenas, against a quarter and the whole range)
        icell = max(s.camera / 2, 0.25)
        wx, wy = bbox[2] - bbox[0], bbox[3] - bbox[1]
        grid = lambda cell: (max(1, int(math.ceil(wx / cell))), max(1, int(math.ceil(wy / cell))))
        from endocrine.sim.host import MAX_NEIGHBOURS
        coef = (list(en.coefficients) + [0.0] * 5)[:5]
        settings = dict(
            dt=D.TICK_S, radius=r.radius, speed=r.speed, turn=math.radians(r.turn_rate) * D.TICK_S, axle=r.axle,
            avoid_range=s.avoid_range, contact_range=s.contact_range, avoid_cone=math.radians(s.avoid_cone),
            camera=s.camera, rab=s.rab, max_msgs=MAX_NEIGHBOURS,
            delta=av.delta, no_turn=math.radians(av.no_turn),
            soft_turn=math.radians(av.soft_turn), hard_turn=math.radians(av.hard_turn), goal_weight=av.goal_weight,
            has_nest=int(bool(nests)), nest_x0=nest_rect[0], nest_y0=nest_rect[1], nest_x1=nest_rect[2],
            nest_y1=nest_rect[3], nest_open_b=int(self.nest_open[0]), nest_open_r=int(self.nest_open[1]),
            nest_open_t=int(self.nest_open[2]), nest_open_l=int(self.nest_open[3]),
            home_depth=sc.nest.home_depth, rest_depth=sc.nest.rest_depth, settle_ticks=sc.nest.settle_ticks,
            energy_poly=int(en.model == "polynomial"), e_fwd=en.forward, e_turn=en.turning, e_still=en.stationary,
            e_carry=en.carrying, p0=coef[0], p1=coef[1], p2=coef[2], p3=coef[3], p4=coef[4], zeta=r.wear_zeta,
            pickup=sc.items.pickup_distance, item_value=sc.items.value, respawn=int(sc.items.respawn),
            items_total=sc.item_total(), demand_t=float(sc.demand.target_items), allot=sc.demand.allotted_s,
            stop=D.STOP_RULES.index(sc.stop),
            turn_p=sc.random_walk.turn_probability, max_turn=math.radians(sc.random_walk.max_turn),
            fcell=fcell, fnx=grid(fcell)[0], fny=grid(fcell)[1], ccell=ccell, cnx=grid(ccell)[0], cny=grid(ccell)[1],
            icell=icell, inx=grid(icell)[0], iny=grid(icell)[1], mnx=grid(D.MAP_CELL)[0], mny=grid(D.MAP_CELL)[1],
            nareas=len(areas),
            demand_ut={"s": 1.0, "tick": D.TICK_S, "tick_s": D.TICK_S}[sc.demand.time_unit],
            demand_utt={"s": 1.0, "tick": D.TICK_S, "tick_s": 1.0}[sc.demand.time_unit],
            area_share=1.0 if sc.demand.area_target == "full" or not areas else 1.0 / len(areas),
            rab_robots=int(s.rab_occluded_by_robots))
        #: the settings by name (Python numbers), and the vector the engine reads
        self.settings = D.Settings(**{k: (int(v) if k in D.INT_SETTINGS else float(v)) for k, v in settings.items()})
        self.S = D.settings_vector(self.settings)
        convex = _convex(pts)          # line of sight need not test a convex boundary's edges
        self.W = D.World(
            walls=np.asarray(walls, dtype=np.float64).reshape(-1, 4),
            wall_box=np.asarray([(min(a, c), min(b, d), max(a, c), max(b, d)) for a, b, c, d in walls],
                                dtype=np.float64).reshape(-1, 4), wall_group=np.asarray(groups, dtype=np.int64),
            los_walls=np.asarray([k for k, g in enumerate(groups) if g != D.WALL_BOUNDARY or not convex],
                                 dtype=np.int64),
            reg_rect=np.asarray([x.rect for x in regs], dtype=np.float64).reshape(-1, 4),
            reg_kind=np.asarray([D.REG_NEST if x.kind == "nest" else D.REG_AREA for x in regs], dtype=np.int64),
            reg_area=np.asarray([areas.index(x) if x.kind == "area" else -1 for x in regs], dtype=np.int64),
            area_center=np.asarray([((a.rect[0] + a.rect[2]) / 2, (a.rect[1] + a.rect[3]) / 2) for a in areas],
                                   dtype=np.float64).reshape(-1, 2),
            area_rect=np.asarray([a.rect for a in areas], dtype=np.float64).reshape(-1, 4),
            floor_factor=ff, bbox=np.asarray(bbox, dtype=np.float64), type_best=best)
        self.area_floors = np.asarray(area_floors, dtype=np.int64)
        ev = []
        for e in sc.events:
            if e.remove_wall is not None:
                ev.append((e.at, D.EV_REMOVE_WALL, names[e.remove_wall], 0))
            elif e.swap_floors is not None:
                ev.append((e.at, D.EV_SWAP_FLOORS, floors.index(e.swap_floors[0]), floors.index(e.swap_floors[1])))
            elif e.add_robots is not None:
                ev.append((e.at, D.EV_ADD_ROBOTS, e.add_robots, 0))
            else:
                ev.append((e.at, D.EV_REMOVE_ROBOTS, e.remove_robots, 0))
        #: the events as rows (tick, EV_ kind, a, b)
        self.events = np.asarray(ev, dtype=np.int64).reshape(-1, 4)
        self.extra_robots = sum(e.add_robots or 0 for e in sc.events)
        from endocrine.sim.scenario import MAX_ROBOTS
        if self.n_robots + self.extra_robots > MAX_ROBOTS:
            raise ValueError(f"scenario '{sc.name}': {self.n_robots:,} robots and {self.extra_robots:,} added by its "
                             f"events make {self.n_robots + self.extra_robots:,}; a run holds at most {MAX_ROBOTS:,}")
        self.start_rect, self.start_sites = self._start_region(self.n_robots)

    def _open_sides(self, rect, inner_walls):
        """Which sides of the nest (bottom, right, top, left) open onto the arena: a point just
        outside the side's middle lies inside the arena and is not behind a wall."""
        x0, y0, x1, y1 = rect
        probes = (((x0 + x1) / 2, y0 - 0.05), (x1 + 0.05, (y0 + y1) / 2), ((x0 + x1) / 2, y1 + 0.05),
                  (x0 - 0.05, (y0 + y1) / 2))
        return tuple(self._free_of_walls(px, py, 0.03, inner_walls) for px, py in probes)

    def _start_region(self, n0):
        """The start rectangle and its free lattice sites. When the scenario's rectangle holds fewer
        than ``n0`` robots it grows about its centre, by one robot spacing per side at a time,
        inside the arena's bounding box, until it does (spec section 1: start regions that fit
        every swarm size the protocols use); an error only when the whole arena is too small."""
        sc = self.scenario
        r = sc.robots.radius
        x0, y0, x1, y1 = sc.robots.start
        step = 2 * r + 0.02
        bx0, by0, bx1, by1 = self.W.bbox
        for _ in range(2000):
            sites = self._sites((x0, y0, x1, y1), r, step)
            if len(sites) >= n0:
                return np.asarray((x0, y0, x1, y1), dtype=np.float64), sites
            if x0 <= bx0 and y0 <= by0 and x1 >= bx1 and y1 >= by1:
                break
            x0, y0, x1, y1 = max(x0 - step, bx0), max(y0 - step, by0), min(x1 + step, bx1), min(y1 + step, by1)
        raise ValueError(f"scenario '{sc.name}': the arena fits {len(sites)} robots without overlap, not {n0} "
                         f"(hint: a smaller --robots, or a larger arena)")

    def _sites(self, rect, r, step):
        x0, y0, x1, y1 = rect
        cols = max(1, int((x1 - x0 - 2 * r) // step) + 1)
        rows = max(1, int((y1 - y0 - 2 * r) // step) + 1)
        if cols * rows > 50_000_000:
            return []
        walls = self.W.walls
        out = []
        for q in range(rows):
            y = y0 + r + q * step
            if y > y1 - r:
                continue
            for c in range(cols):
                x = x0 + r + c * step
                if x <= x1 - r and self._free_of_walls(x, y, r, walls):
                    out.append((x, y))
        return out

    def type_counts(self) -> list[int]:
        sc = self.scenario
        if not sc.robots.types:
            return [self.n_robots]
        base = [t.count for t in sc.robots.types.values()]
        total = sum(base)
        if self.n_robots == total:
            return base
        raw = [self.n_robots * b / total for b in base]
        counts = [int(math.floor(x)) for x in raw]
        for k in sorted(range(len(raw)), key=lambda k: -(raw[k] - counts[k]))[: self.n_robots - sum(counts)]:
            counts[k] += 1
        return counts

    # -- one replicate --
    def _replicate_arrays(self, k: int, seed: int):
        sc, W = self.scenario, self.W
        n0 = self.n_robots
        n = n0 + self.extra_robots
        rseed = replicate_seed(seed, k)
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(k, 1)))
        # robots on a jittered lattice in the start region: never overlapping
        sites = self.start_sites
        pick = rng.permutation(len(sites))[:n0]
        X = np.full(n, np.nan)
        Y = np.full(n, np.nan)
        for i, s in enumerate(pick):
            X[i] = sites[s][0] + rng.uniform(-0.009, 0.009)
            Y[i] = sites[s][1] + rng.uniform(-0.009, 0.009)
        th = np.where(np.arange(n) < n0, rng.uniform(-np.pi, np.pi, n), 0.0)
        typ = np.zeros(n, dtype=np.int64)
        c = 0
        for t, cnt in enumerate(self.type_counts()):
            typ[c:c + cnt] = t
            c += cnt
        typ[n0:] = typ[n0 - 1] if n0 else 0
        items = self._place_items(rng)
        ni = len(items)
        cell_n = lambda nx, ny: int(nx * ny) + 1
        S = self.settings
        from endocrine.sim.host import MAX_NEIGHBOURS
        cap = max(1, n * min(max(n - 1, 1), MAX_NEIGHBOURS)) if self.uses_messages else 1
        mcap = 200_000 if any(b == "wall_follow" for b in self.ctl.layout.behaviours) else 1
        n_st = max(1, len(self.ctl.layout.states))
        f, i, b = D.robot_tables(n)
        R = D.Rep(
            f=f, i=i, b=b, item_f=np.asarray(items, dtype=np.float64).reshape(ni, 2).T.copy(),
            item_i=np.asarray([[D.ITEM_FREE] * ni, [self._area_of(*p) for p in items]], dtype=np.int64).reshape(2, ni),
            wall_on=np.ones(W.walls.shape[0], np.bool_),
            area_floor=self.area_floors.copy(), HX=np.zeros((len(D.HOST_INPUTS), n)),
            counters=np.zeros(D.N_COUNTERS, np.int64), seed=np.asarray([rseed], dtype=np.uint64),
            rcell_start=np.zeros(cell_n(S.fnx, S.fny), np.int64), rcell_items=np.zeros(n, np.int64),
            ccell_start=np.zeros(cell_n(S.cnx, S.cny), np.int64), ccell_items=np.zeros(n, np.int64),
            icell_start=np.zeros(cell_n(S.inx, S.iny), np.int64), icell_items=np.zeros(max(ni, 1), np.int64),
            map_head=np.full(cell_n(S.mnx, S.mny), -1, np.int64), map_next=np.zeros(mcap, np.int64),
            map_x=np.zeros(mcap), map_y=np.zeros(mcap),
            msg_off=np.zeros(n + 1, np.int64), msg_src=np.zeros(cap, np.int64), msg_dist=np.zeros(cap),
            msg_bear=np.zeros(cap), los_pair=np.zeros((n, n) if self.uses_messages and n <= LOS_PAIR_MAX else (0, 0),
                                                      np.uint8),
            nb_j=np.zeros(n, np.int64), nb_f=np.zeros((3, n)),
            state_t=np.zeros((len(D.STATE_FIELDS), n_st), np.int64))
        R.x[:], R.y[:], R.th[:], R.typ[:] = X, Y, th, typ
        R.active[:] = np.arange(n) < n0
        R.counters[D.CT_ACTIVE] = n0
        R.counters[D.CT_ITEMS_DIRTY] = 1
        st = self.ctl.init(n, seed=0, families=self.families)
        st.I[int(st.off[self.ctl.layout.I[-1].index])] = robot_seeds_for(seed, n, k)
        return R, st, cap

    def _area_of(self, x, y) -> int:
        for k, a in enumerate(self.scenario.areas):
            if a.rect[0] <= x <= a.rect[2] and a.rect[1] <= y <= a.rect[3]:
                return k
        return -1

    def _free_of_walls(self, x, y, r, walls=None) -> bool:
        for (x1, y1, x2, y2) in (self.W.walls if walls is None else walls):
            d, _, _ = seg_point(x1, y1, x2, y2, x, y)
            if d < r + 0.01:
                return False
        return point_in_polygon(x, y, self.boundary)

    def _place_items(self, rng) -> list[tuple[float, float]]:
        sc = self.scenario
        out = []
        nests = [r.rect for r in sc.regions if r.kind == "nest"]
        in_nest = lambda x, y: any(a <= x <= c and b <= y <= d for a, b, c, d in nests)

        def sample(rects, count, polygon=None):
            areas = np.asarray([(c - a) * (d - b) for a, b, c, d in rects])
            got, tries = 0, 0
            while got < count:
                tries += 1
                if tries > 1000 * (count + 10):
                    raise ValueError(f"scenario '{sc.name}': cannot place {count} items in {rects}")
                a, b, c, d = rects[rng.choice(len(rects), p=areas / areas.sum())]
                x, y = rng.uniform(a, c), rng.uniform(b, d)
                if in_nest(x, y) or not self._free_of_walls(x, y, 0.02) or (polygon and not point_in_polygon(x, y, polygon)):
                    continue
                out.append((x, y))
                got += 1
        if sc.items.count:
            rects = list(sc.items.place) or [(min(p[0] for p in self.boundary), min(p[1] for p in self.boundary),
                                              max(p[0] for p in self.boundary), max(p[1] for p in self.boundary))]
            sample(rects, sc.items.count)
        for g in sc.items.groups:
            if not g.count:                 # (an empty group may name no place at all)
                continue
            rects = list(g.rects) or [(min(p[0] for p in g.polygon), min(p[1] for p in g.polygon),
                                       max(p[0] for p in g.polygon), max(p[1] for p in g.polygon))]
            sample(rects, g.count, g.polygon or None)
        for reg, cnt in sc.items.per_region.items():
            rect = next(r.rect for r in sc.regions if r.name == reg)
            sample([rect], cnt)
        return out

    def trace_columns(self) -> list[str]:
        L = self.ctl.layout
        sizes = self.families
        cols = []
        for s in L.F:
            k = sizes.get(s.family, 1) if s.family else 1
            label = {"hormone": "", "memory": "memory:", "prevlet": "prev:"}[s.kind]
            cols += [f"{label}{s.name}" + (f"[{j}]" if s.family else "") for j in range(k)]
        cols += [f"input:{s.name}" for s in L.X] + [f"output:{s.name}" for s in L.O] + ["state"]
        return cols

    def loop_args(self, st, P=None, **recording):
        """The tick loop's bundle (:class:`sim.engine.loop.Args`) for the model state ``st`` (from
        :meth:`_replicate_arrays`): the model's arrays and maps, the events, and what to record,
        ``recording`` naming any of samples, trace_ids, trace, path_every, paths, snap_src, snap,
        hist, hist_t (by default: nothing recorded). The runner and the viewer both build it here,
        so both call the same compiled loop."""
        L = self.ctl.layout
        n = st.n
        A = dict(
            F=st.F, I=st.I, X=np.zeros((len(L.X), n)), O=np.zeros((len(L.O), n)), EP=st.EP, EN=st.EN, off=st.off,
            fam=np.asarray([st.families[f] for f in L.families], dtype=np.int64),
            P=self.ctl.param_vector() if P is None else P,
            xmap=np.asarray([D.HOST_INPUTS.index(s.name) for s in L.X], dtype=np.int64),
            omap=np.asarray([next((s.index for s in L.O if s.name == o), -1) for o in D.HOST_OUTPUTS], dtype=np.int64),
            bmap=np.asarray([D.BEHAVIOURS.index(b) for b in L.behaviours] or [0], dtype=np.int64),
            state_row=np.int64(st.off[L.I[0].index]), n_states=np.int64(max(1, len(L.states))),
            need_msgs=np.int64(self.message_mode), err=np.zeros(4, dtype=np.int64), ev=self.events,
            start_rect=self.start_rect, sample_every=np.int64(self.scenario.sample_every),
            samples=np.zeros((0, len(D.METRICS) + max(1, len(L.states)))),
            trace_ids=np.zeros(0, dtype=np.int64), trace=np.zeros((1, 1, 1)), path_every=np.int64(0),
            paths=np.zeros((1, 1, 3)), snap_src=np.zeros((0, 2), dtype=np.int64), snap=np.zeros((1, 0, 1)),
            hist=np.zeros((0, 1, 1), dtype=np.float32), hist_t=np.zeros(1, dtype=np.int64),
            status=np.zeros(2, dtype=np.int64))
        for k, v in recording.items():
            if k not in ("samples", "trace_ids", "trace", "path_every", "paths", "snap_src", "snap", "hist", "hist_t"):
                raise TypeError(f"loop_args: unknown recording '{k}'")
            A[k] = np.int64(v) if k == "path_every" else v
        return E.Args(**A)

    def run_replicate(self, k: int, seed: int, trace_ids=(), path_every: int = 0, P=None) -> ReplicateResult:
        """Replicate k of a run with this seed. ``P``: a parameter vector to use instead of the
        controller's (``ctl.param_vector_for(...)``), so that threads can run different ones.
        With :attr:`reporters` set, the result's ``reporters`` holds their value at every sample."""
        ctl = self.ctl
        L = ctl.layout
        kernel = runner_module(ctl)
        R, st, cap = self._replicate_arrays(k, seed)
        if P is not None:
            # initial values that depend on a parameter (``init H_init``) take the run's values
            fresh = ctl.init(st.n, seed=0, families=self.families, params=ctl.params_of_vector(P))
            seed_row = int(st.off[L.I[-1].index])
            fresh.I[seed_row] = st.I[seed_row]
            st = fresh
        items0 = np.stack([R.item_x.copy(), R.item_y.copy()], axis=1)
        n = st.n
        n_states = max(1, len(L.states))
        samples = np.zeros((self.n_ticks // self.scenario.sample_every + 1, len(D.METRICS) + n_states))
        tids = np.asarray([t for t in trace_ids if t < n], dtype=np.int64)
        ncols = len(self.trace_columns())
        trace = np.zeros((self.n_ticks if len(tids) else 1, max(len(tids), 1), ncols))
        paths = np.full((self.n_ticks // path_every + 1 if path_every else 1, n, 3), np.nan)
        rep = self.reporters
        snap_src = rep.sources if rep else np.zeros((0, 2), dtype=np.int64)
        snap = np.zeros((samples.shape[0], len(snap_src), n) if rep else (1, 0, 1))
        A = self.loop_args(st, P, samples=samples, trace_ids=tids, trace=trace, path_every=path_every, paths=paths,
                           snap_src=snap_src, snap=snap)
        PV = A.P
        err = A.err
        t0 = time.perf_counter()
        stop = E.run(kernel, self.W, self.S, R, A, 0, self.n_ticks)
        loop_seconds = time.perf_counter() - t0
        if err[D.KE_KIND] != D.KERR_NONE:
            ctl.raise_kernel_error(err, st)
        n_rec = min(stop // self.scenario.sample_every + (1 if stop < self.n_ticks else 0), samples.shape[0])
        n_full = self.n_ticks // self.scenario.sample_every
        samples = samples[:max(n_full, n_rec)]
        if 0 < n_rec < len(samples):          # stopped early: later samples hold the final values
            samples[n_rec:] = samples[n_rec - 1]
            samples[n_rec:, 0] = (np.arange(n_rec, len(samples)) + 1) * self.scenario.sample_every
        values = None
        if rep:
            m = min(max(n_rec, 0), len(samples))
            values = np.full((len(samples), len(rep.names)), np.nan)
            if m:
                values[:m] = rep.values(snap[:m], PV, samples[:m, 0])
                values[m:] = values[m - 1]
        return ReplicateResult(replicate=k, seed=seed, samples=samples, stop_tick=int(stop),
                               delivered=int(R.counters[D.CT_DELIVERED]), energy=float(R.energy.sum()),
                               mapped=int(R.counters[D.CT_NMAP]), messages_dropped=bool(R.counters[D.CT_DROPPED] > 0),
                               trace=trace[:stop] if len(tids) else None, paths=paths if path_every else None,
                               items0=items0, items_left=R.item_state.copy(), loop_seconds=loop_seconds,
                               jam=self._jam(R, int(stop)), reporters=values)

    def _jam(self, R, stop: int) -> dict:
        """The jam figures of a replicate (spec section 4b): how long robots that wanted to drive
        were refused (blocked by a wall or a robot) and how long they turned on the spot instead,
        how many carry an item at the end, how far they got from the nest, and the share of
        robot-time in each state."""
        act = R.active
        moving = R.moving_ticks[act]
        blocked = R.blocked_ticks[act]
        turning = R.turning_ticks[act]
        per_robot = np.where(moving > 0, 100.0 * blocked / np.maximum(moving, 1), 0.0)
        states = list(self.ctl.layout.states) or ["-"]
        total = max(1, int(R.state_ticks.sum()))
        n_act = int(act.sum())
        carrying = int((R.carry[act] >= 0).sum())
        out = {"blocked_pct": float(100.0 * blocked.sum() / max(1, moving.sum())),
               "blocked_pct_max": float(per_robot.max()) if n_act else 0.0,
               "turning_pct": float(100.0 * turning.sum() / max(1, moving.sum())),
               "carrying_end": carrying,
               "carrying_end_pct": 100.0 * carrying / max(1, n_act),
               "max_dist_from_nest": float(R.max_dist[act].max()) if n_act else 0.0,
               "median_max_dist_from_nest": float(np.median(R.max_dist[act])) if n_act else 0.0,
               "messages_dropped": int(R.counters[D.CT_DROPPED])}
        for k, s in enumerate(states):
            out[f"time:{s}"] = float(R.state_ticks[k] / total) if k < len(R.state_ticks) else 0.0
            # the share of that state's robot-time spent blocked
            out[f"blocked:{s}"] = float(100.0 * R.state_blocked[k] / max(1, R.state_ticks[k])) if k < len(R.state_ticks) else 0.0
            out[f"turning:{s}"] = float(100.0 * R.state_turning[k] / max(1, R.state_ticks[k])) if k < len(R.state_ticks) else 0.0
        return out

    def run(self, seed: int = 0, replicates: int = 1, workers: int = 1, trace_ids=(), path_every: int = 0,
            progress=None, trace_replicates=(0,)) -> list[ReplicateResult]:
        """Run replicates 0..replicates-1 (in threads when workers > 1); the same numbers whatever
        the number of workers. ``trace_ids`` are traced in the replicates ``trace_replicates``
        (default replicate 0); ``path_every`` (the render's paths) is kept for replicate 0."""
        runner_module(self.ctl)     # compile (or load) once, before the threads start
        jobs = range(replicates)
        traced = set(trace_replicates)
        args = lambda k: (k, seed, trace_ids if k in traced else (), path_every if k == 0 else 0)
        if workers <= 1:
            out = []
            for k in jobs:
                out.append(self.run_replicate(*args(k)))
                if progress:
                    progress()
            return out
        with ThreadPoolExecutor(max_workers=workers) as pool:
            futs = [pool.submit(self.run_replicate, *args(k)) for k in jobs]
            out = []
            for f in futs:
                out.append(f.result())
                if progress:
                    progress()
        return out


#: the jam figures every replicate reports (besides ``time:<state>``), with their meaning
JAM_FIGURES = {
    "blocked_pct": "% of the ticks in which robots wanted to drive but were refused (a wall or a robot in the way, "
                   "after trying to slide along it)",
    "blocked_pct_max": "the same for the most blocked robot",
    "turning_pct": "% of the ticks in which robots wanted to drive but turned on the spot instead (a hard turn, "
                   "or a wall follower lining up with its wall): a manoeuvre, not a jam",
    "carrying_end": "robots carrying an item when the run ends",
    "carrying_end_pct": "% of the robots carrying an item when the run ends",
    "max_dist_from_nest": "m: the furthest any robot got from the nest",
    "median_max_dist_from_nest": "m: the median over robots of the furthest each got from the nest",
    "messages_dropped": "range-and-bearing messages dropped beyond the host's max_neighbours",
}


#: the metrics that apply only to some models or scenarios, and when (:func:`metrics_that_apply`)
METRIC_APPLIES = {
    "items_delivered": "the scenario has items",
    "energy_efficiency": "the scenario has items",
    "food_per_energy": "the scenario has items",
    "target_pct": "the scenario has items",
    "mapped_points": "a state of the model runs the behaviour wall_follow (the only one that records map points)",
    "correct_pct": "the scenario has foraging areas and more than one wheel type (else no robot is ever correct)",
    "carrying_end": "the scenario has items",
    "carrying_end_pct": "the scenario has items",
}


def metrics_that_apply(sim: "Simulation") -> set[str]:
    """The names of :data:`METRIC_APPLIES` that apply to this model in this scenario, decided from
    the model (the behaviours its states run) and the scenario (items, areas, wheel types), never
    from the values a run produced.

    >>> import endocrine
    >>> from endocrine.sim.scenario import load
    >>> sim = Simulation(endocrine.compile_model("models/ch4/sleep.endo"), load("ch4/octagon"), robots=2, ticks=1)
    >>> sorted(set(METRIC_APPLIES) - metrics_that_apply(sim))
    ['correct_pct', 'mapped_points']
    """
    sc = sim.scenario
    items = sc.item_total() > 0
    out = {m for m, why in METRIC_APPLIES.items() if why == "the scenario has items" and items}
    if "wall_follow" in sim.ctl.layout.behaviours:
        out.add("mapped_points")
    if sc.areas and len(sc.robots.types) > 1:
        out.add("correct_pct")
    return out


def metric_columns(sim: "Simulation") -> list[str]:
    """The sampled metrics of this simulation's tables: ``tick``, the engine's metrics that apply
    (:func:`metrics_that_apply`), the occupancy of each state, then the declared reporters."""
    ok = metrics_that_apply(sim)
    cols = [m for m in D.METRICS if m not in METRIC_APPLIES or m in ok]
    cols += [f"occupancy:{s}" for s in sim.ctl.layout.states]
    if sim.reporters:
        cols += list(sim.reporters.names)
    return cols


def sample_rows(sim: "Simulation", r: ReplicateResult) -> np.ndarray:
    """The replicate's samples with one column per :func:`metric_columns` entry."""
    ok = metrics_that_apply(sim)
    keep = [k for k, m in enumerate(D.METRICS) if m not in METRIC_APPLIES or m in ok]
    keep += list(range(len(D.METRICS), len(D.METRICS) + len(sim.ctl.layout.states)))
    rows = r.samples[:, keep]
    if sim.reporters:
        vals = r.reporters if r.reporters is not None else np.full((len(rows), len(sim.reporters.names)), np.nan)
        rows = np.concatenate([rows, vals[:len(rows)]], axis=1)
    return rows


def final_metrics(sim: "Simulation", r: ReplicateResult) -> dict:
    """The final value of every metric that applies (:func:`metrics_that_apply`), the occupancy of
    each state at the end, the stop tick, the jam figures and the declared reporters of a replicate."""
    n_m = len(D.METRICS)
    row = r.samples[-1] if len(r.samples) else np.zeros(n_m + max(1, len(sim.ctl.layout.states)))
    out = {m: float(row[k]) for k, m in enumerate(D.METRICS) if m != "tick"}
    if not len(r.samples):
        out["items_delivered"] = float(r.delivered)
        out["energy"] = r.energy
        out["mapped_points"] = float(r.mapped)
    out["stop_tick"] = r.stop_tick
    for k, s in enumerate(sim.ctl.layout.states):
        out[f"occupancy:{s}"] = float(row[n_m + k])
    out.update(r.jam)
    ok = metrics_that_apply(sim)
    for m in METRIC_APPLIES:
        if m not in ok:
            out.pop(m, None)
    if sim.reporters:
        vals = r.reporters[-1] if r.reporters is not None and len(r.reporters) else \
            np.full(len(sim.reporters.names), np.nan)
        for name, v in zip(sim.reporters.names, vals):
            out[name] = float(v)
    return out
