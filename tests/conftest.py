"""Shared fixtures: robots are loaded once per session (example-robot-data loads take ~0.1-1 s)."""

from __future__ import annotations

import functools

import pytest

import vlink


@functools.lru_cache(maxsize=None)
def cached_robot(spec: str, mobile_base: str | None = None) -> vlink.Robot:
    """Load a robot once per test session (callers must not modify it)."""
    return vlink.load_robot(spec, mobile_base=mobile_base)


@pytest.fixture(scope="session")
def planar3() -> vlink.Robot:
    return cached_robot("planar3")


@pytest.fixture(scope="session")
def samm() -> vlink.Robot:
    return cached_robot("samm")


@pytest.fixture(scope="session")
def planar_chain(planar3: vlink.Robot) -> vlink.Chain:
    return vlink.attach_virtual_link(planar3, "camera", kind="planar", fov=120.0, depth_range=(0.05, 5.0))


@pytest.fixture(scope="session")
def samm_chain(samm: vlink.Robot) -> vlink.Chain:
    return vlink.attach_virtual_link(samm, "camera", kind="spatial", fov=(60.0, 45.0), depth_range=(0.3, 4.0))
