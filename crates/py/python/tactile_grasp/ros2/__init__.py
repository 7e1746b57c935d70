"""ROS 2 nodes around the native estimator and live loop (rclpy from PyPI: the ``ros2`` extra).

``python -m tactile_grasp.ros2 estimator | controller | sim-arm`` (see :mod:`.estimator`,
:mod:`.controller`, :mod:`.sim_arm`). ROS 2 is imported only when a node starts
(:func:`tactile_grasp.ros2._rclpy.import_rclpy`), never by ``import tactile_grasp``.
"""
