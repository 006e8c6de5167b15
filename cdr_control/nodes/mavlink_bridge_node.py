"""The ``mavlink_bridge`` node (placeholder until its logic lands: it publishes nothing)."""

import sys

from cdr_control.nodes._runner import run_node
from rclpy.node import Node


class PlaceholderNode(Node):
    """Starts, accepts the package's params files, and publishes nothing."""

    def __init__(self) -> None:
        super().__init__('mavlink_bridge', allow_undeclared_parameters=True,
                         automatically_declare_parameters_from_overrides=True)
        self.get_logger().warning('mavlink_bridge: not implemented yet; publishing nothing')


def main(args=None) -> None:
    """Run the node until SIGINT or SIGTERM."""
    sys.exit(run_node(PlaceholderNode, args=args))
