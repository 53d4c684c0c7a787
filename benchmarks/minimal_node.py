"""The minimal rclpy node bench_node compares the bridge node against (issue 29.1).

    python benchmarks/minimal_node.py --rate 200

A SingleThreadedExecutor and one wall-clock timer that publishes one 129-value
std_msgs/Float64MultiArray on deck/displacement and one std_msgs/Float64 on
deck/modal_amplitude per tick: the least a node that streams the deck can do in rclpy.
``--executor events`` spins rclpy's EventsExecutor instead: the floor of what the
executor costs a node that does nothing else (bench_node prints it beside the rest).
Runs until SIGINT or SIGTERM.
"""
from __future__ import annotations

import argparse

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import Float64, Float64MultiArray


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--rate', type=float, default=50.0, help='ticks per second')
    ap.add_argument('--executor', choices=('single', 'events'), default='single',
                    help='SingleThreadedExecutor (default, the comparison of issue 29.1) '
                    "or rclpy.experimental's EventsExecutor")
    args = ap.parse_args()
    rclpy.init()
    node = Node('minimal_bridge')
    arr = node.create_publisher(Float64MultiArray, 'deck/displacement', 10)
    one = node.create_publisher(Float64, 'deck/modal_amplitude', 10)
    msg = Float64MultiArray(data=[0.0] * 129)
    k = [0]

    def tick():
        k[0] += 1
        msg.data[0] = float(k[0])
        arr.publish(msg)
        one.publish(Float64(data=float(k[0])))

    node.create_timer(1.0 / args.rate, tick)
    if args.executor == 'events':
        from rclpy.experimental import EventsExecutor

        ex = EventsExecutor()
    else:
        ex = SingleThreadedExecutor()
    ex.add_node(node)
    try:
        if args.executor == 'events':  # as the bridge node spins it (ros.lifecycle): rclpy
            while rclpy.ok():  # 7.1.6's EventsExecutor.spin() never runs the timer here
                ex.spin_once(timeout_sec=0.05)
        else:
            ex.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
