"""`endocrine view`: the stepper shows the same replicate as `endocrine run`; the server speaks
WebSocket; and, in a real Chromium (the system's package, driven by Playwright), robots move,
pause stops them, clicking a robot plots its hormones."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "models" / "ch4" / "sleep.endo"


@pytest.fixture(scope="module")
def ctl():
    import endocrine
    return endocrine.compile_model(MODEL)


def test_stepper_matches_run_replicate(ctl):
    """Tick by tick, the viewer's replicate is the simulator's: positions and states equal
    the paths `run_replicate` records with the same seed."""
    from endocrine.lab.viewer import Stepper
    from endocrine.sim.runner import Simulation
    from endocrine.sim.scenario import load
    sc = load("ch4/octagon")
    r = Simulation(ctl, sc, ticks=200).run_replicate(0, 5, path_every=1)
    s = Stepper(Simulation(ctl, sc, ticks=200), seed=5)
    for t in range(200):
        s.step()
        p = r.paths[t]
        assert np.allclose(np.where(s.R.active, s.R.x, np.nan), p[:, 0], equal_nan=True), t
        assert np.allclose(np.where(s.R.active, s.R.y, np.nan), p[:, 1], equal_nan=True), t
        assert np.array_equal(s.state, p[:, 2]), t
    assert s.t == 200 and s.columns == ["avoidance", "hunger", "sleep"]
    s.step(5)
    assert s.done and s.t == 200
    f = s.frame(3)
    json.dumps(f)                      # JSON-clean (no NaN)
    assert len(f["x"]) == s.n and f["sel"]["robot"] == 3 and len(f["sel"]["values"]) == 3


def test_stepper_steps_the_compiled_loop_the_runner_runs(ctl):
    """The viewer calls the runner's compiled loop with the same argument types (one compilation
    serves both), a frame's ticks in one call; the loop records every robot's hormones each tick
    for the charts, equal to `run_replicate`'s trace."""
    from endocrine.sim.engine import loop
    from endocrine.lab.viewer import Stepper
    from endocrine.sim.runner import Simulation
    from endocrine.sim.scenario import load
    sc = load("ch4/octagon")
    r = Simulation(ctl, sc, ticks=120).run_replicate(0, 3, trace_ids=[2])
    s = Stepper(Simulation(ctl, sc, ticks=120), seed=3)
    s.step(50)
    s.step(70)
    assert s.t == 120 and s.done
    assert len(loop._LOOPS) == 1                 # the runner's and the viewer's: one signature
    h = s.history(2, points=10_000)
    assert h["t"] == list(range(121))
    nF = len(s.columns)
    want = r.trace[:, 0, :nF].astype(np.float32)
    got = np.asarray([v for v in h["v"][1:]], dtype=np.float32)
    assert np.allclose(got, np.round(want, 4), atol=1e-4)


