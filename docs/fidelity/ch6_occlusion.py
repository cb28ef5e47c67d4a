"""Why the two sleep combinations of Chapter 6 deliver 50 items on less energy with robots occluding
messages (the default) than without (`rab_through_robots`): per-replicate and per-robot traces.

    python docs/fidelity/ch6_occlusion.py [REPS] [TARGET]      # default 10 50 (ch6.md's numbers)
    python docs/fidelity/ch6_occlusion.py many REPS [TARGET]   # finals only, more replicates

For pref_sleep and the amalgamation in ch6/two_terrain at the item target, REPS replicates with
seed 6 (the protocol's, the same seeds under both readings: same start, same items), every robot
traced in every replicate. The models are run through a wrapper that adds two memories recording
what HIBAS's own lets `heard` (messages received this tick) and `better` (E_stim's count) are;
nothing reads them, and the script checks that the wrapper's final numbers equal the shipped
model's. Prints per-replicate rows and the summary (Markdown), the rank tests (scipy), and draws
docs/images/fidelity/ch6_occlusion.png.
"""
from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

import numpy as np
from scipy import stats

import endocrine
from endocrine.lab.experiment import scenario_with

ROOT = Path(__file__).resolve().parents[2]
MODELS = [("pref_sleep", "models/ch6/pref_sleep.endo"), ("amalgamation", "models/ch6/amalgamation.endo")]
READINGS = [("default", {}), ("rab_through_robots", {"sensors.rab_occluded_by_robots": False})]
OUT = ROOT / "docs/images/fidelity/ch6_occlusion.png"
WRAP = """model {name}_probe "{name} with two recording memories (docs/fidelity/ch6_occlusion.py)"
host foraging_areas
import "{path}"
memory heard_n: float = 0 "messages received this tick (HIBAS's let heard)" {{ every: heard }}
memory better_n: float = 0 "E_stim's count this tick (HIBAS's let better)" {{ every: better }}
"""


def per_replicate(res, k: int) -> dict:
    tr = res.trace_of(k)
    st = np.asarray(tr["state"].values)              # ticks x robots
    f = res.final.iloc[k]
    stop = int(f["stop_tick"])
    st = st[:stop]
    at_nest = np.asarray(tr["input:at_nest"].values)[:stop] > 0.5
    heard = np.asarray(tr["memory:heard_n"].values)[:stop]
    better = np.asarray(tr["memory:better_n"].values)[:stop]
    rest = st == "rest"
    # entries into rest and where from (carry: the deposit check; retreat: a return)
    ent = (st[1:] == "rest") & (st[:-1] != "rest")
    from_carry = int((ent & (st[:-1] == "carry")).sum())
    from_retreat = int((ent & (st[:-1] == "retreat")).sum())
    returns = int(((st[1:] == "retreat") & (st[:-1] != "retreat")).sum())
    away = ~at_nest
    resting_t = rest.sum(axis=1)
    chosen = np.asarray(tr["output:target_area"].values)[:stop]
    switches = int((chosen[1:] != chosen[:-1]).sum())      # a robot choosing another area than its last
    delivered = np.cumsum((np.asarray(tr["input:delivered"].values)[:stop] > 0.5).sum(axis=1))
    all_asleep = np.flatnonzero(resting_t == st.shape[1])
    return {"items": float(f["items_delivered"]), "energy": float(f["energy"]), "fpe": float(f["food_per_energy"]),
            "stop": stop, "rest_pct": 100 * rest.mean(), "rest_entries": int(ent.sum()), "from_carry": from_carry,
            "from_retreat": from_retreat, "returns": returns,
            "switches": switches, "away_pct": 100 * away.mean(),
            "heard": float(heard[away].mean()) if away.any() else 0.0,
            "better": float(better[away].mean()) if away.any() else 0.0,
            "first_rest": int(np.argmax(resting_t > 0)) if resting_t.any() else -1,
            # the race: when the whole swarm first rests, and how many items it had delivered by then
            "all_asleep": int(all_asleep[0]) if all_asleep.size else -1,
            "items_then": int(delivered[all_asleep[0]]) if all_asleep.size else -1,
            "resting": resting_t, "delivered": delivered}


