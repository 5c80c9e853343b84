"""Adap-RPF (``adap-rpf``): the authors' follow-up method in their release
(MedlarTea/follow-bench, commit d8f17d3, ``socialRPF/Adap_RPF/``): an adaptive following point
chosen among quasi-random candidates round the target (:mod:`.candidates`), tracked by a
prediction-aware MPPI whose rollouts and costs are one batched torch computation
(:mod:`.mppi`); :class:`~followbench_planners.adap_rpf.planner.AdapRPFPlanner` joins them on the
shared modules. Needs torch (``pip install 'followbench-planners[torch]'``); importing this
package imports nothing heavy.
"""
