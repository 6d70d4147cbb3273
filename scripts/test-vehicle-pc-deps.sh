#!/usr/bin/env bash
# The vehicle PC's libraries: run the suite's library tests on Ubuntu 24.04's numpy, scipy,
# pandas and matplotlib (the versions apt ROS 2 Jazzy is built against), plus the pinned pip
# packages of requirements/vehicle-pc.txt.
#
#   bash scripts/test-vehicle-pc-deps.sh [pytest args]
#
# It builds a second environment, .venv-vehicle-pc (idempotent: a stamp of its inputs; the first
# run builds matplotlib 3.6.3 from its sdist, 3-5 minutes), and runs there, without ROS (rclpy
# and the message wheels of the main venv are built against numpy 2), the tests of
# motion_sickness, road2track_core, mpc_planner_node, road2track_report and the CAN bridge's core
# (mapping, decoder, codec, plan hash, real cars, transport). Tests marked `ros` are deselected.
# The message definitions (.msg text) come from the main workspace (scripts/setup.sh builds it).
# It never touches /opt/python (scripts/setup.sh manages that for the main venv) nor .venv.
#
# matplotlib: Ubuntu 24.04 ships 3.6.3, which has no Python 3.12 wheel on PyPI; the script builds
# its sdist against the system FreeType and Qhull (apt: pkg-config libfreetype-dev libqhull-dev,
# installed here when run as root and missing). If that build fails it says so and falls back to
# 3.8.0, the oldest matplotlib with a Python 3.12 wheel. Set ROAD2TRACK_VPC_MATPLOTLIB=3.8.0 to
# choose the fallback directly.
#
# Exit status: pytest's (0 when every selected test passed); 1 when the environment cannot be
# built.
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)
VENV=${ROAD2TRACK_VPC_VENV:-$ROOT/.venv-vehicle-pc}
# Ubuntu 24.04 (noble) versions: python3-numpy 1:1.26.4, python3-scipy 1.11.4, python3-pandas
# 2.1.4, python3-matplotlib 3.6.3, python3-yaml 6.0.1, and matplotlib's and pandas' own
# python3-pyparsing 3.1.1, python3-dateutil 2.8.2, python3-pil 10.2.0; the test areas'
# python3-shapely 2.0.3 and python3-pyproj 3.6.1.
NOBLE=(numpy==1.26.4 scipy==1.11.4 pandas==2.1.4 pyyaml==6.0.1 pyparsing==3.1.1
       python-dateutil==2.8.2 pillow==10.2.0 shapely==2.0.3 pyproj==3.6.1)
MPL=${ROAD2TRACK_VPC_MATPLOTLIB:-3.6.3}
TESTS=(src/motion_sickness/test src/road2track_core/test src/mpc_planner_node/test
       src/road2track_report/test
       src/can_bridge_node/test/test_mapping.py src/can_bridge_node/test/test_decoder.py
       src/can_bridge_node/test/test_codec.py src/can_bridge_node/test/test_codec_fast.py
       src/can_bridge_node/test/test_plan_hash.py src/can_bridge_node/test/test_real_cars.py
       src/can_bridge_node/test/test_transport.py)
# Left out: they need what this environment does not have (rclpy's generated message classes,
# the road2track entry point of the main venv).
DESELECT=(src/road2track_core/test/test_plan.py::test_plan_point_fields_are_the_message_fields
  src/road2track_core/test/test_vocabulary.py::test_abort_sources_are_the_abort_message_constants
  src/road2track_core/test/test_vocabulary.py::test_misc_sources_are_the_rating_message_constants
  src/road2track_core/test/test_vocabulary.py::test_axes_are_the_msdv_axes_and_each_has_its_vehicle_state_field
  src/can_bridge_node/test/test_transport.py::test_road2track_can_serve_serves_until_terminated)
PKGS=(motion_sickness road2track_core road2track_ros mpc_planner_node road2track_report
      can_bridge_node recorder_node)

say() { printf '[vehicle-pc] %s\n' "$*" >&2; }
die() { printf '[vehicle-pc] ERROR: %s\n' "$*" >&2; exit 1; }

pick_python() {
  local c
  for c in "${ROAD2TRACK_PYTHON:-}" "$HOME"/.pyenv/versions/3.12*/bin/python3.12 \
           /usr/bin/python3.12 python3.12; do
    [ -n "$c" ] || continue
    "$c" -c 'import sys; assert sys.version_info[:2] == (3, 12)' > /dev/null 2>&1 \
      && { command -v "$c"; return 0; }
  done
  return 1
}

