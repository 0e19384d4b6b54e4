#!/usr/bin/env bash
# Offline install of a SPLASH boat bundle (made by `splash mission package`); needs no network.
#   ./install.sh [--python PYTHON] [--venv DIR] [--keep-pip] [--no-preflight]
# 1. checks every file against manifest.json (with this Python, before anything is installed);
# 2. makes a venv (default: ./venv) and installs our wheel and the core wheels from ./wheels only,
#    with the bundled pip run from its wheel and not installed (--keep-pip installs it too);
# 3. checks the bundle and the installed packages again (`splash mission verify`);
# 4. runs `splash mission preflight` on the rendered mission (it fails until the boat's MOOS runs).
# Exit status: 0 installed and verified, 1 refused (a file named on stderr), 2 usage.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
PY=python3
VENV="$HERE/venv"
PREFLIGHT=1
KEEP_PIP=0
while [ $# -gt 0 ]; do
  case "$1" in
    --python) PY="$2"; shift 2 ;;
    --venv) VENV="$2"; shift 2 ;;
    --no-preflight) PREFLIGHT=0; shift ;;
    --keep-pip) KEEP_PIP=1; shift ;;
    -h|--help) sed -n '2,10p' "$0"; exit 0 ;;
    *) echo "install.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
  esac
done
command -v "$PY" >/dev/null 2>&1 || { echo "install.sh: no $PY on PATH (give one with --python)" >&2; exit 2; }

refuse() { echo "REFUSED: $*" >&2; echo "install.sh: refused, nothing installed" >&2; exit 1; }
echo "== checking the bundle against manifest.json"
status=0; "$PY" "$HERE/verify.py" "$HERE" --python-check || status=$?
[ "$status" = 0 ] || [ "$status" = 3 ] || refuse "verify.py: does not run (damaged? exit status $status)"
[ "$status" = 0 ] || refuse "the files above differ from manifest.json"
# verify.py checked itself; make sure a damaged one did not wave everything through
if command -v sha256sum >/dev/null 2>&1; then
  want="$(sed -n '/^  "verify.py": {/,/}/s/.*"sha256": "\([0-9a-f]*\)".*/\1/p' "$HERE/manifest.json")"
  [ "$(sha256sum < "$HERE/verify.py" | cut -d' ' -f1)" = "$want" ] || refuse "verify.py: SHA-256 differs from manifest.json"
fi

# nothing but this folder: no index, no find-links or pip configuration of the machine
for var in $(env | sed -n 's/^\(PIP_[A-Za-z_]*\)=.*/\1/p'); do unset "$var"; done
export PIP_CONFIG_FILE=/dev/null PIP_NO_INDEX=1 PIP_DISABLE_PIP_VERSION_CHECK=1 PIP_NO_CACHE_DIR=1

echo "== making $VENV"
"$PY" -m venv --clear --without-pip "$VENV"

echo "== installing from $HERE/wheels (offline)"
# pip runs from its bundled wheel (Debian's python3 may lack ensurepip) and stays out of the venv
PIPWHEEL="$(ls "$HERE"/wheels/pip-*.whl | head -n 1)"
OURS="$(ls "$HERE"/wheels/splash_moos-*.whl | head -n 1)"
[ "$KEEP_PIP" = 0 ] || PIPWHEEL_ARG="$PIPWHEEL"
"$VENV/bin/python" "$PIPWHEEL/pip" install -q --root-user-action=ignore --no-index --find-links "$HERE/wheels" "$OURS" ${PIPWHEEL_ARG:-}

echo "== verifying the install"
"$VENV/bin/splash" mission verify "$HERE" --venv "$VENV"
MISSION="$(ls "$HERE"/mission/targ_*.moos | grep -v shoreside | head -n 1)"
printf 'export PATH="%s/bin:$PATH"\n' "$VENV" > "$HERE/env.sh"
echo "installed: source $HERE/env.sh; then: cd $HERE/mission && pAntler $(basename "$MISSION")"

if [ "$PREFLIGHT" = 1 ]; then
  echo "== splash mission preflight $(basename "$MISSION")"
  if (cd "$HERE/mission" && "$VENV/bin/splash" mission preflight "$(basename "$MISSION")" --wait 1); then
    echo "preflight: all checks passed"
  else
    echo "preflight: some checks failed (expected until the boat's MOOS community runs: start it, then" \
         "run \`splash mission preflight $(basename "$MISSION")\` again)"
  fi
fi
