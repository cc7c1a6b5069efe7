"""Big JSON bodies parsed in other processes (issue 25).

pydantic-core holds the GIL for a whole ``model_validate_json``: 6–16 ms per MiB here, so a
body of 10⁶ items (20–40 MB) held every other request, ``/healthz`` included, for 0.4–0.7 s
even from a worker thread, and four at once for seconds. Bodies over :data:`PROCESS_BYTES`
are parsed and checked by the same :func:`.schemas.parse_json` in parser processes
(``--parse-processes``, spawned with the first such body), which send the numpy columns back
as raw bytes: a pipe each way, length-prefixed frames written with ``os.writev`` straight
from the body's chunks and read into buffers made for them (no pickling, no join); the event
loop's process only copies bytes meanwhile, from a worker thread (measured by the big-body
attack of ``benchmarks/stress_service.py``; docs/inference.md). The hop costs about 10 ms
for a 4 MB body here (a ProcessPoolExecutor, with its pickling and its two threads, cost
15–40 ms), a fifth of the 10⁵-item batch's time: so bodies up to 5 MiB (10⁵ items at full
precision) are parsed in a worker thread, one at a time (the route holds a semaphore), and
the event loop waits at most one such parse for the GIL (20–25 ms here, about 80 ms at worst
on a loaded machine: 4–16 ms per MiB).

A parser that dies (killed, out of memory) is replaced and its request answered 503; when
every parser is busy and :data:`QUEUE_PER_PROCESS` bodies per parser already wait, a 503
(each waiting body holds its bytes in memory). Parsers ignore SIGINT and SIGHUP and die with
the server (``prctl(PR_SET_PDEATHSIG)`` on Linux: uvicorn ends a drained server by re-raising
SIGTERM, so no exit handler runs, and a parser would otherwise live on, orphaned).
"""
from __future__ import annotations

import asyncio
import ctypes
import json
import logging
import multiprocessing
import os
import signal
import struct
import sys
import threading
from multiprocessing.connection import Connection

import numpy as np

from .schemas import Batch, InputError, parse_json

log = logging.getLogger(__name__)

PROCESS_BYTES = 5 * 1024 * 1024  # JSON bodies above this are parsed in a parser process
QUEUE_PER_PROCESS = 4
WARM = b'{"porosity": [0.1], "fabric": [0.0], "conductivity": 1.0}'
MAX_FRAME = 1 << 31  # bytes: a body is at most --max-body-bytes, an answer 24·10⁶·… less


class ParserBusy(Exception):
    """No parser can take the body now (all busy with a full queue, or the parser died)."""


def _quiet() -> None:
    """A parser ignores the terminal's SIGINT and SIGHUP (its server handles them) and, on
    Linux, asks the kernel for SIGKILL when the server dies."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "SIGHUP"):
        signal.signal(signal.SIGHUP, signal.SIG_IGN)
    parent = multiprocessing.parent_process()
    if sys.platform.startswith("linux") and parent is not None:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(1, signal.SIGKILL, 0, 0, 0) == 0 and os.getppid() != parent.pid:
            os._exit(1)  # PR_SET_PDEATHSIG = 1; the server died before the watch was set


def _send(fd: int, parts: list) -> None:
    """One frame: the total length (8 bytes, little-endian), then ``parts`` as they are."""
    body = [memoryview(p).cast("B") for p in parts]
    views = [memoryview(struct.pack("<Q", sum(v.nbytes for v in body))), *body]
    while views:
        written = os.writev(fd, views[:512])  # IOV_MAX is 1024 on Linux
        while views and written >= len(views[0]):
            written -= len(views[0])
            views.pop(0)
        if views and written:
            views[0] = views[0][written:]


def _receive(fd: int) -> bytearray:
    """One frame's payload, read into a buffer of its size; EOFError at the end."""
    size = struct.unpack("<Q", _exactly(fd, 8))[0]
    if size > MAX_FRAME:  # out of step: the pipe is dropped as a dead parser's would be
        raise OSError(f"a frame of {size} bytes on the parser's pipe")
    return _exactly(fd, size)


def _exactly(fd: int, size: int) -> bytearray:
    buffer = bytearray(size)
    view, done = memoryview(buffer), 0
    while done < size:
        got = os.readv(fd, [view[done:]])
        if got == 0:
            raise EOFError("the other end closed its pipe")
        done += got
    return buffer


def _serve(inbox: Connection, outbox: Connection, max_items: int) -> None:
    """A parser process: for each body received, a JSON header then (if it parsed) the
    columns porosity, fabric, conductivity and (where the body has them) stress and
    coordination as raw float64 bytes."""
    _quiet()
    parse_json(WARM, max_items)  # the numba kernel of the checks, loaded before any request
    read, write = inbox.fileno(), outbox.fileno()
    try:
        while True:
            _answer(write, _receive(read), max_items)
    except (EOFError, OSError):  # the server closed its end (or died): done
        return


