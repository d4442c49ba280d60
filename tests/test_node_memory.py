"""What ``acn-node`` does for a light node (issue 17, :mod:`acn_mw.service.lean`), each in a fresh
interpreter: hashes without OpenSSL, asyncio without Python's TLS unless the node may need it, no
pydantic plugin scan and no importlib.metadata, start-up's freed heap given back."""

import json
import subprocess
import sys


def run(code: str) -> dict:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60).stdout
    return json.loads(out.splitlines()[-1])


ASYNCIO = """
import json, sys
from acn_mw.service.lean import import_asyncio
loaded_before = "ssl" in sys.modules or "asyncio" in sys.modules
asyncio = import_asyncio(python_tls={tls})
import asyncio.base_events, asyncio.sslproto
without = asyncio.base_events.ssl is None and asyncio.sslproto.ssl is None
ssl_loaded = "ssl" in sys.modules
import ssl
print(json.dumps({{"loaded_before": loaded_before, "without": without, "ssl_loaded": ssl_loaded,
                  "ssl_later": bool(ssl.OPENSSL_VERSION), "runs": asyncio.run(asyncio.sleep(0, 7))}}))
"""


def test_acn_node_hashes_without_libcrypto_and_ssl_still_loads_it():
    code = """
import acn_mw.commands.node
import hashlib, hmac, json
mapped = "libcrypto" in open("/proc/self/maps").read()
out = [mapped, hashlib._hashlib is None, hashlib.sha256(b"acn").hexdigest(),
       hmac.new(b"k", b"acn", "sha256").hexdigest()]
import ssl
print(json.dumps(out + ["libcrypto" in open("/proc/self/maps").read(), ssl.OPENSSL_VERSION[:7]]))
"""
    import hashlib  # this process's: OpenSSL's
    import hmac

    assert run(code) == [False, True, hashlib.sha256(b"acn").hexdigest(),
                         hmac.new(b"k", b"acn", "sha256").hexdigest(), True, "OpenSSL"]


def test_a_node_without_a_real_drive_loads_asyncio_without_tls():
    assert run(ASYNCIO.format(tls=False)) == {"loaded_before": False, "without": True, "ssl_loaded": False,
                                             "ssl_later": True, "runs": 7}


def test_a_node_that_may_speak_https_keeps_asyncio_tls():
    assert run(ASYNCIO.format(tls=True)) == {"loaded_before": False, "without": False, "ssl_loaded": True,
                                            "ssl_later": True, "runs": 7}


def test_the_commands_skip_pydantic_s_plugin_scan():
    out = run("import json, os; import acn_mw.commands.node; from pydantic.plugin import _loader; "
              "print(json.dumps([os.environ.get('PYDANTIC_DISABLE_PLUGINS'), _loader._plugins]))")
    assert out == ["__all__", None]  # None: entry points never read (a scan leaves a dict)


def test_acn_node_loads_no_importlib_metadata_and_a_later_import_gets_the_real_one():
    code = """
import json, sys
import acn_mw.commands.node
from acn_mw.config.grid import node_config
from acn_mw.config.scenario import ScenarioConfig
node_config(ScenarioConfig(grid=3), 4)  # models built and validated
loaded = [m for m in ("importlib.metadata", "email", "zipfile", "csv") if m in sys.modules]
import importlib.metadata
print(json.dumps([loaded, hasattr(importlib.metadata, "distributions"),
                  type(importlib.metadata.entry_points(group="console_scripts")).__name__]))
"""
    assert run(code) == [[], True, "EntryPoints"]


def test_a_user_can_still_ask_for_pydantic_plugins():
    code = ("import json, os; os.environ['PYDANTIC_DISABLE_PLUGINS'] = ''; import acn_mw.commands.node; "
            "from pydantic.plugin import _loader; print(json.dumps(_loader._plugins))")
    assert run(code) == {}


def test_freed_heap_goes_back_to_the_os():
    code = """
import json, re
from acn_mw.service.lean import release_freed_heap
def rss():
    return int(re.search(r"VmRSS:\\s+(\\d+)", open("/proc/self/status").read()).group(1)) / 1024
blocks = [bytearray(4000) for _ in range(10_000)]  # 40 MB from malloc's heap, not mmap
keep = bytearray(4000)  # the top of the heap stays in use: only malloc_trim frees below it
del blocks
before = rss()
release_freed_heap()
print(json.dumps([before, rss()]))
"""
    before, after = run(code)
    assert before - after > 20, (before, after)
