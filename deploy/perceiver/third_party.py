"""A perceiver in plain eclipse-zenoh Python: anything that puts 30-byte TIMs on acn/<net>/tr/<P> is one.

    python deploy/perceiver/third_party.py [ENDPOINT] [PERIODS]

Stands in for any detector (a radar, a thermal camera, a YOLO on a GPU box): here one
target walks along x at 1.4 m/s. The README's "Perceivers" section shows the same lines.
"""

import struct
import sys
import time

import zenoh

endpoint = sys.argv[1] if len(sys.argv) > 1 else "tcp/127.0.0.1:7447"
periods = int(sys.argv[2]) if len(sys.argv) > 2 else 10**9


def my_detector(t):
    """Targets seen now: (number, (x, y) m, (vx, vy) m/s) on the network's ground frame."""
    return [(1, (1.4 * (t % 60), 20.0), (1.4, 0.0))]


# --- the contract: from here on it is all a perceiver needs --------------------------------
TIM = struct.Struct(">IIiiiiIBB")  # target, camera (none), x, y mm, vx, vy mm/s, t_occ ms, observed, scheduled
P, NO_CAMERA, F_P = 42, 0xFFFFFFFF, 1.0  # perceiver id, "no camera", request rate f_p (Hz)
conf = zenoh.Config()
conf.insert_json5("mode", '"client"')
conf.insert_json5("connect/endpoints", f'["{endpoint}"]')
with zenoh.open(conf) as session:
    publisher = session.declare_publisher(f"acn/acn/tr/{P}")
    for _ in range(periods):
        exposed = time.time()  # when the sensor saw them (UTC; ms since midnight on the wire)
        for n, (x, y), (vx, vy) in my_detector(exposed):
            publisher.put(TIM.pack(P << 20 | n, NO_CAMERA, round(x * 1e3), round(y * 1e3), round(vx * 1e3),
                                   round(vy * 1e3), round(exposed * 1e3) % 86_400_000, 0, 0))
        time.sleep(1 / F_P)
