"""Parameter set of the estimator.

The names are grouped: `estimator.paper.*` (the RLS), `estimator.robust.*` (blocks, memory, prior),
`estimator.robust.change.*` (change test and candidates), `estimator.robust.drift.*` (drift check and drift
alarm). A field's flat name (`estimator.change_threshold`) is still read, as deprecated (`param(name=...)`).
"""

from __future__ import annotations

import dataclasses

from evarobot_lowlevel.parameters import Parameters, param


@dataclasses.dataclass(frozen=True)
class EstimatorParams(Parameters):
    """Mode and tuning of the payload/inertia estimator (Sec. III; robust mode in README)."""

    section = 'estimator'
    mode: str = param('robust', doc='paper = RLS of eq. (20)-(26); robust = instrumental variables',
                      choices=('robust', 'paper'))
    forgetting_factor: float = param(0.999, 0.5, 1.0, 'gamma per sample (Sec. V)', name='paper.forgetting_factor')
    initial_covariance: float = param(1.0, 1e-12, 1e12, 'rho_0 in P(0) = rho_0 I', name='paper.initial_covariance')
    block_s: float = param(0.02, 0.002, 1.0, 'equations are summed over blocks this long', name='robust.block_s')
    memory_s: float = param(120.0, 1.0, 1e6, 'forgetting time constant', name='robust.memory_s')
    prior_blocks: float = param(1.0, 0.0, 1e6, 'weight of the nominal-robot prior, in blocks',
                                name='robust.prior_blocks')
    early_prior_blocks: float = param(50.0, 0.0, 1e6, "extra weight of the nominal robot's J_eff and yaw friction "
                                      'at the start, in blocks; fades over robust.early_prior_s',
                                      name='robust.early_prior_blocks')
    early_prior_s: float = param(10.0, 0.02, 1e6, "time constant over which the early prior's extra weight fades",
                                 name='robust.early_prior_s')
    noise_start_s: float = param(10.0, 0.0, 1e6, "the published interval takes the residuals of the run's first "
                                 'this long at the estimate of its end (the climb from the nominal robot is no noise); '
                                 'an alarm before then ends it early; 0 = each residual as it came',
                                 name='robust.noise_start_s', flat_alias=False)
    effort_lead_s: float = param(0.0, 0.0, 0.01, 'each measured torque counts this much later in the block '
                                 'integrals: about h^2 R / (12 L) for a driver that holds its voltage over the control '
                                 'period h and samples the current at the update (`estimation.model.effort_lead_s`; '
                                 '71e-6 for the simulated motor at 1 ms); '
                                 '0 = the trapezoid rule on the samples', name='robust.effort_lead_s',
                                 flat_alias=False)
    curvature_correction: bool = param(False, doc="the block integrals of the sampled signals take the trapezoid "
                                       "rule's end correction -(h^2/12)(f'(end) - f'(start)) from the samples' "
                                       'differences: the rule alone reads the excitation at joint_states under about '
                                       '500 Hz as a lighter payload (-0.07 kg at 9 kg, 100 Hz)',
                                       name='robust.curvature_correction', flat_alias=False)
    change_threshold: float = param(10.0, 0.0, 1e6, 'chi-square of the score test (held 0.2 s), 0 = off',
                                    name='robust.change.threshold')
    change_window_s: float = param(3.0, 0.02, 100.0, 'window of the change test', name='robust.change.window_s')
    change_discount: float = param(0.0, 0.0, 1.0, 'weight kept of old data after a change',
                                   name='robust.change.discount')
    change_accept: float = param(13.0, 0.0, 1e6, 'Wald chi-square(6) over which the candidate (new payload) is the '
                                 'output', name='robust.change.accept')
    change_accept_s: float = param(0.2, 0.0, 100.0, 'the Wald statistic must stay over it this long',
                                   name='robust.change.accept_s')
    change_commit: float = param(60.0, 0.0, 1e6, 'Wald statistic that makes the candidate replace the old estimate '
                                 'at once', name='robust.change.commit')
    change_commit_s: float = param(1.0, 0.0, 100.0, 'the candidate also replaces the old estimate once it has been '
                                   'the output this long', name='robust.change.commit_s')
    change_seed_s: float = param(1.0, 0.02, 100.0, 'a candidate starts from the data of about this long before its '
                                 'alarm', name='robust.change.seed_s')
    change_seed_fade_s: float = param(2.0, 0.0, 1000.0, "a candidate's seed fades out of its data, and after a "
                                      "change out of the estimate's, with this time constant; 0 = kept",
                                      name='robust.change.seed_fade_s')
    change_relocate_s: float = param(6.0, 0.0, 100.0, 'a change alarm looks this far back for the most likely '
                                     'change time and starts its candidate from the data since then (at most 6 s '
                                     'at 20 ms blocks); 0 = from the seed (robust.change.seed_s)',
                                     name='robust.change.relocate_s')
    change_candidate_s: float = param(15.0, 0.1, 1000.0, 'life of a candidate; replaces the old estimate then if it '
                                      'is the output', name='robust.change.candidate_s')
    change_carry: bool = param(True, doc="a candidate and the estimate after a change keep the old segment's "
                               'payload-independent friction ratios c_v/c_m, c_w/c_t (GMM form); sooner and less '
                               'overshoot after a change (README); false = from the data alone',
                               name='robust.change.carry')
    change_carry_cd_std_m: float = param(0.02, 0.0, 10.0, 'with robust.change.carry, also keep the old c_d with '
                                         'this much drift allowed (m), 0 = not kept',
                                         name='robust.change.carry_cd_std_m')
    drift_memory_s: float = param(7.0, 0.0, 1e6, 'the drift check compares the estimate with the data of about this '
                                  'long (a change too small for the alarm widens the interval); 0 = off',
                                  name='robust.drift.memory_s')
    drift_threshold: float = param(0.6, 0.0, 1e6, "z^2 of that comparison in the torque's gain (c_m, c_t; a "
                                   'chi-square(1)) below which the interval is not widened; share 1 - this/z^2',
                                   name='robust.drift.threshold')
    drift_alarm: float = param(12.0, 0.0, 1e6, 'z^2 of c_m, the last 8-9 s against the estimate before them, over '
                               'which, held robust.drift.alarm_s, a candidate starts from their data (a change too '
                               'small for the change test); 0 = off', name='robust.drift.alarm')
    drift_alarm_s: float = param(0.5, 0.0, 100.0, 'the drift alarm needs z^2 over robust.drift.alarm this long',
                                 name='robust.drift.alarm_s')
    drift_accept: float = param(12.0, 0.0, 1e6, "a drift alarm's candidate is the output while its z^2 of c_m "
                                'against the estimate before the window stays over this (held '
                                'robust.drift.accept_s)', name='robust.drift.accept')
    drift_accept_s: float = param(1.0, 0.0, 100.0, "a drift alarm's candidate must stay over robust.drift.accept "
                                  "this long before it is the output (a rough floor's brief window excursions are "
                                  'not changes)', name='robust.drift.accept_s')
    drift_commit_s: float = param(1.0, 0.0, 100.0, "a drift alarm's candidate replaces the old estimate once it has "
                                  'been the output this long', name='robust.drift.commit_s')
    drift_max_std_kg: float = param(0.45, 0.0, 100.0, "a drift alarm's candidate is used only while its payload std "
                                    'is at most this (a window too noisy to resolve a small change); 0 = no limit',
                                    name='robust.drift.max_std_kg')
    stamp_filter_s: float = param(1.0, 0.0, 100.0, 'sample times from the joint_states stamps by a clock '
                                  'tracker with this time constant (jittered stamps); 0 = the stamps as they are')
    publish_rate_hz: float = param(50.0, 0.1, 1000.0, 'estimate topics rate (node and bags)')
    target_payload_std_kg: float = param(0.15, 0.0, 100.0, "trajectory.excitation auto: on while the estimate's "
                                         'own payload std (its interval without the drift check\'s widening) is '
                                         'above this, or a change is being confirmed')
    target_recent_std_kg: float = param(0.25, 0.0, 100.0, 'trajectory.excitation auto (robust mode): also on while '
                                        'the payload std of the last drift_memory_s alone is above this (a change '
                                        'would be resolved that slowly), staying on down to '
                                        'target_recent_off_std_kg; 0 = not used')
    target_recent_off_std_kg: float = param(0.07, 0.0, 100.0, 'trajectory.excitation auto (robust mode): once '
                                            'the recent std has switched it on, it stays on while that std is '
                                            'above this (under the std the excitation itself leaves at a high '
                                            'disturbance); the other reasons end with their cause')
    target_candidate_s: float = param(5.0, 0.0, 1000.0, 'trajectory.excitation auto (robust mode): a change '
                                      'candidate asks for it during its first this many seconds (a true change\'s '
                                      'is accepted within a few; one without a change lives change_candidate_s); '
                                      '0 = for its whole life')
