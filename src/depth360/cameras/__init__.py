"""Camera models behind one interface (:class:`CameraModel`).

* :class:`AxisymmetricCamera` - the paper's learnable model (Part I + the concave surface).
* :class:`HalfSphereCamera` - the monodepth2 baseline's half-sphere model.
* :class:`PinholeCamera` - monodepth2's pinhole model.
* :class:`ParametricCamera` - the unified, extended unified and double-sphere fisheye models (the
  learnable parametric baselines, as in TRI's vidar).
* :class:`Lens` - exact calibrated lenses (equidistant, equisolid, stereographic, orthographic,
  pinhole, Kannala-Brandt / OpenCV fisheye) and :func:`axisymmetric_from_lens` to express them in
  the axisymmetric model; :func:`to_opencv_fisheye` exports a learned model back to OpenCV.
"""

from depth360.cameras.axisymmetric import AxisymmetricCamera, ray_height, surface_height, surface_lines
from depth360.cameras.base import CameraModel, in_image, pixel_grid, uv_to_pixel_index
from depth360.cameras.export import OpenCVFisheye, to_opencv_fisheye
from depth360.cameras.half_sphere import HalfSphereCamera
from depth360.cameras.known import axisymmetric_from_lens, lens_rays, max_ray_angle_error, ray_angle_error
from depth360.cameras.lenses import (
    FAMILIES,
    Lens,
    lenses_from_camera_json,
    normalised_to_pixel_K,
    pixels_to_normalised_K,
)
from depth360.cameras.parametric import (
    PARAM_NAMES,
    ParametricCamera,
    parametric_project,
    parametric_unproject,
)
from depth360.cameras.pinhole import PinholeCamera

__all__ = [
    "FAMILIES",
    "AxisymmetricCamera",
    "CameraModel",
    "HalfSphereCamera",
    "Lens",
    "OpenCVFisheye",
    "PARAM_NAMES",
    "ParametricCamera",
    "PinholeCamera",
    "axisymmetric_from_lens",
    "in_image",
    "lens_rays",
    "lenses_from_camera_json",
    "max_ray_angle_error",
    "normalised_to_pixel_K",
    "parametric_project",
    "parametric_unproject",
    "pixel_grid",
    "pixels_to_normalised_K",
    "ray_angle_error",
    "ray_height",
    "surface_height",
    "surface_lines",
    "to_opencv_fisheye",
    "uv_to_pixel_index",
]
