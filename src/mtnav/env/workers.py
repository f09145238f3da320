"""``WorkerVectorEnv``: the training vector env split over worker processes, so environment stepping runs on
other cores than the policy (issue #12: a GPU policy is fed by CPU environments; one process steps about 28k
environments a second, short of what one GPU consumes).

Each worker owns a :class:`~mtnav.env.vector.VectorObjectNavEnv` of its contiguous share of the environments,
built by a picklable ``factory(num_envs)`` (workers are spawned: no state is inherited from the parent). All
workers step at once; each writes its observations into shared-memory buffers (the ResNet maps cell-major, as
the compact store gives them and the intuition thinking's one-matmul path reads them), and the parent returns a
copy of them (a trainer may keep a step's tensors for its backward while the next step is written; with
``copy=False`` it returns views of the buffers, valid until the next step, for a consumer that moves them to a
GPU at once). Rewards, flags and ``info`` come back through a pipe, ``info`` merged into the single env's layout
(per-env arrays, masks ``_key``, ``final_obs`` of the envs that ended). Worker ``k`` is seeded with
``SeedSequence([seed, k])``, so a run is reproducible for a given seed and worker count, but draws other
episodes than the single env.

Training mode only (evaluation runs its fixed episode lists in one process). ``training_episodes`` (the R_MA
schedule's clock) is the workers' sum when read, and spread over them when set, as distributed ranks share it.
"""

from __future__ import annotations

import multiprocessing as mp
import traceback
from collections.abc import Callable, Sequence
from multiprocessing import shared_memory
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from mtnav.contracts import RESNET_SHAPE

EnvFactory = Callable[[int], Any]  # num_envs -> a VectorObjectNavEnv (picklable: a module-level function/partial)


class WorkerError(RuntimeError):
    """A worker process failed; the message carries its traceback."""


def _cell_major(shape: tuple[int, ...]) -> bool:
    return tuple(shape) == RESNET_SHAPE


def _buffer_view(shm: shared_memory.SharedMemory, n: int, shape: tuple[int, ...], dtype: np.dtype) -> np.ndarray:
    if _cell_major(shape):
        c, h, w = shape
        return np.ndarray((n, h, w, c), dtype, shm.buf).transpose(0, 3, 1, 2)
    return np.ndarray((n, *shape), dtype, shm.buf)


def _worker(conn: Any, factory: EnvFactory, num_envs: int) -> None:
    """A worker's loop: build the env, hand over its observation space, then serve commands until ``close``."""
    shms: list[shared_memory.SharedMemory] = []
    try:
        env = factory(num_envs)
        conn.send(("ok", env.single_observation_space))
        names, offset, total = conn.recv()
        space = env.single_observation_space
        views = {}
        for key, name in names.items():
            shm = shared_memory.SharedMemory(name=name)
            shms.append(shm)
            sub = space[key]
            views[key] = _buffer_view(shm, total, sub.shape, sub.dtype)[offset:offset + num_envs]

        def write(obs: dict[str, np.ndarray]) -> None:
            for key, view in views.items():
                np.copyto(view, obs[key], casting="no")

        while True:
            cmd, arg = conn.recv()
            try:
                if cmd == "reset":
                    obs, info = env.reset(seed=arg[0], options=arg[1])
                    write(obs)
                    out: Any = info
                elif cmd == "step":
                    obs, reward, terminated, truncated, info = env.step(arg)
                    write(obs)
                    out = (reward, terminated, truncated, info)
                elif cmd == "get":
                    out = getattr(env, arg)
                elif cmd == "set":
                    setattr(env, arg[0], arg[1])
                    out = None
                elif cmd == "call":
                    out = getattr(env, arg[0])(*arg[1])
                elif cmd == "close":
                    env.close()
                    conn.send(("ok", None))
                    return
                else:
                    raise ValueError(f"unknown worker command {cmd!r}")
                conn.send(("ok", out))
            except Exception:  # the parent re-raises it with the traceback
                conn.send(("error", traceback.format_exc()))
    except Exception:
        try:
            conn.send(("error", traceback.format_exc()))
        except (BrokenPipeError, OSError):
            pass
    finally:
        for shm in shms:
            shm.close()


