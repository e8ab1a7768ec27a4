"""Trainers: Levenberg–Marquardt (MATLAB ``trainlm``) and mini-batch Adam with truncated BPTT."""

from __future__ import annotations

from .adam import AdamResult, adam
from .lm import LMResult, ParamLayout, levenberg_marquardt

__all__ = ["AdamResult", "LMResult", "ParamLayout", "adam", "levenberg_marquardt"]
