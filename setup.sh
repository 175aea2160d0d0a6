#!/usr/bin/env bash
# Installs what a fresh machine lacks for refshade, then the project into .venv.
#   ./setup.sh            core + validation stack + test tools (what CI and the README use)
#   REFSHADE_MINIMAL=1 ./setup.sh   core + test tools only (no OSMesa, Mitsuba, pyrender)
# Idempotent: a second run only checks.
set -euo pipefail
cd "$(dirname "$0")"

PYTHON=${PYTHON:-python3}
VENV=.venv
# OSMesa (Mesa and pyrender cross-checks), LLVM >= 16 (Mitsuba's fast backend),
# Chromium and its driver (the report's browser test), POV-Ray 3.7 (the exact-surface peer)
# libosmesa6-dev and gcc (the fixed-function C example of docs/integrate.md, built by its tests;
# gcc also links the compiled engine's ahead-of-time kernels)
SYSTEM_PACKAGES=(libosmesa6 libosmesa6-dev gcc libllvm19 chromium chromium-driver povray)

missing=()
if [ -z "${REFSHADE_MINIMAL:-}" ]; then
  for pkg in "${SYSTEM_PACKAGES[@]}"; do
    dpkg -s "$pkg" >/dev/null 2>&1 || missing+=("$pkg")
  done
fi
if [ ${#missing[@]} -gt 0 ]; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    echo "setup: installing system packages: ${missing[*]}"
    DEBIAN_FRONTEND=noninteractive apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
  else
    echo "setup: system packages missing: ${missing[*]}" >&2
    echo "setup: run 'sudo apt-get install ${missing[*]}' (Debian 12), or set REFSHADE_MINIMAL=1;" >&2
    echo "setup: the OpenGL, pyrender and browser tests skip until they are installed." >&2
  fi
fi

# three.js and Khronos's glTF validator, pinned by examples/webgl/package-lock.json, for the
# browser examples and their tests (they stay in examples/webgl/node_modules); npm ci runs
# again only when the lock file changed, in the background beside the Python set-up (it
# needs none of it: the network and the disk, where the kernels' compile needs a core)
NPM_PID=
NPM_LOG=$(mktemp)
if [ -z "${REFSHADE_MINIMAL:-}" ]; then
  WEBGL=examples/webgl
  LOCK_SUM=$(sha256sum "$WEBGL/package-lock.json" | cut -d' ' -f1)
  if [ -f "$WEBGL/node_modules/.refshade-stamp" ] \
     && [ "$(cat "$WEBGL/node_modules/.refshade-stamp")" = "$LOCK_SUM" ]; then
    :
  elif command -v npm >/dev/null; then
    ( npm ci --prefix "$WEBGL" --no-audit --no-fund --loglevel=error >/dev/null \
        && echo "$LOCK_SUM" > "$WEBGL/node_modules/.refshade-stamp" \
        && echo "setup: three.js and the glTF validator installed ($WEBGL/node_modules)" \
        || echo "setup: npm ci failed: the three.js example's and the glTF validator's tests skip" ) \
      > "$NPM_LOG" 2>&1 &
    NPM_PID=$!
  else
    echo "setup: npm is missing: the three.js example's and the glTF validator's tests skip" >&2
  fi
fi

[ -x "$VENV/bin/python" ] || "$PYTHON" -m venv "$VENV"
PIP=("$VENV/bin/python" -m pip --disable-pip-version-check -q)

# a second run checks instead of installing: the stamp holds what the last install was made
# from (pyproject.toml, this script, the Python, the extras); pip runs only when it differs
# or the project is no longer installed
STAMP="$VENV/.refshade-setup-stamp"
AHEAD_PID=
AHEAD_LOG=$(mktemp)
WANT="$( { cat pyproject.toml setup.sh; "$VENV/bin/python" -VV; echo "minimal=${REFSHADE_MINIMAL:-}"; } \
  | sha256sum | cut -d' ' -f1)"
if [ -f "$STAMP" ] && [ "$(cat "$STAMP")" = "$WANT" ] \
   && "$VENV/bin/python" -c "import importlib.metadata as m; m.version('refshade')" 2>/dev/null; then
  echo "setup: the installed packages match pyproject.toml (nothing to install)"
elif [ -z "${REFSHADE_MINIMAL:-}" ]; then
  # the core and numba first: the kernels' ahead-of-time build (below: 20 to 30 s on one
  # core) then runs beside the rest of the install, which mostly waits on the disk
  "${PIP[@]}" install -e ".[fast]"
  ( "$VENV/bin/python" -m refshade.engines.ahead > "$AHEAD_LOG" 2>&1 ) &
  AHEAD_PID=$!
  "${PIP[@]}" install -e ".[validation,reports,images,cluster,fast,test]"
  # pyrender 0.1.45 pins PyOpenGL==3.1.0, whose OSMesa binding lacks
  # OSMesaCreateContextAttribs. Its real dependencies are listed in the
  # 'validation' extra with PyOpenGL>=3.1.10; pyrender itself goes in without
  # its pin. This keeps the anchor exactly the released 0.1.45 shaders.
  "$VENV/bin/python" -c "import importlib.metadata as m; m.version('pyrender')" 2>/dev/null \
    || "${PIP[@]}" install --no-deps "pyrender==0.1.45"
else
  "${PIP[@]}" install -e ".[test]"
fi
echo "$WANT" > "$STAMP"
# the bytecode cache, as a non-editable install writes it: where PYTHONDONTWRITEBYTECODE is
# set, every cold `refshade render` would otherwise compile refshade's modules (0.1 s)
"$VENV/bin/python" -m compileall -q refshade
if [ -n "$AHEAD_PID" ]; then
  wait "$AHEAD_PID" || true
fi
cat "$AHEAD_LOG"
rm -f "$AHEAD_LOG"
if "$VENV/bin/python" -c "import numba" 2>/dev/null; then
  # the engine's kernels compiled ahead of time into an extension module beside their
  # sources (refshade/engines/ahead.py: about 20 s, once per change of the kernels), so that
  # a process starts them in a millisecond without importing numba; numba's own build
  # compiles into its cache when first asked for (REFSHADE_KERNELS=jit). Built above beside
  # the install, this only checks (the module's name holds the digest of its sources and of
  # NumPy's version: one the install changed is built again here)
  if ! "$VENV/bin/python" -m refshade.engines.ahead; then
    echo "setup: the ahead-of-time kernels did not build: numba's own build serves (about a second to start)" >&2
  fi
fi
if [ -n "$NPM_PID" ]; then
  wait "$NPM_PID" || true
fi
cat "$NPM_LOG"
rm -f "$NPM_LOG"
echo "setup: ready ($VENV)"