def _start(*args):
    """Start `endocrine view ... --port 0 --no-browser`; return (process, url)."""
    pytest.importorskip("aiohttp", reason="the viewer needs the 'view' extra (aiohttp)")
    proc = subprocess.Popen([sys.executable, "-m", "endocrine", "view", str(MODEL), "--port", "0",
                             "--no-browser", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline().strip()
    if not line.startswith("http://127.0.0.1:"):
        proc.kill()
        pytest.fail(f"no address from endocrine view: {line!r} {proc.stderr.read()}")
    return proc, line


def _stop(proc):
    proc.terminate()
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()


async def _next(ws, kind):
    """The next message of type ``kind`` (frames in between skipped)."""
    while True:
        m = json.loads((await ws.receive(timeout=60)).data)
        if m["type"] == kind:
            return m


def test_websocket_protocol():
    aiohttp = pytest.importorskip("aiohttp", reason="the viewer needs the 'view' extra (aiohttp)")
    import asyncio
    proc, url = _start("--scenario", "ch4/octagon", "--ticks", "500")
    try:
        assert url.startswith("http://127.0.0.1:")

        async def talk():
            async with aiohttp.ClientSession() as s:
                async with s.get(url) as r:
                    assert r.status == 200 and "endocrine view" in await r.text()
                async with s.get(url + "favicon.ico") as r:          # no 404 on every page load
                    assert r.status == 200 and r.content_type == "image/svg+xml"
                async with s.ws_connect(url + "ws") as ws:
                    world = json.loads((await ws.receive()).data)
                    assert world["type"] == "world" and world["states"] == ["search", "approach", "carry",
                                                                             "retreat", "rest"]
                    assert world["autoplay"] is True
                    first = json.loads((await ws.receive()).data)
                    from endocrine.sim.scenario import load
                    assert first["tick"] == 0 and len(first["x"]) == world["robots"] == load("ch4/octagon").robots.count
                    assert first["playing"] is False and first["done"] is False      # paused until asked
                    await ws.send_json({"cmd": "select", "robot": 4})
                    ok = json.loads((await ws.receive()).data)
                    assert ok == {"type": "ok", "cmd": "select", "playing": False, "speed": 1, "selected": 4,
                                  "done": False}
                    hist = json.loads((await ws.receive()).data)
                    assert hist["type"] == "history" and hist["robot"] == 4 and hist["t"] == [0]
                    sel = json.loads((await ws.receive()).data)
                    assert sel["sel"]["robot"] == 4
                    for _ in range(3):
                        await ws.send_json({"cmd": "step"})
                    got = [json.loads((await ws.receive()).data) for _ in range(6)]
                    assert [m["cmd"] for m in got if m["type"] == "ok"] == ["step"] * 3
                    assert [m["tick"] for m in got if m["type"] == "frame"] == [1, 2, 3]
                    await ws.send_json({"cmd": "speed", "value": 50})
                    await ws.send_json({"cmd": "play"})
                    assert (await _next(ws, "ok"))["speed"] == 50
                    assert (await _next(ws, "ok"))["playing"] is True
                    frames = [await _next(ws, "frame") for _ in range(4)]
                    assert [f["tick"] for f in frames] == [53, 103, 153, 203]
                    assert frames[-1]["sel"]["robot"] == 4 and frames[-1]["playing"] is True
                    await ws.send_json({"cmd": "pause"})
                    assert (await _next(ws, "ok"))["playing"] is False
                    # a robot selected later has its past: every tick since 0 (its chart is not empty)
                    await ws.send_json({"cmd": "select", "robot": 7})
                    hist = await _next(ws, "history")
                    assert hist["t"][0] == 0 and len(hist["t"]) > 200 and hist["t"] == sorted(hist["t"])
                    assert len(hist["v"][0]) == len(world["columns"])
                    last = await _next(ws, "frame")
                    assert hist["t"][-1] == last["tick"] and hist["v"][-1] == last["sel"]["values"]
                    await ws.send_json({"cmd": "select", "robot": None})                    # deselect
                    assert (await _next(ws, "ok"))["selected"] is None
                    assert "sel" not in await _next(ws, "frame")
                    # the end of the run: done, with why; play then stays paused
                    await ws.send_json({"cmd": "speed", "value": 1000})
                    await ws.send_json({"cmd": "play"})
                    while not (f := await _next(ws, "frame"))["done"]:
                        pass
                    assert f["tick"] == 500 and f["playing"] is False and "tick limit (500 ticks)" in f["reason"]
                    await ws.send_json({"cmd": "play"})
                    ok = await _next(ws, "ok")
                    assert ok["playing"] is False and ok["done"] is True
        asyncio.run(talk())
    finally:
        _stop(proc)


# every one answered with an error that says what is wrong; the socket stays open
BAD_MESSAGES = [
    ('{"cmd": "select", "robot": true}', "'robot' must be a robot's number"),
    ('{"cmd": "select", "robot": 1.5}', "got 1.5"),
    ('{"cmd": "select", "robot": -1}', "got -1"),
    ('{"cmd": "select", "robot": 1000000}', "got 1000000"),
    ('{"cmd": "select", "robot": "3"}', 'got "3"'),
    ('{"cmd": "select"}', "'robot' is missing"),
    ('{"cmd": "speed", "value": Infinity}', "Infinity is not a JSON number"),
    ('{"cmd": "speed", "value": NaN}', "NaN is not a JSON number"),
    ('{"cmd": "speed", "value": 1e400}', "got Infinity"),
    ('{"cmd": "speed", "value": 0}', "from 1 to 1000"),
    ('{"cmd": "speed", "value": 5000}', "from 1 to 1000"),
    ('{"cmd": "speed", "value": [5]}', "got [5]"),
    ('{"cmd": "speed", "value": null}', "got null"),
    ('{"cmd": "speed", "value": false}', "got false"),
    ('{"cmd": "play", "x": 1}', "unknown field"),
    ('{"cmd": "jump"}', "'cmd' must be one of"),
    ('{"cmd": 3}', "'cmd' must be one of"),
    ('{}', "'cmd' must be one of"),
    ('[1, 2]', "not an array"),
    ('"play"', "not a string"),
    ('not json', "not JSON"),
    ('{"cmd": "play"', "not JSON"),
    ("[" * 20000 + "]" * 20000, "not JSON"),
    ('{"cmd": "speed", "value": 1' + "0" * 5000 + '}', "not JSON"),
]


def test_bad_messages_are_answered_and_the_socket_kept():
    aiohttp = pytest.importorskip("aiohttp", reason="the viewer needs the 'view' extra (aiohttp)")
    import asyncio
    proc, url = _start("--scenario", "ch4/octagon", "--ticks", "500")
    try:
        async def talk():
            async with aiohttp.ClientSession() as s:
                async with s.ws_connect(url + "ws") as ws:
                    await _next(ws, "frame")
                    for k, (text, says) in enumerate(BAD_MESSAGES):
                        await ws.send_str(text)
                        err = json.loads((await ws.receive(timeout=30)).data)
                        assert err["type"] == "error" and err["about"] == "message", text[:50]
                        assert says in err["message"] and err["message"].startswith("message refused: "), \
                            (text[:50], err["message"])
                        await ws.send_json({"cmd": "step"})                  # still served
                        assert (await _next(ws, "ok"))["cmd"] == "step"
                        assert (await _next(ws, "frame"))["tick"] == k + 1
                    await ws.send_bytes(b"\x00\x01")
                    err = json.loads((await ws.receive(timeout=30)).data)
                    assert "not binary" in err["message"]
                    assert not ws.closed
        asyncio.run(talk())
    finally:
        _stop(proc)


def test_an_oversized_message_is_refused_and_the_socket_kept():
    """Over a real WebSocket to `endocrine view`: a text frame of 70,000 characters and a
    binary frame of 100,000 bytes (both over the viewer's 64 KiB) are each answered with an
    error naming the limit, and the page's socket goes on stepping; a frame over aiohttp's
    read limit (FRAME_LIMIT, 4 MiB) closes the socket with 1009, as the viewer documents."""
    aiohttp = pytest.importorskip("aiohttp", reason="the viewer needs the 'view' extra (aiohttp)")
    import asyncio
    from endocrine.lab.viewer import FRAME_LIMIT, MAX_MESSAGE
    proc, url = _start("--scenario", "ch4/octagon", "--ticks", "500")
    try:
        async def talk():
            async with aiohttp.ClientSession() as s:
                async with s.ws_connect(url + "ws") as ws:
                    await _next(ws, "frame")
                    for k, send in enumerate((lambda: ws.send_str('{"cmd": "play", "x": "' + "a" * 70_000 + '"}'),
                                              lambda: ws.send_bytes(b"\x00" * 100_000),
                                              lambda: ws.send_str(" " * (MAX_MESSAGE + 1)))):
                        await send()
                        err = await _next(ws, "error")
                        assert err["about"] == "message" and f"over the viewer's limit of {MAX_MESSAGE:,}" in \
                            err["message"], err
                        await ws.send_json({"cmd": "step"})
                        assert (await _next(ws, "ok"))["cmd"] == "step"
                        assert (await _next(ws, "frame"))["tick"] == k + 1
                    await ws.send_str('{"cmd": "speed", "value": 5}' + " " * (MAX_MESSAGE - 40))   # under it: read
                    assert (await _next(ws, "ok"))["speed"] == 5
                    assert not ws.closed
                    try:                                # the server may close while this is still sent
                        await ws.send_bytes(b"\x00" * (FRAME_LIMIT + 1))
                    except ConnectionError:
                        pass
                    while not ws.closed:
                        msg = await ws.receive(timeout=30)
                        if msg.type in (aiohttp.WSMsgType.CLOSE, aiohttp.WSMsgType.CLOSED,
                                        aiohttp.WSMsgType.CLOSING, aiohttp.WSMsgType.ERROR):
                            break
                    # 1009 from the server, or 1006 where the client was still sending when it closed
                    assert ws.closed and ws.close_code in (1009, 1006), ws.close_code
                async with s.ws_connect(url + "ws") as ws:        # the viewer serves a new page
                    await _next(ws, "frame")
                    await ws.send_json({"cmd": "step"})
                    assert (await _next(ws, "ok"))["cmd"] == "step"
        asyncio.run(talk())
    finally:
        _stop(proc)


def test_view_robots_is_runs_robots():
    """`view --robots 20` watches the condition `run --robots 20` runs: the scenario's arena and
    items with 20 robots; `--scale-arena` is the constant-density scaling."""
    aiohttp = pytest.importorskip("aiohttp", reason="the viewer needs the 'view' extra (aiohttp)")
    import asyncio
    from endocrine.sim.scenario import load
    sc = load("ch4/octagon")

    async def world_and_frame(url):
        async with aiohttp.ClientSession() as s:
            async with s.ws_connect(url + "ws") as ws:
                return json.loads((await ws.receive()).data), json.loads((await ws.receive()).data)
    for args, robots, name in [(["--robots", "20"], 20, "octagon"),
                               (["--robots", "20", "--scale-arena"], 20, "octagonx20")]:
        proc, url = _start("--scenario", "ch4/octagon", *args)
        try:
            world, frame = asyncio.run(world_and_frame(url))
        finally:
            _stop(proc)
        assert world["robots"] == robots == len(frame["x"]) and world["scenario"] == name
        from endocrine.sim.runner import Simulation
        sim = Simulation(__import__("endocrine").compile_model(MODEL), sc, robots=20)    # `run --robots 20`
        total = len(frame["items"][0])
        if name == "octagon":
            assert world["boundary"] == [list(map(float, p)) for p in sim.boundary]
            assert total == sc.item_total()
        else:
            assert world["boundary"] != [list(map(float, p)) for p in sim.boundary]
            assert total > sc.item_total()


def test_loopback_only():
    proc, url = _start("--scenario", "ch4/octagon")
    try:
        import socket
        port = int(url.rsplit(":", 1)[1].strip("/"))
        addrs = [a for a in socket.getaddrinfo(socket.gethostname(), None, socket.AF_INET)
                 if not a[4][0].startswith("127.")]
        for a in addrs[:1]:
            with pytest.raises(OSError):
                socket.create_connection((a[4][0], port), timeout=2).close()
    finally:
        _stop(proc)


def _browser():
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        pytest.skip("no Chromium installed (apt-get install -y chromium); the browser test needs one")
    pytest.importorskip("playwright", reason="the browser test needs playwright (pip)")
    return exe


def _shot(page, tmp_path, name):
    """A screenshot in tmp_path (and in $ENDO_SHOTS, to look at)."""
    shot = tmp_path / name
    page.screenshot(path=str(shot))
    if os.environ.get("ENDO_SHOTS"):
        Path(os.environ["ENDO_SHOTS"]).mkdir(parents=True, exist_ok=True)
        (Path(os.environ["ENDO_SHOTS"]) / name).write_bytes(shot.read_bytes())
    return shot


def test_in_a_real_browser(tmp_path):
    exe = _browser()
    from playwright.sync_api import sync_playwright
    proc, url = _start("--scenario", "ch4/octagon", "--seed", "2")
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=exe, args=["--no-sandbox"])
            page = browser.new_page(viewport={"width": 1300, "height": 800})
            failed, seen = [], {}
            page.on("response", lambda r: r.status >= 400 and failed.append((r.status, r.url)))

            def on_frame(payload):
                m = json.loads(payload)
                if m.get("type") == "frame":
                    seen[m["tick"]] = m["x"]
            page.on("websocket", lambda ws: ws.on("framereceived", on_frame))
            page.goto(url)
            page.wait_for_function("window.viewer.frame !== null && window.viewer.world !== null", timeout=30000)
            assert page.inner_text("#title").endswith("in octagon, 10 robots")
            # it plays on open, without a click, and says so
            page.wait_for_function("window.viewer.tick >= 150", timeout=30000)
            assert page.inner_text("#status") == "playing"
            x0, x1 = seen[0], seen[min(t for t in seen if t >= 150)]
            assert sum(abs(a - b) > 0.01 for a, b in zip(x0, x1)) >= len(x0) // 2      # robots move
            page.click("#pause")
            page.wait_for_function("window.viewer.status === 'paused'", timeout=10000)
            assert page.inner_text("#status").startswith("paused")
            time.sleep(0.5)
            t_paused = page.evaluate("window.viewer.tick")
            xs = page.evaluate("window.viewer.frame.x.slice()")
            time.sleep(1.5)
            assert page.evaluate("window.viewer.tick") == t_paused                 # pause stops them
            assert page.evaluate("window.viewer.frame.x.slice()") == xs
            page.click("#step")
            page.wait_for_function(f"window.viewer.tick === {t_paused + 1}", timeout=10000)
            # click a robot: its chart holds its past at once, then goes on live
            i = page.evaluate("window.viewer.frame.a.indexOf(1)")
            at = page.evaluate(f"window.viewer.robotScreenPos({i})")
            page.mouse.click(at["x"], at["y"])
            page.wait_for_function("window.viewer.selected !== null && window.viewer.series.length > 10", timeout=10000)
            chosen = page.evaluate("window.viewer.selected")
            series = page.evaluate("window.viewer.series")
            assert series[0]["t"] == 0 and series[-1]["t"] == t_paused + 1           # history since tick 0
            page.click("#play")
            page.wait_for_function(f"window.viewer.series.length >= {len(series) + 20}", timeout=30000)
            info = page.inner_text("#robot-info")
            assert info.startswith(f"robot {chosen}:")
            legend = page.inner_text("#chart-legend")
            assert "avoidance" in legend and "hunger" in legend and "sleep" in legend
            series = page.evaluate("window.viewer.series")
            ticks = [p["t"] for p in series]
            assert ticks == sorted(ticks) and len(set(ticks)) == len(ticks)           # one point per tick
            hunger = [p["v"][1] for p in series]
            # live values (hunger starts at its settling point and moves with deliveries; the
            # three hormones together move)
            assert all(0 <= h <= 250 for h in hunger) and len({tuple(p["v"]) for p in series}) > 1
            assert page.inner_text("#error") == ""
            assert page.locator("#graph g.state").count() == 5
            shot = _shot(page, tmp_path, "viewer.png")
            if os.environ.get("ENDO_UPDATE_SCREENSHOTS"):
                target = ROOT / "docs" / "images" / "viewer.png"
                target.parent.mkdir(parents=True, exist_ok=True)
                target.write_bytes(shot.read_bytes())
            page.click("#pause")
            page.wait_for_function("window.viewer.status === 'paused'", timeout=10000)
            # zoom about the pointer, pan by dragging, fit again
            box = page.locator("#arena").bounding_box()
            cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
            s0 = page.evaluate("window.viewer.view.s")
            page.mouse.move(cx, cy)
            page.mouse.wheel(0, -600)
            page.wait_for_function(f"window.viewer.view.s > {s0 * 1.5}", timeout=5000)
            _shot(page, tmp_path, "viewer-zoomed.png")
            ox = page.evaluate("window.viewer.view.ox")
            page.mouse.move(cx, cy)
            page.mouse.down()
            page.mouse.move(cx + 120, cy + 40, steps=5)
            page.mouse.up()
            assert page.evaluate("window.viewer.view.ox") > ox + 100                 # panned right
            assert page.evaluate("window.viewer.selected") == chosen                  # a drag is no click
            page.click("#fit")
            assert abs(page.evaluate("window.viewer.view.s") - s0) < 1e-9
            # deselect: a click on empty floor, Esc, the button
            corner = page.evaluate("(() => { const w = window.viewer.world, r = document.getElementById('arena')"
                                   ".getBoundingClientRect(); return {x: r.left + 3, y: r.top + 3}; })()")
            page.mouse.click(corner["x"], corner["y"])
            page.wait_for_function("window.viewer.selected === null", timeout=5000)
            assert page.inner_text("#robot-info") == "click a robot to see its hormones"
            page.mouse.click(at["x"], at["y"])
            page.wait_for_function("window.viewer.selected !== null", timeout=5000)
            page.keyboard.press("Escape")
            page.wait_for_function("window.viewer.selected === null", timeout=5000)
            # the frames after it carry no selection (one already on its way may: wait for the next)
            page.wait_for_function("window.viewer.frame.sel === undefined", timeout=5000)
            assert failed == []                                                      # no 404 (favicon)
            browser.close()
    finally:
        _stop(proc)
    assert (ROOT / "docs" / "images" / "viewer.png").is_file()


def test_browser_paused_and_finished(tmp_path):
    """`--paused` opens paused at tick 0 and says so; a run that ends says it has finished."""
    exe = _browser()
    from playwright.sync_api import sync_playwright
    proc, url = _start("--scenario", "ch4/octagon", "--ticks", "60", "--paused")
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=exe, args=["--no-sandbox"])
            page = browser.new_page(viewport={"width": 1300, "height": 800})
            page.goto(url)
            page.wait_for_function("window.viewer.frame !== null && window.viewer.acks >= 1", timeout=30000)
            time.sleep(1.0)
            assert page.evaluate("window.viewer.tick") == 0
            assert page.inner_text("#status") == "paused: press play (or space)"
            _shot(page, tmp_path, "viewer-paused.png")
            page.keyboard.press(" ")                                                 # space plays
            page.wait_for_function("window.viewer.status === 'finished'", timeout=30000)
            assert page.inner_text("#status") == "finished at tick 60"
            assert "tick limit (60 ticks)" in page.get_attribute("#status", "title")
            assert page.is_disabled("#play") and page.is_disabled("#step")
            _shot(page, tmp_path, "viewer-finished.png")
            browser.close()
    finally:
        _stop(proc)


