"""The objective: promotion resumes the checkpoint; the similarity rule of Algorithm 1."""

from __future__ import annotations

from dataclasses import replace

from powder_codesign import ToolDesign, similarity
from powder_codesign.search import Objective, Registry


def test_promotion_spends_b_max_per_seed_in_total(tmp_path, tiny):
    config = replace(tiny, n_seeds=2, use_similarity=False)
    objective = Objective(config, tmp_path)
    design = ToolDesign.preset("config-2")
    for budget in config.rungs:  # 1, 3, 9
        record = objective(design, budget)
        assert record.status == "ok" and record.total_episodes == [budget, budget]
    assert [r.episodes for r in objective.registry] == [[1, 1], [2, 2], [6, 6]]
    assert objective.registry.episodes_spent() == 2 * config.b_max
    for seed in config.seeds:
        run = objective.training_run(tmp_path / "policies" / "scratch", design, seed)
        assert run.episodes == config.b_max
    assert objective(design, 3).index == 1  # a finished trial is not repeated
    assert len(Registry(tmp_path)) == 3


def test_similarity_rule(tmp_path, tiny, fake):
    config = replace(tiny, use_similarity=True, sigma=0.85, phi=0.33, b_max=27)
    objective = Objective(config, tmp_path)
    base = ToolDesign(1.0, 1.0, (0, 0, 0, 1, 1, 1, 1, 1, 1, 1, 1, 0, 0, 0))
    near = ToolDesign(1.05, 1.0, base.spikes)
    nearer = ToolDesign(1.01, 1.0, base.spikes)
    far = ToolDesign(1.5, 0.7, (1,) * 14)
    assert similarity(near, base) >= 0.85 > similarity(far, base)
    objective(base, 9)
    objective(near, 3)
    # donors must be trained to exactly b: nothing at 27, and `near` (at 3) is no donor at 9 or 1
    assert objective.plan(nearer, 27).donor is None and objective.plan(nearer, 1).donor is None
    assert objective.plan(far, 9).donor is None  # S < σ
    plan = objective.plan(nearer, 9)
    assert plan.donor.key == base.key and (plan.start, plan.target) == (0, 3)  # ⌈0.33·9⌉
    objective(near, 9)  # near now at 9 too: nearer takes the most similar donor
    sims = {d.key: similarity(nearer, d) for d in (base, near)}
    record = objective(nearer, 9)
    assert record.warm_start == max(sims, key=sims.get) and record.episodes == [3]
    assert record.warm_similarity == sims[record.warm_start]
    # near at 9 had `base` as donor too; its warm start used ⌈0.33·9⌉ = 3 episodes, not 9 − 3
    assert objective.registry.find(near.key, 9).episodes == [3]
    # without similarity, the same history gives plain training
    plain = Objective(replace(config, use_similarity=False), tmp_path / "plain")
    assert plain.plan(nearer, 9).donor is None and plain.plan(nearer, 9).target == 9


def test_warm_start_copies_the_donor_policy_trained_to_exactly_b(tmp_path, tiny):
    config = replace(tiny, use_similarity=True, sigma=0.5, phi=0.5)
    objective = Objective(config, tmp_path)
    donor, design = ToolDesign(), ToolDesign(1.05, 1.0)
    objective(donor, 3)
    objective(donor, 9)  # the donor moves on to 9: its policy at 3 is kept as a snapshot
    record = objective(design, 3)
    assert record.warm_start == donor.key and record.episodes == [2] and record.lineage == "warm-b3"
    run = objective.training_run(tmp_path / "policies" / "warm-b3", design, config.seed)
    assert run.state()["warm_start"].endswith(f"snapshots/b3/{donor.key}/seed-{config.seed}")
    promoted = objective(design, 9)  # the donor is at 9 as well: warm start again, ⌈0.5·9⌉ episodes
    assert (promoted.warm_start, promoted.episodes, promoted.lineage) == (donor.key, [5], "warm-b9")
    other = Objective(replace(config, use_similarity=False), tmp_path)
    assert other.plan(design, 27).start == 5  # without a donor a promotion continues the lineage


def test_a_warm_start_takes_the_donors_replay_buffer_unless_told_not_to(tmp_path, tiny):
    for donor_buffer in (True, False):
        config = replace(tiny, use_similarity=True, sigma=0.5, phi=0.5, donor_buffer=donor_buffer)
        objective = Objective(config, tmp_path / str(donor_buffer))
        donor, design = ToolDesign(), ToolDesign(1.05, 1.0)
        objective(donor, 3)
        record = objective(design, 3)
        assert record.warm_start == donor.key and record.episodes == [2]
        run = objective.training_run(tmp_path / str(donor_buffer) / "policies" / "warm-b3", design, config.seed)
        own = 2 * config.task.steps
        donors = objective.training_run(tmp_path / str(donor_buffer) / "policies" / "scratch", donor,
                                        config.seed).state()["transitions"]
        assert donors == 3 * config.task.steps
        assert run.state()["transitions"] == (donors + own if donor_buffer else own)
