#!/usr/bin/env bash
# The project's test command (README, .ci/run): sets up what is missing, then
# runs the bpy-free lib_shading tests and the Blender tests on each Blender,
# then the tests on the real Blender program (real_blender_tests/), after
# making its Debian root once (tools/debian_root.sh: needs root and the
# network). SHADING_LAB_REAL_BLENDER=0 leaves the real program out, and says so.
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
if [ "${SHADING_LAB_REAL_BLENDER:-1}" = 0 ]; then
  echo "=== the real Blender program's tests were NOT run (SHADING_LAB_REAL_BLENDER=0)"
else
  echo "=== the real Blender program (Debian unstable's blender, tools/debian_root.sh)"
  if tools/debian_root.sh; then
    py=".venv/blender-${versions[-1]}/bin/python"
    "$py" -m pytest real_blender_tests -q -p no:cacheprovider || status=1
  else
    echo "=== the real Blender program's tests could not run: no Debian root (above);" \
         "SHADING_LAB_REAL_BLENDER=0 leaves them out" >&2
    status=1
  fi
fi
exit $status
