"""Rosbag2 MCAP bags of a run: write, read, and recover a bag whose recorder was killed.

ROS-free (rosbags, mcap and the ROS-free errors of fastslam_util), so replay and evaluation
code can use it without rclpy.

A bag is a rosbag2 (version 9) directory: ``metadata.yaml`` plus one ``.mcap`` file
with zstd-compressed, CRC-checked chunks, the full ``ros2msg`` definition of every type
(schema) and its RIHS01 type hash, so ``ros2 bag info/play``, rosbags and Foxglove open it
without this workspace. Each topic carries the QoS its publishers offer (``offered_qos_profiles``),
from which ``ros2 bag play`` republishes latched topics as transient local.

A writer that dies without closing (SIGKILL, power loss) leaves an ``.mcap`` without
summary and footer and no ``metadata.yaml``. :class:`BagWriter` flushes every chunk to the
file when it completes, and :func:`recover_bag` copies the messages of all complete
chunks of such a file into a new, complete bag.

Examples
--------
>>> for topic, msgtype, log_time_ns, msg in read_messages('runs/run1', ['/robot1/pose']):
...     print(log_time_ns, msg.pose.pose.position.x)
"""
import os
import shutil
import struct
import sys
from dataclasses import dataclass
from io import BytesIO
from pathlib import Path
from typing import Callable, Iterable, Iterator, Mapping, Optional, Sequence, Union

import numpy as np
import yaml
import zstandard
from fastslam_util.errors import FileError
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Message, Schema
from mcap.stream_reader import (MAGIC_SIZE, UnsupportedCompressionError, breakup_chunk,
                                get_chunk_data_stream)
from mcap.writer import LIBRARY_IDENTIFIER, MCAP0_MAGIC, CompressionType
from mcap.writer import Writer as McapWriter
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)
from rosbags.rosbag2 import ReaderError
from rosbags.rosbag2.metadata import dump_qos_v9, parse_qos
from rosbags.serde import SerdeError
from rosbags.typesys import Stores, TypesysError, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

PathLike = Union[str, os.PathLike]

#: Message bytes per chunk, as the MCAP library's default.
DEFAULT_CHUNK_SIZE_BYTES = 2**20

# What rmw reports for a publisher: history is not part of DDS discovery, durations are
# infinite (RMW_DURATION_INFINITE as seconds and nanoseconds), as `ros2 bag record` writes.
_INFINITE = QosTime(sec=9223372036, nsec=854775807)


def _offered_qos(durability: QosDurability) -> Qos:
    return Qos(history=QosHistory.UNKNOWN, depth=0, reliability=QosReliability.RELIABLE,
               durability=durability, deadline=_INFINITE, lifespan=_INFINITE,
               liveliness=QosLiveliness.AUTOMATIC, liveliness_lease_duration=_INFINITE,
               avoid_ros_namespace_conventions=False)


#: Offered QoS of a latched topic's publisher: reliable, transient local.
LATCHED_QOS = _offered_qos(QosDurability.TRANSIENT_LOCAL)
#: Offered QoS of any other topic's publisher: reliable, volatile.
VOLATILE_QOS = _offered_qos(QosDurability.VOLATILE)


class BagError(FileError):
    """A bag cannot be written, read or recovered; the message names the bag directory or file
    (``BagError(path, reason)``)."""


def typestore_with_workspace_types(ament_prefix_path: Optional[str] = None) -> Typestore:
    """Return rosbags' ROS 2 Jazzy typestore plus every message type it lacks from the ament index.

    Each install prefix's ``share/ament_index/resource_index/rosidl_interfaces/<pkg>`` lists
    the package's interface files; the definition of ``<pkg>/msg/<Name>`` is read from
    ``share/<pkg>/msg/<Name>.msg``. Earlier prefixes win, as in ``AMENT_PREFIX_PATH``.

    Parameters
    ----------
    ament_prefix_path : str, optional
        ``os.pathsep``-separated install prefixes; default: the ``AMENT_PREFIX_PATH``
        environment variable.

    Returns
    -------
    rosbags.typesys.store.Typestore
        Knows the standard types and the workspace's (e.g. ``fastslam_msgs/msg/RobotStatus``).
    """
    if ament_prefix_path is None:
        ament_prefix_path = os.environ.get('AMENT_PREFIX_PATH', '')
    typestore = get_typestore(Stores.ROS2_JAZZY)
    missing = {}
    for prefix in filter(None, ament_prefix_path.split(os.pathsep)):
        index = Path(prefix, 'share', 'ament_index', 'resource_index', 'rosidl_interfaces')
        if not index.is_dir():
            continue
        for package in sorted(index.iterdir()):
            for entry in package.read_text().split():
                interface = Path(entry)
                msgtype = f'{package.name}/msg/{interface.stem}'
                if (interface.parent.name == 'msg' and interface.suffix == '.msg'
                        and msgtype not in typestore.fielddefs and msgtype not in missing):
                    definition = Path(prefix, 'share', package.name, entry).read_text()
                    missing.update(get_types_from_msg(definition, msgtype))
    typestore.register(missing)
    return typestore


