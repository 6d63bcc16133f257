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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from tensordict import TensorDict
from tqdm import tqdm

from .env import TrackingEnv
from .lookahead import LookaheadConfig, LookaheadTeacher
from .ppo import Trainer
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


def distill(trainer: Trainer, env: TrackingEnv, cfg: DistillConfig, progress: bool = True) -> list[dict]:
    """Fit trainer's actor to the teacher on env (assist should be 0); returns one log row per round."""
    gains = TeacherGains(**(cfg.teacher or {}))
    if cfg.lookahead is None:
        teacher = BalanceTeacher(env, gains)
    else:
        teacher = LookaheadTeacher(env, gains, LookaheadConfig(**cfg.lookahead))
    actor = trainer.runner.alg.actor
    params = [p for n, p in actor.named_parameters() if "distribution" not in n]  # the mean network, not the std
    opt = torch.optim.Adam(params, lr=cfg.learning_rate)
    rng = np.random.default_rng(trainer.cfg.seed)
    n = env.cfg.num_envs
    # A ring buffer, allocated once: re-concatenating the buffer each round copied ~1 GB per round at 400k.
    size = min(cfg.buffer, cfg.rounds * cfg.steps_per_round * n)
    obs_buf = np.zeros((size, env.spec.obs_dim), np.float32)
    act_buf = np.zeros((size, env.model.nu), np.float32)
    filled = head = 0
    log = []
    for r in tqdm(range(cfg.rounds), desc="distill", disable=not progress):
        beta = max(0.0, 1.0 - r / max(cfg.beta_rounds, 1))
        obs, ended, fell = env.observe(), 0, 0
        new_obs, new_act = [], []
        for _ in range(cfg.steps_per_round):
            label = teacher.actions()
            with torch.no_grad():
                student = actor(TensorDict({"policy": torch.from_numpy(obs)}, batch_size=[n])).numpy()
            use_teacher = rng.random(n) < beta
            act = np.where(use_teacher[:, None], label, student) + rng.normal(0, cfg.action_noise, label.shape)
            new_obs.append(obs), new_act.append(label.astype(np.float32))
            obs, _, term, timeout, _ = env.step(act)
            env.drain_transitions()
            ended, fell = ended + int((term | timeout).sum()), fell + int(term.sum())
        obs_new = np.concatenate(new_obs)
        actor.train()
        actor.update_normalization(TensorDict({"policy": torch.from_numpy(obs_new)}, batch_size=[len(obs_new)]))
        slots = (head + np.arange(len(obs_new))) % size
        obs_buf[slots[-size:]] = obs_new[-size:]
        act_buf[slots[-size:]] = np.concatenate(new_act)[-size:]
        head, filled = (head + len(obs_new)) % size, min(size, filled + len(obs_new))
        losses = []
        for _ in range(cfg.epochs):
            order = rng.permutation(filled)
            for b in range(0, len(order), cfg.batch):
                idx = order[b : b + cfg.batch]
                x = TensorDict({"policy": torch.from_numpy(obs_buf[idx])}, batch_size=[len(idx)])
                loss = torch.mean((actor(x) - torch.from_numpy(act_buf[idx])) ** 2)
                opt.zero_grad()
                loss.backward()
                opt.step()
                losses.append(float(loss.detach()))
        row = {"round": r, "beta": beta, "loss": float(np.mean(losses[-20:])), "buffer": filled,
               "episodes": ended, "fell": fell, "fall_share": fell / max(ended, 1)}
        log.append(row)
        if progress:
            tqdm.write(f"round {r:3d} beta {beta:.2f} loss {row['loss']:.4f} episodes {ended} fell {fell}")
    return log
