# Sourced by scripts/dcc-check and scripts/dcc-crowd after _setup.sh: create .venv-dcc with
# Blender as a Python module (bpy 5.0.1 needs Python 3.11 exactly and numpy<2).
PY311="${PYTHON311:-python3.11}"
command -v "$PY311" >/dev/null || PY311=python3
"$PY311" -c 'import sys; sys.exit(0 if sys.version_info[:2] == (3, 11) else 1)' || { echo "dcc: bpy 5.0.1 needs Python 3.11 exactly (set PYTHON311)" >&2; exit 1; }
if [ ! -x .venv-dcc/bin/python ] || ! .venv-dcc/bin/python -c 'import bpy' 2>/dev/null; then
  echo "[dcc] installing Blender as a Python module (bpy==5.0.1, ~374 MB) into .venv-dcc"
  "$PY311" -m venv .venv-dcc
  .venv-dcc/bin/python -m pip install --quiet "bpy==5.0.1" "numpy<2" 2>&1 | grep -v '^WARNING: Location' || true
fi
