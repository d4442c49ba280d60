"""Fixtures of the layer-0 tests: the fake Axis camera of fake_axis.py."""

import importlib.util
import pathlib

import pytest

_spec = importlib.util.spec_from_file_location("fake_axis", pathlib.Path(__file__).with_name("fake_axis.py"))
fake_axis = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fake_axis)


@pytest.fixture
def axis_camera():
    """``axis_camera(**options)`` starts a FakeAxisCamera; all are stopped after the test."""
    started = []

    def start(*args, **kwargs):
        camera = fake_axis.FakeAxisCamera(*args, **kwargs).start()
        started.append(camera)
        return camera

    yield start
    for camera in started:
        camera.stop()
