"""Where the tests find the project's sample logs (real files made by real MOOS-IvP programs)."""
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[1]
LOGS = ROOT / "logs"
REAL_MOOS = LOGS / "real_moos"
REAL_CTF_GAME = LOGS / "real_ctf_game"
HERON_REFERENCE = LOGS / "moos_heron_reference"