def many(reps: int, target: int) -> None:
    """Finals only (no trace): how often each reading meets the target before the swarm falls
    asleep (the fast mode), and the rank tests over REPS replicates."""
    print(f"| model | reading | n | FPE median [quartiles] | target met | met by tick 1000 | Mann-Whitney p | "
          f"Wilcoxon p (paired by seed) | identical pairs | Fisher p (met by 1000) |")
    print("|---|---|---:|---|---:|---:|---:|---:|---:|---:|")
    for name, path in MODELS:
        ctl = endocrine.compile_model(str(ROOT / path))
        got = {}
        for rname, sets in READINGS:
            sc = scenario_with("ch6/two_terrain", {"demand.target_items": target, **sets})
            got[rname] = endocrine.run(ctl, sc, trials=reps, seed=6).final
        a, b = (got[r]["food_per_energy"].to_numpy() for r, _ in READINGS)
        fast = {r: int(((f["items_delivered"] >= target) & (f["stop_tick"] <= 1000)).sum()) for r, f in got.items()}
        mw = stats.mannwhitneyu(a, b, alternative="two-sided").pvalue
        wx = stats.wilcoxon(a, b).pvalue if np.any(a != b) else 1.0
        same = int((a == b).sum())
        fi = stats.fisher_exact([[fast["default"], reps - fast["default"]],
                                 [fast["rab_through_robots"], reps - fast["rab_through_robots"]]]).pvalue
        for rname, _ in READINGS:
            f = got[rname]
            q = np.percentile(f["food_per_energy"], [25, 50, 75])
            met = int((f["items_delivered"] >= target).sum())
            p = f"{mw:.3f} | {wx:.3f} | {same} | {fi:.3f}" if rname == "default" else " | | | "
            print(f"| {name} | {rname} | {reps} | {q[1]:.4f} [{q[0]:.4f}-{q[2]:.4f}] | {met} | {fast[rname]} | {p} |",
                  flush=True)


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "many":
        return many(int(sys.argv[2]), int(sys.argv[3]) if len(sys.argv) > 3 else 50)
    reps = int(sys.argv[1]) if len(sys.argv) > 1 else 10
    target = int(sys.argv[2]) if len(sys.argv) > 2 else 50
    tmp = Path(tempfile.mkdtemp(prefix="ch6_occl_"))
    rows = {}
    for name, path in MODELS:
        wrap = tmp / f"{name}_probe.endo"
        wrap.write_text(WRAP.format(name=name, path=os.path.relpath(ROOT / path, tmp)))
        probe = endocrine.compile_model(str(wrap))
        for rname, sets in READINGS:
            sc = scenario_with("ch6/two_terrain", {"demand.target_items": target, **sets})
            res = endocrine.run(probe, sc, trials=reps, seed=6, trace=True, trace_replicates=range(reps))
            plain = endocrine.run(str(ROOT / path), sc, trials=reps, seed=6).final
            for col in ("items_delivered", "energy", "stop_tick"):
                assert np.allclose(plain[col].to_numpy(), res.final[col].to_numpy()), (name, rname, col)
            rows[name, rname] = [per_replicate(res, k) for k in range(reps)]
            print(f"ran {name} {rname}", file=sys.stderr, flush=True)

    keys = ["items", "fpe", "stop", "energy", "rest_pct", "rest_entries", "from_carry", "from_retreat", "returns",
            "switches", "away_pct", "heard", "better", "first_rest", "all_asleep", "items_then"]
    print(f"Per replicate (seed 6, target {target}; rest = share of robot-ticks up to the stop; heard, better: "
          f"mean per robot-tick outside the nest; all_asleep: the first tick every robot rests, -1 never; "
          f"items_then: delivered by that tick):\n")
    print("| model | reading | rep | " + " | ".join(keys) + " |")
    print("|---|---|---:|" + "---:|" * len(keys))
    for (name, rname), rs in rows.items():
        for k, r in enumerate(rs):
            print(f"| {name} | {rname} | {k} | " + " | ".join(
                f"{r[c]:.4f}" if c == "fpe" else f"{r[c]:.2f}" if isinstance(r[c], float) else f"{r[c]}"
                for c in keys) + " |")
    print("\nSummary (median [min-max] over replicates; tests on FPE: Mann-Whitney U two-sided, and the "
          "Wilcoxon signed-rank test paired by seed):\n")
    print("| model | reading | FPE | target met | stop tick | rest % | heard | area switches | Mann-Whitney p | "
          "Wilcoxon p |")
    print("|---|---|---|---:|---|---:|---:|---:|---:|---:|")
    for name, _ in MODELS:
        a = np.array([r["fpe"] for r in rows[name, "default"]])
        b = np.array([r["fpe"] for r in rows[name, "rab_through_robots"]])
        mw = stats.mannwhitneyu(a, b, alternative="two-sided").pvalue
        wx = stats.wilcoxon(a, b).pvalue if np.any(a != b) else 1.0
        for rname, _ in READINGS:
            rs = rows[name, rname]
            v = lambda c: np.array([r[c] for r in rs], dtype=float)
            fp, sp = v("fpe"), v("stop")
            met = sum(r["items"] >= target for r in rs)
            p = f"{mw:.3f} | {wx:.3f}" if rname == "default" else " | "
            print(f"| {name} | {rname} | {np.median(fp):.4f} [{fp.min():.4f}-{fp.max():.4f}] | {met}/{len(rs)} | "
                  f"{np.median(sp):.0f} [{sp.min():.0f}-{sp.max():.0f}] | {np.median(v('rest_pct')):.0f} | "
                  f"{np.median(v('heard')):.2f} | {np.median(v('switches')):.0f} | {p} |")
        # the FPE split by whether the target was met
    print("\nFPE of the replicates that met the target and of those that did not (all readings, both models):\n")
    for (name, rname), rs in rows.items():
        met = [r["fpe"] for r in rs if r["items"] >= target]
        miss = [r["fpe"] for r in rs if r["items"] < target]
        print(f"- {name} {rname}: met {len(met)} (FPE {min(met, default=float('nan')):.4f}-"
              f"{max(met, default=float('nan')):.4f}), missed {len(miss)} (FPE "
              f"{min(miss, default=float('nan')):.4f}-{max(miss, default=float('nan')):.4f})")
    plot(rows, target)


