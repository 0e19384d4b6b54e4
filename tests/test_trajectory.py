"""The one trajectory type and its file: round trip, downsampling, and clear errors on bad files."""
import json
import zipfile

import numpy as np
import pytest

from splash.ctf import CTFConfig, CTFGame
from splash.ctf.observation import normalize
from splash.trajectory import (META_KEYS, Trajectory, load_trajectories, outcome_of, save_trajectories,
                               state_snapshot)


def _traj(cfg, steps=5, seed=0, team=0, source="demo"):
    game = CTFGame(cfg, n_games=1, seed=seed)
    start = state_snapshot(game, 0)
    raws, times = [], []
    for _ in range(steps):
        raws.append(game.observe(normalized=False)[0, team * cfg.team_size:(team + 1) * cfg.team_size])
        times.append(game.time[0])
        game.step(np.full((1, cfg.n_agents), 4))
    rng = np.random.default_rng(seed)
    option = rng.integers(-1, 7, (steps, cfg.team_size))
    action = rng.choice([16, 4, 1, 7], (steps, cfg.team_size))
    return Trajectory.build(cfg, np.stack(raws), option, action, np.array(times), seed=seed, team=team,
                            agents=list(range(cfg.team_size)), initial_state=start,
                            captures={"blue": 1, "red": 0}, source=source, eps=0.5,
                            **outcome_of((1, 0), team))


def test_round_trip_keeps_every_field(tmp_path):
    cfg = CTFConfig(max_time=720.0, max_score=2)
    trajs = [_traj(cfg, 5, 0), _traj(cfg, 3, 1, team=1, source="rollout")]
    path = str(tmp_path / "sub" / "t.npz")
    save_trajectories(path, trajs)
    back = load_trajectories(path)
    assert len(back) == 2
    for a, b in zip(trajs, back):
        np.testing.assert_array_equal(a.raw_obs, b.raw_obs)
        np.testing.assert_array_equal(a.obs, b.obs)
        np.testing.assert_array_equal(a.option, b.option)
        np.testing.assert_array_equal(a.action, b.action)
        np.testing.assert_array_equal(a.time, b.time)
        assert a.meta == b.meta
        assert b.config() == cfg
    assert back[0].psi == 1 and back[0].eta == 1 and back[1].psi == -1 and back[1].eta == -1
    assert back[0].obs.dtype == np.float32 and back[0].agent(1).shape == (5, cfg.obs_dim)
    np.testing.assert_allclose(back[0].obs, normalize(cfg, back[0].raw_obs.astype(float)), atol=1e-6)


def test_downsample_keeps_every_nth_row_from_the_first():
    cfg = CTFConfig()
    t = _traj(cfg, 9)
    d = t.downsample(4)
    assert len(d) == 3 and d.meta["downsample"] == 4
    np.testing.assert_array_equal(d.raw_obs, t.raw_obs[[0, 4, 8]])
    np.testing.assert_array_equal(d.time, t.time[[0, 4, 8]])
    assert len(t.downsample(1)) == 9
    with pytest.raises(ValueError, match="every"):
        t.downsample(0)


def test_normalized_for_puts_a_game_on_another_configuration_s_scale():
    """A 2-capture demonstration scored by a reward trained on 10-capture rollouts: a team score of 1
    is the middle of [0, 2] for the demonstration but -0.8 on the rollouts' [0, 10]."""
    from splash.ctf.observation import obs_index
    from splash.reward.experiment import demo_bank

    demo_cfg, roll_cfg = CTFConfig(max_time=720.0, max_score=2), CTFConfig(max_time=750.0, max_score=10)
    t = _traj(demo_cfg, 4)
    col = obs_index(demo_cfg.team_size)["team_score"]
    raw = t.raw_obs.copy()
    raw[:, :, col] = 1.0
    t = Trajectory.build(demo_cfg, raw, t.option, t.action, t.time, **{k: v for k, v in t.meta.items() if k != "config"})
    assert np.allclose(t.obs[:, :, col], 0.0)
    again = t.normalized_for(roll_cfg)
    assert np.allclose(again.obs[:, :, col], -0.8)
    np.testing.assert_array_equal(again.raw_obs, t.raw_obs)
    assert again.meta == t.meta
    bank = demo_bank([t], roll_cfg)
    assert np.allclose(bank.states[:, col], -0.8)


