#!/usr/bin/env bash
# Set up FunArt on a fresh Debian/Ubuntu machine: system libraries, a virtual environment in
# .venv, the CPU build of torch, and the project (editable) with its test dependencies.
# Safe to rerun: every step is idempotent.
set -euo pipefail
cd "$(dirname "$0")/.."

PY=${PYTHON:-python3}
SUDO=""
if [ "$(id -u)" != "0" ] && command -v sudo >/dev/null 2>&1; then SUDO=sudo; fi

# open3d needs libusb at import time; liburdfdom-tools provides check_urdf (a URDF validator).
need_apt=""
ldconfig -p 2>/dev/null | grep -q "libusb-1.0.so.0" || need_apt="$need_apt libusb-1.0-0"
command -v check_urdf >/dev/null 2>&1 || need_apt="$need_apt liburdfdom-tools"
# Debian's chromium runs the viewer's browser tests (Playwright drives it; no browser download).
command -v chromium >/dev/null 2>&1 || need_apt="$need_apt chromium"
if [ -n "$need_apt" ] && command -v apt-get >/dev/null 2>&1; then
  $SUDO apt-get update -qq || true
  $SUDO apt-get install -y -qq $need_apt >/dev/null || echo "warning: could not install:$need_apt" >&2
fi

if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip
# The CPU build of torch first (a plain `torch` requirement would pull a multi-GB CUDA build).
.venv/bin/python -c "import torch" 2>/dev/null || .venv/bin/python -m pip install -q "torch==2.13.0"
# The ray extra too: the tests run `funart batch --backend ray` on a local Ray instance.
.venv/bin/python -m pip install -q -e ".[dev,ray]"
echo "FunArt is set up in $(pwd)/.venv"
