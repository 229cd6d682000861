"""``webagent train`` and ``webagent eval``: learn a policy from a folder of demos, and measure one."""

from __future__ import annotations

import asyncio
import json
import re
from pathlib import Path
from typing import TYPE_CHECKING, Any, Optional, get_args

import typer
from rich.console import Console

from webagent.core.text import markup_safe
from webagent.policies.domnet_config import NETWORKS, DOMnetConfig
from webagent.policies.featurizer_config import GoalView, UtteranceKeys
from webagent.training.config import Mode, SeedConfig, TrainConfig, with_settings

if TYPE_CHECKING:  # imported lazily below: --help stays instant and local runs never import Ray
    from webagent.core.observation import Observation
    from webagent.policies.neural_policy import NeuralPolicy
    from webagent.training.evaluate import EvalResult
    from webagent.training.ray_backend import RayBackendConfig
    from webagent.training.task_probe import TaskGoals
    from webagent.training.wge import TrainResult

console = Console()

MODES: tuple[str, ...] = get_args(Mode)
# The options' defaults are TrainConfig's and its nested configs': one definition for the CLI and the Python API.
DEFAULTS = {name: field.default for name, field in TrainConfig.model_fields.items()}
FEATURIZER = TrainConfig.model_fields["featurizer"].default_factory()  # type: ignore[misc]
NETWORK, SEEDS = DOMnetConfig(), SeedConfig()
# What a finished run leaves in its folder, whatever becomes of its export.
RUN_FILES = ("checkpoint.pt", "best.pt", "policy.pt", "metrics.jsonl", "curve.png", "summary.json")
BACKENDS = ("local", "ray")

# Shared by train and eval: where the episodes run.
BACKEND_OPTION = typer.Option("local", "--backend", help="local: pages of one Chromium on this machine; ray: Ray "
                                                         "workers, each with its own Chromium (the 'distributed' "
                                                         "extra)")
ADDRESS_OPTION = typer.Option(None, "--address", help="--backend ray: join this Ray cluster ('auto', HOST:6379); "
                                                      "default: start a local Ray")
PAGES_PER_WORKER_OPTION = typer.Option(1, "--pages-per-worker", help="--backend ray: pages in each worker's Chromium")
CPUS_PER_WORKER_OPTION = typer.Option(1.0, "--cpus-per-worker", help="--backend ray: CPUs Ray reserves per worker")

# DOMnet's and the featurizer's options, and the way to any other setting.
NEURAL_GOAL_OPTION = typer.Option(FEATURIZER.goal_view, "--neural-goal", help="auto | as_given | language: "
                                  "language = DOMnet learns from the utterance alone (pi_w still uses fields) and "
                                  "the policy takes goals in words; auto = language when the task's test goals "
                                  "carry no fields")
UTTERANCE_KEYS_OPTION = typer.Option(FEATURIZER.utterance_keys, "--utterance-keys", help="none | shape: language "
                                     "goals only. shape tells DOMnet each word's shape (capitalised, a dictionary "
                                     "word, quoted, on the page); docs/word-shapes.md says when it helps")
READ_INSTRUCTION_OPTION = typer.Option(NETWORK.read_instruction, "--read-instruction/--no-read-instruction",
                                       help="DOMnet's action-kind and stop heads also read the whole "
                                            "instruction, not only the goal words the page matches.")
STOP_NEGATIVES_OPTION = typer.Option(DEFAULTS["stop_negatives"], "--stop-negatives/--no-stop-negatives",
                                     help="The stop head also learns 'not done yet' on every page of failed "
                                          "training episodes.")
SET_OPTION = typer.Option([], "--set", metavar="KEY=VALUE", help="Any other TrainConfig setting, a dotted "
                          "path into its nested configs (e.g. --set induction.size_prior=0 --set replay_batch=10); "
                          "--print-config lists them all.")


def _slug(task: str) -> str:
    """A file-name-safe name for a task spec (``miniwob:login-user`` -> ``login-user``)."""
    name = task.removeprefix("miniwob:").removeprefix("site:")
    name = Path(name).stem if name.endswith(".json") else name
    return re.sub(r"[^A-Za-z0-9._-]+", "-", name).strip("-.") or "policy"