def test_outcome_of_a_team():
    assert outcome_of((2, 1), 0) == {"psi": 1, "eta": 1}
    assert outcome_of((2, 1), 1) == {"psi": -1, "eta": -1}
    assert outcome_of((0, 0), 0) == {"psi": 0, "eta": 0}


def test_bad_construction_names_the_field():
    cfg = CTFConfig()
    t = _traj(cfg, 3)
    with pytest.raises(ValueError, match="'option'"):
        Trajectory(t.obs, t.raw_obs, t.option[:2], t.action, t.time, t.meta)
    with pytest.raises(ValueError, match="missing key"):
        Trajectory(t.obs, t.raw_obs, t.option, t.action, t.time, {"seed": 0})
    with pytest.raises(ValueError, match="source"):
        Trajectory(t.obs, t.raw_obs, t.option, t.action, t.time, dict(t.meta, source="dream"))


def _rewrite(path, out, change):
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(out, "w") as dst:
        for item in src.infolist():
            data = change(item.filename, src.read(item.filename))
            if data is not None:
                dst.writestr(item, data)


def _header_bytes(header: dict) -> bytes:
    import io
    buf = io.BytesIO()
    np.save(buf, np.array(json.dumps(header)))
    return buf.getvalue()


@pytest.mark.parametrize("damage, message", [
    ("cut", "not a trajectory file"),
    ("drop_time", r"missing field\(s\) \['time'\]"),
    ("version", r"header.version.*99"),
    ("meta_key", r"trajectory 0: field 'meta' lacks key\(s\) \['psi'\]"),
    ("config", r"field 'config'"),
    ("offsets", "field 'offsets'"),
])
def test_damaged_files_raise_naming_file_and_field(tmp_path, damage, message):
    cfg = CTFConfig()
    good = str(tmp_path / "good.npz")
    save_trajectories(good, [_traj(cfg, 4)])
    bad = str(tmp_path / "bad.npz")
    header = json.loads(str(np.load(good)["header"]))
    if damage == "cut":
        with open(good, "rb") as f:
            data = f.read()
        with open(bad, "wb") as f:
            f.write(data[: len(data) // 2])
    elif damage == "drop_time":
        _rewrite(good, bad, lambda name, data: None if name == "time.npy" else data)
    else:
        if damage == "version":
            header["version"] = 99
        elif damage == "meta_key":
            del header["trajectories"][0]["psi"]
        elif damage == "config":
            header["trajectories"][0]["config"]["team_size"] = 0
        if damage == "offsets":
            off = np.array([0, 3], dtype=np.int64)
            import io
            buf = io.BytesIO()
            np.save(buf, off)
            _rewrite(good, bad, lambda name, data: buf.getvalue() if name == "offsets.npy" else data)
        else:
            _rewrite(good, bad, lambda name, data: _header_bytes(header) if name == "header.npy" else data)
    with pytest.raises(ValueError, match=message) as info:
        load_trajectories(bad)
    assert "bad.npz" in str(info.value)


def test_missing_file_and_empty_save(tmp_path):
    with pytest.raises(FileNotFoundError):
        load_trajectories(str(tmp_path / "none.npz"))
    with pytest.raises(ValueError, match="no trajectories"):
        save_trajectories(str(tmp_path / "x.npz"), [])


def test_meta_keys_are_the_interface():
    assert META_KEYS == ("config", "seed", "team", "agents", "initial_state", "captures", "psi", "eta",
                         "source")
