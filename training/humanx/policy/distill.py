"""The policy network imitates the balance teacher (teacher.py) with DAgger, before PPO.

PPO from the PD tracker (a zero residual) has to discover balance on its own,
and on a 2-core budget of a few million samples it did not (docs/policy). The
teacher balances without any external force but needs privileged state
(contacts, Jacobians); the network sees only the observation. DAgger: every
round the envs run a mix of teacher and student (the teacher's share `beta`
falls to 0 over `beta_rounds`), every visited state is labelled with the
teacher's action, and the student is fitted (MSE) to everything gathered so far
(a bounded buffer, oldest dropped). The student is the rsl-rl actor itself, so
PPO continues from it and export.py exports it unchanged.

Labelling is the cost (the look-ahead teacher's roll-outs: ~34x the balance
teacher's), so `workers` processes can each run a share of the envs with their
own teacher; the fit stays in this process. After a round (at most every
`save_every_s`) the student, its optimiser and the buffer are written to
`state_path`, from which an interrupted distillation continues (its envs start
new episodes).
"""

from __future__ import annotations

import copy
import multiprocessing as mp
import os
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict
from tqdm import tqdm

from ..data.clip import DataError
from .env import TrackingEnv
from .lookahead import LookaheadConfig, LookaheadTeacher
from .ppo import Trainer, zero_mean_output
from .teacher import BalanceTeacher, TeacherGains


@dataclass
class DistillConfig:
    rounds: int = 30
    steps_per_round: int = 64  # control steps of every env per round
    beta_rounds: int = 10  # the teacher's share of the control falls from 1 to 0 over these rounds
    buffer: int = 300_000  # (obs, teacher action) pairs kept
    epochs: int = 2  # passes over the buffer per round
    batch: int = 1024
    learning_rate: float = 5e-4
    action_noise: float = 0.05  # std added to the executed action (more varied states to label)
    teacher: dict | None = None  # TeacherGains fields
    lookahead: dict | None = None  # LookaheadConfig fields: label with the look-ahead teacher (lookahead.py) instead
    workers: int = 0  # processes that run and label the envs, num_envs / workers each (0: this process does)
    # seconds between saves of the distillation's state: writing the buffer (~0.5 GB at 200k labels) after every
    # 10-s round of the balance teacher would add a tenth to the run
    save_every_s: float = 60.0
    # After the last round, a fresh student fitted to the whole buffer (epochs; 0: keep the round-by-round one).
    # The rounds' student is fitted 2 epochs a round at one rate, so the first rounds' labels weigh most: after 40
    # rounds of look-ahead labels it tracked 72.2 % of the test clips, a fresh one fitted to the same buffer 77.0 %.
    refit_epochs: int = 0
    refit_learning_rate: float = 1e-3  # the peak of a one-cycle schedule
    refit_holdout: float = 0.05  # share of the buffer held out of the refit to report its loss on unseen labels


class Labeller:
    """Runs envs under a mix of teacher and student for one round; returns the states and the teacher's labels."""

    def __init__(self, env: TrackingEnv, cfg: DistillConfig, tau_ref: np.ndarray | None = None) -> None:
        self.env, self.cfg = env, cfg
        gains = TeacherGains(**(cfg.teacher or {}))
        if cfg.lookahead is None:
            self.teacher = BalanceTeacher(env, gains, tau_ref)
        else:
            self.teacher = LookaheadTeacher(env, gains, LookaheadConfig(**cfg.lookahead), tau_ref)

    @property
    def tau_ref(self) -> np.ndarray | None:
        t = self.teacher
        return (t.teacher if isinstance(t, LookaheadTeacher) else t).tau_ref

    def run(self, actor: torch.nn.Module, beta: float, rng: np.random.Generator) -> tuple:
        env, n = self.env, self.env.cfg.num_envs
        obs, ended, fell = env.observe(), 0, 0
        new_obs, new_act = [], []
        for _ in range(self.cfg.steps_per_round):
            label = self.teacher.actions()
            with torch.no_grad():
                student = actor(TensorDict({"policy": torch.from_numpy(obs)}, batch_size=[n])).numpy()
            use_teacher = rng.random(n) < beta
            act = np.where(use_teacher[:, None], label, student) + rng.normal(0, self.cfg.action_noise, label.shape)
            new_obs.append(obs), new_act.append(label.astype(np.float32))
            obs, _, term, timeout, _ = env.step(act)
            env.drain_transitions()
            ended, fell = ended + int((term | timeout).sum()), fell + int(term.sum())
        return np.concatenate(new_obs), np.concatenate(new_act), ended, fell


