"""Service definitions (``.srv``) that the node runtime serves and rosbags does not ship: the parameter
services of ``rcl_interfaces``, as ROS 2 Jazzy defines them."""
