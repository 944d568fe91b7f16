"""Browser replay of a bout: the .viser recording read back, the CLI export, and the page played
in a real headless Chromium (timeline scrubbed, both team colours on screen)."""

from __future__ import annotations

import base64
import os
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("viser", reason="viser is not installed: pip install -e '.[test]' (or '.[viewer]')")

from warpduel.bout import bout_recording, load_player, run_bouts
from warpduel.errors import WarpduelError
from warpduel.export.render3d import COLOURS
from warpduel.export.viser_bout import read_viser, write_bout_viser


def _rgb(hex_colour):
    return [int(hex_colour[i:i + 2], 16) for i in (1, 3, 5)]


@pytest.fixture(scope="module", params=["boxing", "fencing"])
def written(request, tmp_path_factory):
    sport = request.param
    red, blue = load_player("random", sport, "red"), load_player("random", sport, "blue")
    rec = bout_recording(run_bouts(sport, [red, blue], [(0, 1)], duration=1.0, record=True, seed=3))
    if not any(e.get("kind") == "touch" for e in rec.events):  # random players rarely land one in 1 s
        frame = rec.body_q.shape[0] // 2  # inside the recording, which ends early if a player falls
        rec.events.append({"kind": "touch", "time": frame / rec.fps, "frame": frame, "player": "red", "force": 123.0})
    return rec, write_bout_viser(rec, tmp_path_factory.mktemp(sport) / "bout.viser")


def test_recording_reads_back_with_both_players_the_arena_and_the_timeline(written):
    rec, (path, page) = written
    data = read_viser(path)
    frames = rec.body_q.shape[0]
    assert data["durationSeconds"] == pytest.approx(frames / rec.fps)
    messages = [m for _, m in data["messages"]]
    nodes = {m["name"] for m in messages if m["type"] == "FrameMessage"}
    for side in ("red", "blue"):
        assert {f"/{side}/{n}" for n in rec.link_names} <= nodes
    # every link gets its capsules/spheres, the body in its team's colour
    for side, colour in zip(("red", "blue"), COLOURS):
        meshes = [m for m in messages if m["type"] == "MeshMessage" and m["name"].startswith(f"/{side}/")]
        assert len({m["name"].split("/")[2] for m in meshes}) == len(rec.link_names)
        assert _rgb(colour) in [list(m["props"]["color"]) for m in meshes]
    # the root's pose is set once per frame, at the frame's time, and matches the recording
    root = [(t, m) for t, m in data["messages"] if m["type"] == "SetPositionMessage" and m["name"] == "/red/root"]
    assert len(root) == frames
    np.testing.assert_allclose([t for t, _ in root], np.arange(frames) / rec.fps, atol=1e-9)
    np.testing.assert_allclose([m["position"] for _, m in root], rec.body_q[:, 0, 0, :3], atol=1e-6)
    arena = {m["name"] for m in messages if m.get("name", "").startswith("/arena/")}
    # the arena as its USD has it (warpduel/export/arena_drawing.py): prims by name
    if rec.sport == "boxing":
        assert {"/arena/rope_0_0", "/arena/rope_2_3", "/arena/post_0", "/arena/post_3"} <= arena
    else:
        assert {"/arena/strip", "/arena/centre_line", "/arena/en_garde_neg", "/arena/warning_pos"} <= arena
    # scoreboard: a touch label at its time, the result at the end
    touch = next(e for e in rec.events if e["kind"] == "touch")
    shown = [t for t, m in data["messages"] if m["type"] == "LabelMessage" and m["name"] == "/event"]
    assert shown and shown[0] == pytest.approx(touch["time"], abs=1.0 / rec.fps)
    board = [m["updates"]["text"] for _, m in data["messages"]
             if m["type"] == "SceneNodeUpdateMessage" and m["name"] == "/scoreboard"]
    assert "touches" in board[0] and f"result: {rec.result['winner']}" in board[-1]
    # the page embeds exactly this recording (and plays it from disk, see the browser test)
    assert page.suffix == ".html" and base64.b64encode(path.read_bytes()).decode() in page.read_text()


def test_fight_cli_exports_viser_and_its_page(tmp_path, capsys):
    from tests.test_fight import _cli

    code, out, err = _cli(["fight", "--red", "random", "--blue", "random", "--duration", "0.2", "--device", "cpu",
                           "--export", str(tmp_path / "bout.viser"), "--json"], capsys)
    assert code == 0, err
    assert out.startswith("{") and "viser" not in out  # --json stdout stays JSON: no viser banner
    assert read_viser(tmp_path / "bout.viser")["durationSeconds"] > 0 and (tmp_path / "bout.html").is_file()
    code, out, err = _cli(["fight", "--export", str(tmp_path / "bout.viser"), "--skeleton", "--device", "cpu"],
                          capsys)
    assert code == 2 and "--skeleton" in err