def _serve(conn, labeller: Labeller, actor: torch.nn.Module) -> None:
    """A worker process: one round per request (the student's weights, beta, the rng seed), until None."""
    torch.set_num_threads(1)
    while (msg := conn.recv()) is not None:
        weights, beta, seed = msg
        actor.load_state_dict(weights)
        conn.send(labeller.run(actor, beta, np.random.default_rng(seed)))


class _Pool:
    """`workers` forked processes, each with its own env of num_envs / workers (the reference set is shared
    copy-on-write by the fork) and its own teacher."""

    def __init__(self, env: TrackingEnv, cfg: DistillConfig, actor: torch.nn.Module, tau_ref: np.ndarray | None) -> None:
        n, w = env.cfg.num_envs, cfg.workers
        if n % w:
            raise DataError(f"distill.workers {w} does not divide num_envs {n}")
        ctx = mp.get_context("fork")
        self.conns, self.procs = [], []
        for i in range(w):
            sub = TrackingEnv(env.spec, env.refs, replace(env.cfg, num_envs=n // w, seed=env.cfg.seed * 1000 + i + 1),
                              model=env.model)
            parent, child = ctx.Pipe()
            p = ctx.Process(target=_serve, args=(child, Labeller(sub, cfg, tau_ref), actor), daemon=True)
            p.start()
            child.close()
            self.conns.append(parent), self.procs.append(p)

    def _call(self, i: int, f, *args):
        """f(*args) on worker i's end of its pipe; a dead worker is a DataError that names it."""
        try:
            return f(*args)
        except (EOFError, BrokenPipeError, ConnectionResetError):
            self.procs[i].join(1)
            raise DataError(f"distillation worker {i} died (exit code {self.procs[i].exitcode})") from None

    def run(self, actor: torch.nn.Module, beta: float, seed: list[int]) -> tuple:
        weights = actor.state_dict()
        for i, c in enumerate(self.conns):  # all workers start before any is waited for
            self._call(i, c.send, (weights, beta, seed + [i]))
        parts = [self._call(i, c.recv) for i, c in enumerate(self.conns)]
        return (np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts]),
                sum(p[2] for p in parts), sum(p[3] for p in parts))

    def close(self) -> None:
        for c, p in zip(self.conns, self.procs):
            try:
                c.send(None)
            except (BrokenPipeError, OSError):
                pass
            p.join(5)
            if p.is_alive():
                p.terminate()


def _mean_params(actor: torch.nn.Module) -> list[torch.nn.Parameter]:
    """The parameters of the actor's mean network, not its action std: what imitation fits."""
    return [p for n, p in actor.named_parameters() if "distribution" not in n]


def _mse(actor: torch.nn.Module, obs: np.ndarray, act: np.ndarray, idx: np.ndarray) -> torch.Tensor:
    """Mean squared error of the actor's mean action to the labels act, on the rows idx of obs."""
    x = TensorDict({"policy": torch.from_numpy(obs[idx])}, batch_size=[len(idx)])
    return torch.mean((actor(x) - torch.from_numpy(act[idx])) ** 2)


def chronological(ring: np.ndarray, head: int, keep: int) -> np.ndarray:
    """A saved ring buffer's rows oldest first (the ring starts at `head`), the newest `keep` of them: a run resumed
    with more rounds (a bigger buffer) or a smaller `buffer` keeps its newest labels."""
    return np.roll(ring, -head, axis=0)[-keep:]


def refit(actor: torch.nn.Module, obs: np.ndarray, act: np.ndarray, cfg: DistillConfig, seed: int,
          progress: bool = True) -> list[dict]:
    """Re-initialises the actor's mean network (its observation normaliser kept) and fits it to (obs, act) for
    cfg.refit_epochs; returns one log row per epoch. DAgger's own student is fitted a little each round, always at
    one rate, mostly to the early rounds' labels; this is the aggregate fitted once, as DAgger is usually stated."""
    torch.manual_seed(seed)
    for m in actor.mlp.modules():
        if isinstance(m, torch.nn.Linear):
            m.reset_parameters()
    zero_mean_output(actor)
    rng = np.random.default_rng([seed, 2])
    order = rng.permutation(len(obs))
    held, fit = order[: int(len(obs) * cfg.refit_holdout)], order[int(len(obs) * cfg.refit_holdout) :]
    opt = torch.optim.Adam(_mean_params(actor), lr=cfg.refit_learning_rate)
    batches = (len(fit) + cfg.batch - 1) // cfg.batch
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, cfg.refit_learning_rate, total_steps=cfg.refit_epochs * batches,
                                                pct_start=0.05)

    log = []
    for e in tqdm(range(cfg.refit_epochs), desc="refit", disable=not progress):
        losses = []
        for idx in np.array_split(rng.permutation(fit), batches):
            loss = _mse(actor, obs, act, idx)
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            losses.append(float(loss.detach()))
        with torch.no_grad():
            held_loss = float(_mse(actor, obs, act, held)) if len(held) else None
        log.append({"epoch": e, "loss": float(np.mean(losses)), "holdout_loss": held_loss})
        if progress:
            tqdm.write(f"refit epoch {e:3d} loss {log[-1]['loss']:.5f} held out {held_loss}")
    return log


