#!/usr/bin/env bash
# The unit tests on the oldest and newest Pythons the kit supports (3.10: Gradescope's Ubuntu
# 22.04 base image; 3.13), each from pyenv, each in a fresh virtual environment in a temp dir:
# the requirements (environment.txt without its editable install), the kit itself (not
# editable), then pytest without the browser and notebook tests. .ci/run calls it; it can also
# be run alone from any directory:  bash .ci/other-pythons.sh
# Exit status: 0 if every run passed; 1 if one failed; 2 if an interpreter is missing.
set -euo pipefail
cd "$(dirname "$0")/.."
repo="$PWD"
PYENV_VERSIONS="${PYENV_VERSIONS:-/root/.pyenv/versions}"
export PIP_DISABLE_PIP_VERSION_CHECK=1

# the newest installed patch release of each minor version, e.g. 3.10.13
find_python() {
    local minor="$1" found=""
    for dir in "$PYENV_VERSIONS/$minor".*/; do
        [ -x "${dir}bin/python3" ] || continue
        # keep the highest patch number (3.10.9 < 3.10.13)
        if [ -z "$found" ] || [ "$(printf '%s\n%s\n' "$found" "$dir" | sort -V | tail -n 1)" = "$dir" ]; then
            found="$dir"
        fi
    done
    [ -n "$found" ] && printf '%sbin/python3\n' "$found"
}

pythons=()
missing=()
for minor in 3.10 3.13; do
    if py="$(find_python "$minor")"; then
        pythons+=("$py")
    else
        missing+=("Python $minor (no $PYENV_VERSIONS/$minor.*/bin/python3)")
    fi
done
if [ "${#missing[@]}" -gt 0 ]; then
    for m in "${missing[@]}"; do echo "other-pythons: missing $m; install it with pyenv" >&2; done
    exit 2
fi

tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
grep -v -E '^[[:space:]]*-e[[:space:]]' environment.txt > "$tmp/requirements.txt"

status=0
summary=()
for py in "${pythons[@]}"; do
    version="$("$py" -c 'import platform; print(platform.python_version())')"
    venv="$tmp/venv-$version"
    echo "== Python $version ($py): fresh virtual environment in $venv"
    "$py" -m venv "$venv"
    "$venv/bin/python" -m pip install -q --upgrade pip
    "$venv/bin/python" -m pip install -q -r "$tmp/requirements.txt"
    # the kit, not editable: a wheel built from this checkout, as a student's pip would
    "$venv/bin/python" -m pip install -q --no-deps "$repo"
    echo "== Python $version: unit tests (no browser, no notebooks)"
    start=$(date +%s)
    # the tests run from the checkout (pytest puts it first on sys.path), and so does any
    # subprocess they start (PYTHONPATH)
    if (cd "$repo" && PYTHONPATH="$repo" "$venv/bin/python" -m pytest -q -p no:cacheprovider \
            --ignore=tests/test_browser.py --ignore=tests/test_notebooks.py); then
        summary+=("Python $version: passed in $(( $(date +%s) - start )) s")
    else
        summary+=("Python $version: FAILED after $(( $(date +%s) - start )) s")
        status=1
    fi
done
printf '%s\n' "== other Pythons" "${summary[@]}"
exit "$status"
