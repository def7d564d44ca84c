"""Receiving a log upload: raw body or multipart field ``file``, streamed to the store.

Memory stays bounded whatever the size: the body is read chunk by chunk
(``request.stream()``), copied into one of two blocks of ``FLUSH_BYTES`` and each full block
handed to a thread that hashes and writes it while the other fills. The two blocks are
reused, so the body lands in memory already mapped: a fresh block per 4 MiB would have the
process fault in every page of the body again. The
size limit is checked against ``Content-Length`` up front and against the bytes actually
received (a chunked body has no length).
Multipart bodies go through python-multipart's streaming parser, so the file part is
written straight to the store instead of being spooled by the form parser first.
"""
from __future__ import annotations

import asyncio

from python_multipart.exceptions import MultipartParseError
from python_multipart.multipart import MultipartParser, parse_options_header
from starlette.concurrency import run_in_threadpool
from starlette.requests import Request

from service.store import TempBlob

FLUSH_BYTES = 4 << 20   # hashed and written in blocks of this size, in a thread, while the next one arrives
MULTIPART_OVERHEAD = 1 << 16  # headers, boundaries and small extra fields around the file


class UploadTooLarge(Exception):
    pass


class BadUpload(Exception):
    pass


class _RawSink:
    def __init__(self, blob: TempBlob) -> None:
        self.blob = blob

    def feed(self, data: memoryview) -> None:
        self.blob.write(data)

    def close(self) -> str | None:
        return None


class _MultipartSink:
    """Writes the first part named ``file`` to the blob; other parts are skipped."""

    def __init__(self, boundary: bytes, blob: TempBlob, limit: int) -> None:
        self.blob, self.limit = blob, limit
        self.filename: str | None = None
        self.found = False
        self._in_file = False
        self._header_field = bytearray()
        self._header_value = bytearray()
        self._disposition = b""
        self._parser = MultipartParser(boundary, {
            "on_part_begin": self._part_begin,
            "on_header_field": lambda d, s, e: self._header_field.extend(d[s:e]),
            "on_header_value": lambda d, s, e: self._header_value.extend(d[s:e]),
            "on_header_end": self._header_end,
            "on_headers_finished": self._headers_finished,
            "on_part_data": self._part_data,
            "on_part_end": self._part_end,
        })

    def _part_begin(self) -> None:
        self._disposition = b""

    def _header_end(self) -> None:
        if bytes(self._header_field).lower() == b"content-disposition":
            self._disposition = bytes(self._header_value)
        self._header_field.clear()
        self._header_value.clear()

    def _headers_finished(self) -> None:
        _, opts = parse_options_header(self._disposition)
        self._in_file = opts.get(b"name") == b"file" and not self.found
        if self._in_file:
            self.found = True
            name = opts.get(b"filename")
            self.filename = name.decode("utf-8", "replace")[:255] if name else None

    def _part_data(self, data: bytes, start: int, end: int) -> None:
        if self._in_file:
            self.blob.write(data[start:end])
            if self.blob.size > self.limit:
                raise UploadTooLarge

    def _part_end(self) -> None:
        self._in_file = False

    def feed(self, data: memoryview) -> None:
        try:
            self._parser.write(bytes(data))
        except MultipartParseError as exc:
            raise BadUpload(f"malformed multipart body: {str(exc).splitlines()[0]}") from None

    def close(self) -> str | None:
        try:
            self._parser.finalize()
        except MultipartParseError as exc:
            raise BadUpload(f"malformed multipart body: {str(exc).splitlines()[0]}") from None
        if not self.found:
            raise BadUpload("the multipart body has no field named 'file'")
        return self.filename


async def receive_upload(request: Request, blob: TempBlob, limit: int) -> str | None:
    """Stream the request body into ``blob``; returns the multipart file name, if any.

    Raises UploadTooLarge beyond ``limit`` bytes of log, BadUpload for a malformed body.
    """
    mime, opts = parse_options_header(request.headers.get("content-type", ""))
    if mime == b"multipart/form-data":
        if not opts.get(b"boundary"):
            raise BadUpload("multipart/form-data without a boundary")
        sink: _RawSink | _MultipartSink = _MultipartSink(opts[b"boundary"], blob, limit)
        body_limit = limit + MULTIPART_OVERHEAD
    else:
        sink, body_limit = _RawSink(blob), limit
    declared = request.headers.get("content-length", "")
    if declared.isdigit() and int(declared) > body_limit:
        raise UploadTooLarge
    feeding: asyncio.Future | None = None   # the block being hashed and written, while the next arrives
    blocks, fill, total = [bytearray(FLUSH_BYTES), bytearray(FLUSH_BYTES)], 0, 0
    try:
        async for chunk in request.stream():
            total += len(chunk)
            if total > body_limit:
                raise UploadTooLarge
            view = memoryview(chunk)
            while view:
                n = min(len(view), FLUSH_BYTES - fill)
                blocks[0][fill:fill + n] = view[:n]
                fill, view = fill + n, view[n:]
                if fill == FLUSH_BYTES:
                    if feeding is not None:
                        await feeding   # in order; and the other block is free again
                    feeding = asyncio.ensure_future(run_in_threadpool(sink.feed, memoryview(blocks[0])))
                    blocks.reverse()
                    fill = 0
        if feeding is not None:
            await feeding
            feeding = None
        if fill:
            await run_in_threadpool(sink.feed, memoryview(blocks[0])[:fill])
        return await run_in_threadpool(sink.close)
    finally:
        if feeding is not None:   # refused or aborted meanwhile: the blob is not touched after this
            await asyncio.gather(feeding, return_exceptions=True)
