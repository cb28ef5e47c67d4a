"""Chapter 4's fidelity figures and numbers (docs/fidelity/ch4.md), from real simulations.

    python docs/fidelity/make_ch4.py trace                 # the designed dynamics, two pictures
    python docs/fidelity/make_ch4.py readings --reps 20    # every reading of models/ch4/readings.toml
    python docs/fidelity/make_ch4.py readings --model /tmp/old_sleep.endo --only default

``trace`` draws docs/images/fidelity/ch4_designed.png (one robot on the constructed scene of
tests/test_dynamics_ch4.py, seed 3) and ch4_octagon_robot0.png (robot 0 of the shipped octagon,
10 robots, seed 1: the trace of issue 24, under the default reading). ``readings`` runs the
hormone system (or ``--model``) at ``--robots`` robots on ch4/octagon for ``--reps`` replicates
(seed ``--seed``) under each reading and prints a Markdown table: items delivered and energy
efficiency (median, with the quartiles), the share of robot-time at rest, and per robot and run
the sleeps (rest episodes of 50 ticks or more) after a return and after a deposit, their median
length, the ticks with A on while searching, and the share of robots asleep at 100 s.
"""
from __future__ import annotations

import argparse
import sys
import tomllib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
READINGS = ROOT / "models/ch4/readings.toml"
SLEEP = ROOT / "models/ch4/sleep.endo"
IMAGES = ROOT / "docs/images/fidelity"

#: the constructed scene of the designed-dynamics test: a 3 m x 4 m box, the nest its top
#: metre, six items just below the nest around a short wall (several quick collections, with
#: brief avoidance), and a field of short walls in the lower half (clutter: once the items are
#: gone the robot searches among them, avoiding for long stretches)
SCENE = {
    "name": "ch4_designed",
    "doc": "one robot: several collections near the nest, then a cluttered search",
    "ticks": 12000,
    "sample_every": 100,
    "stop": "never",
    "boundary": {"rect": [0.0, 0.0, 3.0, 4.0]},
    "regions": [{"name": "nest", "kind": "nest", "rect": [0.0, 3.0, 3.0, 4.0]}],
    "walls": [{"name": f"post{k}", "points": [[x, y], [x + 0.3, y]]}
              for k, (x, y) in enumerate([(1.35, 2.55)] + [(0.25 + 0.6 * i + 0.3 * (j % 2), 0.3 + 0.45 * j)
                                                          for j in range(4) for i in range(4)])],
    "items": {"count": 6, "place": [[0.6, 2.2, 2.4, 2.9]], "value": 2000.0},
    "robots": {"count": 1, "start": [1.3, 3.4, 1.7, 3.6], "radius": 0.085, "speed": 10.0},
    "sensors": {"avoid_range": 0.5, "contact_range": 0.1, "camera": 2.0, "rab": 0.0},
    "energy": {"model": "table", "forward": 8.0, "turning": 4.0, "stationary": 1.0, "carrying": 2.0},
}


def scene(sets: dict | None = None):
    """The constructed scene as a Scenario (``sets``: dotted keys changed)."""
    from endocrine.sim.scenario import Scenario
    import copy
    data = copy.deepcopy(SCENE)
    for key, value in (sets or {}).items():
        node = data
        *head, last = key.split(".")
        for part in head:
            node = node[part]
        node[last] = value
    return Scenario.model_validate(data)


def load_readings(path: Path = READINGS) -> list[dict]:
    with open(path, "rb") as fh:
        return tomllib.load(fh)["reading"]


def params_for(ctl, params: dict) -> dict:
    """The reading's parameters this model declares (the others belong to the other model)."""
    names = set(ctl.params)
    return {k: float(v) for k, v in params.items() if k in names}


def traced(model, scenario, robots: int, k: int, seed: int, params: dict, ticks: int | None = None):
    """(simulation, replicate result with every robot traced, columns)."""
    import endocrine
    from endocrine.sim.runner import Simulation
    ctl = endocrine.compile_model(model)
    ctl = endocrine.compile_model(model, params=params_for(ctl, params)) if params else ctl
    sim = Simulation(ctl, scenario, robots=robots, ticks=ticks)
    r = sim.run_replicate(k, seed, trace_ids=np.arange(sim.n_robots))
    return sim, r, sim.trace_columns()


def episodes(sim, r, params: dict | None = None) -> dict:
    """Per run (all robots): sleeps (rest episodes of at least 50 ticks) entered from a return
    and from a deposit, their mean length, and the ticks with A on while searching (A as the
    reading defines it: the avoiding or the collision input)."""
    params = {**{"A_source": 0}, **(params or {})}
    cols = sim.trace_columns()
    states = sim.ctl.layout.states
    st = r.trace[: r.stop_tick, :, -1].astype(int)
    rest, carry, retreat = (states.index(n) for n in ("rest", "carry", "retreat"))
    searching = np.isin(st, [states.index("search"), states.index("approach")])
    a = r.trace[: r.stop_tick, :, cols.index("input:collision" if params["A_source"] == 1 else "input:avoiding")] > 0
    out = {"after_return": 0, "after_deposit": 0, "lengths": [], "A_searching": int((a & searching).sum()),
           "asleep_100s": float((st[min(1000, len(st) - 1)] == rest).mean())}
    for q in range(st.shape[1]):
        s = st[:, q]
        t = 0
        while t < len(s):
            if s[t] == rest:
                u = t
                while u < len(s) and s[u] == rest:
                    u += 1
                if u - t >= 50:
                    out["lengths"].append(u - t)
                    before = s[t - 1] if t > 0 else -1
                    out["after_deposit" if before == carry else "after_return"] += 1
                t = u
            else:
                t += 1
    return out