def _ray_config(backend: str, workers: int, pages_per_worker: int, cpus_per_worker: float,
                address: Optional[str]) -> RayBackendConfig | None:
    if backend not in BACKENDS:
        raise typer.BadParameter(f"--backend must be one of {', '.join(BACKENDS)}, not {backend!r}")
    if backend == "local":
        return None
    from webagent.training.ray_backend import RayBackendConfig

    return RayBackendConfig(workers=workers, pages_per_worker=pages_per_worker, cpus_per_worker=cpus_per_worker,
                            address=address)


def train_command(
    demos: Optional[Path] = typer.Option(None, "--demos", help="Folder of demos: webagent demos, or raw MiniWoB++ "
                                                               "recordings (imported on the fly)."),
    task: Optional[str] = typer.Option(None, "--task", help="miniwob:NAME, site:path/task.json or a URL "
                                                           "(default: the task the demos were recorded on)."),
    demos_limit: Optional[int] = typer.Option(None, "--demos-limit", help="Use at most this many successful demos "
                                              "(sorted by name; default: all). The paper used 10."),
    minutes: Optional[float] = typer.Option(10.0, "--minutes", help="Training wall-clock budget."),
    episodes: Optional[int] = typer.Option(None, "--episodes", help="Training episode budget."),
    workers: int = typer.Option(DEFAULTS["pages"], "--workers",
                                help="Parallel browser pages (--backend ray: Ray workers)."),
    seed: int = typer.Option(DEFAULTS["seed"], "--seed"),
    mode: str = typer.Option(DEFAULTS["mode"], "--mode", help=" | ".join(MODES)),
    out: Optional[Path] = typer.Option(None, "--out", help="Run folder (default: runs/<task>-<mode>)."),
    resume: bool = typer.Option(False, "--resume", help="Continue from the run folder's last checkpoint (an "
                                                        "error, changing nothing, when it has none)."),
    test_episodes: int = typer.Option(DEFAULTS["test_episodes"], "--test-episodes",
                                      help="Final test episodes (test-mode seeds)."),
    name: Optional[str] = typer.Option(None, "--name", help="Exported policy name (default: the task's name)."),
    neural_goal: str = NEURAL_GOAL_OPTION,
    network: str = typer.Option("narrow", "--network",
                                help=" | ".join(NETWORKS) + ": DOMnet's layer widths (wide: DOMnet 2's, "
                                     "slower per forward)"),
    utterance_keys: str = UTTERANCE_KEYS_OPTION,
    read_instruction: bool = READ_INSTRUCTION_OPTION,
    stop_negatives: bool = STOP_NEGATIVES_OPTION,
    settings: list[str] = SET_OPTION,
    print_config: bool = typer.Option(False, "--print-config", help="Print the run's whole TrainConfig as JSON and "
                                                                    "exit without training."),
    backend: str = BACKEND_OPTION,
    address: Optional[str] = ADDRESS_OPTION,
    pages_per_worker: int = PAGES_PER_WORKER_OPTION,
    cpus_per_worker: float = CPUS_PER_WORKER_OPTION,
) -> None:
    """Train a policy from demonstrations with workflow-guided exploration (or a baseline)."""
    from webagent.core.errors import WebAgentError
    from webagent.training.demo_source import select_demos

    _check_choices(mode, network, utterance_keys, neural_goal)
    if demos is None:
        raise typer.BadParameter("--demos DIR is required: every mode learns from demonstrations")
    try:
        selection = select_demos(demos, demos_limit)
        spec = task or selection.task
        if spec is None:
            raise typer.BadParameter("the demos do not name their task: pass --task")
        ray_config = _ray_config(backend, workers, pages_per_worker, cpus_per_worker, address)
        config = with_settings(TrainConfig(  # type: ignore[arg-type]
            task=spec, mode=mode, seed=seed, max_minutes=minutes, max_episodes=episodes, test_episodes=test_episodes,
            stop_negatives=stop_negatives, pages=ray_config.pages if ray_config is not None else workers,
            featurizer=FEATURIZER.model_copy(update={"goal_view": neural_goal, "utterance_keys": utterance_keys}),
            network=NETWORKS[network].model_copy(update={"read_instruction": read_instruction})), settings)
        if print_config:
            typer.echo(config.model_dump_json(indent=2))
            return
        goals = _report_selection(selection, demos_limit, config)
        run_dir = out or Path("runs") / f"{_slug(spec)}-{mode}"
        result = _train(config, selection.demos, run_dir, resume, ray_config, goals)
    except WebAgentError as error:
        console.print(f"[red]error:[/red] {markup_safe(error)}", highlight=False)
        raise typer.Exit(1) from None
    _report_and_export(result, selection, name or _slug(spec))


