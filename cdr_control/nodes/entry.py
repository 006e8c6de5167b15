"""
Console-script entry points of the package's executables.

Importing rclpy and the node modules takes most of a second (seconds on a loaded machine).
A SIGINT or SIGTERM that arrives in that window would otherwise print a KeyboardInterrupt
traceback or kill the process with the signal's status. Each entry point here first makes
both signals a quiet ``exit 0``, imports the node module, then blocks both signals, gives
their handlers back and runs the node's ``main``. ``run_node`` unblocks them once
``rclpy.init`` has installed rclpy's own handlers, so a signal that arrives between the import
and ``rclpy.init`` waits for those handlers (a clean stop) instead of meeting the default
action (a kill with the signal's status).
"""

import importlib
import os
import signal
import sys


def _quiet_exit(signum, frame):
    # Nothing is open yet (no rclpy context, no node): leave at once. Raising SystemExit here
    # could surface inside an extension module's import as a chained traceback.
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)


def _launch(module: str) -> None:
    previous_int = signal.signal(signal.SIGINT, _quiet_exit)
    previous_term = signal.signal(signal.SIGTERM, _quiet_exit)
    if os.environ.get('CDR_ANNOUNCE_START'):
        # Lets a test signal the process inside the guarded window deterministically.
        print('cdr: entry point started', file=sys.stderr, flush=True)
    node_module = importlib.import_module(module)
    # Imported by the node module already: a dictionary look-up, not a second import.
    from cdr_control.nodes import _runner
    _runner.hold_stop_signals()
    signal.signal(signal.SIGINT, previous_int)
    signal.signal(signal.SIGTERM, previous_term)
    node_module.main()


def guidance() -> None:
    """Run the ``guidance`` node."""
    _launch('cdr_control.nodes.guidance_node')


def speed_controller() -> None:
    """Run the ``speed_controller`` node."""
    _launch('cdr_control.nodes.speed_controller_node')


def yaw_rate_controller() -> None:
    """Run the ``yaw_rate_controller`` node."""
    _launch('cdr_control.nodes.yaw_rate_controller_node')


def terrain_manager() -> None:
    """Run the ``terrain_manager`` node."""
    _launch('cdr_control.nodes.terrain_manager_node')


def mavlink_bridge() -> None:
    """Run the ``mavlink_bridge`` node."""
    _launch('cdr_control.nodes.mavlink_bridge_node')


def plant() -> None:
    """Run the simulated plant node."""
    _launch('cdr_sim.plant_node')
