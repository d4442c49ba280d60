"""``acn perceiver``: a perceiver from video, a process of its own like ``acn-node`` (thesis §3.2; DESIGN.md §12).

Layer-0 video reader → people detector (layer 0) → ground plane by a homography and the
multi-target tracker (layer 2) → 30-byte TIMs on ``acn/<net>/tr/<P>`` once per f_p period
(layer 1's wire format and keys). :mod:`.core` is the sans-IO part (detections in, TIMs
out), :mod:`.process` the process around it. Anything that publishes such TIMs on such a
key is a perceiver to the cameras: the contract is the wire format, not this code (README,
"Perceivers").
"""
