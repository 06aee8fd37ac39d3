"""Export a learned axisymmetric camera to OpenCV's fisheye model (``cv2.fisheye``) and, by ray
alignment, to the UCM / EUCM / double-sphere models of Kalibr's camchain files (end of this file).

OpenCV's fisheye model maps a ray at angle ``theta`` from the axis to the distorted radius
``theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8)`` and then to pixels with
``K``. In the axisymmetric model a ray at angle ``theta`` lands at radius ``w(theta)`` of the XY
plane, and ``u = r_x (x - o_x)``. With ``theta_d = s w`` both are the same map, so

    ``s w(theta) - k1 theta^3 - k2 theta^5 - k3 theta^7 - k4 theta^9 = theta``

is linear in ``(s, k1..k4)``: a least-squares fit over the lens's angle range. Then, in pixels of a
``W x H`` image, ``fx = r_x W / (2 s)``, ``cx = (1 - r_x o_x) W / 2 - 0.5`` (OpenCV pixel centres at
integers) and likewise for y. The fit's quality is reported as the max ray-angle error between the
exported OpenCV model and the axisymmetric surface over the image circle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from depth360.cameras.axisymmetric import AxisymmetricCamera
from depth360.cameras.base import CameraModel
from depth360.cameras.lenses import Lens, kannala_brandt_monotone_limit, normalised_to_pixel_K
from depth360.cameras.parametric import PARAM_NAMES, ParametricCamera, initial_parameters


@dataclass
class OpenCVFisheye:
    """One lens in OpenCV fisheye form (pixel units) with the fit's error."""

    K: torch.Tensor  # (3, 3) float64
    D: torch.Tensor  # (4,) float64
    image_size: tuple[int, int]  # (H, W)
    max_theta_deg: float  # largest ray angle the fit covers
    max_error_deg: float  # max ray-angle error of the fit over [0, max_theta] (undistortion)
    rms_error_deg: float
    max_pixel_error: float  # max reprojection error in pixels (cv2.fisheye.projectPoints)

    def to_lens(self) -> Lens:
        h, w = self.image_size
        limit = 2 * math.degrees(kannala_brandt_monotone_limit(tuple(float(c) for c in self.D))) - 1e-6
        return Lens.opencv_fisheye(self.K, self.D, h, w, fov_deg=min(2 * self.max_theta_deg, limit))

    def to_dict(self) -> dict:
        return {
            "model": "opencv_fisheye",
            "image_height": self.image_size[0],
            "image_width": self.image_size[1],
            "K": self.K.tolist(),
            "D": self.D.tolist(),
            "max_theta_deg": self.max_theta_deg,
            "max_error_deg": self.max_error_deg,
            "rms_error_deg": self.rms_error_deg,
            "max_pixel_error": self.max_pixel_error,
        }


def _image_max_w(camera: AxisymmetricCamera, height: int, width: int) -> float:
    """Largest XY radius over the image square (capped at the rim)."""
    corners = torch.tensor([[-1.0, -1.0], [-1.0, 1.0], [1.0, -1.0], [1.0, 1.0]], dtype=torch.float64)
    xy = corners / camera.r.to(torch.float64) + camera.o.to(torch.float64)
    return min(1.0, float(torch.linalg.vector_norm(xy, dim=-1).max()))


