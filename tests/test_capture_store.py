"""The capture store: atomic JPEG + sidecar writes, a full disk reported (on a real, small tmpfs),
the listing and its problems, ``acn captures`` and its contact sheet; the live map finds the files."""

import json
import os
import subprocess
import sys
import uuid

import cv2
import numpy as np
import pytest

from acn_mw.capture_store import CaptureStore, StoreError, contact_sheet, encode_jpeg, list_captures
from acn_mw.map.store import CaptureStore as MapStore


def close_up(seed=0, shape=(240, 120)):
    rng = np.random.default_rng(seed)
    image = np.full((*shape, 3), 90, np.uint8)
    cv2.rectangle(image, (30, 20), (90, 220), tuple(int(v) for v in rng.integers(0, 255, 3)), -1)
    return image


def sidecar(**extra):
    return {"quality": 0.91, "score": 1.25, **extra}


def test_a_close_up_is_two_files_and_no_temporary_is_left(tmp_path):
    store = CaptureStore(tmp_path)
    rel = store.write(3, 1048577, 45_296_789, encode_jpeg(close_up()), sidecar(pose={"pan_deg": 4.0}))
    assert rel == "3/1048577-45296789.jpg"
    assert sorted(p.name for p in (tmp_path / "3").iterdir()) == ["1048577-45296789.jpg", "1048577-45296789.json"]
    meta = json.loads((tmp_path / "3" / "1048577-45296789.json").read_text())
    assert {k: meta[k] for k in ("target_id", "camera_id", "time_ms", "quality", "score")} == {
        "target_id": 1048577, "camera_id": 3, "time_ms": 45_296_789, "quality": 0.91, "score": 1.25}
    assert cv2.imread(str(tmp_path / rel)).shape == (240, 120, 3)
    assert store.stats.written == 1 and store.stats.failed == 0
    with pytest.raises(ValueError, match="score"):
        store.write(3, 1, 2, b"x", {"quality": 0.5})


def test_the_listing_says_what_is_wrong_and_skips_what_is_not_a_close_up(tmp_path):
    store = CaptureStore(tmp_path)
    store.write(1, 7, 2000, encode_jpeg(close_up(1)), sidecar())
    store.write(2, 7, 1000, encode_jpeg(close_up(2)), sidecar())
    store.write(2, 9, 3000, encode_jpeg(close_up(3)), sidecar())
    (tmp_path / "2" / "9-3000.json").unlink()            # a crash between the JPEG and its sidecar
    (tmp_path / "1" / ".7-5000.jpg.123.tmp").write_bytes(b"half")  # a crash while writing
    (tmp_path / "1" / "notes.txt").write_text("hi")
    (tmp_path / "2" / "8-4000.jpg").write_bytes(encode_jpeg(close_up(4)))
    (tmp_path / "2" / "8-4000.json").write_text(json.dumps({"target_id": 5, "camera_id": 2, "time_ms": 4000,
                                                              "quality": 1, "score": 1}))
    found = list_captures(tmp_path)
    assert [(c.camera_id, c.target_id, c.time_ms) for c in found] == [(2, 7, 1000), (1, 7, 2000), (2, 9, 3000),
                                                                     (2, 8, 4000)]
    assert [c.problem for c in found] == [None, None, "no sidecar", "sidecar names another target or camera than "
                                                                    "the file"]
    assert found[0].quality == 0.91 and found[0].score == 1.25
    with pytest.raises(FileNotFoundError):
        list_captures(tmp_path / "nope")


def test_the_map_finds_what_the_store_wrote(tmp_path):
    CaptureStore(tmp_path).write(4, 11, 60_000, encode_jpeg(close_up()), sidecar())
    found = MapStore(tmp_path).find(4, 11, 60_700)
    assert found is not None and found.url == "/captures/4/11-60000.jpg" and found.quality == 0.91
    assert MapStore(tmp_path).read("4", "11-60000.jpg")[:2] == b"\xff\xd8"


