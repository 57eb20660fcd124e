#!/usr/bin/env bash
# Creates (or refreshes) the project's environments, one venv per Blender:
#   .venv/blender-4.5  Python 3.11 + bpy 4.5 LTS
#   .venv/blender-5.3  Python 3.13 + bpy 5.3
# Each gets pytest, hypothesis, matplotlib, and a .pth line that puts
# Blender's own bundled OpenImageIO (inside the bpy package) on sys.path, as
# it is inside the Blender program.
# Usage: tools/setup.sh [4.5] [5.3]   (default: both)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
versions=("$@")
[ ${#versions[@]} -gt 0 ] || versions=(4.5 5.3)

find_python() {  # $1 = 3.11 or 3.13
  local want="$1" py=""
  for cand in "python$want" "$(pyenv which "python$want" 2>/dev/null || true)"; do
    [ -n "$cand" ] || continue
    if command -v "$cand" >/dev/null 2>&1 && "$cand" -c "import sys; assert sys.version.startswith('$want')" 2>/dev/null; then
      py="$(command -v "$cand")"; break
    fi
  done
  if [ -z "$py" ] && command -v pyenv >/dev/null 2>&1; then
    local v
    v="$(pyenv versions --bare 2>/dev/null | grep -E "^${want//./\\.}(\.|$)" | sort -V | tail -n 1 || true)"
    if [ -n "$v" ] && PYENV_VERSION="$v" "python$want" -c "" 2>/dev/null; then
      py="$(PYENV_VERSION="$v" pyenv which "python$want")"
    fi
  fi
  if [ -z "$py" ] && [ "$want" = "3.11" ] && python3 -c "import sys; assert sys.version.startswith('3.11')" 2>/dev/null; then
    py="$(command -v python3)"
  fi
  echo "$py"
}

bench_extras() {  # $1 = venv: the benchmark-only extras (not in the stamp: adding one never recreates a venv)
  local extras="$root/tools/requirements/bench.txt"
  [ -f "$extras" ] || return 0
  "$1/bin/python" -c "import embreex, trimesh, rtree" 2>/dev/null && return 0
  "$1/bin/python" -m pip install --quiet --disable-pip-version-check -r "$extras" \
    || echo "setup: the benchmark extras ($extras) did not install; bench_trace.py reports them missing" >&2
}

for ver in "${versions[@]}"; do
  case "$ver" in
    4.5) pyver=3.11 ;;
    5.3) pyver=3.13 ;;
    *) echo "setup: unknown Blender version $ver (use 4.5 or 5.3)" >&2; exit 2 ;;
  esac
  req="$root/tools/requirements/blender-$ver.txt"
  venv="$root/.venv/blender-$ver"
  stamp="$venv/.requirements.sha256"
  want_hash="$(sha256sum "$req" | cut -d' ' -f1)"
  if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want_hash" ] && [ -x "$venv/bin/python" ]; then
    echo "setup: .venv/blender-$ver is up to date"
    bench_extras "$venv"
    continue
  fi
  py="$(find_python "$pyver")"
  if [ -z "$py" ]; then
    echo "setup: Python $pyver is missing (needed for Blender $ver's bpy wheel)." >&2
    echo "setup: install it (for example 'pyenv install $pyver') and run this again." >&2
    exit 1
  fi
  echo "setup: creating .venv/blender-$ver with $py"
  rm -rf "$venv"
  "$py" -m venv "$venv"
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check --upgrade pip
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$req"
  site="$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
  bundled="$(ls -d "$site"/bpy/*/python/lib/python*/site-packages 2>/dev/null | head -n 1)"
  if [ -z "$bundled" ] || [ ! -d "$bundled/OpenImageIO" ]; then
    echo "setup: Blender's bundled OpenImageIO was not found inside the bpy package ($site/bpy)" >&2
    exit 1
  fi
  # The real path: .venv may be a link, and the line must outlive the link's folder.
  readlink -f "$bundled" > "$site/blender_bundled_modules.pth"
  "$venv/bin/python" -c "import OpenImageIO, numpy; print('setup: OpenImageIO', OpenImageIO.VERSION_STRING, 'numpy', numpy.__version__)"
  echo "$want_hash" > "$stamp"
  bench_extras "$venv"
done
