"""The ``main()`` shape every executable of the package shares (ros2/demos style)."""

import sys
from typing import Callable, List, Optional

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
import yaml


class StartupError(Exception):
    """A node could not start (an invalid parameter, say); the message is one line."""


def _ignore_unraisable(unraisable) -> None:
    """Drop "Exception ignored in ..." reports of objects collected after a signal stop."""


def run_node(factory: Callable[[], Node], args: Optional[List[str]] = None) -> int:
    """
    Init rclpy, build the node, spin until SIGINT / SIGTERM, clean up, return an exit code.

    rclpy's default signal handlers turn SIGINT and SIGTERM into a context shutdown, so
    ``rclpy.spin`` ends with ``ExternalShutdownException`` (or ``KeyboardInterrupt``): both are
    a clean stop with exit code 0. A ``StartupError`` raised by the factory prints one line on
    stderr and gives exit code 2. A signal that arrives while the node is still being built
    shuts the context down under the constructor; the error that follows is that stop, not a
    fault, and also gives exit code 0. A ``--params-file`` that cannot be read, is not YAML or
    is not a mapping (checked before ``rclpy.init``, whose own error is a traceback), and any
    other argument rcl refuses, print one line and give exit code 2 as well.
    """
    problem = params_file_problem(sys.argv if args is None else args)
    if problem is None:
        try:
            rclpy.init(args=args)
        except Exception as exc:  # noqa: B902 - rcl refused the arguments: one line, exit 2
            problem = ' '.join(str(exc).split())
    if problem is not None:
        print(f'error: {problem}', file=sys.stderr)
        return 2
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
        # The half-built executor or node is collected later and its __del__ can only
        # complain about the context the signal took away: keep the stop quiet.
        sys.unraisablehook = _ignore_unraisable
        # Stopped by SIGINT / SIGTERM during construction: a clean stop.
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


def params_file_problem(argv: List[str]) -> Optional[str]:
    """
    Return a one-line problem with a ``--params-file`` of ``argv``, or None.

    Only what rcl would refuse with a traceback is checked here: a missing value, a file that
    cannot be read, a file that is not YAML or whose top level is not a mapping. The content
    (parameter names and values) is the nodes' and rcl's to check.
    """
    argv = list(argv)
    for i, arg in enumerate(argv):
        if arg != '--params-file':
            continue
        if i + 1 >= len(argv):
            return '--params-file needs a file name'
        path = argv[i + 1]
        try:
            with open(path, encoding='utf-8') as f:
                data = yaml.safe_load(f)
        except OSError as exc:
            return f'params file {path}: cannot read ({exc.strerror or exc})'
        except (yaml.YAMLError, UnicodeDecodeError) as exc:
            first = str(exc).splitlines()[0] if str(exc) else 'syntax error'
            return f'params file {path}: not valid YAML ({first})'
        if not isinstance(data, dict):
            return (f'params file {path}: not a ROS 2 params file (expected '
                    'node_name: ros__parameters: ...)')
    return None
