"""A random policy and a shipped controller, flown through the same scenario as Gymnasium environments and
judged side by side by the harness's own criteria (docs/gym.md).

    python examples/gym_random_vs_ndi.py [--scenario engine_fail] [--plant analytic|jsbsim]
                                         [--controller ndi+abc] [--seed N]

The random policy commands elevator and thrust directly (``action="direct"``); the shipped controller flies
through ``action="residual"`` with a zero residual, the episode ``harness run`` flies for it. Needs the [gym]
extra.
"""
from __future__ import annotations

import argparse

import numpy as np

import harness
from harness.gym import HarnessEnv


def episode(env: HarnessEnv, policy, seed: int) -> tuple[float, int, dict]:
    """One episode from ``reset(seed=seed)``: its return, its number of steps and the last step's info."""
    obs, info = env.reset(seed=seed)
    ret, steps = 0.0, 0
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        ret, steps = ret + reward, steps + 1
        if terminated or truncated:
            return ret, steps, info


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="engine_fail", help="a shipped scenario's name or a scenario file")
    ap.add_argument("--plant", choices=("analytic", "jsbsim"), default=None, help="default: the scenario's")
    ap.add_argument("--controller", default="ndi+abc", help="the shipped controller entry (default ndi+abc)")
    ap.add_argument("--seed", type=int, default=None, help="the episodes' seed (default: the scenario's own)")
    args = ap.parse_args()

    random_env = HarnessEnv(args.scenario, plant=args.plant, action="direct")
    ndi_env = HarnessEnv(args.scenario, plant=args.plant, action="residual", controller=args.controller)
    seed = random_env.scenario.seed if args.seed is None else args.seed
    random_env.action_space.seed(seed)
    policies = {"random policy": (random_env, lambda obs: random_env.action_space.sample()),
                f"{args.controller} (zero residual)": (ndi_env, lambda obs: np.zeros(2, dtype=np.float32))}
    print(f"scenario {random_env.scenario.name} on {random_env.setup.plant_kind}, seed {seed}, "
          f"{random_env.scenario.duration_s:g} s at dt {random_env.scenario.dt_s:g} s")
    rows = []
    for label, (env, policy) in policies.items():
        ret, steps, info = episode(env, policy, seed)
        rows.append((label, env, ret, steps, info))
    print(f"{'':26}{'status':10}{'verdict':10}{'t_end s':>9}{'return':>14}")
    for label, env, ret, steps, info in rows:
        print(f"{label:26}{info['status']:10}{info['verdict']:10}{steps * env.scenario.dt_s:9.2f}{ret:14.4g}")
    for label, env, _, _, info in rows:
        print(f"\n{label}: {info['verdict']}" + (f" ({info['verdict_reason']})" if info["verdict_reason"] else ""))
        if info["reason"]:
            print(f"  run ended: {info['reason']}")
        table = harness.verdicts(env.outcome)  # the harness's verdict table of the flown episode
        failed = table[table["passed"].eq(False)]
        for row in failed.itertuples():
            limit = " and ".join(f"{op} {b:g}" for op, b in ((">=", row.min), ("<=", row.max)) if b == b)
            print(f"  fails {row.criterion}: {row.value:.4g} (needs {limit})")
        env.close()


if __name__ == "__main__":
    main()
