"""Shared test set-up: every test session gets its own DDS domain on loopback only."""

import os
import sys
import zlib

import pytest

# A private domain per pytest process: tests of other sessions on this host never see ours.
# Only 1-101: the RTPS ports (7400 + 250·d + ...) of domains 102-214 lie in Linux's ephemeral
# range (32768-60999), where any socket of any process may already hold them (the ROS 2 docs'
# advice); the benchmarks use 215-232, above that range.
DOMAINS = 101
os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % DOMAINS))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # small matrices; children inherit it

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CONFIG = os.path.join(ROOT, "config")


_BASE_DOMAIN = int(os.environ["ROS_DOMAIN_ID"])


@pytest.fixture(scope="module", autouse=True)
def _module_domain(request):
    """Each test module on its own DDS domain (derived from the session's), so a late message or
    a slow-to-die process of one module never reaches the next."""
    offset = zlib.crc32(request.module.__name__.encode()) % (DOMAINS - 1)
    os.environ["ROS_DOMAIN_ID"] = str(1 + (_BASE_DOMAIN - 1 + offset) % DOMAINS)
    yield
    os.environ["ROS_DOMAIN_ID"] = str(_BASE_DOMAIN)


@pytest.fixture(scope="session")
def config_dir():
    return CONFIG


@pytest.fixture
def ros_env(tmp_path):
    """Environment for child processes: same private domain, loopback only, logs in tmp."""
    env = dict(os.environ)
    env["ROS_LOG_DIR"] = str(tmp_path / "ros_log")
    env["PYTHONUNBUFFERED"] = "1"
    return env
