"""`evarobot recover`: make a bag readable after its writer died (SIGKILL, power loss, full disk).

Keeps every storage file that reads, salvages the complete records of truncated MCAP files, drops what
cannot be read (kept aside as `*.truncated`), and rewrites metadata.yaml from what is left.

Over 300 lines on purpose: every step that moves or writes a file (aside, reindex, partial bags) is here,
so the rule that the only copy is never written over can be checked in one place.
"""

from __future__ import annotations

import dataclasses
import errno
import glob
import os
import re
import shutil
from pathlib import Path

from rosbags.highlevel import AnyReader
from rosbags.rosbag2.metadata import parse_qos

from evarobot_lowlevel.interfaces import contract
from evarobot_lowlevel.bag.mcap_read import Corrupt, Scan, scan
from evarobot_lowlevel.bag.mcap_write import McapWriter
from evarobot_lowlevel.bag.metadata import FileStats, TopicMeta, read_custom_data, write_metadata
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
    losses: list[str] = dataclasses.field(default_factory=list)  # one line per loss found
    originals: dict[str, str] = dataclasses.field(default_factory=dict)  # reindexed file → its original's name

    def lines(self) -> list[str]:
        """Human-readable summary: what was kept, and every loss."""
        out = [f'{self.path}: {self.messages} messages in {len(self.kept)} files'
               + (f' (recovered from {self.source.name})' if self.source else '')]
        out += [f'  reindexed {name}: {n} messages kept (original kept as {self.originals[name]})'
                if name in self.originals else f'  reindexed {name}: {n} messages kept'
                for name, n in self.salvaged.items()]
        out += [f'  lost: {line}' for line in self.losses]
        out += [f'  dropped {name}: {why}' for name, why in self.dropped.items()]
        if not self.losses and not self.dropped:
            out.append('  nothing lost')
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


SPACE_MARGIN_BYTES = 1 << 20  # free space kept beyond a reindexed copy's size


def _aside(file: Path, suffix: str = '.damaged') -> Path:
    """A free name beside `file` for its damaged original: `<name>.damaged`, else `<name>.damaged-<n>`."""
    aside = file.with_name(file.name + suffix)
    n = 1
    while aside.exists() or aside.is_symlink():
        aside = file.with_name(f'{file.name}{suffix}-{n}')
        n += 1
    return aside


def _space_error(path: Path, need: int, free: int, what: str) -> BagError:
    return BagError(f'{path}: {what} needs {need / 1e6:.1f} MB free on its disk, {free / 1e6:.1f} MB are: free '
                    f'{(need - free) / 1e6:.1f} MB or copy the bag to a disk with room (nothing was changed)')


def _reindex(found: Scan, target: Path, name: str) -> tuple[FileStats, list[TopicMeta], int]:
    """Write the readable messages of `found` to a fresh, complete, checksummed MCAP at `target` (a new file;
    removed again if the write fails). The stats carry the file's final `name`."""
    try:
        writer = McapWriter(target)
    except OSError as err:
        raise BagError(f'{target}: cannot create the reindexed copy: {err.strerror or err}') from None
    stats = FileStats(name)
    topics: dict[str, TopicMeta] = {}
    schema_ids: dict[int, int] = {}
    channel_ids: dict[int, int] = {}
    orphans = 0
    try:
        for cid, chan in found.channels.items():
            schema = found.schemas.get(chan.schema_id)
            if schema is None:
                continue
            if schema.id not in schema_ids:
                schema_ids[schema.id] = writer.add_schema(schema.name, schema.data.decode(errors='replace'),
                                                          schema.encoding)
            channel_ids[cid] = writer.add_channel(chan.topic, schema_ids[schema.id], chan.metadata,
                                                  chan.message_encoding)
            try:
                qos = parse_qos(chan.metadata.get('offered_qos_profiles', ''))
            except Exception:  # noqa: BLE001 - damaged QoS text only loses the QoS
                qos = []
            topics.setdefault(chan.topic, TopicMeta(chan.topic, schema.name, qos, chan.metadata.get('topic_type_hash', '')))
        names = {cid: found.channels[cid].topic for cid in channel_ids}
        for cid, t_ns, data in found.messages:
            new = channel_ids.get(cid)
            if new is None:
                orphans += 1
                continue
            writer.write(new, t_ns, data)
            stats.add(names[cid], t_ns)
        writer.close()
    except BaseException as err:
        writer.abort()
        target.unlink(missing_ok=True)
        if isinstance(err, OSError):
            free = shutil.disk_usage(target.parent).free
            raise _space_error(target.parent, _needed(found), free, f'reindexing {name}') from None \
                if err.errno in (errno.ENOSPC, errno.EDQUOT) else \
                BagError(f'{target}: cannot write the reindexed copy: {err.strerror or err} (nothing was changed)')
        raise
    return stats, list(topics.values()), orphans


