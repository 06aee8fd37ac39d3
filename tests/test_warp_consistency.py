"""J_bimg ~ 0 when B's image is A's warped by the simulator's GT depth, pose and camera.

This runs J_bimg's own warp and blended loss (:func:`depth360.losses.image_loss`, eq. trans) on
simulator frames with the true lenses (as "known" axisymmetric cameras), the GT Z-depth of A and the
reference transform T_bar_AB from the velocities, and checks that a wrong pose, a wrong
depth or a wrong camera make it clearly worse.
"""

import pytest
import torch
from helpers import clean_sim_sequences

from depth360.losses import image_loss
from depth360.module import Depth360Module

SIZE = 64


@pytest.fixture(scope="module")
def frames(tmp_path_factory):
    train, sample, camera = clean_sim_sequences(tmp_path_factory.mktemp("warp_cache"), SIZE, frames=16)
    items = []
    for i in range(len(train)):
        item = sample(i)
        if abs(int(item["source_offsets"][0])) < 4:  # a wide baseline makes depth errors visible
            continue
        items.append(item)
        if len(items) == 3:
            break
    assert len(items) == 3
    batch = {k: torch.stack([it[k] for it in items]) for k in items[0]}
    return batch, camera


def j_bimg(module, batch, depth, T_AB, **weights):
    """J_bimg (sum over both target lenses) of GT-driven reconstructions, through the loss function the
    training step calls per scale (with the module's rig and blending)."""
    cams = module.camera(None, depth.shape[0], batch["flipped"])
    points = [cams[a].rays(SIZE, SIZE)[0] * depth[:, a] for a in range(2)]
    scored = [
        batch["mask"][:, a] & (batch["depth"][:, a] > 0) & cams[a].in_view(SIZE, SIZE) for a in range(2)
    ]
    warps = {"lens_transforms": [module.lens_transform(a) for a in range(2)], "source_lenses": [[0, 1]] * 2}
    result = image_loss(
        points, cams, T_AB, batch["sources"], batch["target"], batch["mask"], scored, **warps, **weights
    )
    return float(sum(result.per_lens))


def module_with(camera, cx_shift=0.0):
    known = {}
    for name in ("front", "back"):
        lens = dict(camera["lenses"][name]["lens"])
        lens["cx"] += cx_shift
        known[name] = lens
    return Depth360Module(lens_size=(SIZE, SIZE), camera={"model": "known", "known": known})


def test_blended_image_loss_vanishes_on_ground_truth(frames):
    batch, camera = frames
    m = module_with(camera)
    depth, T = batch["depth"], batch["T_ref"]
    l1 = {"ssim_weight": 0.0, "l1_weight": 1.0}
    with torch.no_grad():
        exact = j_bimg(m, batch, depth, T, **l1)
        exact_paper_weights = j_bimg(m, batch, depth, T)
        T_bad = T.clone()
        T_bad[..., 0, 3] += 0.15  # 15 cm sideways
        wrong_pose = j_bimg(m, batch, depth, T_bad, **l1)
        wrong_depth = j_bimg(m, batch, depth * 1.5, T, **l1)
        wrong_camera = j_bimg(module_with(camera, cx_shift=0.08), batch, depth, T, **l1)
        no_motion = j_bimg(m, batch, depth, torch.eye(4).expand_as(T), **l1)
        no_motion_paper_weights = j_bimg(m, batch, depth, torch.eye(4).expand_as(T))
    # Per lens: ~1 % mean absolute error of images in [0, 1] (bilinear resampling of textures).
    assert exact / 2 < 0.015
    # With monodepth2's weights (0.85 SSIM on 3x3 windows) resampling costs more, still well below
    # what the wrong (here: no) motion gives.
    assert exact_paper_weights / 2 < 0.05 and exact_paper_weights < 0.6 * no_motion_paper_weights
    for wrong in (wrong_pose, wrong_depth, wrong_camera, no_motion):
        assert wrong > 1.2 * exact
