"""Sample instances of every fastslam_msgs message, with every field set to a non-default value."""
import importlib
from pathlib import Path

from ament_index_python.packages import get_package_share_directory

_PRIMITIVES = {
    'boolean': True, 'byte': b'\x07', 'char': 'c', 'octet': b'\x07',
    'float': 1.5, 'double': -2.25, 'int8': -3, 'uint8': 3, 'int16': -4, 'uint16': 4,
    'int32': -5, 'uint32': 5, 'int64': -6, 'uint64': 6, 'string': 'sample', 'wstring': 'sample',
}


def fastslam_message_types():
    """Every message class that fastslam_msgs installs, by its ``.msg`` files."""
    share = Path(get_package_share_directory('fastslam_msgs'), 'msg')
    module = importlib.import_module('fastslam_msgs.msg')
    return [getattr(module, path.stem) for path in sorted(share.glob('*.msg'))]


def _value_for(type_name: str):
    if type_name.startswith('sequence<'):
        return [_value_for(type_name[len('sequence<'):].split(',')[0].rstrip('>'))]
    if type_name.endswith(']'):
        element, size = type_name[:-1].split('[')
        return [_value_for(element)] * int(size)
    if type_name.startswith('string<'):
        return 'sample'
    if type_name in _PRIMITIVES:
        return _PRIMITIVES[type_name]
    package, name = type_name.split('/')
    return sample(getattr(importlib.import_module(f'{package}.msg'), name))


def sample(message_type):
    """An instance of ``message_type`` with every field set, recursively."""
    message = message_type()
    for field, type_name in message_type.get_fields_and_field_types().items():
        setattr(message, field, _value_for(type_name))
    return message
