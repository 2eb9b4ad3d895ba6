#!/usr/bin/env bash
# Recompile environment.lock from requirements.in, for CPython 3.11 on Linux x86_64.
# Needs pip-tools (pip install pip-tools) and the machine's local torch wheel.
set -euo pipefail
cd "$(dirname "$0")/.."
pip-compile --generate-hashes --allow-unsafe --no-emit-index-url --no-emit-find-links \
    --strip-extras --output-file=environment.lock requirements.in
# pip resolves torch to the local CPU build, 2.13.0+cpu.  Pin the public version
# number (== ignores the local label) and keep that wheel's hash, so that pip
# takes the CPU wheel and never a multi-GB CUDA build.
sed -i 's/^torch==2\.13\.0+cpu \\/torch==2.13.0 \\/' environment.lock
