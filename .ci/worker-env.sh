#!/usr/bin/env bash
# Build the interpreter the grader's unprivileged worker runs student code on (run as root).
#
# The worker runs as a uid with no account, so it cannot use a venv made from an interpreter
# in root's home (mode 700). This makes a venv from Debian's /usr/bin/python3 in a folder every
# user can read, with numpy and nothing else: never the kit. Student code is graded against the
# kit's reference solutions, so they must not be importable there; the worker gets only a
# stand-in bard_lab with the helpers an exercise allows (bard_lab/grading/standin.py).
#
# Usage: bash .ci/worker-env.sh [TARGET]        (default /opt/bard-lab-worker)
# The grader finds it at /opt/bard-lab-worker/bin/python, or via BARD_LAB_WORKER_PYTHON.
set -euo pipefail
repo="$(cd "$(dirname "$0")/.." && pwd)"
target="${1:-${BARD_LAB_WORKER_ENV:-/opt/bard-lab-worker}}"
base="${BARD_LAB_WORKER_BASE_PYTHON:-/usr/bin/python3}"

if [ "$(id -u)" != 0 ]; then
    echo "worker-env.sh: run as root (it writes $target and must make it world-readable)" >&2
    exit 1
fi
if ! "$base" -c "import venv, ensurepip" 2>/dev/null; then
    echo "worker-env.sh: $base cannot make virtual environments: apt-get install python3-venv" >&2
    exit 1
fi

umask 022
rm -rf "$target"
"$base" -m venv "$target"
"$target/bin/python" -m pip install -q --disable-pip-version-check numpy
chmod -R a+rX,go-w "$target"

# Prove it: the unprivileged user can run it and import numpy, and the kit is not there.
if command -v setpriv >/dev/null 2>&1; then
    setpriv --reuid=65534 --regid=65534 --clear-groups \
        "$target/bin/python" -I -c "import numpy; print('worker env ok: numpy', numpy.__version__)"
else
    "$target/bin/python" -I -c "import numpy; print('worker env ok: numpy', numpy.__version__)"
fi
if "$target/bin/python" -I -c "import bard_lab" 2>/dev/null; then
    echo "worker-env.sh: bard_lab is importable in $target: the worker must not have the kit" >&2
    exit 1
fi
