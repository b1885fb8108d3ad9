"""Unprivileged uids for workers, and the cleanup of everything such a uid leaves behind.

When the grader runs as root every worker runs as a uid of its own (by default 65100 + n,
ids with no account, group ``nogroup``), reserved across grader processes with a lock file in
a root-only folder (:data:`LOCK_DIR`, opened without following links), so per-user limits
such as the process count never let one submission starve another, and whatever a uid left
can be found and removed: its processes, its files in the shared temporary folders and its
SysV IPC objects.

Example (as root; skipped here)::

    >>> with Slot() as slot:                     # doctest: +SKIP
    ...     print(slot.uid)
    65100
"""

from __future__ import annotations

import ctypes
import fcntl
import os
import pwd
import shutil
import signal
import stat
import threading
import time

from .errors import GraderError

UID_BASE = 65100
SLOTS = 512
NOGROUP_GID = 65534
LOCK_DIR = "/run/bard-lab-grader"
SHARED_FOLDERS = ("/tmp", "/var/tmp", "/dev/shm", "/run/lock", "/dev/mqueue")
_lock = threading.Lock()


def is_root() -> bool:
    return os.geteuid() == 0


def root_only_folder(path: str = LOCK_DIR) -> str:
    """``path`` as a folder that only root can enter (made if missing; GraderError if not so)."""
    try:
        os.mkdir(path, 0o700)
    except FileExistsError:
        pass
    except OSError as exc:
        raise GraderError(f"cannot make the grader's lock folder {path}: {exc}") from None
    info = os.lstat(path)
    if not stat.S_ISDIR(info.st_mode) or info.st_uid != 0 or info.st_mode & 0o077:
        raise GraderError(
            f"{path} must be a folder owned by root with mode 700 (it holds the grader's "
            f"locks); it is not: remove it (rm -rf {path}) and grade again")
    return path


_CLEANED: set[int] = set()  # uids cleaned at their first use by this process


class Slot:
    """An unprivileged uid reserved for one worker at a time (root only).

    ``clean``: after use, kill the uid's processes and remove its files and IPC objects. The
    sealed level needs none of it (its namespaces and tmpfs end with the worker); a uid is
    always cleaned the first time this process takes it, in case an earlier grader crashed.
    """

    def __init__(self, clean: bool = True) -> None:
        self.clean = clean
        if not is_root():
            raise GraderError("worker uid slots need root")
        base = int(os.environ.get("BARD_LAB_WORKER_UID_BASE", UID_BASE))
        folder = root_only_folder()
        dir_fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW)
        try:
            with _lock:
                for uid in range(base, base + SLOTS):
                    try:
                        pwd.getpwuid(uid)
                        continue  # a real account: never borrow it
                    except KeyError:
                        pass
                    try:
                        fd = os.open(f"slot-{uid}.lock", os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW,
                                     0o600, dir_fd=dir_fd)
                    except OSError:
                        continue  # not a plain file we can open: skip this slot
                    try:
                        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    except OSError:
                        os.close(fd)
                        continue
                    self.uid, self.gid, self._fd = uid, NOGROUP_GID, fd
                    if uid not in _CLEANED or clean:
                        clean_uid(uid)  # anything a crashed earlier run left behind
                        _CLEANED.add(uid)
                    return
        finally:
            os.close(dir_fd)
        raise GraderError(f"no free worker uid slot ({SLOTS} in use)")

    def __enter__(self) -> Slot:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()

    def release(self) -> None:
        if self._fd is not None:
            if self.clean:
                clean_uid(self.uid)
            os.close(self._fd)
            self._fd = None


def clean_uid(uid: int) -> dict[str, int]:
    """Kill every process of ``uid``, then remove its files and IPC objects; return counts."""
    if uid == 0 or uid == os.getuid():
        raise GraderError(f"refusing to clean up after uid {uid}")
    return {"processes": kill_uid(uid), "files": remove_files_of(uid),
            "ipc": remove_ipc_of(uid)}