def to_opencv_fisheye(
    camera: AxisymmetricCamera,
    image_size: tuple[int, int],
    *,
    max_theta_deg: float = 89.5,
    n_samples: int = 2000,
) -> list[OpenCVFisheye]:
    """Fit OpenCV fisheye ``(K, D)`` to each camera of the batch (e.g. ``[front, back]``).

    Args:
        camera: batch of axisymmetric cameras.
        image_size: ``(H, W)`` of the lens image in pixels (128 x 128 for one GS lens).
        max_theta_deg: upper bound of the fitted angle range (OpenCV divides by Z, so 90 degrees
            exactly is excluded); the range also stops where the image ends.
        n_samples: angle samples of the fit and of the error.
    """
    height, width = image_size
    out = []
    for i in range(camera.batch_size):
        cam = camera[i].to(torch.float64).with_lookup("active")
        w_img = _image_max_w(cam, height, width)
        w = torch.linspace(0.0, w_img, n_samples + 1, dtype=torch.float64)[1:].unsqueeze(0)
        theta = cam.ray_angle(w).squeeze(0)
        keep = theta <= math.radians(max_theta_deg)
        w, theta = w.squeeze(0)[keep], theta[keep]
        if theta.numel() < 10:
            raise ValueError("camera: too few rays below max_theta_deg to fit an OpenCV fisheye model")
        A = torch.stack([w, -(theta**3), -(theta**5), -(theta**7), -(theta**9)], dim=1)
        # Weight rows by dtheta/dw so the residual approximates an angle error.
        dtheta = torch.gradient(theta, spacing=(w,))[0].abs().clamp_min(1e-6)
        scale = 1.0 / (1.0 + dtheta)
        sol = torch.linalg.lstsq(A * scale[:, None], (theta * scale)[:, None]).solution.squeeze(1)
        s, k = float(sol[0]), sol[1:].clone()
        coeffs = tuple(float(c) for c in k)
        fov = min(2 * max_theta_deg, 2 * math.degrees(kannala_brandt_monotone_limit(coeffs)) - 1e-6)
        # Newton with clamping, as cv2.fisheye.undistortPoints: where the polynomial cannot reach a
        # radius it returns the closest ray it can, and that ray's error is what a user gets.
        # cv2.fisheye.undistortPoints clamps the distorted angle theta_d to pi / 2 first.
        theta_d = torch.clamp(s * w, max=math.pi / 2)
        theta_cv, _ = Lens("kannala_brandt", 1.0, 1.0, k=coeffs, fov_deg=fov).theta(theta_d)
        err = torch.rad2deg((theta_cv - theta).abs())
        rx, ry = (float(c) for c in cam.r[0])
        ox, oy = (float(c) for c in cam.o[0])
        t2 = theta * theta
        poly = theta * (1 + t2 * (k[0] + t2 * (k[1] + t2 * (k[2] + t2 * k[3]))))
        px_per_unit = max(rx * width, ry * height) / (2 * s)
        # Normalised focal lengths: u = r_x (theta_d cos(phi) / s - o_x).
        K = normalised_to_pixel_K(rx / s, ry / s, -rx * ox, -ry * oy, height, width)
        out.append(
            OpenCVFisheye(
                K=K,
                D=k,
                image_size=(height, width),
                max_theta_deg=float(torch.rad2deg(theta.max())),
                max_error_deg=float(err.max()),
                rms_error_deg=float(err.pow(2).mean().sqrt()),
                max_pixel_error=float(((poly - s * w).abs() * px_per_unit).max()),
            )
        )
    return out


# ---------------------------------------------------------------------------------------- parametric
#: Kalibr's names and parameter order for the models a learned lens is exported to (Kalibr's camchain
#: ``camera_model``: ``omni`` is Mei's unified model, UCM with ``xi = alpha / (1 - alpha)``).
KALIBR_MODELS = ("ds", "eucm", "omni", "equidistant")


@dataclass
class ParametricFit:
    """A UCM / EUCM / double-sphere model fitted to one learned lens, in normalised image units, with
    its ray-angle error against the learned surface over the lens's in-view pixels."""

    model: str  # ucm, eucm or ds
    params: dict[str, float]
    median_error_deg: float
    max_error_deg: float

    def camera(self) -> ParametricCamera:
        values = torch.tensor([[self.params[n] for n in PARAM_NAMES[self.model]]], dtype=torch.float64)
        return ParametricCamera(values, self.model)

    def to_dict(self) -> dict:
        return {
            "model": self.model,
            "normalised": dict(self.params),
            "median_error_deg": self.median_error_deg,
            "max_error_deg": self.max_error_deg,
        }


def _unit_rays(camera: CameraModel, size: int) -> tuple[torch.Tensor, torch.Tensor]:
    rays, valid = camera.rays(size, size)
    rays = rays[0].reshape(3, -1).T
    return rays / rays.norm(dim=1, keepdim=True), valid.reshape(-1)


