"""Validated parameter dataclasses and the ROS-style YAML (`/**: ros__parameters:`) they load from."""

from __future__ import annotations

import dataclasses
import math
import re
import sys
from pathlib import Path
from typing import Any, ClassVar, TypeVar

import yaml

from evarobot_lowlevel.errors import ParameterError

T = TypeVar('T', bound='Parameters')


def param(
    default: Any,
    low: float | None = None,
    high: float | None = None,
    doc: str = '',
    choices: tuple[str, ...] = (),
    name: str = '',
    flat_alias: bool = True,
) -> Any:
    """Declare one parameter: default, inclusive range (or string choices) and a one-line description.

    `name`: its dotted name in the section when that is not the field's (a group: `robust.change.threshold`);
    the section's flat name of the field (`estimator.change_threshold`) is then still read, as deprecated,
    unless `flat_alias` is False (a parameter that never had a flat name).
    """
    meta = {'low': low, 'high': high, 'doc': doc, 'choices': choices, 'name': name, 'flat_alias': flat_alias}
    return dataclasses.field(default=default, metadata=meta)


@dataclasses.dataclass(frozen=True)
class Parameters:
    """Base of every component's parameter set; validates types and ranges on construction."""

    section: ClassVar[str] = ''

    def __post_init__(self) -> None:
        """Check every field against its declared type and range."""
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            coerced = check_value(self.qualified(field.name), field, value)
            object.__setattr__(self, field.name, coerced)

    @classmethod
    def qualified(cls, name: str) -> str:
        """Dotted ROS parameter name of a field, e.g. `motor.gear_ratio`, `estimator.robust.change.threshold`."""
        fields = {f.name: f for f in dataclasses.fields(cls)}
        own = fields[name].metadata.get('name') if name in fields else ''
        rel = own or name
        return f'{cls.section}.{rel}' if cls.section else rel

    @classmethod
    def deprecated_names(cls) -> dict[str, str]:
        """Each deprecated name (the flat one of a field declared with a `name`) and the name it is read as."""
        return {(f'{cls.section}.{f.name}' if cls.section else f.name): cls.qualified(f.name)
                for f in dataclasses.fields(cls) if f.metadata.get('name') and f.metadata.get('flat_alias', True)}

    @classmethod
    def from_flat(cls: type[T], values: dict[str, Any]) -> T:
        """Build from a flat `{dotted name: value}` mapping; names of other sections are ignored."""
        kwargs = {}
        for field in dataclasses.fields(cls):
            key = cls.qualified(field.name)
            if key in values:
                kwargs[field.name] = values[key]
        return cls(**kwargs)

    def to_flat(self) -> dict[str, Any]:
        """Flat `{dotted name: value}` mapping of this parameter set."""
        return {self.qualified(f.name): getattr(self, f.name) for f in dataclasses.fields(self)}

    def replace(self: T, **changes: Any) -> T:
        """Copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)


def describe_range(field: dataclasses.Field) -> str:
    """Human-readable allowed values of a field."""
    meta = field.metadata
    if meta.get('choices'):
        return 'one of ' + '|'.join(meta['choices'])
    if field.type in ('bool', bool):
        return 'true or false'
    low, high = meta.get('low'), meta.get('high')
    kind = 'an integer' if field.type in ('int', int) else 'a finite number'
    if low is None and high is None:
        return kind
    return f'{kind} in [{low}, {high}]'


def check_value(name: str, field: dataclasses.Field, value: Any) -> Any:
    """Return `value` coerced to the field's type, or raise ParameterError naming the allowed range."""
    meta = field.metadata
    allowed = describe_range(field)
    ftype = field.type
    bad = ParameterError(f'{name} = {value!r} is invalid: must be {allowed}')
    if ftype in ('bool', bool):
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in ('true', 'false'):
            return value.lower() == 'true'
        raise bad
    if ftype in ('str', str):
        if not isinstance(value, str) or (meta.get('choices') and value not in meta['choices']):
            raise bad
        return value
    if isinstance(value, bool):
        raise bad
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise bad from None
    if not math.isfinite(number):
        raise bad
    if ftype in ('int', int):
        if number != int(number):
            raise bad
        number = int(number)
    low, high = meta.get('low'), meta.get('high')
    if (low is not None and number < low) or (high is not None and number > high):
        raise bad
    return number


def flatten(tree: dict[str, Any], prefix: str = '') -> dict[str, Any]:
    """Nested YAML mapping to dotted names, as ROS 2 does for `ros__parameters`."""
    flat: dict[str, Any] = {}
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            flat.update(flatten(value, f'{name}.'))
        else:
            flat[name] = value
    return flat


_NUMBER = re.compile(r'[-+]?(\d[\d_]*(\.\d*)?|\.\d+)([eE][-+]?\d+)?|[-+]?\.?(inf|Inf|INF)|\.?(nan|NaN|NAN)')


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader that refuses duplicate keys and quoted numbers (a typo must not pass silently)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        """A mapping; the same key twice is an error naming its line."""
        seen: set[Any] = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)  # type: ignore[no-untyped-call]
            if key in seen:
                raise ParameterError(f'line {key_node.start_mark.line + 1}: duplicate key {key!r}')
            seen.add(key)
        return super().construct_mapping(node, deep=deep)

    def construct_yaml_str(self, node: yaml.ScalarNode) -> str:
        """A string; a quoted number is an error (write 5, not '5')."""
        value = self.construct_scalar(node)
        if node.style in ('"', "'") and _NUMBER.fullmatch(value.strip()):
            raise ParameterError(f'line {node.start_mark.line + 1}: quoted number {node.style}{value}{node.style}: '
                                 f'write {value} (a quoted value is a string)')
        return value


