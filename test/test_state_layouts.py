"""Flat-array layouts (evarobot_lowlevel/state_layouts.py): each table generates its constants, names every slot once.

Compiles no kernel: it imports the layout modules and `_jit` only.
"""

from __future__ import annotations

import ast
import importlib
import re
from pathlib import Path

import numpy as np
import pytest

from evarobot_lowlevel import _jit, state_layouts
from evarobot_lowlevel.estimation import paper
from evarobot_lowlevel.estimation.robust import layout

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
# The other families' constants as they were written by hand (tuples, range(), chained offsets), by module.
BEFORE_OTHERS = {
    'model.kernels': """
PC_PHI_S=0 PC_GAM_S=4 PC_PHI_D=8 PC_GAM_D=12 PC_R=16 PC_SEP=17 PC_M=18 PC_D=19 PC_VSUP=20 PC_ILIM=21 PC_RES=22
PC_EMF=23 PC_KT=24 PC_H=25 PC_CPR=26 PC_MEFF=27 PC_JEFF=28 PC_VISC=29 PC_INV_R=30 PC_VEL_METHOD=31 PC_TIMER_RES=32
PC_Q=33 PC_INV_Q=34 PC_INV_TIMER_RES=35 PC_GENERAL=36 PC_INV_R_L=37 PC_PHI4=38 PC_GAM4=54 PC_COUL_R=70 PC_COUL_L=71
PC_INV_COUL_W=72 PC_THERM=73 PC_TH_DECAY=74 PC_TH_RTH=75 PC_TH_ALPHA=76 PC_RES0_R=77 PC_RES0_L=78 PC_EFF_PER_A=79
PC_SENSOR=80 PC_I_OFFSET=81 PC_I_NOISE=82 PC_NOISE_SEED=83 PC_INV_H=84 PC_R_MODEL=85 PC_SEP_MODEL=86
PC_K_L_MODEL=87 PC_K_R_MODEL=88 PC_SIZE=89 MEAS_POS_L=0 MEAS_POS_R=1 MEAS_VEL_L=2 MEAS_VEL_R=3 MEAS_EFF_L=4
MEAS_EFF_R=5 MEAS_SIZE=6 ST_TEMP_R=9 ST_TEMP_L=10""",
    'model.dynamics': 'X=0 Y=1 YAW=2 V=3 W=4 I_R=5 I_L=6 TH_R=7 TH_L=8 STATE_SIZE=9',
    'model.odometry': 'OD_X=0 OD_Y=1 OD_YAW=2 OD_PREV_L=3 OD_PREV_R=4 OD_SIZE=5',
    'model.encoder': """
DW_ANGLE=0 DW_COUNT=1 DW_EDGE_T=2 DW_MT_T=3 DW_MT_COUNT=4 DW_VEL=5 DW_SIZE=6 DS_LEFT=0 DS_RIGHT=6 DS_SIZE=12""",
    'trajectory': 'TC_KIND=0 TC_X0=1 TC_Y0=2 TC_A=3 TC_T=4 TC_RADIUS=5 TC_SPEED=6 TC_HEADING=7 TC_SCALE=8 TC_SIZE=9',
    'sim.feed': """
EM_R=0 EM_SEP=1 EM_EXTRA_M=2 EM_EXTRA_J=3 EM_ROBOT_M=4 EM_H=5 EM_GAMMA=6 EM_RHO0=7 EM_ON=8 EM_EVERY=9
EM_DIAG_EVERY=10 EM_SIZE=11 EO_PAYLOAD=0 EO_INERTIA=1 EO_D=2 EO_STD=3 EO_EXC=6 EO_CHANGES=7 EO_SIZE=8""",
    'sim.kernel': """
L_POS=0 L_VEL=2 L_EFF=4 L_VOLT=6 L_CMD=8 L_REF=10 L_TRUE=13 L_ODOM=18 L_GATE=23 L_SIZE=24 S_SUMSQ=0 S_MAXERR=1
S_SAT=2 S_EXC_STEPS=3 S_EXC_SUMSQ=4 S_GATE_SUM=5 S_SIZE=6 JC_PERIOD=0 JC_EFFORT=1 JC_TAU_PER_V=2
JC_TAU_PER_RAD_S=3 JC_H_MODEL=4 JC_ALPHA=5 JC_BETA=6 JC_SIZE=7 J_STAMP=0 J_POS=1 J_VEL=3 J_EFF=5 J_VOLT=7 J_SIZE=9
LP_SEG=0 LP_NEXT_CHANGE=1 LP_OD=2 LP_E_R=7 LP_E_L=8 LP_JS_J=9 LP_JS_NEXT=10 LP_HAVE_SAMPLE=11 LP_FIRST_STAMP=12
LP_T_HAT=13 LP_PERIOD_HAT=14 LP_PREV_VEL_L=15 LP_PREV_VEL_R=16 LP_ACC_L=17 LP_ACC_R=18 LP_ACC_N=19 LP_SNAP_IN=20
LP_DIST_J=21 LP_NEXT_DIST_T=22 LP_FEED=23 LP_GATE=31 LP_EXC_WANT=32 LP_SIZE=33""",
    'control.kernels': """
CC_KP_R=0 CC_KI_R=1 CC_KP_L=2 CC_KI_L=3 CC_VSUP=4 CC_MODE=5 CC_AW_R=6 CC_AW_L=7 CC_H=8 CC_R=9 CC_SEP=10 CC_FF=11
CC_RES=12 CC_EMF=13 CC_INV_KT=14 CC_VISC=15 CC_K_R=16 CC_K_L=17 CC_SIZE=18 LC_V_MIN=0 LC_V_MAX=1 LC_A_MIN=2
LC_A_MAX=3 LC_W_MIN=4 LC_W_MAX=5 LC_AW_MIN=6 LC_AW_MAX=7 LC_SIZE=8 CS_I_R=0 CS_I_L=1 CS_V=2 CS_W=3 CS_MEFF=4
CS_JEFF=5 CS_MD=6 CS_FF_R=7 CS_FF_L=8 CS_FF_GAIN=9 CS_SIZE=10""",
    'control.feedforward': """
FA_USED=0 FA_MEAN=3 FA_VAR=6 FA_STD=9 FA_HOLD=12 FA_CHANGES=13 FA_EXC=14 FA_HAVE_STD=15 FA_REASON=16
FA_HAVE_VALUE=17 FA_GAIN=18 FA_MIN_EXC=19 FA_SIZE=20 FAC_NOM=0 FAC_S0=3 FAC_LOW=6 FAC_HIGH=9 FAC_RATE=12
FAC_SPREAD_S=15 FAC_HOLD_S=16 FAC_ROBOT_M=17 FAC_EXTRA_M=18 FAC_EXTRA_J=19 FAC_MIN_EXC=20 FAC_DOUBT_GAIN=21
FAC_GAIN_RATE=22 FAC_MIN_EXC_PAPER=23 FAC_SIZE=24""",
    'estimation.stream': """
SS_HAVE=0 SS_T=1 SS_PERIOD=2 SS_PREV_VEL=3 SS_PREV_POS=5 SS_VOLT=7 SS_VOLT_N=9 SS_DT_MEAN=10 SS_JITTER_VAR=11
SS_SAMPLES=12 SS_REJECTED=13 SS_VOLTAGE=14 SS_SIZE=15 NS_LAST=0 NS_FIRST=1 NS_PERIOD=2 NS_SIZE=3 SK_ROBUST=0
SK_GAMMA=1 SK_PERIOD=2 SK_INV_PERIOD=3 SK_ALPHA=4 SK_BETA=5 SK_R=6 SK_SEP=7 SK_TORQUE_PER_A=8 SK_EMF=9
SK_RESISTANCE=10 SK_K_L=11 SK_K_R=12 SK_SIZE=13""",
    'estimation.robust.window': 'WINDOW_WORK=66 C_M=2 C_MM=8',
    'estimation.robust.drift': 'DRIFT_ROW_WORK=87',
    'estimation.robust.estimator': 'OUTPUT_WORK=147',
}
# Every family: (module, its Layout) as `python -m evarobot_lowlevel.state_layouts` writes them.
FAMILIES = tuple((importlib.import_module(name), getattr(importlib.import_module(name), attr))
                 for name, attr in state_layouts.FAMILIES)
