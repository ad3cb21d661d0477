"""The test bench: a controller under test drives one role, trained agents drive the others,
the scenario's rule charts judge every episode, and a report is written.

    tscbench run zipper_v1 --controller "exec:python examples/zipper_b_controller.py" --episodes 20
    tscbench demo

Controller specs (``--controller``):

- ``exec:COMMAND``: any program speaking ``docs/protocol.md`` on stdin/stdout;
- ``path/to/file.py:NAME`` or ``package.module:NAME``: a Python object with ``act(observation,
  info)`` (optionally ``reset(info)``), a class (instantiated) or a plain callable;
- ``builtin:NAME`` (or a bare ``NAME``): a scripted driver of the role (the scenario's declared ``drivers``);
- ``checkpoint:PATH``: a trained policy folder (``policy.pt`` + ``meta.json``), or its ``policy.pt``.

``python:`` in front of a file or module spec is accepted too (``python:file.py:NAME``); one parser
reads them all (:mod:`scenarios.controller_spec`, the same for ``tscbench train --driver``). Roles
are matched case-insensitively (``--role B``). Arguments, the episode's size and ``--out`` are
checked before the first episode (:mod:`bench.preflight`); an in-process controller runs under
the same fault model as an ``exec:`` one (any exception, ``SystemExit`` included, is a fault).
SIGTERM and SIGHUP end a run like Ctrl-C: the controllers' process groups are killed, the
finished episodes are kept in ``report.json`` (``run.partial``), exit status 143 / 129.

The other roles are driven by the shipped checkpoints in ``agents/checkpoints/<scenario>/<role>``
(or ``--agents DIR`` with the same layout; ``--agents builtin`` uses the scripted compliant
drivers). Episode ``k`` uses seed ``seed + k``; episodes are independent, so ``--workers N``
(processes) and ``--ray`` (tasks on a Ray cluster) give the same ``report.json`` as one process.

The report gives every role's return per reward term per episode (:mod:`bench.reward`):
the scenario core's named terms under ``--reward-spec SPEC``, by default each checkpoint's own
spec (its ``meta.json``) and the scenario's default terms for the other roles; it judges nothing.

Each episode ends at the time limit, at a collision, off-road or blocked-area event, or at the
controller's first fault (the fault is recorded; the controller is restarted for the next
episode). The recorded trajectory is then checked offline against every chart of the scenario
(the same DFA monitors as online), which gives verdicts, robustness, witnesses and node timelines.
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from bench.config import BenchConfig, BenchError, make_controller
from bench.preflight import PreflightError, check_lockstep, check_run_arguments, prepare_out_dir
from bench.run_meta import episode_bar, report_meta

__all__ = ["EpisodeRunner", "run_bench", "run_episodes"]


# ---------------------------------------------------------------------------------------------
# One episode


class EpisodeRunner:
    """Runs episodes of one bench configuration in this process (one controller instance).

    ``plan``: a one-cell :class:`bench.plan.RunPlan` (what :func:`run_bench` hands to the runner,
    the workers and Ray), or a :class:`~bench.config.BenchConfig`, planned here
    (:func:`bench.plan.plan_run`, its core ``width`` worlds wide: a :class:`bench.lockstep.LockstepRunner`'s
    base). ``core``, ``controller``: the plan's core and controller under test when this process built
    them already (:class:`bench.plan.Built`); else built here."""

    #: an ``exec:`` program's next ``step`` is written as soon as the core's sample is in, before the
    #: step's reward terms, records and the traffic's next actions (False: after them, as before stop 34;
    #: the same messages and results, ``tests/test_write_ahead.py``)
    write_ahead: bool = True

    def __init__(self, plan: Any, core: Any = None, controller: Any = None, width: int = 1) -> None:
        from bench.plan import build_core, plan_run
        from bench.reward import EpisodeReturns
        from scenarios.external import make_hello

        if isinstance(plan, BenchConfig):
            plan, built = plan_run(plan, width=width)
            core, controller = built.take()
        if len(plan.cells) != 1:
            raise ValueError(f"a runner runs one cell, the plan has {len(plan.cells)} (RunPlan.cell)")
        self.plan = plan
        self.cfg = cfg = plan.cfg
        self.sc, self.role, self.params = plan.sc, plan.role, plan.params
        self.drivers, self.policies = dict(plan.drivers), dict(plan.described)
        self.reward = plan.reward
        self.core = build_core(plan) if core is None else core
        self.returns = EpisodeReturns(self.core)
        self.files = self.core._bundle.files  # the scenario's chart files, regions moved by the params (works_x)
        from scenarios.space import space_of

        #: the point's Params fields (episode_time, the zipper's works_x): the same in every episode of this config
        self.param_point = {q.name: float(getattr(self.params, q.name)) for q in space_of(self.sc, self.params).of_kind("param")
                            if hasattr(self.params, q.name)}
        self.region_specs = {}
        for cf in self.files.values():
            self.region_specs.update({k: dict(v) for k, v in cf.regions.items()})
        from scenarios.blame import scenario_geometry

        self.lanes, self.blocked_boxes = scenario_geometry(self.core.regions, self.sc.blocked_regions, self.sc.lanes)
        lim = self.core.limits
        self.low, self.high = [lim.a_min, -lim.delta_max], [lim.a_max, lim.delta_max]
        if controller is None:
            controller = make_controller(plan.controller, cfg.scenario, self.role, cfg.step_timeout)
        self.controller = controller
        #: the step's info dict carries the world's state (False: a built-in driver reading the core itself)
        self.state_in_info = not _bind_world(self.controller, self.core)
        self.hello = make_hello(
            scenario=cfg.scenario,
            role=self.role,
            dt=self.core.dt,
            observation_names=list(self.core.observation_names(self.role)),
            action_low=self.low,
            action_high=self.high,
            regions=self.region_specs,
        )
        self.started = False

    def close(self) -> None:
        self.controller.close()

    def run(self, k: int, at: Mapping[str, Any] | None = None):
        """Episode ``k`` (seed ``cfg.seed + k``); ``at``: values of the declared space that replace
        the drawn ones (default: ``cfg.at``)."""
        cfg, core, role = self.cfg, self.core, self.role
        if core.batch_size != 1:
            raise ValueError(f"this runner's core holds {core.batch_size} worlds (a --lockstep plan): "
                             "bench.lockstep.LockstepRunner runs its episodes")
        wall0 = time.perf_counter()
        if not self.started:
            self.controller.start(self.hello)
            self.started = True
        seed = cfg.seed + k
        k = cfg.episode_offset + k  # the episode's number in the run (sweeps: across the cells)
        obs = core.reset(seed=seed, at=dict(cfg.at if at is None else at) or None)
        point = {**core.points[0], "episode_time": float(self.params.episode_time), **self.param_point}
        info_base = {"episode": k, "seed": seed, "role": role, "dt": core.dt, "roles": core.roles,
                     "regions": core.regions, "params": self.params}
        self.controller.reset({**info_base, "t": 0.0, "state": core.world_state(0)})
        N = len(core.roles)
        cap = core.max_steps + 1
        hist = np.zeros((cap, 4, N))
        hist[0] = core._buf[0, :4]
        rec = self._record(cap)
        rec.add(core.atom_values[0], core.margins[0], core.letters[0])
        times = np.zeros(cap)
        returns = self.returns
        returns.reset()
        events: list[dict] = []
        n = 1
        reason = "time_limit"
        ob = obs[role][0]
        state_in_info, controller = self.state_in_info, self.controller
        send = getattr(controller, "send_step", None)  # an exec: program: write the step, (think), read
        ahead = getattr(core, "drive_ahead", None) or (lambda: None)  # (scenarios.single_world: bit for bit)
        # An exec: program's next step is written as soon as the core's sample is in (core.step_world's
        # `sampled`), so that the step's reward terms, the records below and the traffic's next actions
        # (drive_ahead) are computed while the program thinks; the same messages in the same order.
        sent: list = []  # [whether the next step's message was written] (empty: not written yet)

        def write_next(terminated: bool, truncated: bool) -> None:
            if not (terminated or truncated):
                sent.append(send(core.observation(role), self._step_info(info_base, core, state_in_info)))

        sampled = write_next if send is not None and self.write_ahead else None
        while True:
            if send is None:
                act = controller.act(ob, self._step_info(info_base, core, state_in_info))
            else:
                if not sent:  # the first step (every step without write_ahead)
                    sent.append(send(ob, self._step_info(info_base, core, state_in_info)))
                    if sent[0]:
                        ahead()
                act = controller.read_step() if sent.pop() else controller.fallback
            action = np.asarray(act, dtype=np.float64).reshape(1, 1, 2)
            if getattr(controller, "faulted", False):
                reason = "fault"
                break
            terminated, truncated = core.step_world(action, sampled)  # (core.step's results, without its dicts)
            if sent and sent[0]:  # the program thinks about the next step: the traffic's actions for it
                ahead()
            returns.add(core)  # the core's named reward terms (the infos' reward/<term>), summed per episode
            ob = core.observation(role)
            hist[n] = core._buf[0, :4]
            rec.add(core.atom_values[0], core.margins[0], core.letters[0])
            times[n] = core.t[0]
            n += 1
            events.extend(self._events(core))
            if terminated:
                now = round(float(core.t[0]), 6)
                reason = next((e["kind"] for e in events if e["t"] == now), "terminated")
                if core.out_of_bounds[0] and reason == "terminated":
                    reason = "out_of_bounds"
                break
            if truncated:
                break
        return self.finish(k, seed, point, hist, times, n, rec, returns, events, reason, wall0)

    def finish(self, k: int, seed: int, point: dict, hist: np.ndarray, times: np.ndarray, n: int, rec: Any, returns: Any,
               events: list, reason: str, wall0: float, controller: Any = None, b: int = 0):
        """The record of an episode that ended after ``n`` samples: the offline checks, the verdicts, the
        controller's ``end`` and faults (``controller``: default this runner's; ``b``: the core's world,
        :mod:`bench.lockstep` runs several)."""
        from bench.report.episode import EpisodeRecord
        from tsc_core.evaluation.recorded import check_recorded, explain_recorded

        cfg, core, role = self.cfg, self.core, self.role
        controller = self.controller if controller is None else controller
        hist, times = hist[:n], times[:n]
        states = {
            r: {
                "x": hist[:, 0, i].copy(), "y": hist[:, 1, i].copy(), "heading": hist[:, 2, i].copy(),
                "v": hist[:, 3, i].copy(), "length": np.full(n, core.length[b, i]), "width": np.full(n, core.width[b, i]),
            }
            for i, r in enumerate(core.roles)
        }
        signals = {f"{r}.{a}": arr for r, d in states.items() for a, arr in d.items()}
        # the offline checks reuse the atoms' values and margins and the letters the core computed at
        # every sample of the episode (tsc_core.evaluation.recorded): no view is evaluated again
        atoms = rec.atom_cache()
        charts = {name: check_recorded(core.compiled[name], atoms, times, core.dt, letters=rec.letters[:n, c])
                  for c, name in enumerate(core.chart_names)}
        verdicts = {name: res.verdict for name, res in charts.items()}
        from scenarios.blame import judge_episode

        judged = judge_episode(states, times, events, role, self.lanes, self.blocked_boxes,
                               parked=self.sc.parked(point, self.params))
        why = {name: explain_recorded(core.compiled[name], atoms, signals, times, res, core.dt).as_dict()
               for name, res in charts.items()}
        controller.end(k, verdicts)
        rep = controller.episode_report() if hasattr(controller, "episode_report") else {}
        faults = [f.to_dict() if hasattr(f, "to_dict") else dict(f) for f in controller.episode_faults()]
        return EpisodeRecord(
            episode=k,
            seed=seed,
            scenario=cfg.scenario,
            role_under_test=role,
            controller=cfg.controller,
            policies=dict(self.policies),
            dt=core.dt,
            t=times,
            states=states,
            charts=charts,
            rule_charts=list(self.sc.rule_charts),
            events=judged["events"],
            faults=faults,
            clipped_steps=int(rep.get("clipped_steps", getattr(controller, "clipped_steps", 0))),
            clipped_actions=list(rep.get("clip_events", []))[:5],
            terminated_reason=reason,
            regions=self.region_specs,
            wall_s=time.perf_counter() - wall0,
            invalid_reasons=judged["invalid_reasons"],
            event_violations=judged["event_violations"],
            near_misses=judged["near_misses"],
            phantom_stops=judged["phantom_stops"],
            script_charts=[c for c in getattr(self.sc, "script_charts", ()) if c in charts],
            explanations=why,
            cell=cfg.cell,
            cell_params=dict(cfg.cell_params) if cfg.cell is not None else None,
            returns=returns.as_dict(),
            point=point,
        )

    @staticmethod
    def _step_info(info_base: dict, core: Any, with_state: bool) -> dict:
        """The ``info`` of the controller's step at the core's time (with the world's state)."""
        info = {**info_base, "t": float(core.t[0])}
        if with_state:
            info["state"] = core.world_state(0)
        return info

    def _record(self, cap: int):
        """The episode's record of atom values, margins and letters (reused across episodes)."""
        from tsc_core.evaluation.recorded import AtomRecord

        rec = getattr(self, "_rec", None)
        if rec is None or len(rec.values) < cap:
            rec = self._rec = AtomRecord(self.core.atoms, len(self.core.chart_names), cap)
        rec.clear()
        return rec

    def _events(self, core: Any, b: int = 0) -> list[dict]:
        f0 = core._F0  # (B = 1) world 0's collision, offroad and blocked flags: one view of the three rows
        if f0 is not None and not f0.any():
            return []  # the usual sample: no event (one numpy call instead of three)
        out = []
        t = float(core.t[b])
        for kind, flags in (("collision", core.collision[b]), ("offroad", core.offroad[b]), ("blocked_area", core.blocked[b])):
            if flags.any():
                ents = [r for r, f in zip(core.roles, flags) if f]
                i = core.role_index[ents[0]]
                out.append({"t": round(t, 6), "kind": kind, "entities": ents,
                            "x": float(core.x[b, i]), "y": float(core.y[b, i])})
        return out


def _bind_world(controller: Any, core: Any) -> bool:
    """A built-in controller (a scripted driver) reads the core itself instead of the step's info
    dict (:class:`scenarios.drivers.DriverController`: the same values, the same action); True
    where it does (then its step infos need no ``state``: it never reads it)."""
    from scenarios.drivers import DriverController

    target = getattr(controller, "target", None)
    if isinstance(target, DriverController) and target.world is None:
        target.world = core
    return isinstance(target, DriverController) and target.world is core


# ---------------------------------------------------------------------------------------------
# Many episodes: one process, a process pool, or Ray


def run_episodes(
    cfg: Any,
    progress: Callable[[int], None] | None = None,
    on_records: Callable[[list], None] | None = None,
    on_record: Callable[[Any], None] | None = None,
    built: Any = None,
) -> list:
    """All episodes of ``cfg``, in episode order, wherever they ran.

    ``cfg``: a one-cell :class:`bench.plan.RunPlan` (with ``built``: what planning built in this
    process, :class:`bench.plan.Built`, for the runner here), or a :class:`~bench.config.BenchConfig`,
    planned here. ``on_records`` gets the finished episodes (in episode order) after each one, so that the
    caller can keep a partial report (O(n) per call: prefer ``on_record``, which gets the one
    record that just finished).
    """
    from bench.plan import Built, lockstep_width, plan_run

    if isinstance(cfg, BenchConfig):
        plan, built = plan_run(cfg, width=lockstep_width(cfg))
    else:
        plan, built = cfg, built if built is not None else Built()
    cfg = plan.cfg
    ks = list(range(cfg.episodes))
    done: dict[int, Any] = {}

    def finished(rec) -> None:
        done[rec.episode] = rec
        if progress:
            progress(1)
        if on_record:
            on_record(rec)
        if on_records:
            on_records([done[k] for k in sorted(done)])

    ks_run = ks
    ks = [cfg.episode_offset + k for k in ks]  # the records' episode numbers
    if cfg.ray is not None or cfg.workers > 1:
        from bench.pool import run_pool, run_ray

        built.close()  # the plan was checked here, where errors reach the user; the workers build from it
        if cfg.ray is not None:
            from bench.falsify.ray_eval import RayAddressError

            try:
                run_ray(EpisodeRunner, plan, ks_run, finished, cfg.ray)
            except ModuleNotFoundError as exc:
                if exc.name != "ray":
                    raise
                raise BenchError("--ray needs Ray: pip install 'tscbench[ray]'") from None
            except RayAddressError as exc:
                raise BenchError(str(exc)) from None
        else:
            run_pool(EpisodeRunner, plan, ks_run, finished, cfg.workers)
        return [done[k] for k in ks]
    core, controller = built.take()
    if cfg.lockstep > 1 and len(ks_run) > 1:  # K episodes at a time in one batched core: the same records
        from bench.lockstep import run_lockstep

        run_lockstep(cfg, ks_run, finished, lambda _cfg: EpisodeRunner(plan, core, controller), make_controller)
        return [done[k] for k in ks]
    runner = EpisodeRunner(plan, core, controller)
    try:
        for k in ks_run:
            finished(runner.run(k))
    finally:
        runner.close()
    return [done[k] for k in ks]


# ---------------------------------------------------------------------------------------------
# The command


def run_bench(cfg: BenchConfig, out: str | os.PathLike, quiet: bool = False, traces: bool = False,
              sweep: Mapping[str, Sequence[Any]] | None = None, plots: str = "failing") -> tuple[int, dict]:
    """Run the bench, write the report, print the summary; returns (exit status, summary).

    ``traces``: also write each episode's full-rate trace as ``traces/episode-NNN.csv``;
    ``sweep``: parameter name -> values, run as the cells of their cartesian product
    (:mod:`bench.sweep`). ``quiet``: print only the result line and the report's path. ``plots``:
    which episodes of ``report.html`` get plots (``failing``, ``all``, ``none``; :func:`bench.report.document.write_report`).
    Arguments and ``--out`` are checked before the first episode (:mod:`bench.preflight`).
    """
    from agents.argcheck import OutLock
    from bench.plan import lockstep_width, plan_run

    made = not os.path.lexists(out)
    try:
        check_run_arguments(episodes=cfg.episodes, seed=cfg.seed, step_timeout=cfg.step_timeout, workers=cfg.workers)
        check_lockstep(cfg.lockstep)
        out = prepare_out_dir(out, traces=traces)  # before the first episode: a bad --out loses nothing
    except PreflightError as exc:
        raise BenchError(str(exc)) from None
    try:
        plan, built = plan_run(cfg, sweep, lockstep_width(cfg))  # every input error (every cell's) before the progress bar appears
    except BaseException:
        if made:  # refused before any work: the folder this call made (empty) goes again
            for folder in (out / "traces", out):
                with contextlib.suppress(OSError):
                    folder.rmdir()
        raise
    try:
        try:
            lock = OutLock(out, "run").acquire()  # another live run writing here: refused, naming its PID
        except PreflightError as exc:
            raise BenchError(str(exc)) from None
        try:
            return _run_locked(plan, built, out, quiet=quiet, traces=traces, plots=plots)
        finally:
            lock.release()
    finally:
        built.close()


def _run_locked(plan: Any, built: Any, out: Path, *, quiet: bool, traces: bool, plots: str) -> tuple[int, dict]:
    from bench.report.document import write_partial_json, write_report
    from bench.report.episode import episode_to_json
    from bench.report.stream import EpisodeJournal
    from bench.report.summary import exit_status, summarize
    from bench.report.text import format_cell_table, format_summary_table
    from bench.sweep import write_trace

    cfg, sweep, reward = plan.cfg, plan.sweep or None, dict(plan.reward_meta)
    total = cfg.episodes * len(plan.cells)
    bar = episode_bar(total, f"{cfg.scenario} {cfg.controller}", quiet)
    t0 = time.perf_counter()
    records: list = []
    role_seen: list = []

    def write_error(exc: OSError) -> BenchError:
        return BenchError(f"cannot write the report in {out}: {exc.strerror or exc}")

    try:
        journal = EpisodeJournal(out, lambda eps, meta: write_partial_json(out, eps, meta),
                                 lambda: report_meta(cfg, role_seen, time.perf_counter() - t0, sweep, reward))
    except OSError as exc:
        raise write_error(exc) from None

    def keep(rec) -> None:  # after every episode, O(1): a crash loses no finished one (bench.report.stream)
        try:
            if not role_seen:
                role_seen.append(rec)
            if traces:
                write_trace(out, rec)
            journal.add(episode_to_json(rec), rewrite=len(journal.episodes) + 1 < total)
        except OSError as exc:  # a full disk, a folder removed under us: what was written stays
            raise write_error(exc) from None

    finished = False
    try:
        for c in range(len(plan.cells)):  # the first cell's runner takes the core and controller planning built
            records += run_episodes(plan.cell(c), bar.update, on_record=keep, built=built)
        finished = True
    finally:
        bar.close()
        if not finished:  # a signal, an error: the partial report.json gets every finished episode
            try:
                journal.flush()
            except OSError:
                pass
        journal.close()
    wall = time.perf_counter() - t0
    meta = report_meta(cfg, records, wall, sweep, reward)
    try:
        paths = write_report(out, records, meta, chart_files=plan.sc.chart_files(), plots=plots)
    except OSError as exc:
        raise BenchError(f"cannot write the report in {out}: {exc.strerror or exc}"
                         f" (report.json or {journal.path.name} there has the episodes finished before the last one)") from None
    journal.close(remove=True)
    summary = summarize(records)
    table = format_summary_table(summary, records)
    if quiet:  # no progress bar and no table, but still the result line and where the report is
        print(table.rstrip().splitlines()[-1])
    else:
        print(table)
        if sweep:
            print(format_cell_table(summary.get("cells", [])))
        if traces:
            print(f"traces: {Path(out) / 'traces'}/episode-NNN.csv ({len(records)} files)")
    print(f"report: {paths.json} and {paths.html}")
    return exit_status(summary), summary
