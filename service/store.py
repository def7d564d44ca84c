"""Content-addressed store of log bytes: ``blobs/<sha[:2]>/<sha256>``.

Bytes are streamed into a temporary file inside the store (same file system), then
fsync'ed and renamed into place, and the directory is fsync'ed: a blob path exists
only for complete bytes, so a crash or a failed upload leaves at most a temporary
file, which ``clean_tmp`` removes at startup.

Every read of a blob is checked against its SHA-256 (``check_blob``): a job refuses a blob
that is missing, truncated or corrupt, naming it, rather than reading wrong bytes; an
upload of the right bytes replaces a broken blob (``TempBlob.commit(replace=True)``);
``GET /v1/logs/{id}`` says whether the bytes are there (``BlobStore.check``, which hashes a
file again only when its size, mtime or inode changed since it last matched).
"""
from __future__ import annotations

import errno
import fcntl
import hashlib
import os
import tempfile
import threading
from dataclasses import dataclass
from pathlib import Path

from antid.errors import AntidError

HASH_CHUNK = 1 << 20
DISK_FULL = (errno.ENOSPC, errno.EDQUOT)
RESTORE_HINT = "upload the same log again to restore them"


@dataclass(frozen=True)
class BlobCheck:
    """What ``check_blob`` found: ``state`` ``ok``, ``missing``, ``truncated``, ``corrupt`` or
    ``unreadable``, and ``problem``, a phrase for the client (None when ok)."""

    state: str
    problem: str | None = None


def check_blob(path: str | Path, sha256: str, size: int | None = None) -> BlobCheck:
    """Whether the file ``path`` holds the bytes of SHA-256 ``sha256`` (and ``size`` bytes).

    Parameters
    ----------
    path : str or Path
        The blob's file.
    sha256 : str
        The expected SHA-256 (hex).
    size : int or None
        The expected size in bytes (a shorter file is reported as truncated).

    Returns
    -------
    BlobCheck
        ``ok``, or what is wrong, e.g. ``its stored bytes are truncated (10 of 2000 bytes); upload ...``.
    """
    try:
        with open(path, "rb") as f:
            st = os.fstat(f.fileno())
            if size is not None and st.st_size != size:
                state = "truncated" if st.st_size < size else "corrupt"
                return BlobCheck(state, f"its stored bytes are {state} ({st.st_size} of {size} bytes); {RESTORE_HINT}")
            h = hashlib.sha256()
            while chunk := f.read(HASH_CHUNK):
                h.update(chunk)
    except FileNotFoundError:
        return BlobCheck("missing", f"its bytes are missing from the store; {RESTORE_HINT}")
    except OSError as exc:
        return BlobCheck("unreadable", f"its stored bytes cannot be read ({exc.strerror}); {RESTORE_HINT}")
    if h.hexdigest() != sha256:
        return BlobCheck("corrupt", f"its stored bytes are corrupt (SHA-256 {h.hexdigest()[:12]}..., not "
                                    f"{sha256[:12]}...); {RESTORE_HINT}")
    return BlobCheck("ok")


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


class TempBlob:
    """A blob being written: ``write`` chunks, ``digest``, then ``commit`` (after ``sync``,
    which it calls if need be) or ``discard``."""

    def __init__(self, store: "BlobStore") -> None:
        self._store = store
        fd, name = tempfile.mkstemp(dir=store.tmp_dir, suffix=".part")
        self.path = Path(name)
        self._file = os.fdopen(fd, "wb")
        self._hash = hashlib.sha256()
        self.size = 0

    def write(self, data: bytes | memoryview) -> None:
        self._file.write(data)
        self._hash.update(data)
        self.size += len(data)

    def digest(self) -> str:
        """Flush the bytes to the file (to disk: ``sync``); returns their SHA-256 (hex)."""
        self._file.flush()
        return self._hash.hexdigest()

    def sync(self) -> None:
        """Make the bytes durable (fsync) and close the file; nothing the second time."""
        if not self._file.closed:
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()

    def commit(self, replace: bool = False) -> Path:
        """Move the finished bytes to their content address (idempotent for equal bytes).

        ``replace``: put them there even if a file is there (a broken blob being restored)."""
        self.sync()
        final = self._store.path(self._hash.hexdigest())
        if final.exists() and not replace:  # the same bytes were stored before, or by a concurrent upload
            self.path.unlink(missing_ok=True)
            return final
        final.parent.mkdir(parents=True, exist_ok=True)
        os.replace(self.path, final)
        _fsync_dir(final.parent)
        return final

    def discard(self) -> None:
        """Remove the temporary file (nothing once committed); never raises for a full disk."""
        if not self._file.closed:
            try:
                self._file.close()   # flushes what is buffered: fails again on a full disk
            except OSError:
                pass
        self.path.unlink(missing_ok=True)


