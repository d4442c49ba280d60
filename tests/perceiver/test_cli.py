"""``acn perceiver`` and ``acn perceiver calibrate``: bad input is one line naming it, exit 2."""

import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from acn_mw.commands import main
from acn_mw.config.base import load_toml, to_toml
from acn_mw.config.perceiver import HomographySection, PerceiverConfig
from acn_mw.layer2_positioning.homography import GroundHomography
from acn_mw.sim.people_video import OverviewCamera, crossing_scene, write_clip

CAMERA = OverviewCamera()
GROUND = np.array([[-5, 0], [5, 0], [5, 12], [-5, 12], [0, 6], [-2, 3]], float)


def pixels():
    return GroundHomography(CAMERA.homography).to_image(GROUND)


def points_arg(image=None, ground=GROUND):
    image = pixels() if image is None else image
    return ";".join(f"{u:.3f},{v:.3f}:{x:g},{y:g}" for (u, v), (x, y) in zip(image, ground))


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    return write_clip(crossing_scene(), tmp_path_factory.mktemp("clip") / "walkers.avi", 10.0, 1.0)


def write_config(tmp_path, **sections):
    data = {"id": 3, "network": "tp", "source": {"uri": "x.avi"},
            "homography": {"matrix": CAMERA.homography.tolist()},
            "zenoh": {"connect": ["tcp/127.0.0.1:9"]}}
    data.update(sections)
    path = tmp_path / "p3.toml"
    path.write_text(to_toml(data))
    return path


def perceive(path, capsys, *extra):
    code = main(["perceiver", "--id", "3", "--config", str(path), *extra])
    return code, capsys.readouterr().err


