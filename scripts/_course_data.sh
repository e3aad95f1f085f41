# Sourced by scripts/demo, dcc-check and dcc-crowd after _setup.sh: point WARPANIM_CSE169_DATA at
# the course files in ../shared/data/cse169 beside the repository (the team's checkout) unless it
# is set already. The package never looks outside itself; a user's clone has no ../shared.
if [ -z "${WARPANIM_CSE169_DATA:-}" ] && [ -f "$ROOT/../shared/data/cse169/wasp.skel" ]; then
  WARPANIM_CSE169_DATA="$(cd "$ROOT/../shared/data/cse169" && pwd)"
  export WARPANIM_CSE169_DATA
fi