def _needed(found: Scan) -> int:
    """Bytes a reindexed copy of `found` takes at most (records, indexes and summary), with a margin."""
    return sum(len(data) + 64 for _, _, data in found.messages) + 65536 + SPACE_MARGIN_BYTES


def _source(file: Path) -> Path:
    """What to read for `file`: the file, or, when it is empty and an earlier run kept the original aside,
    that `<name>.damaged` original (never renamed or written)."""
    damaged = file.with_name(file.name + '.damaged')
    try:
        if file.stat().st_size == 0 and damaged.is_file() and damaged.stat().st_size > 0:
            return damaged
    except OSError:
        pass
    return file


def _stats_of(found: Scan, name: str) -> tuple[FileStats, list[TopicMeta]]:
    """Counts and topics of a sound file's scan."""
    stats = FileStats(name)
    topic_of = {cid: c.topic for cid, c in found.channels.items()}
    for cid, t_ns, _ in found.messages:
        if cid in topic_of:
            stats.add(topic_of[cid], t_ns)
    topics = {}
    for c in found.channels.values():
        schema = found.schemas.get(c.schema_id)
        if schema is not None:
            try:
                qos = parse_qos(c.metadata.get('offered_qos_profiles', ''))
            except Exception:  # noqa: BLE001
                qos = []
            topics.setdefault(c.topic, TopicMeta(c.topic, schema.name, qos, c.metadata.get('topic_type_hash', '')))
    return stats, list(topics.values())


def _recover_mcap(file: Path, path: Path, report: RecoveryReport) -> tuple[FileStats, list[TopicMeta]] | None:
    """Keep a sound .mcap as it is; reindex a damaged or truncated one into a new file beside it, which takes
    the name only once complete (the original is read only, and kept as *.damaged under a free name)."""
    source = _source(file)
    try:
        found = scan(source)
    except (Corrupt, OSError) as err:
        report.dropped[file.name] = str(err)
        if file.parent == path and source == file:
            file.rename(_aside(file))
        return None
    report.losses += [loss.line() for loss in found.losses]
    target = path / (file.name if file.parent == path else f'{file.stem}.mcap')
    if found.complete and found.summary_ok and not found.losses and source == file == target:
        return _stats_of(found, file.name)
    need, free = _needed(found), shutil.disk_usage(path).free
    if free < need:
        raise _space_error(path, need, free, f'reindexing {file.name}')
    fresh = path / f'.{target.name}.recovering-{os.getpid()}'
    fresh.unlink(missing_ok=True)
    stats, topics, orphans = _reindex(found, fresh, target.name)
    if file == target and source == file:
        aside = _aside(file)
        file.rename(aside)
        report.originals[target.name] = aside.name
    elif source != file:
        report.originals[target.name] = source.name
    if target.exists() and target.stat().st_size == 0:
        target.unlink()  # the empty file an interrupted run left; its original is `source`
    if target.exists():
        fresh.unlink()
        raise BagError(f'{target}: exists already; not replacing it with the reindexed {file.name}')
    os.rename(fresh, target)
    if orphans:
        report.losses.append(f'{file.name}: {orphans} messages on channels whose channel or schema record is lost: '
                             f'{orphans} messages lost')
    report.salvaged[target.name] = stats.count
    return stats, topics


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
    custom = read_custom_data(path)  # the run's custom_data (plant truth) survives the rewrite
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
        if file.suffix == '.mcap':
            got = _recover_mcap(file, path, report)
            if got is None:
                continue
            stats, found = got
        else:
            try:
                stats, found = _stats(file)
            except _ROSBAGS_ERRORS as err:
                report.dropped[file.name] = describe(err)
                if inside:
                    file.rename(_aside(file, '.truncated'))
                continue
            if not inside:
                shutil.move(str(file), str(path / file.name))
        files.append(stats)
        if stats.count:
            report.kept.append(stats.name)
        for meta in found:
            topics.setdefault(meta.name, meta)
    for folder in hidden:
        shutil.rmtree(folder, ignore_errors=True)
    if not any(f.count for f in files):
        why = '; '.join(report.losses[:2] + [f'{k}: {v}' for k, v in report.dropped.items()][:2])
        raise BagError(f'{path}: no readable messages in {", ".join(p.name for p in candidates)}'
                       + (f' ({why})' if why else ''))
    try:
        write_metadata(path, storage, list(topics.values()), [f for f in files if f.count], custom)
    except OSError as err:
        raise BagError(f'{path}: cannot write metadata.yaml: {err.strerror or err}'
                       + (' (free some space and run recover again)' if err.errno == errno.ENOSPC else '')) from None
    report.messages = sum(f.count for f in files)
    return report
