"""A daemon's start, kept light (issue 17: a node without frames ≤ 60 MB RSS).

Three things a node process does that a library cannot do for it, each measured on this
machine with ``benchmarks/bench_live.py --rss-steps`` and a live 3×3 ``acn up``:

- :func:`builtin_hashes`: ``hashlib`` and ``hmac`` on CPython's own hash functions rather than
  OpenSSL's, so that libcrypto is not mapped at all (pydantic imports ``secrets`` and with it
  ``hmac``): 3.1 MB;
- :func:`import_asyncio`: asyncio without Python's TLS (``ssl``, libssl) when nothing in the
  process speaks TLS in Python: 1.4 MB;
- :func:`pydantic_entry_points_on_demand`: pydantic's plugin loader without
  ``importlib.metadata`` (and the ``email``, ``zipfile``, ``csv`` it brings) until plugins are
  looked up, which with ``PYDANTIC_DISABLE_PLUGINS`` (set by every ``acn`` command) is never:
  1.7 MB;
- :func:`release_freed_heap`: the heap pages start-up freed handed back to the OS: ~1 MB.
"""

from __future__ import annotations

import sys
import types


def builtin_hashes() -> None:
    """Load ``hashlib`` and ``hmac`` on CPython's built-in hashes (md5, sha1, sha2, sha3, blake2:
    the same digests) — their documented fallback when ``_hashlib`` is missing — before anything
    imports them. Lost: OpenSSL-only algorithms and ``hashlib.pbkdf2_hmac``, which no part of a
    node uses; ``ssl``, if a node needs it, still loads libcrypto for itself. Does nothing once
    ``hashlib`` is loaded."""
    if "hashlib" in sys.modules or "_hashlib" in sys.modules:
        return
    sys.modules["_hashlib"] = None  # `import _hashlib` fails: hashlib and hmac fall back
    try:
        import hashlib  # noqa: F401
        import hmac  # noqa: F401
    finally:
        del sys.modules["_hashlib"]


def pydantic_entry_points_on_demand() -> None:
    """Load pydantic's plugin loader (``pydantic.plugin._loader``, which every model's validator
    passes through) with ``importlib.metadata.entry_points`` bound to a function that imports
    the real ``importlib.metadata`` on its first call and hands the call on: the same plugins are
    found when plugins are on, and with ``PYDANTIC_DISABLE_PLUGINS=__all__`` the loader returns
    before it looks, so ``importlib.metadata`` is never loaded. The stand-in module is in
    ``sys.modules`` only while the loader is imported; anything that imports
    ``importlib.metadata`` later gets the real one. Does nothing once either is loaded."""
    if "importlib.metadata" in sys.modules or "pydantic.plugin._loader" in sys.modules:
        return

    def entry_points(**params):
        from importlib.metadata import entry_points as real

        return real(**params)

    stand_in = types.ModuleType("importlib.metadata", "stand-in while pydantic's plugin loader is imported")
    stand_in.entry_points = entry_points
    sys.modules["importlib.metadata"] = stand_in
    try:
        import pydantic.plugin._loader  # noqa: F401
    finally:
        del sys.modules["importlib.metadata"]


def import_asyncio(python_tls: bool):
    """asyncio, loaded without Python's TLS (``ssl``, OpenSSL's libssl) unless ``python_tls``.
    asyncio's modules take ``ssl`` to be missing when its import fails, so it is made to fail
    while they load and is importable again after; TLS over asyncio in this process then says
    the ssl module is not available. Does nothing once asyncio or ssl is loaded (a test calling
    a daemon's ``main`` in its own process)."""
    if python_tls or "asyncio" in sys.modules or "ssl" in sys.modules:
        import asyncio

        return asyncio
    sys.modules["ssl"] = None
    try:
        import asyncio
    finally:
        del sys.modules["ssl"]
    return asyncio


def release_freed_heap() -> None:
    """Give the OS back the heap pages that start-up freed — imports, config validation, the
    first connections — which glibc keeps in its arenas otherwise (``malloc_trim(3)``); a C
    library without ``malloc_trim`` (musl) keeps them. Once, after the daemon has started."""
    import ctypes

    try:
        trim = ctypes.CDLL(None).malloc_trim
    except (OSError, AttributeError):
        return
    trim(0)