def test_missing_viser_names_the_extra(written, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "viser", None)  # what Python does for a package that is not installed
    with pytest.raises(WarpduelError, match=r"warpduel\[viewer\]"):
        write_bout_viser(written[0], tmp_path / "x.viser")


def _chromium() -> str | None:
    for name in (os.environ.get("WARPDUEL_CHROMIUM"), "chromium", "chromium-browser", "google-chrome"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def _team_pixels(png: bytes) -> tuple[int, int]:
    """Pixels that read as the red team's and as the blue team's colour (any shade of light)."""
    import io

    from PIL import Image

    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    red = (r > 90) & (r > 2 * g) & (r > 2 * b)
    blue = (b > 90) & (b > 2 * r) & (b > 1.6 * g)
    return int(red.sum()), int(blue.sum())


def screenshot_replay(page_path: Path, at: float, size=(1000, 700), page_png: Path | None = None):
    """Open the page headless, wait for the scene, scrub the timeline to fraction ``at`` and
    screenshot the 3D canvas; returns (first screenshot, time shown, scrubbed screenshot).
    ``page_png``: also save the whole page there (the README's picture)."""
    from playwright.sync_api import sync_playwright

    # swiftshader: WebGL on the CPU (no GPU here, nor in CI)
    args = ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist"]
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=_chromium(), args=args, headless=True)
        try:
            page = browser.new_page(viewport={"width": size[0], "height": size[1]})
            page.goto(page_path.resolve().as_uri())
            slider = page.locator(".mantine-Slider-root")
            slider.wait_for(state="visible", timeout=60_000)  # shown once the recording is decoded
            page.wait_for_timeout(1500)  # a few frames of playback
            canvas = page.locator("canvas").first

            def shot() -> bytes:
                # the page, clipped to the canvas: an element screenshot waits for the element to be
                # "stable", which a canvas playing an animation under software WebGL on a busy CPU
                # may not be within the timeout
                return page.screenshot(clip=canvas.bounding_box(), timeout=120_000)

            first = shot()
            box = slider.bounding_box()
            shown_time = page.locator(".mantine-NumberInput-input")
            toggle = slider.locator("xpath=..").locator("button").first  # the timeline's play / pause

            def moves_within(ms: int) -> bool:
                # the shown time changes within ms: a page starved of CPU may show no new frame for
                # a second or more, so "no change in a short window" does not mean paused
                t0 = shown_time.input_value()
                for _ in range(ms // 100):
                    page.wait_for_timeout(100)
                    if shown_time.input_value() != t0:
                        return True
                return False

            if moves_within(10_000):  # playing (it starts so): pause once, never toggle blindly
                toggle.click()  # pause first: a scrub under a busy CPU's playback lands frames late
            page.wait_for_timeout(300)  # a frame already on its way when the click landed
            assert not moves_within(2_000), "the replay did not pause"
            page.mouse.click(box["x"] + at * box["width"], box["y"] + 0.5 * box["height"])
            page.wait_for_timeout(1000)
            for close in page.locator(".mantine-Notification-closeButton").all():
                close.click()  # viser's "software WebGL" notice: true here, but it covers the scene
            page.wait_for_timeout(500)
            if page_png is not None:
                page.screenshot(path=str(page_png), timeout=120_000)
            shown = float(shown_time.input_value())
            return first, shown, shot()
        finally:
            browser.close()


@pytest.mark.skipif(_chromium() is None, reason="no Chromium on this machine (apt-get install chromium; "
                    "PyPI ships none: `playwright install` downloads its browser from a CDN)")
def test_page_plays_in_headless_chromium_with_both_players_on_screen(written, tmp_path):
    pytest.importorskip("playwright", reason="playwright is not installed: pip install -e '.[browser]'")
    rec, (path, page) = written
    duration = rec.body_q.shape[0] / rec.fps
    first, shown, scrubbed = screenshot_replay(page, at=0.75)
    (tmp_path / "scrubbed.png").write_bytes(scrubbed)
    assert shown == pytest.approx(0.75 * duration, abs=0.1)  # the timeline moved to where we clicked
    red, blue = _team_pixels(scrubbed)
    assert red > 300 and blue > 300, (red, blue)
    assert _team_pixels(first) != (red, blue)  # the players moved between the two screenshots
