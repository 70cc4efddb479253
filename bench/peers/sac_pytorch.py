#!/usr/bin/python3
"""The PyTorch-from-Python peer of bench/rl/sac_bench.cpp: one SAC gradient step per task,
written the usual single-file way (CleanRL / Spinning Up style): nn.Sequential actor and twin
critics, Polyak targets, learned temperature, torch.optim.Adam, the tanh-Gaussian actor. T
tasks are updated one after another. Same shapes and hyperparameters as the C++ benchmark.

Run with Debian's interpreter (python3-torch imports only there):
  /usr/bin/python3 bench/peers/sac_pytorch.py --shape maze --tasks 10 --threads 2
Settings (OPENBLAS_NUM_THREADS, GLIBC_TUNABLES) come from the environment; bench/run_sac_bench.sh
runs it at the defaults and at PEERS.md's best settings. Prints one JSON line per measurement.
"""
import argparse
import contextlib
import json
import math
import os
import statistics
import time

import torch
import torch.nn as nn
import torch.nn.functional as F

SHAPES = {"maze": (4, 2, 256), "reacher": (15, 6, 32), "manipulation": (25, 4, 256)}
HIDDEN = 256


def mlp(inp, out):
    return nn.Sequential(nn.Linear(inp, HIDDEN), nn.Tanh(), nn.Linear(HIDDEN, HIDDEN), nn.Tanh(), nn.Linear(HIDDEN, out))


class Actor(nn.Module):
    def __init__(self, obs_dim, act_dim):
        super().__init__()
        self.net = mlp(obs_dim, 2 * act_dim)
        self.act_dim = act_dim

    def get_action(self, obs):
        mu, log_std = self.net(obs).chunk(2, dim=-1)
        log_std = torch.clamp(log_std, -20, 2)
        std = log_std.exp()
        u = mu + std * torch.randn_like(mu)
        a = torch.tanh(u)
        logp = torch.distributions.Normal(mu, std).log_prob(u).sum(-1, keepdim=True)
        logp = logp - (2 * (math.log(2) - u - F.softplus(-2 * u))).sum(-1, keepdim=True)
        return a, logp


class SacTask:
    def __init__(self, obs_dim, act_dim, batch, capacity=10000, lr=3e-4, gamma=0.99, keep=0.995):
        self.batch, self.gamma, self.keep = batch, gamma, keep
        self.target_entropy = -float(act_dim)
        self.actor = Actor(obs_dim, act_dim)
        self.q1, self.q2 = mlp(obs_dim + act_dim, 1), mlp(obs_dim + act_dim, 1)
        self.q1_t, self.q2_t = mlp(obs_dim + act_dim, 1), mlp(obs_dim + act_dim, 1)
        self.q1_t.load_state_dict(self.q1.state_dict())
        self.q2_t.load_state_dict(self.q2.state_dict())
        self.log_alpha = torch.zeros(1, requires_grad=True)
        self.pi_opt = torch.optim.Adam(self.actor.parameters(), lr=lr)
        self.q_opt = torch.optim.Adam(list(self.q1.parameters()) + list(self.q2.parameters()), lr=lr)
        self.a_opt = torch.optim.Adam([self.log_alpha], lr=lr)
        self.obs = torch.rand(capacity, obs_dim) * 2 - 1
        self.act = torch.rand(capacity, act_dim) * 2 - 1
        self.rew = torch.rand(capacity, 1) * 2 - 1
        self.next_obs = torch.rand(capacity, obs_dim) * 2 - 1
        self.done = (torch.rand(capacity, 1) < 0.05).float()

    def update(self):
        idx = torch.randint(0, self.obs.shape[0], (self.batch,))
        obs, act, rew, next_obs, done = self.obs[idx], self.act[idx], self.rew[idx], self.next_obs[idx], self.done[idx]
        alpha = self.log_alpha.exp().detach()
        with torch.no_grad():
            a2, logp2 = self.actor.get_action(next_obs)
            sa2 = torch.cat([next_obs, a2], 1)
            q_next = torch.min(self.q1_t(sa2), self.q2_t(sa2)) - alpha * logp2
            y = rew + self.gamma * (1 - done) * q_next
        sa = torch.cat([obs, act], 1)
        qf1_loss = F.mse_loss(self.q1(sa), y)
        qf2_loss = F.mse_loss(self.q2(sa), y)
        self.q_opt.zero_grad()
        (qf1_loss + qf2_loss).backward()
        self.q_opt.step()

        a_pi, logp = self.actor.get_action(obs)
        sa_pi = torch.cat([obs, a_pi], 1)
        actor_loss = (alpha * logp - torch.min(self.q1(sa_pi), self.q2(sa_pi))).mean()
        self.pi_opt.zero_grad()
        actor_loss.backward()
        self.pi_opt.step()

        alpha_loss = (-self.log_alpha * (logp.detach() + self.target_entropy)).mean()
        self.a_opt.zero_grad()
        alpha_loss.backward()
        self.a_opt.step()

        with torch.no_grad():
            for net, tgt in ((self.q1, self.q1_t), (self.q2, self.q2_t)):
                for p, pt in zip(net.parameters(), tgt.parameters()):
                    pt.mul_(self.keep).add_(p, alpha=1 - self.keep)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--shape", choices=sorted(SHAPES), required=True)
    ap.add_argument("--tasks", type=int, default=1)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--seconds", type=float, default=2.0, help="time per repetition")
    ap.add_argument("--repetitions", type=int, default=3)
    ap.add_argument("--label", default="")
    ap.add_argument("--autocast", choices=["none", "bf16"], default="none",
                    help="bf16: the whole update under torch.autocast('cpu', dtype=torch.bfloat16)")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    obs_dim, act_dim, batch = SHAPES[args.shape]
    tasks = [SacTask(obs_dim, act_dim, batch) for _ in range(args.tasks)]
    ctx = (lambda: torch.autocast("cpu", dtype=torch.bfloat16)) if args.autocast == "bf16" else contextlib.nullcontext

    def step(t):
        with ctx():
            t.update()

    for t in tasks:  # warm-up
        step(t)
    rates = []
    for _ in range(args.repetitions):
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < args.seconds:
            for t in tasks:
                step(t)
            n += 1
        rates.append(n * args.tasks / (time.perf_counter() - t0))
    print(json.dumps({"impl": "pytorch", "shape": args.shape, "tasks": args.tasks, "threads": args.threads,
                      "label": args.label, "autocast": args.autocast, "task_updates_per_s_median": statistics.median(rates),
                      "task_updates_per_s": rates, "torch": torch.__version__,
                      "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS", ""),
                      "GLIBC_TUNABLES": os.environ.get("GLIBC_TUNABLES", "")}), flush=True)


if __name__ == "__main__":
    main()
