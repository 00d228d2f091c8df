"""Monte Carlo over sensor errors, on local processes or on a Ray cluster.

The manoeuvres do not depend on the sensors, so the vehicle is simulated once
(local processes are forked after it and share it) or once per Ray actor, and
its truth is reused for every run; run ``i`` draws its sensor errors from the generators of run index
``i`` (:func:`alignlab.envs.run.runner.rng_for`), so the statistics do not depend on
the backend, the number of workers or the order the runs finish in.  With
``vary_disturbances`` each run also draws its own vehicle disturbances (engine
idle phase, ...): one physics run per draw (:func:`~alignlab.envs.run.runner.simulate_truth`
with ``run_index = i``).

Physics guard (README "Physics guard"): a draw whose truth leaves its vehicle's envelope
(:class:`~alignlab.models.errors.PhysicsGuardError`: capsized, flipped, airborne, crashed...)
is not scored; ``monte_carlo.guard_tripped`` lists it (``run``, ``t_s``, ``cause``, ``message``)
and the statistics are over the other draws.  When every draw trips (with the truth reused
they share one truth) the error is raised.

Ray is an optional extra (``pip install "alignlab[ray]"``): ``backend="ray"``
connects to ``address`` (or ``RAY_ADDRESS``), or starts a local Ray instance
when neither is given; a Ray session already initialised by the caller is used
as it is and left running.
"""

from __future__ import annotations

import os
import socket
import threading
from collections.abc import Callable

from alignlab.envs.run.runner import Run, TruthSource, cached_truth
from alignlab.envs.run.score import check_expectations, stats
from alignlab.envs.scenario.schema import Scenario, validate_scenario
from alignlab.models.errors import ConfigError, PhysicsGuardError

BACKENDS = ("local", "ray")
RAY_INSTALL = 'pip install "alignlab[ray]"'
#: seconds allowed to reach a Ray cluster (TCP check, then ray.init)
RAY_CONNECT_TIMEOUT_S = 60.0


class McWorker:
    """Runs of one scenario in one worker: the truth is simulated on first use and
    reused (unless ``vary_disturbances``).  A plain class: a local process holds one,
    on Ray it is an actor."""

    def __init__(self, raw: dict | None, source: str, vary_disturbances: bool = False,
                 sc: Scenario | None = None) -> None:
        self.sc = sc if sc is not None else validate_scenario(raw, source=source)
        self.vary = bool(vary_disturbances)
        self.truth: TruthSource | None = None
        self.truth_error: PhysicsGuardError | None = None

    def draw(self, i: int, recorder=None) -> Run:
        """The :class:`~alignlab.envs.run.runner.Run` of draw ``i`` (not yet stepped), as the
        Monte Carlo runs it: sensor errors of run index ``i`` on the truth of run index 0 (reused),
        or with ``vary_disturbances`` on its own truth of run index ``i``."""
        if self.vary:
            return Run(self.sc, i, recorder=recorder)
        if self.truth is None:
            if self.truth_error is not None:            # the shared truth tripped the guard: every draw does
                raise self.truth_error
            try:
                self.truth = cached_truth(self.sc)
            except PhysicsGuardError as e:
                self.truth_error = e
                raise
        src = TruthSource(self.truth.initial, self.truth.chunks, self.truth.vehicle)
        return Run(self.sc, i, truth=src, recorder=recorder)

    def run(self, i: int) -> tuple[int, dict]:
        """Draw ``i`` run to its end: ``(i, result)``, or ``(i, {"guard": {...}})`` when its truth tripped
        the physics guard (:func:`guard_record`)."""
        try:
            return i, self.draw(i).run()
        except PhysicsGuardError as e:
            return i, {"guard": guard_record(i, e)}


def guard_record(i: int, e: PhysicsGuardError) -> dict:
    """The ``monte_carlo.guard_tripped`` entry of draw ``i`` that tripped the physics guard."""
    return {"run": i, "t_s": e.t_s, "cause": e.cause, "message": str(e), "_error": e}


_worker: dict = {}


def _init_worker(raw: dict, source: str, vary: bool = False) -> None:
    _worker["w"] = McWorker(raw, source, vary)


def _worker_run(i: int) -> tuple[int, dict]:
    return _worker["w"].run(i)


