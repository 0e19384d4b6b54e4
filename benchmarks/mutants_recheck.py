"""Re-test the survivors of a `make mutation` run against given test files, without a new run.

mutmut resets every verdict when its test selection changes, so tests written against a run's
survivors are checked here instead: each surviving mutant of the files named is activated in a
forked child (as mutmut does, through its trampolines in mutants/) and the tests run against it.

    python benchmarks/mutants_recheck.py splash/ctf/dynamics.py -- tests/ctf/test_dynamics_values.py

prints one line per survivor (killed / survived) and a JSON summary. Mutant names (as `mutmut
results` prints them) may stand instead of a file, to re-test just those. Run after `make mutation`,
from the project root; it leaves mutants/ as it was.
"""
import json
import os
import sys
from pathlib import Path

ROOT = Path.cwd()
MUTANTS = ROOT / "mutants"


def survivors(source: str) -> list:
    """Mutants of one source file the last run left alive: survived (exit 0) or reached by none of
    its tests (33)."""
    meta = MUTANTS / f"{source}.meta"
    try:
        codes = json.loads(meta.read_text())["exit_code_by_key"]
    except (OSError, ValueError, KeyError) as exc:
        sys.exit(f"mutants_recheck: cannot read {meta}: {exc} (run `make mutation` first)")
    return sorted(k for k, v in codes.items() if v in (0, 33))


def run_one(name: str, tests: list) -> int:
    """pytest exit code of ``tests`` with mutant ``name`` active, in a forked child."""
    pid = os.fork()
    if pid == 0:
        import pytest
        from mutmut.mutation.trampoline import set_mutant_under_test
        set_mutant_under_test(name)
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        os._exit(int(pytest.main(["-x", "-q", "-p", "no:cacheprovider", "-m", "not slow", *tests])))
    return os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1])


def main(argv: list) -> int:
    if "--" not in argv or argv.index("--") == 0 or argv[-1] == "--":
        sys.exit(__doc__)
    cut = argv.index("--")
    sources, tests = argv[:cut], argv[cut + 1:]
    for t in {t.split("::")[0] for t in tests}:   # the run's copy of tests/ predates these: bring them in
        target = MUTANTS / t
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes((ROOT / t).read_bytes())
    os.chdir(MUTANTS)
    sys.path.insert(0, str(MUTANTS))
    import pytest
    # collect once here (imports the tests and what they use), so the forked children start warm
    with open(os.devnull, "w") as sink:
        saved, sys.stdout = sys.stdout, sink
        try:
            pytest.main(["--collect-only", "-q", "-p", "no:cacheprovider", *tests])
        finally:
            sys.stdout = saved
    summary = {}
    for source in sources:
        killed, alive = [], []
        for name in [source] if "__mutmut_" in source else survivors(source):
            code = run_one(name, tests)
            (killed if code == 1 else alive).append(name)
            print(f"{'killed  ' if code == 1 else 'survived'} {name}" + ("" if code in (0, 1) else f" (exit {code})"),
                  flush=True)
        summary[source] = {"survivors_before": len(killed) + len(alive), "killed_now": len(killed),
                           "still_surviving": alive}
    print(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
