"""The Gradescope autograder bundle: a zip with setup.sh, run_autograder, the seed and the kit.

Layout of the zip (Gradescope unpacks it into ``/autograder/source``)::

    setup.sh          installs Python and bubblewrap; /opt/bard-lab-grader (root only) with the
                      kit, /opt/bard-lab-worker (world-readable) with numpy and no kit
    run_autograder    grades /autograder/submission into /autograder/results/results.json
    bank/bank-seed.txt the course's secret seed (made readable by root only on the machine)
    kit/              this exact version of the kit (pyproject.toml, bard_lab/), pinned
    PROVENANCE.txt    which kit went in: its version, the git commit it was built from (when
                      built from a git checkout) and whether files differed from that commit

The kit is copied from the files on disk, uncommitted edits included: when the checkout has
edits to the bundled files, PROVENANCE.txt lists them and :func:`build_bundle` warns on stderr
(it still builds the bundle).

``run_autograder`` honours ``BARD_LAB_AUTOGRADER_ROOT`` (default ``/autograder``) and
``BARD_LAB_GRADER_PYTHON`` (default ``/opt/bard-lab-grader/bin/python``), so the bundle can be
run here in tests.

Example:
    >>> path = build_bundle("/tmp/bundle-out", seed=4711)     # doctest: +SKIP
"""

from __future__ import annotations

import importlib.metadata
import shutil
import subprocess
import sys
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import bard_lab

from .errors import GraderError

ZIP_NAME = "bard-lab-autograder.zip"

SETUP_SH = """#!/usr/bin/env bash
# Gradescope runs this once, as root, when it builds the autograder image.
# Two environments: the grader's (the kit; root only) and the worker's (numpy only, no kit;
# readable by the unprivileged uids student code runs as).
set -euo pipefail
export DEBIAN_FRONTEND=noninteractive
apt-get update -q
apt-get install -y -q python3 python3-venv python3-pip bubblewrap util-linux
umask 022
python3 -m venv /opt/bard-lab-grader
/opt/bard-lab-grader/bin/python -m pip install -q /autograder/source/kit
chmod -R go-rwx /opt/bard-lab-grader
python3 -m venv /opt/bard-lab-worker
/opt/bard-lab-worker/bin/python -m pip install -q numpy
chmod -R a+rX,go-w /opt/bard-lab-worker
if /opt/bard-lab-worker/bin/python -I -c "import bard_lab" 2>/dev/null; then
    echo "setup.sh: the worker environment must not hold the kit" >&2; exit 1
fi
chmod 700 /autograder/source /autograder/source/bank
chmod 600 /autograder/source/bank/bank-seed.txt
/opt/bard-lab-grader/bin/python -c "import bard_lab; print('bard-lab', bard_lab.__version__)"
cat /autograder/source/PROVENANCE.txt
"""

RUN_AUTOGRADER = """#!/usr/bin/env bash
# Gradescope runs this for every submission. Whatever happens, results.json is written.
# Gradescope gives each submission a container of its own, where namespaces may be refused:
# the grader accepts the "separated" level there (own uid, no_new_privs, limits, seccomp).
root="${BARD_LAB_AUTOGRADER_ROOT:-/autograder}"
python="${BARD_LAB_GRADER_PYTHON:-/opt/bard-lab-grader/bin/python}"
export BARD_LAB_WORKER_PYTHON="${BARD_LAB_WORKER_PYTHON:-/opt/bard-lab-worker/bin/python}"
results="$root/results/results.json"
mkdir -p "$root/results"
chmod 700 "$root/source" "$root/results" 2>/dev/null
chmod -R go-rwx "$root/submission" 2>/dev/null
rm -f "$results"
cd "$root" || exit 0
"$python" -m bard_lab.grading grade --bank "$root/source/bank" "$root/submission" \\
    --results "$results" --time-limit "${BARD_LAB_TIME_LIMIT:-0.5}" \\
    --min-isolation "${BARD_LAB_MIN_ISOLATION:-separated}" EXERCISE_OPTIONS
if [ ! -s "$results" ]; then
    cat > "$results" <<'JSON'
{"score": 0, "execution_time": 0,
 "output": "grader error: the grader stopped before writing results; tell your instructor.",
 "tests": [{"name": "grader error", "score": 0, "max_score": 100, "status": "failed",
            "visibility": "visible",
            "output": "The grader itself failed; this is not a judgement of your work."}]}
JSON
fi
exit 0
"""


