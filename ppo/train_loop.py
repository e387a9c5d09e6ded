"""The host loop around ``Trainer``: chunks of jitted iterations, progress bar, logs, evaluation, checkpoints, resume.

Impure by design (files, timing, progress bar); everything numeric happens in ``ppo.step`` / ``ppo.trainer``. One
host call runs ``n <= iters_per_call`` iterations, cut so that evaluations, checkpoints and ``stop_after_steps`` fall
on call boundaries; one executable of capacity ``iters_per_call`` serves every ``n`` (``Trainer.compile``), compiled
beside the init and the in-training evaluation's program, each in a thread of its own. Checkpoints are written every
``checkpoint_every`` iterations and always at the end (or at the ``stop_after_steps`` stop), so a resumed run
continues from exactly the saved state.

Several seeds (``num_seeds`` = K > 1, trained vmapped in one program): one checkpoint holds the stacked state of all
seeds (resume is exact for all of them; ``experiments.evaluate seed_index=i`` takes one out), and each seed gets its own
logs under ``run_dir/seed_<i>/`` (metrics.csv, tensorboard, learning_curve.png), its rows counting its own env steps.
"""

from __future__ import annotations

import concurrent.futures
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import jax
import numpy as np
from tqdm import tqdm

from envs.wrappers import carry_clock, episode_clock, episode_steps
from ppo import checkpoint as ckpt_lib
from ppo import evaluation
from ppo import policy as policy_lib
from ppo.config import RunOptions  # re-exported: run_training's options
from ppo.logger import MetricsLogger, seed_dir, summarize_chunk, summarize_eval
from ppo.trainer import Trainer

FRESH_ENV_SEED_STRIDE = 7919  # fresh episodes on resume without an env state: seed + this * iteration


