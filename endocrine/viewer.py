"""``endocrine view MODEL --scenario S``: watch a swarm in the browser as the simulation runs.

A small aiohttp application on the loopback address serves one page (``viewer.html``) and a
WebSocket. Each page that connects gets its own replicate, stepped in Python by the
simulator's compiled phases and the model's compiled kernel (:class:`Stepper`), and receives
a frame per step batch: every robot's position, heading, state and load, the free items, the
counters, the robots in each state, and the hormones of the robot the user clicked. The page
sends ``play``, ``pause``, ``step``, ``speed`` (ticks per frame) and ``select`` (a robot).

:class:`Stepper` is the one place that knows how the simulator lays out a replicate: it does
per tick exactly what the compiled loop of ``sim.runner`` does (events, sensing, the kernel,
acting), so the viewer shows the same replicate as ``endocrine run`` with the same seed
(``tests/test_viewer.py`` checks positions and states against ``run_replicate``'s paths).
"""
from __future__ import annotations

import asyncio
import json
import math
import time
from pathlib import Path

import numpy as np

PAGE = Path(__file__).resolve().parent / "viewer.html"
FPS = 30


class Stepper:
    """One replicate, advanced a tick at a time from Python."""

    def __init__(self, sim, seed: int = 0, k: int = 0):
        from endocrine.sim import engine as E
        from endocrine.sim.runner import runner_module
        self.E, self.sim = E, sim
        ctl = sim.ctl
        L = ctl.layout
        self.kernel = runner_module(ctl)
        self.R, self.st, _ = sim._replicate_arrays(k, seed)
        n = self.st.n
        self.n = n
        self.X = np.zeros((len(L.X), n))
        self.O = np.zeros((len(L.O), n))
        self.xmap = np.asarray([E.HOST_INPUTS.index(s.name) for s in L.X], dtype=np.int64)
        self.omap = np.asarray([next((s.index for s in L.O if s.name == o), -1) for o in E.HOST_OUTPUTS],
                               dtype=np.int64)
        self.bmap = np.asarray([E.BEHAVIOURS.index(b) for b in L.behaviours] or [0], dtype=np.int64)
        self.fam = np.asarray([self.st.families[f] for f in L.families], dtype=np.int64)
        self.err = np.zeros(4, dtype=np.int64)
        self.state_row = int(self.st.off[L.I[0].index])
        self.P = ctl.param_vector()
        self.columns = sim.trace_columns()[:self.st.F.shape[0]]
        self.t = 0
        self.done = False

    @property
    def state(self) -> np.ndarray:
        return self.st.I[self.state_row]

    def step(self, ticks: int = 1) -> None:
        """Advance; RuntimeError with the model's own message if the kernel fails."""
        E, R, st, sim = self.E, self.R, self.st, self.sim
        for _ in range(ticks):
            if self.done or self.t >= sim.n_ticks:
                self.done = True
                return
            t = self.t
            E.apply_events(sim.W, sim.S, R, t, *sim.events, sim.start_rect)
            E.sense(sim.W, sim.S, R, t, sim.uses_messages)
            E.gather_inputs(R.HX, self.xmap, self.X)
            self.kernel(self.n, t, self.P, st.F, st.I, self.X, self.O, st.EP, st.EN, st.off, self.fam,
                        R.msg_off, R.msg_src, R.msg_dist, R.msg_bear, self.err)
            if self.err[3] != 0:
                self.done = True
                try:
                    sim.ctl._raise(self.err, st)
                except Exception as e:          # the model's message, with its .endo location
                    raise RuntimeError(str(e)) from None
                raise RuntimeError("the model failed at run time")
            st.EP[:, :] = st.EN
            E.act(sim.W, sim.S, R, t, self.O, self.omap, self.state, self.bmap)
            self.t = t + 1
            if E.finished(sim.S, R.counters):
                self.done = True

    # -- what the page sees --
    def world(self) -> dict:
        sim = self.sim
        sc, L, m = sim.scenario, sim.ctl.layout, sim.ctl.model
        return {
            "type": "world", "model": m.name, "scenario": sc.name, "robots": self.n,
            "ticks": sim.n_ticks, "dt": 0.1, "radius": sc.robots.radius,
            "boundary": [list(map(float, p)) for p in sim.boundary],
            "walls": [[float(v) for v in w] for w, g in zip(sim.W.walls, sim.W.wall_group) if g != -2],
            "regions": [{"name": r.name, "kind": r.kind, "rect": list(r.rect),
                         "floor": getattr(r, "floor", None)} for r in sc.regions],
            "states": list(L.states), "behaviours": list(L.behaviours),
            "transitions": [[t.src, t.dst] for t in m.transitions],
            "initial": m.initial, "columns": self.columns,
        }

    def frame(self, selected: int | None, items: bool = True) -> dict:
        """A frame; ``items=False`` leaves out the free items when they are as last sent."""
        R = self.R
        act = R.active
        st = self.state
        counts = np.bincount(st[act].astype(np.int64), minlength=max(1, len(self.sim.ctl.layout.states)))
        out = {
            "type": "frame", "tick": int(self.t), "done": bool(self.done),
            "x": _round(R.x), "y": _round(R.y), "th": _round(R.th, 2), "s": st.astype(np.int64).tolist(),
            "a": act.astype(np.int8).tolist(), "c": (R.carry >= 0).astype(np.int8).tolist(),
            "delivered": int(R.counters[self.E.CT_DELIVERED]), "counts": counts.tolist(),
        }
        key = (int((R.item_state == 0).sum()), int(R.item_state.sum()), float(R.item_x.sum()))
        if items or key != getattr(self, "_items_key", None):
            free = R.item_state == 0
            out["items"] = [_round(R.item_x[free]), _round(R.item_y[free])]
            self._items_key = key
        if selected is not None and 0 <= selected < self.n:
            out["sel"] = {"robot": selected, "state": int(st[selected]),
                          "values": [_num(v) for v in self.st.F[:, selected]]}
        return out


