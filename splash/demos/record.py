"""`splash demos record`: the paper's keyboard tool for options-level demonstrations (pygame).

A window shows the game live. Each blue agent has its own row of keys, one per option in `OPTIONS`
order (agent 0: 1-7, agent 1: q-u, agent 2: a-j); an agent follows its option until another of its
keys is pressed (it starts on no-op). Red runs a heuristic. Space pauses, Escape quits. Every
finished game is saved as a demonstration (``human_000.npz``, ...); a game cut short by quitting is
not. ``script`` feeds key presses as real pygame events at given steps, which is how the tool is
tested headless (SDL_VIDEODRIVER=dummy).
"""
import os
from typing import Iterable, List, Optional, Sequence, Tuple

import numpy as np

from splash.ctf.actions import action_map, joint_actions
from splash.ctf.config import CTFConfig
from splash.ctf.game import CTFGame
from splash.ctf.match import team_policies
from splash.options.geometry import OPTION_INDEX, OPTIONS, commands_to_actions
from splash.options.policy import OptionLevelPolicy
from splash.trajectory import Trajectory, TrajectoryRecorder, save_trajectories, state_snapshot

AGENT_KEYS = ("1234567", "qwertyu", "asdfghj")
PAUSE_KEY, QUIT_KEY = "space", "escape"
HUMAN = "human at the keyboard (splash demos record)"
_SCALE = 6          # pixels per metre
_MARGIN = 20
_BLUE, _RED = (40, 90, 200), (200, 50, 50)


class HeldKeys:
    """Chooser: the option each agent's last key selected (no-op until a key is pressed)."""

    def __init__(self) -> None:
        self.option = OPTION_INDEX["noop"]

    def __call__(self, raw_obs: np.ndarray, norm_obs: np.ndarray) -> np.ndarray:
        return np.full(len(raw_obs), self.option, dtype=np.intp)


class KeyboardSession:
    """One game at a time: blue by held option keys, red by ``opponent`` specs; records blue."""

    def __init__(self, cfg: CTFConfig, opponent: Sequence[str], seed: int):
        if cfg.team_size > len(AGENT_KEYS):
            raise ValueError(f"the keyboard has key rows for {len(AGENT_KEYS)} agents, not {cfg.team_size}")
        self.cfg, self.opponent, self.seed = cfg, list(opponent), seed
        self.game = CTFGame(cfg, n_games=1, seed=seed)
        self.keys = [HeldKeys() for _ in range(cfg.team_size)]
        self.blue = [OptionLevelPolicy(k, cfg, 1, i) for i, k in enumerate(self.keys)]
        self.red = team_policies(cfg, 1, self.opponent, 1, seed)
        self.table = action_map(cfg)
        self.paused = False
        self._start()

    def _start(self) -> None:
        self.recorder = TrajectoryRecorder(self.cfg, 0, [state_snapshot(self.game, 0)])
        for k in self.keys:
            k.option = OPTION_INDEX["noop"]

    def press(self, key: str) -> bool:
        """Apply one key (pygame key name); False when it asks to quit."""
        if key == QUIT_KEY:
            return False
        if key == PAUSE_KEY:
            self.paused = not self.paused
        for agent, row in enumerate(AGENT_KEYS[:self.cfg.team_size]):
            if len(key) == 1 and key in row:
                self.keys[agent].option = row.index(key)
        return True

    def step(self) -> Optional[Trajectory]:
        """One simulator step (none while paused); the finished game's trajectory when it ends."""
        if self.paused or self.game.done.all():
            return None
        raw = self.game.observe(normalized=False)
        policies = self.blue + self.red
        outputs = [p.act(raw[:, i]) for i, p in enumerate(policies)]
        n = self.cfg.team_size
        self.recorder.record(raw, np.stack([p.last_option for p in self.blue], axis=1),
                             np.stack([commands_to_actions(self.cfg, o[:, 0], o[:, 1]) for o in outputs[:n]], 1))
        self.game.step(joint_actions(self.table, outputs))
        if not self.game.done[0]:
            return None
        traj = self.recorder.finish(self.game, seed=self.seed, source="demo", demonstrator=HUMAN,
                                    blue=[f"keyboard:{i}" for i in range(n)], red=self.opponent,
                                    opponent=",".join(self.opponent))[0]
        self.game.reset()
        for p in self.red:
            p.reset()
        self._start()
        return traj


