"""``endocrine view MODEL --scenario S``: watch a swarm in the browser as the simulation runs.

A small aiohttp application on the loopback address serves one page (``viewer.html``) and a
WebSocket. Each page that connects gets its own replicate, stepped by the simulator's own
compiled tick loop (:class:`Stepper`: ``sim.engine.loop.run`` from tick t for k ticks), and receives
a frame per step batch: every robot's position, heading, state and load, the free items, the
counters, the robots in each state, and the hormones of the robot the user clicked. The page
sends ``play``, ``pause``, ``step``, ``speed`` (ticks per frame) and ``select`` (a robot, or
null); each message is checked (:func:`parse_command`) and answered: ``ok`` with the new
play/pause state, or ``error`` saying what is wrong (the socket stays open).

:class:`Stepper` calls the same compiled loop ``sim.runner`` does, with the same bundle of
arguments (``Simulation.loop_args``; one compilation serves both), so the viewer shows the
same replicate as ``endocrine run`` with the same seed (``tests/test_viewer.py`` checks
positions and states against ``run_replicate``'s paths).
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
HISTORY_TICKS = 20_000          # the ticks of history kept per robot ...
HISTORY_BYTES = 64 << 20        # ... within this memory (a 1,000-robot swarm keeps fewer)
MAX_SPEED = 1000                # ticks per frame
# A command is a few dozen bytes. A message over MAX_MESSAGE is refused with an error the page
# shows, and the socket is kept; aiohttp itself reads frames up to FRAME_LIMIT (it has to hold a
# whole message to answer it) and closes the socket with code 1009 (message too big) on a larger
# one: aiohttp cannot skip an oversized frame and go on (it stops reading the stream there).
MAX_MESSAGE = 1 << 16           # 64 KiB
FRAME_LIMIT = 1 << 22           # 4 MiB
ICON = ('<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 16 16"><circle cx="8" cy="8" r="7" '
        'fill="#0072b2"/><path d="M8 8h6" stroke="#fff" stroke-width="2"/></svg>')


class Stepper:
    """One replicate, advanced some ticks at a time by the simulator's compiled loop."""

    def __init__(self, sim, seed: int = 0, k: int = 0):
        from endocrine.sim import engine as E
        from endocrine.sim.runner import runner_module
        self.E, self.sim = E, sim
        self.kernel = runner_module(sim.ctl)
        self.R, self.st, _ = sim._replicate_arrays(k, seed)
        n = self.st.n
        self.n = n
        self.columns = sim.trace_columns()[:self.st.F.shape[0]]
        self.t = 0
        self.done = False
        self.reason = ""
        # every robot's values per tick, newest last: a ring of `cap` ticks (float32, HISTORY_BYTES
        # at most) that the loop fills, so that a robot's chart shows its past from the click on
        cols = max(1, self.st.F.shape[0])
        self.cap = int(max(100, min(HISTORY_TICKS, HISTORY_BYTES // (4 * cols * max(1, n)))))
        self.hist = np.zeros((self.cap, self.st.F.shape[0], n), dtype=np.float32)
        self.hist_t = np.full(self.cap, -1, dtype=np.int64)
        self.hist[0] = self.st.F
        self.hist_t[0] = 0
        self.A = sim.loop_args(self.st, hist=self.hist, hist_t=self.hist_t)
        self.state_row = int(self.A.state_row)
        self._loop = None       # the compiled loop, found once (typing the arguments costs ms)

    def history(self, robot: int, points: int = 1000) -> dict:
        """The robot's recorded values, oldest first, at most ``points`` ticks (evenly thinned)."""
        have = np.flatnonzero(self.hist_t >= 0)
        order = have[np.argsort(self.hist_t[have])]
        if len(order) > points:
            order = order[np.linspace(0, len(order) - 1, points).round().astype(np.int64)]
        return {"type": "history", "robot": robot, "t": self.hist_t[order].tolist(),
                "v": [[_num(v) for v in self.hist[k, :, robot]] for k in order]}

    @property
    def state(self) -> np.ndarray:
        return self.st.I[self.state_row]

    def step(self, ticks: int = 1) -> None:
        """Advance (one call of the compiled loop); RuntimeError with the model's own message if
        the kernel fails."""
        E, sim = self.E, self.sim
        if self.done or self.t >= sim.n_ticks:
            self.done = True
            self.reason = self.reason or f"the tick limit ({sim.n_ticks} ticks)"
            return
        t1 = min(self.t + max(0, int(ticks)), sim.n_ticks)
        args = (sim.W, sim.S, self.R, self.A, np.int64(self.t), np.int64(t1))
        if self._loop is None:
            self._loop = E.compiled_loop(self.kernel, args)
        stop = self._loop(self.kernel, *args)
        why = int(self.A.status[0])
        self.t = int(stop)
        if why == E.LOOP_MODEL_ERROR:
            self.done = True
            try:
                sim.ctl.raise_kernel_error(self.A.err, self.st)
            except Exception as e:          # the model's message, with its .endo location
                raise RuntimeError(str(e)) from None
            raise RuntimeError("the model failed at run time")
        if why == E.LOOP_STOP_RULE:
            self.done = True
            self.reason = "the scenario's stop rule (" + ("every item delivered" if sim.settings.stop == E.STOP_ALL_ITEMS
                                                         else "the demand met") + ")"
        elif self.t >= sim.n_ticks:
            self.done = True
            self.reason = f"the tick limit ({sim.n_ticks} ticks)"

    # -- what the page sees --
    def world(self) -> dict:
        sim = self.sim
        sc, L, m = sim.scenario, sim.ctl.layout, sim.ctl.model
        return {
            "type": "world", "model": m.name, "scenario": sc.name, "robots": self.n,
            "ticks": sim.n_ticks, "dt": self.E.TICK_S, "radius": sc.robots.radius,
            "boundary": [list(map(float, p)) for p in sim.boundary],
            "walls": [[float(v) for v in w] for w, g in zip(sim.W.walls, sim.W.wall_group) if g != self.E.WALL_BOUNDARY],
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
            "type": "frame", "tick": int(self.t), "done": bool(self.done), "reason": self.reason,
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


# ---- the messages a page sends -----------------------------------------------------------------
class BadMessage(ValueError):
    """A WebSocket message the viewer does not accept: the reason, said back to the page."""


COMMANDS = {                    # command -> {field: (what it must be, required)}
    "play": {}, "pause": {}, "step": {},
    "speed": {"value": (f"a whole number of ticks per frame from 1 to {MAX_SPEED}", True)},
    "select": {"robot": ("a robot's number (0 to the swarm size - 1), or null to deselect", True)},
}


def _no_constant(name):
    raise BadMessage(f"{name} is not a JSON number (use a finite number)")


def parse_command(text, n_robots: int) -> dict:
    """The command in one WebSocket message, checked: ``{"cmd": ..., field: value}`` with the
    fields of :data:`COMMANDS` (no others), or :class:`BadMessage` saying what is wrong.

    >>> parse_command('{"cmd": "speed", "value": 20}', 10)
    {'cmd': 'speed', 'value': 20}
    >>> parse_command('{"cmd": "select", "robot": true}', 10)
    Traceback (most recent call last):
    ...
    endocrine.lab.viewer.BadMessage: select: 'robot' must be a robot's number (0 to the swarm size - 1), or null to deselect; got true
    """
    if not isinstance(text, str):
        raise BadMessage("messages are JSON text, not binary")
    if len(text) > MAX_MESSAGE:             # (characters; checked in bytes by the socket as well)
        raise BadMessage(f"a message of {len(text):,} characters is over the viewer's limit of {MAX_MESSAGE:,}")
    try:
        msg = json.loads(text, parse_constant=_no_constant)
    except BadMessage:
        raise
    except (ValueError, RecursionError) as e:
        raise BadMessage(f"not JSON: {str(e)[:80]}") from None
    if not isinstance(msg, dict):
        raise BadMessage(f"a message is a JSON object like {{\"cmd\": \"play\"}}, not {_kind(msg)}")
    cmd = msg.get("cmd")
    if not isinstance(cmd, str) or cmd not in COMMANDS:
        raise BadMessage(f"'cmd' must be one of {', '.join(COMMANDS)}; got {_show(cmd)}")
    fields = COMMANDS[cmd]
    extra = sorted(str(k) for k in msg if k != "cmd" and k not in fields)
    if extra:
        raise BadMessage(f"{cmd}: unknown field {_show(extra[0])[:60]} (it takes {', '.join(fields) or 'no fields'})")
    out = {"cmd": cmd}
    for name, (what, required) in fields.items():
        if name not in msg:
            if required:
                raise BadMessage(f"{cmd}: '{name}' is missing (it must be {what})")
            continue
        v = msg[name]
        ok = False
        if cmd == "speed":
            ok = _whole(v) and 1 <= v <= MAX_SPEED
        elif cmd == "select":
            ok = v is None or (_whole(v) and 0 <= v < n_robots)
        if not ok:
            raise BadMessage(f"{cmd}: '{name}' must be {what}; got {_show(v)}")
        out[name] = None if v is None else int(v)
    return out


def _whole(v) -> bool:
    """An int, or a float with a whole value (JSON has one number type); never a bool."""
    if isinstance(v, bool):
        return False
    if isinstance(v, int):
        return True
    return isinstance(v, float) and math.isfinite(v) and v.is_integer()


def _kind(v) -> str:
    return {list: "an array", str: "a string", bool: "a boolean", type(None): "null"}.get(type(v), "a number")


def _show(v) -> str:
    try:
        t = json.dumps(v)
    except (TypeError, ValueError):
        t = repr(v)
    return t if len(t) <= 40 else t[:37] + "..."


# ---- the server --------------------------------------------------------------------------------
def make_app(make_sim, seed: int = 0, autoplay: bool = True):
    """The aiohttp application: ``/`` the page, ``/ws`` the frames, ``/favicon.ico``.
    ``make_sim()`` gives a fresh ``sim.runner.Simulation`` for each page. Each page's replicate
    starts paused at tick 0; ``autoplay`` (in the world message) tells the page to ask to play."""
    from aiohttp import WSMsgType, web

    async def index(request):
        return web.Response(text=PAGE.read_text(encoding="utf-8"), content_type="text/html")

    async def icon(request):
        return web.Response(text=ICON, content_type="image/svg+xml")

    async def socket(request):
        ws = web.WebSocketResponse(heartbeat=30, max_msg_size=FRAME_LIMIT)
        await ws.prepare(request)
        loop = asyncio.get_running_loop()
        stepper = await loop.run_in_executor(None, lambda: Stepper(make_sim(), seed))
        ctl = {"playing": False, "speed": 1, "selected": None, "steps": 0}
        await ws.send_str(json.dumps(stepper.world() | {"autoplay": bool(autoplay)}))
        await ws.send_str(json.dumps(stepper.frame(None) | {"playing": ctl["playing"]}))
        wake = asyncio.Event()
        busy = asyncio.Lock()           # the stepper is advanced in a thread: read it only between steps

        async def send(obj):
            if not ws.closed:
                await ws.send_str(json.dumps(obj))

        async def advance() -> bool:
            async with busy:
                if ctl["steps"] > 0:           # decided under the lock: a pause just handled holds
                    n = 1
                    ctl["steps"] -= 1
                elif ctl["playing"] and not stepper.done:
                    n = ctl["speed"]
                else:
                    return False
                try:
                    await loop.run_in_executor(None, stepper.step, n)
                except RuntimeError as e:
                    ctl["playing"] = False
                    await send({"type": "error", "message": str(e)})
                    return False
                if stepper.done:
                    ctl["playing"] = False
                await send(stepper.frame(ctl["selected"], items=False) | {"playing": ctl["playing"]})
                return True

        async def pump():
            while not ws.closed:
                if ctl["steps"] > 0 or (ctl["playing"] and not stepper.done):
                    t0 = time.perf_counter()
                    if not await advance():
                        continue
                    wait = 1 / FPS - (time.perf_counter() - t0)
                    if wait > 0:
                        await asyncio.sleep(wait)
                else:
                    wake.clear()
                    await wake.wait()

        def status(cmd):
            return {"type": "ok", "cmd": cmd, "playing": ctl["playing"], "speed": ctl["speed"],
                    "selected": ctl["selected"], "done": stepper.done}

        task = asyncio.create_task(pump())
        try:
            async for msg in ws:
                if msg.type not in (WSMsgType.TEXT, WSMsgType.BINARY):
                    continue
                try:
                    if len(msg.data) > MAX_MESSAGE:     # bytes of a binary frame, characters of a text one
                        raise BadMessage(f"a message of {len(msg.data):,} "
                                         f"{'characters' if msg.type == WSMsgType.TEXT else 'bytes'} is over the "
                                         f"viewer's limit of {MAX_MESSAGE:,}")
                    cmd = parse_command(msg.data if msg.type == WSMsgType.TEXT else b"", stepper.n)
                except BadMessage as e:          # said back; the socket stays open
                    await send({"type": "error", "about": "message", "message": f"message refused: {e}"})
                    continue
                what = cmd["cmd"]
                if what == "play":
                    ctl["playing"] = not stepper.done
                elif what == "pause":
                    ctl["playing"] = False
                elif what == "step":
                    ctl["playing"] = False
                    if not stepper.done:
                        ctl["steps"] += 1
                elif what == "speed":
                    ctl["speed"] = cmd["value"]
                elif what == "select":
                    ctl["selected"] = cmd["robot"]
                async with busy:
                    await send(status(what))
                    if what == "select" and ctl["selected"] is not None:
                        await send(stepper.history(ctl["selected"]))
                    if what in ("select", "pause") and not ctl["playing"]:
                        await send(stepper.frame(ctl["selected"]) | {"playing": False})
                wake.set()
        finally:
            task.cancel()
        return ws

    app = web.Application()
    app.router.add_get("/", index)
    app.router.add_get("/favicon.ico", icon)
    app.router.add_get("/ws", socket)
    return app


def serve(make_sim, port: int = 8765, seed: int = 0, open_browser: bool = True, announce=print,
          autoplay: bool = True) -> None:
    """Serve on 127.0.0.1 until interrupted (port 0: any free port)."""
    from aiohttp import web

    async def main():
        runner = web.AppRunner(make_app(make_sim, seed, autoplay))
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
