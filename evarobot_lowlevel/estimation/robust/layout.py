"""State layout of the robust estimator: the block state (BS_), the equation state (ES_), the configuration (RC_).

Each family is one `Layout` table; the index constants below the tables are generated from them
(`python -m evarobot_lowlevel.state_layouts`, checked by test/test_state_layouts.py). `describe` names
a row's slots. Over 300 lines: three tables and the constants generated from them, a line per slot each.
"""

from __future__ import annotations

import numpy as np

from evarobot_lowlevel.estimation.robust.gmm import GMM_WORK
from evarobot_lowlevel.state_layouts import Layout

NW_LAGS = 32  # Newey-West lags of the residuals' long-run variance (0.64 s at 20 ms blocks)
# The noise statistics' sums per lag k (`noise`): y_t y_{t-k} (1), p_t y_{t-k} (3), y_t p_{t-k} (3), p_t p_{t-k}' (9).
NQ_LAG = 16
NROW = 5  # floats per block in the noise statistics' ring: y, p (3), e
# Window check (`window`): every block's sums since the start (never forgotten), checkpoints of them
# every CP_BLOCKS blocks with the estimate as it stood (theta, covariance), and the window's sums.
CP_BLOCKS = 50  # blocks between checkpoints (1 s at 20 ms blocks)
N_CP = 9  # checkpoints kept: the window spans the last 8-9 s
# Change time (`relocate`): the sums since the start every RING_BLOCKS blocks, the last N_RING of them.
RING_BLOCKS = 5  # blocks between ring entries (0.1 s at 20 ms blocks)
N_RING = 60  # entries kept: a change up to 6 s before its alarm can be located
# Where a candidate's seed sits (ES_SEED_IN).
SEED_IN_NONE, SEED_IN_CANDIDATE, SEED_IN_ESTIMATE = 0.0, 1.0, 2.0
SEED_IN_CANDIDATE_KEPT = 3.0  # a drift alarm's seed: kept in the candidate, fades only after a commit
CLIP_SIGMAS = 3.5  # residuals beyond this many sigma count only this much in the noise statistics
CD_RIDGE = 0.1  # relative ridge on the change test's window information
CD_PERSIST_BLOCKS = 10  # blocks in a row over the threshold before an alarm is raised

# One set of block sums (the window check's, the change time's ring).
SUMS = Layout('SUMS_', (
    ('SUMS_ZP', 9, 'S_zphi'),
    ('SUMS_ZY', 3, 'S_zy'),
    ('SUMS_ZZ', 9, 'S_zz'),
    ('SUMS_NW', 1, 'the weight'),
))
# One checkpoint of the window check.
CHECKPOINT = Layout('CP_', (
    ('CP_SUMS', SUMS.size, 'the sums since the start (SUMS_*)'),
    ('CP_THETA', 3, 'the estimate as it stood'),
    ('CP_COV', 9, 'its covariance'),
))
# The noise statistics as they stood at one ring entry of `relocate` (`noise`).
NOISE_CP = Layout('NC_', (
    ('NC_BLOCKS', 1, 'noise rows added since the start (ES_NBLOCKS); in ES_NSPAN: 1 if it holds a span'),
    ('NC_NNW', 1, 'ES_NNW'),
    ('NC_SSE', 1, 'ES_SSE'),
    ('NC_LAGS', NW_LAGS, 'ES_LAGS'),
))
# An equation's configuration (RC_EQ_V, RC_EQ_W), from its offset.
EQUATION_CONFIG = Layout('EQ_', (
    ('EQ_THETA0', 3, 'prior mean theta0'),
    ('EQ_LAMBDA', 3, 'prior weight, lambda diagonal'),
    ('EQ_PRIOR_VAR', 3, 'prior variance'),
))