def fit_parametric(
    camera: AxisymmetricCamera, model: str, *, size: int = 48, steps: int = 200, eval_size: int = 128
) -> ParametricFit:
    """Fit a UCM, EUCM or double-sphere model to one learned axisymmetric lens by ray alignment.

    The model's rays through a ``size x size`` grid are pulled onto the learned lens's rays (the mean
    ``1 - cos`` of the angle between them, over the pixels the learned lens sees; L-BFGS) from the centred
    mid-range start of :func:`~depth360.cameras.parametric.initial_parameters`; focal lengths, alpha
    and beta stay in their valid ranges by construction (exp / sigmoid). The error is measured on an
    ``eval_size`` grid.

    Args:
        camera: one axisymmetric camera (batch size 1).
        model: ``ucm``, ``eucm`` or ``ds``.
    """
    if model not in PARAM_NAMES:
        raise ValueError(f"model: expected one of {sorted(PARAM_NAMES)}, got {model!r}")
    if camera.batch_size != 1:
        raise ValueError(f"camera: expected one lens (batch size 1), got {camera.batch_size}")
    target = camera.to(torch.float64).with_lookup("active")
    true_rays, seen = _unit_rays(target, size)
    if int(seen.sum()) < 16:
        raise ValueError("camera: too few in-view pixels to fit a parametric model")
    names = PARAM_NAMES[model]
    initial = torch.tensor(initial_parameters(model), dtype=torch.float64)
    raw = torch.zeros(len(names), dtype=torch.float64, requires_grad=True)

    def params() -> torch.Tensor:
        cols = []
        for i, name in enumerate(names):
            if name in ("fx", "fy", "beta"):
                cols.append(initial[i] * torch.exp(raw[i]))
            elif name == "alpha":
                cols.append(torch.sigmoid(torch.logit(initial[i]) + raw[i]))
            else:
                cols.append(initial[i] + raw[i])
        return torch.stack(cols).unsqueeze(0)

    opt = torch.optim.LBFGS([raw], lr=1.0, max_iter=steps, line_search_fn="strong_wolfe")

    def closure() -> torch.Tensor:
        opt.zero_grad()
        rays, _ = _unit_rays(ParametricCamera(params(), model), size)
        loss = (1.0 - (rays * true_rays).sum(1))[seen].mean()
        loss.backward()
        return loss

    opt.step(closure)
    with torch.no_grad():
        fitted = ParametricCamera(params(), model)
        true_rays, seen = _unit_rays(target, eval_size)
        rays, _ = _unit_rays(fitted, eval_size)
        err = torch.rad2deg(torch.acos((rays * true_rays).sum(1).clamp(-1.0, 1.0)))[seen]
    return ParametricFit(
        model=model,
        params={n: float(v) for n, v in zip(names, fitted.params[0])},
        median_error_deg=float(err.median()),
        max_error_deg=float(err.max()),
    )


def kalibr_camera(
    fit: ParametricFit | OpenCVFisheye, image_size: tuple[int, int], model: str, topic: str
) -> dict:
    """One camera of a Kalibr camchain (pixel units of an ``(H, W)`` image; pixel centres at integers).

    ``model``: ``ds`` (intrinsics ``[xi, alpha, fu, fv, pu, pv]``), ``eucm`` (``[alpha, beta, fu, fv,
    pu, pv]``), ``omni`` (Mei, ``[xi, fu, fv, pu, pv]``, from a UCM fit) or ``equidistant`` (Kalibr's
    ``pinhole`` + ``equidistant`` distortion, the OpenCV fisheye export's ``K``, ``D``).
    """
    h, w = int(image_size[0]), int(image_size[1])
    entry: dict = {"distortion_model": "none", "distortion_coeffs": []}
    if model == "equidistant":
        if not isinstance(fit, OpenCVFisheye):
            raise ValueError("equidistant: expected the OpenCV fisheye export of the lens")
        K = fit.K
        entry = {
            "camera_model": "pinhole",
            "intrinsics": [float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2])],
            "distortion_model": "equidistant",
            "distortion_coeffs": [float(c) for c in fit.D],
            "max_ray_angle_error_deg": fit.max_error_deg,
        }
    else:
        expected = {"ds": "ds", "eucm": "eucm", "omni": "ucm"}.get(model)
        if expected is None:
            raise ValueError(f"model: expected one of {list(KALIBR_MODELS)}, got {model!r}")
        if not isinstance(fit, ParametricFit) or fit.model != expected:
            raise ValueError(f"{model}: expected a {expected} fit of the lens")
        p = fit.params
        K = normalised_to_pixel_K(p["fx"], p["fy"], p["cx"], p["cy"], h, w)
        fu, fv, pu, pv = float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2])
        if model == "ds":
            intrinsics = [p["xi"], p["alpha"], fu, fv, pu, pv]
        elif model == "eucm":
            intrinsics = [p["alpha"], p["beta"], fu, fv, pu, pv]
        else:  # UCM (alpha) -> Mei (xi): u = f / (1 - alpha) * x / (z + xi |p|), xi = alpha / (1 - alpha)
            a = p["alpha"]
            intrinsics = [a / (1.0 - a), fu / (1.0 - a), fv / (1.0 - a), pu, pv]
        entry = {
            "camera_model": model,
            "intrinsics": [float(v) for v in intrinsics],
            **entry,
            "max_ray_angle_error_deg": fit.max_error_deg,
            "median_ray_angle_error_deg": fit.median_error_deg,
        }
    return {**entry, "resolution": [w, h], "rostopic": topic}
