"""metadata.yaml (rosbag2 version 9) for bags of several storage files, written atomically."""

from __future__ import annotations

import dataclasses
import json
import os
from io import StringIO
from pathlib import Path
from typing import TYPE_CHECKING

from rosbags.interfaces import Qos
from rosbags.rosbag2.metadata import dump_qos_v9
from ruamel.yaml import YAML
from ruamel.yaml.error import YAMLError

from evarobot_lowlevel.interfaces import contract

if TYPE_CHECKING:
    from evarobot_lowlevel.sim.params import Scenario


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


PLANT_KEY = 'evarobot_lowlevel.plant'  # custom_data: JSON {"parameters": plant.*, "truth": plant_truth.*}


def plant_custom_data(parameters: dict[str, object], truth: dict[str, float]) -> dict[str, str]:
    """custom_data recording how the simulated robot differs from the model (its resolved values too)."""
    return {PLANT_KEY: json.dumps({'parameters': parameters, 'truth': truth}, sort_keys=True)}


def scenario_custom_data(scenario: Scenario) -> dict[str, str]:
    """custom_data of a bag recorded from `scenario`: its `plant.*` parameters and the plant's resolved truth."""
    params = {k: v for k, v in scenario.to_flat().items() if k.startswith('plant.')}
    return plant_custom_data(params, scenario.plant_truth())


def read_custom_data(folder: str | os.PathLike[str]) -> dict[str, str]:
    """custom_data of a bag folder's metadata.yaml ({} when absent or unreadable)."""
    try:
        info = YAML(typ='safe').load((Path(folder) / 'metadata.yaml').read_text(encoding='utf8'))
        data = info['rosbag2_bagfile_information'].get('custom_data') or {}
    except (OSError, ValueError, KeyError, TypeError, AttributeError, RecursionError, YAMLError):
        return {}  # a damaged metadata.yaml (recover rewrites it) has no custom_data to keep
    return {str(k): str(v) for k, v in data.items()} if isinstance(data, dict) else {}


def plant_of_bag(folder: str | os.PathLike[str]) -> dict[str, dict] | None:
    """{"parameters": ..., "truth": ...} of the simulated robot a bag was recorded from (None if not recorded)."""
    text = read_custom_data(folder).get(PLANT_KEY)
    if text is None:
        return None
    try:
        value = json.loads(text)
    except ValueError:
        return None
    return value if isinstance(value, dict) else None


def metadata_dict(storage: str, topics: list[TopicMeta], files: list[FileStats],
                  custom_data: dict[str, str] | None = None) -> dict[str, object]:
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
        'custom_data': dict(custom_data) if custom_data else None,
        'ros_distro': contract.ros_distro(),
    }}


def write_metadata(folder: Path, storage: str, topics: list[TopicMeta], files: list[FileStats],
                   custom_data: dict[str, str] | None = None) -> None:
    """Replace `folder`/metadata.yaml atomically (write a temp file, fsync, rename)."""
    yaml = YAML(typ='safe')
    yaml.default_flow_style = False
    text = StringIO()
    yaml.dump(metadata_dict(storage, topics, files, custom_data), text)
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
