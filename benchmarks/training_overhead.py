"""Main-thread work a WGE run repeats while every page waits: checkpointing the replay buffer and re-featurising
replayed observations, ours against the straightforward way, in one run.

The buffer holds ``--episodes`` successful episodes made from real email-inbox human demos (each demo's steps,
repeated as distinct episode objects).
  * checkpoint: ``ReplayBuffer.save`` (each episode's JSON made once, gzip level 1), timed on a second save as
    training does every 20 steps, against encoding the whole buffer again (``model_dump`` + ``json.dumps`` + gzip
    level 9, the previous format; timed without writing the file, which favours it);
  * replay featurising: ``NeuralPolicy.featurize`` of the buffer's observations a second time (features kept per
    observation object) against a fresh ``Featurizer`` on every call.

Reproduce: python benchmarks/training_overhead.py [--episodes 300]
(writes benchmarks/results/training_overhead.{json,md}; needs ../shared/demos, or WEBAGENT_SHARED)
"""

from __future__ import annotations

import argparse
import gzip
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

from webagent.core import Click, Episode, EpisodeStep, Type
from webagent.demos.miniwob_import import import_miniwob_file
from webagent.policies.featurize import Featurizer
from webagent.policies.neural_policy import NeuralPolicy
from webagent.workflows.buffer import ReplayBuffer
try:  # `python benchmarks/X.py` puts benchmarks/ on sys.path; `python -m benchmarks.X` puts the repo root there
    from results_io import HUMAN_DEMOS, RESULTS, write_results_markdown
except ModuleNotFoundError:
    from benchmarks.results_io import HUMAN_DEMOS, RESULTS, write_results_markdown

DEMOS = HUMAN_DEMOS / "email-inbox"


def build_buffer(n_episodes: int) -> ReplayBuffer:
    demos = [import_miniwob_file(f) for f in sorted(DEMOS.glob("*.json.gz"))[:10]]
    buffer = ReplayBuffer()
    for i in range(n_episodes):
        demo = demos[i % len(demos)]
        steps = tuple(EpisodeStep(observation=s.observation, action=s.action) for s in demo.steps
                      if isinstance(s.action, (Click, Type)))
        buffer.add(Episode(task="miniwob:email-inbox", goal=demo.goal, steps=steps, reward=1.0, seed=i))
    return buffer


def seconds(call) -> float:
    t0 = time.perf_counter()
    call()
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=300)
    args = parser.parse_args()
    if not DEMOS.is_dir():
        sys.exit(f"no demos at {DEMOS} (set WEBAGENT_SHARED)")
    buffer = build_buffer(args.episodes)
    episodes = [e for group in buffer.groups.values() for e in group]
    observations = [s.observation for e in episodes for s in e.steps]

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "buffer.json.gz"
        first_save = seconds(lambda: buffer.save(path))
        ours_save = seconds(lambda: buffer.save(path))
        ours_bytes = path.stat().st_size

        def encode_all() -> bytes:
            data = {"format": "webagent.replay-buffer", "version": 1, "max_per_group": buffer.max_per_group,
                    "min_reward": buffer.min_reward, "episodes": [e.model_dump(mode="json") for e in episodes]}
            return gzip.compress(json.dumps(data).encode("utf-8"), mtime=0)

        baseline_save = seconds(encode_all)
        baseline_bytes = len(encode_all())
        assert len(ReplayBuffer.load(path)) == len(buffer)

    policy = NeuralPolicy()
    policy.featurize(observations)  # the first pass, as when the episodes were first scored
    ours_featurize = seconds(lambda: policy.featurize(observations))
    fresh = Featurizer(policy.featurizer.config)
    baseline_featurize = seconds(lambda: [fresh.featurize(o) for o in observations])

    result = {
        "episodes": len(episodes), "steps": len(observations),
        "checkpoint_s": {"ours": ours_save, "ours_first_save": first_save, "baseline": baseline_save,
                         "speedup": baseline_save / ours_save},
        "checkpoint_mb": {"ours": ours_bytes / 1e6, "baseline": baseline_bytes / 1e6},
        "replay_featurize_s": {"ours": ours_featurize, "baseline": baseline_featurize,
                               "speedup": baseline_featurize / max(ours_featurize, 1e-9)},
        "machine": {"python": platform.python_version(), "platform": platform.platform(), "cpus": os.cpu_count(),
                    "load_average_1m": os.getloadavg()[0]},
        "command": " ".join(["python benchmarks/training_overhead.py", *sys.argv[1:]]),
    }
    c, f = result["checkpoint_s"], result["replay_featurize_s"]
    lines = [
        f"# Training overhead: {len(episodes)} email-inbox episodes, {len(observations)} steps", "",
        "| work | ours | baseline | baseline / ours |", "|---|---:|---:|---:|",
        f"| checkpoint the replay buffer (s) | {c['ours']:.3f} (first save {c['ours_first_save']:.3f}) | "
        f"{c['baseline']:.3f} | {c['speedup']:.1f}x |",
        f"| its size (MB) | {result['checkpoint_mb']['ours']:.2f} | {result['checkpoint_mb']['baseline']:.2f} | |",
        f"| featurise the replayed observations again (s) | {f['ours']:.4f} | {f['baseline']:.3f} | "
        f"{f['speedup']:.0f}x |",
        "", f"Machine: `{json.dumps(result['machine'])}`", "", f"Reproduce: `{result['command']}`", "",
    ]
    print("\n".join(lines))
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "training_overhead.json").write_text(json.dumps(result, indent=2) + "\n")
    write_results_markdown(RESULTS / "training_overhead.md", "\n".join(lines))


if __name__ == "__main__":
    main()
