# Sourced by scripts/demo and scripts/test: create or reuse .venv and install
# warpanim (editable) with the given extras, skipping the install when
# pyproject.toml and the extras are unchanged. Sets PYOPENGL_PLATFORM.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
EXTRAS="${1:-}"
case "$EXTRAS" in
  ""|dev) ;;
  *) echo "_setup.sh: unknown extras '$EXTRAS' (callers pass \"\" or dev)" >&2; exit 1 ;;
esac

PY="${PYTHON:-python3}"
if ! "$PY" -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else 1)' 2>/dev/null; then
  echo "warpanim needs Python 3.11 or newer (tried '$PY'; set PYTHON=...)" >&2
  exit 1
fi
if [ ! -x .venv/bin/python ]; then
  echo "[setup] creating .venv"
  "$PY" -m venv .venv
fi
VPY="$ROOT/.venv/bin/python"
STAMP=".venv/.warpanim-install"
WANT="$( (cat pyproject.toml; echo "extras=$EXTRAS") | sha256sum | cut -d' ' -f1)"
if [ ! -f "$STAMP" ] || [ "$(cat "$STAMP")" != "$WANT" ] || ! "$VPY" -c 'import warpanim' 2>/dev/null; then
  echo "[setup] installing warpanim${EXTRAS:+[$EXTRAS]} into .venv"
  "$VPY" -m pip install --quiet --upgrade pip 2>&1 | grep -v '^WARNING: Location' || true
  SPEC="."; [ -n "$EXTRAS" ] && SPEC=".[$EXTRAS]"
  "$VPY" -m pip install --quiet -e "$SPEC" 2>&1 | grep -v '^WARNING: Location' || true
  "$VPY" -c 'import warpanim' || { echo "[setup] install failed" >&2; exit 1; }
  echo "$WANT" > "$STAMP"
else
  echo "[setup] .venv is up to date"
fi

# Headless OpenGL: Mesa's EGL when present, else OSMesa.
if [ -z "${PYOPENGL_PLATFORM:-}" ]; then
  if ldconfig -p 2>/dev/null | grep -q 'libEGL\.so'; then
    export PYOPENGL_PLATFORM=egl
  else
    export PYOPENGL_PLATFORM=osmesa
  fi
fi
export PATH="$ROOT/.venv/bin:$PATH"
