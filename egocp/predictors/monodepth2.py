"""MonoDepth2 (Godard et al., ICCV 2019) in plain torch: ResNet-18 encoder + depth decoder.

The modules, their attribute names and therefore their ``state_dict`` keys follow the
reference implementation (``networks/resnet_encoder.py``, ``networks/depth_decoder.py``,
``layers.py`` of github.com/nianticlabs/monodepth2), so that the released checkpoints
``encoder.pth`` and ``depth.pth`` (for example ``mono_640x192``) load without renaming.
torchvision is not used (it cannot be installed beside the pinned torch): the ResNet-18 is
written out here with torchvision's module names.

Checkpoint layout
-----------------
``encoder.pth`` is the ``state_dict`` of :class:`ResnetEncoder` (every key starts with
``encoder.``: ``encoder.conv1.weight``, ``encoder.bn1.running_var``,
``encoder.layer1.0.conv1.weight``, ``encoder.layer2.0.downsample.0.weight``, ...,
``encoder.layer4.1.bn2.running_var``, ``encoder.fc.weight``) plus three non-tensor entries
written by the reference trainer: ``height``, ``width`` (the input size the network was
trained at) and ``use_stereo``. ``encoder.fc`` is torchvision's ImageNet classifier, kept
in the reference checkpoints although depth never uses it; it is part of the module here
so that the layouts match key for key.

``depth.pth`` is the ``state_dict`` of :class:`DepthDecoder`. The reference decoder keeps
its layers in an ``OrderedDict`` keyed ``("upconv", i, j)`` / ``("dispconv", s)`` and
registers them as ``nn.ModuleList(list(convs.values()))`` named ``decoder``, so the keys are
positional: ``decoder.0`` .. ``decoder.9`` are the ConvBlocks ``("upconv", 4, 0)``,
``("upconv", 4, 1)``, ``("upconv", 3, 0)``, ..., ``("upconv", 0, 1)`` (each
``decoder.N.conv.conv.weight`` / ``.bias``: ConvBlock -> Conv3x3 -> Conv2d) and
``decoder.10`` .. ``decoder.13`` the Conv3x3 ``("dispconv", 0)`` .. ``("dispconv", 3)``
(``decoder.N.conv.weight`` / ``.bias``): 28 tensors in all (:func:`expected_keys`).

Numerics as in the reference: the encoder normalises its input ``(x - 0.45) / 0.225``
(x: RGB in [0, 1]); 3x3 convolutions use reflection padding; ELU after each ConvBlock;
nearest-neighbour x2 upsampling; a sigmoid gives the disparity at scales 0..3; depth is
``1 / (1/max_depth + (1/min_depth - 1/max_depth) * disp)`` (:func:`disp_to_depth`,
min 0.1, max 100). The input height and width must be multiples of 32 (five stride-2
stages, then upsampling and skip concatenation).

Loading uses ``torch.load(..., weights_only=True)``: a checkpoint that needs arbitrary
unpickling (a saved Python object) is refused instead of executed.
"""

from __future__ import annotations

from egocp._extras import needs

needs("torch", extra="vision", what="egocp.predictors.monodepth2")   # one line naming the extra, not a bare error

import pickle
import re
from collections import OrderedDict
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

__all__ = ["ResnetEncoder", "DepthDecoder", "MonoDepth2", "disp_to_depth", "load_monodepth2",
           "expected_keys", "NUM_CH_ENC", "NUM_CH_DEC", "ENCODER_META_KEYS", "WEIGHT_FILES"]

#: Channels of the five encoder feature maps (ResNet-18/34).
NUM_CH_ENC = (64, 64, 128, 256, 512)
#: Channels of the five decoder stages.
NUM_CH_DEC = (16, 32, 64, 128, 256)
#: Non-tensor entries the reference trainer adds to ``encoder.pth``.
ENCODER_META_KEYS = ("height", "width", "use_stereo")
#: File names inside a weights directory.
WEIGHT_FILES = ("encoder.pth", "depth.pth")


