"""PPO training through rsl-rl (`rsl-rl-lib`): the env behind its VecEnv interface, plus AMP.

rsl-rl's OnPolicyRunner does rollouts, GAE and the PPO update; between its
iterations we train the AMP discriminator on the transitions the rollout
produced against reference transitions (one discriminator, one reward).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import torch
from rsl_rl.env import VecEnv
from rsl_rl.runners import OnPolicyRunner
from tensordict import TensorDict

from .amp import AMPTrainer
from .env import EnvConfig, TrackingEnv


class RslVecEnv(VecEnv):
    """TrackingEnv as an rsl-rl VecEnv on the CPU (observation group "policy")."""

    def __init__(self, env: TrackingEnv) -> None:
        self.env = env
        self.num_envs = env.cfg.num_envs
        self.num_actions = env.model.nu
        self.max_episode_length = env.cfg.episode_frames
        self.episode_length_buf = torch.zeros(self.num_envs, dtype=torch.long)
        self.device = "cpu"
        self.cfg = vars(env.cfg)
        self.terms: list[dict] = []  # mean reward terms of every step, for per-iteration summaries
        self.outcomes = np.zeros(2, dtype=np.int64)  # episodes ended so far: [terminated, completed] (success rate)
        self._obs = self._wrap(env.observe())

    def _wrap(self, obs: np.ndarray) -> TensorDict:
        return TensorDict({"policy": torch.from_numpy(obs)}, batch_size=[self.num_envs])

    def get_observations(self) -> TensorDict:
        return self._obs

    def refresh(self) -> None:
        """After the env was reset from outside (new references)."""
        self._obs = self._wrap(self.env.observe())
        self.episode_length_buf = torch.zeros(self.num_envs, dtype=torch.long)

    def step(self, actions: torch.Tensor):
        obs, rew, term, timeout, terms = self.env.step(actions.detach().cpu().numpy().astype(np.float64))
        self._obs = self._wrap(obs)
        done = term | timeout
        self.outcomes += [int(term.sum()), int(timeout.sum())]
        self.episode_length_buf = torch.from_numpy(np.where(done, 0, self.env.steps)).long()
        self.terms.append(terms)
        extras = {"time_outs": torch.from_numpy(timeout).float(), "log": {f"/{k}": v for k, v in terms.items()}}
        return self._obs, torch.from_numpy(rew), torch.from_numpy(done).long(), extras


@dataclass
class PPOConfig:
    steps_per_env: int = 24
    hidden: tuple[int, ...] = (256, 256)
    init_std: float = 0.2
    learning_rate: float = 3e-4
    epochs: int = 5
    mini_batches: int = 4
    gamma: float = 0.97
    lam: float = 0.95
    entropy_coef: float = 0.0
    desired_kl: float = 0.01
    # "fixed" keeps learning_rate; "adaptive" is rsl-rl's KL-driven one. Measured here: the first
    # iterations' KL (~0.045) sits above 2 x desired_kl even at tiny steps, so "adaptive" drives the
    # rate to its 1e-5 floor at once and the policy stops learning.
    schedule: str = "fixed"
    # Actions are residuals on the reference's PD targets (spec.py): a zero mean action at the
    # start makes the first policy the PD tracker. With rsl-rl's default init the first means
    # are random offsets of ~0.1 rad on every joint, which PPO then spends its budget undoing.
    zero_init_mean: bool = True
    obs_normalization: bool = True
    amp: bool = True
    amp_epochs: int = 2
    seed: int = 0
    device: str = "cpu"  # where PPO runs ("cuda" on a GPU machine); the MuJoCo env is always on the CPU

    def runner_cfg(self) -> dict:
        return {
            "num_steps_per_env": self.steps_per_env,
            "save_interval": 10**9,
            "obs_groups": {"actor": ["policy"], "critic": ["policy"]},
            "actor": {
                "class_name": "MLPModel",
                "hidden_dims": list(self.hidden),
                "activation": "elu",
                "obs_normalization": self.obs_normalization,
                "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": self.init_std},
            },
            "critic": {"class_name": "MLPModel", "hidden_dims": list(self.hidden), "activation": "elu", "obs_normalization": self.obs_normalization},
            "algorithm": {
                "class_name": "PPO",
                "learning_rate": self.learning_rate,
                "num_learning_epochs": self.epochs,
                "num_mini_batches": self.mini_batches,
                "gamma": self.gamma,
                "lam": self.lam,
                "entropy_coef": self.entropy_coef,
                "desired_kl": self.desired_kl,
                "schedule": self.schedule,
            },
        }


def zero_mean_output(actor: torch.nn.Module) -> None:
    """The actor's last layer to zero: its mean action is 0, the PD tracker (PPOConfig.zero_init_mean)."""
    last = [m for m in actor.mlp.modules() if isinstance(m, torch.nn.Linear)][-1]
    torch.nn.init.zeros_(last.weight)
    torch.nn.init.zeros_(last.bias)


