"""The tactile grasp live on ROS 1: a node that runs the controller against a Kinova arm
through ``kinova-ros``, and a simulated ``kinova-ros`` driver to try it without one.

Importing this package imports no ROS module; :func:`tactile_grasp.ros1._ros.import_rospy`
does, when a node starts. ``python -m tactile_grasp.ros1 --help`` lists the commands.
"""