# -- encoder: ResNet-18 with torchvision's module names -----------------------------------
class BasicBlock(nn.Module):
    """torchvision's ResNet BasicBlock (two 3x3 convs, identity or 1x1 projection shortcut)."""

    expansion = 1

    def __init__(self, inplanes: int, planes: int, stride: int = 1, downsample: nn.Module | None = None):
        super().__init__()
        self.conv1 = nn.Conv2d(inplanes, planes, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(planes)
        self.relu = nn.ReLU(inplace=True)
        self.conv2 = nn.Conv2d(planes, planes, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(planes)
        self.downsample = downsample
        self.stride = stride

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        identity = x if self.downsample is None else self.downsample(x)
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        return self.relu(out + identity)


class ResNet18(nn.Module):
    """torchvision ``resnet18`` (same attribute names, so the same ``state_dict`` keys)."""

    def __init__(self, num_classes: int = 1000):
        super().__init__()
        self.inplanes = 64
        self.conv1 = nn.Conv2d(3, 64, 7, 2, 3, bias=False)
        self.bn1 = nn.BatchNorm2d(64)
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(kernel_size=3, stride=2, padding=1)
        self.layer1 = self._make_layer(64, 2)
        self.layer2 = self._make_layer(128, 2, stride=2)
        self.layer3 = self._make_layer(256, 2, stride=2)
        self.layer4 = self._make_layer(512, 2, stride=2)
        self.avgpool = nn.AdaptiveAvgPool2d((1, 1))
        self.fc = nn.Linear(512, num_classes)
        for m in self.modules():  # torchvision's initialisation
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
            elif isinstance(m, nn.BatchNorm2d):
                nn.init.constant_(m.weight, 1)
                nn.init.constant_(m.bias, 0)

    def _make_layer(self, planes: int, blocks: int, stride: int = 1) -> nn.Sequential:
        downsample = None
        if stride != 1 or self.inplanes != planes:
            downsample = nn.Sequential(nn.Conv2d(self.inplanes, planes, 1, stride, bias=False),
                                       nn.BatchNorm2d(planes))
        layers = [BasicBlock(self.inplanes, planes, stride, downsample)]
        self.inplanes = planes
        layers += [BasicBlock(planes, planes) for _ in range(1, blocks)]
        return nn.Sequential(*layers)


class ResnetEncoder(nn.Module):
    """MonoDepth2's encoder: the five ResNet-18 feature maps of a normalised RGB image.

    ``forward(x)`` takes ``x`` (B, 3, H, W) RGB in [0, 1] (H, W multiples of 32) and returns
    the list of features at strides 2, 4, 8, 16, 32 with :data:`NUM_CH_ENC` channels.
    """

    def __init__(self):
        super().__init__()
        self.num_ch_enc = np.array(NUM_CH_ENC)
        self.encoder = ResNet18()

    def forward(self, input_image: torch.Tensor) -> list:
        e = self.encoder
        x = (input_image - 0.45) / 0.225
        x = e.bn1(e.conv1(x))
        features = [e.relu(x)]
        features.append(e.layer1(e.maxpool(features[-1])))
        features.append(e.layer2(features[-1]))
        features.append(e.layer3(features[-1]))
        features.append(e.layer4(features[-1]))
        return features


# -- decoder ------------------------------------------------------------------------------
class Conv3x3(nn.Module):
    """Reflection-padded 3x3 convolution (``layers.Conv3x3``: attributes ``pad``, ``conv``)."""

    def __init__(self, in_channels: int, out_channels: int, use_refl: bool = True):
        super().__init__()
        self.pad = nn.ReflectionPad2d(1) if use_refl else nn.ZeroPad2d(1)
        self.conv = nn.Conv2d(int(in_channels), int(out_channels), 3)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.conv(self.pad(x))


class ConvBlock(nn.Module):
    """Conv3x3 followed by ELU (``layers.ConvBlock``: attributes ``conv``, ``nonlin``)."""

    def __init__(self, in_channels: int, out_channels: int):
        super().__init__()
        self.conv = Conv3x3(in_channels, out_channels)
        self.nonlin = nn.ELU(inplace=True)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.nonlin(self.conv(x))


def upsample(x: torch.Tensor) -> torch.Tensor:
    """Nearest-neighbour x2 upsampling (``layers.upsample``)."""
    return F.interpolate(x, scale_factor=2, mode="nearest")


class DepthDecoder(nn.Module):
    """MonoDepth2's depth decoder: disparity (sigmoid, in (0, 1)) at scales 0..3.

    ``forward(features)`` returns ``{("disp", s): (B, 1, H / 2**s, W / 2**s)}``.
    """

    def __init__(self, num_ch_enc=NUM_CH_ENC, scales=range(4), num_output_channels: int = 1,
                 use_skips: bool = True):
        super().__init__()
        self.num_output_channels = num_output_channels
        self.use_skips = use_skips
        self.upsample_mode = "nearest"
        self.scales = list(scales)
        self.num_ch_enc = np.array(num_ch_enc)
        self.num_ch_dec = np.array(NUM_CH_DEC)
        self.convs = OrderedDict()
        for i in range(4, -1, -1):
            num_ch_in = self.num_ch_enc[-1] if i == 4 else self.num_ch_dec[i + 1]
            self.convs[("upconv", i, 0)] = ConvBlock(num_ch_in, self.num_ch_dec[i])
            num_ch_in = self.num_ch_dec[i]
            if self.use_skips and i > 0:
                num_ch_in += self.num_ch_enc[i - 1]
            self.convs[("upconv", i, 1)] = ConvBlock(num_ch_in, self.num_ch_dec[i])
        for s in self.scales:
            self.convs[("dispconv", s)] = Conv3x3(self.num_ch_dec[s], self.num_output_channels)
        # registered positionally, as in the reference: decoder.0 .. decoder.13
        self.decoder = nn.ModuleList(list(self.convs.values()))
        self.sigmoid = nn.Sigmoid()

    def forward(self, input_features: list) -> dict:
        outputs = {}
        x = input_features[-1]
        for i in range(4, -1, -1):
            x = self.convs[("upconv", i, 0)](x)
            x = [upsample(x)]
            if self.use_skips and i > 0:
                x += [input_features[i - 1]]
            x = torch.cat(x, 1)
            x = self.convs[("upconv", i, 1)](x)
            if i in self.scales:
                outputs[("disp", i)] = self.sigmoid(self.convs[("dispconv", i)](x))
        return outputs


def disp_to_depth(disp, min_depth: float = 0.1, max_depth: float = 100.0):
    """Sigmoid disparity to ``(scaled_disp, depth)`` as in the reference ``layers.disp_to_depth``.

    Depth lies in ``[min_depth, max_depth]``; its unit is the training set's (metres for
    KITTI) only up to the unknown scale of monocular training.
    """
    min_disp = 1.0 / max_depth
    max_disp = 1.0 / min_depth
    scaled_disp = min_disp + (max_disp - min_disp) * disp
    return scaled_disp, 1.0 / scaled_disp


class MonoDepth2(nn.Module):
    """Encoder + decoder with the input size of the checkpoint.

    Parameters
    ----------
    height, width : int
        Network input size (multiples of 32), stored in ``encoder.pth``.
    min_depth, max_depth : float
        Range of :func:`disp_to_depth`.
    """

    def __init__(self, height: int = 192, width: int = 640, min_depth: float = 0.1, max_depth: float = 100.0):
        super().__init__()
        if height % 32 or width % 32 or height <= 0 or width <= 0:
            raise ValueError(f"MonoDepth2 input size must be positive multiples of 32, got {width}x{height}")
        self.height, self.width = int(height), int(width)
        self.min_depth, self.max_depth = float(min_depth), float(max_depth)
        self.encoder = ResnetEncoder()
        self.depth = DepthDecoder(self.encoder.num_ch_enc)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Scale-0 disparity (B, 1, height, width) of RGB in [0, 1] at the network size."""
        return self.depth(self.encoder(x))[("disp", 0)]

    @torch.no_grad()
    def predict_depth(self, rgb: np.ndarray) -> np.ndarray:
        """Depth (H, W) float32 of one RGB uint8 image (H, W, 3), in network units.

        The image is resized to the network size (area / cubic interpolation), the
        scale-0 disparity is resized back to (H, W) bilinearly (as the reference
        ``test_simple.py`` does) and converted with :func:`disp_to_depth`.
        """
        import cv2

        rgb = np.asarray(rgb)
        if rgb.ndim != 3 or rgb.shape[2] != 3:
            raise ValueError(f"MonoDepth2: expected an RGB image (H, W, 3), got shape {rgb.shape}")
        H, W = rgb.shape[:2]
        interp = cv2.INTER_AREA if (W > self.width and H > self.height) else cv2.INTER_CUBIC
        small = cv2.resize(rgb, (self.width, self.height), interpolation=interp)
        x = torch.from_numpy(np.ascontiguousarray(small)).float().div_(255.0).permute(2, 0, 1)[None]
        p = next(self.parameters())
        x = x.to(device=p.device, dtype=p.dtype)
        disp = self(x)
        disp = F.interpolate(disp, (H, W), mode="bilinear", align_corners=False)
        _, depth = disp_to_depth(disp, self.min_depth, self.max_depth)
        return depth[0, 0].float().cpu().numpy()

    # checkpoints -----------------------------------------------------------------------
    def encoder_checkpoint(self, use_stereo: bool = False) -> dict:
        """``encoder.pth`` content as the reference trainer writes it (tensors + meta)."""
        sd = dict(self.encoder.state_dict())
        sd.update(height=self.height, width=self.width, use_stereo=bool(use_stereo))
        return sd

    def decoder_checkpoint(self) -> dict:
        """``depth.pth`` content (the decoder's ``state_dict``)."""
        return dict(self.depth.state_dict())

    def save(self, folder, use_stereo: bool = False) -> None:
        """Write ``encoder.pth`` and ``depth.pth`` in the reference layout."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        torch.save(self.encoder_checkpoint(use_stereo), folder / "encoder.pth")
        torch.save(self.decoder_checkpoint(), folder / "depth.pth")


def expected_keys() -> dict:
    """``{"encoder.pth": [...], "depth.pth": [...]}``: the tensor keys of each checkpoint."""
    m = MonoDepth2(64, 64)
    return {"encoder.pth": list(m.encoder.state_dict()), "depth.pth": list(m.depth.state_dict())}


def _load_state(path: Path) -> dict:
    if not path.is_file():
        raise FileNotFoundError(f"MonoDepth2 weights: {path} not found")
    try:
        obj = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError:
        raise ValueError(f"MonoDepth2 weights: {path} is refused by torch.load(weights_only=True): it holds "
                         f"pickled Python objects, not a state_dict of tensors. egocp never unpickles "
                         f"arbitrary objects; re-save the checkpoint as a plain state_dict "
                         f"(torch.save(model.state_dict(), ...))") from None
    except Exception as exc:  # truncated or not a torch file at all
        first = re.sub(r"\x1b\[[0-9;]*m", "", str(exc)).strip().splitlines()
        raise ValueError(f"MonoDepth2 weights: {path} could not be read with torch.load(weights_only=True) "
                         f"({type(exc).__name__}: {first[0] if first else ''})") from None
    if not isinstance(obj, dict):
        raise ValueError(f"MonoDepth2 weights: {path} holds a {type(obj).__name__}, not a state_dict")
    return obj


def _optional(key: str) -> bool:
    """Keys whose absence is tolerated: they do not change the depth output.

    BatchNorm's ``num_batches_tracked`` (absent from checkpoints written by torch < 0.4.1)
    and the unused ImageNet classifier ``encoder.fc.*``. Extra keys are never tolerated.
    """
    return key.endswith("num_batches_tracked") or key.startswith("encoder.fc.")


def _check_and_load(module: nn.Module, sd: dict, path: Path) -> None:
    want = module.state_dict()
    missing = [k for k in want if k not in sd and not _optional(k)]
    unexpected = [k for k in sd if k not in want]
    if missing or unexpected:
        parts = []
        if missing:
            parts.append(f"missing {len(missing)} key(s) {missing[:5]}{' ...' if len(missing) > 5 else ''}")
        if unexpected:
            parts.append(f"unexpected {len(unexpected)} key(s) {unexpected[:5]}"
                         f"{' ...' if len(unexpected) > 5 else ''}")
        raise ValueError(f"MonoDepth2 weights: {path} does not match the MonoDepth2 ResNet-18 layout: "
                         + "; ".join(parts))
    bad = [k for k in sd if not isinstance(sd[k], torch.Tensor) or sd[k].shape != want[k].shape]
    if bad:
        k = bad[0]
        got = tuple(sd[k].shape) if isinstance(sd[k], torch.Tensor) else type(sd[k]).__name__
        raise ValueError(f"MonoDepth2 weights: {path}: key {k!r} has shape {got}, expected "
                         f"{tuple(want[k].shape)} ({len(bad)} mismatching key(s))")
    full = {k: sd.get(k, want[k]) for k in want}
    module.load_state_dict(full, strict=True)


def load_monodepth2(weights_dir, device: str = "cpu", min_depth: float = 0.1,
                    max_depth: float = 100.0) -> MonoDepth2:
    """Build :class:`MonoDepth2` from ``<weights_dir>/encoder.pth`` and ``depth.pth``.

    Both files are read with ``torch.load(weights_only=True)``. The encoder's ``height``,
    ``width`` and ``use_stereo`` entries are taken out (height and width set the input
    size); every remaining key must match the reference layout exactly.

    Raises
    ------
    FileNotFoundError
        Naming the directory and the two files to put there.
    ValueError
        Naming the file for a missing or unexpected key, a wrong shape, or a file that
        ``weights_only`` loading refuses.
    """
    folder = Path(weights_dir).expanduser()
    missing = [n for n in WEIGHT_FILES if not (folder / n).is_file()]
    if missing:
        raise FileNotFoundError(
            f"MonoDepth2 weights not found: put encoder.pth and depth.pth (for example from the "
            f"released mono_640x192 model of github.com/nianticlabs/monodepth2) in {folder} "
            f"(missing: {', '.join(missing)})")
    enc_path, dec_path = folder / "encoder.pth", folder / "depth.pth"
    enc = _load_state(enc_path)
    dec = _load_state(dec_path)
    meta = {k: enc.pop(k) for k in ENCODER_META_KEYS if k in enc}
    if "height" not in meta or "width" not in meta:
        raise ValueError(f"MonoDepth2 weights: {enc_path} has no 'height'/'width' entries (the "
                         f"reference trainer stores the training input size there)")
    model = MonoDepth2(int(meta["height"]), int(meta["width"]), min_depth, max_depth)
    model.use_stereo = bool(meta.get("use_stereo", False))
    _check_and_load(model.encoder, enc, enc_path)
    _check_and_load(model.depth, dec, dec_path)
    return model.to(device).eval()
