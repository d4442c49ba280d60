"""Fixtures of the layer-0 tests: the fake Axis camera of fake_axis.py and the fake ONVIF camera
of fake_onvif.py."""

import importlib.util
import pathlib

import pytest


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, pathlib.Path(__file__).with_name(f"{name}.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


fake_axis = _load("fake_axis")
fake_onvif = _load("fake_onvif")


def _starter(cls):
    started = []

    def start(*args, **kwargs):
        camera = cls(*args, **kwargs).start()
        started.append(camera)
        return camera

    return start, started


@pytest.fixture
def axis_camera():
    """``axis_camera(**options)`` starts a FakeAxisCamera; all are stopped after the test."""
    start, started = _starter(fake_axis.FakeAxisCamera)
    yield start
    for camera in started:
        camera.stop()


@pytest.fixture
def onvif_camera():
    """``onvif_camera(**options)`` starts a FakeOnvifCamera; all are stopped after the test."""
    start, started = _starter(fake_onvif.FakeOnvifCamera)
    yield start
    for camera in started:
        camera.stop()
