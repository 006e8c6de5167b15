"""The ``main()`` shape every executable of the package shares (ros2/demos style)."""

import sys
from typing import Callable, List, Optional

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node


class StartupError(Exception):
    """A node could not start (an invalid parameter, say); the message is one line."""


def run_node(factory: Callable[[], Node], args: Optional[List[str]] = None) -> int:
    """
    Init rclpy, build the node, spin until SIGINT / SIGTERM, clean up, return an exit code.

    rclpy's default signal handlers turn SIGINT and SIGTERM into a context shutdown, so
    ``rclpy.spin`` ends with ``ExternalShutdownException`` (or ``KeyboardInterrupt``): both are
    a clean stop with exit code 0. A ``StartupError`` raised by the factory prints one line on
    stderr and gives exit code 2. A signal that arrives while the node is still being built
    shuts the context down under the constructor; the error that follows is that stop, not a
    fault, and also gives exit code 0.
    """
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = factory()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except StartupError as exc:
        print(f'error: {exc}', file=sys.stderr)
        code = 2
    except Exception:
        if rclpy.ok():
            raise
        # Stopped by SIGINT / SIGTERM during construction: a clean stop.
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code
