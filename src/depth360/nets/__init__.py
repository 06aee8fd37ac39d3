"""Depth, pose and camera networks.

* :class:`ResnetEncoder` - torchvision ResNet-18/34/50 feature extractor (5 maps, strides 2..32).
* :class:`DepthDecoder` - monodepth2's multi-scale sigmoid-disparity decoder;
  :func:`disp_to_depth` / :func:`depth_to_disp` map between disparity and depth.
* :class:`PoseDecoder`, :class:`PoseNet` - monodepth2's pose network on a stacked image pair.
* :class:`CameraHead` - the camera network ``f_cam``: encoder features -> the
  ``AxisymmetricCamera.from_network`` parameters; :func:`flip_params` for flip averaging.
"""

from depth360.nets.camera_head import CameraHead, flip_params
from depth360.nets.depth_decoder import NUM_CH_DEC, DepthDecoder, depth_to_disp, disp_to_depth
from depth360.nets.encoder import ENCODER_STRIDE, ResnetEncoder
from depth360.nets.layers import Conv3x3, ConvBlock, upsample2x
from depth360.nets.pose import PoseDecoder, PoseNet

__all__ = [
    "ENCODER_STRIDE",
    "NUM_CH_DEC",
    "CameraHead",
    "Conv3x3",
    "ConvBlock",
    "DepthDecoder",
    "PoseDecoder",
    "PoseNet",
    "ResnetEncoder",
    "depth_to_disp",
    "disp_to_depth",
    "flip_params",
    "upsample2x",
]
