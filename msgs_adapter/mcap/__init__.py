"""rosbag2-layout MCAP bags: writer, reader (finalised, killed and damaged files, sqlite3
bags through rosbags), summary, recovery, schemas and QoS.

A bag is a directory ``<dir>/<dir-name>_0.mcap`` plus ``metadata.yaml``, as ``ros2 bag record
-s mcap`` writes it (profile ``ros2``, schemas ``ros2msg``, messages ``cdr``, zstd chunks):

    from msgs_adapter.mcap import BagWriter, read_messages
    with BagWriter('recordings/run1') as bag:
        bag.write('/deck/displacement', 'std_msgs/msg/Float64MultiArray',
                  serialize_message(msg), log_time_ns=t_ns)
    for m in read_messages('recordings/run1', topics=['/deck/displacement']):
        z = m.decode().data

Pure library: no printing, no rclpy at import time.
"""
from .errors import (
    BagExistsError,
    BagWriteError,
    EmptyBagError,
    McapFileError,
    SchemaNotFoundError,
    UndecodableMessageError,
    UnsafeTypeError,
)
from .metadata import LOG_TIME_KEY, METADATA_VERSION, log_time_kind
from .qos import DEFAULT_QOS, keep_last_qos, qos_yaml
from .reader import Damage, MessageReader, RecordedMessage, bag_files, bag_storage, read_messages
from .recover import RecoverReport, recover
from .schemas import is_installed, message_class, schema_text, type_hash
from .summary import BagInfo, TopicInfo, summarize
from .writer import (
    COMPRESSIONS,
    MESSAGE_ENCODING,
    PROFILE,
    SCHEMA_ENCODING,
    BagWriter,
    check_new_bag,
)

__all__ = [
    'BagExistsError', 'BagWriteError', 'EmptyBagError', 'McapFileError', 'SchemaNotFoundError',
    'UndecodableMessageError', 'UnsafeTypeError', 'LOG_TIME_KEY', 'METADATA_VERSION',
    'log_time_kind', 'DEFAULT_QOS',
    'keep_last_qos', 'qos_yaml', 'Damage', 'MessageReader', 'RecordedMessage', 'bag_files',
    'bag_storage', 'read_messages', 'RecoverReport', 'recover', 'is_installed',
    'message_class', 'schema_text', 'type_hash', 'BagInfo', 'TopicInfo', 'summarize',
    'COMPRESSIONS', 'MESSAGE_ENCODING', 'PROFILE', 'SCHEMA_ENCODING', 'BagWriter', 'check_new_bag',
]