@dataclass(frozen=True)
class BagTopic:
    """A topic of a bag.

    Parameters
    ----------
    name : str
        Fully qualified topic name, e.g. ``/robot1/odom``.
    msgtype : str
        Message type, e.g. ``nav_msgs/msg/Odometry``.
    offered_qos : tuple of rosbags.interfaces.Qos
        QoS offered by its publishers: ``(LATCHED_QOS,)`` makes ``ros2 bag play`` publish
        it transient local.
    msgdef : str, optional
        Full ``ros2msg`` definition (dependencies appended after ``=`` * 80 lines); default:
        generated from the writer's typestore. Give it together with `rihs01`.
    rihs01 : str, optional
        Type hash ``RIHS01_<hex>`` of `msgdef`.
    """

    name: str
    msgtype: str
    offered_qos: Sequence[Qos] = ()
    msgdef: Optional[str] = None
    rihs01: Optional[str] = None


class BagWriter:
    """Writes a rosbag2 MCAP bag: zstd chunks with CRCs, embedded definitions, type hashes.

    A chunk is closed, written and flushed to the file once it holds `chunk_size_bytes` of
    messages, so a killed writer loses at most the chunk in progress (see
    :func:`recover_bag`). Use as a context manager, or call :meth:`close`: only a closed
    bag has its summary, footer and ``metadata.yaml``.

    Parameters
    ----------
    path : path-like
        Bag directory to create; it must not exist. The MCAP file inside is named after it.
    topics : iterable of BagTopic
        Topics to register now; all are checked before anything is created.
    typestore : rosbags.typesys.store.Typestore, optional
        Source of the definitions and hashes of topics without `msgdef`; e.g.
        :func:`typestore_with_workspace_types`.
    chunk_size_bytes : int
        Message bytes after which a chunk is closed; > 0.

    Raises
    ------
    BagError
        `path` exists or cannot be created, or a type is unknown to `typestore`.
    """

    def __init__(self, path: PathLike, topics: Iterable[BagTopic] = (), *,
                 typestore: Optional[Typestore] = None,
                 chunk_size_bytes: int = DEFAULT_CHUNK_SIZE_BYTES):
        if chunk_size_bytes <= 0:
            raise ValueError(f'chunk_size_bytes must be > 0, got {chunk_size_bytes}')
        self.path = Path(path)
        self._typestore = typestore
        self._chunk_size_bytes = chunk_size_bytes
        self._chunk_bytes = 0
        self._topics = {}
        self._schema_ids = {}
        self._start_ns = None
        self._end_ns = None
        topics = [self._with_definition(topic) for topic in topics]
        if self.path.exists():
            raise BagError(self.path, 'already exists; a bag is never overwritten')
        self._mcap_path = self.path / f'{self.path.name}.mcap'
        try:
            self.path.mkdir(parents=True)
            self._file = self._mcap_path.open('xb')
        except OSError as err:
            raise BagError(self.path, f'cannot create the bag: {err.strerror}') from None
        # Chunks are closed by write() through flush(), which also flushes the file.
        self._mcap = McapWriter(self._file, chunk_size=sys.maxsize,
                                compression=CompressionType.ZSTD)
        self._mcap.start(profile='ros2', library=f'fastslam_bag.bag_io ({LIBRARY_IDENTIFIER})')
        for topic in topics:
            self._register(topic)

    def add_topic(self, topic: BagTopic) -> None:
        """Register one more topic (before writing any of its messages).

        Raises
        ------
        BagError
            The topic is already registered, or its type is unknown to the typestore.
        """
        self._register(self._with_definition(topic))

    def write(self, topic: str, log_time_ns: int, data: bytes) -> None:
        """Append one CDR-serialised message of a registered topic.

        Parameters
        ----------
        topic : str
            Name of a registered topic.
        log_time_ns : int
            Receive time [ns] (simulated time when the recorder uses sim time).
        data : bytes
            The message as CDR bytes, e.g. from a ``raw=True`` subscription.
        """
        state = self._topics[topic]
        self._mcap.add_message(state.channel_id, log_time_ns, data, publish_time=log_time_ns)
        state.message_count += 1
        if self._start_ns is None:
            self._start_ns = self._end_ns = log_time_ns
        else:
            self._start_ns = min(self._start_ns, log_time_ns)
            self._end_ns = max(self._end_ns, log_time_ns)
        self._chunk_bytes += len(data)
        if self._chunk_bytes >= self._chunk_size_bytes:
            self._mcap.flush()
            self._chunk_bytes = 0

    @property
    def message_counts(self) -> dict:
        """dict of str to int: messages written per topic, every registered topic included."""
        return {name: state.message_count for name, state in self._topics.items()}

    @property
    def message_count(self) -> int:
        """int: messages written in total."""
        return sum(state.message_count for state in self._topics.values())

    def close(self) -> None:
        """Write the last chunk, the summary, the footer and ``metadata.yaml``; idempotent."""
        if self._file.closed:
            return
        information = self._bagfile_information()
        self._mcap.add_metadata('rosbag2', {'serialized_metadata': yaml.safe_dump(information)})
        self._mcap.finish()
        self._file.close()
        metadata_path = self.path / 'metadata.yaml'
        partial_path = metadata_path.with_suffix('.yaml.partial')
        partial_path.write_text(yaml.safe_dump({'rosbag2_bagfile_information': information}))
        partial_path.replace(metadata_path)

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def _with_definition(self, topic: BagTopic) -> BagTopic:
        if topic.msgdef is not None and topic.rihs01 is not None:
            return topic
        if self._typestore is None or topic.msgtype not in self._typestore.fielddefs:
            raise BagError(self.path, f'unknown message type {topic.msgtype!r} of topic '
                                      f'{topic.name}: no definition in the typestore')
        try:
            msgdef, _ = self._typestore.generate_msgdef(topic.msgtype, ros_version=2)
            rihs01 = self._typestore.hash_rihs01(topic.msgtype)
        except TypesysError as err:
            raise BagError(self.path, f'type {topic.msgtype!r} of topic {topic.name}: '
                                      f'{err}') from None
        return BagTopic(topic.name, topic.msgtype, tuple(topic.offered_qos), msgdef, rihs01)

    def _register(self, topic: BagTopic) -> None:
        if topic.name in self._topics:
            raise BagError(self.path, f'topic {topic.name} is already registered')
        if topic.msgtype not in self._schema_ids:
            self._schema_ids[topic.msgtype] = self._mcap.register_schema(
                name=topic.msgtype, encoding='ros2msg', data=topic.msgdef.encode())
        # The channel metadata of rosbag2's MCAP storage plugin.
        channel_id = self._mcap.register_channel(
            topic=topic.name, message_encoding='cdr', schema_id=self._schema_ids[topic.msgtype],
            metadata={'offered_qos_profiles': yaml.safe_dump(dump_qos_v9(topic.offered_qos)),
                      'topic_type_hash': topic.rihs01})
        self._topics[topic.name] = _TopicState(topic, channel_id)

    def _bagfile_information(self) -> dict:
        """The rosbag2 (version 9) metadata of the bag."""
        start_ns = self._start_ns or 0
        duration_ns = (self._end_ns or 0) - start_ns
        message_count = self.message_count
        return {
            'version': 9,
            'storage_identifier': 'mcap',
            'relative_file_paths': [self._mcap_path.name],
            'duration': {'nanoseconds': duration_ns},
            'starting_time': {'nanoseconds_since_epoch': start_ns},
            'message_count': message_count,
            'topics_with_message_count': [
                {'topic_metadata': {'name': name,
                                    'type': state.topic.msgtype,
                                    'serialization_format': 'cdr',
                                    'offered_qos_profiles': dump_qos_v9(state.topic.offered_qos),
                                    'type_description_hash': state.topic.rihs01},
                 'message_count': state.message_count}
                for name, state in self._topics.items()],
            'compression_format': '',
            'compression_mode': '',
            'files': [{'path': self._mcap_path.name,
                       'starting_time': {'nanoseconds_since_epoch': start_ns},
                       'duration': {'nanoseconds': duration_ns},
                       'message_count': message_count}],
            'custom_data': {},
            'ros_distro': 'jazzy',
        }


