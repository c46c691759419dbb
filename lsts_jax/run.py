"""`python -m lsts_jax.run --domain gridworld --method lsts --trials 10 --seed 0 --out runs/NAME`.

Every option is a flag (see --help) and may come from `--config FILE.yaml|json`. Bad options,
specs or checkpoints print one sentence and exit 2.
"""

from __future__ import annotations

import json
import sys

from .config import ConfigError, RunConfig, parse_config
from .spec import SpecError


def main(argv: list[str] | None = None) -> int:
    try:
        cfg, resume = parse_config(sys.argv[1:] if argv is None else argv)
        if resume:
            try:
                cfg = RunConfig.of_run(resume)
            except ConfigError as err:
                raise ConfigError(f"--resume: {err}") from None
        from .trainer import run
        summary = run(cfg, resume)
    except (ConfigError, SpecError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(json.dumps({k: summary[k] for k in ("domain", "method", "interactions_mean",
                                              "interactions_sd", "final_success_mean",
                                              "final_success_sd")}))
    print(f"results in {cfg.out_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
