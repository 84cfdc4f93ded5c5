"""Makes a small LeRobot policy folder and its reference actions; run by
``policies/tests/test_lerobot_adapter.py`` with the LeRobot venv's interpreter.

``python lerobot_make_policy.py FOLDER OBS_JSON OUT_JSON``: a tiny ACT policy (inputs
``observation.state`` [40] and ``observation.environment_state`` [32], action [7], chunks of 4)
with normalisation statistics, saved as LeRobot saves a trained policy (``save_pretrained`` of
the policy and of its pre/post-processors: config.json, model.safetensors,
policy_preprocessor.json, policy_postprocessor.json and their state files). Then, with the very
objects in memory (not the saved folder), the actions for the observation sequence in OBS_JSON
(a list of episodes, each a list of {"state": [40], "object": [32]}; the policy and processors
are reset before each episode), computed as LeRobot's own inference loop does; written to
OUT_JSON as a list of episodes of actions.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import torch
from lerobot.configs.types import FeatureType, NormalizationMode, PolicyFeature
from lerobot.policies.act.configuration_act import ACTConfig
from lerobot.policies.act.modeling_act import ACTPolicy
from lerobot.policies.factory import make_pre_post_processors
from lerobot.policies.utils import prepare_observation_for_inference


def main() -> None:
    folder, obs_path, out_path = Path(sys.argv[1]), Path(sys.argv[2]), Path(sys.argv[3])
    torch.manual_seed(0)
    torch.set_num_threads(1)
    cfg = ACTConfig(
        input_features={
            "observation.state": PolicyFeature(type=FeatureType.STATE, shape=(40,)),
            "observation.environment_state": PolicyFeature(type=FeatureType.ENV, shape=(32,)),
        },
        output_features={"action": PolicyFeature(type=FeatureType.ACTION, shape=(7,))},
        normalization_mapping={"STATE": NormalizationMode.MEAN_STD,
                               "ENV": NormalizationMode.MEAN_STD,
                               "ACTION": NormalizationMode.MEAN_STD},
        chunk_size=4, n_action_steps=4, dim_model=16, n_heads=2, dim_feedforward=32,
        n_encoder_layers=1, n_decoder_layers=1, use_vae=False, device="cpu",
    )
    rng = np.random.default_rng(1)

    def stat(n: int) -> dict[str, np.ndarray]:
        return {"mean": rng.normal(size=n).astype(np.float32),
                "std": rng.uniform(0.5, 2.0, size=n).astype(np.float32)}

    stats = {"observation.state": stat(40), "observation.environment_state": stat(32),
             "action": stat(7)}
    policy = ACTPolicy(cfg)
    policy.eval()
    pre, post = make_pre_post_processors(cfg, dataset_stats=stats)
    folder.mkdir(parents=True, exist_ok=True)
    policy.save_pretrained(folder)
    pre.save_pretrained(folder)
    post.save_pretrained(folder)

    episodes = json.loads(obs_path.read_text())
    out = []
    for ep in episodes:
        policy.reset()
        pre.reset()
        post.reset()
        actions = []
        for o in ep:
            arrays = {"observation.state": np.asarray(o["state"], dtype=np.float32),
                      "observation.environment_state": np.asarray(o["object"], dtype=np.float32)}
            with torch.inference_mode():
                batch = prepare_observation_for_inference(arrays, torch.device("cpu"),
                                                          "stack the cubes", "Panda")
                a = post(policy.select_action(pre(batch)))
            actions.append([float(x) for x in a.squeeze(0).tolist()])
        out.append(actions)
    out_path.write_text(json.dumps(out))


if __name__ == "__main__":
    main()