def _num(v: float):
    v = float(v)
    return round(v, 4) if math.isfinite(v) else None


def _round(a: np.ndarray, digits: int = 3) -> list:
    """Rounded, with NaN and infinities as 0 (JSON has no NaN; inactive robots are masked)."""
    a = np.nan_to_num(np.asarray(a, dtype=float), nan=0.0, posinf=0.0, neginf=0.0)
    return np.round(a, digits).tolist()


# ---- the server --------------------------------------------------------------------------------
def make_app(make_sim, seed: int = 0):
    """The aiohttp application: ``/`` the page, ``/ws`` the frames. ``make_sim()`` gives a fresh
    ``sim.runner.Simulation`` for each page."""
    from aiohttp import WSMsgType, web

    async def index(request):
        return web.Response(text=PAGE.read_text(encoding="utf-8"), content_type="text/html")

    async def socket(request):
        ws = web.WebSocketResponse(heartbeat=30, max_msg_size=1 << 16)
        await ws.prepare(request)
        loop = asyncio.get_running_loop()
        stepper = await loop.run_in_executor(None, lambda: Stepper(make_sim(), seed))
        ctl = {"playing": False, "speed": 1, "selected": None, "steps": 0}
        await ws.send_str(json.dumps(stepper.world()))
        await ws.send_str(json.dumps(stepper.frame(None)))
        wake = asyncio.Event()

        async def advance(n: int) -> bool:
            try:
                await loop.run_in_executor(None, stepper.step, n)
            except RuntimeError as e:
                ctl["playing"] = False
                await ws.send_str(json.dumps({"type": "error", "message": str(e)}))
                return False
            await ws.send_str(json.dumps(stepper.frame(ctl["selected"], items=False)))
            return True

        async def pump():
            while not ws.closed:
                if ctl["steps"] > 0 or (ctl["playing"] and not stepper.done):
                    t0 = time.perf_counter()
                    n = 1 if ctl["steps"] > 0 else ctl["speed"]
                    ctl["steps"] = max(0, ctl["steps"] - 1)
                    if not await advance(n):
                        continue
                    if stepper.done:
                        ctl["playing"] = False
                    wait = 1 / FPS - (time.perf_counter() - t0)
                    if wait > 0:
                        await asyncio.sleep(wait)
                else:
                    wake.clear()
                    await wake.wait()

        task = asyncio.create_task(pump())
        try:
            async for msg in ws:
                if msg.type != WSMsgType.TEXT:
                    continue
                try:
                    cmd = json.loads(msg.data)
                    what = cmd.get("cmd")
                except (ValueError, AttributeError):
                    continue
                if what == "play":
                    ctl["playing"] = True
                elif what == "pause":
                    ctl["playing"] = False
                elif what == "step":
                    ctl["playing"] = False
                    ctl["steps"] += 1
                elif what == "speed":
                    try:
                        ctl["speed"] = max(1, min(1000, int(cmd.get("value", 1))))
                    except (TypeError, ValueError):
                        pass
                elif what == "select":
                    r = cmd.get("robot")
                    ctl["selected"] = r if isinstance(r, int) and 0 <= r < stepper.n else None
                    if not ctl["playing"]:
                        await ws.send_str(json.dumps(stepper.frame(ctl["selected"])))
                wake.set()
        finally:
            task.cancel()
        return ws

    app = web.Application()
    app.router.add_get("/", index)
    app.router.add_get("/ws", socket)
    return app


def serve(make_sim, port: int = 8765, seed: int = 0, open_browser: bool = True, announce=print) -> None:
    """Serve on 127.0.0.1 until interrupted (port 0: any free port)."""
    from aiohttp import web

    async def main():
        runner = web.AppRunner(make_app(make_sim, seed))
        await runner.setup()
        site = web.TCPSite(runner, "127.0.0.1", port)
        await site.start()
        real_port = site._server.sockets[0].getsockname()[1]
        url = f"http://127.0.0.1:{real_port}/"
        announce(url)
        if open_browser:
            import webbrowser
            webbrowser.open(url)
        try:
            await asyncio.Event().wait()
        finally:
            await runner.cleanup()

    try:
        asyncio.run(main())
    except KeyboardInterrupt:
        pass
