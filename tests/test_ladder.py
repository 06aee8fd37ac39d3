"""The self-supervision ladder's mechanism (docs/ladder.md), on tiny clean simulator sequences.

* In the ladder's setting (N_g = 5, auto-masking), J_bimg with the true lens and the reference pose
  is lowest at the GT geometry: scaled, blurred and constant depths all cost more.
* Rung a's training (depth only: J_bimg + J_sm, true lens, reference pose) lowers J_bimg towards its
  value at GT and yields depth that beats a constant prediction on held-out frames.
"""

from __future__ import annotations

import pytest
import torch
from helpers import TINY, TINY_SEQUENCE_OVERRIDES, clean_sim_sequences, run_train

from depth360.data import GSSequenceDataset
from depth360.sim.landscape import VARIANTS, landscape, load_batch

SIZE = 64

#: The tiny preset with the clean domain's sequences written (what the ladder preset adds).
TINY_SEQUENCES = [
    *TINY,
    "+data.builtin.domains={sim:{write_sequences:true,frames:40,stride:1,reflection:0.0}}",
    "+data.builtin.kitti={enabled:false}",
]


@pytest.fixture(scope="module")
def sequences_root(sim_cache):
    train, _, _ = clean_sim_sequences(sim_cache, SIZE, frames=40)
    return train.root


def test_gt_is_the_clear_minimum_of_j_bimg(sequences_root):
    batch, lenses = load_batch(sequences_root, "train", SIZE, n_g=5, samples=12)
    vals = landscape(batch, lenses, automask=True)
    print("J_bimg landscape:", {k: round(v, 4) for k, v in vals.items()})
    for variant in VARIANTS[1:]:
        assert vals[variant] > 1.03 * vals["gt"], variant
    assert vals["constant"] > 1.15 * vals["gt"]


def test_true_lens_is_the_minimum_of_j_bimg_at_gt_geometry(sequences_root):
    """What makes lens learning possible: with the GT ranges and the reference pose, J_bimg is lower for
    the true lens than for lenses 1.8 degrees or more off, and the learned camera's start (7.6 degrees
    off) costs clearly more. At this test's 64 px a lens 0.6 degrees off (r x 0.99) is not resolved
    (within 1 % of the true lens's J_bimg); at the ladder's 128 px it costs +2.6 % (docs/lens.md)."""
    from depth360.sim.landscape import lens_landscape

    batch, lenses = load_batch(sequences_root, "train", SIZE, n_g=5, samples=12)
    vals = lens_landscape(batch, lenses)
    print("J_bimg lens landscape:", {k: (round(v, 4), round(e, 2)) for k, (v, e) in vals.items()})
    true, err = vals["true"]
    assert err < 0.05
    assert vals["start"][0] > 1.2 * true and vals["start"][1] > 5
    for name, (value, err) in vals.items():
        if err > 1.5:
            assert value > true, name
    assert abs(vals["r x0.99"][0] / true - 1) < 0.05


def test_both_source_frames_one_before_one_after_with_their_own_motion(sequences_root):
    """source_frames=both: a source on each side of the target, each with the reference motion that
    the paper's one-source draw gives for the same frame pair."""
    both = GSSequenceDataset(sequences_root, "train", (SIZE, SIZE), n_g=3, m_r=1, source_frames="both")
    one = GSSequenceDataset(sequences_root, "train", (SIZE, SIZE), n_g=3, m_r=1)
    seen_sides = 0
    for i in (0, 5, 20, len(both) - 1):
        torch.manual_seed(i)
        item = both[i]
        offsets = item["source_offsets"].tolist()
        assert item["sources"].shape == (2, 2, 3, SIZE, SIZE) and item["T_ref"].shape == (2, 4, 4)
        assert all(1 <= abs(o) <= 3 for o in offsets)
        _, pos = both.index[i]
        if 3 <= pos < len(both.sequences[both.index[i][0]].frames) - 3:
            assert offsets[0] < 0 < offsets[1]
            seen_sides += 1
        for s, offset in enumerate(offsets):
            for seed in range(200):  # the one-source draw that picked the same frame
                torch.manual_seed(seed)
                ref = one[i]
                if int(ref["source_offsets"][0]) == offset:
                    torch.testing.assert_close(item["T_ref"][s], ref["T_ref"][0])
                    torch.testing.assert_close(item["sources"][s], ref["sources"][0])
                    break
            else:
                raise AssertionError(f"no one-source draw picked offset {offset}")
    assert seen_sides >= 2
    with pytest.raises(ValueError, match="source_frames"):
        GSSequenceDataset(sequences_root, "train", (SIZE, SIZE), source_frames="three")


def _log_corr(pred: torch.Tensor, gt: torch.Tensor, valid: torch.Tensor) -> float:
    """Pearson correlation of log range over the valid pixels, per image, averaged."""
    out = []
    for p, g, v in zip(pred.flatten(0, 1), gt.flatten(0, 1), valid.flatten(0, 1)):
        x, y = p[v].log(), g[v].log()
        x, y = x - x.mean(), y - y.mean()
        out.append(float((x * y).sum() / (x.norm() * y.norm())))
    return sum(out) / len(out)