BLOCK = Layout('BS_', (
    ('BS_COUNT', 1, 'samples in the open block'),
    ('BS_HAVE', 1, '1 once a sample was seen'),
    ('BS_PREV', 4, 'previous sample: v, w, tau_sum, tau_diff'),
    ('BS_PREV_REF', 2, "previous sample's reference: v_ref, w_ref"),
    ('BS_START', 4, 'v, w, v_ref, w_ref at the start of the open block'),
    ('BS_ACC_PV', 3, "time integrals over the block (s x signal) of the v-equation's regressor"),
    ('BS_ACC_PW', 3, "time integrals of the w-equation's regressor"),
    ('BS_ACC_ZV', 2, "time integrals of the v-equation's instruments v_ref, -w_ref^2"),
    ('BS_ACC_ZW', 2, "time integrals of the w-equation's instruments w_ref, v_ref w_ref"),
    ('BS_E_V', 1, 'one-step prediction error of v at the last block (m/s)'),
    ('BS_E_W', 1, 'one-step prediction error of w at the last block (rad/s)'),
    ('BS_NBLOCKS', 1, 'blocks closed'),
    ('BS_HOLDOFF', 1, 'blocks left without a change test'),
    ('BS_CHANGES', 1, 'payload changes accepted'),
    ('BS_STAT', 1, 'change statistic of the last block'),
    ('BS_OVER', 1, 'consecutive blocks with the change statistic over its threshold'),
    ('BS_CAND', 1, 'blocks since the candidate (new-payload hypothesis) started, 0 = none'),
    ('BS_WALD', 1, 'Wald statistic of candidate against the old estimate (both equations)'),
    ('BS_WALD_OVER', 1, 'consecutive blocks with the Wald statistic over its threshold'),
    ('BS_ALARMS', 1, 'change alarms raised (candidates started), accepted or not'),
    ('BS_USE', 1, '1 while the candidate is the better-supported hypothesis (it is the output)'),
    ('BS_SPAN', 1, "length of the open block (s), from the samples' stamps"),
    ('BS_DRIFT', 1, "the window check's z^2 of c_m at this block (-1 while it does not run)"),
    ('BS_DRIFT_OVER', 1, "consecutive blocks with BS_DRIFT over the drift alarm's threshold"),
))

