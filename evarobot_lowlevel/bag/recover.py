"""`evarobot recover`: make a bag readable after its writer died (SIGKILL, power loss, full disk).

Keeps every storage file that reads, salvages the complete records of truncated MCAP files, drops what
cannot be read (kept aside as `*.truncated`), and rewrites metadata.yaml from what is left.
"""

from __future__ import annotations

import dataclasses
import glob
import os
import re
import shutil
from pathlib import Path

from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import Stores, get_typestore, get_types_from_msg

from evarobot_lowlevel.bag import contract
from evarobot_lowlevel.bag.mcap_salvage import Salvage, salvage_messages
from evarobot_lowlevel.bag.metadata import FileStats, TopicMeta, write_metadata
from evarobot_lowlevel.bag.reader import _ROSBAGS_ERRORS, describe
from evarobot_lowlevel.errors import BagError

STORAGE_OF_SUFFIX = {'.mcap': 'mcap', '.db3': 'sqlite3'}


@dataclasses.dataclass
class RecoveryReport:
    """What `recover_bag` did."""

    path: Path
    kept: list[str] = dataclasses.field(default_factory=list)
    salvaged: dict[str, int] = dataclasses.field(default_factory=dict)  # file → messages rescued
    dropped: dict[str, str] = dataclasses.field(default_factory=dict)  # file → why
    messages: int = 0
    source: Path | None = None  # the `.partial-<pid>` folder the bag was recovered from

    def lines(self) -> list[str]:
        """Human-readable summary."""
        out = [f'{self.path}: {self.messages} messages in {len(self.kept)} files'
               + (f' (recovered from {self.source.name})' if self.source else '')]
        out += [f'  salvaged {n} messages from {name}' for name, n in self.salvaged.items()]
        out += [f'  dropped {name}: {why}' for name, why in self.dropped.items()]
        return out


def _natural(path: Path) -> list[object]:
    return [int(p) if p.isdigit() else p for p in re.split(r'(\d+)', path.name)]


def _stats(path: Path) -> tuple[FileStats, list[TopicMeta]]:
    """Message counts and topics of one storage file read on its own (raises on unreadable files)."""
    stats = FileStats(path.name)
    with AnyReader([path], default_typestore=contract.typestore()) as reader:
        topics = {c.topic: TopicMeta(c.topic, c.msgtype, list(getattr(c.ext, 'offered_qos_profiles', [])),
                                     c.digest or '') for c in reader.connections}
        for conn, t_ns, _ in reader.messages():
            stats.add(conn.topic, t_ns)
    return stats, list(topics.values())


