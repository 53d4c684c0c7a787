"""Conversions between bridge_sim's numpy state and ROS 2 messages, MCAP files and Rerun."""
