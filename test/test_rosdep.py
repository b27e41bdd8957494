"""package.xml's dependencies are rosdep keys that exist: ROS packages released in Jazzy, keys of
rosdistro's rosdep files, or keys this package defines in rosdep/aeroelastic_ros.yaml (the
README says how to register it). The lists below were read from ros/rosdistro at 8468e88
(2026-08-22): jazzy/distribution.yaml and rosdep/python.yaml; rosdep 0.27 resolved every key
for ubuntu:noble against those files plus the shipped one (by hand, not in CI).
"""

from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
JAZZY_PACKAGES = {  # released in jazzy/distribution.yaml (package: repository)
    "rclpy": "rclpy", "std_msgs": "common_interfaces", "std_srvs": "common_interfaces",
    "sensor_msgs": "common_interfaces", "geometry_msgs": "common_interfaces",
    "diagnostic_msgs": "common_interfaces", "rosgraph_msgs": "rcl_interfaces",
    "rcl_interfaces": "rcl_interfaces", "builtin_interfaces": "rcl_interfaces",
    "ament_index_python": "ament_index", "launch": "launch", "launch_ros": "launch_ros",
    "ros2launch": "launch_ros",
    "ament_cmake": "ament_cmake", "rosidl_default_generators": "rosidl_defaults",
    "rosidl_default_runtime": "rosidl_defaults",
}  # fmt: skip
ROSDEP_PYTHON = {  # keys of rosdep/python.yaml and what they install on ubuntu
    "python3-numpy": "apt python3-numpy", "python3-scipy": "apt python3-scipy",
    "python3-yaml": "apt python3-yaml", "python3-pytest": "apt python3-pytest",
    "python3-hypothesis": "apt python3-hypothesis", "mcap-ros2-support": "pip mcap-ros2-support",
    "python3-rosbags-pip": "pip rosbags",
}  # fmt: skip
SHIPPED = ROOT / "rosdep" / "aeroelastic_ros.yaml"
IN_REPOSITORY = {"aeroelastic_msgs": ROOT / "interfaces" / "aeroelastic_msgs" / "package.xml"}
"""Packages of this repository: ``rosdep install --from-paths ... --ignore-src`` skips them."""


def _keys(package_xml=ROOT / "package.xml") -> list[str]:
    from catkin_pkg.package import parse_package

    pkg = parse_package(str(package_xml))
    deps = (pkg.build_depends + pkg.buildtool_depends + pkg.build_export_depends
            + pkg.exec_depends + pkg.test_depends + pkg.doc_depends)  # fmt: skip
    return [d.name for d in deps]


def test_every_key_is_released_in_jazzy_in_rosdistro_or_shipped():
    shipped = yaml.safe_load(SHIPPED.read_text())
    keys = _keys()
    assert len(keys) == len(set(keys))
    known = {*JAZZY_PACKAGES, *ROSDEP_PYTHON, *shipped, *IN_REPOSITORY}
    unknown = [k for k in keys if k not in known]
    assert unknown == []
    for xml in IN_REPOSITORY.values():  # and the interface package's own keys
        assert [k for k in _keys(xml) if k not in known] == []
    assert not set(shipped) & {*JAZZY_PACKAGES, *ROSDEP_PYTHON}  # only what rosdistro lacks
    assert set(shipped) <= set(keys)  # and nothing the package does not use


def test_the_shipped_keys_install_the_pinned_pypi_packages():
    shipped = yaml.safe_load(SHIPPED.read_text())
    pins = {ln.split("==")[0].strip().lower() for ln in (ROOT / "requirements.txt").read_text()
            .splitlines() if "==" in ln and not ln.lstrip().startswith("#")}  # fmt: skip
    for key, by_os in shipped.items():
        assert key.startswith("python3-") and key.endswith("-pip"), key  # rosdistro's convention
        assert {"ubuntu", "debian"} <= set(by_os), key
        names = {tuple(rule["pip"]["packages"]) for rule in by_os.values()}
        assert len(names) == 1 and all(n.lower() in pins for n in next(iter(names))), (key, names)
    rosdistro_pip = {v.split()[1] for v in ROSDEP_PYTHON.values() if v.startswith("pip")}
    assert rosdistro_pip <= pins  # mcap-ros2-support and rosbags, pinned too


def test_readme_registers_the_shipped_source():
    text = (ROOT / "README.md").read_text()
    assert 'echo "yaml file://$PWD/rosdep/aeroelastic_ros.yaml"' in text
    assert "/etc/ros/rosdep/sources.list.d/" in text and "rosdep update" in text
