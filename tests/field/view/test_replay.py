"""`splash field replay` over the real game's logs, driven in headless chromium."""
import math
import shutil
import time

import numpy as np
import pytest

from tests.field.conftest import has_flag_reward


def wait_for(driver, script: str, timeout: float = 30.0):  # noqa: ANN001, ANN201
    """Poll a JS expression until it is truthy; its value."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = driver.execute_script("return " + script)
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError("%s stayed falsy for %g s; browser log: %s" % (script, timeout, driver.get_log("browser")))


def open_view(driver, url: str) -> None:  # noqa: ANN001
    driver.get(url)
    wait_for(driver, "window.splashView && window.splashView.firstFrameAt")


def boat_xy(driver, role: str):  # noqa: ANN001, ANN201
    el = driver.find_element("id", "boat-" + role)
    return float(el.get_attribute("data-x")), float(el.get_attribute("data-y"))


def score(driver):  # noqa: ANN001, ANN201
    return {t: int(driver.find_element("id", "score-" + t).text) for t in ("blue", "red")}


def test_bundle_from_the_game_model(small_rebuilt, tmp_path):
    from field_tools.game import grid
    from field_tools.scores import load_reward, score as score_game
    from field_tools.view.replay import bundle
    frame = grid(small_rebuilt, 5.0)
    reward = str(has_flag_reward(tmp_path / "r.npz"))
    scores = score_game(small_rebuilt, frame, load_reward(reward), reward)
    b = bundle(small_rebuilt, frame, 5.0, scores)
    assert set(b["tracks"]) == set(small_rebuilt.roles) == {"blue_one", "blue_two", "red_one", "red_two"}
    n = b["grid"]["n"]
    assert n == len(np.unique(frame["time"])) and all(len(tr["x"]) == n for tr in b["tracks"].values())
    assert b["captures"] == {"blue": [477.795, 579.461], "red": []}
    assert all(tr["policy"] == [] for tr in b["tracks"].values())   # the real game ran no pSplashAgent
    assert len(b["events"]) == len(small_rebuilt.events)
    assert len(b["reward"]["time"]) == len(scores.time) and set(b["reward"]["teams"]) == {"blue", "red"}
    # the has-flag reward is +1 per carrier: blue's mean over 2 agents reaches 0 while one carries
    assert max(v for v in b["reward"]["teams"]["blue"] if v is not None) == pytest.approx(0.0, abs=1e-6)


@pytest.mark.slow
def test_replay_seeks_to_each_capture(small_game, tmp_path, serve, browser):
    reward = has_flag_reward(tmp_path / "reward.npz")
    view = serve(["field", "replay", str(small_game), "--reward", str(reward), "--port", "0"])
    open_view(browser, view.wait_url())
    flags = {t: (float(browser.find_element("id", "flag-" + t).get_attribute("data-x")),
                 float(browser.find_element("id", "flag-" + t).get_attribute("data-y"))) for t in ("blue", "red")}
    assert flags == {"blue": (20.0, 40.0), "red": (140.0, 40.0)}
    captures = browser.find_elements("css selector", "#events li[data-kind=capture]")
    assert len(captures) == 2
    for k, item in enumerate(captures):
        t, role = float(item.get_attribute("data-time")), item.get_attribute("data-role")
        team = role.split("_")[0]
        browser.execute_script("arguments[0].scrollIntoView()", item)
        item.click()
        assert browser.execute_script("return splashView.t") == pytest.approx(t, abs=1e-3)
        x, y = boat_xy(browser, role)
        assert math.hypot(x - flags[team][0], y - flags[team][1]) <= 10.0   # within its own flag's range
        assert score(browser)[team] == k + 1
        assert "current" in item.get_attribute("class")
        browser.execute_script("splashView.seek(%r)" % (t - 0.5))
        assert score(browser)[team] == k                                    # the score steps at the capture
    # the reward cursor follows the slider, left to right
    slider = browser.find_element("id", "slider")
    xs = []
    for frac in (0.1, 0.5, 0.9):
        browser.execute_script("const s = arguments[0]; s.value = +s.min + %r * (s.max - s.min);"
                               "s.dispatchEvent(new Event('input'))" % frac, slider)
        xs.append(float(browser.find_element("id", "reward-cursor").get_attribute("x1")))
        t = browser.execute_script("return splashView.t")
        start, end = browser.execute_script("return [splashView.bundle.start, splashView.bundle.end]")
        assert t == pytest.approx(start + frac * (end - start), abs=0.2)
    assert xs[0] < xs[1] < xs[2]
    assert browser.find_elements("css selector", "#reward polyline.reward-blue")
    # playing moves the clock forward
    browser.execute_script("splashView.seek(splashView.bundle.start); splashView.play()")
    time.sleep(1.0)
    browser.execute_script("splashView.pause()")
    assert browser.execute_script("return splashView.t - splashView.bundle.start") > 1.0


@pytest.mark.slow
def test_replay_screenshot_draws_the_boats(small_game, serve, browser, tmp_path):
    import matplotlib.image
    view = serve(["field", "replay", str(small_game), "--port", "0"])
    open_view(browser, view.wait_url())
    browser.execute_script("splashView.seek(splashView.bundle.start + 200)")
    time.sleep(0.3)
    png = tmp_path / "shot.png"
    browser.find_element("id", "map").screenshot(str(png))
    img = (matplotlib.image.imread(str(png))[..., :3] * 255).round().astype(int)
    box = browser.execute_script("const r = document.getElementById('map').getBoundingClientRect();"
                                 "return [r.width, r.height]")
    for role in ("blue_one", "blue_two", "red_one", "red_two"):
        r = browser.execute_script("const b = document.querySelector('#boat-%s .body').getBoundingClientRect();"
                                   "const m = document.getElementById('map').getBoundingClientRect();"
                                   "return [b.left - m.left, b.top - m.top, b.width, b.height]" % role)
        sx, sy = img.shape[1] / box[0], img.shape[0] / box[1]
        cx, cy = int((r[0] + r[2] / 2) * sx), int((r[1] + r[3] / 2) * sy)
        patch = img[max(0, cy - 3):cy + 4, max(0, cx - 3):cx + 4].reshape(-1, 3)
        colour = np.array((31, 119, 180) if role.startswith("blue") else (214, 39, 40))
        # a boat is drawn where its data says (its hull's colour at its centre; a tagged one is faded)
        tagged = browser.find_element("id", "boat-" + role).get_attribute("data-tagged") == "true"
        dist = np.abs(patch - colour).max(-1).min()
        assert dist <= (120 if tagged else 12), (role, patch)
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 50                 # not a blank page


@pytest.mark.slow
def test_replay_without_the_shoreside_log(small_game, tmp_path, serve, browser):
    folder = tmp_path / "no_shore"
    shutil.copytree(small_game, folder, ignore=shutil.ignore_patterns("*SHORESIDE*"))
    view = serve(["field", "replay", str(folder), "--port", "0"])
    url = view.wait_url()
    assert any("missing: the shoreside log" in line for line in view.err)
    open_view(browser, url)
    banner = browser.find_element("id", "banner")
    assert banner.is_displayed() and "missing: the shoreside log" in banner.text
    assert sorted(browser.execute_script("return Object.keys(splashView.bundle.tracks)")) == [
        "blue_one", "blue_two", "red_one", "red_two"]
    browser.execute_script("splashView.seek(splashView.bundle.start + 100)")
    assert all(math.isfinite(v) for r in ("blue_one", "red_two") for v in boat_xy(browser, r))


def test_option_from_the_shores_bridged_copy(small_game, tmp_path):
    """A game whose vehicle logs are missing still shows each policy's option (SPLASH_OPTION_<ROLE>
    as the vehicles' uFldNodeBroker bridges it to the shore, which logs it)."""
    from field_tools.game import grid
    from tests.field.conftest import rebuilt
    folder = tmp_path / "game"
    shutil.copytree(small_game, folder, ignore=shutil.ignore_patterns("*BLUE_ONE*"))
    shore = next(folder.glob("*SHORESIDE*/*.alog"))
    with open(shore, "a") as fh:
        fh.write("100.00000       SPLASH_OPTION_BLUE_ONE uFldShoreBroker attack \n"
                 "300.00000       SPLASH_OPTION_BLUE_ONE uFldShoreBroker guard \n")
    game, _ = rebuilt(folder)
    frame = grid(game, 1.0)
    option = frame[frame["role"] == "blue_one"].set_index("time")["option"]
    assert option.loc[option.index > 100.0].iloc[0] == "attack" and option.loc[option.index < 100.0].iloc[-1] == ""
    assert option.loc[option.index > 300.0].iloc[0] == "guard"
