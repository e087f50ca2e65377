"""Metric adapters: closed-form Sim(3) (VGM-VS w/o FT) and camera-head fine-tuning with a learned hand–eye.

``sim3`` (``Sim3Adapter``) fits one scale and rotation per scene (paper Sec. III-C); ``finetune``
(``FinetuneAdapter``) loads a camera head and a hand–eye trained by ``vgmvs adapt`` (Sec. III-D). Importing
this package does not import torch.
"""

from vgmvs_adapters.finetune import FinetuneAdapter
from vgmvs_adapters.finetune_config import AugmentConfig, FinetuneConfig, TrainConfig
from vgmvs_adapters.sim3 import Sim3Adapter, Sim3Config
from vgmvs_adapters.umeyama import DegenerateDataError, ScaleRotation, fit_scale_rotation

__all__ = ["FinetuneAdapter", "FinetuneConfig", "TrainConfig", "AugmentConfig", "Sim3Adapter", "Sim3Config",
           "DegenerateDataError", "ScaleRotation", "fit_scale_rotation"]