@dataclass
class _TopicState:
    topic: BagTopic
    channel_id: int
    message_count: int = 0


# What rosbags and its decompressor raise on a missing, truncated or corrupt bag; a bag
# without chunk CRCs can also hold CDR whose lengths index past the data or allocate absurdly.
_READ_ERRORS = (AnyReaderError, ReaderError, SerdeError, TypesysError, zstandard.ZstdError,
                OSError, struct.error, UnicodeDecodeError, KeyError, IndexError, ValueError,
                OverflowError, MemoryError)


def _open_reader(bag_path: PathLike, topics: Optional[Iterable[str]]) -> tuple:
    """An open AnyReader and its connections of `topics` (all if None)."""
    path = Path(bag_path)
    _check_bag_folder(path)
    try:
        reader = AnyReader([path])
        reader.open()
    except _READ_ERRORS as err:
        raise BagError(_storage_file(path),
                       f'cannot open the bag: {err} ({_RECOVER_HINT})') from None
    connections = reader.connections
    if topics is not None:
        wanted = set(topics)
        absent = wanted - {connection.topic for connection in connections}
        if absent:
            reader.close()
            raise BagError(path, f'no topic {", ".join(sorted(absent))} in the bag')
        connections = [connection for connection in connections if connection.topic in wanted]
    return reader, connections