def _rewrite_salvaged(broken: Path, target_dir: Path) -> tuple[Path, int, Salvage]:
    """Write the complete records of a truncated MCAP `broken` to a fresh `<stem>.mcap` in `target_dir`."""
    state = Salvage()
    stem = broken.stem
    tmp = target_dir / f'.recover-{stem}'
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    count = 0
    try:
        writer = Writer(tmp / stem, version=contract.BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        writer.open()
        conns: dict[int, object] = {}
        for cid, t_ns, data in salvage_messages(broken, state):
            if cid not in conns:
                chan = state.channels[cid]
                schema = state.schemas[chan.schema_id]
                msgdef = schema.data.decode()
                store = get_typestore(Stores.EMPTY)
                store.register(get_types_from_msg(msgdef, schema.name))
                qos = parse_qos(chan.metadata.get('offered_qos_profiles', ''))
                conns[cid] = writer.add_connection(chan.topic, schema.name, msgdef=msgdef,
                                                   rihs01=store.hash_rihs01(schema.name),
                                                   serialization_format=chan.message_encoding,
                                                   offered_qos_profiles=qos)
            writer.write(conns[cid], t_ns, data)  # type: ignore[arg-type]
            count += 1
        writer.close()
        out = tmp / stem / f'{stem}.mcap'
        return out, count, state
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


PARTIAL = re.compile(r'^(?P<name>.+)\.partial-(?P<pid>\d+)$')


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def find_partial(path: Path) -> tuple[Path, Path] | None:
    """(temp folder, final bag path) when `path` is, or names the bag of, a killed writer's `.partial-<pid>`."""
    match = PARTIAL.match(path.name)
    if match and path.is_dir():
        partial, target = path, path.with_name(match['name'])
    elif not path.exists():
        found = sorted(p for p in path.parent.glob(f'{glob.escape(path.name)}.partial-*')
                       if p.is_dir() and PARTIAL.match(p.name))
        if not found:
            return None
        if len(found) > 1:
            raise BagError(f'{path}: several unfinished writes ({", ".join(p.name for p in found)}); '
                           'recover one of them by its name')
        partial, target = found[0], path
    else:
        return None
    pid = int(PARTIAL.match(partial.name)['pid'])  # type: ignore[index]
    if pid != os.getpid() and _alive(pid):
        raise BagError(f'{partial}: still being written by process {pid}')
    return partial, target


def recover_partial(partial: Path, target: Path) -> RecoveryReport:
    """Recover the bag a killed `atomic_bag` writer left in `partial`, and move it to `target`."""
    if target.exists():
        raise BagError(f'{target}: exists already; cannot move the recovered {partial.name} there')
    inner = partial / target.name
    if not inner.is_dir():
        raise BagError(f'{partial}: no {target.name} folder inside: nothing to recover')
    report = recover_bag(inner)
    os.rename(inner, target)
    shutil.rmtree(partial, ignore_errors=True)
    report.path = target
    report.source = partial
    return report


def recover(path: str | Path) -> RecoveryReport:
    """`evarobot recover`: a killed writer's `.partial-<pid>` folder (given, or next to the missing `path`)
    becomes the bag it was writing; otherwise the bag folder at `path` is recovered in place."""
    path = Path(path)
    partial = find_partial(path)
    if partial is not None:
        return recover_partial(*partial)
    return recover_bag(path)


def recover_bag(path: str | Path) -> RecoveryReport:
    """Recover the bag folder at `path` in place; BagError if nothing in it can be read."""
    path = Path(path)
    if not path.exists():
        raise BagError(f'{path}: no such bag folder (and no {path.name}.partial-* left by a killed writer)')
    if not path.is_dir():
        raise BagError(f'{path}: not a bag folder')
    report = RecoveryReport(path)
    candidates = sorted((p for p in path.iterdir() if p.suffix in STORAGE_OF_SUFFIX and p.is_file()), key=_natural)
    hidden = sorted((d for d in path.iterdir() if d.is_dir() and d.name.startswith('.split-')), key=_natural)
    for folder in hidden:  # splits a killed ChunkedBagWriter left open
        candidates += sorted((p for p in folder.rglob('*') if p.suffix in STORAGE_OF_SUFFIX), key=_natural)
    storages = {STORAGE_OF_SUFFIX[p.suffix] for p in candidates}
    if not candidates:
        raise BagError(f'{path}: no .mcap or .db3 storage files to recover')
    if len(storages) > 1:
        raise BagError(f'{path}: mixes mcap and sqlite3 files; cannot recover')
    storage = storages.pop()
    files: list[FileStats] = []
    topics: dict[str, TopicMeta] = {}
    for file in candidates:
        inside = file.parent == path
        try:
            stats, found = _stats(file)
        except _ROSBAGS_ERRORS as err:
            reason = describe(err)
            rescued = 0
            if file.suffix == '.mcap':
                fresh, rescued, state = _rewrite_salvaged(file, path)
                if rescued:
                    target = path / (file.name if inside else f'{file.stem}.mcap')
                    if inside:
                        file.rename(file.with_name(file.name + '.truncated'))
                    shutil.move(str(fresh), str(target))
                    shutil.rmtree(fresh.parent.parent, ignore_errors=True)
                    stats, found = _stats(target)
                    report.salvaged[target.name] = rescued
                    reason = state.problem or reason
                else:
                    shutil.rmtree(fresh.parent.parent, ignore_errors=True)
                    reason = state.problem or reason
            if not rescued:
                report.dropped[file.name] = reason
                if inside:
                    file.rename(file.with_name(file.name + '.truncated'))
                continue
        else:
            if not inside:
                shutil.move(str(file), str(path / file.name))
        if stats.count:
            files.append(stats)
            report.kept.append(stats.name)
        for meta in found:
            topics.setdefault(meta.name, meta)
    for folder in hidden:
        shutil.rmtree(folder, ignore_errors=True)
    if not files:
        raise BagError(f'{path}: no readable messages in {", ".join(p.name for p in candidates)}')
    write_metadata(path, storage, list(topics.values()), files)
    report.messages = sum(f.count for f in files)
    return report
