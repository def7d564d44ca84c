"""Content-addressed store of log bytes: ``blobs/<sha[:2]>/<sha256>``.

Bytes are streamed into a temporary file inside the store (same file system), then
fsync'ed and renamed into place, and the directory is fsync'ed: a blob path exists
only for complete bytes, so a crash or a failed upload leaves at most a temporary
file, which ``clean_tmp`` removes at startup.
"""
from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path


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


class BlobStore:
    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        self.tmp_dir = self.root / "tmp"
        self.blob_dir = self.root / "blobs"
        self.tmp_dir.mkdir(parents=True, exist_ok=True)
        self.blob_dir.mkdir(parents=True, exist_ok=True)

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