@pytest.fixture
def tiny_disk(tmp_path):
    """A real 64 KiB tmpfs (needs the right to mount, as root has here)."""
    mount = tmp_path / f"disk-{uuid.uuid4().hex[:6]}"
    mount.mkdir()
    result = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mount)], capture_output=True,
                            text=True)
    if result.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs to fill: {result.stderr.strip() or result.returncode}")
    yield mount
    subprocess.run(["umount", str(mount)], check=False)


def test_a_full_disk_is_a_store_error_counted_and_leaves_no_half_image(tiny_disk):
    store = CaptureStore(tiny_disk)
    big = os.urandom(30_000)  # incompressible: each "JPEG" takes 30 kB of the 64 kB
    store.write(1, 1, 1000, big, sidecar())
    with pytest.raises(StoreError) as caught:
        for k in range(2, 6):
            store.write(1, k, 1000 * k, big, sidecar())
    assert caught.value.full and "disk full" in caught.value.message
    assert store.stats.full == 1 and store.stats.failed == 1
    names = sorted(p.name for p in (tiny_disk / "1").iterdir())
    assert not any(n.endswith(".tmp") for n in names)
    for c in list_captures(tiny_disk):  # what is there is whole, and in pairs
        assert c.image.stat().st_size == len(big) and c.problem is None


def test_contact_sheet_draws_every_close_up(tmp_path):
    store = CaptureStore(tmp_path)
    for k in range(5):
        store.write(k % 2, 100 + k, 1000 * k, encode_jpeg(close_up(k)), sidecar())
    (tmp_path / "0" / "104-4000.jpg").write_bytes(b"not a jpeg")
    sheet = contact_sheet(list_captures(tmp_path), cell=100, columns=3, title="five")
    assert sheet.shape[1] == 3 * 106 + 6 and sheet.shape[0] > 2 * 100
    assert (sheet[30:, :, 2] > 150).mean() < 0.99  # something is drawn


def acn(*args):
    return subprocess.run([sys.executable, "-m", "acn_mw", *args], capture_output=True, text=True, timeout=60)


def test_acn_captures_lists_counts_duplicates_and_draws_the_sheet(tmp_path):
    store = CaptureStore(tmp_path / "store")
    store.write(0, 42, 1000, encode_jpeg(close_up(0)), sidecar())
    store.write(1, 42, 2500, encode_jpeg(close_up(1)), sidecar())
    store.write(1, 43, 3000, encode_jpeg(close_up(2)), sidecar())
    result = acn("captures", str(tmp_path / "store"), "--contact-sheet", str(tmp_path / "sheet.png"))
    assert result.returncode == 0, result.stderr
    lines = result.stdout.strip().splitlines()
    assert len(lines) == 4 and "target         42" in lines[0]
    assert "3 close-ups of 2 targets by 2 cameras; targets captured more than once: 1 (42)" in lines[-1]
    assert cv2.imread(str(tmp_path / "sheet.png")) is not None
    listed = json.loads(acn("captures", str(tmp_path / "store"), "--json").stdout)
    assert listed["summary"]["duplicate_targets"] == [42] and len(listed["captures"]) == 3


@pytest.mark.parametrize("args, code, says", [
    (["NOPE"], 2, "no such folder"),
    (["STORE", "--contact-sheet", "/no/such/dir/sheet.png"], 1, "cannot write it"),
    (["STORE", "--contact-sheet", "sheet.jpg"], 1, "must end in .png"),
    (["STORE", "--cell", "5"], 2, "--cell 5"),
])
def test_bad_captures_arguments_are_one_line(tmp_path, args, code, says):
    (tmp_path / "store").mkdir()
    args = [str(tmp_path / "nope") if a == "NOPE" else str(tmp_path / "store") if a == "STORE" else a for a in args]
    result = acn("captures", *args)
    assert result.returncode == code and says in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
