"""A whole MCAP bag (folder with metadata.yaml, or one .mcap file) read through `mcap_read.scan`.

The storage files are the truth: metadata.yaml only says which files belong to the bag and how many
messages it should hold. Every difference (a missing file, fewer messages than listed, a damaged chunk,
a message whose channel record was lost) becomes a line in `losses`.
"""

from __future__ import annotations

import dataclasses
import gc
from pathlib import Path

from ruamel.yaml import YAML

from evarobot_lowlevel.bag.mcap_read import Corrupt, Scan, scan
from evarobot_lowlevel.errors import BagError


@dataclasses.dataclass
class Topic:
    """One topic's messages in file order."""

    name: str
    msgtype: str
    qos_text: str
    t_ns: list[int] = dataclasses.field(default_factory=list)
    raw: list[bytes] = dataclasses.field(default_factory=list)
    msgdef: str = ''


@dataclasses.dataclass
class McapBag:
    """Topics, files read and every loss found."""

    path: Path
    files: list[Path]
    topics: dict[str, Topic]
    losses: list[str]
    scans: list[Scan]

    @property
    def message_count(self) -> int:
        """Messages read."""
        return sum(len(t.t_ns) for t in self.topics.values())


def _metadata(path: Path) -> tuple[list[str] | None, int | None, str | None]:
    """(relative file paths, message count, problem) from metadata.yaml, tolerating any damage."""
    try:
        doc = YAML(typ='safe').load((path / 'metadata.yaml').read_text(encoding='utf8'))
        info = doc['rosbag2_bagfile_information']
        files = info.get('relative_file_paths')
        count = info.get('message_count')
        if not isinstance(files, list) or not all(isinstance(f, str) and f for f in files):
            return None, None, 'metadata.yaml: relative_file_paths is not a list of file names'
        if not isinstance(count, int) or isinstance(count, bool) or count < 0:
            return files, None, f'metadata.yaml: message_count {count!r} is not a count (ignored)'
        return files, count, None
    except Exception as err:  # noqa: BLE001 - any damage to the YAML is reported, the files still read
        text = ' '.join(str(err).split())[:120] or type(err).__name__
        return None, None, f'metadata.yaml unreadable ({text}): reading the .mcap files present'


def storage_files(path: Path) -> tuple[list[Path], int | None, list[str]]:
    """The .mcap files of a bag, the count metadata.yaml states, and problems with the listing."""
    if path.is_file():
        return [path], None, []
    listed, count, problem = _metadata(path)
    notes = [problem] if problem else []
    present = sorted(p for p in path.iterdir() if p.suffix == '.mcap' and p.is_file())
    if listed is None:
        return present, None, notes
    files = []
    for name in listed:
        file = path / name
        if '/' in name or name.startswith('.') or not file.is_file():
            notes.append(f'{name}: listed in metadata.yaml but missing')
        else:
            files.append(file)
    extra = [p for p in present if p not in files]
    if extra:
        notes.append(f'{", ".join(p.name for p in extra)}: not listed in metadata.yaml (read anyway)')
        files += extra
    return files, count, notes


def read_mcap(path: Path, wanted: set[str] | None = None) -> McapBag:
    """Messages of topics in `wanted` (all if None) and the message count of every topic."""
    enabled = gc.isenabled()
    gc.disable()  # see mcap_read.scan
    try:
        return _read_mcap(path, wanted)
    finally:
        if enabled:
            gc.enable()


def _read_mcap(path: Path, wanted: set[str] | None) -> McapBag:
    files, stated, losses = storage_files(path)
    if not files:
        raise BagError(f'{path}: no .mcap storage files')
    topics: dict[str, Topic] = {}
    scans = []
    for file in files:
        known_lost, unknown = 0, False
        try:
            found = scan(file)
        except (Corrupt, OSError) as err:
            raise BagError(f'{file}: {err}') from None
        scans.append(found)
        for loss in found.losses:
            losses.append(loss.line())
            if loss.messages is None:
                unknown = True
            else:
                known_lost += loss.messages
        by_channel: dict[int, Topic | None] = {}
        orphans: dict[int, int] = {}
        for cid, chan in found.channels.items():
            schema = found.schemas.get(chan.schema_id)
            if schema is None:
                continue
            topic = topics.get(chan.topic)
            if topic is None:
                topic = topics[chan.topic] = Topic(chan.topic, schema.name, chan.metadata.get('offered_qos_profiles', ''),
                                                   msgdef=schema.data.decode(errors='replace'))
            by_channel[cid] = topic
        for cid, t_ns, data in found.messages:
            topic = by_channel.get(cid)
            if topic is None:
                orphans[cid] = orphans.get(cid, 0) + 1
                continue
            topic.t_ns.append(t_ns)
            if wanted is None or topic.name in wanted:
                topic.raw.append(data)
        for cid, count in orphans.items():
            losses.append(f'{file.name}: {count} messages on channel {cid}, whose channel or schema record is lost: '
                          f'{count} messages lost')
            known_lost += count
        if found.expected is not None and not unknown:
            read = len(found.messages)
            if read + known_lost < found.expected:
                missing = found.expected - read - known_lost
                losses.append(f'{file.name}: the summary lists {found.expected} messages, {read} were read: '
                              f'{missing} more messages lost')
    read = sum(len(t.t_ns) for t in topics.values())
    if stated is not None and stated != read and stated > 0:
        losses.append(f'metadata.yaml lists {stated} messages, the storage files hold {read}')
    return McapBag(path, files, topics, losses, scans)