def _report_and_export(result: TrainResult, selection: Any, name: str) -> None:
    console.print(f"run folder: {markup_safe(result.out_dir)} (metrics.jsonl, curve.png, policy.pt)", highlight=False)
    if result.test is not None:
        console.print(str(result.test), highlight=False)
    demo_pages = [step.observation for demo in selection.demos for step in demo.steps]
    exported = export_run(result, name, {"demos": selection.files}, demo_pages)
    if exported is not None:
        console.print(f"exported policy: {markup_safe(exported)}", highlight=False)


def _check_choices(mode: str, network: str, utterance_keys: str, neural_goal: str) -> None:
    for option, value, choices in (("--mode", mode, MODES), ("--network", network, tuple(NETWORKS)),
                                   ("--utterance-keys", utterance_keys, get_args(UtteranceKeys)),
                                   ("--neural-goal", neural_goal, get_args(GoalView))):
        if value not in choices:
            raise typer.BadParameter(f"{option} must be one of {', '.join(choices)}, not {value!r}")


def _report_selection(selection: Any, demos_limit: Optional[int], config: TrainConfig) -> TaskGoals | None:
    """Say which demo files were skipped or left out, which goal kinds no demo shows and what trains; return the
    task's goals drawn for that (None when they could not be drawn), for the run to read its settings from."""
    for line in selection.skipped:
        console.print(f"  skipped {markup_safe(line)}", highlight=False)
    if selection.left_out:
        console.print(f"  [yellow]{selection.left_out} more demo files left out by --demos-limit "
                      f"{demos_limit}[/yellow]", highlight=False)
    goals = _report_goal_kinds(config, selection.demos)
    console.print(f"training {config.mode} on {markup_safe(config.task)} from {len(selection.demos)} demos",
                  highlight=False)
    return goals


def _report_goal_kinds(config: TrainConfig, demos: list) -> TaskGoals | None:
    """Which kinds of goal the task asks for that no demo shows: exploration meets those blind."""
    from webagent.core.errors import WebAgentError
    from webagent.training.task_probe import KIND_SAMPLE, draw_goals, uncovered_goal_kinds

    try:
        goals = asyncio.run(draw_goals(config.task, config.seeds))
    except WebAgentError as error:  # the run itself will say what is wrong with the task
        console.print(f"  could not draw the task's goals: {markup_safe(error)}", highlight=False)
        return None
    kinds, uncovered = asyncio.run(uncovered_goal_kinds(config.task, demos, goals))
    if len(kinds) > 1 or uncovered:
        line = f"  goal kinds in {KIND_SAMPLE} drawn goals: {len(kinds)}; " + (
            f"[yellow]no demo shows {len(uncovered)}[/yellow] (exploration meets them blind): "
            f"{markup_safe(', '.join(uncovered))}" if uncovered
            else "every one has a demo")
        console.print(line, highlight=False)
    return goals