def test_calibrate_prints_the_table_and_errors(tmp_path, capsys):
    out = tmp_path / "h.toml"
    assert main(["perceiver", "calibrate", "--points", points_arg(), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "from 6 pairs" in text and "reprojection error: rms" in text and "[homography]" in text
    section = HomographySection.model_validate(__import__("tomllib").loads(out.read_text())["homography"])
    np.testing.assert_allclose(GroundHomography(section.matrix).to_ground(pixels()), GROUND, atol=2e-3)
    assert main(["perceiver", "calibrate", "--points", points_arg(), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["pairs"] == 6 and report["rms_px"] < 0.01 and report["rms_m"] < 0.01


def test_calibrate_from_a_pairs_file_with_a_preview(tmp_path, capsys):
    pairs = tmp_path / "pairs.toml"
    pairs.write_text("points = [\n" + "".join(f"  [{u}, {v}, {x}, {y}],\n" for (u, v), (x, y) in
                                              zip(pixels(), GROUND)) + "]\n")
    image = tmp_path / "frame.png"
    cv2.imwrite(str(image), crossing_scene().background())
    preview = tmp_path / "preview.png"
    assert main(["perceiver", "calibrate", "--pairs", str(pairs), "--image", str(image),
                 "--preview", str(preview)]) == 0
    drawn = cv2.imread(str(preview))
    assert drawn.shape == (CAMERA.height, CAMERA.width, 3) and (drawn != cv2.imread(str(image))).any()


@pytest.mark.parametrize("args, message", [
    (["--points", "1,2:3,4;5,6:7"], "--points pair 2 '5,6:7' is not u,v:x,y"),
    (["--points", "0,0:0,0;10,0:1,0;20,0:2,0;30,0:3,0"], "collinear"),
    (["--points", "0,0:0,0;10,0:1,0;10,10:1,1"], "3 point pairs: a homography needs at least 4"),
    (["--pairs", "/nonexistent/pairs.toml"], "--pairs file '/nonexistent/pairs.toml' does not exist"),
    (["--points", "0,0:0,0;10,0:1,0;10,10:1,1;0,10:0,1", "--preview", "x.png"], "--preview needs --image"),
])
def test_calibrate_bad_input_is_one_line(args, message, capsys):
    assert main(["perceiver", "calibrate", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err and err.startswith("acn perceiver calibrate: ")


def test_calibrate_refuses_pixels_outside_the_image(tmp_path, capsys):
    image = tmp_path / "frame.png"
    cv2.imwrite(str(image), np.zeros((100, 100, 3), np.uint8))
    assert main(["perceiver", "calibrate", "--image", str(image), "--points",
                 "0,0:0,0;99,0:1,0;99,99:1,1;0,150:0,1"]) == 2
    assert "pair 4: pixel (0, 150) lies outside the 100×100 image" in capsys.readouterr().err


def test_unopenable_video_is_named(tmp_path, capsys):
    bad = tmp_path / "broken.avi"
    bad.write_text("not a video")
    code, err = perceive(write_config(tmp_path, source={"uri": str(bad)}), capsys)
    assert code == 2 and "[source]" in err and "broken.avi" in err and err.count("\n") == 1
    code, err = perceive(write_config(tmp_path, source={"uri": str(tmp_path / "gone.avi")}), capsys)
    assert code == 2 and "gone.avi' does not exist" in err


def test_degenerate_homography_is_named(tmp_path, capsys, clip):
    line = [[10 * k, 100, k, 0] for k in range(5)]
    code, err = perceive(write_config(tmp_path, source={"uri": str(clip)}, homography={"points": line}), capsys)
    assert code == 2 and "[homography]: the image points are collinear" in err
    singular = [[1, 2, 3], [2, 4, 6], [0, 0, 1]]
    code, err = perceive(write_config(tmp_path, source={"uri": str(clip)}, homography={"matrix": singular}), capsys)
    assert code == 2 and "[homography]: homography is singular" in err


def test_missing_model_file_is_named(tmp_path, capsys, clip):
    path = write_config(tmp_path, source={"uri": str(clip)},
                        detector={"kind": "hog", "model": str(tmp_path / "people.yml")})
    code, err = perceive(path, capsys)
    assert code == 2 and f"[detector]: HOG model file '{tmp_path / 'people.yml'}' does not exist" in err


def test_config_and_id_errors(tmp_path, capsys):
    path = write_config(tmp_path)
    path.write_text(path.read_text().replace("network", "netwrok"))
    code, err = perceive(path, capsys)
    assert code == 2 and "netwrok" in err and "unknown key" in err
    code = main(["perceiver", "--id", "4", "--config", str(write_config(tmp_path))])
    assert code == 2 and "--id 4 does not match id = 3" in capsys.readouterr().err
    assert main(["perceiver"]) == 2 and "--id and --config are required" in capsys.readouterr().err


def test_config_round_trips_through_toml(tmp_path):
    path = write_config(tmp_path, salience={"region": [[0, 0], [1, 0], [1, 1]]})
    cfg = load_toml(PerceiverConfig, path)
    assert cfg.salience.region == [(0, 0), (1, 0), (1, 1)] and cfg.detector.kind == "motion"


def test_config_check_knows_perceiver_configs(tmp_path, capsys):
    path = write_config(tmp_path)
    assert main(["config", "check", str(path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["kind"] == "perceiver"
    path.write_text("fp_hz = 1.0\n" + path.read_text())
    assert main(["config", "check", str(path)]) == 1 and "fp_hz" in capsys.readouterr().err


def test_no_traceback_from_a_real_process(tmp_path):
    result = subprocess.run([sys.executable, "-m", "acn_mw", "perceiver", "--id", "3", "--config",
                             str(write_config(tmp_path, source={"uri": str(tmp_path / "gone.avi")}))],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2 and "Traceback" not in result.stderr and result.stderr.count("\n") == 1


def test_the_deploy_example_is_valid():
    root = Path(__file__).resolve().parents[2]
    cfg = load_toml(PerceiverConfig, root / "deploy" / "perceiver" / "vtest.toml")
    assert cfg.source.uri.endswith(".cache/acn_mw/vtest.avi") and not cfg.source.uri.startswith("~")
    assert len(cfg.homography.points) == 4