EQUATION = Layout('ES_', (
    ('ES_SZP', 9, 'S_zphi: forgetting sums of instrument x regressor'),
    ('ES_SZY', 3, 'S_zy: instrument x output'),
    ('ES_SZZ', 9, 'S_zz: instrument x instrument'),
    ('ES_THETA', 3, 'the estimate theta'),
    ('ES_SSE', 1, 'forgetting sum of squared residuals (`noise`)'),
    ('ES_NW', 1, 'weight of the sums (blocks)'),
    ('ES_NNW', 1, 'weight of the noise statistics (SSE, lags)'),
    ('ES_EPREV', 1, 'unused (read nowhere; kept so the slots after it keep their places)'),
    ('ES_G', 3, "change test's score g = sum z e over the recent window"),
    ('ES_H', 9, "change test's H = sum z z' over the recent window"),
    ('ES_STAT', 1, 'change-test statistic of the last block'),
    ('ES_SIGMA2', 1, 'residual variance sigma^2'),
    ('ES_LRV', 1, "residuals' long-run variance factor (Newey-West)"),
    ('ES_WORK_A', 9, 'scratch: 3x3 A = S_zphi + Lambda (or the ridged H of the change test)'),
    ('ES_WORK_AINV', 9, 'scratch: 3x3 A^-1'),
    ('ES_WORK_HINV', 9, "scratch: 3x3 H^-1 of the change test"),
    ('ES_WORK_SPARE', 3, 'scratch: unused'),
    ('ES_LAGS', NW_LAGS, 'forgetting-weighted sums e_t e_{t-k}, k = 1..NW_LAGS'),
    ('ES_RING_AT', 1, "ring slot of the newest block's row in ES_NROWS"),
    ('ES_WSZP', 9, 'recent data (`change_seed_s`): S_zphi'),
    ('ES_WSZY', 3, 'recent data: S_zy'),
    ('ES_WSZZ', 9, 'recent data: S_zz'),
    ('ES_WNW', 1, 'recent data: weight'),
    ('ES_CSZP', 9, 'candidate: data since the alarm (seeded with the recent window): S_zphi'),
    ('ES_CSZY', 3, 'candidate: S_zy'),
    ('ES_CSZZ', 9, 'candidate: S_zz'),
    ('ES_CNW', 1, 'candidate: weight'),
    ('ES_CTHETA', 3, "candidate's theta"),
    ('ES_OTHETA', 3, 'old hypothesis at the alarm: theta'),
    ('ES_OCOV', 9, 'old hypothesis at the alarm: covariance'),
    ('ES_CCOV', 9, 'candidate covariance'),
    ('ES_FROZEN', 1, '1 while a candidate is open: the noise statistics keep their pre-alarm values'),
    ('ES_OMEGA', 9, 'carried information Omega (`gmm`)'),
    ('ES_OMTH', 3, 'carried Omega theta_c'),
    ('ES_COMEGA', 9, "the open candidate's Omega"),
    ('ES_COMTH', 3, "the open candidate's Omega theta_c"),
    ('ES_GMM', 1, '1 once a change carried information: theta solves the GMM normal equations'),
    ('ES_GWORK', GMM_WORK, 'scratch of `gmm`'),
    ('ES_LAM', 3, "the prior's weight Lambda (diagonal) now: the nominal one + the fading early one"),
    ('ES_EARLY', 1, "share left of the early prior's weight (1 at the start, x RC_EARLY_GAMMA a block)"),
    # What is left of a candidate's seed (the recent window at its alarm, partly from before the change),
    # and where it sits (SEED_IN_*); it fades out of those sums (`sums.fade_seed`).
    ('ES_SSZP', 9, 'seed left: S_zphi'),
    ('ES_SSZY', 3, 'seed left: S_zy'),
    ('ES_SSZZ', 9, 'seed left: S_zz'),
    ('ES_SNW', 1, 'seed left: weight'),
    ('ES_SEED_IN', 1, 'where the seed sits (SEED_IN_*)'),
    # Drift check (`drift`): the same sums over `drift_memory_s`, reset to the candidate's at a change.
    ('ES_DSZP', 9, 'drift check: S_zphi'),
    ('ES_DSZY', 3, 'drift check: S_zy'),
    ('ES_DSZZ', 9, 'drift check: S_zz'),
    ('ES_DNW', 1, 'drift check: weight'),
    ('ES_SIGMA2_OUT', 1, "the published covariance's sigma^2 (`noise`: the start at the theta of its end)"),
    ('ES_LRV_OUT', 1, "the published covariance's long-run variance factor, likewise"),
    ('ES_SZZ_EFF', 9, "the published covariance's S_zz with the instruments' lags (`hac`)"),
    ('ES_SNAP', 0, 'a snapshot keeps an equation row up to here: all that an estimate is computed from'),
    ('ES_TSZP', SUMS.size, 'window check (`window`): sums since the start'),
    ('ES_CP_NEW', 1, 'ring slot of the newest checkpoint'),
    ('ES_CP_BLOCKS', 1, 'blocks since the newest checkpoint'),
    ('ES_CP_COUNT', 1, 'checkpoints stored since the start or the last change (at most N_CP)'),
    ('ES_CP', N_CP * CHECKPOINT.size, 'the ring: N_CP checkpoints of CP_SIZE'),
    ('ES_WIN', SUMS.size, "the window's sums (since the oldest checkpoint), a drift alarm's seed"),
    ('ES_WREF', 12, "a window candidate's reference: the estimate at the window's start (theta, cov)"),
    ('ES_RING_NEW', 1, 'change time (`relocate`): ring slot of the newest entry'),
    ('ES_RING_BLOCKS', 1, 'blocks since the newest entry'),
    ('ES_RING_COUNT', 1, 'entries stored since the start or the last change (at most N_RING)'),
    ('ES_SUMS_RING', N_RING * SUMS.size, 'the ring: N_RING sets of sums since the start'),
    # Noise statistics (`noise`): over the start the blocks' rows are kept in sums too, so that at its end the
    # published covariance's residual sums can be those at the theta of then.
    ('ES_NQ0', 13, "the start's noise sums, lag 0: y^2 (1), p y (3), p p' (9)"),
    ('ES_NQL', NW_LAGS * NQ_LAG, "the start's noise sums per lag k = 1..NW_LAGS, NQ_LAG floats each"),
    ('ES_NROWS', NW_LAGS * NROW, "the last NW_LAGS blocks' (y, p, e) as added, newest at ES_RING_AT"),
    ('ES_NCOUNT', 1, "blocks in the start's noise sums"),
    ('ES_NAFTER', 1, '1 once the start is over (RC_NOISE_START_BLOCKS blocks or an alarm)'),
    ('ES_NDIFF', 1 + NW_LAGS, "the start's residual sums at the theta of its end less those as they came (forgetting)"),
    # At a commit the published noise statistics drop the change's misfit, from its change time to its alarm.
    ('ES_NBLOCKS', 1, 'noise rows added since the start'),
    ('ES_NDIFF_W', 1, "the published noise statistics' weight less ES_NNW (forgetting)"),
    ('ES_NSPAN', NOISE_CP.size, "an alarm's span since its change time: the noise sums over it as they came (NC_*)"),
    ('ES_NOISE_RING', N_RING * NOISE_CP.size, "the noise statistics at each of `relocate`'s ring entries (NC_*)"),
    # The instruments' lag sums (`hac`), for the published covariance's score variance.
    ('ES_ZRING', NW_LAGS * 3, 'the last NW_LAGS instruments z, newest at ES_ZRING_AT'),
    ('ES_ZRING_AT', 1, 'ring slot of the newest z'),
    ('ES_ZRING_COUNT', 1, 'instruments in the ring (at most NW_LAGS)'),
    ('ES_TZZ', NW_LAGS * 9, 'T_k = sum g^(2(n-t)+k) z_t z_{t-k}\' for k = 1..NW_LAGS, 9 floats each'),
    ('ES_PREV_DX', 3, "the regressors' changes over the previous interval (`robust.curvature_correction`)"),
))

