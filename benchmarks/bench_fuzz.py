"""Fuzzing the decoders (issue 14 item 5): every decoder that reads bytes from outside —
the wire (heartbeat, TIM), the msgpack messages (ENRA update, capture report and judgement,
sync request/reply, the world's scenario clock, frame metadata), the actuator protocol — and
the beacon's channel-bit decoder, fed random and mutated inputs.

Half of each decoder's inputs are random bytes (length 0 … 2× a valid encoding + 8), half a
valid encoding mutated: bits flipped, bytes replaced, inserted or deleted, truncated or
extended, or (msgpack) one field's value swapped for a value of another type or range. A
decoder may accept an input or refuse it with ``DecodeError`` (documented; the beacon's decoder
returns its reason instead); anything else is a crash, printed with its input. Seeded: the same ``--seed`` gives the same inputs.

    python benchmarks/bench_fuzz.py                   # 10^5 inputs per decoder
    python benchmarks/bench_fuzz.py --inputs 2000 --json out.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable

import msgpack
import numpy as np

from acn_mw.codec import Bool, Bytes, Check, DecodeError, Float, Int, List, MsgpackMessage, Optional, Str
from acn_mw.cross_layer.frame_bus import FrameMeta
from acn_mw.layer0_sensing.actuator_protocol import MESSAGES, decode_message
from acn_mw.layer1_comm.faults import ScenarioClock
from acn_mw.layer1_comm.messages import CaptureJudgement, CaptureReport, CenterOfMovementUpdate
from acn_mw.layer1_comm.sync_messages import SyncReply, SyncRequest, decode_sync
from acn_mw.layer1_comm.wire import TIM, Heartbeat
from acn_mw.layer3_coordination.acfsync.beacon.code import DATA_CHANNEL_BITS, channel_bits, decode_channel_bits


def example_value(check: Check, rng: np.random.Generator):
    """A value ``check`` accepts, drawn at random within its range."""
    if isinstance(check, Int):
        return int(rng.integers(check.lo, check.hi, endpoint=True, dtype=np.int64)) \
            if check.hi - check.lo < 2**62 else int(check.lo)
    if isinstance(check, Float):
        lo, hi = max(check.lo, -1e6), min(check.hi, 1e6)
        return float(rng.uniform(lo, hi))
    if isinstance(check, Bool):
        return bool(rng.integers(2))
    if isinstance(check, Str):
        return str(rng.choice(check.choices)) if check.choices else "x" * int(rng.integers(0, min(check.max_len, 8) + 1))
    if isinstance(check, Bytes):
        return bytes(rng.integers(0, 256, int(rng.integers(0, 16)), dtype=np.uint8))
    if isinstance(check, List):
        return [example_value(check.item, rng) for _ in range(max(check.min_len, min(check.max_len, 3)))]
    if isinstance(check, Optional):
        return None if rng.random() < 0.3 else example_value(check.inner, rng)
    fields = getattr(check, "FIELDS", None)  # a map of checks, such as the actuator's preset entry
    if fields is not None:
        return {name: example_value(c, rng) for name, c in fields.items()}
    raise TypeError(f"no example for {check!r}")


def msgpack_examples(cls: type[MsgpackMessage], rng: np.random.Generator, n: int = 20) -> list[bytes]:
    """Valid encodings of ``cls`` (those whose random values the message itself accepts)."""
    out = []
    for _ in range(n * 5):
        try:
            out.append(cls(**{name: example_value(check, rng) for name, check in cls.SCHEMA.items()}).encode())
        except ValueError:
            continue  # a cross-field rule refused this draw
        if len(out) == n:
            break
    return out


SWAPS = (None, True, 0, -1, 2**64 - 1, -(2**63), 1e308, float("nan"), float("inf"), "", "x" * 300, b"\x00",
         [], [1] * 5000, {}, {"v": 1})


def mutate(data: bytes, rng: np.random.Generator) -> bytes:
    b = bytearray(data)
    how = int(rng.integers(7))
    if how == 0 and b:  # flip bits
        for _ in range(int(rng.integers(1, 4))):
            i = int(rng.integers(len(b)))
            b[i] ^= 1 << int(rng.integers(8))
    elif how == 1 and b:  # replace bytes
        for _ in range(int(rng.integers(1, 4))):
            b[int(rng.integers(len(b)))] = int(rng.integers(256))
    elif how == 2:  # insert
        i = int(rng.integers(len(b) + 1))
        b[i:i] = bytes(rng.integers(0, 256, int(rng.integers(1, 8)), dtype=np.uint8))
    elif how == 3 and b:  # delete
        i = int(rng.integers(len(b)))
        del b[i:i + int(rng.integers(1, 8))]
    elif how == 4:  # truncate
        del b[int(rng.integers(len(b) + 1)):]
    elif how == 5:  # extend
        b += bytes(rng.integers(0, 256, int(rng.integers(1, 64)), dtype=np.uint8))
    else:  # msgpack: one value swapped, or a key added or removed
        try:
            obj = msgpack.unpackb(bytes(b), raw=False)
        except Exception:  # noqa: BLE001 - not msgpack (a fixed-size message): flip a byte instead
            return mutate(data, rng) if data else data
        if isinstance(obj, dict) and obj:
            key = list(obj)[int(rng.integers(len(obj)))]
            r = rng.random()
            if r < 0.7:
                obj[key] = SWAPS[int(rng.integers(len(SWAPS)))]
            elif r < 0.85:
                del obj[key]
            else:
                obj["extra"] = 1
        b = bytearray(msgpack.packb(obj, use_bin_type=True))
    return bytes(b)


def channel_bits_examples(rng: np.random.Generator) -> list[str]:
    return [channel_bits(int(ts))[-DATA_CHANNEL_BITS:] for ts in rng.integers(0, 43_200, 20)]  # after the marker


def decoders(rng: np.random.Generator) -> dict[str, tuple[Callable, list]]:
    """name → (decoder, valid inputs)."""
    hb = [Heartbeat(int(rng.integers(2**32)), 1, 2, 3, 4, 5, 6, 7, 8, 9, 10).encode() for _ in range(20)]
    tim = [TIM(int(rng.integers(2**32)), 1, 2, 3, 4, 5, 6, 1, 0).encode() for _ in range(20)]
    actuator = [e for cls in MESSAGES.values() for e in msgpack_examples(cls, rng, 3)]
    return {
        "Heartbeat": (Heartbeat.decode, hb),
        "TIM": (TIM.decode, tim),
        "CenterOfMovementUpdate": (CenterOfMovementUpdate.decode, msgpack_examples(CenterOfMovementUpdate, rng)),
        "CaptureReport": (CaptureReport.decode, msgpack_examples(CaptureReport, rng)),
        "CaptureJudgement": (CaptureJudgement.decode, msgpack_examples(CaptureJudgement, rng)),
        "SyncRequest/SyncReply": (decode_sync, msgpack_examples(SyncRequest, rng) + msgpack_examples(SyncReply, rng)),
        "ScenarioClock": (ScenarioClock.decode, msgpack_examples(ScenarioClock, rng)),
        "FrameMeta": (FrameMeta.decode, msgpack_examples(FrameMeta, rng)),
        "actuator message": (decode_message, actuator),
        "beacon channel bits": (decode_channel_bits, channel_bits_examples(rng)),
    }


def fuzz(decode: Callable, valid: list, n: int, rng: np.random.Generator) -> dict:
    """Feed ``n`` inputs; counts of accepted, refused (DecodeError) and crashes (with examples)."""
    text = isinstance(valid[0], str)
    counts = {"accepted": 0, "refused": 0, "crashed": 0}
    crashes: dict[str, str] = {}
    longest = max(len(v) for v in valid)
    for i in range(n):
        if i % 2 == 0:
            size = int(rng.integers(0, 2 * longest + 9))
            data = ("".join(rng.choice(list("01"), size)) if rng.random() < 0.7 else
                    "".join(chr(c) for c in rng.integers(0, 0x3000, size))) if text else \
                bytes(rng.integers(0, 256, size, dtype=np.uint8))
        else:
            base = valid[int(rng.integers(len(valid)))]
            data = mutate(base.encode(), rng).decode("latin-1") if text else mutate(base, rng)
        try:
            result = decode(data)
            counts["refused" if getattr(result, "reason", "ok") != "ok" else "accepted"] += 1  # the beacon says why
        except DecodeError:
            counts["refused"] += 1
        except Exception as exc:  # noqa: BLE001 - what the benchmark looks for
            counts["crashed"] += 1
            crashes.setdefault(f"{type(exc).__name__}: {exc}"[:160], repr(data)[:200])
    return {**counts, "crashes": crashes}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--inputs", type=int, default=100_000, help="inputs per decoder (default 10^5)")
    parser.add_argument("--seed", type=int, default=14)
    parser.add_argument("--json", metavar="FILE", help="also write the counts here")
    args = parser.parse_args(argv)
    if args.inputs < 1:
        parser.error(f"--inputs {args.inputs}: at least 1")
    rng = np.random.default_rng(args.seed)
    results = {}
    print(f"{'decoder':<24} {'inputs':>8} {'accepted':>9} {'refused':>9} {'crashed':>8} {'s':>6}")
    for name, (decode, valid) in decoders(rng).items():
        t0 = time.perf_counter()
        r = fuzz(decode, valid, args.inputs, rng)
        r["seconds"] = round(time.perf_counter() - t0, 2)
        results[name] = r
        print(f"{name:<24} {args.inputs:>8} {r['accepted']:>9} {r['refused']:>9} {r['crashed']:>8} "
              f"{r['seconds']:>6.1f}", flush=True)
        for what, example in r["crashes"].items():
            print(f"    CRASH {what}\n      input {example}")
    total = sum(r["crashed"] for r in results.values())
    print(f"{total} crashes in {args.inputs * len(results)} inputs")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump({"inputs_per_decoder": args.inputs, "seed": args.seed, "decoders": results}, f, indent=2)
    return 1 if total else 0


if __name__ == "__main__":
    sys.exit(main())