@pytest.mark.slow
def test_thousand_robots_frame_rate():
    """1,000 robots (the octagon scaled at constant density): the frames per second the page
    receives and draws, at 1 and at 10 ticks per frame (printed; docs/viewer.md quotes them)."""
    exe = _browser()
    from playwright.sync_api import sync_playwright
    proc, url = _start("--scenario", "ch4/octagon", "--robots", "1000", "--scale-arena")
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=exe, args=["--no-sandbox"])
            page = browser.new_page(viewport={"width": 1300, "height": 800})
            page.goto(url)
            page.wait_for_function("window.viewer.frame !== null", timeout=60000)
            assert page.evaluate("window.viewer.frame.x.length") == 1000
            for speed in ("1", "10"):
                page.select_option("#speed", speed)
                page.click("#play")
                time.sleep(2)
                f0, k0, t0 = page.evaluate("window.viewer.frames"), page.evaluate("window.viewer.tick"), time.perf_counter()
                time.sleep(8)
                f1, k1, t1 = page.evaluate("window.viewer.frames"), page.evaluate("window.viewer.tick"), time.perf_counter()
                fps = (f1 - f0) / (t1 - t0)
                print(f"1000 robots, {speed} tick(s)/frame: {fps:.1f} frames/s, {(k1 - k0) / (t1 - t0):.0f} ticks/s")
                assert f1 > f0 and k1 > k0, "the page stopped drawing or the run stopped advancing"   # frame rate: printed, not a target
            browser.close()
    finally:
        _stop(proc)


@pytest.mark.parametrize("args, says", [
    (["nothere.endo", "--scenario", "ch4/octagon"], "no such model file"),
    ([str(MODEL), "--scenario", "no/such"], "scenario"),
    ([str(ROOT / "models" / "ch5" / "hibas.endo"), "--scenario", "ch4/octagon"], "cannot run model"),
    ([str(MODEL), "--scenario", "ch4/octagon", "--param", "oops"], "NAME=VALUE"),
    ([str(MODEL), "--scenario", "ch4/octagon", "--scale-arena"], "give --robots"),
])
def test_bad_arguments_are_messages(args, says):
    pytest.importorskip("aiohttp", reason="the viewer needs the 'view' extra (aiohttp)")
    out = subprocess.run([sys.executable, "-m", "endocrine", "view", *args, "--no-browser", "--port", "0"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode in (1, 2) and says in out.stderr and "Traceback" not in out.stderr
