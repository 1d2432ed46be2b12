"""A smoke run's TensorBoard events, read back with TensorBoard's own reader."""

from __future__ import annotations

import pytest
from hydra import compose, initialize_config_dir
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from robust_ac.paths import CONFIG_DIR
from robust_ac.trainer import train

# the tags docs/reference/outputs.md documents; every logged step carries all of them
DOCUMENTED_SCALARS = ["robust/worst_case_J", "robust/nominal_J", "robust/J_star",
                      "robust/normalized_score", "losses/grad_norm", "charts/iterations_per_s"]
HPARAMS_TAG = "hyperparameters/text_summary"  # SummaryWriter.add_text("hyperparameters", ...)


@pytest.fixture(scope="module")
def events(tmp_path_factory: pytest.TempPathFactory) -> EventAccumulator:
    run_dir = tmp_path_factory.mktemp("tb_run")
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        cfg = compose(config_name="config", overrides=[
            "algo=rpg", "iterations=20", "log_every=5", "progress=false", "seed=4"])
    train(cfg, run_dir)
    acc = EventAccumulator(str(run_dir / "tb"), size_guidance={"scalars": 0, "tensors": 0})
    acc.Reload()
    return acc


@pytest.mark.parametrize("tag", DOCUMENTED_SCALARS)
def test_documented_scalar_is_logged(events: EventAccumulator, tag: str) -> None:
    assert tag in events.Tags()["scalars"], sorted(events.Tags()["scalars"])
    steps = [e.step for e in events.Scalars(tag)]
    assert steps == sorted(set(steps)), "one value per step"
    assert {5, 10, 15, 20} <= set(steps)


def test_evaluation_is_logged_at_step_0(events: EventAccumulator) -> None:
    assert events.Scalars("robust/worst_case_J")[0].step == 0


def test_hyperparameters_text(events: EventAccumulator) -> None:
    assert HPARAMS_TAG in events.Tags()["tensors"], events.Tags()
    (event,) = events.Tensors(HPARAMS_TAG)
    text = event.tensor_proto.string_val[0].decode()
    assert text.startswith("|param|value|")
    for row in ("|algo.name|rpg|", "|seed|4|", "|R|0.15|", "|iterations|20|"):
        assert row in text, text


ACTOR_CRITIC_SCALARS = ["losses/value_loss", "losses/critic_sup_error", "robust/B_norm",
                        "robust/D_norm", "charts/SPS"]


def test_actor_critic_tags(tmp_path_factory: pytest.TempPathFactory) -> None:
    run_dir = tmp_path_factory.mktemp("tb_ac")
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        cfg = compose(config_name="config", overrides=[
            "algo=robust_ac", "iterations=4", "log_every=2", "progress=false",
            "env.n_states=5", "env.n_actions=3", "algo.critic_steps=2", "algo.pairs=4",
            "algo.td_batch=8"])
    train(cfg, run_dir)
    acc = EventAccumulator(str(run_dir / "tb"), size_guidance={"scalars": 0})
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    missing = [t for t in DOCUMENTED_SCALARS + ACTOR_CRITIC_SCALARS if t not in tags]
    assert not missing, f"{missing} not logged; logged: {sorted(tags)}"
