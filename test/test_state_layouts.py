"""Flat-array layouts (evarobot_lowlevel/state_layouts.py): each table generates its constants, names every slot once.

Compiles no kernel: it imports the layout modules and `_jit` only.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from evarobot_lowlevel import _jit, state_layouts
from evarobot_lowlevel.estimation import paper
from evarobot_lowlevel.estimation.robust import layout
from evarobot_lowlevel.trajectory import excitation

pytestmark = pytest.mark.timeout(60)

# The index constants as they were written by hand before the tables (chained offsets); ES_WORK (one
# 30-slot scratch) is now four named slots starting at the same place.
BEFORE = """
BS_COUNT=0 BS_HAVE=1 BS_PREV=2 BS_PREV_REF=6 BS_START=8 BS_ACC_PV=12 BS_ACC_PW=15 BS_ACC_ZV=18 BS_ACC_ZW=20
BS_E_V=22 BS_E_W=23 BS_NBLOCKS=24 BS_HOLDOFF=25 BS_CHANGES=26 BS_STAT=27 BS_OVER=28 BS_CAND=29 BS_WALD=30
BS_WALD_OVER=31 BS_ALARMS=32 BS_USE=33 BS_SPAN=34 BS_DRIFT=35 BS_DRIFT_OVER=36 BS_SIZE=37 CD_RIDGE=0.1
CD_PERSIST_BLOCKS=10 CLIP_SIGMAS=3.5 CP_SIZE=34 CP_BLOCKS=50 ES_SZP=0 ES_SZY=9 ES_SZZ=12 ES_THETA=21
ES_SSE=24 ES_NW=25 ES_NNW=26 ES_EPREV=27 ES_G=28 ES_H=31 ES_STAT=40 ES_SIGMA2=41 ES_LRV=42 ES_WORK=43
ES_LAGS=73 ES_RING=105 ES_RING_AT=137 ES_WSZP=138 ES_WSZY=147 ES_WSZZ=150 ES_WNW=159 ES_CSZP=160
ES_CSZY=169 ES_CSZZ=172 ES_CNW=181 ES_CTHETA=182 ES_OTHETA=185 ES_OCOV=188 ES_CCOV=197 ES_FROZEN=206
ES_OMEGA=207 ES_OMTH=216 ES_COMEGA=219 ES_COMTH=228 ES_GMM=231 ES_GWORK=232 ES_LAM=274 ES_EARLY=277
ES_SSZP=278 ES_SSZY=287 ES_SSZZ=290 ES_SNW=299 ES_SEED_IN=300 ES_DSZP=301 ES_DSZY=310 ES_DSZZ=313
ES_DNW=322 ES_SNAP=323 ES_TSZP=323 ES_CP_NEW=345 ES_CP_BLOCKS=346 ES_CP_COUNT=347 ES_CP=348 ES_WIN=654
ES_WREF=676 ES_RING_NEW=688 ES_RING_BLOCKS=689 ES_RING_COUNT=690 ES_SUMS_RING=691 ES_SIZE=2011 GMM_WORK=42
NW_LAGS=32 N_CP=9 N_RING=60 RC_B=0 RC_H=1 RC_GAMMA=2 RC_CD_GAMMA=3 RC_CD_THR=4 RC_DISCOUNT=5 RC_HOLDOFF=6
RC_EQ_V=7 RC_EQ_W=16 RC_FLOOR_V=25 RC_FLOOR_W=26 RC_ACCEPT=27 RC_ACCEPT_BLOCKS=28 RC_CAND_MAX=29
RC_COMMIT=30 RC_SEED_GAMMA=31 RC_COMMIT_BLOCKS=32 RC_BLOCK_S=33 RC_CARRY=34 RC_CARRY_CD=35 RC_EARLY_V=36
RC_EARLY_W=39 RC_EARLY_GAMMA=42 RC_SEED_FADE=43 RC_DRIFT_GAMMA=44 RC_DRIFT_K=45 RC_DRIFT_ALARM=46
RC_DRIFT_ALARM_BLOCKS=47 RC_DRIFT_ACCEPT=48 RC_DRIFT_COMMIT_BLOCKS=49 RC_DRIFT_STD_R=50
RC_RELOCATE_SLOTS=51 RC_RELOCATE_MARGIN=52 RC_CAND_MIN_BLOCKS=53 RC_DRIFT_ACCEPT_BLOCKS=54 RC_SIZE=55
RING_BLOCKS=5 SEED_IN_NONE=0.0 SEED_IN_CANDIDATE=1.0 SEED_IN_ESTIMATE=2.0 SEED_IN_CANDIDATE_KEPT=3.0
SUMS_SIZE=22
"""
BEFORE_PAPER = """
N_PHI=6 PS_THETA=0 PS_P=12 PS_PREV=48 PS_HAVE=54 PS_E_V=55 PS_E_W=56 PS_COUNT=57 PS_SSE_V=58 PS_SSE_W=59
PS_SCRATCH=60 PS_PHI=66 PS_SIZE=72
"""
FAMILIES = (layout.BLOCK, layout.EQUATION, layout.CONFIG, paper.PAPER, excitation.CONSTANTS)
MODULES = {'PS_': paper, 'XC_': excitation}  # the module of each family not in robust/layout.py


def _values(text: str) -> dict[str, float]:
    """NAME=value pairs of a block of text."""
    return {name: float(value) for name, value in (item.split('=') for item in text.split())}


def test_the_constants_are_the_ones_written_by_hand_before() -> None:
    """Every old constant keeps its value; the only renamed one is the scratch, split at the same start."""
    for module, text in ((layout, BEFORE), (paper, BEFORE_PAPER)):
        before = _values(text)
        now = {name: float(v) for name, v in vars(module).items() if name.isupper() and isinstance(v, (int, float))}
        gone = set(before) - set(now)
        assert gone == ({'ES_WORK'} if module is layout else set())
        assert {name: now[name] for name in set(before) - gone} == {name: before[name] for name in set(before) - gone}
    assert layout.ES_WORK_A == 43 and layout.ES_LAGS == 43 + 30
    added = {n for n in vars(layout) if n.startswith('ES_WORK')}
    assert added == {'ES_WORK_A', 'ES_WORK_AINV', 'ES_WORK_HINV', 'ES_WORK_SPARE'}


def test_the_generated_constants_are_current() -> None:
    """The assignments between the markers are what the tables give (python -m evarobot_lowlevel.state_layouts)."""
    expected = state_layouts.expected_blocks()
    assert len(expected) == 3
    for path, block in expected.items():
        assert state_layouts.generated_block(path) == block, f'{path}: run python -m evarobot_lowlevel.state_layouts'
    for family in FAMILIES:
        module = MODULES.get(family.prefix, layout)
        for name, value in family.offsets().items():
            assert getattr(module, name) == value and type(getattr(module, name)) is int, name


@pytest.mark.parametrize('family', FAMILIES, ids=lambda f: f.prefix)
def test_describe_names_every_slot_exactly_once(family: state_layouts.Layout) -> None:
    """A row holding its own indices: describe() returns each index once, under the row that declares it."""
    row = np.arange(family.size, dtype=np.float64)
    described = family.describe(row)
    seen: list[float] = []
    for value in described.values():
        seen.extend(value if isinstance(value, list) else [value])
    assert sorted(seen) == list(range(family.size))
    assert list(described) == [name for name, size, _ in family.rows if size > 0]
    offsets = family.offsets()
    for name, value in described.items():
        assert (value if isinstance(value, float) else value[0]) == offsets[name]
    assert family.text(row).splitlines()[0] == f'{family.rows[0][0]} = {described[family.rows[0][0]]}'


def test_describe_picks_the_layout_by_the_row_length() -> None:
    """Block, equation (full or snapshot) and configuration rows; any other length is refused."""
    assert layout.describe(np.zeros(layout.BS_SIZE)).keys() >= {'BS_CHANGES', 'BS_USE'}
    assert 'RC_EQ_V' in layout.describe(np.zeros(layout.RC_SIZE))
    snap = layout.describe(np.arange(layout.ES_SNAP, dtype=float))
    assert snap['ES_DNW'] == layout.ES_DNW and 'ES_TSZP' not in snap
    assert 'ES_SUMS_RING' in layout.describe(np.zeros(layout.ES_SIZE))
    with pytest.raises(ValueError, match='none of'):
        layout.describe(np.zeros(5))


def test_a_table_refuses_a_name_twice_or_without_its_prefix() -> None:
    """The table is the one declaration: a duplicate or a stray prefix is an error, not a silent overlap."""
    with pytest.raises(ValueError, match='twice'):
        state_layouts.Layout('XX_', (('XX_A', 1, ''), ('XX_A', 2, '')))
    with pytest.raises(ValueError, match='bad row'):
        state_layouts.Layout('XX_', (('YY_A', 1, ''),))
    table = state_layouts.Layout('XX_', (('XX_A', 2, 'two'), ('XX_MARK', 0, 'here'), ('XX_B', 1, 'one')))
    assert table.offsets() == {'XX_A': 0, 'XX_MARK': 2, 'XX_B': 2, 'XX_SIZE': 3}
    assert table.source().splitlines() == ['XX_A = 0  # 2 slots: two', 'XX_MARK = 2  # a position: here',
                                           'XX_B = 2  # 1 slot: one', 'XX_SIZE = 3']


def _tree(root: Path) -> None:
    """A package folder with _jit.py and kernel sources, one of them in a subpackage."""
    (root / 'estimation' / 'robust').mkdir(parents=True)
    (root / 'model').mkdir()
    (root / '_jit.py').write_text('# jit\n')
    (root / 'model' / 'plant.py').write_text('A = 1\n')
    (root / 'estimation' / 'stream.py').write_text('B = 2\n')
    (root / 'estimation' / 'robust' / 'sums.py').write_text('C = 3\n')


def test_the_cache_hash_covers_subpackages(tmp_path: Path) -> None:
    """An edit in estimation/robust/ starts a new numba cache; bytecode caches and other files do not."""
    _tree(tmp_path)
    before = _jit.source_hash(tmp_path)
    assert _jit.source_hash(tmp_path) == before
    (tmp_path / 'estimation' / 'robust' / '__pycache__').mkdir()
    (tmp_path / 'estimation' / 'robust' / '__pycache__' / 'x.py').write_text('stale\n')
    (tmp_path / 'estimation' / 'robust' / 'notes.txt').write_text('not a source\n')
    assert _jit.source_hash(tmp_path) == before
    (tmp_path / 'estimation' / 'robust' / 'sums.py').write_text('C = 4\n')
    edited = _jit.source_hash(tmp_path)
    assert edited != before
    (tmp_path / 'estimation' / 'robust' / 'sums.py').rename(tmp_path / 'estimation' / 'robust' / 'other.py')
    assert _jit.source_hash(tmp_path) != edited  # a move changes the kernels' file names numba keys on
    (tmp_path / 'estimation' / 'robust' / 'deeper').mkdir()
    (tmp_path / 'estimation' / 'robust' / 'deeper' / 'new.py').write_text('D = 5\n')
    assert _jit.source_hash(tmp_path) not in (before, edited)


def test_the_package_hash_is_the_hash_of_the_package_folder() -> None:
    """`_source_hash` (the cache folder's name) is `source_hash` of the installed package."""
    assert _jit._source_hash() == _jit.source_hash(Path(_jit.__file__).resolve().parent)
