#!/usr/bin/env bash
# Installs the ROS 1 stack that the live node and the simulated kinova-ros driver
# (tactile_grasp.ros1) run on: Debian's packages of ROS Noetic's code base (ros_comm 1.15), a
# real rosmaster, rospy and actionlib. Nothing is built. kinova_msgs is not packaged: the package
# defines those messages itself (tactile_grasp/ros1/kinova_msgs.py).
#
# Idempotent: exits at once when everything imports. Needs root (apt-get) otherwise; without it,
# prints the command to run and fails.
set -euo pipefail

packages=(
  python3-rospy python3-rosmaster python3-rostopic python3-rosservice python3-genpy
  python3-std-msgs python3-std-srvs python3-sensor-msgs python3-geometry-msgs
  python3-actionlib python3-actionlib-msgs
)

# Debian's python3 is the interpreter these packages are built for; tactile_grasp's own
# interpreter reaches them through tactile_grasp/ros1/_ros.py.
have_ros() {
  command -v rosmaster > /dev/null &&
    /usr/bin/python3 -c 'import rospy, actionlib, genpy, std_msgs.msg, std_srvs.srv, sensor_msgs.msg, geometry_msgs.msg, actionlib_msgs.msg' 2> /dev/null
}

if have_ros; then
  echo "   ROS 1 (rospy $(/usr/bin/python3 -c 'import rospy, importlib.metadata as m; print(m.version("rospy"))' 2> /dev/null || echo 1.15)): already installed"
  exit 0
fi
if [ "$(id -u)" != 0 ]; then
  echo "ROS 1 is not installed; as root, run: apt-get install -y ${packages[*]}" >&2
  exit 1
fi
export DEBIAN_FRONTEND=noninteractive
echo "   apt-get install ${packages[*]}"
# A fresh machine may have no package lists yet: update only when the install cannot find them.
if ! apt-get install -y -q --no-install-recommends "${packages[@]}" > /tmp/tg-install-ros1.log 2>&1; then
  apt-get update -q > /dev/null
  apt-get install -y -q --no-install-recommends "${packages[@]}" > /tmp/tg-install-ros1.log 2>&1 ||
    { cat /tmp/tg-install-ros1.log >&2; exit 1; }
fi
have_ros || { echo "ROS 1 installed but rospy or rosmaster is still missing" >&2; exit 1; }
echo "   ROS 1 installed"
