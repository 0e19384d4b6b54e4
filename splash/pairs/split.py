"""The 80/20 training/validation split, made per bin and per game before any pair exists (splash.md §6),
so that no pair mixes the two and both agents of one game land on the same side."""
import numpy as np

from splash.pairs.bank import AgentBank


def split_games(bank: AgentBank, train_frac: float = 0.8, seed: int = 0) -> np.ndarray:
    """(K,) bool, True for training units: in each bin, round(train_frac · games) games chosen at random.

    A bin of two or more games keeps at least one validation game (with 2 games, round(0.8 · 2) would
    leave the validation split empty and every validation metric undefined)."""
    if not 0.0 < train_frac <= 1.0:
        raise ValueError(f"train_frac: {train_frac} must be in (0, 1]")
    rng = np.random.default_rng(seed)
    train = np.zeros(bank.n, dtype=bool)
    for b in sorted(set(bank.bin)):
        in_bin = bank.bin == b
        games = np.unique(bank.game[in_bin])
        n_train = int(round(train_frac * len(games)))
        if train_frac < 1.0 and len(games) >= 2:
            n_train = min(n_train, len(games) - 1)
        chosen = rng.permutation(games)[:n_train]
        train |= in_bin & np.isin(bank.game, chosen)
    return train