#: The files of a checkout that go into the bundle (what makes a tree "dirty" for it).
BUNDLED_PATHS = ("bard_lab", "pyproject.toml", "README.md")


@dataclass(frozen=True)
class Provenance:
    """Where a bundled kit came from: ``version``, the git ``commit`` (None when the kit is
    not a git checkout, or git is missing) and the bundled files that differ from it
    (``changed``: ``git status --porcelain`` lines, untracked files included)."""

    version: str
    commit: str | None = None
    changed: tuple[str, ...] = field(default_factory=tuple)
    note: str = ""

    @property
    def dirty(self) -> bool:
        return bool(self.changed)

    def text(self) -> str:
        """The PROVENANCE.txt file.

        Example:
            >>> print(Provenance("0.1.0", "0123abcd", (" M bard_lab/planner.py",)).text())
            bard-lab version: 0.1.0
            git commit: 0123abcd
            git tree: DIRTY: 1 bundled file(s) differ from that commit:
               M bard_lab/planner.py
            <BLANKLINE>
        """
        lines = [f"bard-lab version: {self.version}",
                 f"git commit: {self.commit or 'unknown'}" + (f" ({self.note})" if self.note
                                                              else "")]
        if self.commit is not None:
            if self.changed:
                lines.append(f"git tree: DIRTY: {len(self.changed)} bundled file(s) differ "
                             "from that commit:")
                lines += [f"  {line}" for line in self.changed]
            else:
                lines.append("git tree: clean")
        return "\n".join(lines) + "\n"


def provenance(repo: str | Path | None = None) -> Provenance:
    """The provenance of the kit in ``repo`` (default: the folder holding the installed
    ``bard_lab`` package), asked of git; without git or outside a checkout, the version only.

    Example:
        >>> import tempfile
        >>> with tempfile.TemporaryDirectory() as folder:   # not a git checkout
        ...     p = provenance(folder)
        >>> p.commit is None and p.version == bard_lab.__version__ and not p.dirty
        True
    """
    repo = Path(repo) if repo is not None else Path(bard_lab.__file__).resolve().parent.parent
    version = bard_lab.__version__
    git = shutil.which("git")
    if git is None:
        return Provenance(version, note="git is not installed")

    errors: list[str] = []

    def ask(*argv: str) -> str | None:
        try:
            # no optional locks: never take the index lock of a tree others are working in
            done = subprocess.run([git, "--no-optional-locks", "-C", str(repo), *argv],
                                  capture_output=True, text=True, timeout=30)
        except (OSError, subprocess.TimeoutExpired) as exc:
            errors.append(str(exc))
            return None
        if done.returncode != 0:
            errors.append((done.stderr.strip().splitlines() or ["git failed"])[0])
            return None
        return done.stdout

    top = ask("rev-parse", "--show-toplevel")
    if top is None and (repo / ".git").exists():  # e.g. "dubious ownership": say why
        return Provenance(version, note=f"git could not read the checkout: {errors[-1]}")
    if top is None or Path(top.strip()).resolve() != repo.resolve():
        return Provenance(version, note="the kit is not a git checkout")
    commit = ask("rev-parse", "HEAD")
    if commit is None:
        return Provenance(version, note="the checkout has no commit yet")
    status = ask("status", "--porcelain", "--untracked-files=all", "--", *BUNDLED_PATHS)
    if status is None:
        return Provenance(version, commit.strip(), note="git status failed")
    return Provenance(version, commit.strip(), tuple(x for x in status.splitlines() if x))