def _train(config: TrainConfig, demos: list, run_dir: Path, resume: bool, ray_config: RayBackendConfig | None,
           goals: TaskGoals | None) -> TrainResult:
    """The training run, on Ray workers when asked; exported afterwards, once its results are safe and reported."""
    from webagent.training.checkpoint import require_checkpoint
    from webagent.training.wge import train

    if resume:
        require_checkpoint(run_dir)  # before Ray or a browser starts, and before anything is touched
    rollouts = None
    if ray_config is not None:
        from webagent.training.ray_backend import RayBackend

        from webagent.training.step_limits import demo_step_limit
        from webagent.training.task_probe import draw_goals
        from webagent.workflows.induction import induce_lattice

        goals = goals or asyncio.run(draw_goals(config.task, config.seeds))
        limit = config.max_steps or demo_step_limit([induce_lattice(d, config.induction) for d in demos],
                                                    goals.most_fields)
        rollouts = RayBackend.start(config.task, limit, config.seed, ray_config)
        console.print(f"rollouts on {ray_config.workers} Ray workers x {ray_config.pages_per_worker} pages",
                      highlight=False)
    try:
        return train(config, demos, run_dir, resume=resume, export_name=None, backend=rollouts, goals=goals)
    finally:
        if rollouts is not None:  # the loop closes it; this covers a run that failed before its loop started
            asyncio.run(rollouts.close())


def export_run(result: TrainResult, name: str, provenance: dict, demo_pages: list[Observation]) -> Path | None:
    """Export a finished run's DOMnet into its folder (models/, policies/), checked against torch on the demos'
    pages and the run's replayed ones. A failed export never costs the training: the run folder is left as it
    is, and the message says what differed and how to export again; the exit status is 1 all the same, so a
    script does not go on to use a policy that was not written."""
    from webagent.export import ExportError
    from webagent.runtime.selection import declared_sites
    from webagent.training.checkpoint import checkpoint_observations
    from webagent.training.wge import export_trained

    if result.neural is None:  # workflow_only: no network to export
        return None
    try:
        return export_trained(result, name, provenance, sites=declared_sites(result.config.task),
                              observations=[*demo_pages, *checkpoint_observations(result.out_dir)])
    except ExportError as error:
        again = f"webagent export {result.out_dir} --name {name} --models-dir {result.out_dir / 'models'} " \
                f"--policies-dir {result.out_dir / 'policies'}"
        kept = ", ".join(n for n in RUN_FILES if (result.out_dir / n).exists()) or "what it wrote"
        console.print(f"[red]error:[/red] the trained policy was not exported: {markup_safe(error)}\n"
                      f"Training itself finished and nothing of it is lost: {markup_safe(result.out_dir)} keeps "
                      f"{kept}. Export again with\n  {markup_safe(again)}\n(the same check runs there); meanwhile "
                      f"`webagent eval {markup_safe(result.out_dir)}` measures the "
                      "trained network in torch.", highlight=False, soft_wrap=True)
        raise typer.Exit(1) from None


def eval_command(
    policy: Path = typer.Argument(..., help="An exported policy (policies/NAME.json, run through ONNX), a trained "
                                            "network (policy.pt / best.pt) or a run folder."),
    task: Optional[str] = typer.Option(None, "--task", help="Task spec (default: the run folder's task)."),
    episodes: int = typer.Option(DEFAULTS["test_episodes"], "--episodes"),
    seed0: int = typer.Option(SEEDS.test0, "--seed0", help="First seed (test-mode seeds)."),
    workers: int = typer.Option(DEFAULTS["pages"], "--workers",
                                help="Parallel browser pages (--backend ray: Ray workers)."),
    max_steps: Optional[int] = typer.Option(None, "--max-steps", help="Episode step limit (default: a run "
                                            "folder's own, an exported policy's manifest, else 10)."),
    goal_check: bool = typer.Option(True, "--goal-check/--no-goal-check", help="An exported policy: refuse goals "
                                    "unlike its training goals, as `webagent run` does (a refused goal counts as a "
                                    "failure)."),
    failures: Optional[Path] = typer.Option(None, "--failures", help="Keep every failed episode in DIR/seed-N/ "
                                            "(goal, actions, targets, reward; an exported policy's screenshots and "
                                            "step log, a network's whole episode) and print where they cluster."),
    as_json: bool = typer.Option(False, "--json"),
    backend: str = BACKEND_OPTION,
    address: Optional[str] = ADDRESS_OPTION,
    pages_per_worker: int = PAGES_PER_WORKER_OPTION,
    cpus_per_worker: float = CPUS_PER_WORKER_OPTION,
) -> None:
    """Success rate (with a 95% interval) of a trained policy on fresh test-mode episodes."""
    from webagent.core.errors import WebAgentError
    from webagent.policies.neural_policy import NeuralPolicy
    from webagent.training.evaluate import evaluate

    weights = policy / "policy.pt" if policy.is_dir() else policy
    summary = _run_summary(policy)
    task = task or summary.get("config", {}).get("task")
    max_steps = max_steps or summary.get("step_limit")
    if task is None:
        raise typer.BadParameter("pass --task (only a run folder knows its task)")
    ray_config = _ray_config(backend, workers, pages_per_worker, cpus_per_worker, address)
    if policy.suffix == ".json" and ray_config is not None:
        raise typer.BadParameter("an exported policy is evaluated through the runtime's own loop on local pages; "
                                 "--backend ray evaluates a trained network (policy.pt, best.pt or a run folder)")
    if failures is not None and failures.exists() and any(failures.iterdir()):
        raise typer.BadParameter(f"--failures {failures}: not empty; give a new or empty folder (nothing in it "
                                 "is overwritten)")
    try:
        if policy.suffix == ".json":  # an exported policy: evaluate exactly what `webagent run` executes
            result = _evaluate_runs(policy, task, episodes, seed0, workers, failures, max_steps=max_steps,
                                    check_goal=goal_check)
        elif ray_config is None:
            result = evaluate(NeuralPolicy.load(weights, greedy=True), task, episodes, seed0, pages=workers,
                              max_steps=max_steps, failures=failures)
        else:
            result = asyncio.run(_evaluate_on_ray(NeuralPolicy.load(weights, greedy=True), task, episodes, seed0,
                                                  max_steps, ray_config, failures))
    except WebAgentError as error:
        console.print(f"[red]error:[/red] {markup_safe(error)}", highlight=False)
        raise typer.Exit(1) from None
    typer.echo(result.model_dump_json() if as_json else str(result))
    if failures is not None:
        _report_failures(failures, result.episodes, to_stderr=as_json)