def plot(rows, target) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(3, 2, figsize=(11, 10))
    colours = {"default": "tab:blue", "rab_through_robots": "tab:orange"}
    labels = {"default": "occluding (default)", "rab_through_robots": "rab_through_robots"}
    for j, (name, _) in enumerate(MODELS):
        ax = axes[0, j]
        a, b = rows[name, "default"], rows[name, "rab_through_robots"]
        n = len(a)
        for k in range(n):           # replicate k under both readings: the same seed, start and items
            ax.plot([0, 1], [a[k]["fpe"], b[k]["fpe"]], c="grey", lw=0.7, zorder=1)
            ax.annotate(str(k), (1.03, b[k]["fpe"]), fontsize=7, va="center")
        for i, (rname, _) in enumerate(READINGS):
            rs = rows[name, rname]
            ax.scatter(np.full(n, i), [r["fpe"] for r in rs], s=45, zorder=3, edgecolors=colours[rname],
                       c=["tab:green" if r["items"] >= target and r["stop"] <= 1000 else "tab:red" for r in rs])
        ax.set_xlim(-0.3, 1.3)
        ax.set_xticks([0, 1], [labels[r] for r, _ in READINGS])
        ax.set_ylabel("food per energy")
        ax.set_title(f"{name}, target {target}: replicate k under both readings\n(green: target met by tick 1000; "
                     "red: the swarm fell asleep first)", fontsize=9)
        for row, key, ylabel in ((1, "delivered", "items delivered"), (2, "resting", "robots resting (of 20)")):
            ax = axes[row, j]
            for rname, _ in READINGS:
                for k, r in enumerate(rows[name, rname]):
                    t = np.arange(len(r[key])) * 0.1
                    ax.plot(t, r[key], c=colours[rname], lw=0.8, alpha=0.6, label=labels[rname] if k == 0 else None)
                    if key == "delivered" and r["all_asleep"] >= 0:
                        ax.plot(r["all_asleep"] * 0.1, r["items_then"], "x", c=colours[rname], ms=6)
            if key == "delivered":
                ax.axhline(target, c="k", lw=0.5, ls=":")
                ax.set_xlim(0, 200)
                ax.set_title("x: the tick every robot is resting, and the items delivered by then", fontsize=9)
            ax.set_xlabel("time (s)" + ("; the first 200 s" if key == "delivered" else "; each line ends at its stop"))
            ax.set_ylabel(ylabel)
            ax.legend(fontsize=8, loc="lower right" if key == "delivered" else "center right")
    fig.tight_layout()
    OUT.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(OUT, dpi=100)
    print(f"\n(figure: {OUT.relative_to(ROOT)})", file=sys.stderr)


if __name__ == "__main__":
    main()
