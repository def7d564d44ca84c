"""Content-addressed store of log bytes: ``blobs/<sha[:2]>/<sha256>``.

Bytes are streamed into a temporary file inside the store (same file system), then
fsync'ed and renamed into place, and the directory is fsync'ed: a blob path exists
only for complete bytes, so a crash or a failed upload leaves at most a temporary
file, which ``clean_tmp`` removes at startup.
"""
from __future__ import annotations

import fcntl
import hashlib
import os
import tempfile
from pathlib import Path

from antid.errors import AntidError


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


class TempBlob:
    """A blob being written: ``write`` chunks, then ``commit`` or ``discard``."""

    def __init__(self, store: "BlobStore") -> None:
        self._store = store
        fd, name = tempfile.mkstemp(dir=store.tmp_dir, suffix=".part")
        self.path = Path(name)
        self._file = os.fdopen(fd, "wb")
        self._hash = hashlib.sha256()
        self.size = 0

    def write(self, data: bytes) -> None:
        self._file.write(data)
        self._hash.update(data)
        self.size += len(data)

    def finish(self) -> str:
        """Flush the bytes to disk; returns their SHA-256 (hex)."""
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()
        return self._hash.hexdigest()

    def commit(self) -> Path:
        """Move the finished bytes to their content address (idempotent for equal bytes)."""
        final = self._store.path(self._hash.hexdigest())
        if final.exists():  # the same bytes were stored before, or by a concurrent upload
            self.path.unlink(missing_ok=True)
            return final
        final.parent.mkdir(parents=True, exist_ok=True)
        os.replace(self.path, final)
        _fsync_dir(final.parent)
        return final

    def discard(self) -> None:
        if not self._file.closed:
            self._file.close()
        self.path.unlink(missing_ok=True)


_HELD: dict[str, int] = {}   # store root -> fd of its lock file, held by this process


class StoreInUse(AntidError):
    """Another process serves this store."""


class BlobStore:
    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        self.tmp_dir = self.root / "tmp"
        self.blob_dir = self.root / "blobs"
        self.tmp_dir.mkdir(parents=True, exist_ok=True)
        self.blob_dir.mkdir(parents=True, exist_ok=True)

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
