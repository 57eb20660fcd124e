#!/usr/bin/env bash
# The project's test command (README, .ci/run): sets up what is missing, then
# runs the bpy-free lib_shading tests and the Blender tests on each Blender.
# Usage: tools/test.sh [4.5] [5.3]   (default: both)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
versions=("$@")
[ ${#versions[@]} -gt 0 ] || versions=(4.5 5.3)
tools/setup.sh "${versions[@]}"
status=0
for ver in "${versions[@]}"; do
  py=".venv/blender-$ver/bin/python"
  echo "=== lib_shading tests (no bpy) on $( "$py" -c 'import sys, numpy; print("Python", sys.version.split()[0], "NumPy", numpy.__version__)')"
  "$py" -m pytest lib_shading/tests -q -p no:cacheprovider || status=1
  echo "=== Blender tests on bpy $ver"
  "$py" -m pytest blender_tests -q -p no:cacheprovider || status=1
done
exit $status
