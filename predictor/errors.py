"""The predictor error hierarchy: every user-facing failure of :mod:`predictor` is a
:class:`PredictorError`.

Messages are one line naming the thing at fault, the value given and what is allowed, e.g.
``kalman: q_accel_mps3 must be a finite number > 0, got -1.0``.
"""

from __future__ import annotations

__all__ = ["PredictorError", "ConfigError", "InputError", "ModelFolderError"]


class PredictorError(ValueError):
    """Root of all predictor errors."""


class ConfigError(PredictorError):
    """An estimator or model name, parameter or configuration is invalid."""


class InputError(PredictorError):
    """Input arrays have the wrong shape, dtype or content (names the array and the shape)."""


class ModelFolderError(PredictorError):
    """A saved model folder is missing, tampered with or does not match this version."""