def distill(trainer: Trainer, env: TrackingEnv, cfg: DistillConfig, progress: bool = True,
            state_path: Path | None = None) -> tuple[list[dict], list[dict], dict | None]:
    """Fit trainer's actor to the teacher on env (assist should be 0); returns one log row per round and, with
    cfg.refit_epochs, one per epoch of the refit and the rounds' student (its state dict; the actor is the refit).
    With `state_path`, rounds are saved there, and a distillation saved there before continues after its round
    (the last round is always saved: a cut-off refit starts again)."""
    actor = trainer.runner.alg.actor
    opt = torch.optim.Adam(_mean_params(actor), lr=cfg.learning_rate)
    seed = trainer.cfg.seed
    # A ring buffer, allocated once: re-concatenating the buffer each round copied ~1 GB per round at 400k.
    size = min(cfg.buffer, cfg.rounds * cfg.steps_per_round * env.cfg.num_envs)
    obs_buf = np.zeros((size, env.spec.obs_dim), np.float32)
    act_buf = np.zeros((size, env.model.nu), np.float32)
    filled = head = 0
    log: list[dict] = []
    if state_path is not None and state_path.exists():
        s = torch.load(state_path, weights_only=False)
        if s["obs"].shape[1:] != obs_buf.shape[1:] or s["act"].shape[1:] != act_buf.shape[1:]:
            raise DataError(f"{state_path}: saved for another observation or action size; remove it to start over")
        actor.load_state_dict(s["actor"]), opt.load_state_dict(s["optimizer"])
        log = s["log"]
        obs_old, act_old = (chronological(s[k], s["head"], size) for k in ("obs", "act"))
        filled = len(obs_old)
        head = filled % size
        obs_buf[:filled], act_buf[:filled] = obs_old, act_old
    labeller, saved_at = Labeller(env, cfg), time.monotonic()
    pool = _Pool(env, cfg, actor, labeller.tau_ref) if cfg.workers > 0 else None
    try:
        for r in tqdm(range(len(log), cfg.rounds), desc="distill", disable=not progress,
                      initial=len(log), total=cfg.rounds):
            beta = max(0.0, 1.0 - r / max(cfg.beta_rounds, 1))
            if pool is None:
                obs_new, act_new, ended, fell = labeller.run(actor, beta, np.random.default_rng([seed, r]))
            else:
                obs_new, act_new, ended, fell = pool.run(actor, beta, [seed, r])
            actor.train()
            actor.update_normalization(TensorDict({"policy": torch.from_numpy(obs_new)}, batch_size=[len(obs_new)]))
            slots = (head + np.arange(len(obs_new))) % size
            obs_buf[slots[-size:]] = obs_new[-size:]
            act_buf[slots[-size:]] = act_new[-size:]
            head, filled = (head + len(obs_new)) % size, min(size, filled + len(obs_new))
            losses = []
            rng = np.random.default_rng([seed, r, 1])
            for _ in range(cfg.epochs):
                order = rng.permutation(filled)
                for b in range(0, len(order), cfg.batch):
                    loss = _mse(actor, obs_buf, act_buf, order[b : b + cfg.batch])
                    opt.zero_grad()
                    loss.backward()
                    opt.step()
                    losses.append(float(loss.detach()))
            row = {"round": r, "beta": beta, "loss": float(np.mean(losses[-20:])), "buffer": filled,
                   "episodes": ended, "fell": fell, "fall_share": fell / max(ended, 1)}
            log.append(row)
            if progress:
                tqdm.write(f"round {r:3d} beta {beta:.2f} loss {row['loss']:.4f} episodes {ended} fell {fell}")
            if state_path is not None and (time.monotonic() - saved_at >= cfg.save_every_s or r == cfg.rounds - 1):
                saved_at = time.monotonic()
                tmp = state_path.with_suffix(".tmp")
                torch.save({"actor": actor.state_dict(), "optimizer": opt.state_dict(), "log": log, "head": head,
                            "obs": obs_buf[:filled], "act": act_buf[:filled]}, tmp)
                os.replace(tmp, state_path)
    finally:
        if pool is not None:
            pool.close()
    if not cfg.refit_epochs:
        return log, [], None
    rounds_student = copy.deepcopy(actor.state_dict())
    return log, refit(actor, obs_buf[:filled], act_buf[:filled], cfg, seed, progress), rounds_student