# Constants that share a family's prefix but are no slot of it (counts, tunings).
NOT_SLOTS = {'XC_MAX_COMPONENTS', 'XC_GATE_FLOOR', 'CP_BLOCKS'}
KERNEL_PACKAGES = ('model', 'control', 'estimation', 'sim', 'trajectory')


def _values(text: str) -> dict[str, float]:
    """NAME=value pairs of a block of text."""
    return {name: float(value) for name, value in (item.split('=') for item in text.split())}


def test_the_constants_are_the_ones_written_by_hand_before() -> None:
    """Every old constant keeps its value; the only renamed one is the scratch, split at the same start.

    Two changes since. The noise statistics of `noise`: the residual ring ES_RING (NW_LAGS slots) left the
    row, so the equation slots after it are NW_LAGS lower; the published sigma^2 and lrv (2 slots) came
    before ES_SNAP, so the slots from there are 2 higher; the start's sums came at the row's end. The
    published S_zz with the instruments' lags (`hac`, ES_SZZ_EFF, 9 slots) came before ES_SNAP too, so the
    slots from there are 9 higher again; its lag sums came at the row's end. The configuration gained two
    slots at its end, then a third and a fourth.
    """
    for module, text in ((layout, BEFORE), (paper, BEFORE_PAPER)):
        before = _values(text)
        if module is layout:
            ring, snap = before['ES_RING'], before['ES_SNAP']
            for name in [n for n, v in before.items() if n.startswith('ES_') and v > ring and n != 'ES_SIZE']:
                before[name] += -layout.NW_LAGS + (2 + 9 if before[name] >= snap else 0)
            before['ES_SIZE'] += -layout.NW_LAGS + 2 + 9 + layout.ES_SIZE - layout.ES_NQ0  # the start's sums at the end
            before['RC_SIZE'] += 4  # RC_NOISE_START_BLOCKS, RC_EFFORT_LEAD, RC_VOLTAGE_LAG, RC_CURVATURE at its end
        now = {name: float(v) for name, v in vars(module).items() if name.isupper() and isinstance(v, (int, float))}
        gone = set(before) - set(now)
        assert gone == ({'ES_WORK', 'ES_RING'} if module is layout else set())
        assert {name: now[name] for name in set(before) - gone} == {name: before[name] for name in set(before) - gone}
    assert layout.ES_WORK_A == 43 and layout.ES_LAGS == 43 + 30
    added = {n for n in vars(layout) if n.startswith('ES_WORK')}
    assert added == {'ES_WORK_A', 'ES_WORK_AINV', 'ES_WORK_HINV', 'ES_WORK_SPARE'}
    for module_name, text in BEFORE_OTHERS.items():
        module = importlib.import_module(f'evarobot_lowlevel.{module_name}')
        for name, value in _values(text).items():
            assert getattr(module, name) == value and type(getattr(module, name)) is int, f'{module_name}.{name}'


