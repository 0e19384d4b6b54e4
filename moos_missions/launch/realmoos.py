"""Where this machine's real MOOS-IvP is: its binaries, the BHV_RLAgent library, the environment pAntler needs.

A field team has MOOS-IvP, the Aquaticus apps and BHV_RLAgent built from source; they may be on
PATH (``source env.sh``) or in a build directory named by ``REAL_MOOS=DIR`` (``DIR/bin``,
``DIR/behaviors``). pHelmIvP loads BHV_RLAgent only from the folders in ``IVP_BEHAVIOR_DIRS`` (or its
``ivp_behavior_dirs`` setting): without it the helm cannot build the policy's behaviour, so the
launcher finds the library, renders the folder into the helm's block and sets the variable, or says
plainly what is missing.
"""
import os
import shutil
import sys
from typing import Dict, List, Mapping, NamedTuple, Optional, Sequence

RLAGENT_LIBRARY = "libBHV_RLAgent.so"
# what `splash mission launch --sim` and `splash mission game --stack real` start (pSplashAgent is ours)
VEHICLE_APPS = ("MOOSDB", "pAntler", "uProcessWatch", "pShare", "pLogger", "pHostInfo", "pNodeReporter",
                "pMarinePIDV22", "pContactMgrV20", "pHelmIvP", "uFldNodeBroker", "pDeadManPost", "pRangeEvent",
                "pNodeReportParse", "uSimMarineV22")
SHORE_APPS = ("MOOSDB", "pAntler", "pLogger", "uProcessWatch", "pShare", "pHostInfo", "uFldShoreBroker",
              "uFldNodeComms", "uFldFlagManager", "uFldTagManager", "uTimerScript", "pMissionHash")
ALL_APPS = tuple(dict.fromkeys(VEHICLE_APPS + SHORE_APPS))


class RealMOOS(NamedTuple):
    """The located stack: ``bin_dir`` (None: take PATH as it is), the folders holding BHV_RLAgent."""

    bin_dir: Optional[str]
    behavior_dirs: List[str]
    origin: str          # how it was found, for messages

    def which(self, app: str) -> Optional[str]:
        if self.bin_dir:
            path = os.path.join(self.bin_dir, app)
            return path if os.access(path, os.X_OK) else None
        return shutil.which(app)

    def missing(self, apps: Sequence[str] = ALL_APPS) -> List[str]:
        """The apps of ``apps`` this stack does not have (and the BHV_RLAgent library, if absent)."""
        gone = [a for a in apps if self.which(a) is None]
        if not self.behavior_dirs:
            gone.append(RLAGENT_LIBRARY)
        return gone

    def environment(self, base: Optional[Mapping[str, str]] = None) -> Dict[str, str]:
        """The environment pAntler runs in: the stack's bin and this Python's bin (for pSplashAgent)
        first on PATH, IVP_BEHAVIOR_DIRS naming the BHV_RLAgent folders."""
        env = dict(os.environ if base is None else base)
        first = [d for d in (self.bin_dir, os.path.dirname(os.path.abspath(sys.executable))) if d]
        env["PATH"] = os.pathsep.join(first + [env.get("PATH", "")])
        if self.behavior_dirs:
            env["IVP_BEHAVIOR_DIRS"] = ":".join(self.behavior_dirs)
        return env


def _rlagent_dirs(candidates: Sequence[str]) -> List[str]:
    return [d for d in dict.fromkeys(os.path.abspath(c) for c in candidates if c)
            if os.path.isfile(os.path.join(d, RLAGENT_LIBRARY))]


def locate(env: Optional[Mapping[str, str]] = None, behavior_dirs: Optional[str] = None) -> RealMOOS:
    """``REAL_MOOS=DIR`` if set, else PATH; BHV_RLAgent from ``behavior_dirs`` (colon-separated),
    ``IVP_BEHAVIOR_DIRS``, ``DIR/behaviors``, or a ``behaviors``/``lib`` folder beside pHelmIvP's bin."""
    env = os.environ if env is None else env
    root = env.get("REAL_MOOS", "").strip()
    bin_dir = os.path.join(os.path.abspath(root), "bin") if root else None
    candidates = (behavior_dirs or "").split(":") + env.get("IVP_BEHAVIOR_DIRS", "").split(":")
    if root:
        candidates.append(os.path.join(root, "behaviors"))
    helm = os.path.join(bin_dir, "pHelmIvP") if bin_dir else shutil.which("pHelmIvP", path=env.get("PATH"))
    if helm:
        up = os.path.dirname(os.path.dirname(os.path.realpath(helm)))
        candidates += [os.path.join(up, "behaviors"), os.path.join(up, "lib")]
    origin = "REAL_MOOS=%s" % root if root else "PATH"
    return RealMOOS(bin_dir, _rlagent_dirs(candidates), origin)


def require(real: RealMOOS, apps: Sequence[str] = ALL_APPS) -> None:
    """Raise a RuntimeError naming every missing app (and the BHV_RLAgent library) and how to fix it."""
    gone = real.missing(apps)
    if not gone:
        return
    hint = []
    if RLAGENT_LIBRARY in gone:
        hint.append("%s not found: set IVP_BEHAVIOR_DIRS (or --behavior-dirs) to the folder holding it "
                    "(pHelmIvP cannot build BHV_RLAgent without it)" % RLAGENT_LIBRARY)
    apps_gone = [a for a in gone if a != RLAGENT_LIBRARY]
    if apps_gone:
        hint.append("not found (%s): %s; install MOOS-IvP and moos-ivp-aquaticus, then `source env.sh` "
                    "or set REAL_MOOS=DIR" % (real.origin if real.bin_dir else "on PATH", ", ".join(apps_gone)))
    raise RuntimeError("; ".join(hint))