CONFIG = Layout('RC_', (
    ('RC_B', 1, 'control periods per block'),
    ('RC_H', 1, "the model's period h (s)"),
    ('RC_GAMMA', 1, 'forgetting per block'),
    ('RC_CD_GAMMA', 1, "forgetting of the change test's window per block"),
    ('RC_CD_THR', 1, "the change test's chi-square threshold, 0 = off"),
    ('RC_DISCOUNT', 1, 'weight kept of old data after a change'),
    ('RC_HOLDOFF', 1, 'blocks without a change test after a change (2 s for the residual statistics to settle)'),
    ('RC_EQ_V', EQUATION_CONFIG.size, 'v-equation (EQ_*): theta0 (3), lambda diag (3), prior variance (3)'),
    ('RC_EQ_W', EQUATION_CONFIG.size, 'w-equation (EQ_*)'),
    ('RC_FLOOR_V', 1, 'residual variance floor of the change test, v-equation'),
    ('RC_FLOOR_W', 1, 'residual variance floor of the change test, w-equation'),
    ('RC_ACCEPT', 1, 'candidate: Wald threshold'),
    ('RC_ACCEPT_BLOCKS', 1, 'candidate: blocks the Wald statistic must stay over it'),
    ('RC_CAND_MAX', 1, 'candidate: life (blocks)'),
    ('RC_COMMIT', 1, 'Wald statistic that replaces the old estimate at once'),
    ('RC_SEED_GAMMA', 1, 'forgetting of the recent data a candidate starts from'),
    ('RC_COMMIT_BLOCKS', 1, 'blocks the candidate must stay the output before it replaces the old estimate'),
    ('RC_BLOCK_S', 1, 'block length (s): a block closes at the first sample within half an interval of it'),
    ('RC_CARRY', 1, '1: a candidate and the estimate after a change carry the payload-independent ratios'),
    ('RC_CARRY_CD', 1, "std of c_d's drift with which the v-equation's c_d is carried too, 0 = not carried"),
    ('RC_EARLY_V', 3, "v-equation: the early prior's extra weight, added to lambda at the start"),
    ('RC_EARLY_W', 3, "w-equation: the early prior's extra weight"),
    ('RC_EARLY_GAMMA', 1, "fade of the early prior's weight per block"),
    ('RC_SEED_FADE', 1, "share of a candidate's seed kept per block (1 = kept for good)"),
    ('RC_DRIFT_GAMMA', 1, "forgetting of the drift check's sums per block (0 = off)"),
    ('RC_DRIFT_K', 1, "the drift check's share of the recent hypothesis is 1 - RC_DRIFT_K / W"),
    ('RC_DRIFT_ALARM', 1, "drift alarm: the window's z^2 over which a candidate starts from its sums, 0 = off"),
    ('RC_DRIFT_ALARM_BLOCKS', 1, 'blocks in a row z^2 must stay over RC_DRIFT_ALARM'),
    ('RC_DRIFT_ACCEPT', 1, "a drift alarm's candidate: its z^2 threshold"),
    ('RC_DRIFT_COMMIT_BLOCKS', 1, "a drift alarm's candidate: blocks to commit"),
    ('RC_DRIFT_STD_R', 1, "a drift alarm's candidate: largest payload std (kg) x wheel radius (m), 0 = none"),
    ('RC_RELOCATE_SLOTS', 1, 'ring entries a change alarm searches for the change time (0 = the seed instead)'),
    ('RC_RELOCATE_MARGIN', 1, 'the change time is the latest entry whose z^2 is within this of the largest'),
    ('RC_CAND_MIN_BLOCKS', 1, 'a candidate is the output only once it holds this many blocks of data'),
    ('RC_DRIFT_ACCEPT_BLOCKS', 1, "blocks in a row a drift alarm's candidate must stay over RC_DRIFT_ACCEPT"),
    ('RC_NOISE_START_BLOCKS', 1, 'blocks over which the noise statistics are those at the current theta (`noise`)'),
    ('RC_EFFORT_LEAD', 1, 'lead (s) of the measured torques in the block integrals (`robust.effort_lead_s`)'),
    ('RC_VOLTAGE_LAG', 1, "lag (s) of the current behind the torques formed from the voltage: the model's L/R"),
    ('RC_CURVATURE', 1, "1 = the block integrals take the trapezoid's end correction (`robust.curvature_correction`)"),
))