def test_rung_a_mechanism_depth_emerges_on_a_tiny_set(sim_cache, tmp_path):
    """Rung a's mechanism on the tiny clean sequences: J_bimg alone (true lens, reference pose, no GT)
    moves the network from its constant initial depth toward the GT geometry - J_bimg of its depth on
    training frames closes part of the gap between the constant and GT, and its log range correlates
    with GT's (the untrained network predicts a constant, correlation ~0)."""
    from depth360.inference import load_model
    from depth360.sim import ensure_builtin
    from depth360.sim.landscape import depth_variants, j_bimg

    overrides = [
        "+experiment=selfsup_oracle_pose",
        *TINY_SEQUENCES,
        "data.batch_size_real=4",
        "test=false",
        "trainer.max_steps=100",
        "trainer.val_check_interval=1.0",
        "trainer.check_val_every_n_epoch=5",  # epochs are 20 steps: one validation, at the end
        "trainer.log_every_n_steps=5",
    ]
    run_train(overrides, tmp_path / "rung_a", sim_cache)
    root = ensure_builtin("tiny", cache_dir=sim_cache, progress=False, **TINY_SEQUENCE_OVERRIDES).gs_sim_root
    batch, lenses = load_batch(root, "train", SIZE, n_g=5, samples=8)
    model = load_model(next((tmp_path / "rung_a").rglob("last.ckpt")))
    with torch.no_grad():
        pred = model.predict_eval_views(batch["target"])[0]
    valid = (batch["depth"] > 0) & (batch["range"] > 0) & batch["mask"]
    variants = depth_variants(batch["depth"], batch["range"], valid)
    cos = torch.where(valid, batch["depth"] / batch["range"].clamp_min(1e-9), torch.zeros_like(pred))
    j = {k: j_bimg(batch, lenses, variants[k], automask=True) for k in ("gt", "constant")}
    j["trained"] = j_bimg(batch, lenses, pred * cos, automask=True)
    corr = _log_corr(pred[:, :, 0], batch["range"][:, :, 0], valid[:, :, 0])
    print("J_bimg:", {k: round(v, 4) for k, v in j.items()}, "log-range correlation:", round(corr, 3))
    # Measured 2026-12-21 (checkpoints every 25 steps): gap closed 0.30, 0.26, 0.36, 0.52 at steps 25-100
    # and 0.58 at 150; r = 0.67, 0.78, 0.78, 0.80 and 0.76. At 100 steps: gt 0.0357, constant 0.0389,
    # trained 0.0372. At 80 steps it closed only 0.25 of the gap in one run (gt 0.0357, constant 0.0389,
    # trained 0.0381; r = 0.76): too near the bar to test on.
    assert j["trained"] < j["constant"] - 0.25 * (j["constant"] - j["gt"])
    assert corr > 0.5


#: Each rung: what its first step trains and whether it is evaluated median-scaled. Rungs b and d start
#: with f_pose alone on J_pose (model.optim.pose_warmup_steps); c and c' train every term at once.
RUNGS = {
    "selfsup_oracle_pose": ({"J_bimg", "J_sm"}, True),
    "selfsup_learned_pose": ({"J_pose"}, False),
    "selfsup_learned_camera": ({"J_pose"}, False),
    "selfsup_real_domain": ({"J_bimg", "J_sm", "J_pose", "J_fcl", "J_lbl"}, False),
    "selfsup_real_domain_wo_jfloor": ({"J_bimg", "J_sm", "J_pose"}, False),
}


@pytest.mark.parametrize("name", sorted(RUNGS))
def test_rung_runs_by_name(name, sim_cache, tmp_path):
    from helpers import compose_train

    terms, ms = RUNGS[name]
    cfg = compose_train([f"+experiment={name}"], tmp_path)
    assert cfg.report.table == "ladder" and cfg.report.median_scaled is ms
    assert cfg.data.lens_size == [128, 128] and cfg.data.n_g == 5 and cfg.loss.automask
    learns_lens = name == "selfsup_learned_camera"
    assert (
        cfg.camera.model == "known"
    ) is not learns_lens and "sim" not in cfg.data.train_sources  # no simulator GT
    warmup = cfg.model.optim.pose_warmup_steps
    assert (warmup > 0) is (name in ("selfsup_learned_pose", "selfsup_learned_camera"))
    assert warmup < cfg.trainer.max_steps
    # Rung d holds the lens until depth has structure (after the pose warm-up).
    assert (cfg.model.optim.camera_warmup_steps > warmup) is learns_lens
    overrides = [
        f"+experiment={name}",
        *TINY_SEQUENCES,
        "data.eval_batch_size=2",
        "trainer.fast_dev_run=true",
    ]
    results = run_train(overrides, tmp_path, sim_cache)
    assert {k.split("/", 1)[1] for k in results if k.startswith("train/J_")} == terms
    assert results["test/real/oracle/abs_rel"] <= 0.01
    # The lens's error is reported either way: ~0 for the true lens, the untrained start's 7.6 degrees
    # for rung d after one (camera-frozen) step.
    assert (results["test/real/camera/front/ray_err_median_deg"] > 5.0) is learns_lens