need_build_libs() {
  local need=()
  command -v pkg-config > /dev/null || need+=(pkg-config)
  pkg-config --exists freetype2 2> /dev/null || need+=(libfreetype-dev)
  [ -f /usr/include/libqhull_r/libqhull_r.h ] || need+=(libqhull-dev)
  command -v g++ > /dev/null || need+=(g++)
  if [ ${#need[@]} -gt 0 ] && [ "$(id -u)" = 0 ] && command -v apt-get > /dev/null; then
    say "apt-get install ${need[*]} (to build matplotlib $MPL)"
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${need[@]}" \
      > /dev/null 2>&1 || { apt-get update -qq > /dev/null 2>&1 && \
      DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
      "${need[@]}" > /dev/null 2>&1; } || say "could not install ${need[*]}"
  fi
}

pip_run() {   # pip_run ARGS...: pip install -q ARGS with the noble constraints; 0 on success
  local log=$VENV/pip.log rc
  set +e
  PIP_CONSTRAINT=$VENV/constraints-noble.txt MPLSETUPCFG=$VENV/mplsetup.cfg \
    "$VENV/bin/python" -m pip install -q "$@" > "$log" 2>&1
  rc=$?
  set -e
  grep -v -e 'is ignored' -e '^ *$' "$log" | tail -n 40 >&2 || true
  return "$rc"
}

install_matplotlib() {   # install_matplotlib VERSION: with Ubuntu's numpy (the build too)
  local binary=()
  # PIP_CONSTRAINT holds inside pip's build environments too: matplotlib builds against 1.26.4.
  printf '%s\n' "${NOBLE[@]}" "matplotlib==$1" > "$VENV/constraints-noble.txt"
  [ "$1" = 3.6.3 ] && binary=(--no-binary matplotlib)
  pip_run "${binary[@]}" "${NOBLE[@]}" "matplotlib==$1"
}

build_env() {
  local py
  py=$(pick_python) || die "no Python 3.12 found (Ubuntu 24.04's Python); set ROAD2TRACK_PYTHON"
  rm -rf "$VENV"
  say "creating $VENV with $py"
  "$py" -m venv "$VENV"
  printf '[libs]\nsystem_freetype = true\nsystem_qhull = true\n' > "$VENV/mplsetup.cfg"
  if [ "$MPL" = 3.6.3 ]; then
    need_build_libs
    say "installing numpy 1.26.4, scipy 1.11.4, pandas 2.1.4 and matplotlib 3.6.3 (its sdist:" \
        "no Python 3.12 wheel exists; a few minutes the first time)"
    if ! install_matplotlib 3.6.3; then
      MPL=3.8.0
      say "WARNING: matplotlib 3.6.3 did not build here; falling back to $MPL, the oldest" \
          "matplotlib with a Python 3.12 wheel"
    fi
  fi
  [ "$MPL" = 3.6.3 ] || install_matplotlib "$MPL" \
    || die "pip could not install matplotlib $MPL with Ubuntu's numpy (output above)"
  say "installing requirements/vehicle-pc.txt and pytest"
  pip_run -r "$ROOT/requirements/vehicle-pc.txt" pytest==9.2.0 pytest-timeout==2.4.0 \
    || die "pip could not install requirements/vehicle-pc.txt next to Ubuntu's libraries"
}

inputs=$(cat "$ROOT/requirements/vehicle-pc.txt" "${BASH_SOURCE[0]}"; echo "$MPL")
stamp=$(printf '%s' "$inputs" | sha256sum | cut -d' ' -f1)
if [ -n "${ROAD2TRACK_FORCE:-}" ] || [ "$(cat "$VENV/.stamp" 2> /dev/null)" != "$stamp" ]; then
  start=$SECONDS
  build_env
  echo "$stamp" > "$VENV/.stamp"
  say "environment built in $((SECONDS - start)) s"
fi

pypath=$ROOT/src/road2track
for p in "${PKGS[@]}"; do pypath=$pypath:$ROOT/src/$p; done
say "versions tested:"
PYTHONPATH=$pypath "$VENV/bin/python" - << 'EOF' >&2
import importlib.metadata as md
import sys

print(f'[vehicle-pc]   python {sys.version.split()[0]}')
for name in ('numpy', 'scipy', 'pandas', 'matplotlib', 'PyYAML', 'pyparsing', 'python-dateutil',
             'pillow', 'shapely', 'pyproj', 'casadi', 'python-can',
             'cantools', 'mcap', 'mcap-ros2-support', 'rosbags', 'statsmodels', 'pingouin'):
    try:
        print(f'[vehicle-pc]   {name} {md.version(name)}')
    except md.PackageNotFoundError:
        print(f'[vehicle-pc]   {name} NOT INSTALLED')
EOF
mpl=$("$VENV/bin/python" -c 'import matplotlib; print(matplotlib.__version__)')
[ "$mpl" = 3.6.3 ] || say "NOTE: matplotlib $mpl, not Ubuntu 24.04's 3.6.3 (no Python 3.12 wheel; its sdist did not build here)"

# The message definitions (.msg text only; nothing compiled) that the MCAP writer embeds come
# from the main venv's colcon install: road2track_interfaces' and the ROS wheels' share folders.
if [ ! -f "$ROOT/ros2_ws/install/share/road2track_interfaces/msg/VehicleState.msg" ]; then
  say "the main workspace is not built; running scripts/setup.sh for its message definitions"
  bash "$ROOT/scripts/setup.sh" || die "scripts/setup.sh failed"
fi
cd "$ROOT"
set +e
env -u ROS_DISTRO AMENT_PREFIX_PATH="$ROOT/ros2_ws/install:$ROOT/.venv" PYTHONPATH="$pypath" \
  MPLBACKEND=Agg \
  "$VENV/bin/python" -m pytest -q -p no:cacheprovider -m 'not ros' \
  "${DESELECT[@]/#/--deselect=}" "${TESTS[@]}" "$@"
rc=$?
set -e
say "numpy 1.26.4, scipy 1.11.4, pandas 2.1.4, matplotlib $mpl: pytest exit $rc"
exit "$rc"
