"""``zipper_v1``: three cars and a construction area that blocks the left lane (seed Fig. 2).

=========  ==========================================================================
agents     ``a``, ``b``, ``c`` (each can be handed to a controller or scripted driver)
vehicles   kinematic bicycles, L = 2.8 m, 4.5 m x 1.8 m
action     Box float32 ``[accel, steer]``: accel in [-6, 3] m/s^2, steer in [-0.5, 0.5] rad
charts     ``zipper_rule`` (Fig. 2a, premise-consequence), ``zipper_script`` (Fig. 2b), and one
           sequence chart per role built from the script: ``zipper_a`` = P -> A1 -> A2 -> Q,
           ``zipper_b`` = P -> B1 -> B2 -> B3 -> B4 -> Q, ``zipper_c`` = P -> C1 -> C2 -> Q
           and a safe-distance chart per traffic role: ``zipper_safe_a``, ``zipper_safe_c`` (StVO
           sec. 4, the RSS safe distance to a car ahead in the lane band, at every sample); a
           no-stop-on-a-free-way chart per traffic role: ``zipper_flow_a``, ``zipper_flow_c`` (StVO
           sec. 3 (2), the bench's phantom-stop rule at every sample; a reward spec can pay it,
           ``a=zipper_flow_a:cost``; not among the default reward terms or the observations); a's
           and c's own parts of the script, ``zipper_a_own`` = P -> A1 -> A2 and ``zipper_c_own`` =
           P -> C1 -> C2 (no final queue Q: they complete by the role's own driving; monitored and
           payable, not default terms); a speed limit per traffic role, ``zipper_speed_a``,
           ``zipper_speed_c`` (60 km/h at the works, at every sample; monitored and payable as a
           cost, not default terms, not observed); drive on past the works, ``zipper_resume_a``,
           ``zipper_resume_c`` (front at or past the works start: at least 8 m/s unless the way is
           not free as in the flow charts; monitored and payable as a cost, not default terms);
           keep pace on a free way, ``zipper_pace_a``, ``zipper_pace_c`` (the flow charts with
           5 m/s for 1 m/s: a crawl on a free road breaks them; monitored and payable as a cost, not
           default terms, issue 21 stop 34); a standstill gap, ``zipper_gap_a``, ``zipper_gap_c``
           (at least 2 m to a car ahead in the lane band, at every sample; monitored and payable as a
           cost, not default terms, not observed; stop 39); the same two for b, ``zipper_safe_b``,
           ``zipper_gap_b``, b near a lane centre, ``zipper_lane_b``, and b's keep-pace chart,
           ``zipper_pace_b`` (monitored and payable when b is trained, not default terms, not
           observed, not rules: stop 40)
reward     per role: its sequence chart (Eq. 3 with ``reward_mode="paper"``, else progress), the
           rule (progress reward, always), for a and c their safe-distance chart (Eq. 3 with
           ``reward_mode="paper"``, else progress), ``collision``, ``offroad``, ``blocked_area`` (-1)
rules      ``zipper_rule`` (``zipper_script`` is monitored and shown beside it: ``script_charts``);
           the role under test is ``b``
=========  ==========================================================================

Road: right lane y in (-4, 0), left lane y in (0, 4); the works are the box x in [300, 360] m,
y in [0, 4] (the left lane); a footprint overlapping it is in the blocked area (ends the episode
with ``terminate_on_blocked``). Positions are rear-axle centres.

Spawn (per world): a at x ~ U[70, 90] m and c at x ~ U[15, 35] m on the right lane, b at
x ~ U[45, 60] m on the left lane (so c.x < b.x < a.x, node P holds); y ~ lane centre + U[-0.3, 0.3]
m, heading ~ U[-0.02, 0.02] rad, speeds ~ U[10, 15] m/s independently. Domain randomisation
(``spawn_spread = s > 0``, for training): the x ranges widen by ``s`` times their width on both
sides, kept in the order c < b < a with at least 6 m between rear axles (b clipped into
``(c + 6, a - 6)``), and speeds ~ U[10 - 5 s, 15 + 5 s] clipped to [2, 25] m/s. Standing starts
(``spawn_standing = p > 0``, for training): a and c each start at v = 0 with probability ``p``
(two more draws, after all others), so that the traffic learns to drive off from a standstill.
A car standing in c's lane (``spawn_blocking = p > 0``, for training; issue 21): with probability
``p`` b starts at v = 0 on the right lane (y ~ -2 + U[-0.3, 0.3] m, heading 0) with its rear axle
``U[10, 60]`` m ahead of c's, clipped to at most 6 m behind a's (three more draws, after all others,
drawn whether or not the first is below ``p``), so that c meets a car standing in its lane that is
not a, as it meets a standing a with ``spawn_standing`` (such a world starts outside node P, so the
script charts are not completed there).

Observation of a role: the margins of the distinct atoms of its sequence chart, of the rule and
(a and c) of its safe-distance chart (with ``obs_dedupe="atoms"``: 16 margins for b, 26 for a and c),
then its heading and speed, and for the followers a and c the six follower features of
:mod:`scenarios.follower` (``lead_gap``, ``lead_closing``: bumper gap and closing speed to the
nearest car ahead in the own lane band; ``adj_gap``, ``adj_closing``: the same in the other lane
band; ``merge_dy``, ``merge_vy``: lateral distance and lateral speed towards the follower of that
car): 18 floats for b, 34 for a and c; names via ``ScenarioCore.observation_names(role)``. Bound:
|margin| <= obs_range = 1000 m; the follower features are clipped into their boxes.

Termination: collision, off the road, in the works, an observation outside its box; truncation
after 40 s. Params: :class:`ZipperParams` (the shared ones, ``obs_range`` defaults to 1000 m;
``works_x``, the start of the works, default 300 m: every chart's region ``works`` becomes
``[works_x, works_x + 60]`` and the drivers, observations and blocked-area check follow it).

Scripted drivers (``ZipperScenario.drivers``; :mod:`scenarios.zipper.drivers` unless said):

====  ===============  ==================================================================
role  name             behaviour
====  ===============  ==================================================================
a     compliant        keeps the right lane, IDM towards 15 m/s
b     compliant        keeps behind a on the left lane, merges into the gap between a and
                       c in the 100 m before the works, stops before the works while no
                       gap is open
b     late             merges only once its rear axle is past the works start (drives
                       into the works: NW violated)
b     never            stays on the left lane (drives into the works)
b     cut_in           speeds up (IDM towards 28 m/s) and merges ahead of a (order violated)
c     compliant        keeps the right lane and yields: follows b while b is ahead of it
                       (opens the gap for b)
c     closes_gap       ignores b, closes up behind a (T = 0.5 s, towards 20 m/s)
a, c  reactive         careful traffic (:mod:`scenarios.zipper.reactive`): IDM behind
                       whoever occupies its lane band ahead, RSS braking, c yields to a
                       moving b
b     wide             a random B program per world plus random braking, for training the
                       traffic (:mod:`scenarios.zipper.training`, the training mix)
b     wide_stops       the same with a stop for good in half of the worlds (training mix)
b     wide_blocks      wide_stops, and a b that starts standing stays for U[0, 60] s (training mix)
b     wide_drift       wide_blocks, and half of the stops for good end across the lane line
                       (training mix)
====  ===============  ==================================================================

The stress suite's held-out behaviours of b are in :mod:`scenarios.zipper.stress`.

Version history: v0 — first version. v0 (issue 11) — a and c observe the follower features and
the margins of their safe-distance charts ``zipper_safe_a`` / ``zipper_safe_c`` (new reward charts);
b's observation and every chart of the first version are unchanged; ``spawn_spread`` added (default
0: the first version's spawn). v0 (issue 21) — the monitored charts ``zipper_flow_a`` /
``zipper_flow_c`` added (every existing chart, default reward term and observation unchanged).
v0 (issue 21) — the monitored charts ``zipper_a_own`` / ``zipper_c_own`` (a's and c's parts of
the script without the final queue) added. v0 (issue 22) — ``works_x`` added (default 300: the chart files as they were, so every episode
is unchanged). v0 (issue 23) — pinned, nothing changed: the layout move kept every observation,
reward term, chart and episode as it was; ``tests/test_scenario_pins.py`` now holds each role's
observation and reward term names and a digest of each chart file, so the next change of any of
them under this id fails (it needs a new id). The id was not bumped then for the two earlier
changes (issue 11's observation and reward charts): the shipped checkpoints and every report
recorded ``zipper_v0`` and observed the names of that day's version, which the pins fixed. v0
(issue 21) — ``spawn_standing`` added (default 0: no draw, so every episode, observation and term is
unchanged). v0 (issue 21) — the monitored charts ``zipper_speed_a`` / ``zipper_speed_c`` and
``zipper_resume_a`` / ``zipper_resume_c`` added (every existing chart, default reward term and
observation unchanged). **v1** (stop 32, issue 23) — the id bumped for the observation and reward
charts that changed under ``zipper_v0`` (issue 11): nothing else changed, so a ``zipper_v1`` episode
is the last ``zipper_v0`` episode of the same seed bit for bit, and the shipped checkpoints moved to
``agents/checkpoints/zipper_v1`` unchanged (their ``meta.json`` names the new id).
``zipper_v0`` is refused with a pointer here (``scenarios.registry.RETIRED``). v1 (stop 33, issue 21)
— ``spawn_blocking`` added (default 0: no draw, so every episode is unchanged) and the training mix
``wide_stops``. v1 (stop 34, issue 21) — the monitored charts ``zipper_pace_a`` / ``zipper_pace_c``
added (every existing chart, default reward term and observation unchanged). v1 (stop 38, issue 21)
— the training mix ``wide_drift`` added (every existing driver and episode unchanged). v1 (stop 39,
issue 21) — the monitored charts ``zipper_gap_a`` / ``zipper_gap_c`` and the probe worlds of ``tscbench
train --keep traffic+probe`` (``keep_probe``) added (every existing chart, default reward term,
observation and episode unchanged). v1 (stop 40, issue 21) — the monitored charts ``zipper_safe_b`` /
``zipper_gap_b`` (the safe-distance and standstill-gap charts with b as the follower) and
``zipper_lane_b`` (b's rear axle within 0.5 m of a lane centre) and ``zipper_pace_b`` (the keep-pace
chart with b as the driver), payable when b is trained, added (every existing chart, default reward
term, observation and episode unchanged).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tsc_core import ChartFile, from_chart
from tsc_core.syntax.charts import Concurrent, Seq, seq

from ..declaration import Params, Scenario
from ..drivers import IDMParams
from ..space import Param, ParameterSpace
from .drivers import ZipperA, ZipperB, ZipperC
from .reactive import ReactiveFollower
from .training import WideB, standing_probe

__all__ = ["B_CHARTS", "ZipperParams", "ZipperScenario", "moved_works", "own_charts", "role_charts"]

WORKS_X, WORKS_LENGTH = 300.0, 60.0  # the works of the chart files: x in [300, 360] m


@dataclass(frozen=True)
class ZipperParams(Params):
    """Shared params; ``obs_range`` [m] defaults to 1000 (positions relative to the works)."""

    obs_range: float = 1000.0
    spawn_spread: float = 0.0  #: domain randomisation of the spawn (0: off; see the module docstring)
    works_x: float = WORKS_X  #: start of the works [m] (the region ``works`` of every zipper chart moves with it)
    spawn_standing: float = 0.0  #: probability that a, and independently c, start at v = 0 [1] (0: off; for training)
    spawn_blocking: float = 0.0  #: probability that b starts standing in c's lane ahead of c [1] (0: off; for training)

    def validate(self) -> None:
        super().validate()
        self._range("spawn_spread", 0.0, 2.0)
        self._range("spawn_standing", 0.0, 1.0)
        self._range("spawn_blocking", 0.0, 1.0)
        self._range("works_x", 150.0, 900.0)


def role_charts(script: ChartFile) -> dict[str, ChartFile]:
    """Per-role sequence charts seq(P, <the role's branch>, Q) from the script chart file, which
    states Fig. 2b literally: seq(P, concurrent(SA, SB, SC), Q)."""
    top = script.chart
    if not (isinstance(top, Seq) and len(top.parts) == 3 and isinstance(top.parts[1], Concurrent)):
        raise ValueError(f"{script.path}: zipper_script must read seq(P, concurrent(SA, SB, SC), Q)")
    p_node, conc, q = top.parts
    out = {}
    for role, branch in zip("abc", conc.parts):
        chart = seq(p_node, *branch.parts, q)
        desc = f"Role {role}'s branch of zipper_script: seq(P, {', '.join(n.name for n in branch.parts)}, Q)."
        out[f"zipper_{role}"] = from_chart(f"zipper_{role}", script.entities, script.regions, chart, desc)
    return out


#: b's cost charts (stop 40): monitored and payable when b is trained; not rules, default terms or observations
B_CHARTS = ("zipper_safe_b", "zipper_gap_b", "zipper_lane_b", "zipper_pace_b")


def own_charts(script: ChartFile) -> dict[str, ChartFile]:
    """The traffic roles' own parts of the script, without the final queue Q: ``zipper_a_own`` =
    seq(P, A1, A2), ``zipper_c_own`` = seq(P, C1, C2). Unlike ``zipper_a`` / ``zipper_c`` (which end
    in Q, the queue a, b, c, and so complete only once b has merged) they complete by the role's own
    driving: a reward on them does not pay a car for what another car does."""
    p_node, conc, _ = script.chart.parts
    out = {}
    for role, branch in zip("abc", conc.parts):
        if role == "b":
            continue
        names = ", ".join(n.name for n in branch.parts)
        desc = (f"Role {role}'s own part of zipper_script: seq(P, {names}) (no final queue Q: it completes"
                f" by {role}'s driving alone).")
        out[f"zipper_{role}_own"] = from_chart(f"zipper_{role}_own", script.entities, script.regions,
                                               seq(p_node, *branch.parts), desc)
    return out

def moved_works(files: dict[str, ChartFile], x_min: float) -> dict[str, ChartFile]:
    """The chart files with the region ``works`` starting at ``x_min`` (its length and lateral
    extent kept); every other part of each file is the same."""
    out = {}
    for name, cf in files.items():
        regions = {k: dict(v) for k, v in cf.regions.items()}
        if "works" in regions:
            regions["works"].update(x_min=float(x_min), x_max=float(x_min) + WORKS_LENGTH)
        out[name] = from_chart(cf.name, cf.entities, regions, cf.chart, cf.description)
    return out


class ZipperScenario(Scenario):
    id = "zipper_v1"
    params_cls = ZipperParams
    roles = ("a", "b", "c")
    agent_roles = ("a", "b", "c")
    role_under_test = "b"
    drivers = {
        "a": {"compliant": ZipperA(), "reactive": ReactiveFollower()},
        "b": {**{m: ZipperB(m) for m in ("compliant", "late", "never", "cut_in")}, "wide": WideB(),
              "wide_stops": WideB(stop_prob=0.5), "wide_blocks": WideB(stop_prob=0.5, hold_max=60.0),
              "wide_drift": WideB(stop_prob=0.5, hold_max=60.0, drift_prob=0.5)},
        "c": {
            "compliant": ZipperC(),
            "closes_gap": ZipperC(yields=False, p=IDMParams(v0=20.0, T=0.5)),
            "reactive": ReactiveFollower(yield_to="b"),
        },
    }
    reward_charts = {
        "a": ("zipper_a", "zipper_rule", "zipper_safe_a"),
        "b": ("zipper_b", "zipper_rule"),
        "c": ("zipper_c", "zipper_rule", "zipper_safe_c"),
    }
    lanes = ((-4.0, 0.0), (0.0, 4.0))
    followers = ("a", "c")
    rule_charts = ("zipper_rule",)
    script_charts = ("zipper_script",)
    blocked_regions = ("works",)
    training_mixes = {"b": ("wide", "wide_stops", "wide_blocks", "wide_drift")}
    keep_probe = staticmethod(standing_probe)  #: tscbench train --keep traffic+probe's worlds (stop 39)
    #: the stress suite of b (held out from training: named by spec, imported only when run)
    stress_behaviours = {name: f"{__name__}.stress:{cls}" for name, cls in (
        ("brake6_twice", "Brake6Twice"), ("brake3_twice", "Brake3Twice"), ("crawl_early", "CrawlEarly"),
        ("merge_early_stop", "MergeEarlyStop"), ("never_merge_stop", "NeverMergeStop"),
        ("weave_in_lane", "WeaveInLane"), ("weave_across", "WeaveAcross"), ("random_actions", "RandomActions"),
        ("cut_in_safe", "CutInSafe"), ("cut_in_unsafe", "CutInUnsafe"), ("late_merge", "LateMerge"),
        ("aborted_merge", "AbortedMerge"), ("far_behind", "FarBehind"), ("straddle_stop", "StraddleStop"),
        ("tailgate_a", "TailgateA"), ("hard_brake_left", "HardBrakeLeft"),
        ("line_rider", "LineRider"), ("stop_go_right", "StopGoRight"),
    )}

    #: the shipped charts (tsc_core/charts/NAME.yaml); zipper_flow_* and zipper_speed_* are monitored and payable by a
    #: reward spec, not in the default terms; the per-role sequences come from the script (derive_charts)
    chart_paths = {n: n for n in ("zipper_rule", "zipper_script", "zipper_safe_a", "zipper_safe_c", "zipper_flow_a",
                                  "zipper_flow_c", "zipper_speed_a", "zipper_speed_c", "zipper_resume_a",
                                  "zipper_resume_c", "zipper_pace_a", "zipper_pace_c", "zipper_gap_a", "zipper_gap_c",
                                  *B_CHARTS)}

    @classmethod
    def derive_charts(cls, files: dict[str, ChartFile]) -> dict[str, ChartFile]:
        """The rule, the script, its per-role sequences (:func:`role_charts`), then the others, then
        a's and c's own parts of the script (:func:`own_charts`; monitored and payable, issue 21), then
        b's cost charts (:data:`B_CHARTS`, stop 40: last, so that every earlier chart keeps its index)."""
        out = {n: files[n] for n in ("zipper_rule", "zipper_script")}
        out.update(role_charts(files["zipper_script"]))
        out.update((n, f) for n, f in files.items() if n not in out and n not in B_CHARTS)
        out.update(own_charts(files["zipper_script"]))
        out.update((n, files[n]) for n in B_CHARTS if n in files)
        return out

    @classmethod
    def charts_key(cls, params: ZipperParams) -> tuple:
        return () if params.works_x == WORKS_X else (("works_x", float(params.works_x)),)

    @classmethod
    def chart_files_for(cls, params: ZipperParams) -> dict[str, ChartFile]:
        files = cls.chart_files()
        return files if params.works_x == WORKS_X else moved_works(files, params.works_x)

    @classmethod
    def space(cls, params: ZipperParams) -> ParameterSpace:
        """The declared space (module docstring, "Spawn"); with ``spawn_spread = s > 0`` the x and v
        ranges are the widened ones (then ordered and clipped, see the notes)."""
        s = params.spawn_spread
        ps: list[Param] = []
        for r, x0, xw, y0 in (("a", 70.0, 20.0, -2.0), ("b", 45.0, 15.0, 2.0), ("c", 15.0, 20.0, -2.0)):
            lane = "right" if y0 < 0 else "left"
            if s > 0:
                ps.append(Param.uniform(f"{r}.x", "m", x0 - 20.0 * s, xw * (1 + 2 * s), doc=f"{r}'s initial x (rear axle)"))
            else:
                ps.append(Param.uniform(f"{r}.x", "m", x0, xw, doc=f"{r}'s initial x (rear axle)"))
            ps.append(Param.uniform(f"{r}.y", "m", y0 - 0.3, 0.6, doc=f"{r}'s initial y ({lane} lane centre +- 0.3)"))
            ps.append(Param.uniform(f"{r}.heading", "rad", -0.02, 0.04, doc=f"{r}'s initial heading"))
            if s > 0:
                ps.append(Param.uniform(f"{r}.v", "m/s", 10.0 - 5.0 * s, 5.0 * (1 + 2 * s), doc=f"{r}'s initial speed"))
            else:
                ps.append(Param.uniform(f"{r}.v", "m/s", 10.0, 5.0, doc=f"{r}'s initial speed"))
        for r in ("a", "c"):
            ps.append(Param.fixed(f"{r}.v0", "m/s", None, kind="behaviour",
                                  doc=f"{r}'s IDM desired speed (scripted IDM traffic; default: the driver's own, 15)"))
            ps.append(Param.fixed(f"{r}.T", "s", None, kind="behaviour",
                                  doc=f"{r}'s IDM time gap (scripted IDM traffic; default: the driver's own, 1.5)"))
        ps.append(Param.fixed("episode_time", "s", params.episode_time, kind="param", doc="truncation time (a Params field)"))
        ps.append(Param.fixed("works_x", "m", params.works_x, kind="param",
                              doc="start of the works (a Params field: the charts' region works = [works_x, works_x + 60] m)"))
        notes = ["draws: a, b, c in turn, each x, y, heading, v (one uniform draw each, the first version's order)"]
        if s > 0:
            notes.append(f"spawn_spread = {s:g}: six more draws (x, v per car) replace x and v; then a.x >= c.x + 12, "
                         "b.x clipped into [c.x + 6, a.x - 6], v clipped to [2, 25] m/s")
        if params.spawn_standing > 0:
            notes.append(f"spawn_standing = {params.spawn_standing:g}: two more draws (a, then c): a car whose draw is"
                         " below it starts at v = 0")
        if params.spawn_blocking > 0:
            notes.append(f"spawn_blocking = {params.spawn_blocking:g}: three more draws (u, ahead, dy): where u is below"
                         " it, b starts at v = 0 on the right lane, x = min(c.x + 10 + 50 ahead, a.x - 6),"
                         " y = -2.3 + 0.6 dy, heading 0")
        return ParameterSpace(cls.id, tuple(ps), tuple(notes))

    @classmethod
    def draw_point(cls, rng: np.random.Generator, params: ZipperParams, overrides=None) -> dict:
        point = cls.space(ZipperParams()).draw(rng)  # the first version's twelve draws
        s = params.spawn_spread
        if s > 0:  # domain randomisation (draws after the first version's, which stay as they were)
            w = rng.uniform(size=(3, 2))
            x = np.array([70.0, 45.0, 15.0]) - 20.0 * s + np.array([20.0, 15.0, 20.0]) * (1 + 2 * s) * w[:, 0]
            x[0] = max(x[0], x[2] + 12.0)
            x[1] = min(max(x[1], x[2] + 6.0), x[0] - 6.0)
            v = np.clip(10.0 - 5.0 * s + 5.0 * (1 + 2 * s) * w[:, 1], 2.0, 25.0)
            for i, r in enumerate("abc"):
                point[f"{r}.x"], point[f"{r}.v"] = float(x[i]), float(v[i])
        if params.spawn_standing > 0:  # standing starts (two draws after every other)
            for r, u in zip("ac", rng.uniform(size=2)):
                if u < params.spawn_standing:
                    point[f"{r}.v"] = 0.0
        if params.spawn_blocking > 0:  # b standing in c's lane (three draws after every other)
            u, ahead, dy = rng.uniform(size=3)
            if u < params.spawn_blocking:
                bx = min(point["c.x"] + 10.0 + 50.0 * ahead, point["a.x"] - 6.0)
                point.update({"b.x": float(bx), "b.y": -2.3 + 0.6 * float(dy), "b.heading": 0.0, "b.v": 0.0})
        if overrides:
            space = cls.space(params)
            point.update({k: v for k, v in overrides.items() if space[k].kind in ("spawn", "behaviour")})
        return point