def _report_failures(root: Path, episodes: int, to_stderr: bool) -> None:
    from webagent.core.failures import FailedEpisode, where_failures_cluster

    kept = [FailedEpisode.model_validate_json(path.read_text()) for path in sorted(root.glob("seed-*/failure.json"))]
    typer.echo(f"failures: {where_failures_cluster(kept, episodes)} (in {root})", err=to_stderr)


def _evaluate_runs(manifest: Path, task: str, episodes: int, seed0: int, pages: int, failures: Path | None = None,
                   **options: Any) -> EvalResult:
    """Runs of ``webagent run --task`` on the test seeds, measured as training measures episodes. ``options``:
    AsyncAgent.run's limits and checks."""
    import time

    from webagent.runtime import AsyncAgent
    from webagent.runtime.evaluation import run_seeds
    from webagent.training.evaluate import EvalResult

    agent = AsyncAgent.load(manifest)
    started = time.perf_counter()
    runs = asyncio.run(run_seeds(agent, task, range(seed0, seed0 + episodes), "test", pages, failures, **options))
    wins = [run.success for run in runs]
    return EvalResult.from_outcomes(wins, [1.0 if win else -1.0 for win in wins], task, "test", seed0,
                                    time.perf_counter() - started)


def _run_summary(policy: Path) -> dict[str, Any]:
    """The summary.json of the run a policy file or folder belongs to ({} for an exported policy or a lone file)."""
    folder = policy if policy.is_dir() else policy.parent
    path = folder / "summary.json"
    if policy.suffix == ".json" or not path.exists():
        return {}
    try:
        summary = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return {}
    return summary if isinstance(summary, dict) else {}


async def _evaluate_on_ray(policy: NeuralPolicy, task: str, episodes: int, seed0: int, max_steps: int | None,
                           ray_config: RayBackendConfig, failures: Path | None) -> EvalResult:
    """``evaluate`` with the episodes spread over Ray workers (same seeds and episode generators)."""
    from webagent.training.evaluate import evaluate_on
    from webagent.training.ray_backend import RayBackend
    from webagent.core.limits import DEFAULT_MAX_STEPS

    backend = RayBackend.start(task, max_steps or DEFAULT_MAX_STEPS, seed0, ray_config)
    try:
        return await evaluate_on(backend, policy, task, episodes, seed0, failures=failures)
    finally:
        await backend.close()