def _answer(fd: int, body: bytearray, max_items: int) -> None:
    try:
        batch = parse_json(body, max_items)
    except InputError as err:
        _send(fd, [json.dumps({"error": str(err), "status": err.status}).encode()])
        return
    except Exception as err:  # a bug: reported, the parser serves on
        _send(fd, [json.dumps({"error": f"the parser failed ({type(err).__name__})",
                               "status": 500}).encode()])
        return
    _send(fd, [json.dumps({"fabric": list(batch.fabric.shape), "outside": batch.outside,
                           "stress": batch.stress is not None,
                           "coordination": batch.coordination is not None}).encode()])
    for column in (batch.porosity, batch.fabric, batch.conductivity, batch.stress,
                   batch.coordination):
        if column is not None:
            _send(fd, [np.ascontiguousarray(column, dtype="<f8")])


class _Parser:
    """One parser process and a pipe each way; :meth:`exchange` blocks (run it in a
    thread)."""

    def __init__(self, max_items: int):
        context = multiprocessing.get_context("spawn")
        inbox, self.to_child = context.Pipe(duplex=False)
        self.from_child, outbox = context.Pipe(duplex=False)
        self.process = context.Process(target=_serve, args=(inbox, outbox, max_items),
                                       daemon=True, name="grainheat-json-parser")
        self.process.start()
        inbox.close()
        outbox.close()

    def exchange(self, chunks: list[bytes]) -> Batch | InputError:
        _send(self.to_child.fileno(), chunks)
        read = self.from_child.fileno()
        head = json.loads(_receive(read))
        if "error" in head:
            if head["status"] == 500:
                log.error("a JSON parser: %s", head["error"])
            return InputError(head["error"], head["status"])
        porosity, fabric, k = (np.frombuffer(_receive(read), dtype="<f8") for _ in range(3))
        stress = (np.frombuffer(_receive(read), dtype="<f8").reshape(-1, 3)
                  if head.get("stress") else None)
        coordination = (np.frombuffer(_receive(read), dtype="<f8")
                        if head.get("coordination") else None)
        return Batch(porosity, fabric.reshape(head["fabric"]), k, head["outside"], stress,
                     coordination)

    def close(self) -> None:
        self.to_child.close()
        self.from_child.close()
        if self.process.is_alive():
            self.process.terminate()


class ParserPool:
    """``processes`` parser processes, spawned when first asked for."""

    def __init__(self, processes: int = 1, max_items: int = 1_000_000):
        self.processes, self.max_items = processes, max_items
        self._idle: list[_Parser] = []
        self._all: list[_Parser] = []
        self._lock = threading.Lock()
        self._free: asyncio.Semaphore | None = None
        self._waiting = 0
        self._closed = False

    def start(self) -> None:
        """Spawn the parsers now, if they are not (they import while a big body is still
        arriving); returns at once."""
        with self._lock:
            while len(self._all) < self.processes and not self._closed:
                parser = _Parser(self.max_items)
                self._all.append(parser)
                self._idle.append(parser)

    async def parse(self, chunks: list[bytes]) -> Batch:
        """:func:`.schemas.parse_json` of the body of ``chunks`` (joined in a worker thread)
        in a parser process; raises :class:`.schemas.InputError` as it does, or
        :class:`ParserBusy`."""
        if self._closed:
            raise ParserBusy("the server is shutting down")
        if self._waiting >= QUEUE_PER_PROCESS * self.processes:
            raise ParserBusy(f"{self._waiting} big JSON bodies are waiting for a parser; "
                             "retry shortly (or send the binary format, which needs none)")
        self.start()
        if self._free is None:
            self._free = asyncio.Semaphore(self.processes)
        self._waiting += 1
        try:
            async with self._free:
                parser = self._idle.pop()
                try:
                    answer = await asyncio.to_thread(parser.exchange, chunks)
                except (EOFError, OSError, ValueError) as err:
                    log.error("a JSON parser died (%s); it is replaced", err)
                    self._replace(parser)
                    raise ParserBusy("the JSON parser process died (logged on the server); "
                                     "retry") from None
                self._idle.append(parser)
        finally:
            self._waiting -= 1
        if isinstance(answer, InputError):
            raise answer
        return answer

    def _replace(self, broken: _Parser) -> None:
        broken.close()
        with self._lock:
            if broken in self._all:
                self._all.remove(broken)
            if self._closed:
                return
            fresh = _Parser(self.max_items)
            self._all.append(fresh)
            self._idle.append(fresh)

    def close(self) -> None:
        with self._lock:
            self._closed = True
            parsers, self._all, self._idle = self._all, [], []
        for parser in parsers:
            parser.close()