def cmd_readings(args) -> None:
    from endocrine.lab.experiment import scenario_with
    rows = []
    readings = load_readings()
    if args.only:
        readings = [r for r in readings if r["name"] in args.only]
    for rd in readings:
        sc = scenario_with("ch4/octagon", rd.get("set", {}))
        items, eff, rest, ret, dep, cnt, lens, early = [], [], [], [], [], [], [], []
        for k in range(args.reps):
            sim, r, cols = traced(args.model, sc, args.robots, k, args.seed, rd.get("params", {}))
            items.append(r.delivered)
            eff.append((r.delivered * sc.items.value - r.energy) / (sc.items.value * sc.items.count))
            rest.append(100 * r.jam.get("time:rest", 0.0))
            e = episodes(sim, r, rd.get("params", {}))
            ret.append(e["after_return"] / args.robots)
            dep.append(e["after_deposit"] / args.robots)
            cnt.append(e["A_searching"] / args.robots)
            lens += e["lengths"]
            early.append(100 * e["asleep_100s"])
        q = lambda v, f="{:.0f}": f"{f.format(np.median(v))} ({f.format(np.percentile(v, 25))}-{f.format(np.percentile(v, 75))})"
        rows.append([rd["name"], q(items), q(eff, "{:.3f}"), f"{np.mean(rest):.1f}", f"{np.mean(ret):.2f}",
                     f"{np.mean(dep):.2f}", f"{np.median(lens):.0f}" if lens else "-", f"{np.mean(cnt):.0f}",
                     f"{np.mean(early):.0f}"])
        print(" | ".join(rows[-1]), file=sys.stderr, flush=True)
    head = ["reading", "items delivered", "energy efficiency", "rest %", "sleeps after a return / robot",
            "sleeps after a deposit / robot", "sleep length (ticks, median)", "ticks with A on while searching / robot",
            "asleep at 100 s %"]
    print(f"\n{Path(args.model).name}, ch4/octagon, {args.robots} robots, {args.reps} replicates, seed {args.seed} "
          "(median and quartiles; the last four columns are means)\n")
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for row in rows:
        print("| " + " | ".join(row) + " |")


def plot_trace(sim, r, robot: int, path: Path, title: str, t1: int | None = None) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    cols = sim.trace_columns()
    states = sim.ctl.layout.states
    t1 = t1 or r.stop_tick
    T = np.arange(t1)
    tr = r.trace[:t1, robot]
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(10, 5.2), sharex=True, gridspec_kw={"height_ratios": [4, 1]})
    colours = {"search": "#dbeafe", "approach": "#e0f2fe", "carry": "#dcfce7", "retreat": "#fef3c7", "rest": "#ede9fe"}
    st = tr[:, -1].astype(int)
    start = 0
    for t in range(1, t1 + 1):
        if t == t1 or st[t] != st[start]:
            ax.axvspan(start, t, color=colours.get(states[st[start]], "#eee"), lw=0)
            start = t
    for name, c, lab in (("avoidance", "tab:red", "H_A avoidance"), ("hunger", "tab:green", "H_h hunger")):
        ax.plot(T, tr[:, cols.index(name)], color=c, lw=1.2, label=lab)
    ax.set_ylabel("H_A, H_h")
    ax.set_ylim(0, max(10.0, 1.1 * float(tr[:, [cols.index("avoidance"), cols.index("hunger")]].max())))
    axs = ax.twinx()
    axs.plot(T, tr[:, cols.index("sleep")], color="tab:purple", lw=1.2, label="H_S sleep (right axis)")
    axs.set_ylabel("H_S", color="tab:purple")
    axs.set_ylim(0, 260)
    ax.set_title(title, fontsize=10)
    import matplotlib.patches as mpatches
    handles = ax.get_legend_handles_labels()[0] + axs.get_legend_handles_labels()[0]
    handles += [mpatches.Patch(color=colours[s], label=s) for s in states if s in colours]
    ax.legend(handles=handles, fontsize=7, ncol=4, loc="upper right")
    ax2.plot(T, tr[:, cols.index("input:avoiding")] * 1.0, color="tab:red", lw=0.6, label="avoiding")
    dl = np.flatnonzero(tr[:, cols.index("input:delivered")] > 0)
    ax2.plot(dl, np.full(len(dl), 0.5), "v", color="tab:green", ms=6, label="delivered")
    ax2.set_yticks([])
    ax2.set_xlabel("tick (0.1 s)")
    ax2.legend(fontsize=7, ncol=3, loc="upper right")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print("wrote", path.relative_to(ROOT))


def cmd_trace(args) -> None:
    from endocrine.sim.scenario import load
    sim, r, _ = traced(SLEEP, scene(), 1, 0, 3, {})
    plot_trace(sim, r, 0, IMAGES / "ch4_designed.png",
               "Designed dynamics, constructed scene (tests/test_dynamics_ch4.py), seed 3: collections near the nest, "
               "then a cluttered search")
    sim, r, _ = traced(SLEEP, load("ch4/octagon"), 10, 0, 1, {})
    plot_trace(sim, r, 0, IMAGES / "ch4_octagon_robot0.png",
               "ch4/octagon, 10 robots, seed 1, robot 0, default reading")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("readings")
    p.add_argument("--reps", type=int, default=20)
    p.add_argument("--robots", type=int, default=10)
    p.add_argument("--seed", type=int, default=4)
    p.add_argument("--model", default=str(SLEEP))
    p.add_argument("--only", nargs="*")
    sub.add_parser("trace")
    args = ap.parse_args(argv)
    {"readings": cmd_readings, "trace": cmd_trace}[args.cmd](args)


if __name__ == "__main__":
    main()