def proc_entries() -> list[tuple[int, int, int, int]]:
    """(pid, ppid, sid, real uid) of every live process (Linux /proc; zombies left out).

    The uid comes from ``status``: a process that changed its uid is not "dumpable", so its
    /proc folder belongs to root whatever its uid.
    """
    out = []
    for name in os.listdir("/proc"):
        if not name.isdigit():
            continue
        try:
            with open(f"/proc/{name}/stat", "rb") as f:
                text = f.read().decode(errors="replace")
            with open(f"/proc/{name}/status", "rb") as f:
                status = f.read().decode(errors="replace")
        except OSError:
            continue
        rest = text.rsplit(")", 1)[-1].split()
        if rest[0] in ("Z", "X"):
            continue
        uid = -1
        for line in status.splitlines():
            if line.startswith("Uid:"):
                uid = int(line.split()[1])
                break
        out.append((int(name), int(rest[1]), int(rest[3]), uid))
    return out


def kill_uid(uid: int) -> int:
    """SIGKILL every process of ``uid`` until none is left; return how many were killed."""
    killed = 0
    for _ in range(100):
        pids = [pid for pid, _pp, _sid, u in proc_entries() if u == uid]
        if not pids:
            return killed
        for pid in pids:
            try:
                os.kill(pid, signal.SIGKILL)
                killed += 1
            except OSError:
                pass
        time.sleep(0.002)
    return killed


def remove_files_of(uid: int, folders: tuple[str, ...] = SHARED_FOLDERS) -> int:
    """Remove what ``uid`` left in the shared, world-writable folders, at any depth.

    Not only at the top: a world-writable folder below them (such as ``/tmp/.X11-unix``)
    would otherwise keep a file from one worker to the next. Links are never followed.
    """
    removed = 0
    for folder in folders:
        for top, dirs, files in os.walk(folder, followlinks=False):
            descend = []
            for name in list(dirs) + files:
                path = os.path.join(top, name)
                try:
                    info = os.lstat(path)
                    if info.st_uid != uid:
                        if name in dirs and _writable_by_others(info):
                            descend.append(name)
                        continue
                    if stat.S_ISDIR(info.st_mode):
                        shutil.rmtree(path, ignore_errors=True)
                    else:
                        os.unlink(path)
                    removed += 1
                except (OSError, ValueError):
                    pass
            dirs[:] = descend
    return removed


def _writable_by_others(info: os.stat_result) -> bool:
    """Whether a folder not owned by a worker uid could still hold its files: only a folder
    anyone (or group nogroup) may write in. Others (a venv, a build tree) are not walked."""
    return stat.S_ISDIR(info.st_mode) and bool(
        info.st_mode & 0o002 or (info.st_gid == NOGROUP_GID and info.st_mode & 0o020))


def ipc_objects_of(uid: int) -> list[tuple[str, int]]:
    """(kind, id) of the SysV shared memory, semaphores and message queues ``uid`` owns."""
    out = []
    for kind, uid_column in (("shm", 7), ("sem", 4), ("msg", 7)):  # /proc/sysvipc headers
        try:
            with open(f"/proc/sysvipc/{kind}", encoding="ascii") as f:
                lines = f.read().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            cols = line.split()
            if len(cols) > uid_column and int(cols[uid_column]) == uid:
                out.append((kind, int(cols[1])))
    return out


def remove_ipc_of(uid: int) -> int:
    """Remove ``uid``'s SysV IPC objects (IPC_RMID); return how many."""
    objects = ipc_objects_of(uid)
    if not objects:
        return 0
    libc = ctypes.CDLL(None, use_errno=True)
    ipc_rmid = 0
    for kind, ident in objects:
        if kind == "shm":
            libc.shmctl(ident, ipc_rmid, None)
        elif kind == "sem":
            libc.semctl(ident, 0, ipc_rmid)
        else:
            libc.msgctl(ident, ipc_rmid, None)
    return len(objects)


def leftovers_of(uid: int) -> dict[str, list]:
    """What ``uid`` still has: processes, files in the shared folders, IPC objects."""
    files = []
    for folder in SHARED_FOLDERS:
        for top, dirs, names in os.walk(folder, followlinks=False):
            descend = []
            for name in dirs + names:
                path = os.path.join(top, name)
                try:
                    info = os.lstat(path)
                except OSError:
                    continue
                if info.st_uid == uid:
                    files.append(path)
                    if name in dirs:
                        descend.append(name)
                elif name in dirs and _writable_by_others(info):
                    descend.append(name)
            dirs[:] = descend
    return {"processes": [pid for pid, _p, _s, u in proc_entries() if u == uid],
            "files": files, "ipc": ipc_objects_of(uid)}
