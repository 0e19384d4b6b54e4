"""Hand-made runtime files for the RL tests: rewards whose meaning is known, an options policy."""
import numpy as np

from splash.ctf.config import CTFConfig
from splash.ctf.observation import obs_index
from splash.runtime import obs_layout, save_model

CFG = CTFConfig(max_time=30.0, max_score=2, varied_start=True)


def distance_reward(path, sign: float, cfg: CTFConfig = CFG, column: str = "own_home_distance") -> str:
    """A reward file R(s) = sign * (normalized distance to the own flag home + 1): with sign -1 it
    pays only for standing at the own flag's home spot, with +1 for being far from it."""
    w0 = np.zeros((cfg.obs_dim, 1), np.float32)
    w0[obs_index(cfg.team_size)[column], 0] = 1.0
    layers = [(w0, np.ones(1, np.float32)), (np.full((1, 1), sign, np.float32), np.zeros(1, np.float32))]
    save_model(str(path), "reward", layers, ["relu"], obs_layout(cfg), {"method": "hand-made"})
    return str(path)


def random_options_policy(path, cfg: CTFConfig = CFG, hidden=(16, 16), seed: int = 0, meta=None) -> str:
    """An options_policy runtime file (Tanh MLP, 7 logits) of random weights, options-BC's form."""
    rng = np.random.default_rng(seed)
    dims = [cfg.obs_dim, *hidden, 7]
    layers = [(rng.normal(0, 0.5, (a, b)).astype(np.float32), rng.normal(0, 0.1, b).astype(np.float32))
              for a, b in zip(dims[:-1], dims[1:])]
    save_model(str(path), "options_policy", layers, ["tanh"] * len(hidden), obs_layout(cfg),
               dict({"options": ["attack", "flank", "avoid", "retreat", "guard", "tag", "noop"]}, **(meta or {})))
    return str(path)
