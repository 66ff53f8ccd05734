#!/usr/bin/env bash
# Set up (or check) the project's virtualenv in .venv/ from nothing; idempotent and quick
# when already done. Usage: scripts/setup.sh   (sourced by scripts/test.sh and scripts/demo.sh)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
VENV="$ROOT/.venv"
PY="${GOAL_PYTHON:-python3}"

say() { echo "[setup] $*" >&2; }

# 1. Debian packages: open3d needs libusb-1.0. (grep reads all of ldconfig's output: with
# `grep -q` and pipefail, ldconfig's SIGPIPE made the check fail and apt run again.)
if ! ldconfig -p 2>/dev/null | grep 'libusb-1.0.so.0' >/dev/null; then
  say "installing Debian package libusb-1.0-0 (open3d needs it)"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq libusb-1.0-0 >/dev/null
fi

# 2. ROS: on a machine with ROS 2 sourced, rclpy and the messages come from the distribution.
REQS=(-r requirements.txt)
VENV_FLAGS=()
if [ -n "${ROS_DISTRO:-}" ] && "$PY" -c 'import rclpy' >/dev/null 2>&1; then
  say "using ROS 2 ${ROS_DISTRO} from the environment (no ROS wheels)"
  VENV_FLAGS=(--system-site-packages)
else
  REQS+=(-r requirements-ros.txt)
fi

STAMP="$VENV/.goal-setup-stamp"
WANT="$(cat constraints.txt requirements.txt requirements-ros.txt setup.py | sha256sum | cut -c1-16)-${#REQS[@]}"
if [ -f "$STAMP" ] && [ "$(cat "$STAMP")" = "$WANT" ] && [ -x "$VENV/bin/goal" ]; then
  exit 0
fi

if [ ! -x "$VENV/bin/python" ]; then
  "$PY" -c 'import sys; assert sys.version_info[:2] == (3, 11), "ROS 2 Jazzy wheels need Python 3.11"' \
    || { say "Python 3.11 is required (set GOAL_PYTHON)"; exit 1; }
  say "creating virtualenv $VENV"
  "$PY" -m venv "${VENV_FLAGS[@]}" "$VENV"
fi
say "installing Python packages (pinned by constraints.txt; first run takes a few minutes)"
"$VENV/bin/python" -m pip install -q --disable-pip-version-check --upgrade pip
"$VENV/bin/python" -m pip install -q --disable-pip-version-check -c constraints.txt "${REQS[@]}"
"$VENV/bin/python" -m pip install -q --disable-pip-version-check --no-deps --no-build-isolation -e .
echo "$WANT" > "$STAMP"
say "ready: $VENV"