def test_the_generated_constants_are_current() -> None:
    """The assignments between the markers are what the tables give (python -m evarobot_lowlevel.state_layouts)."""
    expected = state_layouts.expected_blocks()
    assert len(expected) == 18
    for path, block in expected.items():
        assert state_layouts.generated_block(path) == block, f'{path}: run python -m evarobot_lowlevel.state_layouts'
    for module, family in FAMILIES:
        for name, value in family.offsets().items():
            assert getattr(module, name) == value and type(getattr(module, name)) is int, name
    prefixes = [family.prefix for _, family in FAMILIES]
    assert len(set(prefixes)) == len(prefixes)


def _hand_built(path: Path) -> list[str]:
    """Module-level assignments outside the generated block: names with a family's prefix, and range() tuples."""
    text = re.sub(re.escape(state_layouts.BEGIN) + '.*?' + re.escape(state_layouts.END), '', path.read_text(),
                  flags=re.S)
    prefixes = tuple(family.prefix for _, family in FAMILIES)
    found = []
    for node in ast.parse(text).body:
        if not isinstance(node, ast.Assign):
            continue
        names = [n.id for target in node.targets for n in ast.walk(target) if isinstance(n, ast.Name)]
        if isinstance(node.value, ast.Call) and getattr(node.value.func, 'id', '') == 'range':
            found.extend(names)
        found.extend(n for n in names if n.startswith(prefixes) and n not in NOT_SLOTS)
    return found


def test_no_index_constant_is_built_by_hand(tmp_path: Path) -> None:
    """In the kernel packages every slot index comes from a table: no `A, B = range(2)`, no prefixed literal."""
    package = Path(state_layouts.__file__).parent
    for folder in KERNEL_PACKAGES:
        for path in sorted((package / folder).rglob('*.py')):
            assert _hand_built(path) == [], path
    stray = tmp_path / 'stray.py'
    stray.write_text('OD_X = 0\nQQ_A, QQ_B = range(2)\nXC_MAX_COMPONENTS = 8\n' + state_layouts.BEGIN +
                     '\nPC_R = 16\n' + state_layouts.END + '\n')
    assert _hand_built(stray) == ['OD_X', 'QQ_A', 'QQ_B']


def test_the_docs_list_every_family() -> None:
    """docs/estimator.md's table of layouts: one row per family, with its module, table and size."""
    docs = Path(state_layouts.__file__).parents[1] / 'docs' / 'estimator.md'
    rows = re.findall(r'^\| `([A-Z_]+)` \| `([^`]+)`: `([A-Z_]+)` \| .* \| (\d+) \|$', docs.read_text(), re.M)
    package = Path(state_layouts.__file__).parent
    expected = [(family.prefix, str(Path(str(module.__file__)).relative_to(package)), attr, str(family.size))
                for (module, family), (_, attr) in zip(FAMILIES, state_layouts.FAMILIES)]
    assert rows == expected


@pytest.mark.parametrize('family', [family for _, family in FAMILIES], ids=lambda f: f.prefix)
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
