"""The camera model learns the true lens from photometric consistency alone.

On clean simulator sequences, with the GT depth of A and the reference transform from the velocities,
minimising J_bimg over the camera network's outputs alone (one camera per lens, starting from the
mid-range initial lens) must converge to the simulator's true off-centre 190-degree lenses: this is the
paper's central claim, measured in ray-angle error over the image circle.
"""

import pytest
import torch
from helpers import clean_sim_sequences

from depth360.cameras import AxisymmetricCamera, Lens
from depth360.losses import min_reprojection_loss, photometric_error
from depth360.metrics import camera_errors
from depth360.module import Depth360Module

SIZE = 64


@pytest.fixture(scope="module")
def sequences(sim_cache):
    train, sample, camera = clean_sim_sequences(sim_cache, SIZE, frames=40)
    # ~27 views: with a dozen the surface near the 90-degree rim is under-determined and drifts.
    items = [sample(i) for i in range(0, len(train), 3)]
    batch = {k: torch.stack([it[k] for it in items]) for k in items[0]}
    lenses = [Lens.from_dict(camera["lenses"][name]["lens"]) for name in ("front", "back")]
    return batch, lenses


def test_j_bimg_recovers_the_true_lens(sequences):
    batch, lenses = sequences
    b = batch["target"].shape[0]
    warp = Depth360Module(lens_size=(SIZE, SIZE))  # its warps and T_fb; no network is used
    logits = torch.zeros(2, 2 * 32 + 4, requires_grad=True)  # sigmoid(0) = 0.5: the initial camera
    opt = torch.optim.Adam([logits], lr=1e-2)

    def cameras():
        params = torch.sigmoid(logits)
        return [AxisymmetricCamera.from_network(params[lens : lens + 1].expand(b, -1)) for lens in range(2)]

    def errors(cams):
        return [camera_errors(c[0], lens, 128) for c, lens in zip(cams, lenses)]

    with torch.no_grad():
        before = errors(cameras())
    for _ in range(100):
        cams = cameras()
        points = [cams[a].rays(SIZE, SIZE)[0] * batch["depth"][:, a] for a in range(2)]
        recon, valid = warp.reconstructions(points, cams, batch["T_ref"], batch["sources"], batch["mask"])
        loss = 0.0
        for a in range(2):
            err = torch.cat([photometric_error(recon[:, a, r], batch["target"][:, a]) for r in range(2)], 1)
            scored = batch["mask"][:, a] & (batch["depth"][:, a] > 0) & cams[a].in_view(SIZE, SIZE)
            loss = loss + min_reprojection_loss(err, valid[:, a, :, 0], scored)[0]
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        after = errors(cameras())
    print(f"camera recovery: before {before}, after {after}")  # shown with -s (the README's figures)
    for lens_before, lens_after in zip(before, after):
        assert lens_before["ray_err_median_deg"] > 5.0  # the initial lens is far from the truth
        assert lens_after["ray_err_median_deg"] < 1.0
        assert lens_after["ray_err_max_deg"] < 2.0
    # The off-centre principal points are found (true o = -c / r: front (-0.020, 0.015)).
    o_front = cameras()[0].o[0]
    assert float(o_front[0]) < -0.005 and float(o_front[1]) > 0.005