_StrictLoader.add_constructor('tag:yaml.org,2002:str', _StrictLoader.construct_yaml_str)
_StrictLoader.add_constructor('tag:yaml.org,2002:map', _StrictLoader.construct_mapping)


MAX_FILE_BYTES = 256 * 1024  # a parameter file is at most this big (every parameter fits in a few KiB)
MAX_FILE_LINES = 5000  # ... and at most this many lines (sections, parameters)
_ALIAS = re.compile(r'(^|[\s\[{,:-])\*[^\s,\]}]+')  # a YAML alias outside a quoted string (roughly)


def load_strict_yaml(path: Path, what: str) -> Any:
    """A YAML file read with the strict loader, bounded (MAX_FILE_BYTES, MAX_FILE_LINES, no aliases); every
    failure is one ParameterError line naming the file."""
    try:
        with open(path, 'rb') as fh:
            raw = fh.read(MAX_FILE_BYTES + 1)  # bounded: also a pipe or /dev/zero ends here
        if len(raw) > MAX_FILE_BYTES:
            raise ParameterError(f'larger than {MAX_FILE_BYTES // 1024} KiB: not a {what}')
        text = raw.decode('utf8')
        if text.count('\n') > MAX_FILE_LINES:
            raise ParameterError(f'more than {MAX_FILE_LINES} lines: not a {what}')
        if '*' in text and _ALIAS.search(text):
            raise ParameterError(f'YAML aliases (*name) are not allowed in a {what}')
        return yaml.load(text, Loader=_StrictLoader)  # noqa: S506 - a SafeLoader
    except OSError as err:
        raise ParameterError(f'{path}: cannot read {what} ({err.strerror or err})') from None
    except UnicodeDecodeError:
        raise ParameterError(f'{path}: not a text file (not UTF-8): not a {what}') from None
    except ParameterError as err:
        raise ParameterError(f'{path}: {err}') from None
    except yaml.YAMLError as err:
        raise ParameterError(f'{path}: not valid YAML ({str(err).splitlines()[0]})') from None
    except (RecursionError, ValueError, TypeError) as err:
        raise ParameterError(f'{path}: not a {what} ({type(err).__name__})') from None


def read_yaml(path: str | Path, node_name: str | None = None) -> dict[str, Any]:
    """Flat parameters of a ROS 2 parameter file: the `/**` entry, then the node's own entry over it
    (`/**/NODE`, `NODE` or `/NODE`).

    Duplicate keys and quoted numbers are errors.
    """
    path = Path(path)
    tree = load_strict_yaml(path, 'parameter file')
    if not isinstance(tree, dict):
        raise ParameterError(f'{path}: expected a mapping of node names to ros__parameters')
    flat: dict[str, Any] = {}
    keys = ['/**'] + ([f'/**/{node_name}', node_name, f'/{node_name}'] if node_name else [])
    found = False
    for key in keys:
        entry = tree.get(key)
        if entry is None:
            continue
        if not isinstance(entry, dict) or not isinstance(entry.get('ros__parameters'), dict):
            raise ParameterError(f'{path}: entry {key!r} has no ros__parameters mapping')
        flat.update(flatten(entry['ros__parameters']))
        found = True
    if not found:
        raise ParameterError(f'{path}: no "/**: ros__parameters:" entry')
    return flat


_NOTED: set[str] = set()  # deprecated names already noted in this process


def current_names(flat: dict[str, Any], classes: list[type[Parameters]], origin: str) -> dict[str, Any]:
    """`flat` with each deprecated name replaced by its name now (`Parameters.deprecated_names`), noted once per
    process in one line on stderr; a deprecated name together with its new one is a ParameterError."""
    renamed = {old: new for cls in classes for old, new in cls.deprecated_names().items()}
    old_names = [name for name in flat if name in renamed]
    if not old_names:
        return flat
    out = {name: value for name, value in flat.items() if name not in renamed}
    for old in old_names:
        new = renamed[old]
        if new in out:
            raise ParameterError(f'{origin}: {old} and {new} are the same parameter (the first is its deprecated '
                                 'name): give one')
        out[new] = flat[old]
        if old not in _NOTED:
            _NOTED.add(old)
            print(f'note: {old} is deprecated, read as {new}', file=sys.stderr)
    return out


def check_known(flat: dict[str, Any], classes: list[type[Parameters]], origin: str) -> None:
    """Raise ParameterError for a name no parameter class declares (a typo must not pass silently)."""
    known = {cls.qualified(f.name) for cls in classes for f in dataclasses.fields(cls)}
    for name in flat:
        if name not in known and name != 'use_sim_time':
            raise ParameterError(f'{origin}: unknown parameter {name!r}')


def config_dir() -> Path:
    """Folder of the shipped YAML files (source tree, or `share/` of an installed package)."""
    here = Path(__file__).resolve().parent
    candidates = [here.parent / 'config']
    try:
        from ament_index_python.packages import get_package_share_directory

        candidates.append(Path(get_package_share_directory('evarobot_lowlevel')) / 'config')
    except Exception:  # noqa: BLE001 - ament_index is optional
        pass
    for candidate in candidates:
        if (candidate / 'evarobot.yaml').is_file():
            return candidate
    return candidates[0]