def _next_multiple(i: int, period: int) -> int:
    return (i // period + 1) * period if period > 0 else sys.maxsize


class _StopOnSignal:
    """The first SIGINT (Ctrl-C, ``timeout -s INT``) or SIGTERM (``kill``, a batch scheduler) asks the loop to stop at
    the end of the chunk in flight, which then writes its checkpoint and logs as at a normal end (``signum`` says
    which came, for the exit code 128 + signum); a second one interrupts at once (KeyboardInterrupt)."""

    SIGNALS = ("SIGINT", "SIGTERM")

    def __init__(self, log: Callable[[str], None]):
        self.signum = 0
        self._previous: dict[int, Any] = {}
        if threading.current_thread() is threading.main_thread():
            for name in self.SIGNALS:
                sig = getattr(signal, name)
                self._previous[sig] = signal.signal(sig, self._handle)
        self._log = log

    @property
    def requested(self) -> bool:
        return self.signum != 0

    def _handle(self, signum, frame):
        if self.requested:
            self.restore()
            raise KeyboardInterrupt
        self.signum = signum
        self._log(
            f"{signal.Signals(signum).name}: stopping after this chunk (checkpoint and logs are written); "
            "again to abort"
        )

    def restore(self) -> None:
        for sig, previous in self._previous.items():
            signal.signal(sig, previous if previous is not None else signal.SIG_DFL)
        self._previous = {}


class _Watchdog:
    """Turns a chunk that never returns into a one-line error and exit code 3 (the intermittent XLA:CPU hang at a
    result's first host read, docs/benchmarks.md): once ``WARMUP`` chunks have run, a chunk that takes ``FACTOR``
    times the median seconds per iteration so far (at least ``FLOOR_S``) ends the process; the checkpoints written
    before are kept, so ``resume`` continues from the last one."""

    FACTOR, FLOOR_S, WARMUP = 20.0, 60.0, 3
    STARTUP_S = 900.0  # the first read of a fresh or restored state (no median to compare with yet)

    def __init__(self, log: Callable[[str], None]):
        self._log = log
        self._per_iter: list[float] = []
        self._timer: threading.Timer | None = None

    def arm(self, iteration: int, num_iterations: int) -> None:
        if len(self._per_iter) < self.WARMUP:
            return
        median = float(np.median(self._per_iter))
        limit = max(self.FACTOR * median * num_iterations, self.FLOOR_S)
        self._start(
            limit,
            f"the chunk after iteration {iteration} has not returned in {limit:.0f} s "
            f"({self.FACTOR:g}x the median {median:.2f} s per iteration)",
        )

    def arm_fixed(self, limit: float, what: str) -> None:
        self._start(limit, f"{what} has not returned in {limit:.0f} s")

    def _start(self, limit: float, message: str) -> None:
        def fire():
            self._log(
                f"error: {message}: a hung XLA execution (docs/benchmarks.md, known problems); resume from "
                "the last checkpoint"
            )
            os._exit(3)

        self._timer = threading.Timer(limit, fire)
        self._timer.daemon = True
        self._timer.start()

    def disarm(self, seconds_per_iteration: float | None) -> None:
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None
        if seconds_per_iteration is not None:
            self._per_iter.append(seconds_per_iteration)


def clock_keys(trainer: Trainer) -> tuple[str, ...]:
    """The training env's episode clocks (``envs.wrappers``: read through the wrappers' interface)."""
    return tuple(getattr(trainer.env, "clock_keys", ()))


def _fresh_episodes(trainer: Trainer, checkpointer: ckpt_lib.Checkpointer, seed: int, step: int, log) -> Any:
    """A resume's env state where the checkpoint holds none: fresh episodes from a seed of their own, carrying the
    saved episode clocks (ages, totals, push phases) where the step has them, so the population goes on at the
    spread of ages it had (no reset wave: every episode starting, then being pushed and truncated, at once)."""
    fresh_seed = seed + FRESH_ENV_SEED_STRIDE * step
    env_state = trainer.init(fresh_seed)[1]
    keys = clock_keys(trainer)
    clock = checkpointer.restore_clock(step, episode_clock(trainer.abstract_state()[1], keys)) if keys else None
    if clock is None:
        ages = "at random ages" if trainer.config.random_initial_age else "every one at age 0"
        log(f"the checkpoint holds no env state: fresh episodes (seed {fresh_seed}), {ages}")
        return env_state
    log(f"the checkpoint holds no env state: fresh episodes (seed {fresh_seed}) at the saved ages and push phases")
    return carry_clock(env_state, clock)


def eval_inputs(trainer: Trainer) -> tuple[Any, Any, jax.ShapeDtypeStruct]:
    """Abstract inputs of the in-training evaluation (``evaluation.make_evaluator``): one seed's policy parameters
    and normaliser, on one device, unsharded (as the loop passes them, read to the host), and a key."""
    state = trainer.abstract_state()[0]
    skip = 0 if trainer.num_seeds == 1 else 1  # one seed's part of a [K, ...] state
    plain = lambda x: jax.ShapeDtypeStruct(x.shape[skip:], x.dtype)
    params, normalizer = jax.tree.map(plain, (state.params.policy, state.normalizer))
    key = jax.random.PRNGKey(0)  # (its shape and dtype follow the PRNG implementation)
    return params, normalizer, jax.ShapeDtypeStruct(key.shape, key.dtype)


def compile_evaluator(evaluator: Callable, trainer: Trainer) -> Callable:
    """``evaluator`` (jitted) compiled ahead of time for ``eval_inputs``: called as the jitted function is."""
    return evaluator.lower(*eval_inputs(trainer)).compile()  # pyright: ignore[reportFunctionMemberAccess]


def run_training(
    trainer: Trainer, options: RunOptions, meta: dict[str, Any], log: Callable[[str], None] = print
) -> dict[str, Any]:
    """Trains (or resumes) to ``total_steps``; returns the last logged row plus ``final_iteration`` and ``compile_s``
    (seconds from the start of the compiles to the training step's executable ready: the "compiled in" line).
    Every checkpoint's ``meta`` is ``meta`` plus the networks' spec (``ppo.policy``: a policy loads from its files)."""
    config = trainer.config
    meta = {**meta, "network": policy_lib.network_spec(trainer)}
    is_main = jax.process_index() == 0
    dt = getattr(trainer.raw_env, "dt", None)
    dt = float(dt) if dt is not None else None
    run_dir = Path(options.run_dir)
    # a resume restores into this trainer, so a step of an older format that must be read on its env (the network
    # spec of version 0) is read on this trainer's env
    checkpointer = ckpt_lib.Checkpointer(
        run_dir / "checkpoints", options.keep_checkpoints, make_env=lambda scenario, env_options: trainer.raw_env
    )

    evaluator = None
    if options.eval_every > 0:
        cap = episode_steps(trainer.raw_env, config.episode_length)  # env steps
        if options.eval_seconds > 0:
            if dt is None:
                raise ValueError("eval_seconds > 0 needs an env with a dt; allowed: eval_seconds=0")
            cap = max(1, int(round(options.eval_seconds / dt)))
        evaluator = evaluation.make_evaluator(
            trainer.raw_env, trainer.networks, cap, options.eval_envs, config.obs_clip
        )
    t_compile = time.perf_counter()
    jobs: dict[str, concurrent.futures.Future] = {}
    total_iters = config.num_iterations

    def stop_at(start: int) -> int:
        if options.stop_after_steps <= 0:
            return total_iters
        return min(total_iters, max(start, math.ceil(options.stop_after_steps / config.steps_per_iteration)))

    def compile_ahead(start: int, stop: int) -> None:
        # The training chunk and the evaluation (if one falls in (start, stop]) compile in threads of their own,
        # beside this thread's init (its compile and run): XLA's compile of one program keeps about one core busy
        # (its HLO passes run one after the other), so on a 2-core CPU the three compiles take about the wall time of
        # two. The same programs, compiled for the abstract state (``Trainer.abstract_state``), so the same
        # executables as compiled one by one. (The threads see ``jax.config.update``'s settings, not a context
        # manager's of this thread.)
        nonlocal t_compile
        if start >= stop:
            return  # nothing to train (a finished run resumed): nothing to compile
        evaluates = evaluator is not None and (_next_multiple(start, options.eval_every) <= stop or stop == total_iters)
        log(
            f"compiling {'the init, ' if not options.resume else ''}the training step ({options.iters_per_call} "
            f"iterations per call){' and the evaluation' if evaluates else ''} at once: 1.5-2.5 min for a robot "
            "scenario on a 2-core CPU the first time, seconds once cached (compilation_cache)"
        )
        t_compile = time.perf_counter()
        threads = concurrent.futures.ThreadPoolExecutor(2, thread_name_prefix="compile")
        jobs["chunk"] = threads.submit(trainer.compile, options.iters_per_call, *trainer.abstract_state())
        if evaluates and evaluator is not None:
            jobs["eval"] = threads.submit(compile_evaluator, evaluator, trainer)
        threads.shutdown(wait=False)

    if options.resume:  # the checkpoint first (a missing one fails at once), then the compiles if there is work
        state, env_state, saved_meta = checkpointer.restore_latest_good(*trainer.abstract_state(), warn=log)
        log(f"resumed from iteration {saved_meta.get('iteration')} ({saved_meta.get('env_steps')} env steps)")
        if env_state is None:  # a portable archive without the env state: fresh episodes, from a seed of their own
            env_state = _fresh_episodes(trainer, checkpointer, options.seed, int(saved_meta.get("iteration", 0)), log)
    else:
        compile_ahead(0, stop_at(0))
        state, env_state = trainer.init(options.seed)
    num_seeds = trainer.num_seeds
    watchdog = _Watchdog(log)
    watchdog.arm_fixed(_Watchdog.STARTUP_S, "the first read of the initial state")  # the read most exposed to the hang
    start_iter = int(np.asarray(jax.device_get(state.iteration)).reshape(-1)[0])
    watchdog.disarm(None)
    stop_iter = stop_at(start_iter)
    if options.resume:
        compile_ahead(start_iter, stop_iter)

    log_dirs = [run_dir] if num_seeds == 1 else [seed_dir(run_dir, i) for i in range(num_seeds)]
    resume_at = (start_iter, start_iter * config.steps_per_iteration) if options.resume else (None, None)
    loggers = [MetricsLogger(d, is_main, *resume_at) for d in log_dirs]

    def save(iteration: int) -> None:
        info = {**meta, "iteration": iteration, "env_steps": iteration * config.steps_per_iteration}
        if not checkpointer.save(iteration, state, env_state, info, episode_clock(env_state, clock_keys(trainer))):
            log(f"WARNING: state at iteration {iteration} holds non-finite values; checkpoint NOT written")

    it = start_iter
    row: dict[str, Any] = {}
    compile_s = 0.0
    t_start = time.perf_counter()
    last_saved = start_iter if options.resume else -1
    stop = _StopOnSignal(log)  # a signal during the compile: the checkpoint below, no chunk
    bar = None
    try:
        if "chunk" in jobs:
            jobs["chunk"].result()
            compile_s = time.perf_counter() - t_compile  # what the user waits for: until the chunk is ready
            log(f"compiled in {compile_s:.0f} s; training")
        if is_main and options.progress:
            bar = tqdm(
                total=total_iters * config.steps_per_iteration,
                initial=start_iter * config.steps_per_iteration,
                unit="step",
                unit_scale=True,
                dynamic_ncols=True,
                file=sys.stderr,
                smoothing=0.1,
            )
        while it < stop_iter and not stop.requested:
            n = min(
                options.iters_per_call,
                stop_iter - it,
                _next_multiple(it, options.eval_every) - it,
                _next_multiple(it, options.checkpoint_every) - it,
            )
            t0 = time.perf_counter()
            watchdog.arm(it, n)
            state, env_state, metrics = trainer.train(state, env_state, n)
            metrics = jax.device_get(metrics)  # the only host sync of the chunk
            wall = time.perf_counter() - t0
            watchdog.disarm(wall / n)
            it += n
            nan_totals = np.asarray(jax.device_get(state.nan_skips)).reshape(-1)
            rows = []
            for i, logger in enumerate(loggers):
                seed_metrics = metrics if num_seeds == 1 else {k: v[:, i] for k, v in metrics.items()}
                row = summarize_chunk(seed_metrics, wall, n * config.steps_per_iteration, dt)
                row["nan_skips_total"] = int(nan_totals[i])
                row["wall_time_s"] = time.perf_counter() - t_start
                if evaluator is not None and (it % options.eval_every == 0 or it == total_iters):
                    if "eval" in jobs:  # compiled beside the first chunks
                        evaluator = jobs.pop("eval").result()
                    seed_state = trainer.seed_slice(state, i)
                    result = evaluation.evaluate_episodes(
                        evaluator,
                        jax.device_get(seed_state.params.policy),
                        jax.device_get(seed_state.normalizer),
                        options.eval_envs,
                        options.eval_envs,
                        seed=it,
                    )
                    row.update(summarize_eval(result, dt))
                logger.write(row)
                rows.append(row)
            row = rows[0]
            if bar is not None:
                bar.update(n * config.steps_per_iteration)
                post: dict[str, Any] = {"sps": f"{row['steps_per_s']:.3g}"}
                if "episode_duration_s" in row:
                    post["dur_s"] = f"{row['episode_duration_s']:.2f}"
                elif "episode_length" in row:
                    post["len"] = f"{row['episode_length']:.1f}"
                if "pushes_per_episode" in row:
                    post["push/ep"] = f"{row['pushes_per_episode']:.2f}"
                post["ev"] = f"{row['explained_variance']:.2f}"
                skips = sum(r["nan_skips"] for r in rows)
                if skips:
                    post["nan_skips"] = skips
                bar.set_postfix(post)
            if options.checkpoint_every > 0 and it % options.checkpoint_every == 0:
                save(it)
                last_saved = it
                for logger in loggers:
                    logger.plot()
    finally:
        stop.restore()
        watchdog.disarm(None)
    # Nothing may still be running when the process exits: XLA:CPU destroying its client under a running batched
    # Cholesky (the fresh episodes' reset of a resume that trains nothing) deadlocks (docs/benchmarks.md, "Known
    # problems")
    jax.block_until_ready((state, env_state))
    if last_saved != it:
        save(it)
    for logger in loggers:
        logger.plot()
        logger.close()
    if bar is not None:
        bar.close()
    checkpointer.close()
    # a resume with nothing to train (stop_after_steps or total_steps reached) logs no row: its steps are the run's
    last = row or {"env_steps": it * config.steps_per_iteration}
    return {**last, "final_iteration": it, "compile_s": compile_s, "state": state, "signal": stop.signum}
