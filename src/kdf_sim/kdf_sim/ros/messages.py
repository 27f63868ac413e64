"""Messages every kdf node fills the same way: sim-time stamps and diagnostics."""
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR


def time_msg(nanoseconds):
    """builtin_interfaces/Time of an integer count of nanoseconds."""
    return Time(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


def stamp_ns(stamp):
    """Integer nanoseconds of a builtin_interfaces/Time."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def diagnostic(node, level, message, values=None, stamp=None):
    """A DiagnosticArray with one status named after the node."""
    status = DiagnosticStatus(level=level, name=node.get_fully_qualified_name(), message=message,
                              hardware_id='kdf')
    status.values = [KeyValue(key=str(k), value=str(v)) for k, v in (values or {}).items()]
    array = DiagnosticArray(status=[status])
    if stamp is not None:
        array.header.stamp = stamp
    return array
