"""The short version of ``benchmarks/bench_fuzz.py`` (issue 14 item 5): every decoder of outside
input either accepts what hypothesis draws — random bytes, or a valid encoding mutated the
benchmark's way — or refuses it with ``DecodeError``; nothing else escapes."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from acn_mw.codec import DecodeError

_spec = importlib.util.spec_from_file_location(
    "bench_fuzz", Path(__file__).resolve().parents[2] / "benchmarks" / "bench_fuzz.py")
bench_fuzz = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench_fuzz)

DECODERS = bench_fuzz.decoders(np.random.default_rng(1))


def inputs(valid: list):
    if isinstance(valid[0], str):
        return st.text(alphabet="01", max_size=80) | st.text(max_size=80)
    longest = max(len(v) for v in valid)
    mutated = st.tuples(st.sampled_from(valid), st.integers(0, 2**32)).map(
        lambda pair: bench_fuzz.mutate(pair[0], np.random.default_rng(pair[1])))
    return st.binary(max_size=2 * longest + 8) | mutated


def test_every_decoder_of_outside_input_is_fuzzed():
    assert len(DECODERS) == 10 and all(len(valid) >= 10 for _, valid in DECODERS.values())
    for decode, valid in DECODERS.values():  # the valid encodings are valid
        for v in valid:
            assert getattr(decode(v), "reason", "ok") == "ok"


@pytest.mark.parametrize("name", sorted(DECODERS))
@settings(max_examples=300, deadline=None)
@given(data=st.data())
def test_decoders_accept_or_refuse_but_never_crash(name, data):
    decode, valid = DECODERS[name]
    try:
        decode(data.draw(inputs(valid)))
    except DecodeError:
        pass


def test_the_benchmark_counts_crashes():
    def fragile(data: bytes):
        if len(data) > 3:
            raise IndexError("too long")
        raise DecodeError("short")

    out = bench_fuzz.fuzz(fragile, [b"abcd"], 200, np.random.default_rng(0))
    assert out["crashed"] > 0 and out["refused"] > 0 and "IndexError: too long" in out["crashes"]