def draw_run(sc: Scenario, run_index: int, vary_disturbances: bool = False, recorder=None) -> Run:
    """Draw ``run_index`` of a Monte Carlo of ``sc``, alone (``alignlab run --run K``).

    Parameters
    ----------
    sc : the validated scenario
    run_index : the draw, >= 0 (``--runs N`` runs draws 0 .. N-1)
    vary_disturbances : as :func:`run_monte_carlo` (the vehicle disturbances drawn per run too)
    recorder : an MCAP recorder for the draw, or None

    Returns
    -------
    The :class:`~alignlab.envs.run.runner.Run`, not yet stepped; its result equals draw
    ``run_index`` of :func:`run_monte_carlo` bit for bit (the same truth, generators and code path).
    """
    if run_index < 0:
        raise ConfigError(f"--run must be >= 0, got {run_index}", key="--run")
    return McWorker(None, sc.source, vary_disturbances, sc=sc).draw(run_index, recorder=recorder)


def failed_draws(sc: Scenario, finals: list[dict]) -> list[dict]:
    """The draws of a Monte Carlo that failed ``[expect]`` or are invalid (``final.valid`` false).

    Parameters
    ----------
    sc : the scenario; finals : the ``final`` of each draw, in run-index order

    Returns
    -------
    ``[{"run": index, "failures": [sentence, ...]}, ...]`` in index order (empty: every draw passed);
    reproduce one with ``alignlab run SCENARIO --run INDEX``.
    """
    out = []
    for i, f in enumerate(finals):
        fails = check_expectations(sc, f)
        if f.get("valid") is False:
            fails = ["invalid: " + ("; ".join(map(str, f.get("warnings") or ())) or "final.valid is false"), *fails]
        if fails:
            out.append({"run": i, "failures": fails})
    return out


# --------------------------------------------------------------------------- Ray


def import_ray():
    """The ``ray`` module, or ConfigError naming the install command (exit status 2)."""
    try:
        import ray
    except ImportError:
        raise ConfigError(f"--backend ray: Ray is not installed; install it with: {RAY_INSTALL}",
                          key="--backend") from None
    return ray


def _host_port(address: str) -> tuple[str, int] | None:
    a = address.split("://", 1)[-1]
    host, sep, port = a.rpartition(":")
    if not sep or not port.isdigit():
        return None
    return host or "127.0.0.1", int(port)


def ray_session(address: str | None = None, timeout_s: float = RAY_CONNECT_TIMEOUT_S) -> bool:
    """Make sure Ray is initialised; True if this call started it (the caller shuts it down).

    ``address``: ``host:port`` of a running cluster (``ray start --head``), ``ray://host:port``
    (Ray client), ``auto``, or None for ``RAY_ADDRESS`` or else a new local instance.
    Raises ConfigError, within about ``timeout_s``, when the cluster cannot be reached.
    """
    ray = import_ray()
    if ray.is_initialized():
        return False
    address = address or os.environ.get("RAY_ADDRESS") or None
    hp = _host_port(address) if address else None
    if address and address not in ("auto", "local") and hp is None:
        raise ConfigError(f"--address {address!r}: expected host:port, ray://host:port or auto", key="--address")
    if hp is not None:
        try:
            socket.create_connection(hp, timeout=min(10.0, timeout_s)).close()
        except OSError as e:
            raise ConfigError(f"--address {address}: cannot reach a Ray cluster there ({e}); start one with "
                              "`ray start --head` or fix --address / RAY_ADDRESS", key="--address") from None
    box: dict = {}

    def init() -> None:
        try:
            kw = dict(include_dashboard=False) if address is None else {}
            ray.init(address=address, logging_level="WARNING", log_to_driver=False, **kw)
            box["ok"] = True
        except BaseException as e:  # reported below, in the caller's thread
            box["error"] = e

    if address is None:
        init()  # a new local instance: in the main thread (Ray installs its signal handlers there)
    else:
        th = threading.Thread(target=init, daemon=True)
        th.start()
        th.join(timeout_s)
    if address is not None and th.is_alive():
        raise ConfigError(f"--address {address}: no answer from the Ray cluster within {timeout_s:g} s",
                          key="--address")
    if "error" in box:
        raise ConfigError(f"--address {address or '(local)'}: Ray failed to start or connect: "
                          f"{str(box['error']).splitlines()[0] if str(box['error']) else type(box['error']).__name__}",
                          key="--address")
    return True