def draw(screen: "object", session: KeyboardSession, font: "object") -> None:
    """Field, flags, agents (tagged ringed green, carriers starred), score, time, each blue agent's
    option and its keys."""
    import pygame

    cfg, game = session.cfg, session.game
    w, h = cfg.world_size
    screen.fill((245, 245, 245))
    to_px = lambda x, y: (int(_MARGIN + x * _SCALE), int(_MARGIN + (h - y) * _SCALE))   # noqa: E731
    half = int(w / 2 * _SCALE)
    pygame.draw.rect(screen, (255, 228, 228), (_MARGIN, _MARGIN, half, int(h * _SCALE)))
    pygame.draw.rect(screen, (228, 236, 255), (_MARGIN + half, _MARGIN, half, int(h * _SCALE)))
    pygame.draw.rect(screen, (0, 0, 0), (_MARGIN, _MARGIN, int(w * _SCALE), int(h * _SCALE)), 2)
    for team, colour in ((0, _BLUE), (1, _RED)):
        fx, fy = game.flag_pos[0, team]
        pygame.draw.circle(screen, colour, to_px(fx, fy), 6)
        hx, hy = cfg.flag_home[team]
        pygame.draw.circle(screen, (0, 0, 0), to_px(hx, hy), int(cfg.catch_radius * _SCALE), 1)
    for a in range(cfg.n_agents):
        colour = _BLUE if cfg.team_of[a] == 0 else _RED
        centre = to_px(*game.pos[0, a])
        pygame.draw.circle(screen, colour, centre, int(cfg.agent_radius * _SCALE))
        rad = np.radians(game.heading[0, a])
        tip = (centre[0] + int(14 * np.sin(rad)), centre[1] - int(14 * np.cos(rad)))
        pygame.draw.line(screen, (0, 0, 0), centre, tip, 2)
        if game.tagged[0, a]:
            pygame.draw.circle(screen, (40, 180, 40), centre, int(cfg.agent_radius * _SCALE) + 4, 3)
        if game.has_flag[0, a]:
            pygame.draw.circle(screen, (255, 200, 0), centre, 4)
    y = int(h * _SCALE) + 2 * _MARGIN
    status = (f"t = {game.time[0]:6.1f} s   blue {game.captures[0, 0]} : {game.captures[0, 1]} red"
              f"{'   PAUSED (space)' if session.paused else ''}   Esc quits")
    screen.blit(font.render(status, True, (0, 0, 0)), (_MARGIN, y))
    for agent, keys in enumerate(session.keys):
        row = AGENT_KEYS[agent]
        text = (f"blue {agent}: {OPTIONS[keys.option].upper():<8} keys "
                + " ".join(f"{k}={name}" for k, name in zip(row, OPTIONS)))
        screen.blit(font.render(text, True, _BLUE), (_MARGIN, y + 22 * (agent + 1)))
    pygame.display.flip()


def run_recorder(cfg: CTFConfig, opponent: Sequence[str], seed: int, out_dir: str, n_games: int = 1,
                 fps: float = 10.0, script: Iterable[Tuple[int, str]] = ()) -> List[str]:
    """Play until ``n_games`` games are finished or Escape; returns the files written.

    ``fps`` simulator steps per second of wall time (10 = real time; 0 = as fast as possible).
    ``script``: (frame, key name) pairs posted as KEYDOWN events when that frame (loop turn, one
    simulator step unless paused) is reached.
    """
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    import pygame

    os.makedirs(out_dir, exist_ok=True)
    session = KeyboardSession(cfg, opponent, seed)
    pending = sorted(script)
    written: List[str] = []
    steps = 0
    pygame.display.init()   # display and font only: no audio device is needed (or opened)
    pygame.font.init()
    try:
        w, h = cfg.world_size
        screen = pygame.display.set_mode((int(w * _SCALE) + 2 * _MARGIN,
                                          int(h * _SCALE) + 3 * _MARGIN + 22 * (cfg.team_size + 1)))
        pygame.display.set_caption("SPLASH options-level demonstrations")
        font = pygame.font.Font(None, 22)
        clock = pygame.time.Clock()
        running = True
        while running and len(written) < n_games:
            while pending and pending[0][0] <= steps:
                key = pending.pop(0)[1]
                pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=pygame.key.key_code(key)))
            for event in pygame.event.get():
                if event.type == pygame.QUIT:
                    running = False
                elif event.type == pygame.KEYDOWN:
                    running = session.press(pygame.key.name(event.key)) and running
            if not running:
                break
            finished = session.step()
            steps += 1
            if finished is not None:
                path = os.path.join(out_dir, f"human_{_next_index(out_dir):03d}.npz")
                save_trajectories(path, [finished])
                written.append(path)
            draw(screen, session, font)
            if fps > 0:
                clock.tick(fps)
    finally:
        pygame.quit()
    return written


def _next_index(out_dir: str) -> int:
    """One more than the highest human_NNN.npz already in ``out_dir`` (never overwrites one)."""
    taken = [name[6:-4] for name in os.listdir(out_dir) if name.startswith("human_") and name.endswith(".npz")]
    return max([int(t) for t in taken if t.isdigit()], default=-1) + 1