def _kit_files() -> list[tuple[str, bytes]]:
    """(name inside kit/, content) for the installed kit, with a pyproject that pins it."""
    package = Path(bard_lab.__file__).resolve().parent
    files = []
    for path in sorted(package.rglob("*")):
        if path.is_file() and "__pycache__" not in path.parts and path.suffix != ".pyc":
            files.append((f"bard_lab/{path.relative_to(package).as_posix()}", path.read_bytes()))
    repo = package.parent
    pyproject = repo / "pyproject.toml"
    if pyproject.is_file():
        files.append(("pyproject.toml", pyproject.read_bytes()))
        readme = repo / "README.md"
        files.append(("README.md", readme.read_bytes() if readme.is_file() else b"BARD Lab\n"))
    else:  # an installed (non-editable) kit: rebuild a minimal, pinned pyproject
        try:
            requires = importlib.metadata.requires("bard-lab") or []
        except importlib.metadata.PackageNotFoundError:
            requires = ["numpy"]
        deps = ", ".join(f'"{r}"' for r in requires if "extra ==" not in r)
        files.append(("pyproject.toml", (
            '[build-system]\nrequires = ["setuptools>=61"]\n'
            'build-backend = "setuptools.build_meta"\n\n'
            f'[project]\nname = "bard-lab"\nversion = "{bard_lab.__version__}"\n'
            f"dependencies = [{deps}]\n\n[tool.setuptools.packages.find]\n"
            'include = ["bard_lab*"]\n\n[tool.setuptools.package-data]\n'
            '"bard_lab" = ["sim/worlds/*.json", "sim/*.json", "data/*"]\n').encode()))
    files.append(("VERSION", f"{bard_lab.__version__}\n".encode()))
    return files


def _add(zf: zipfile.ZipFile, name: str, data: bytes, mode: int) -> None:
    info = zipfile.ZipInfo(name, date_time=(2000, 1, 1, 0, 0, 0))
    info.external_attr = (0o100000 | mode) << 16
    info.compress_type = zipfile.ZIP_DEFLATED
    zf.writestr(info, data)


def build_bundle(
    out_dir: str | Path, seed: int | str, exercises: tuple[str, ...] | None = None,
    assignment: str | None = None,
) -> Path:
    """Write ``out_dir/bard-lab-autograder.zip`` for ``seed``; return its path.

    ``assignment``: the assignment graded (students' files need not say it), or
    ``exercises``: exactly these. The kit goes in as it is on
    disk; ``PROVENANCE.txt`` records its version and git commit, and a warning on stderr
    lists the bundled files with uncommitted edits.

    Example:
        >>> import tempfile, zipfile
        >>> with tempfile.TemporaryDirectory() as out:
        ...     path = build_bundle(out, 4711, assignment="lesson4")
        ...     names = zipfile.ZipFile(path).namelist()
        >>> path.name, "run_autograder" in names, "PROVENANCE.txt" in names
        ('bard-lab-autograder.zip', True, True)
    """
    from . import EXERCISE_NAMES

    for name in exercises or ():
        if name not in EXERCISE_NAMES:
            raise GraderError(f"unknown exercise {name!r}: choose from {EXERCISE_NAMES}")
    options = " ".join(f"--exercise {name}" for name in exercises or ())
    if assignment is not None:
        if not assignment.isidentifier():
            raise GraderError(f"bad assignment name {assignment!r}")
        options = f"--assignment {assignment} {options}".strip()
    text = str(seed).strip()
    if not text or "\n" in text:
        raise GraderError(f"the bank seed must be one non-empty line, got {seed!r}")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / ZIP_NAME
    origin = provenance()
    if origin.dirty:
        shown = "\n".join(f"  {line}" for line in origin.changed[:10])
        more = f"\n  ... and {len(origin.changed) - 10} more" if len(origin.changed) > 10 else ""
        print(f"bard-lab bundle: warning: the kit has uncommitted edits (they go into the "
              f"bundle; PROVENANCE.txt lists them) since commit {origin.commit[:12]}:\n"
              f"{shown}{more}", file=sys.stderr)
    with zipfile.ZipFile(path, "w") as zf:
        _add(zf, "setup.sh", SETUP_SH.encode(), 0o755)
        script = RUN_AUTOGRADER.replace(" EXERCISE_OPTIONS", f" {options}" if options else "")
        _add(zf, "run_autograder", script.encode(), 0o755)
        _add(zf, "bank/bank-seed.txt", f"{text}\n".encode(), 0o600)
        _add(zf, "PROVENANCE.txt", origin.text().encode(), 0o644)
        for name, data in _kit_files():
            _add(zf, f"kit/{name}", data, 0o644)
    path.chmod(0o600)
    return path


def unpack_bundle(zip_path: str | Path, source_dir: str | Path) -> Path:
    """Unpack a bundle as Gradescope does (keeping the scripts executable)."""
    source_dir = Path(source_dir)
    with zipfile.ZipFile(zip_path) as zf:
        for info in zf.infolist():
            target = source_dir / info.filename
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(zf.read(info))
            target.chmod((info.external_attr >> 16) & 0o777 or 0o644)
    return source_dir