def _merge(parts: Sequence[dict[str, Any]], sizes: Sequence[int]) -> dict[str, Any]:
    """The workers' ``info`` dicts as one: per-env arrays concatenated (nested dicts too); a key some workers
    lack gets their rows filled (False, NaN, 0 or None by dtype) and stays masked off by its ``_key`` mask."""
    keys = list(dict.fromkeys(k for p in parts for k in p))
    out: dict[str, Any] = {}
    for key in keys:
        template = next(p[key] for p in parts if key in p)
        if isinstance(template, dict):
            out[key] = _merge([p.get(key, {}) for p in parts], sizes)
            continue
        template = np.asarray(template)
        out[key] = np.concatenate([np.asarray(p[key]) if key in p else _filler(template, n)
                                   for p, n in zip(parts, sizes)])
    return out


def _filler(template: np.ndarray, n: int) -> np.ndarray:
    shape = (n, *template.shape[1:])
    if template.dtype == object:
        return np.full(shape, None, dtype=object)
    if template.dtype == bool:
        return np.zeros(shape, bool)
    if np.issubdtype(template.dtype, np.floating):
        return np.full(shape, np.nan, template.dtype)
    return np.zeros(shape, template.dtype)


class WorkerVectorEnv(VectorEnv):
    """``num_envs`` training environments stepped by ``workers`` processes (``factory(n)`` builds each share)."""

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(self, factory: EnvFactory, num_envs: int, workers: int, copy: bool = True) -> None:
        if int(workers) < 1 or int(workers) > int(num_envs):
            raise ValueError(f"env workers must be in 1..num_envs ({num_envs}), got {workers}")
        self.num_envs = int(num_envs)
        self.copy = bool(copy)  # False: observations are views of the shared buffers, valid until the next step
        base, extra = divmod(self.num_envs, int(workers))
        self.sizes = [base + (k < extra) for k in range(int(workers))]
        self.offsets = np.concatenate([[0], np.cumsum(self.sizes)]).astype(int)
        ctx = mp.get_context("spawn")
        self._conns, self._procs, self._shms = [], [], []
        self._closed = False
        self._clock = 0  # what training_episodes was last set to (every worker's clock starts there)
        try:
            for n in self.sizes:
                parent, child = ctx.Pipe()
                proc = ctx.Process(target=_worker, args=(child, factory, n), daemon=True)
                proc.start()
                child.close()
                self._conns.append(parent)
                self._procs.append(proc)
            spaces = [self._receive(k) for k in range(len(self._conns))]
            self.single_observation_space = spaces[0]
            self.cells = "image_cells" in self.single_observation_space.spaces  # maps as cells (VectorObjectNavEnv)
            self._image_table: np.ndarray | None = None
            self._views: dict[str, np.ndarray] = {}
            names = {}
            for key, sub in self.single_observation_space.items():
                size = max(1, self.num_envs * int(np.prod(sub.shape)) * np.dtype(sub.dtype).itemsize)
                shm = shared_memory.SharedMemory(create=True, size=size)
                self._shms.append(shm)
                names[key] = shm.name
                self._views[key] = _buffer_view(shm, self.num_envs, sub.shape, sub.dtype)
            for k, conn in enumerate(self._conns):
                conn.send((names, int(self.offsets[k]), self.num_envs))
        except BaseException:
            self.close()
            raise
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.single_action_space = self._ask(0, "get", "single_action_space")
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = None

    # ------------------------------------------------------------------------------------------- plumbing
    def _receive(self, k: int) -> Any:
        try:
            status, value = self._conns[k].recv()
        except EOFError:
            raise WorkerError(f"env worker {k} died (exit code {self._procs[k].exitcode})") from None
        if status == "error":
            raise WorkerError(f"env worker {k} failed:\n{value}")
        return value

    def _ask(self, k: int, cmd: str, arg: Any = None) -> Any:
        self._conns[k].send((cmd, arg))
        return self._receive(k)

    def _all(self, cmd: str, args: Sequence[Any]) -> list[Any]:
        for conn, arg in zip(self._conns, args):
            conn.send((cmd, arg))
        return [self._receive(k) for k in range(len(self._conns))]

    def _each(self, cmd: str, arg: Any) -> list[Any]:
        """The same command to every worker."""
        return self._all(cmd, [arg] * len(self._conns))

    def _observation(self) -> dict[str, np.ndarray]:
        if not self.copy:  # a consumer that moves them off at once (to a GPU) skips a 100 KB-a-map copy
            return dict(self._views)
        return {k: v.copy(order="K") for k, v in self._views.items()}  # K: the maps stay cell-major

    @property
    def image_table(self) -> np.ndarray:
        """The cell table ``image_cells`` index (every worker's is the same: one bank of the same scenes)."""
        if not self.cells:
            raise AttributeError("image_table exists with cells only (these workers give dense 'image' maps)")
        if self._image_table is None:
            self._image_table = self._ask(0, "get", "image_table")
        return self._image_table

    # ---------------------------------------------------------------------------------------- gymnasium API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None and not isinstance(seed, (int, np.integer)):
            raise ValueError("WorkerVectorEnv.reset takes one integer seed (worker k draws from [seed, k]), "
                             f"got {seed!r}")
        seeds = [None if seed is None else int(np.random.SeedSequence([int(seed), k]).generate_state(1)[0])
                 for k in range(len(self._conns))]
        infos = self._all("reset", [(s, options) for s in seeds])
        return self._observation(), _merge(infos, self.sizes)

    def step(self, actions: Any):
        a = np.asarray(actions)
        if a.shape != (self.num_envs,):
            raise ValueError(f"actions must have shape ({self.num_envs},), got {a.shape}")
        parts = self._all("step", [a[self.offsets[k]:self.offsets[k + 1]] for k in range(len(self._conns))])
        reward = np.concatenate([p[0] for p in parts])
        terminated = np.concatenate([p[1] for p in parts])
        truncated = np.concatenate([p[2] for p in parts])
        info = _merge([p[3] for p in parts], self.sizes)
        return self._observation(), reward, terminated, truncated, info

    @property
    def training_episodes(self) -> int:
        """The clock last set plus the episodes every worker has started since."""
        counts = self._each("get", "training_episodes")
        return self._clock + int(sum(c - self._clock for c in counts))

    @training_episodes.setter
    def training_episodes(self, value: int) -> None:
        # every worker's clock starts from the global count (as each distributed rank's does): the R_MA schedule
        # reads it when an episode starts, so within a rollout it runs at most the other workers' starts behind
        self._each("set", ("training_episodes", int(value)))
        self._clock = int(value)

    def set_meta_ability_episodes(self, episodes: int | None) -> None:
        """Every worker's R_MA window (see :meth:`VectorObjectNavEnv.set_meta_ability_episodes`)."""
        self._each("call", ("set_meta_ability_episodes", (episodes,)))

    def current_image(self, cells: bool) -> np.ndarray:
        """The workers' ``current_image``, in env order."""
        return np.concatenate(self._each("call", ("current_image", (cells,))))

    # ------------------------------------------------------------------------------------------ checkpoints
    def state_dict(self) -> dict[str, Any]:
        """Each worker's env state, in worker order (resume with the same ``num_envs`` and worker count)."""
        return {"env_workers": list(self.sizes), "workers": self._each("call", ("state_dict", ()))}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if not isinstance(state, dict) or "workers" not in state:
            raise ValueError("vector env state: this env runs in worker processes (training option env_workers); "
                             "the state was saved by an env in one process")
        if list(state.get("env_workers", [])) != list(self.sizes):
            raise ValueError(f"vector env state was saved with env workers of {list(state.get('env_workers', []))} "
                             f"envs, this env has {list(self.sizes)}")
        self._all("call", [("load_state_dict", (s,)) for s in state["workers"]])

    def close_extras(self, **kwargs: Any) -> None:
        if self._closed:
            return
        self._closed = True
        for conn in self._conns:
            try:
                conn.send(("close", None))
                conn.recv()
            except (BrokenPipeError, EOFError, OSError):
                pass
        for proc in self._procs:
            proc.join(timeout=5)
            if proc.is_alive():
                proc.terminate()
        for shm in self._shms:
            shm.close()
            shm.unlink()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass
