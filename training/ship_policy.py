"""Copy a trained run into the package as a shipped policy (``usr_gym/policies/NAME.*``).

    python training/ship_policy.py runs/changing_s0 --name changing_s0

Writes ``NAME.zip`` (the run's ``model.zip`` with the optimiser's state reset: the weights act
the same and the file is about a third of the size; ``--keep-optimizer`` copies it as it is),
``NAME.vecnormalize.pkl`` and ``NAME.json`` (the manifest: env kwargs, the spaces of the env
built now, the run's arguments and timing, the package version; ``usr_gym.policies``).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    import gymnasium as gym

    import usr_gym
    from usr_gym import policies
    from usr_gym.evaluate import ENV_ID

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("run", type=Path, help="run directory of train_ppo.py")
    p.add_argument("--name", required=True, help="policy name (a file stem)")
    p.add_argument("--dest", type=Path, default=None, help="directory (default: the package's)")
    p.add_argument(
        "--keep-optimizer", action="store_true", help="ship the optimiser's state as well"
    )
    a = p.parse_args(argv)
    if not a.name.replace("_", "").replace("-", "").isalnum():
        p.error("--name must be letters, digits, '_' and '-'")
    args = json.loads((a.run / "args.json").read_text())
    kw = dict(args["env_kwargs_resolved"])
    kw.pop("controller", None)
    env = gym.make_vec(ENV_ID, num_envs=1, vectorization_mode="vector_entry_point", **kw)
    spaces = policies.spaces(env)
    env.close()
    timing = a.run / "timing.json"
    info = {
        "name": a.name,
        "usr_gym_version": usr_gym.__version__,
        "env_kwargs": kw,
        "spaces": spaces,
        "train_args": {k: v for k, v in args.items() if k != "env_kwargs_resolved"},
        "timing": json.loads(timing.read_text()) if timing.exists() else None,
    }
    dest = a.dest or policies.POLICY_DIR
    dest.mkdir(parents=True, exist_ok=True)
    if a.keep_optimizer:
        shutil.copyfile(a.run / "model.zip", dest / f"{a.name}.zip")
    else:
        from stable_baselines3 import PPO

        model = PPO.load(a.run / "model.zip", device="cpu")
        pol = model.policy
        pol.optimizer = pol.optimizer_class(
            pol.parameters(), lr=model.lr_schedule(1), **pol.optimizer_kwargs
        )
        model.save(dest / f"{a.name}.zip")
    shutil.copyfile(a.run / "vecnormalize.pkl", dest / f"{a.name}.vecnormalize.pkl")
    (dest / f"{a.name}.json").write_text(json.dumps(info, indent=2) + "\n")
    print(f"shipped {a.name} to {dest}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