_HELD: dict[str, int] = {}   # store root -> fd of its lock file, held by this process


class StoreInUse(AntidError):
    """Another process serves this store."""


class BlobStore:
    """The store under ``root``: ``blobs/``, ``tmp/`` and the ``lock`` file.

    ``mutex`` serialises what adds or removes a blob together with its database row (an
    upload's commit, a delete), so that a delete cannot unlink the blob of an upload of the
    same bytes that is being recorded (one server per store: a process lock suffices).
    """

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        self.tmp_dir = self.root / "tmp"
        self.blob_dir = self.root / "blobs"
        self.tmp_dir.mkdir(parents=True, exist_ok=True)
        self.blob_dir.mkdir(parents=True, exist_ok=True)
        self.mutex = threading.Lock()
        self._verified: dict[str, tuple[int, int, int]] = {}   # sha -> (size, mtime_ns, inode) when it matched

    def check(self, sha256: str, size: int | None = None) -> BlobCheck:
        """``check_blob`` of a stored blob, not hashed again while its file is unchanged since it matched.

        Parameters
        ----------
        sha256 : str
            The blob's SHA-256.
        size : int or None
            Its size in bytes.

        Returns
        -------
        BlobCheck
            As ``check_blob``.
        """
        path = self.path(sha256)
        try:
            st = path.stat()
        except FileNotFoundError:
            self._verified.pop(sha256, None)
            return check_blob(path, sha256, size)
        key = (st.st_size, st.st_mtime_ns, st.st_ino)
        if self._verified.get(sha256) == key:
            return BlobCheck("ok")
        found = check_blob(path, sha256, size)
        if found.state == "ok":
            self._verified[sha256] = key
        else:
            self._verified.pop(sha256, None)
        return found

    def remove(self, sha256: str) -> None:
        """Delete a blob (nothing if it is not there)."""
        path = self.path(sha256)
        self._verified.pop(sha256, None)
        try:
            path.unlink()
        except FileNotFoundError:
            return
        _fsync_dir(path.parent)

    def lock(self) -> bool:
        """Take the store for this process (an exclusive ``flock`` on ``root/lock``), before
        anything is cleaned or recovered: a second server on the same store would delete the
        first one's uploads in progress and re-queue its running jobs. True if taken now, False
        if this process already held it; StoreInUse if another process does."""
        key = str(self.root.resolve())
        if key in _HELD:
            return False
        fd = os.open(self.root / "lock", os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip()
            os.close(fd)
            raise StoreInUse(f"--store {self.root}: in use by another antid serve (pid {holder or '?'})") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        _HELD[key] = fd
        return True

    def unlock(self) -> None:
        fd = _HELD.pop(str(self.root.resolve()), None)
        if fd is not None:
            os.close(fd)   # closing the descriptor releases the flock

    def path(self, sha256: str) -> Path:
        return self.blob_dir / sha256[:2] / sha256

    def temp(self) -> TempBlob:
        return TempBlob(self)

    def clean_tmp(self) -> int:
        """Remove temporary files left by a crash; returns how many. Call before serving."""
        removed = 0
        for p in self.tmp_dir.glob("*.part"):
            p.unlink(missing_ok=True)
            removed += 1
        return removed
