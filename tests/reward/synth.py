"""Small synthetic agent banks: the better a bin, the more its states drift up in feature 0 and the
higher its score, so that a reward learned from noise ranks can be checked against a known truth."""
import numpy as np

from splash.pairs import AgentBank, bin_noise

BINS = ("0.50", "0.67", "0.83", "1.00", "noop")


def synthetic_bank(games_per_bin=10, length=12, dim=6, seed=0, bins=BINS, agents=2) -> AgentBank:
    rng = np.random.default_rng(seed)
    states, eta, psi, bin_, game, agent, lengths = [], [], [], [], [], [], []
    g = 0
    for b in bins:
        quality = 0.0 if b == "noop" else 1.0 - bin_noise(b)   # 0.5 .. 0
        for _ in range(games_per_bin):
            skill = quality + 0.15 * rng.standard_normal()
            e = int(np.round(6 * skill))
            for a in range(agents):
                t = np.arange(length)[:, None] / length
                s = 0.1 * rng.standard_normal((length, dim))
                s[:, 0] += skill * t[:, 0]
                states.append(s.astype(np.float32))
                eta.append(e)
                psi.append(np.sign(e))
                bin_.append(b)
                game.append(g)
                agent.append(a)
                lengths.append(length)
            g += 1
    offsets = np.concatenate([[0], np.cumsum(lengths)])
    return AgentBank(np.concatenate(states), offsets, np.array(eta, float), np.array(psi, float),
                     np.array(bin_, dtype=object), np.array(game), np.array(agent))