def _ray_cpus(ray) -> int:
    return max(1, int(ray.cluster_resources().get("CPU", 1)))


def _mc_ray(sc: Scenario, runs: int, jobs: int, vary: bool, address: str | None,
            progress: Callable[[int], None] | None) -> dict[int, dict]:
    ray = import_ray()
    started = ray_session(address)
    try:
        actor_cls = ray.remote(num_cpus=1)(McWorker)
        n = max(1, min(runs, jobs if jobs > 1 else _ray_cpus(ray)))
        actors = [actor_cls.remote(sc.raw, sc.source, vary) for _ in range(n)]
        pending = [actors[i % n].run.remote(i) for i in range(runs)]
        results: dict[int, dict] = {}
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                i, r = ray.get(ref)
                results[i] = r
                if progress:
                    progress(1)
        for a in actors:
            ray.kill(a)
        return results
    finally:
        if started:
            ray.shutdown()


def run_monte_carlo(sc: Scenario, runs: int, jobs: int = 1,
                    progress: Callable[[int], None] | None = None, backend: str = "local",
                    address: str | None = None, vary_disturbances: bool = False) -> dict:
    """``runs`` runs of a scenario; the first is returned in full, with ``runs`` and ``stats`` added.

    Parameters
    ----------
    sc : the validated scenario; runs : number of runs (run indices 0 .. runs-1)
    jobs : local worker processes, or Ray actors (default on Ray: the cluster's CPUs)
    progress : called with 1 after each run
    backend : ``"local"`` or ``"ray"``; address : Ray cluster address (else ``RAY_ADDRESS``)
    vary_disturbances : also draw the vehicle disturbances per run (one physics run per run)
    """
    if backend not in BACKENDS:
        raise ConfigError(f"--backend must be one of {', '.join(BACKENDS)}, got {backend!r}", key="--backend")
    if runs < 1:
        raise ConfigError(f"--runs must be >= 1, got {runs}", key="--runs")
    results: dict[int, dict] = {}
    if backend == "ray":
        results = _mc_ray(sc, runs, jobs, vary_disturbances, address, progress)
    elif jobs <= 1 or runs <= 1:
        w = McWorker(None, sc.source, vary_disturbances, sc=sc)
        for i in range(runs):
            results[i] = w.run(i)[1]
            if progress:
                progress(1)
    else:
        # here, not at module level: ~10-20 ms of the start-up of every single run (python -X importtime)
        import concurrent.futures as cf
        import multiprocessing as mp

        if "fork" in mp.get_all_start_methods():
            # forked workers start at once with this process's modules and compiled kernels; without
            # vary_disturbances the truth is simulated once here and shared (copy-on-write)
            w = McWorker(None, sc.source, vary_disturbances, sc=sc)
            if not vary_disturbances:
                w.truth = cached_truth(sc)
            _worker["w"] = w
            ctx, init, initargs = mp.get_context("fork"), None, ()
        else:
            ctx, init, initargs = mp.get_context("spawn"), _init_worker, (sc.raw, sc.source, vary_disturbances)
        with cf.ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=init, initargs=initargs) as ex:
            futs = [ex.submit(_worker_run, i) for i in range(runs)]
            for fut in cf.as_completed(futs):
                i, r = fut.result()
                results[i] = r
                if progress:
                    progress(1)
    tripped = [results[i]["guard"] for i in range(runs) if "guard" in results[i]]
    clean = [i for i in range(runs) if "guard" not in results[i]]
    if not clean:                                   # every draw tripped: nothing to score
        raise tripped[0]["_error"]
    first = dict(results[clean[0]])
    finals = [results[i]["final"] for i in clean]
    first["runs"] = finals
    first["stats"] = stats(finals)
    failed = failed_draws(sc, finals)
    for d in failed:                                # indices of the scored draws -> run indices
        d["run"] = clean[d["run"]]
    first["monte_carlo"] = {"backend": backend, "truth_reuse": not vary_disturbances, "runs": runs,
                            "failed_draws": failed,
                            "guard_tripped": [{k: v for k, v in g.items() if k != "_error"} for g in tripped],
                            "guard_tripped_count": len(tripped)}
    return first
