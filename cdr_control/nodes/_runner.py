"""The ``main()`` shape every executable of the package shares (ros2/demos style)."""

import signal
import sys
import time
from typing import Callable, List, Optional

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
import yaml


class StartupError(Exception):
    """A node could not start (an invalid parameter, say); the message is one line."""


STOP_SIGNALS = frozenset((signal.SIGINT, signal.SIGTERM))
"""The signals that stop a node."""

_stop_signals_held = False


def hold_stop_signals() -> None:
    """
    Block SIGINT and SIGTERM until ``run_node`` has let rclpy install its handlers.

    A signal that arrives in between stays pending and is then delivered to rclpy's handler:
    a clean stop instead of the default action (a kill with the signal's status).
    """
    global _stop_signals_held
    signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    _stop_signals_held = True


def release_stop_signals() -> None:
    """Unblock the signals :func:`hold_stop_signals` blocked (nothing if it was not called)."""
    global _stop_signals_held
    if _stop_signals_held:
        _stop_signals_held = False
        signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)


SIGNAL_STOP_GRACE = 1.0
"""Seconds an error may precede the context shutdown of the signal that caused it."""


def _context_outlives(grace: float) -> bool:
    """
    Return True when the rclpy context is still up ``grace`` seconds from now.

    rclpy's SIGINT handler raises ``KeyboardInterrupt`` in the main thread at once but shuts
    the context down from its own thread a moment later. A ``KeyboardInterrupt`` raised inside
    a pybind11 conversion surfaces as a ``RuntimeError`` ("Unable to convert call argument")
    while ``rclpy.ok()`` is still True: waiting briefly tells that signal stop from a fault.
    """
    deadline = time.monotonic() + grace
    while rclpy.ok():
        if time.monotonic() >= deadline:
            return True
        time.sleep(0.01)
    return False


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
    other argument rcl refuses, print one line and give exit code 2 as well. Signals held by
    :func:`hold_stop_signals` (the console-script entry points) are released after
    ``rclpy.init``.
    """
    problem = params_file_problem(sys.argv if args is None else args)
    if problem is None:
        try:
            rclpy.init(args=args)
        except Exception as exc:  # noqa: B902 - rcl refused the arguments: one line, exit 2
            problem = ' '.join(str(exc).split())
    node = None
    code = 0
    try:
        # rclpy's handlers are in place (or start-up failed): a pending signal is delivered
        # now, inside the try.
        release_stop_signals()
        if problem is not None:
            print(f'error: {problem}', file=sys.stderr)
            return 2
        node = factory()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except StartupError as exc:
        print(f'error: {exc}', file=sys.stderr)
        code = 2
    except Exception:
        if _context_outlives(SIGNAL_STOP_GRACE):
            raise
        # The half-built executor or node is collected later and its __del__ can only
        # complain about the context the signal took away: keep the stop quiet.
        sys.unraisablehook = _ignore_unraisable
        # Stopped by SIGINT / SIGTERM during construction or a callback: a clean stop.
    finally:
        if node is not None:
            node.destroy_node()
        try:
            rclpy.try_shutdown()
        except Exception:  # noqa: B902 - RCLError: rclpy's signal thread shut it down meanwhile
            if rclpy.ok():
                raise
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
