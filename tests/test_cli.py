"""The command line as a user runs it: real processes, real files."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from acn_mw.commands import COMMANDS, main

ROOT = Path(__file__).resolve().parents[1]


def acn(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "acn_mw", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=120)


def test_help_lists_commands():
    result = acn("--help")
    assert result.returncode == 0
    for name, (first, _) in COMMANDS.items():
        assert f"    {name} " in result.stdout or f"    {name}\n" in result.stdout, name


def every_command() -> list[list[str]]:
    out = []
    for name, (first, second) in COMMANDS.items():
        out += [[name, member] for member in second] if isinstance(second, dict) else [[name]]
    return out


@pytest.mark.parametrize("words", every_command(), ids=" ".join)
def test_every_command_answers_help(words, capsys):
    """Each command module builds its arguments: ``acn … --help`` prints its own usage, exit 0."""
    with pytest.raises(SystemExit) as done:
        main([*words, "--help"])
    assert done.value.code == 0
    assert capsys.readouterr().out.startswith(f"usage: acn {' '.join(words)}")


def test_committed_grid3x3_is_valid(capsys):
    for name in [f"cam{k}.toml" for k in range(9)] + ["world.toml"]:
        assert main(["config", "check", str(ROOT / "deploy" / "grid3x3" / name)]) == 0, capsys.readouterr().err
        assert capsys.readouterr().out.strip() == "ok"


def test_committed_grid3x3_is_the_generator_output(tmp_path):
    assert acn("config", "grid", "3x3", "--out", str(tmp_path)).returncode == 0
    for path in (ROOT / "deploy" / "grid3x3").iterdir():
        assert (tmp_path / path.name).read_text() == path.read_text(), path.name


def test_misspelt_key_fails_and_names_it(tmp_path):
    bad = tmp_path / "cam4.toml"
    shutil.copy(ROOT / "deploy" / "grid3x3" / "cam4.toml", bad)
    bad.write_text(bad.read_text().replace("acceleration_m_s2", "acceleration_m_s"))
    result = acn("config", "check", str(bad))
    assert result.returncode == 1
    assert "actuation.acceleration_m_s" in result.stderr
    assert "unknown key" in result.stderr


def test_grid_flags_refused_by_name(tmp_path):
    result = acn("config", "grid", "3x3", "--out", str(tmp_path), "--loss-c2c", "1.5")
    assert result.returncode == 2
    assert "--loss-c2c = 1.5" in result.stderr
    result = acn("config", "grid", "3by3", "--out", str(tmp_path))
    assert result.returncode == 2 and "3by3" in result.stderr


def test_a_zoom_on_mobile_cameras_is_refused_in_one_line():
    """Found in review: the scenario passed, then every camera's config raised a traceback."""
    result = acn("sim", "--grid", "3x3", "--set", "quality.zoom_max=3", "--duration", "10", "--warmup", "0")
    assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr
    assert "quality.zoom_max = 3: only a pan/tilt head zooms" in result.stderr


def test_a_bad_grid_flag_says_what_is_wrong():
    result = acn("sim", "--grid", "3x4")
    assert result.returncode == 2 and "--grid: grid '3x4' is not square" in result.stderr, result.stderr


def test_ci_runs_the_readme_test_command():
    readme = (ROOT / "README.md").read_text()
    quick = readme.split("## Quick start", 1)[1].split("## ", 1)[0]
    commands = [block.strip() for block in quick.split("```sh")[1:]]
    commands = [c.split("```", 1)[0].strip() for c in commands]
    assert len(commands) == 2, "the Quick start holds exactly two commands"
    assert commands[1] in (ROOT / ".ci" / "run").read_text()


def test_wire_imports_as_documented():
    result = subprocess.run(
        [sys.executable, "-c", "from acn_mw.layer1_comm.wire import Heartbeat, TIM; "
         "print(Heartbeat.STRUCT.size, TIM.STRUCT.size)"], capture_output=True, text=True)
    assert result.stdout.split() == ["40", "30"]
