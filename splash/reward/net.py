"""The reward network R_θ(s) (splash.md §7: 2 hidden layers of 256, ReLU, scalar output) and its
export to the numpy-only runtime file (kind "reward") that the boat and the field tools read."""
from typing import Dict, Optional

import numpy as np
import torch
from torch import nn

from splash.ctf.config import CTFConfig


class RewardNet(nn.Module):
    """MLP from one normalized observation to a scalar reward."""

    def __init__(self, obs_dim: int, hidden: int = 256, layers: int = 2) -> None:
        super().__init__()
        dims = [obs_dim] + [hidden] * layers
        mods = []
        for a, b in zip(dims[:-1], dims[1:]):
            mods += [nn.Linear(a, b), nn.ReLU()]
        mods.append(nn.Linear(dims[-1], 1))
        self.mlp = nn.Sequential(*mods)
        self.obs_dim = obs_dim

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(S, D) -> (S,) rewards."""
        return self.mlp(x).squeeze(-1)

    def linears(self):
        return [m for m in self.mlp if isinstance(m, nn.Linear)]


def make_net(obs_dim: int, seed: int) -> RewardNet:
    """A freshly initialized reward net; the seed fixes its initial weights."""
    gen_state = torch.random.get_rng_state()
    torch.manual_seed(seed)
    net = RewardNet(obs_dim)
    torch.random.set_rng_state(gen_state)
    return net


def state_rewards(net: RewardNet, states: np.ndarray, chunk: int = 65536) -> np.ndarray:
    """R_θ of every row of ``states`` (S, D), without gradients, in chunks."""
    out = np.empty(len(states), dtype=np.float64)
    with torch.no_grad():
        for s in range(0, len(states), chunk):
            out[s:s + chunk] = net(torch.from_numpy(np.ascontiguousarray(states[s:s + chunk], np.float32))).numpy()
    return out


def export_reward(net: RewardNet, path: str, cfg: CTFConfig, meta: Optional[Dict[str, object]] = None) -> str:
    """Write ``net`` as a runtime file of kind "reward"; returns its SHA-256."""
    from splash.runtime import obs_layout, save_model

    lin = net.linears()
    layers = [(m.weight.detach().numpy().T.astype(np.float32).copy(), m.bias.detach().numpy().astype(np.float32).copy())
              for m in lin]
    return save_model(path, "reward", layers, ["relu"] * (len(lin) - 1), obs_layout(cfg), dict(meta or {}))