_RECOVER_HINT = 'if its recorder was killed, recover_bag salvages its complete chunks'


def _check_bag_folder(path: Path) -> None:
    """Raise the BagError that says why ``path`` is not an openable bag, if it is not."""
    if not path.exists():
        raise BagError(path, 'no such bag')
    if path.is_dir() and not (path / 'metadata.yaml').is_file():
        if not any(path.glob('*.mcap')):
            raise BagError(path, 'not a bag: no metadata.yaml and no .mcap file in it')
        raise BagError(path / 'metadata.yaml',
                       f'missing, the bag was not closed ({_RECOVER_HINT})')


def _storage_file(path: Path) -> Path:
    """The bag's only .mcap file, or the bag path itself."""
    files = sorted(path.glob('*.mcap')) if path.is_dir() else []
    return files[0] if len(files) == 1 else path


def read_messages(bag_path: PathLike, topics: Optional[Iterable[str]] = None
                  ) -> Iterator[tuple]:
    """Read and decode the messages of a bag in log-time order.

    Types are decoded from the definitions embedded in the bag, so this needs neither
    rclpy nor the workspace. The bag is opened (and errors raised) at the call.

    Parameters
    ----------
    bag_path : path-like
        Bag directory.
    topics : iterable of str, optional
        Only these topics; default: all.

    Returns
    -------
    iterator of (str, str, int, object)
        ``(topic, msgtype, log_time_ns, message)``; the message is a rosbags dataclass with
        the fields of the ROS message (``msg.header.stamp.sec``, ...).

    Raises
    ------
    BagError
        The bag is missing, truncated or corrupt (also while iterating), or a requested
        topic is not in it.
    """
    reader, connections = _open_reader(bag_path, topics)
    return _messages(reader, bag_path, connections, lambda connection, log_time_ns, data: (
        connection.topic, connection.msgtype, log_time_ns,
        reader.deserialize(data, connection.msgtype)))


def read_raw_messages(bag_path: PathLike, topics: Optional[Iterable[str]] = None,
                      decode: Optional[Callable[[str], bool]] = None) -> Iterator[tuple]:
    """Read the messages of a bag as CDR bytes, in log-time order, decoding only some.

    For replay: the bytes can be republished as they are (``publisher.publish(data)``).
    The bag is opened (and errors raised) at the call.

    Parameters
    ----------
    bag_path : path-like
        Bag directory.
    topics : iterable of str, optional
        Only these topics; default: all.
    decode : callable, optional
        ``decode(topic) -> bool``: whether to decode that topic's messages too; default: none.

    Returns
    -------
    iterator of (str, str, bytes, object or None)
        ``(topic, msgtype, data, message)``, message as in :func:`read_messages` or None.

    Raises
    ------
    BagError
        As :func:`read_messages`.
    """
    reader, connections = _open_reader(bag_path, topics)
    decoded = {connection.id for connection in connections if decode and decode(connection.topic)}
    return _messages(reader, bag_path, connections, lambda connection, log_time_ns, data: (
        connection.topic, connection.msgtype, bytes(data),
        reader.deserialize(data, connection.msgtype) if connection.id in decoded else None))


def _messages(reader: AnyReader, bag_path: PathLike, connections, shape) -> Iterator[tuple]:
    """``shape(connection, log_time_ns, data)`` of each message; closes the reader."""
    try:
        if connections:  # AnyReader reads every topic when given none
            for connection, log_time_ns, data in reader.messages(connections=connections):
                yield shape(connection, log_time_ns, data)
    except _READ_ERRORS as err:
        raise BagError(_storage_file(Path(bag_path)), f'corrupt bag: {err}') from None
    finally:
        reader.close()


def topic_counts(bag_path: PathLike) -> dict:
    """Return the number of messages per topic, as the bag's index states.

    Parameters
    ----------
    bag_path : path-like
        Bag directory.

    Returns
    -------
    dict of str to int
        Every topic of the bag, with 0 for topics without messages.

    Raises
    ------
    BagError
        The bag is missing, truncated or corrupt.
    """
    reader, connections = _open_reader(bag_path, None)
    try:
        counts = {}
        for connection in connections:
            counts[connection.topic] = counts.get(connection.topic, 0) + connection.msgcount
        return counts
    finally:
        reader.close()