class Trainer:
    """PPO (rsl-rl) + AMP discriminator over one TrackingEnv."""

    def __init__(self, env: TrackingEnv, cfg: PPOConfig) -> None:
        torch.manual_seed(cfg.seed)
        self.cfg, self.env = cfg, env
        self.amp = AMPTrainer(2 * env.spec.self_dim, seed=cfg.seed) if cfg.amp else None
        env.amp_reward = self.amp.reward if self.amp else None
        self.vec = RslVecEnv(env)
        self.runner = OnPolicyRunner(self.vec, cfg.runner_cfg(), log_dir=None, device=cfg.device)
        if cfg.zero_init_mean:
            zero_mean_output(self.runner.alg.actor)
        self.rng = np.random.default_rng(cfg.seed)
        self.history: list[dict] = []

    def iterate(self) -> dict:
        """One PPO iteration (rollout + update) and one discriminator update; returns its mean terms
        and the episodes that ended in it (`terminated`, `completed`: no fall, clip or time limit reached)."""
        t0 = time.perf_counter()
        n0, ended0 = len(self.vec.terms), self.vec.outcomes.copy()
        self.env.drain_transitions()
        self.runner.learn(1)
        self.runner.current_learning_iteration += 1  # learn() leaves it at the last index it ran
        terms = {k: float(np.mean([t[k] for t in self.vec.terms[n0:]])) for k in self.vec.terms[n0]}
        terms["episodes_terminated"], terms["episodes_completed"] = (int(x) for x in self.vec.outcomes - ended0)
        pol = self.env.drain_transitions()
        if self.amp is not None:
            terms["amp_loss"] = self.amp.update(self.env.refs.amp_transitions(self.rng, len(pol)), pol, self.cfg.amp_epochs)
        terms["seconds"] = time.perf_counter() - t0
        self.history.append(terms)
        return terms


@torch.no_grad()
def evaluate(trainer: Trainer, env: TrackingEnv, steps: int) -> float:
    """Mean reward of the deterministic (mean-action) policy over `steps` control steps of `env`."""
    policy = trainer.runner.get_inference_policy()
    obs, total = env.observe(), 0.0
    for _ in range(steps):
        td = TensorDict({"policy": torch.from_numpy(obs)}, batch_size=[env.cfg.num_envs]).to(trainer.cfg.device)
        obs, rew, *_ = env.step(policy(td).cpu().numpy().astype(np.float64))
        total += float(rew.mean())
    return total / steps


def smoke(
    xml_path, iterations: int = 30, num_envs: int = 16, seed: int = 0, amp: bool = True, motion: float = 0.0,
    eval_steps: int = 60, ppo: PPOConfig | None = None, export_dir=None, clips=None, log=print, assist: float = 1.0,
) -> dict:
    """Standing with root assist on synthetic references: the reliable first task of the curriculum.

    `clips` (a list of `Clip` with angles, e.g. the procedural set) replaces the
    synthetic references: then it is assisted tracking of those motions.

    Returns the deterministic policy's mean reward on a fixed evaluation env
    (same seed, same resets) before and after training, with r_amp left out of
    the evaluation so that a changing discriminator cannot fake progress.
    """
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # small nets: a second intra-op thread only spins on a shared box
    try:
        return _smoke(xml_path, iterations, num_envs, seed, amp, motion, eval_steps, ppo, export_dir, clips, log, assist)
    finally:
        torch.set_num_threads(threads)


def _smoke(xml_path, iterations, num_envs, seed, amp, motion, eval_steps, ppo, export_dir, clips, log, assist) -> dict:
    import mujoco

    from .reference import build_reference_set, synthetic_clips
    from .spec import load_spec

    spec = load_spec(xml_path)
    model = mujoco.MjModel.from_xml_path(spec.xml_path)
    refs = build_reference_set(model, spec, clips or synthetic_clips(4, 150, seed=seed, motion=motion))

    def make(s: int) -> TrackingEnv:
        return TrackingEnv(spec, refs, EnvConfig(num_envs=num_envs, mismatch_prob=0.0, assist=assist, seed=s))

    ppo = ppo or PPOConfig(learning_rate=1e-3)
    ppo.amp, ppo.seed = amp, seed
    trainer = Trainer(make(seed), ppo)
    before = evaluate(trainer, make(10_000 + seed), eval_steps)
    t0, c0 = time.perf_counter(), time.process_time()
    for it in range(iterations):
        terms = trainer.iterate()
        log(f"iter {it:3d}  reward {terms['reward']:.3f}  r_g {terms['r_g']:.3f}  r_amp {terms['r_amp']:.3f}  {terms['seconds']:.2f} s")
    train_s, cpu_s = time.perf_counter() - t0, time.process_time() - c0
    after = evaluate(trainer, make(10_000 + seed), eval_steps)
    steps = iterations * trainer.cfg.steps_per_env * num_envs
    if export_dir is not None:
        from .export import export_policy

        task = f"{len(clips)} given clips" if clips else "standing, synthetic references"
        record = {"task": f"smoke with root assist: {task}", "iterations": iterations,
                  "num_envs": num_envs, "seed": seed, "eval_reward_before": before, "eval_reward_after": after}
        export_policy(trainer.runner, spec, export_dir, record)
    return {
        "eval_before": before, "eval_after": after, "iterations": iterations, "train_seconds": train_s,
        "train_cpu_seconds": cpu_s, "iterations_per_cpu_s": iterations / cpu_s, "env_steps_per_cpu_s": steps / cpu_s,
        "history": trainer.history,
    }
