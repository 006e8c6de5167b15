# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""
Record the contract topics of a run to MCAP and to one CSV file per topic.

The MCAP file (``topics.mcap``, ROS 2 profile, CDR-encoded messages with their ``ros2msg``
schemas) opens in Foxglove and in any MCAP reader; it is written with the ``mcap`` package, and
``mcap-ros2-support`` reads it back. The CSV files carry the fields the run report needs, one
row per message, with ``t`` the receive time on the recorder's clock (sim time when the graph
runs with ``use_sim_time``) and ``stamp`` the header stamp where the message has one.

Used in-process by ``cdr_sim.run_mission`` (``Recorder(node, out_dir)``) or on its own::

    python -m cdr_sim.recorder --out DIR [--duration S] [--use-sim-time]
"""

import argparse
import csv
import importlib
import math
import os
import re
import sys
import time

from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import CompressionType, Writer as McapWriter
import rclpy
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

# The topics of the contract (docs/architecture.md) with their types; the guidance progress
# topic is recorded too when present.
CONTRACT_TOPICS = {
    'odom': 'nav_msgs/msg/Odometry',
    'waypoints': 'nav_msgs/msg/Path',
    'setpoint/pose': 'geometry_msgs/msg/PoseStamped',
    'setpoint/twist': 'geometry_msgs/msg/TwistStamped',
    'cmd/thrust': 'geometry_msgs/msg/WrenchStamped',
    'cmd/torque': 'geometry_msgs/msg/WrenchStamped',
    'terrain/mode': 'std_msgs/msg/String',
    'terrain/request': 'std_msgs/msg/String',
    '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
    'sim/terrain': 'std_msgs/msg/String',
    'imu/data': 'sensor_msgs/msg/Imu',
    'guidance/progress': 'std_msgs/msg/String',
}

BUILTIN_TYPES = {
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring', 'time', 'duration',
}
_IDL_TO_MSG = {
    'boolean': 'bool', 'octet': 'byte', 'double': 'float64', 'float': 'float32',
    'long double': 'float64',
}
_SEPARATOR = '=' * 80


def csv_name(topic):
    """Return the CSV file name of a topic: ``setpoint/pose`` -> ``setpoint_pose.csv``."""
    name = topic.strip('/').replace('/', '_')
    return (name or 'root') + '.csv'


def import_message(type_name):
    """Import a message class from ``pkg/msg/Type`` (or ``pkg/Type``)."""
    parts = type_name.split('/')
    if len(parts) == 2:
        parts = [parts[0], 'msg', parts[1]]
    if len(parts) != 3 or not all(parts):
        raise ValueError(f'not a message type name: {type_name!r}')
    module = importlib.import_module(f'{parts[0]}.{parts[1]}')
    return getattr(module, parts[2])


def _share_prefixes(package):
    """Yield install prefixes that may hold ``share/<package>/msg``."""
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix:
            yield prefix
    try:
        module = importlib.import_module(package)
        # <prefix>/lib/pythonX.Y/site-packages/<package>/__init__.py
        path = os.path.dirname(os.path.abspath(module.__file__))
        yield os.path.normpath(os.path.join(path, '..', '..', '..', '..'))
    except (ImportError, TypeError):
        pass
    yield sys.prefix


def _msg_file_text(package, name):
    for prefix in _share_prefixes(package):
        path = os.path.join(prefix, 'share', package, 'msg', name + '.msg')
        if os.path.isfile(path):
            with open(path, encoding='utf-8') as f:
                return f.read()
    return None


def _idl_type_to_msg(idl):
    """Turn one ``get_fields_and_field_types()`` entry into .msg syntax."""
    match = re.fullmatch(r'sequence<(.+?)(?:, (\d+))?>', idl)
    if match:
        inner = _idl_type_to_msg(match.group(1))
        return inner + (f'[<={match.group(2)}]' if match.group(2) else '[]')
    match = re.fullmatch(r'(.+)\[(\d+)\]', idl)
    if match:
        return _idl_type_to_msg(match.group(1)) + f'[{match.group(2)}]'
    match = re.fullmatch(r'(w?string)<(\d+)>', idl)
    if match:
        return f'{match.group(1)}<={match.group(2)}'
    return _IDL_TO_MSG.get(idl, idl)


def _generated_msg_text(package, name):
    cls = import_message(f'{package}/msg/{name}')
    lines = [f'{_idl_type_to_msg(t)} {f}' for f, t in cls.get_fields_and_field_types().items()]
    return '\n'.join(lines) + '\n'


def _dependencies(text, package):
    deps = []
    for line in text.splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        tokens = line.split()
        if len(tokens) < 2 or '=' in tokens[1]:
            continue  # a constant, or not a field
        base = re.sub(r'\[.*\]$', '', tokens[0])
        base = re.sub(r'<=\d+$', '', base)
        if base in BUILTIN_TYPES:
            continue
        if '/' in base:
            parts = base.split('/')
            deps.append((parts[0], parts[-1]))
        elif base == 'Header':
            deps.append(('std_msgs', 'Header'))
        else:
            deps.append((package, base))
    return deps


def message_definition(type_name):
    """
    Return the ``ros2msg`` schema text of a message type (the format rosbag2 writes to MCAP).

    The type's own .msg text comes first, then every type it depends on (depth first, each
    once) after a line of 80 ``=`` and a ``MSG: pkg/Type`` line. The .msg files come from the
    install space; where one is missing the text is generated from the Python class.
    """
    parts = type_name.split('/')
    package, name = parts[0], parts[-1]
    seen = set()
    chunks = []

    def visit(pkg, msg, top):
        key = f'{pkg}/{msg}'
        if key in seen:
            return
        seen.add(key)
        text = _msg_file_text(pkg, msg)
        if text is None:
            text = _generated_msg_text(pkg, msg)
        chunks.append(text if top else f'{_SEPARATOR}\nMSG: {key}\n{text}')
        for dep in _dependencies(text, pkg):
            visit(dep[0], dep[1], False)

    visit(package, name, True)
    return '\n'.join(c.rstrip('\n') for c in chunks) + '\n'


def _stamp(msg):
    header = getattr(msg, 'header', None)
    if header is None:
        return ''
    return header.stamp.sec + header.stamp.nanosec * 1e-9


def _yaw(q):
    siny = 2.0 * (q.w * q.z + q.x * q.y)
    cosy = 1.0 - 2.0 * (q.y * q.y + q.z * q.z)
    return math.atan2(siny, cosy)


def _rows_odometry(msg):
    p = msg.pose.pose.position
    tw = msg.twist.twist
    return [[p.x, p.y, p.z, _yaw(msg.pose.pose.orientation),
             tw.linear.x, tw.linear.y, tw.angular.z]]


def _rows_path(msg):
    return [[i, ps.pose.position.x, ps.pose.position.y] for i, ps in enumerate(msg.poses)]


def _rows_pose(msg):
    p = msg.pose.position
    return [[p.x, p.y, _yaw(msg.pose.orientation)]]


def _rows_twist(msg):
    tw = msg.twist
    return [[tw.linear.x, tw.linear.y, tw.angular.z]]


def _rows_wrench(msg):
    w = msg.wrench
    return [[w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z]]


def _rows_data(msg):
    return [[msg.data]]


def _rows_diagnostics(msg):
    rows = []
    for status in msg.status:
        level = status.level if isinstance(status.level, int) else ord(status.level)
        if not status.values:
            rows.append([status.name, level, status.message, '', ''])
        for kv in status.values:
            rows.append([status.name, level, status.message, kv.key, kv.value])
    return rows


def _rows_imu(msg):
    q = msg.orientation
    return [[_yaw(q), msg.angular_velocity.z, msg.linear_acceleration.x,
             msg.linear_acceleration.y]]


# type -> (columns after t and stamp, row function returning a list of rows)
CSV_LAYOUTS = {
    'nav_msgs/msg/Odometry': (['x', 'y', 'z', 'yaw', 'u', 'v', 'r'], _rows_odometry),
    'nav_msgs/msg/Path': (['index', 'x', 'y'], _rows_path),
    'geometry_msgs/msg/PoseStamped': (['x', 'y', 'yaw'], _rows_pose),
    'geometry_msgs/msg/TwistStamped': (['vx', 'vy', 'wz'], _rows_twist),
    'geometry_msgs/msg/WrenchStamped': (['fx', 'fy', 'fz', 'tx', 'ty', 'tz'], _rows_wrench),
    'std_msgs/msg/String': (['data'], _rows_data),
    'std_msgs/msg/Int32': (['data'], _rows_data),
    'std_msgs/msg/Bool': (['data'], _rows_data),
    'std_msgs/msg/Float64': (['data'], _rows_data),
    'diagnostic_msgs/msg/DiagnosticArray': (['name', 'level', 'message', 'key', 'value'],
                                            _rows_diagnostics),
    'sensor_msgs/msg/Imu': (['yaw', 'wz', 'ax', 'ay'], _rows_imu),
}


def qos_for_publishers(infos, depth=200):
    """
    Return a subscription QoS compatible with every publisher in ``infos``.

    Reliable when all publishers are reliable (else best effort, which matches both), transient
    local when all are transient local (so a latched mission or mode is received).
    """
    reliable = bool(infos) and all(
        i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
    latched = bool(infos) and all(
        i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
    return QoSProfile(
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


class _TopicLog:
    """The CSV file and the MCAP channel of one topic."""

    def __init__(self, topic, type_name, out_dir, writer):
        self.topic = topic
        self.type_name = type_name
        self.cls = import_message(type_name)
        self.count = 0
        columns, self.rows = CSV_LAYOUTS.get(type_name, ([], None))
        self.path = os.path.join(out_dir, csv_name(topic))
        self.file = open(self.path, 'w', newline='', encoding='utf-8')
        self.csv = csv.writer(self.file)
        self.csv.writerow(['t', 'stamp'] + columns)
        schema_id = writer.register_schema(
            name=type_name, encoding=SchemaEncoding.ROS2,
            data=message_definition(type_name).encode())
        self.channel_id = writer.register_channel(
            topic=topic if topic.startswith('/') else '/' + topic,
            message_encoding=MessageEncoding.CDR, schema_id=schema_id)

    def close(self):
        self.file.close()


class Recorder:
    """
    Subscribe to the contract topics on ``node`` and log every message to MCAP and CSV.

    Subscriptions are made once a topic has a publisher, with a QoS matching the publishers
    (rosbag2's approach), and are checked again on each ``poll()``. ``t`` is the node clock's
    time at receipt (sim time when ``node`` uses sim time). Call ``close()`` to finish the files.

    Parameters
    ----------
    node : rclpy.node.Node
        The node that owns the subscriptions (spun by the caller).
    out_dir : str
        Folder for ``topics.mcap`` and ``csv/<topic>.csv``.
    topics : dict, optional
        Topic name -> type name (``pkg/msg/Type``); the contract topics by default.

    """

    def __init__(self, node, out_dir, topics=None):
        self.node = node
        self.out_dir = out_dir
        self.topics = dict(CONTRACT_TOPICS if topics is None else topics)
        self.csv_dir = os.path.join(out_dir, 'csv')
        os.makedirs(self.csv_dir, exist_ok=True)
        self.mcap_path = os.path.join(out_dir, 'topics.mcap')
        self._mcap_file = open(self.mcap_path, 'wb')
        self._writer = McapWriter(self._mcap_file, compression=CompressionType.ZSTD)
        self._writer.start(profile='ros2', library='cdr_control recorder')
        self._logs = {}
        self._subs = {}
        self._closed = False
        self.listeners = []
        self.poll()

    def poll(self):
        """Subscribe to every wanted topic that has gained a publisher since the last poll."""
        if self._closed:
            return
        for topic, type_name in self.topics.items():
            if topic in self._subs:
                continue
            name = self.node.resolve_topic_name(topic)
            infos = self.node.get_publishers_info_by_topic(name)
            if not infos:
                continue
            qos = qos_for_publishers(infos)
            log = _TopicLog(topic, type_name, self.csv_dir, self._writer)
            self._logs[topic] = log
            self._subs[topic] = self.node.create_subscription(
                log.cls, topic, lambda data, lg=log: self._on_message(lg, data), qos, raw=True)

    def _on_message(self, log, data):
        if self._closed:
            return
        now_ns = self.node.get_clock().now().nanoseconds
        self._writer.add_message(channel_id=log.channel_id, log_time=now_ns,
                                 publish_time=now_ns, data=data, sequence=log.count)
        log.count += 1
        msg = deserialize_message(data, log.cls)
        t = now_ns * 1e-9
        if log.rows is not None:
            stamp = _stamp(msg)
            for row in log.rows(msg):
                log.csv.writerow([f'{t:.6f}', stamp] + row)
        else:
            log.csv.writerow([f'{t:.6f}', _stamp(msg)])
        for listener in self.listeners:
            listener(log.topic, msg, t)

    def counts(self):
        """Return the number of messages recorded per topic so far."""
        return {topic: log.count for topic, log in self._logs.items()}

    def close(self):
        """Destroy the subscriptions and finish the MCAP and CSV files (idempotent)."""
        if self._closed:
            return
        self._closed = True
        for sub in self._subs.values():
            try:
                self.node.destroy_subscription(sub)
            except Exception:  # noqa: B902 - the node may already be gone
                pass
        self._subs.clear()
        self._writer.finish()
        self._mcap_file.close()
        for log in self._logs.values():
            log.close()


def main(argv=None):
    """Record the contract topics until Ctrl-C or ``--duration`` wall seconds."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('--out', required=True, help='output folder')
    parser.add_argument('--duration', type=float, default=0.0,
                        help='stop after this many wall seconds (0: until Ctrl-C)')
    parser.add_argument('--use-sim-time', action='store_true', help='stamp rows with /clock')
    args = parser.parse_args(argv)
    rclpy.init()
    node = rclpy.create_node('cdr_recorder', parameter_overrides=[
        Parameter('use_sim_time', value=args.use_sim_time)])
    recorder = Recorder(node, args.out)
    end = time.monotonic() + args.duration if args.duration > 0 else math.inf
    try:
        while rclpy.ok() and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.1)
            recorder.poll()
    except KeyboardInterrupt:
        pass
    finally:
        recorder.close()
        node.destroy_node()
        rclpy.try_shutdown()
    print(f'recorded {recorder.counts()} to {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
