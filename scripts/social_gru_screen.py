"""Screen SocialGRU designs on one seed: train each on the time split (to its
stopping rule, resumable in the model cache), then report its validation
errors beside constant velocity's and its threshold sweep on the validation
window.  Usage: python scripts/social_gru_screen.py OUT_DIR HIDDEN [HIDDEN ...]
"""

import json
import sys
from pathlib import Path

import torch

from crowdnav import metrics, sim
from crowdnav.predictors import ConstantVelocity
from crowdnav.training import social_gru as training


def main(out: str, hiddens) -> None:
    torch.set_num_threads(1)
    out_dir = Path(out)
    scene = sim.load_scene()
    _, val, _ = training.protocol_windows("time split")
    cv = ConstantVelocity().predict(val.past)
    for hidden in hiddens:
        config = training.SocialGRUTraining(hidden=int(hidden), seed=0)
        item = training.train_social_gru(config, out_dir=out_dir / f"h{hidden}", progress=False)
        from crowdnav.predictors.social_gru import SocialGRU

        model = SocialGRU.load(out_dir / f"h{hidden}" / f"{config.name}.pt").observe(
            scene.trajectories)
        pred = model.predict(val.past, ped_id=val.ped_id, step=val.step)
        tau, sweep = training.choose_tau(model, scene)
        row = {"hidden": hidden, "stopped": item["stopped"],
               "processor_seconds": item["processor_seconds"],
               "val ADE": metrics.ade(val.future, pred), "val FDE": metrics.fde(val.future, pred),
               "CV val ADE": metrics.ade(val.future, cv), "CV val FDE": metrics.fde(val.future, cv),
               "tau": tau, "sweep": sweep.round(4).to_dict("list")}
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2:])
