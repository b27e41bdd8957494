# rosdep keys for the two PyPI packages that rosdistro does not define (its rosdep/python.yaml
# has mcap-ros2-support, not mcap itself, and no rerun-sdk; checked at ros/rosdistro 8468e88,
# 2026-08-22). Register this file once, then resolve the package's keys as usual:
#   echo "yaml file://$PWD/rosdep/aeroelastic_ros.yaml" \
#     | sudo tee /etc/ros/rosdep/sources.list.d/50-aeroelastic_ros.list
#   rosdep update && rosdep install --from-paths src --ignore-src -y
# (pip installs the newest release; requirements.txt pins the versions the tests ran with.)
python3-mcap-pip:
  debian:
    pip:
      packages: [mcap]
  fedora:
    pip:
      packages: [mcap]
  osx:
    pip:
      packages: [mcap]
  ubuntu:
    pip:
      packages: [mcap]
python3-rerun-sdk-pip:
  debian:
    pip:
      packages: [rerun-sdk]
  fedora:
    pip:
      packages: [rerun-sdk]
  osx:
    pip:
      packages: [rerun-sdk]
  ubuntu:
    pip:
      packages: [rerun-sdk]
