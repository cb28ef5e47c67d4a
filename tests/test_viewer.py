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
    from endocrine.viewer import Stepper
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
                async with s.ws_connect(url + "ws") as ws:
                    world = json.loads((await ws.receive()).data)
                    assert world["type"] == "world" and world["states"] == ["search", "approach", "carry",
                                                                             "retreat", "rest"]
                    first = json.loads((await ws.receive()).data)
                    from endocrine.sim.scenario import load
                    assert first["tick"] == 0 and len(first["x"]) == world["robots"] == load("ch4/octagon").robots.count
                    await ws.send_json({"cmd": "select", "robot": 4})
                    sel = json.loads((await ws.receive()).data)
                    assert sel["sel"]["robot"] == 4
                    for _ in range(3):
                        await ws.send_json({"cmd": "step"})
                    ticks = [json.loads((await ws.receive()).data)["tick"] for _ in range(3)]
                    assert ticks == [1, 2, 3]
                    await ws.send_json({"cmd": "speed", "value": 50})
                    await ws.send_json({"cmd": "play"})
                    frames = [json.loads((await ws.receive()).data) for _ in range(4)]
                    assert [f["tick"] for f in frames] == [53, 103, 153, 203]
                    assert frames[-1]["sel"]["robot"] == 4
                    await ws.send_json({"cmd": "pause"})
                    await ws.send_str("not json")          # ignored, not a crash
                    await ws.send_json({"cmd": "select", "robot": 10 ** 6})
                    f = json.loads((await ws.receive()).data)
                    assert "sel" not in f
        asyncio.run(talk())
    finally:
        _stop(proc)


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


def test_in_a_real_browser(tmp_path):
    exe = _browser()
    from playwright.sync_api import sync_playwright
    proc, url = _start("--scenario", "ch4/octagon", "--seed", "2")
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=exe, args=["--no-sandbox"])
            page = browser.new_page(viewport={"width": 1300, "height": 800})
            page.goto(url)
            page.wait_for_function("window.viewer.frame !== null && window.viewer.world !== null", timeout=30000)
            x0 = page.evaluate("window.viewer.frame.x.slice()")
            page.select_option("#speed", "5")
            page.click("#play")
            page.wait_for_function("window.viewer.tick >= 150", timeout=30000)
            x1 = page.evaluate("window.viewer.frame.x.slice()")
            assert sum(abs(a - b) > 0.01 for a, b in zip(x0, x1)) >= len(x0) // 2      # robots move
            page.click("#pause")
            time.sleep(0.5)
            t_paused = page.evaluate("window.viewer.tick")
            xs = page.evaluate("window.viewer.frame.x.slice()")
            time.sleep(1.5)
            assert page.evaluate("window.viewer.tick") == t_paused                 # pause stops them
            assert page.evaluate("window.viewer.frame.x.slice()") == xs
            page.click("#step")
            page.wait_for_function(f"window.viewer.tick === {t_paused + 1}", timeout=10000)
            # click a robot: its hormones are plotted as the run goes on
            i = page.evaluate("window.viewer.frame.a.indexOf(1)")
            at = page.evaluate(f"window.viewer.robotScreenPos({i})")
            page.mouse.click(at["x"], at["y"])
            page.wait_for_function("window.viewer.selected !== null", timeout=10000)
            chosen = page.evaluate("window.viewer.selected")
            page.click("#play")
            page.wait_for_function("window.viewer.series.length >= 20", timeout=30000)
            info = page.inner_text("#robot-info")
            assert info.startswith(f"robot {chosen}:")
            legend = page.inner_text("#chart-legend")
            assert "avoidance" in legend and "hunger" in legend and "sleep" in legend
            series = page.evaluate("window.viewer.series")
            ticks = [p["t"] for p in series]
            assert ticks == sorted(ticks) and len(set(ticks)) == len(ticks)           # one point per frame
            hunger = [p["v"][1] for p in series]
            # live values (hunger starts at its settling point and moves with deliveries; the
            # three hormones together move)
            assert all(0 <= h <= 250 for h in hunger) and len({tuple(p["v"]) for p in series}) > 1
            assert page.inner_text("#error") == ""
            state_box = page.locator("#graph g.state").count()
            assert state_box == 5
            shot = tmp_path / "viewer.png"
            page.screenshot(path=str(shot))
            if os.environ.get("ENDO_UPDATE_SCREENSHOTS"):
                target = ROOT / "docs" / "images" / "viewer.png"
                target.parent.mkdir(parents=True, exist_ok=True)
                target.write_bytes(shot.read_bytes())
            browser.close()
    finally:
        _stop(proc)
    assert (ROOT / "docs" / "images" / "viewer.png").is_file()


@pytest.mark.slow
def test_thousand_robots_frame_rate():
    """1,000 robots (the octagon scaled at constant density): the frames per second the page
    receives and draws, at 1 and at 10 ticks per frame (printed; docs/viewer.md quotes them)."""
    exe = _browser()
    from playwright.sync_api import sync_playwright
    proc, url = _start("--scenario", "ch4/octagon", "--robots", "1000")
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
                assert fps > 5
            browser.close()
    finally:
        _stop(proc)


@pytest.mark.parametrize("args, says", [
    (["nothere.endo", "--scenario", "ch4/octagon"], "no such model file"),
    ([str(MODEL), "--scenario", "no/such"], "scenario"),
    ([str(ROOT / "models" / "ch5" / "hibas.endo"), "--scenario", "ch4/octagon"], "cannot run model"),
    ([str(MODEL), "--scenario", "ch4/octagon", "--param", "oops"], "NAME=VALUE"),
])
def test_bad_arguments_are_messages(args, says):
    pytest.importorskip("aiohttp", reason="the viewer needs the 'view' extra (aiohttp)")
    out = subprocess.run([sys.executable, "-m", "endocrine", "view", *args, "--no-browser", "--port", "0"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode in (1, 2) and says in out.stderr and "Traceback" not in out.stderr
