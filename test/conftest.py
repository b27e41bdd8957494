"""Shared test set-up: every test session gets its own DDS domain on loopback only, and the tests
that depend on DDS timing (``DDS_MODULES``) are marked ``dds`` and rerun once on failure."""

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

# The test modules that use rclpy over DDS or start node processes: their outcome can depend on
# discovery and pacing under load on a shared 2-core machine, so a failure is rerun once (after
# 2 s; pytest's closing line counts them as "N rerun"). Every other test is deterministic and
# gets no rerun. A new module that talks DDS or starts a node belongs here.
DDS_MODULES = frozenset({
    "test_bag_crash", "test_bag_definitions", "test_bench_smoke", "test_bridge_viewer",
    "test_colcon", "test_ctrl_c", "test_flight_test", "test_flight_test_lco",
    "test_flutter_monitor_node",
    "test_instrument_dds", "test_launcher", "test_no_arguments", "test_offline_live",
    "test_msgs",
    "test_pulse_injector", "test_recorder", "test_recorder_sim_time", "test_replay",
    "test_rerun_bridge", "test_robustness_config", "test_robustness_events",
    "test_robustness_exposure", "test_robustness_faults", "test_robustness_flood",
    "test_robustness_input", "test_robustness_numerics", "test_robustness_restart",
    "test_robustness_runtime_params", "test_robustness_security", "test_robustness_signals",
    "test_robustness_startup", "test_robustness_stop", "test_run_arguments",
    "test_simulator_node", "test_telemetry_cdr", "test_two_wings", "test_bag_names",
    "test_loss_loud", "test_readme_commands", "test_section_markers",
    "test_robustness_files", "test_robustness_early_signals", "test_robustness_bags",
    "test_turbulence_node",
    "test_robustness_bridge_disk",
})  # fmt: skip
_absent = sorted(m for m in DDS_MODULES if not os.path.isfile(f"{ROOT}/test/{m}.py"))
assert not _absent, f"conftest.DDS_MODULES names modules that do not exist: {_absent}"


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.path.stem in DDS_MODULES:
            item.add_marker(pytest.mark.dds)
            item.add_marker(pytest.mark.flaky(reruns=1, reruns_delay=2))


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