def bag_storage_files(bag_path: PathLike) -> list:
    """The ``.mcap`` files of a closed bag, in the order its metadata lists them.

    Raises
    ------
    BagError
        Not a bag, not closed, or a listed file is missing.
    """
    path = Path(bag_path)
    _check_bag_folder(path)
    if path.is_file():
        return [path]
    try:
        information = yaml.safe_load((path / 'metadata.yaml').read_text())
        names = information['rosbag2_bagfile_information']['relative_file_paths']
    except (OSError, yaml.YAMLError, KeyError, TypeError) as err:
        raise BagError(path / 'metadata.yaml', f'unreadable: {err}') from None
    files = [path / name for name in names]
    for file in files:
        if file.suffix != '.mcap':
            raise BagError(file, 'not an MCAP file: only MCAP bags are supported')
        if not file.is_file():
            raise BagError(file, 'listed in metadata.yaml but missing')
    return files


#: Byte offset of a message's header stamp in a MESSAGE record: opcode (1), record length (8),
#: channel id (2), sequence (4), log and publish time (8 + 8), CDR encapsulation header (4).
_MESSAGE_DATA_OFFSET = 31
_STAMP_OFFSET = _MESSAGE_DATA_OFFSET + 4


class BagIndex:
    """Where each message of some topics is in a bag, with its header stamp, found without
    decoding a message: for streaming a large bag.

    Every chunk is decompressed once to read the stamps (the ``builtin_interfaces/Time`` that
    each message of a type starting with ``std_msgs/Header`` begins with) from the CDR bytes;
    the messages' positions come from the chunks' message indexes. :meth:`data` then reads a
    message's bytes back, decompressing its chunk again (the last few are kept), so memory
    holds the index (tens of bytes a message), not the bag.

    Parameters
    ----------
    bag_path : path-like
        A closed bag (directory with metadata.yaml and .mcap files, or one .mcap file).
    topics : iterable of str, or callable
        Topics to index, or ``wanted(topic) -> bool``; those the bag lacks are left out (see
        :attr:`topics`).
    fields : dict of str to callable, or callable, optional
        ``{topic: parse(data) -> value}`` (or ``parser(topic) -> parse or None``): what to
        read from each message's CDR bytes (e.g. a step counter), kept in :attr:`field`;
        None for other topics.
    progress : callable, optional
        ``progress(bytes_read, bytes_total)`` now and then while indexing.

    Attributes
    ----------
    topics : list of str
        The indexed topics present in the bag; :attr:`topic` indexes into it.
    topic, log_time_ns, stamp_ns : numpy.ndarray, shape (N,)
        Per message, in file order.
    field : numpy.ndarray of object, shape (N,)
        The value each message's parser read, or None.
    msgtypes : dict of str to str
        Message type per topic.
    size_bytes : int
        Size of the bag's MCAP files.

    Raises
    ------
    BagError
        Not a closed bag, or unreadable, or a message too short for a header stamp.
    """

    CACHED_CHUNKS = 8

    def __init__(self, bag_path: PathLike, topics: Iterable[str], *,
                 fields: Optional[Mapping[str, Callable[[bytes], object]]] = None,
                 progress: Optional[Callable[[int, int], None]] = None):
        self.path = Path(bag_path)
        self._files = bag_storage_files(self.path)
        self.size_bytes = sum(file.stat().st_size for file in self._files)
        wanted = topics if callable(topics) else set(topics).__contains__
        parser_of = fields if callable(fields) else dict(fields or {}).get
        self.topics, self.msgtypes = [], {}
        self._chunks = []  # (file number, ChunkIndex) per chunk number
        self._in_memory = []  # message bytes of a file without chunks
        self._cache = {}
        parts = []  # per chunk: (topic, log_time, stamp, field, chunk, offset, length) arrays
        done = 0
        for file_number, file in enumerate(self._files):
            try:
                with file.open('rb') as stream:
                    summary = self._summary(file, stream)
                    channel_topic = {}
                    for channel in summary.channels.values():
                        if wanted(channel.topic):
                            if channel.topic not in self.msgtypes:
                                self.topics.append(channel.topic)
                                schema = summary.schemas.get(channel.schema_id)
                                self.msgtypes[channel.topic] = schema.name if schema else ''
                            channel_topic[channel.id] = self.topics.index(channel.topic)
                    if not summary.chunk_indexes and summary.statistics and \
                            summary.statistics.message_count:
                        parts.append(self._read_unchunked(file, stream, channel_topic,
                                                          parser_of))
                    for chunk_index in summary.chunk_indexes:
                        parts.append(self._index_chunk(stream, file_number, chunk_index,
                                                       channel_topic, parser_of))
                        done += chunk_index.chunk_length
                        if progress is not None:
                            progress(done, self.size_bytes)
            except BagError:
                raise
            except (McapError, zstandard.ZstdError, struct.error, OSError, ValueError,
                    IndexError, RuntimeError) as err:
                raise BagError(file, f'corrupt bag: {err}') from None
        columns = list(zip(*parts)) if parts else [[]] * 7
        (self.topic, self.log_time_ns, self.stamp_ns, self.field, self._chunk, self._offset,
         self._length) = (np.concatenate([np.asarray(c, dtype) for c in column]) if column
                          else np.zeros(0, dtype)
                          for column, dtype in zip(columns, (np.int32, np.int64, np.int64,
                                                             object, np.int64, np.int64,
                                                             np.int64)))

    def __len__(self) -> int:
        return int(self.topic.size)

    @staticmethod
    def _summary(file, stream):
        from mcap.reader import SeekingReader
        try:
            summary = SeekingReader(stream).get_summary()
        except McapError as err:
            raise BagError(file, f'cannot open the bag: {err} ({_RECOVER_HINT})') from None
        if summary is None:
            raise BagError(file, f'no summary: the bag was not closed ({_RECOVER_HINT})')
        return summary

    def _chunk_records(self, stream, chunk_index) -> bytes:
        """The decompressed records of a chunk."""
        stream.seek(chunk_index.chunk_start_offset + 9)
        chunk = Chunk.read(ReadDataStream(BytesIO(stream.read(chunk_index.chunk_length - 9))))
        if chunk.compression == '':
            return chunk.data
        try:  # the mcap library's decompressors: zstd, and lz4 where installed
            records, size = get_chunk_data_stream(chunk)
        except UnsupportedCompressionError:
            raise BagError(self.path, f'chunks compressed with {chunk.compression!r}: its '
                                      'Python package is not installed') from None
        return records.read(size)

    def _index_chunk(self, stream, file_number, chunk_index, channel_topic, parser_of):
        chunk_number = len(self._chunks)
        self._chunks.append((file_number, chunk_index))
        channels = [channel for channel in chunk_index.message_index_offsets
                    if channel in channel_topic]
        if not channels and chunk_index.message_index_offsets:
            return self._empty()
        records = self._chunk_records(stream, chunk_index)
        if chunk_index.message_index_offsets:
            entries = []  # (channel, offsets)
            for channel in channels:
                stream.seek(chunk_index.message_index_offsets[channel])
                opcode, length = struct.unpack('<BQ', stream.read(9))
                body = stream.read(length)
                if opcode != Opcode.MESSAGE_INDEX or len(body) < 6:
                    raise BagError(self.path, f'bad message index at byte '
                                              f'{chunk_index.message_index_offsets[channel]}')
                (size,) = struct.unpack_from('<I', body, 2)
                pairs = np.frombuffer(body, '<u8', count=size // 8, offset=6).reshape(-1, 2)
                entries.append((channel, np.sort(pairs[:, 1].astype(np.int64))))
        else:  # no message index: walk the records
            found = {}
            position = 0
            while position + 9 <= len(records):
                opcode, length = struct.unpack_from('<BQ', records, position)
                if opcode == Opcode.MESSAGE:
                    (channel,) = struct.unpack_from('<H', records, position + 9)
                    if channel in channel_topic:
                        found.setdefault(channel, []).append(position)
                position += 9 + length
            entries = [(channel, np.array(offsets, np.int64)) for channel, offsets in found.items()]
        if not entries:
            return self._empty()
        buffer = np.frombuffer(records, np.uint8)
        parts = []
        for channel, offsets in entries:
            if offsets.size == 0:
                continue
            lengths = _gather(buffer, offsets + 1, '<u8').astype(np.int64) - 22
            if (offsets + _MESSAGE_DATA_OFFSET + lengths > buffer.size).any() or (
                    lengths < 12).any():
                raise BagError(self.path, f'message of {self.topics[channel_topic[channel]]} '
                                          'shorter than a header stamp, or past its chunk')
            log_times = _gather(buffer, offsets + 15, '<u8').astype(np.int64)
            stamps = _cdr_stamps_ns(buffer, offsets)
            topic = channel_topic[channel]
            field = np.full(offsets.size, None, object)
            parse = parser_of(self.topics[topic])
            if parse is not None:
                for number, (o, n) in enumerate(zip(offsets.tolist(), lengths.tolist())):
                    field[number] = parse(records[o + _MESSAGE_DATA_OFFSET:
                                                  o + _MESSAGE_DATA_OFFSET + n])
            parts.append((np.full(offsets.size, topic, np.int32), log_times, stamps, field,
                          np.full(offsets.size, chunk_number, np.int64), offsets, lengths))
        self._cache[chunk_number] = records
        self._trim_cache()
        return tuple(np.concatenate(column) for column in zip(*parts)) if parts \
            else self._empty()

    def _read_unchunked(self, file, stream, channel_topic, parser_of):
        """Messages of a file without chunks: kept in memory."""
        from mcap.reader import SeekingReader
        rows = []
        for _, channel, message in SeekingReader(stream).iter_messages(log_time_order=False):
            if channel.id not in channel_topic:
                continue
            data = bytes(message.data)
            if len(data) < 12:
                raise BagError(file, f'message of {channel.topic} shorter than a header stamp')
            order = '<' if data[1] == 1 else '>'
            sec, nanosec = struct.unpack_from(f'{order}iI', data, 4)
            topic = channel_topic[channel.id]
            parse = parser_of(self.topics[topic])
            rows.append((topic, message.log_time, sec * 10**9 + nanosec,
                         parse(data) if parse else None, -1, len(self._in_memory), len(data)))
            self._in_memory.append(data)
        if not rows:
            return self._empty()
        columns = []
        for number, column in enumerate(zip(*rows)):
            if number == 3:
                values = np.empty(len(column), object)
                for row, value in enumerate(column):
                    values[row] = value
                columns.append(values)
            else:
                columns.append(np.array(column, np.int64))
        return tuple(columns)

    @staticmethod
    def _empty():
        return tuple(np.zeros(0, object if number == 3 else np.int64) for number in range(7))

    def _trim_cache(self):
        while len(self._cache) > self.CACHED_CHUNKS:
            self._cache.pop(next(iter(self._cache)))

    def data(self, index: int) -> bytes:
        """The CDR bytes of message ``index`` (a position in the arrays)."""
        chunk, offset, length = (int(self._chunk[index]), int(self._offset[index]),
                                 int(self._length[index]))
        if chunk < 0:
            return self._in_memory[offset]
        records = self._cache.pop(chunk, None)
        if records is None:
            file_number, chunk_index = self._chunks[chunk]
            try:
                with self._files[file_number].open('rb') as stream:
                    records = self._chunk_records(stream, chunk_index)
            except (McapError, zstandard.ZstdError, struct.error, OSError, ValueError) as err:
                raise BagError(self._files[file_number], f'corrupt bag: {err}') from None
        self._cache[chunk] = records  # most recently used last
        self._trim_cache()
        start = offset + _MESSAGE_DATA_OFFSET
        return records[start:start + length]


def _gather(buffer: np.ndarray, offsets: np.ndarray, dtype: str) -> np.ndarray:
    """The little- or big-endian integers of ``dtype`` at byte ``offsets`` of ``buffer``."""
    size = np.dtype(dtype).itemsize
    return np.ascontiguousarray(buffer[offsets[:, None] + np.arange(size)]).view(dtype)[:, 0]


def _cdr_stamps_ns(buffer: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Header stamps [ns] of the messages of MESSAGE records at ``offsets``."""
    little = buffer[offsets + _MESSAGE_DATA_OFFSET + 1] == 1  # CDR_LE encapsulation
    stamps = np.empty(offsets.size, np.int64)
    for is_little, order in ((True, '<'), (False, '>')):
        chosen = offsets[little == is_little]
        if chosen.size:
            seconds = _gather(buffer, chosen + _STAMP_OFFSET, f'{order}i4').astype(np.int64)
            nanoseconds = _gather(buffer, chosen + _STAMP_OFFSET + 4, f'{order}u4')
            stamps[little == is_little] = seconds * 10**9 + nanoseconds.astype(np.int64)
    return stamps


@dataclass(frozen=True)
class RecoveryStats:
    """What :func:`recover_bag` salvaged.

    Attributes
    ----------
    output_path : pathlib.Path
        The new, complete bag.
    message_counts : dict of str to int
        Messages recovered per topic (0 for a topic without any).
    chunks : int
        Complete chunks read.
    end : str
        Where reading stopped, e.g. ``truncated record at byte 123456 of 130000``.
    """

    output_path: Path
    message_counts: Mapping[str, int]
    chunks: int
    end: str

    @property
    def message_count(self) -> int:
        """int: messages recovered in total."""
        return sum(self.message_counts.values())


def recover_bag(broken_path: PathLike, output_path: PathLike) -> RecoveryStats:
    """Copy every message of the complete chunks of a broken bag into a new, complete bag.

    For a bag whose writer was killed: its ``.mcap`` has no summary or footer and there is
    no ``metadata.yaml``. Records are read in file order up to the first one that is
    incomplete (the tail being written when the writer died) or unreadable; the messages
    of the chunk in progress are lost. Definitions, type hashes and offered QoS come from
    the file itself, so this works without the workspace. The broken bag is not changed.

    Parameters
    ----------
    broken_path : path-like
        Bag directory holding one ``.mcap`` file, or the ``.mcap`` file itself.
    output_path : path-like
        Bag directory to create; it must not exist.

    Returns
    -------
    RecoveryStats

    Raises
    ------
    BagError
        `broken_path` is missing or not MCAP, holds no complete chunk, or `output_path`
        exists. A failed recovery leaves no output.
    """
    mcap_path = _mcap_file(Path(broken_path))
    output_path = Path(output_path)
    if output_path.exists():
        raise BagError(output_path, 'already exists; a bag is never overwritten')
    salvager = _McapSalvager(mcap_path)
    writer = None
    channel_topics = {}
    try:
        for record in salvager.records():
            if isinstance(record, Channel):
                if writer is None:
                    writer = BagWriter(output_path)
                channel_topics[record.id] = record.topic
                writer.add_topic(_bag_topic(mcap_path, record, salvager.schemas[record.schema_id]))
            elif isinstance(record, Message):
                writer.write(channel_topics[record.channel_id], record.log_time, record.data)
        if writer is None:
            raise BagError(mcap_path, f'nothing to recover: no complete chunk ({salvager.end})')
        writer.close()
    except BaseException:
        if writer is not None:
            writer.close()
            shutil.rmtree(output_path)
        raise
    return RecoveryStats(output_path, writer.message_counts, salvager.chunks, salvager.end)


def _mcap_file(path: Path) -> Path:
    if path.is_file():
        return path
    if not path.is_dir():
        raise BagError(path, 'no such bag')
    files = sorted(path.glob('*.mcap'))
    if len(files) != 1:
        raise BagError(path, f'expected one .mcap file in the bag, found {len(files)}')
    return files[0]


def _bag_topic(mcap_path: Path, channel: Channel, schema: Schema) -> BagTopic:
    if schema.encoding != 'ros2msg':
        raise BagError(mcap_path, f'schema of {schema.name} is {schema.encoding!r}, '
                                  'only ros2msg definitions are supported')
    msgdef = schema.data.decode()
    try:
        typestore = get_typestore(Stores.EMPTY)
        typestore.register(get_types_from_msg(msgdef, schema.name))
        rihs01 = typestore.hash_rihs01(schema.name)
    except TypesysError as err:
        raise BagError(mcap_path, f'definition of {schema.name} is unreadable: {err}') from None
    offered_qos = parse_qos(channel.metadata.get('offered_qos_profiles', ''))
    return BagTopic(channel.topic, schema.name, tuple(offered_qos), msgdef, rihs01)


class _McapSalvager:
    """Yields the usable records of an MCAP file that may lack its end.

    Attributes ``chunks``, ``schemas`` and ``end`` describe what was read so far.
    """

    def __init__(self, path: Path):
        self.path = path
        self.chunks = 0
        self.schemas = {}
        self.end = ''
        self._channel_ids = set()

    def records(self) -> Iterator[Union[Schema, Channel, Message]]:
        """Schemas, channels and messages, in file order; a chunk's all or none of them."""
        with self.path.open('rb') as file:
            size = os.fstat(file.fileno()).st_size
            if file.read(MAGIC_SIZE) != MCAP0_MAGIC:
                raise BagError(self.path, 'not an MCAP file')
            offset = MAGIC_SIZE
            while True:
                header = file.read(9)
                if not header:
                    self.end = f'end of file at byte {offset}, without footer'
                    return
                if len(header) < 9:
                    self.end = f'truncated record at byte {offset} of {size}'
                    return
                opcode, length = struct.unpack('<BQ', header)
                if offset + 9 + length > size:
                    self.end = f'truncated record at byte {offset} of {size}'
                    return
                if opcode in (Opcode.DATA_END, Opcode.FOOTER):
                    self.end = f'end of the data section at byte {offset}'
                    return
                records = self._usable_records(opcode, file.read(length))
                if records is None:
                    self.end = f'unreadable record at byte {offset} of {size}'
                    return
                yield from records
                offset += 9 + length

    def _usable_records(self, opcode: int, body: bytes) -> Optional[list]:
        """The schemas, channels and messages in a record; None if it is corrupt."""
        stream = ReadDataStream(BytesIO(body))
        try:
            if opcode == Opcode.CHUNK:
                records = breakup_chunk(Chunk.read(stream), validate_crc=True)
            elif opcode == Opcode.SCHEMA:
                records = [Schema.read(stream)]
            elif opcode == Opcode.CHANNEL:
                records = [Channel.read(stream)]
            elif opcode == Opcode.MESSAGE:
                records = [Message.read(stream, len(body))]
            else:
                return []
        except (McapError, zstandard.ZstdError, struct.error, UnicodeDecodeError, ValueError):
            return None
        schemas = dict(self.schemas)
        channel_ids = set(self._channel_ids)
        for record in records:
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                if record.schema_id not in schemas:
                    return None
                channel_ids.add(record.id)
            elif record.channel_id not in channel_ids:
                return None
        self.schemas, self._channel_ids = schemas, channel_ids
        if opcode == Opcode.CHUNK:
            self.chunks += 1
        return records
