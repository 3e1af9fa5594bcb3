"""metadata.yaml (rosbag2 version 9) for bags of several storage files, written atomically."""

from __future__ import annotations

import dataclasses
import os
from io import StringIO
from pathlib import Path

from rosbags.interfaces import Qos
from rosbags.rosbag2.metadata import dump_qos_v9
from ruamel.yaml import YAML

from evarobot_lowlevel.bag import contract


@dataclasses.dataclass
class TopicMeta:
    """A topic as metadata.yaml lists it."""

    name: str
    msgtype: str
    qos: list[Qos]
    type_hash: str = ''


@dataclasses.dataclass
class FileStats:
    """One storage file of a bag: its name, time span and message count per topic."""

    name: str
    start_ns: int = 2**63 - 1
    end_ns: int = 0
    counts: dict[str, int] = dataclasses.field(default_factory=dict)

    @property
    def count(self) -> int:
        """Messages in the file."""
        return sum(self.counts.values())

    def add(self, topic: str, t_ns: int) -> None:
        """Account one message."""
        self.counts[topic] = self.counts.get(topic, 0) + 1
        self.start_ns = min(self.start_ns, t_ns)
        self.end_ns = max(self.end_ns, t_ns)


def _span(start_ns: int, end_ns: int) -> tuple[int, int]:
    return (0, 0) if end_ns < start_ns else (start_ns, end_ns - start_ns)


def metadata_dict(storage: str, topics: list[TopicMeta], files: list[FileStats]) -> dict[str, object]:
    """The metadata.yaml content for `files` (in order) holding `topics`."""
    used = [f for f in files if f.count]
    start = min((f.start_ns for f in used), default=0)
    end = max((f.end_ns for f in used), default=0)
    start, duration = _span(start, end) if used else (0, 0)
    totals = {t.name: sum(f.counts.get(t.name, 0) for f in files) for t in topics}
    return {'rosbag2_bagfile_information': {
        'version': contract.BAG_VERSION,
        'storage_identifier': storage,
        'relative_file_paths': [f.name for f in files],
        'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': sum(totals.values()),
        'topics_with_message_count': [{
            'topic_metadata': {'name': t.name, 'type': t.msgtype, 'serialization_format': 'cdr',
                               'offered_qos_profiles': dump_qos_v9(t.qos), 'type_description_hash': t.type_hash},
            'message_count': totals[t.name]} for t in topics],
        'compression_format': '',
        'compression_mode': '',
        'files': [{'path': f.name, 'starting_time': {'nanoseconds_since_epoch': _span(f.start_ns, f.end_ns)[0]},
                   'duration': {'nanoseconds': _span(f.start_ns, f.end_ns)[1]}, 'message_count': f.count}
                  for f in files],
        'custom_data': None,
        'ros_distro': 'rosbags',
    }}


def write_metadata(folder: Path, storage: str, topics: list[TopicMeta], files: list[FileStats]) -> None:
    """Replace `folder`/metadata.yaml atomically (write a temp file, fsync, rename)."""
    yaml = YAML(typ='safe')
    yaml.default_flow_style = False
    text = StringIO()
    yaml.dump(metadata_dict(storage, topics, files), text)
    tmp = folder / 'metadata.yaml.tmp'
    try:
        with open(tmp, 'w', encoding='utf8') as fh:
            fh.write(text.getvalue())
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, folder / 'metadata.yaml')
    except OSError:
        tmp.unlink(missing_ok=True)  # the previous metadata.yaml stays as it was
        raise