# --- generated from the table above by `python -m evarobot_lowlevel.state_layouts`: do not edit ---
BS_COUNT = 0  # 1 slot: samples in the open block
BS_HAVE = 1  # 1 slot: 1 once a sample was seen
BS_PREV = 2  # 4 slots: previous sample: v, w, tau_sum, tau_diff
BS_PREV_REF = 6  # 2 slots: previous sample's reference: v_ref, w_ref
BS_START = 8  # 4 slots: v, w, v_ref, w_ref at the start of the open block
BS_ACC_PV = 12  # 3 slots: time integrals over the block (s x signal) of the v-equation's regressor
BS_ACC_PW = 15  # 3 slots: time integrals of the w-equation's regressor
BS_ACC_ZV = 18  # 2 slots: time integrals of the v-equation's instruments v_ref, -w_ref^2
BS_ACC_ZW = 20  # 2 slots: time integrals of the w-equation's instruments w_ref, v_ref w_ref
BS_E_V = 22  # 1 slot: one-step prediction error of v at the last block (m/s)
BS_E_W = 23  # 1 slot: one-step prediction error of w at the last block (rad/s)
BS_NBLOCKS = 24  # 1 slot: blocks closed
BS_HOLDOFF = 25  # 1 slot: blocks left without a change test
BS_CHANGES = 26  # 1 slot: payload changes accepted
BS_STAT = 27  # 1 slot: change statistic of the last block
BS_OVER = 28  # 1 slot: consecutive blocks with the change statistic over its threshold
BS_CAND = 29  # 1 slot: blocks since the candidate (new-payload hypothesis) started, 0 = none
BS_WALD = 30  # 1 slot: Wald statistic of candidate against the old estimate (both equations)
BS_WALD_OVER = 31  # 1 slot: consecutive blocks with the Wald statistic over its threshold
BS_ALARMS = 32  # 1 slot: change alarms raised (candidates started), accepted or not
BS_USE = 33  # 1 slot: 1 while the candidate is the better-supported hypothesis (it is the output)
BS_SPAN = 34  # 1 slot: length of the open block (s), from the samples' stamps
BS_DRIFT = 35  # 1 slot: the window check's z^2 of c_m at this block (-1 while it does not run)
BS_DRIFT_OVER = 36  # 1 slot: consecutive blocks with BS_DRIFT over the drift alarm's threshold
BS_SIZE = 37
ES_SZP = 0  # 9 slots: S_zphi: forgetting sums of instrument x regressor
ES_SZY = 9  # 3 slots: S_zy: instrument x output
ES_SZZ = 12  # 9 slots: S_zz: instrument x instrument
ES_THETA = 21  # 3 slots: the estimate theta
ES_SSE = 24  # 1 slot: forgetting sum of squared residuals (`noise`)
ES_NW = 25  # 1 slot: weight of the sums (blocks)
ES_NNW = 26  # 1 slot: weight of the noise statistics (SSE, lags)
ES_EPREV = 27  # 1 slot: unused (read nowhere; kept so the slots after it keep their places)
ES_G = 28  # 3 slots: change test's score g = sum z e over the recent window
ES_H = 31  # 9 slots: change test's H = sum z z' over the recent window
ES_STAT = 40  # 1 slot: change-test statistic of the last block
ES_SIGMA2 = 41  # 1 slot: residual variance sigma^2
ES_LRV = 42  # 1 slot: residuals' long-run variance factor (Newey-West)
ES_WORK_A = 43  # 9 slots: scratch: 3x3 A = S_zphi + Lambda (or the ridged H of the change test)
ES_WORK_AINV = 52  # 9 slots: scratch: 3x3 A^-1
ES_WORK_HINV = 61  # 9 slots: scratch: 3x3 H^-1 of the change test
ES_WORK_SPARE = 70  # 3 slots: scratch: unused
ES_LAGS = 73  # 32 slots: forgetting-weighted sums e_t e_{t-k}, k = 1..NW_LAGS
ES_RING_AT = 105  # 1 slot: ring slot of the newest block's row in ES_NROWS
ES_WSZP = 106  # 9 slots: recent data (`change_seed_s`): S_zphi
ES_WSZY = 115  # 3 slots: recent data: S_zy
ES_WSZZ = 118  # 9 slots: recent data: S_zz
ES_WNW = 127  # 1 slot: recent data: weight
ES_CSZP = 128  # 9 slots: candidate: data since the alarm (seeded with the recent window): S_zphi
ES_CSZY = 137  # 3 slots: candidate: S_zy
ES_CSZZ = 140  # 9 slots: candidate: S_zz
ES_CNW = 149  # 1 slot: candidate: weight
ES_CTHETA = 150  # 3 slots: candidate's theta
ES_OTHETA = 153  # 3 slots: old hypothesis at the alarm: theta
ES_OCOV = 156  # 9 slots: old hypothesis at the alarm: covariance
ES_CCOV = 165  # 9 slots: candidate covariance
ES_FROZEN = 174  # 1 slot: 1 while a candidate is open: the noise statistics keep their pre-alarm values
ES_OMEGA = 175  # 9 slots: carried information Omega (`gmm`)
ES_OMTH = 184  # 3 slots: carried Omega theta_c
ES_COMEGA = 187  # 9 slots: the open candidate's Omega
ES_COMTH = 196  # 3 slots: the open candidate's Omega theta_c
ES_GMM = 199  # 1 slot: 1 once a change carried information: theta solves the GMM normal equations
ES_GWORK = 200  # 42 slots: scratch of `gmm`
ES_LAM = 242  # 3 slots: the prior's weight Lambda (diagonal) now: the nominal one + the fading early one
ES_EARLY = 245  # 1 slot: share left of the early prior's weight (1 at the start, x RC_EARLY_GAMMA a block)
ES_SSZP = 246  # 9 slots: seed left: S_zphi
ES_SSZY = 255  # 3 slots: seed left: S_zy
ES_SSZZ = 258  # 9 slots: seed left: S_zz
ES_SNW = 267  # 1 slot: seed left: weight
ES_SEED_IN = 268  # 1 slot: where the seed sits (SEED_IN_*)
ES_DSZP = 269  # 9 slots: drift check: S_zphi
ES_DSZY = 278  # 3 slots: drift check: S_zy
ES_DSZZ = 281  # 9 slots: drift check: S_zz
ES_DNW = 290  # 1 slot: drift check: weight
ES_SIGMA2_OUT = 291  # 1 slot: the published covariance's sigma^2 (`noise`: the start at the theta of its end)
ES_LRV_OUT = 292  # 1 slot: the published covariance's long-run variance factor, likewise
ES_SZZ_EFF = 293  # 9 slots: the published covariance's S_zz with the instruments' lags (`hac`)
ES_SNAP = 302  # a position: a snapshot keeps an equation row up to here: all that an estimate is computed from
ES_TSZP = 302  # 22 slots: window check (`window`): sums since the start
ES_CP_NEW = 324  # 1 slot: ring slot of the newest checkpoint
ES_CP_BLOCKS = 325  # 1 slot: blocks since the newest checkpoint
ES_CP_COUNT = 326  # 1 slot: checkpoints stored since the start or the last change (at most N_CP)
ES_CP = 327  # 306 slots: the ring: N_CP checkpoints of CP_SIZE
ES_WIN = 633  # 22 slots: the window's sums (since the oldest checkpoint), a drift alarm's seed
ES_WREF = 655  # 12 slots: a window candidate's reference: the estimate at the window's start (theta, cov)
ES_RING_NEW = 667  # 1 slot: change time (`relocate`): ring slot of the newest entry
ES_RING_BLOCKS = 668  # 1 slot: blocks since the newest entry
ES_RING_COUNT = 669  # 1 slot: entries stored since the start or the last change (at most N_RING)
ES_SUMS_RING = 670  # 1320 slots: the ring: N_RING sets of sums since the start
ES_NQ0 = 1990  # 13 slots: the start's noise sums, lag 0: y^2 (1), p y (3), p p' (9)
ES_NQL = 2003  # 512 slots: the start's noise sums per lag k = 1..NW_LAGS, NQ_LAG floats each
ES_NROWS = 2515  # 160 slots: the last NW_LAGS blocks' (y, p, e) as added, newest at ES_RING_AT
ES_NCOUNT = 2675  # 1 slot: blocks in the start's noise sums
ES_NAFTER = 2676  # 1 slot: 1 once the start is over (RC_NOISE_START_BLOCKS blocks or an alarm)
ES_NDIFF = 2677  # 33 slots: the start's residual sums at the theta of its end less those as they came (forgetting)
ES_NBLOCKS = 2710  # 1 slot: noise rows added since the start
ES_NDIFF_W = 2711  # 1 slot: the published noise statistics' weight less ES_NNW (forgetting)
ES_NSPAN = 2712  # 35 slots: an alarm's span since its change time: the noise sums over it as they came (NC_*)
ES_NOISE_RING = 2747  # 2100 slots: the noise statistics at each of `relocate`'s ring entries (NC_*)
ES_ZRING = 4847  # 96 slots: the last NW_LAGS instruments z, newest at ES_ZRING_AT
ES_ZRING_AT = 4943  # 1 slot: ring slot of the newest z
ES_ZRING_COUNT = 4944  # 1 slot: instruments in the ring (at most NW_LAGS)
ES_TZZ = 4945  # 288 slots: T_k = sum g^(2(n-t)+k) z_t z_{t-k}' for k = 1..NW_LAGS, 9 floats each
ES_PREV_DX = 5233  # 3 slots: the regressors' changes over the previous interval (`robust.curvature_correction`)
ES_SIZE = 5236
RC_B = 0  # 1 slot: control periods per block
RC_H = 1  # 1 slot: the model's period h (s)
RC_GAMMA = 2  # 1 slot: forgetting per block
RC_CD_GAMMA = 3  # 1 slot: forgetting of the change test's window per block
RC_CD_THR = 4  # 1 slot: the change test's chi-square threshold, 0 = off
RC_DISCOUNT = 5  # 1 slot: weight kept of old data after a change
RC_HOLDOFF = 6  # 1 slot: blocks without a change test after a change (2 s for the residual statistics to settle)
RC_EQ_V = 7  # 9 slots: v-equation (EQ_*): theta0 (3), lambda diag (3), prior variance (3)
RC_EQ_W = 16  # 9 slots: w-equation (EQ_*)
RC_FLOOR_V = 25  # 1 slot: residual variance floor of the change test, v-equation
RC_FLOOR_W = 26  # 1 slot: residual variance floor of the change test, w-equation
RC_ACCEPT = 27  # 1 slot: candidate: Wald threshold
RC_ACCEPT_BLOCKS = 28  # 1 slot: candidate: blocks the Wald statistic must stay over it
RC_CAND_MAX = 29  # 1 slot: candidate: life (blocks)
RC_COMMIT = 30  # 1 slot: Wald statistic that replaces the old estimate at once
RC_SEED_GAMMA = 31  # 1 slot: forgetting of the recent data a candidate starts from
RC_COMMIT_BLOCKS = 32  # 1 slot: blocks the candidate must stay the output before it replaces the old estimate
RC_BLOCK_S = 33  # 1 slot: block length (s): a block closes at the first sample within half an interval of it
RC_CARRY = 34  # 1 slot: 1: a candidate and the estimate after a change carry the payload-independent ratios
RC_CARRY_CD = 35  # 1 slot: std of c_d's drift with which the v-equation's c_d is carried too, 0 = not carried
RC_EARLY_V = 36  # 3 slots: v-equation: the early prior's extra weight, added to lambda at the start
RC_EARLY_W = 39  # 3 slots: w-equation: the early prior's extra weight
RC_EARLY_GAMMA = 42  # 1 slot: fade of the early prior's weight per block
RC_SEED_FADE = 43  # 1 slot: share of a candidate's seed kept per block (1 = kept for good)
RC_DRIFT_GAMMA = 44  # 1 slot: forgetting of the drift check's sums per block (0 = off)
RC_DRIFT_K = 45  # 1 slot: the drift check's share of the recent hypothesis is 1 - RC_DRIFT_K / W
RC_DRIFT_ALARM = 46  # 1 slot: drift alarm: the window's z^2 over which a candidate starts from its sums, 0 = off
RC_DRIFT_ALARM_BLOCKS = 47  # 1 slot: blocks in a row z^2 must stay over RC_DRIFT_ALARM
RC_DRIFT_ACCEPT = 48  # 1 slot: a drift alarm's candidate: its z^2 threshold
RC_DRIFT_COMMIT_BLOCKS = 49  # 1 slot: a drift alarm's candidate: blocks to commit
RC_DRIFT_STD_R = 50  # 1 slot: a drift alarm's candidate: largest payload std (kg) x wheel radius (m), 0 = none
RC_RELOCATE_SLOTS = 51  # 1 slot: ring entries a change alarm searches for the change time (0 = the seed instead)
RC_RELOCATE_MARGIN = 52  # 1 slot: the change time is the latest entry whose z^2 is within this of the largest
RC_CAND_MIN_BLOCKS = 53  # 1 slot: a candidate is the output only once it holds this many blocks of data
RC_DRIFT_ACCEPT_BLOCKS = 54  # 1 slot: blocks in a row a drift alarm's candidate must stay over RC_DRIFT_ACCEPT
RC_NOISE_START_BLOCKS = 55  # 1 slot: blocks over which the noise statistics are those at the current theta (`noise`)
RC_EFFORT_LEAD = 56  # 1 slot: lead (s) of the measured torques in the block integrals (`robust.effort_lead_s`)
RC_VOLTAGE_LAG = 57  # 1 slot: lag (s) of the current behind the torques formed from the voltage: the model's L/R
RC_CURVATURE = 58  # 1 slot: 1 = the block integrals take the trapezoid's end correction (`robust.curvature_correction`)
RC_SIZE = 59
EQ_THETA0 = 0  # 3 slots: prior mean theta0
EQ_LAMBDA = 3  # 3 slots: prior weight, lambda diagonal
EQ_PRIOR_VAR = 6  # 3 slots: prior variance
EQ_SIZE = 9
SUMS_ZP = 0  # 9 slots: S_zphi
SUMS_ZY = 9  # 3 slots: S_zy
SUMS_ZZ = 12  # 9 slots: S_zz
SUMS_NW = 21  # 1 slot: the weight
SUMS_SIZE = 22
CP_SUMS = 0  # 22 slots: the sums since the start (SUMS_*)
CP_THETA = 22  # 3 slots: the estimate as it stood
CP_COV = 25  # 9 slots: its covariance
CP_SIZE = 34
NC_BLOCKS = 0  # 1 slot: noise rows added since the start (ES_NBLOCKS); in ES_NSPAN: 1 if it holds a span
NC_NNW = 1  # 1 slot: ES_NNW
NC_SSE = 2  # 1 slot: ES_SSE
NC_LAGS = 3  # 32 slots: ES_LAGS
NC_SIZE = 35
# --- end of generated ---


def describe(row: np.ndarray) -> dict[str, float | list[float]]:
    """Every slot of a block-state, equation-state (full or snapshot) or configuration row by name."""
    n = np.asarray(row).size
    for layout in (BLOCK, EQUATION, CONFIG):
        if n == layout.size:
            return layout.describe(row)
    if n == ES_SNAP:
        return EQUATION.describe(row)
    raise ValueError(f'a row of {n} floats is none of BS_SIZE, ES_SIZE, ES_SNAP, RC_SIZE')
